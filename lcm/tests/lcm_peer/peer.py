"""The real LCM's side of standoff's interop tests.

Runs with the PyPI `lcm` package and the Python that lcm-gen made from
lcmtypes/*.lcm (on PYTHONPATH). Commands:

  fingerprints            JSON {type: fingerprint}
  samples                 JSON [{type, hex, value}] for every type, non-trivial values
  publish URL CHANNELS    publish every sample on CHANNEL-<type> (and a >64 kB report), repeated
  subscribe URL N         print N received messages as JSON lines {channel, type, value}
  readlog FILE            print every event of a log as JSON lines {channel, hex}
  writelog FILE           write every sample as a log with lcm.EventLog
"""
import json
import sys
import time

import lcm
import drake
import standoff

TYPES = [
    standoff.servo_command_t, standoff.servo_status_t, standoff.teleop_command_t,
    standoff.proximity_t, standoff.detection_report_t, standoff.avoidance_report_t,
    standoff.loop_timing_t, standoff.parameter_command_t, standoff.parameter_state_t,
    standoff.trajectory_command_t, standoff.range_t, standoff.point_cloud_t, drake.lcmt_iiwa_command, drake.lcmt_iiwa_status,
    drake.lcmt_panda_command, drake.lcmt_panda_status,
]


def name(t):
    return t.__module__.split(".")[0] + "." + t.__name__


def prox(i):
    p = standoff.proximity_t()
    p.object = "obstacle-%d-" % i + "é" * (i % 3)
    p.category, p.zone, p.segment = i % 5, i % 3, (i + 1) % 3
    p.s, p.distance = 0.125 * (i % 8), -0.01 + 0.003 * i
    p.p = [0.1 * i, -0.2, 1e-300]
    p.q = [1.5, -0.5 * i, 3.25]
    p.stand_off = 0.1
    return p


def samples(big=False):
    out = []
    c = standoff.servo_command_t()
    c.utime, c.sequence, c.status_sequence, c.mode = 1765540000123456, 42, 41, 1
    c.num_joints = 7
    c.position = [0.1 * k - 0.3 for k in range(7)]
    c.velocity = [-1e-3 * k for k in range(7)]
    out.append(c)
    s = standoff.servo_status_t()
    s.utime, s.sequence, s.command_sequence, s.state, s.faults = 1765540000123999, 43, -1, 3, 6
    s.num_joints = 3
    s.position, s.velocity = [1.0, -2.0, 3.5], [0.25, 0.0, -0.125]
    s.message = "joint 4 jump refused: " + "x" * 300
    out.append(s)
    t = standoff.teleop_command_t()
    t.utime, t.sequence, t.enable, t.mode = 5, 6, True, 1
    t.tool = [0.01, -0.02, 0.03, 0.0, 0.1, -0.1]
    t.arm_angle, t.buttons = 0.493, 0x5
    out.append(t)
    out.append(prox(7))
    d = standoff.detection_report_t()
    d.utime, d.cycle = 77, 88
    d.tool_tip_present, d.tool_tip = True, prox(1)
    d.wrist_present, d.wrist = False, standoff.proximity_t()
    d.elbow_present, d.elbow = True, prox(2)
    n = 800 if big else 4
    d.num_within, d.within = n, [prox(i) for i in range(n)]
    d.detection_threshold = 0.4
    out.append(d)
    a = standoff.avoidance_report_t()
    a.utime, a.cycle, a.enabled, a.applying = 1, 2, True, False
    a.reference = [0.1 * k for k in range(7)]
    a.commanded = [0.2 * k for k in range(7)]
    a.achieved = [0.3 * k for k in range(7)]
    a.intrusion, a.spring, a.damper = [0.001, -1.0, 0.0], [0.01, 0.0, 0.02], [0.0005, 0.0, 1e-9]
    out.append(a)
    l = standoff.loop_timing_t()
    l.utime, l.cycles, l.missed, l.overruns = 9, 240000, 0, 3
    l.compute_us, l.response_us, l.period_us = [12.0, 30.5, 44.0, 120.0], [40.0, 99.0, 140.0, 400.0], [2500.0, 2510.0, 2600.0, 3100.0]
    out.append(l)
    pc = standoff.parameter_command_t()
    pc.utime, pc.sequence, pc.set = 11, 12, 2 | 4
    pc.avoidance_enabled, pc.stand_off, pc.detection_threshold = True, 0.085, 0.31
    out.append(pc)
    ps = standoff.parameter_state_t()
    ps.utime, ps.command_sequence, ps.accepted = 13, 12, False
    ps.reason = "stand-off 0.6 m is beyond the detection threshold 0.3 m"
    ps.avoidance_enabled, ps.stand_off, ps.detection_threshold, ps.max_detection_threshold = True, 0.1, 0.3, 0.4
    out.append(ps)
    tc = standoff.trajectory_command_t()
    tc.utime, tc.sequence, tc.mode = 14, 15, 0
    tc.target = [0.5, -0.25, 0.75, 3.1, -0.2, 1.5, 0.493]
    tc.speed = 0.5
    out.append(tc)
    r = standoff.range_t()
    r.utime, r.sensor, r.range = 16, "forearm-ring-3", 0.1875
    r.status = standoff.range_t.STATUS_NO_RETURN
    out.append(r)
    pcl = standoff.point_cloud_t()
    pcl.utime, pcl.camera, pcl.frame = 17, "cell", "world"
    pcl.position, pcl.orientation = [1.5, -0.25, 2.0], [0.5, 0.5, -0.5, 0.5]
    n = 5000 if big else 3
    pcl.num_points = n
    pcl.x = [0.0009765625 * k for k in range(n)]
    pcl.y = [-0.5 + 0.00048828125 * (k % 1024) for k in range(n)]
    pcl.z = [1.25] * n
    out.append(pcl)
    ic = drake.lcmt_iiwa_command()
    ic.utime, ic.num_joints, ic.joint_position = 3, 7, [0.5] * 7
    ic.num_torques, ic.joint_torque = 0, []
    out.append(ic)
    ist = drake.lcmt_iiwa_status()
    ist.utime, ist.num_joints = 4, 2
    for f in ["joint_position_measured", "joint_velocity_estimated", "joint_position_commanded", "joint_position_ipo",
              "joint_torque_measured", "joint_torque_commanded", "joint_torque_external"]:
        setattr(ist, f, [len(f) * 0.5, -len(f) * 0.25])
    out.append(ist)
    pc = drake.lcmt_panda_command()
    pc.utime, pc.num_joint_position, pc.joint_position = 5, 7, [0.25 * k for k in range(7)]
    pc.num_joint_velocity, pc.joint_velocity = 0, []
    pc.num_joint_torque, pc.joint_torque = 1, [-3.5]
    pc.control_mode_expected = drake.lcmt_panda_status.CONTROL_MODE_POSITION
    out.append(pc)
    pst = drake.lcmt_panda_status()
    pst.utime, pst.num_joints = 6, 3
    for f in ["joint_position", "joint_position_desired", "joint_velocity", "joint_velocity_desired",
              "joint_acceleration_desired", "joint_torque", "joint_torque_desired", "joint_torque_external"]:
        setattr(pst, f, [len(f) * 0.5, -len(f) * 0.25, 1e-9])
    pst.control_command_success_rate = 0.875
    pst.robot_mode = drake.lcmt_panda_status.MODE_REFLEX
    pst.robot_utime, pst.control_mode = -7, 1
    out.append(pst)
    return out


