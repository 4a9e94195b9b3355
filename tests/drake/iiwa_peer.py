#!/usr/bin/env python3
"""A simulated KUKA iiwa built from Drake's own LCM systems: the peer the
bridge's drake-iiwa adapter is proven against (tests/tests/drake_iiwa.rs).

    LcmInterfaceSystem (the LCM URL)
    LcmSubscriberSystem  IIWA_COMMAND (drake.lcmt_iiwa_command)
      -> IiwaCommandReceiver (position mode; holds its latched measured
         position until the first command, then the last command)
      -> StateInterpolatorWithDiscreteDerivative (desired q, v)
      -> PidController (stiff PD) -> MultibodyPlant of arms/iiwa14.urdf,
         no gravity, 1 ms steps
    IiwaStatusSender -> LcmPublisherSystem IIWA_STATUS (drake.lcmt_iiwa_status)
      every kIiwaLcmStatusPeriod (5 ms)

simulated in real time until --duration or SIGTERM. --lie-echo JOINT:OFFSET
makes a faulty driver: the status's commanded position is the receiver's
plus OFFSET on JOINT (an Adder before IiwaStatusSender). Prints one line,
"ready", once the first status is out, and at exit a JSON line of what
it did. --print-limits prints get_iiwa_max_joint_velocities() and exits;
--fk "Q;Q;..." prints the URDF's tool position for each set of joints
(an oracle for our kinematics) and exits.
"""

import argparse
import json
import signal
import sys

import numpy as np
from pydrake.lcm import DrakeLcm
from pydrake.manipulation import (
    IiwaCommandReceiver,
    IiwaStatusSender,
    get_iiwa_max_joint_velocities,
    kIiwaLcmStatusPeriod,
)
from pydrake.multibody.parsing import Parser
from pydrake.multibody.plant import AddMultibodyPlantSceneGraph
from pydrake.systems.controllers import PidController
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.lcm import LcmInterfaceSystem, LcmPublisherSystem, LcmSubscriberSystem
from pydrake.systems.primitives import (
    Adder,
    ConstantVectorSource,
    Demultiplexer,
    StateInterpolatorWithDiscreteDerivative,
)

from drake import lcmt_iiwa_command, lcmt_iiwa_status

STEP = 0.001


def plant_of(builder, urdf):
    """The arm welded to the world, no gravity (position control is a
    PidController around it, in main)."""
    plant, _ = AddMultibodyPlantSceneGraph(builder, time_step=STEP)
    (model,) = Parser(plant).AddModels(urdf)
    plant.WeldFrames(plant.world_frame(), plant.GetFrameByName("base", model))
    plant.mutable_gravity_field().set_gravity_vector([0.0, 0.0, 0.0])
    plant.Finalize()
    return plant, model


