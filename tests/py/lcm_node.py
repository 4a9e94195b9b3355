"""A third-party LCM node, written against python-lcm and lcm-gen's types:
it teleoperates the arm through the bridge, then sends it a trajectory goal.

  lcm_node.py URL VZ SECONDS GOAL_X GOAL_Y GOAL_Z ROLL PITCH YAW PHI

Publishes standoff.teleop_command_t at 50 Hz (rate VZ m/s along z, dead-man
held) for SECONDS, releases the dead-man, then publishes one
standoff.trajectory_command_t to the goal at half speed, and prints "done".
"""
import sys
import time

import lcm
import standoff


def main():
    url = sys.argv[1]
    vz, secs = float(sys.argv[2]), float(sys.argv[3])
    goal = [float(x) for x in sys.argv[4:11]]
    lc = lcm.LCM(url)
    t0 = time.time()
    seq = 0
    while time.time() - t0 < secs:
        m = standoff.teleop_command_t()
        m.utime = int(time.time() * 1e6)
        seq += 1
        m.sequence = seq
        m.enable = True
        m.mode = standoff.teleop_command_t.MODE_RATE
        m.tool = [0.0, 0.0, vz, 0.0, 0.0, 0.0]
        m.arm_angle = 0.0
        m.buttons = 0
        lc.publish("STANDOFF_TELEOP", m.encode())
        time.sleep(0.02)
    for _ in range(3):
        m = standoff.teleop_command_t()
        m.enable = False
        lc.publish("STANDOFF_TELEOP", m.encode())
    time.sleep(0.3)
    t = standoff.trajectory_command_t()
    t.utime = int(time.time() * 1e6)
    t.sequence = 1
    t.mode = standoff.trajectory_command_t.MODE_GOTO
    t.target = goal
    t.speed = 0.5
    lc.publish("STANDOFF_TRAJECTORY", t.encode())
    print("done", flush=True)


main()
