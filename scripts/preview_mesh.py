#!/usr/bin/env python3
"""Quick look at a grown mesh: renders an OBJ (or binary/ascii PLY written by burgeon) with matplotlib's
trisurf from a few view angles into one PNG, shaded by the face normal (Y is up).

    python3 scripts/preview_mesh.py out/x/final.obj /tmp/x.png [--views 3] [--elev 25]
"""
import argparse
import struct

import numpy as np
import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
from mpl_toolkits.mplot3d.art3d import Poly3DCollection  # noqa: E402


def read_obj(path):
    v, f = [], []
    with open(path) as fh:
        for line in fh:
            if line.startswith("v "):
                v.append([float(x) for x in line.split()[1:4]])
            elif line.startswith("f "):
                f.append([int(x.split("/")[0]) - 1 for x in line.split()[1:4]])
    return np.array(v), np.array(f)


def read_ply(path):
    with open(path, "rb") as fh:
        header = []
        while True:
            line = fh.readline().decode("ascii").strip()
            header.append(line)
            if line == "end_header":
                break
        nv = nf = 0
        props = []
        elem = None
        for h in header:
            p = h.split()
            if p[:1] == ["element"]:
                elem = p[1]
                if elem == "vertex":
                    nv = int(p[2])
                else:
                    nf = int(p[2])
            elif p[:1] == ["property"] and elem == "vertex":
                props.append(p[1])
        sizes = {"float": 4, "double": 8, "float32": 4, "float64": 8}
        codes = {"float": "f", "double": "d", "float32": "f", "float64": "d"}
        fmt = "<" + "".join(codes[t] for t in props)
        stride = sum(sizes[t] for t in props)
        data = fh.read(nv * stride)
        v = np.array([struct.unpack_from(fmt, data, i * stride)[:3] for i in range(nv)])
        f = []
        for _ in range(nf):
            (n,) = struct.unpack("<B", fh.read(1))
            f.append(struct.unpack("<%di" % n, fh.read(4 * n)))
        return v, np.array(f)


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("mesh")
    ap.add_argument("png")
    ap.add_argument("--views", type=int, default=3)
    ap.add_argument("--elev", type=float, default=25.0)
    a = ap.parse_args()
    v, f = read_ply(a.mesh) if a.mesh.endswith(".ply") else read_obj(a.mesh)
    # World Y up -> matplotlib Z up.
    p = np.stack([v[:, 0], -v[:, 2], v[:, 1]], axis=1)
    tri = p[f]
    n = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
    n /= np.linalg.norm(n, axis=1, keepdims=True) + 1e-30
    light = np.array([0.4, -0.5, 0.75])
    light /= np.linalg.norm(light)
    shade = 0.25 + 0.75 * np.abs(n @ light)
    lo, hi = p.min(0), p.max(0)
    c, r = (lo + hi) / 2, (hi - lo).max() / 2
    fig = plt.figure(figsize=(5 * a.views, 5))
    for k in range(a.views):
        ax = fig.add_subplot(1, a.views, k + 1, projection="3d")
        cols = np.stack([0.55 * shade, 0.75 * shade, 0.45 * shade, np.ones_like(shade)], axis=1)
        ax.add_collection3d(Poly3DCollection(tri, facecolors=cols, edgecolors="none"))
        ax.set_xlim(c[0] - r, c[0] + r)
        ax.set_ylim(c[1] - r, c[1] + r)
        ax.set_zlim(c[2] - r, c[2] + r)
        ax.view_init(elev=a.elev if k < 2 else 80, azim=-60 + 90 * k)
        ax.set_axis_off()
        ax.set_box_aspect((1, 1, 1))
    fig.suptitle(f"{a.mesh}: {len(v)} vertices")
    fig.tight_layout()
    fig.savefig(a.png, dpi=70)


if __name__ == "__main__":
    main()
