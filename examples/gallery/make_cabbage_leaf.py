"""Writes the start mesh and the expansion texture of f1-cabbage.toml (Figure 2(f), a savoy cabbage leaf).

cabbage-leaf.obj: a flat leaf blade in the XZ plane (normals +Y), its tip toward +Z and a heart-shaped (cordate)
base toward -Z: the rings of a polar disk mesh (30 of them, ring k with 6k vertices, as Burgeon's built-in disk)
scaled by the outline's radius R(phi) about a centre at (0, -0.05): 2,791 vertices. cabbage-leaf-coarse.obj is
the same blade with 15 rings (721 vertices), the reduced resolution the gallery test grows.

cabbage-growth.png: an RGB image over the square [-1, 1]^2 of the leaf's plane (u along x, v along z; row 0 is
v = 1). Red is the expansion: a base level on the veins (a midrib and six pairs of pinnate side veins), rising
away from them into the areoles between (so each areole has more area than its frame of veins can hold, and
blisters, as a savoy leaf does), plus a band along the margin, modulated by nine lobes, that ruffles the edge.
Green marks the veins (1 on their axes): the scene maps it to rigidity, so the veins stay smooth ridges.

Run: python3 examples/gallery/make_cabbage_leaf.py   (needs Pillow)
"""
import math
import os

from PIL import Image

HERE = os.path.dirname(os.path.abspath(__file__))
CENTRE = (0.0, -0.05)           # (x, z) of the rings' centre
VEIN_GROWTH = 0.65              # red level on the veins' axes
AREOLE_GROWTH = 0.9             # red level far from every vein
AREOLE_WIDTH = 0.08             # how fast the growth rises away from a vein
MARGIN_GROWTH = 0.30            # extra red at the margin (times s^6, s the relative distance to the outline)
LOBES = 9                       # lobes of the margin band around the leaf


def outline(phi):
    """Radius of the outline at angle phi from +z (the tip) toward +x: a broad blade with a notch at its base."""
    r = 0.88 + 0.10 * math.cos(phi) - 0.04 * math.cos(2 * phi)
    a = abs(math.atan2(math.sin(phi), math.cos(phi)))
    return r - 0.22 * math.exp(-(((a - math.pi) / 0.30) ** 2))


def write_mesh(path, rings_count):
    verts = [CENTRE]
    rings = [[0]]
    for k in range(1, rings_count + 1):
        ring = []
        for j in range(6 * k):
            th = 2 * math.pi * j / (6 * k)
            r = k / rings_count * outline(th)
            verts.append((CENTRE[0] + r * math.sin(th), CENTRE[1] + r * math.cos(th)))
            ring.append(len(verts) - 1)
        rings.append(ring)
    faces = []
    for k in range(1, rings_count + 1):
        inner, outer = rings[k - 1], rings[k]
        ni, no = len(inner), len(outer)
        if k == 1:
            faces += [(inner[0], outer[j], outer[(j + 1) % no]) for j in range(no)]
            continue
        # Sweep both rings by angle, each triangle advancing the ring whose next vertex comes first.
        i = j = 0
        while i < ni or j < no:
            if i >= ni or (j < no and (j + 1) / no <= (i + 1) / ni):
                faces.append((inner[i % ni], outer[j], outer[(j + 1) % no]))
                j += 1
            else:
                faces.append((inner[i], outer[j % no], inner[(i + 1) % ni]))
                i += 1
    with open(path, "w") as f:
        f.write(f"# cabbage leaf blade: {len(verts)} vertices, {len(faces)} triangles (make_cabbage_leaf.py)\n")
        for x, z in verts:
            f.write(f"v {x:.6f} 0 {z:.6f}\n")
        for a, b, c in faces:
            f.write(f"f {a + 1} {b + 1} {c + 1}\n")


def segment(px, pz, ax, az, bx, bz):
    """Distance from p to the segment ab, and the parameter of the nearest point."""
    dx, dz = bx - ax, bz - az
    t = max(0.0, min(1.0, ((px - ax) * dx + (pz - az) * dz) / (dx * dx + dz * dz)))
    return math.hypot(px - ax - t * dx, pz - az - t * dz), t


# The veins: the midrib from the base to the tip, and side veins leaving it at 55 degrees toward the margin.
MIDRIB = ((0.0, -0.85), (0.0, 0.95))
SIDE = [(-0.55, 0.9), (-0.30, 0.9), (-0.05, 0.85), (0.2, 0.8), (0.45, 0.7), (0.68, 0.6)]   # (z at the midrib, length)


def texel(x, z):
    px, pz = x - CENTRE[0], z - CENTRE[1]
    phi = math.atan2(px, pz)
    s = min(1.0, math.hypot(px, pz) / outline(phi))
    d, t = segment(x, z, *MIDRIB[0], *MIDRIB[1])
    nearest = d
    vein = math.exp(-((d / (0.06 - 0.03 * t)) ** 2))
    for z0, length in SIDE:
        for side in (-1.0, 1.0):
            a = math.radians(55.0)
            d, t = segment(x, z, 0.0, z0, side * length * math.sin(a), z0 + length * math.cos(a))
            nearest = min(nearest, d)
            vein = max(vein, math.exp(-((d / (0.035 - 0.02 * t)) ** 2)) * (1.0 - 0.5 * t))
    lobes = 0.8 + 0.2 * math.cos(LOBES * phi)
    grow = VEIN_GROWTH + (AREOLE_GROWTH - VEIN_GROWTH) * (1.0 - math.exp(-((nearest / AREOLE_WIDTH) ** 2)))
    grow += MARGIN_GROWTH * s**6 * lobes
    return grow, vein


def write_texture(path, n=128):
    img = Image.new("RGB", (n, n))
    for j in range(n):
        for i in range(n):
            grow, vein = texel((i + 0.5) / n * 2 - 1, 1 - (j + 0.5) / n * 2)
            img.putpixel((i, j), (round(255 * min(1.0, grow)), round(255 * vein), 0))
    img.save(path, optimize=True)


write_mesh(os.path.join(HERE, "cabbage-leaf.obj"), 30)
write_mesh(os.path.join(HERE, "cabbage-leaf-coarse.obj"), 15)
write_texture(os.path.join(HERE, "cabbage-growth.png"))
