"""Make the forward-kinematics reference vectors for iiwa14 and Panda with an
independent implementation: Peter Corke's Robotics Toolbox for Python
(roboticstoolbox-python 1.5.0), building the arms from their DH / modified-DH
tables directly (not from standoff's model files or code).

    python3 -m venv /tmp/rtb && /tmp/rtb/bin/pip install roboticstoolbox-python
    /tmp/rtb/bin/python controller/tests/data/make_fk_reference.py > controller/tests/data/fk_reference.json

Each case holds q (rad) and, in metres, the origins the test compares with
standoff's S, E, W, T, plus the tool rotation R.
"""
import json
import numpy as np
import roboticstoolbox as rtb
from roboticstoolbox import RevoluteDH, RevoluteMDH, DHRobot

pi = np.pi

# KUKA LBR iiwa 14 R820, standard DH.
iiwa = DHRobot([
    RevoluteDH(d=0.36, a=0, alpha=-pi / 2),
    RevoluteDH(d=0.0, a=0, alpha=pi / 2),
    RevoluteDH(d=0.42, a=0, alpha=pi / 2),
    RevoluteDH(d=0.0, a=0, alpha=-pi / 2),
    RevoluteDH(d=0.40, a=0, alpha=-pi / 2),
    RevoluteDH(d=0.0, a=0, alpha=pi / 2),
    RevoluteDH(d=0.126, a=0, alpha=0),
], name="iiwa14")
iiwa_lim = np.radians([170, 120, 170, 120, 170, 120, 175])

# Franka Panda, modified DH (Craig); d7 carries the 0.107 m flange.
panda = DHRobot([
    RevoluteMDH(a=0, alpha=0, d=0.333),
    RevoluteMDH(a=0, alpha=-pi / 2, d=0),
    RevoluteMDH(a=0, alpha=pi / 2, d=0.316),
    RevoluteMDH(a=0.0825, alpha=pi / 2, d=0),
    RevoluteMDH(a=-0.0825, alpha=-pi / 2, d=0.384),
    RevoluteMDH(a=0, alpha=pi / 2, d=0),
    RevoluteMDH(a=0.088, alpha=pi / 2, d=0.107),
], name="panda")
panda_min = np.array([-2.8973, -1.7628, -2.8973, -3.0718, -2.8973, -0.0175, -2.8973])
panda_max = np.array([2.8973, 1.7628, 2.8973, -0.0698, 2.8973, 3.7525, 2.8973])

rng = np.random.default_rng(20261212)
out = {"generator": "roboticstoolbox-python " + rtb.__version__, "iiwa14": [], "panda": []}

for _ in range(50):
    q = rng.uniform(-iiwa_lim, iiwa_lim)
    frames = iiwa.fkine_all(q)  # frames[0] = base, frames[i] = frame i
    T = frames[7]
    out["iiwa14"].append({
        "q": q.tolist(),
        # S, E, W: origins of DH frames 1, 3, 5 (axis intersections); T: frame 7.
        "S": frames[1].t.tolist(), "E": frames[3].t.tolist(), "W": frames[5].t.tolist(),
        "T": T.t.tolist(), "R": T.R.tolist(),
    })

for _ in range(50):
    q = rng.uniform(panda_min, panda_max)
    frames = panda.fkine_all(q)
    T = frames[7]
    out["panda"].append({
        "q": q.tolist(),
        # S: frame 1 origin; E: frame 4 origin (on axis 4, at the foot of the
        # common normal from axis 3); W: on axis 7 at the foot of the common
        # normal from axis 6 = T − 0.107·z7; T: frame 7 origin.
        "S": frames[1].t.tolist(), "E": frames[4].t.tolist(),
        "W": (T.t - 0.107 * T.R[:, 2]).tolist(),
        "T": T.t.tolist(), "R": T.R.tolist(),
    })

print(json.dumps(out, indent=1))
