"""Forward kinematics of a URDF by Drake's MultibodyPlant: the oracle for
standoff's URDF arms (tests/tests/urdf.rs).

Usage: python urdf_fk.py ROBOT.urdf BASE_LINK IN.json OUT.json
IN.json: {"links": [names], "q": [[7 floats], ...]} (the arm's seven joints
in chain order; other joints at zero). OUT.json: per configuration, per
link, the 4x4 pose in the base link's frame, row-major.

Visual and collision elements are dropped first: they play no part in the
kinematics, and Drake would want every mesh they name.
"""
import json
import re
import sys
import tempfile

import numpy as np
from pydrake.multibody.parsing import Parser
from pydrake.multibody.plant import MultibodyPlant
from pydrake.multibody.tree import RevoluteJoint


def main():
    urdf, base, inp, out = sys.argv[1:5]
    text = open(urdf).read()
    for tag in ("visual", "collision"):
        text = re.sub(r"<%s\b.*?</%s>" % (tag, tag), "", text, flags=re.S)
    with tempfile.NamedTemporaryFile("w", suffix=".urdf", delete=False) as f:
        f.write(text)
        stripped = f.name
    plant = MultibodyPlant(0.0)
    Parser(plant).AddModels(stripped)
    plant.WeldFrames(plant.world_frame(), plant.GetBodyByName(base).body_frame())
    plant.Finalize()
    ctx = plant.CreateDefaultContext()
    job = json.load(open(inp))
    # The arm's joints: the revolute ones, in the order of their child
    # bodies along the chain the test names.
    joints = [j for j in (plant.get_joint(i) for i in plant.GetJointIndices())
              if isinstance(j, RevoluteJoint)]
    by_child = {j.child_body().name(): j for j in joints}
    arm = [by_child[name] for name in job["arm_links"]]
    poses = []
    for q in job["q"]:
        x = np.zeros(plant.num_positions())
        for j, v in zip(arm, q):
            x[j.position_start()] = v
        plant.SetPositions(ctx, x)
        poses.append([plant.EvalBodyPoseInWorld(ctx, plant.GetBodyByName(n)).GetAsMatrix4().flatten().tolist()
                      for n in job["links"]])
    json.dump(poses, open(out, "w"))


if __name__ == "__main__":
    main()
