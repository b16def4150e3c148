"""Writes examples/assets/rim-growth.png, the expansion texture of examples/tools/texture.toml.

A 64×64 greyscale image: black in the middle, rising to white toward the rim of the inscribed disk, with eight
brighter lobes around it (the cabbage-leaf idea of Figure 2(f): more expansion at the edge, modulated around it).
Run: python3 examples/assets/make_texture.py
"""
import math
from PIL import Image

N = 64
img = Image.new("L", (N, N))
for j in range(N):
    for i in range(N):
        x = (i + 0.5) / N * 2 - 1
        y = (j + 0.5) / N * 2 - 1
        r = min(1.0, math.hypot(x, y))
        lobes = 0.75 + 0.25 * math.cos(8 * math.atan2(y, x))
        img.putpixel((i, j), int(255 * (r ** 3) * lobes))
img.save("examples/assets/rim-growth.png", optimize=True)