def value(m):
    """A JSON view of a message: every slot, nested structs as dicts."""
    v = {}
    for slot in m.__slots__:
        x = getattr(m, slot)
        if hasattr(x, "__slots__"):
            x = value(x)
        elif isinstance(x, (list, tuple)):
            x = [value(e) if hasattr(e, "__slots__") else e for e in x]
        v[slot] = x
    return v


def decode_any(data):
    for t in TYPES:
        try:
            return name(t), t.decode(data)
        except Exception:
            continue
    return None, None


def main():
    cmd = sys.argv[1]
    if cmd == "fingerprints":
        print(json.dumps({name(t): t._get_hash_recursive([]) for t in TYPES}))
    elif cmd == "samples":
        print(json.dumps([{"type": name(type(m)), "hex": m.encode().hex(), "value": value(m)} for m in samples()]))
    elif cmd == "publish":
        lc = lcm.LCM(sys.argv[2])
        prefix = sys.argv[3]
        repeat = int(sys.argv[4]) if len(sys.argv) > 4 else 20
        msgs = samples() + [samples(big=True)[4]]
        for _ in range(repeat):
            for i, m in enumerate(msgs):
                ch = "%s-%s%s" % (prefix, name(type(m)), "-big" if i == len(msgs) - 1 else "")
                lc.publish(ch, m.encode())
            time.sleep(0.05)
    elif cmd == "subscribe":
        lc = lcm.LCM(sys.argv[2])
        want = int(sys.argv[3])
        got = []

        def on(channel, data):
            tn, m = decode_any(data)
            got.append({"channel": channel, "type": tn, "value": value(m) if m else None, "len": len(data)})

        lc.subscribe(".*", on)
        print("ready", flush=True)
        deadline = time.time() + 20
        while len(got) < want and time.time() < deadline:
            lc.handle_timeout(100)
        for g in got:
            print(json.dumps(g))
    elif cmd == "readlog":
        for e in lcm.EventLog(sys.argv[2], "r"):
            print(json.dumps({"channel": e.channel, "hex": e.data.hex(), "eventnum": e.eventnum, "timestamp": e.timestamp}))
    elif cmd == "writelog":
        log = lcm.EventLog(sys.argv[2], "w", overwrite=True)
        for i, m in enumerate(samples()):
            log.write_event(1000 + i, "LOG-" + name(type(m)), m.encode())
        log.close()


if __name__ == "__main__":
    try:
        main()
    except KeyboardInterrupt:
        pass
