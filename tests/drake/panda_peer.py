#!/usr/bin/env python3
"""A simulated Franka Panda built from Drake's own LCM systems: the peer the
bridge's drake-panda adapter is proven against (tests/tests/drake_panda.rs).

    LcmInterfaceSystem (the LCM URL)
    LcmSubscriberSystem  PANDA_COMMAND (drake.lcmt_panda_command)
      -> PandaCommandReceiver (position mode; holds the measured position
         until the first command, then the last command)
      -> StateInterpolatorWithDiscreteDerivative (desired q, v)
      -> PidController (stiff PD) -> MultibodyPlant of a Panda URDF (the
         finger joints welded; visuals and collisions dropped), no gravity,
         1 ms steps
    PandaStatusSender -> LcmPublisherSystem, every 1 ms (libfranka's tick)

simulated in real time until --duration or SIGTERM. Drake's
PandaStatusSender leaves the fields that libfranka fills in the real
driver at zero (robot_mode kOther, control_command_success_rate 0,
control_mode 0); this peer sets them to what the real driver reports while
its position control loop runs (kMove, 1.0, position) before the status
goes out on PANDA_STATUS. Prints "ready" once the first status is out, and
at exit a JSON line of what it did. --fk "Q;Q;..." prints the flange's
position (panda_link8) for each set of joints (an oracle for our
kinematics) and exits.
"""

import argparse
import json
import re
import signal
import sys
import tempfile

import numpy as np
from pydrake.lcm import DrakeLcm
from pydrake.manipulation import PandaCommandReceiver, PandaControlMode, PandaStatusSender
from pydrake.multibody.parsing import Parser
from pydrake.multibody.plant import AddMultibodyPlantSceneGraph
from pydrake.systems.analysis import Simulator
from pydrake.systems.controllers import PidController
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.lcm import LcmInterfaceSystem, LcmPublisherSystem, LcmSubscriberSystem
from pydrake.systems.primitives import ConstantVectorSource, Demultiplexer, StateInterpolatorWithDiscreteDerivative

from drake import lcmt_panda_command, lcmt_panda_status

STEP = 0.001


def arm_only(urdf):
    """The URDF with its finger joints welded and no visual or collision
    elements (they play no part here, and Drake would want their meshes)."""
    text = open(urdf).read()
    for tag in ("visual", "collision"):
        text = re.sub(r"<%s\b.*?</%s>" % (tag, tag), "", text, flags=re.S)
    text = re.sub(r'(<joint\s+name="panda_finger_joint\d"[^>]*type=")prismatic(")', r"\1fixed\2", text)
    f = tempfile.NamedTemporaryFile("w", suffix=".urdf", delete=False)
    f.write(text)
    f.close()
    return f.name


def plant_of(builder, urdf):
    plant, _ = AddMultibodyPlantSceneGraph(builder, time_step=STEP)
    (model,) = Parser(plant).AddModels(arm_only(urdf))
    plant.WeldFrames(plant.world_frame(), plant.GetFrameByName("panda_link0", model))
    plant.mutable_gravity_field().set_gravity_vector([0.0, 0.0, 0.0])
    plant.Finalize()
    assert plant.num_positions(model) == 7, plant.num_positions(model)
    return plant, model


