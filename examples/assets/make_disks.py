#!/usr/bin/env python3
"""Writes the disk meshes (ASCII PLY with a per-vertex growth weight `w`) used by examples/cap.toml and
examples/ruffle.toml. Run from the repository root: python3 examples/assets/make_disks.py

A disk of radius 1 in the XZ plane (normals +Y) with `rings` concentric rings (ring k has 6k vertices), and
w(rho) = ln g(rho) so that growing with d = e and weight w stretches lengths by g(rho):
  cap.ply:    g = c / (1 + (c - 1) rho^2), c = 1.5  -> a spherical cap of height sqrt(c - 1) (Gaussian curvature > 0)
  ruffle.ply: g = 1 + 0.6 rho^4                     -> growth rising toward the rim, which must wave (K < 0)
"""
import math


def disk(rings):
    pts = [(0.0, 0.0)]
    start = [0]
    for k in range(1, rings + 1):
        start.append(len(pts))
        for i in range(6 * k):
            a = 2 * math.pi * i / (6 * k)
            pts.append((k / rings * math.cos(a), k / rings * math.sin(a)))
    tris = []
    for k in range(1, rings + 1):
        inner = [0] if k == 1 else [start[k - 1] + i for i in range(6 * (k - 1))]
        outer = [start[k] + i for i in range(6 * k)]
        ni, no = len(inner), len(outer)
        i = j = 0
        # Walk both rings by angle, emitting the triangle whose next vertex comes first.
        if ni == 1:
            i = 1  # the centre: a fan only
        while i < ni or j < no:
            ai = (i + 1) / ni if ni > 1 else 2.0
            ao = (j + 1) / no
            if j < no and (i >= ni or ao <= ai):
                a, b, c = inner[i % ni], outer[j], outer[(j + 1) % no]
                j += 1
            else:
                a, b, c = inner[i % ni], outer[j % no], inner[(i + 1) % ni]
                i += 1
            tris.append((a, c, b))  # counter-clockwise seen from +Y in the XZ plane
    return pts, tris


def write(name, rings, g):
    pts, tris = disk(rings)
    with open(f"examples/assets/{name}", "w") as f:
        f.write("ply\nformat ascii 1.0\ncomment written by examples/assets/make_disks.py\n")
        f.write(f"element vertex {len(pts)}\nproperty double x\nproperty double y\nproperty double z\n")
        f.write("property double w\n")
        f.write(f"element face {len(tris)}\nproperty list uchar int vertex_indices\nend_header\n")
        for (x, z) in pts:
            rho = math.hypot(x, z)
            f.write(f"{x:.17g} 0 {z:.17g} {math.log(g(rho)):.17g}\n")
        for t in tris:
            f.write(f"3 {t[0]} {t[1]} {t[2]}\n")


write("cap.ply", 16, lambda r: 1.5 / (1 + 0.5 * r * r))
write("ruffle.ply", 16, lambda r: 1 + 0.6 * r ** 4)
