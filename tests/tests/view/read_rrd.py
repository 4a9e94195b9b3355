"""Read a standoff recording back with Rerun's own reader (PyPI rerun-sdk)
and print what the view test checks, as JSON on stdout:
  entities: every entity path with its row count;
  zones: per zone entity, rows of [t, [[x, y, z], [x, y, z]], rgba];
  joints: per joints entity, rows of [t, [7 joint angles, degrees]];
  scene: per static obstacle entity, its archetype columns.
"""
import json
import sys

import rerun.experimental as rx


def rgba(packed):
    return [(packed >> 24) & 255, (packed >> 16) & 255, (packed >> 8) & 255, packed & 255]


def main(path):
    out = {"entities": {}, "zones": {}, "joints": {}, "scene": {}}
    for chunk in rx.RrdReader(path).stream():
        e = chunk.entity_path
        batch = chunk.to_record_batch()
        names = batch.schema.names
        out["entities"][e] = out["entities"].get(e, 0) + chunk.num_rows
        if e.startswith("/scene/"):
            out["scene"][e] = [n for n in names if ":" in n]
        if "t" not in names:
            continue
        # The `t` timeline is a duration: nanoseconds.
        t = [None if v is None else v / 1e9 for v in batch.column("t").cast("int64").to_pylist()]
        if "/zones/" in e and "LineStrips3D:strips" in names:
            strips = batch.column("LineStrips3D:strips").to_pylist()
            colors = batch.column("LineStrips3D:colors").to_pylist()
            rows = out["zones"].setdefault(e, [])
            for ti, s, c in zip(t, strips, colors):
                if s:
                    rows.append([ti, s[0], rgba(c[0])])
        if "/plots/joints_deg/" in e:
            vals = batch.column("Scalars:scalars").to_pylist()
            out["joints"].setdefault(e, []).extend([ti, v] for ti, v in zip(t, vals))
    for rows in list(out["zones"].values()) + list(out["joints"].values()):
        rows.sort(key=lambda r: r[0])
    json.dump(out, sys.stdout)


if __name__ == "__main__":
    main(sys.argv[1])