def fk(urdf, q):
    builder = DiagramBuilder()
    plant, _ = plant_of(builder, urdf)
    ctx = plant.CreateDefaultContext()
    plant.SetPositions(ctx, q)
    x = plant.CalcRelativeTransform(ctx, plant.world_frame(), plant.GetFrameByName("panda_link8"))
    return list(x.translation())


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--urdf", required=True)
    ap.add_argument("--lcm-url", default="udpm://239.255.76.67:7667?ttl=0")
    ap.add_argument("--q0", required=False)
    ap.add_argument("--duration", type=float, default=60.0)
    ap.add_argument("--status-channel", default="PANDA_STATUS")
    ap.add_argument("--command-channel", default="PANDA_COMMAND")
    ap.add_argument("--fk")
    a = ap.parse_args()
    if a.fk:
        qs = [np.array([float(x) for x in q.split(",")]) for q in a.fk.split(";")]
        print(json.dumps([fk(a.urdf, q) for q in qs]))
        return 0
    q0 = np.array([float(x) for x in a.q0.split(",")])
    assert q0.shape == (7,), "--q0 takes 7 joint angles"

    builder = DiagramBuilder()
    plant, model = plant_of(builder, a.urdf)
    real = DrakeLcm(a.lcm_url)
    lcm = builder.AddSystem(LcmInterfaceSystem(real))
    sub = builder.AddSystem(
        LcmSubscriberSystem.Make(channel=a.command_channel, lcm_type=lcmt_panda_command, lcm=lcm, use_cpp_serializer=True)
    )
    receiver = builder.AddSystem(PandaCommandReceiver(7, PandaControlMode.kPosition))
    builder.Connect(sub.get_output_port(), receiver.GetInputPort("lcmt_panda_command"))
    demux = builder.AddSystem(Demultiplexer([7, 7]))
    builder.Connect(plant.get_state_output_port(model), demux.get_input_port())
    builder.Connect(demux.get_output_port(0), receiver.GetInputPort("position_measured"))
    interp = builder.AddSystem(StateInterpolatorWithDiscreteDerivative(7, STEP, suppress_initial_transient=True))
    builder.Connect(receiver.GetOutputPort("position"), interp.get_input_port())
    pid = builder.AddSystem(PidController(kp=np.full(7, 1500.0), ki=np.zeros(7), kd=np.full(7, 80.0)))
    builder.Connect(plant.get_state_output_port(model), pid.get_input_port_estimated_state())
    builder.Connect(interp.get_output_port(), pid.get_input_port_desired_state())
    # pybullet's URDF declares no actuators: the PD's torques go in as
    # generalised forces.
    builder.Connect(pid.get_output_port_control(), plant.get_applied_generalized_force_input_port())
    sender = builder.AddSystem(PandaStatusSender(7))
    builder.Connect(receiver.GetOutputPort("position"), sender.GetInputPort("position_commanded"))
    builder.Connect(demux.get_output_port(0), sender.GetInputPort("position_measured"))
    builder.Connect(demux.get_output_port(1), sender.GetInputPort("velocity_measured"))
    for port in ["velocity_commanded", "acceleration_commanded", "torque_commanded", "torque_measured", "torque_external"]:
        zero = builder.AddSystem(ConstantVectorSource(np.zeros(7)))
        builder.Connect(zero.get_output_port(), sender.GetInputPort(port))
    # Statuses go to an in-process LCM first, to be completed (below) and
    # sent on the real one.
    inner = DrakeLcm("memq://")
    pub = builder.AddSystem(
        LcmPublisherSystem.Make(
            channel=a.status_channel, lcm_type=lcmt_panda_status, lcm=inner, publish_period=STEP, use_cpp_serializer=True
        )
    )
    builder.Connect(sender.get_output_port(), pub.get_input_port())
    diagram = builder.Build()

    sent = {"n": 0}

    def relay(data):
        m = lcmt_panda_status.decode(data)
        m.robot_mode = lcmt_panda_status.kMove
        m.control_command_success_rate = 1.0
        m.control_mode = lcmt_panda_status.CONTROL_MODE_POSITION
        m.robot_utime = m.utime
        real.Publish(a.status_channel, m.encode())
        sent["n"] += 1

    inner.Subscribe(a.status_channel, relay)

    sim = Simulator(diagram)
    ctx = sim.get_mutable_context()
    plant.SetPositions(plant.GetMyMutableContextFromRoot(ctx), model, q0)
    sim.set_target_realtime_rate(1.0)
    sim.Initialize()

    stop = {"now": False}
    signal.signal(signal.SIGTERM, lambda *_: stop.__setitem__("now", True))
    t = 0.0
    said = False
    while not stop["now"] and t < a.duration:
        t = min(t + STEP, a.duration)
        sim.AdvanceTo(t)
        inner.HandleSubscriptions(0)
        if not said and sent["n"] > 0:
            print("ready", flush=True)
            said = True
    q = plant.GetPositions(plant.GetMyContextFromRoot(ctx), model)
    print(
        json.dumps({"simulated_s": t, "realtime_rate": sim.get_actual_realtime_rate(), "statuses": sent["n"], "q": list(q)}),
        flush=True,
    )
    return 0


if __name__ == "__main__":
    sys.exit(main())