def fk(urdf, q):
    builder = DiagramBuilder()
    plant, _ = plant_of(builder, urdf)
    ctx = plant.CreateDefaultContext()
    plant.SetPositions(ctx, q)
    x = plant.CalcRelativeTransform(ctx, plant.world_frame(), plant.GetFrameByName("tool"))
    return list(x.translation())


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--urdf", required=True)
    ap.add_argument("--lcm-url", default="udpm://239.255.76.67:7667?ttl=0")
    ap.add_argument("--q0", default="0,0.349065850398866,0,-1.22173047639603,0,0.872664625997165,0")
    ap.add_argument("--duration", type=float, default=60.0)
    ap.add_argument("--status-channel", default="IIWA_STATUS")
    ap.add_argument("--command-channel", default="IIWA_COMMAND")
    ap.add_argument("--print-limits", action="store_true")
    ap.add_argument("--fk")
    ap.add_argument(
        "--lie-echo",
        help="JOINT:OFFSET (1-based, rad): a faulty driver whose status echoes the commanded position off by OFFSET on JOINT",
    )
    a = ap.parse_args()
    if a.print_limits:
        print(json.dumps(list(get_iiwa_max_joint_velocities())))
        return 0
    if a.fk:
        qs = [np.array([float(x) for x in q.split(",")]) for q in a.fk.split(";")]
        print(json.dumps([fk(a.urdf, q) for q in qs]))
        return 0
    q0 = np.array([float(x) for x in a.q0.split(",")])
    assert q0.shape == (7,), "--q0 takes 7 joint angles"

    builder = DiagramBuilder()
    plant, model = plant_of(builder, a.urdf)
    lcm = builder.AddSystem(LcmInterfaceSystem(DrakeLcm(a.lcm_url)))
    sub = builder.AddSystem(
        LcmSubscriberSystem.Make(channel=a.command_channel, lcm_type=lcmt_iiwa_command, lcm=lcm, use_cpp_serializer=True)
    )
    receiver = builder.AddSystem(IiwaCommandReceiver())
    builder.Connect(sub.get_output_port(), receiver.get_message_input_port())
    demux = builder.AddSystem(Demultiplexer([7, 7]))
    builder.Connect(plant.get_state_output_port(model), demux.get_input_port())
    builder.Connect(demux.get_output_port(0), receiver.get_position_measured_input_port())
    interp = builder.AddSystem(StateInterpolatorWithDiscreteDerivative(7, STEP, suppress_initial_transient=True))
    builder.Connect(receiver.get_commanded_position_output_port(), interp.get_input_port())
    # Stiff PD position control (the arm tracks its command as a
    # position-controlled iiwa does).
    pid = builder.AddSystem(PidController(kp=np.full(7, 1500.0), ki=np.zeros(7), kd=np.full(7, 80.0)))
    builder.Connect(plant.get_state_output_port(model), pid.get_input_port_estimated_state())
    builder.Connect(interp.get_output_port(), pid.get_input_port_desired_state())
    builder.Connect(pid.get_output_port_control(), plant.get_actuation_input_port(model))
    sender = builder.AddSystem(IiwaStatusSender())
    if a.lie_echo:
        joint, offset = a.lie_echo.split(":")
        lie = np.zeros(7)
        lie[int(joint) - 1] = float(offset)
        add = builder.AddSystem(Adder(2, 7))
        off = builder.AddSystem(ConstantVectorSource(lie))
        builder.Connect(receiver.get_commanded_position_output_port(), add.get_input_port(0))
        builder.Connect(off.get_output_port(), add.get_input_port(1))
        builder.Connect(add.get_output_port(), sender.get_position_commanded_input_port())
    else:
        builder.Connect(receiver.get_commanded_position_output_port(), sender.get_position_commanded_input_port())
    builder.Connect(demux.get_output_port(0), sender.get_position_measured_input_port())
    builder.Connect(demux.get_output_port(1), sender.get_velocity_estimated_input_port())
    builder.Connect(receiver.get_commanded_torque_output_port(), sender.get_torque_commanded_input_port())
    pub = builder.AddSystem(
        LcmPublisherSystem.Make(
            channel=a.status_channel,
            lcm_type=lcmt_iiwa_status,
            lcm=lcm,
            publish_period=kIiwaLcmStatusPeriod,
            use_cpp_serializer=True,
        )
    )
    builder.Connect(sender.get_output_port(), pub.get_input_port())
    diagram = builder.Build()

    sim = Simulator(diagram)
    ctx = sim.get_mutable_context()
    plant.SetPositions(plant.GetMyMutableContextFromRoot(ctx), model, q0)
    sim.set_target_realtime_rate(1.0)
    sim.Initialize()

    stop = {"now": False}
    signal.signal(signal.SIGTERM, lambda *_: stop.__setitem__("now", True))
    t = 0.0
    print("ready", flush=True)
    while not stop["now"] and t < a.duration:
        t = min(t + 0.05, a.duration)
        sim.AdvanceTo(t)
    q = plant.GetPositions(plant.GetMyContextFromRoot(ctx), model)
    print(json.dumps({"simulated_s": t, "realtime_rate": sim.get_actual_realtime_rate(), "q": list(q)}), flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
