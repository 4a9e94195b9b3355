"""A depth camera of the cell, rendered by PyBullet (a third-party renderer)
and published as standoff.point_cloud_t with lcm-gen's Python types
(docs/sensing.md § Point clouds).

  depth_camera.py URL WORLD.toml CAMERA EYE_X EYE_Y EYE_Z AT_X AT_Y AT_Z RATE SECONDS

Loads the world file's boxes and spheres (a scene file: [[object]] kind
"box" with center, half_extents, rpy in the file's units; kind "sphere"),
renders a 160 x 120 depth image at RATE Hz from EYE looking at AT (60
degrees vertical field of view, 0.05 to 3 m), deprojects every pixel that
hit something into the camera's frame (x right, y down, z forward) and
publishes the cloud on STANDOFF_CLOUD with the camera's pose in the world.
Prints "ready" once the first frame is out, and the number of frames at
the end.
"""
import math
import sys
import time
import tomllib

import lcm
import numpy as np
import pybullet as p
import standoff

W, H, FOV, NEAR, FAR = 160, 120, 60.0, 0.05, 3.0


def rpy_quaternion(roll, pitch, yaw):
    """x, y, z, w of R = Rz(yaw) Ry(pitch) Rx(roll)."""
    return p.getQuaternionFromEuler([roll, pitch, yaw])


def load_world(path):
    with open(path, "rb") as f:
        scene = tomllib.load(f)
    lu = {"m": 1.0, "cm": 0.01, "mm": 0.001, "in": 0.0254}[scene["length_unit"]]
    au = math.pi / 180.0 if scene["angle_unit"] == "deg" else 1.0
    for o in scene.get("object", []):
        if o["kind"] == "box":
            half = [h * lu for h in o["half_extents"]]
            shape = p.createCollisionShape(p.GEOM_BOX, halfExtents=half)
            visual = p.createVisualShape(p.GEOM_BOX, halfExtents=half)
            rpy = [a * au for a in o.get("rpy", [0.0, 0.0, 0.0])]
            p.createMultiBody(0, shape, visual, [c * lu for c in o["center"]], rpy_quaternion(*rpy))
        elif o["kind"] == "sphere":
            r = o["radius"] * lu
            shape = p.createCollisionShape(p.GEOM_SPHERE, radius=r)
            visual = p.createVisualShape(p.GEOM_SPHERE, radius=r)
            p.createMultiBody(0, shape, visual, [c * lu for c in o["center"]])


def camera_frame(eye, at):
    """Columns right, down, forward (world) of the camera looking from eye to at."""
    fwd = np.array(at) - np.array(eye)
    fwd /= np.linalg.norm(fwd)
    up = np.array([0.0, 0.0, 1.0])
    if abs(fwd @ up) > 0.99:
        up = np.array([0.0, 1.0, 0.0])
    right = np.cross(fwd, up)
    right /= np.linalg.norm(right)
    down = np.cross(fwd, right)
    return np.column_stack([right, down, fwd]), -down


def quaternion_wxyz(r):
    """A unit quaternion (w, x, y, z) of the rotation matrix r."""
    t = np.trace(r)
    if t > 0:
        s = math.sqrt(t + 1.0) * 2
        return [0.25 * s, (r[2, 1] - r[1, 2]) / s, (r[0, 2] - r[2, 0]) / s, (r[1, 0] - r[0, 1]) / s]
    i = int(np.argmax(np.diag(r)))
    j, k = (i + 1) % 3, (i + 2) % 3
    s = math.sqrt(1.0 + r[i, i] - r[j, j] - r[k, k]) * 2
    q = [0.0, 0.0, 0.0, 0.0]
    q[0] = (r[k, j] - r[j, k]) / s
    q[1 + i] = 0.25 * s
    q[1 + j] = (r[j, i] + r[i, j]) / s
    q[1 + k] = (r[k, i] + r[i, k]) / s
    return q


def main():
    url, world, camera = sys.argv[1], sys.argv[2], sys.argv[3]
    eye = [float(x) for x in sys.argv[4:7]]
    at = [float(x) for x in sys.argv[7:10]]
    rate, secs = float(sys.argv[10]), float(sys.argv[11])
    p.connect(p.DIRECT)
    load_world(world)
    rot, up = camera_frame(eye, at)
    view = p.computeViewMatrix(eye, at, up.tolist())
    proj = p.computeProjectionMatrixFOV(FOV, W / H, NEAR, FAR)
    f = (H / 2) / math.tan(math.radians(FOV) / 2)
    u, v = np.meshgrid(np.arange(W) + 0.5, np.arange(H) + 0.5)
    lc = lcm.LCM(url)
    msg = standoff.point_cloud_t()
    msg.camera, msg.frame = camera, "world"
    msg.position, msg.orientation = eye, quaternion_wxyz(rot)
    t0, frames = time.time(), 0
    while time.time() - t0 < secs:
        _, _, _, depth, _ = p.getCameraImage(W, H, view, proj, renderer=p.ER_TINY_RENDERER)
        d = np.reshape(np.asarray(depth, dtype=np.float64), (H, W))
        z = FAR * NEAR / (FAR - (FAR - NEAR) * d)
        hit = z < FAR * 0.99
        zs = z[hit]
        xs = (u[hit] - W / 2) / f * zs
        ys = (v[hit] - H / 2) / f * zs
        msg.utime = int(time.time() * 1e6)
        msg.num_points = int(zs.size)
        msg.x, msg.y, msg.z = xs.tolist(), ys.tolist(), zs.tolist()
        lc.publish("STANDOFF_CLOUD", msg.encode())
        frames += 1
        if frames == 1:
            print("ready", flush=True)
        time.sleep(max(0.0, frames / rate - (time.time() - t0)))
    print(frames, flush=True)


if __name__ == "__main__":
    main()
