"""Writes examples/gallery/cabbage-growth.png, the expansion texture of f1-cabbage.toml (Figure 2(f)).

A 96×96 greyscale image over the square [-1, 1]² of the leaf's plane: the grey level is the expansion. It is dark
in the middle and rises toward the rim of the inscribed disk (growth concentrated at the edge, as in a savoy
cabbage leaf), modulated around the rim by nine lobes, and crossed by darker veins — a midrib along the
leaf's axis and five side veins fanning out from the base — where the leaf expands less.
Run: python3 examples/gallery/make_cabbage_texture.py
"""
import math
import os

from PIL import Image

N = 96
img = Image.new("L", (N, N))
veins = [math.radians(a) for a in (90.0, 40.0, 140.0, 0.0, 180.0)]   # midrib (+v) and side veins
base = (0.0, -0.6)                                                     # where the veins start
for j in range(N):
    for i in range(N):
        x = (i + 0.5) / N * 2 - 1
        y = 1 - (j + 0.5) / N * 2       # image row 0 is the top (v = 1)
        r = min(1.0, math.hypot(x, y))
        lobes = 0.75 + 0.25 * math.cos(9 * math.atan2(y, x))
        g = (0.15 * r + 0.85 * r ** 5) * lobes
        # Veins: distance to each ray from the base, narrowing away from it.
        dx, dy = x - base[0], y - base[1]
        d = min(abs(-math.sin(a) * dx + math.cos(a) * dy) if math.cos(a) * dx + math.sin(a) * dy > 0 else 9.0
                for a in veins)
        g *= 1.0 - 0.6 * math.exp(-((d / 0.06) ** 2))
        img.putpixel((i, j), int(round(255 * min(1.0, g))))
img.save(os.path.join(os.path.dirname(os.path.abspath(__file__)), "cabbage-growth.png"), optimize=True)
