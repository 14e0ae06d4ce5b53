#!/usr/bin/env python3
"""Contact sheet of a simrig dataset for the README: crops around each part's mask.

    .venv/bin/python scripts/contact-sheet.py DATASET_DIR OUT.jpg [N] [crop|full]
"""
import sys

from PIL import Image

src, out = sys.argv[1], sys.argv[2]
n = int(sys.argv[3]) if len(sys.argv) > 3 else 8
mode = sys.argv[4] if len(sys.argv) > 4 else "crop"
tile = 200
sheet = Image.new("RGB", (tile * 4, tile * ((n + 3) // 4)), "white")
for i in range(n):
    im = Image.open(f"{src}/rgb/{i}.jpg")
    if mode == "crop":
        bb = Image.open(f"{src}/mask/{i}.png").getbbox() or (0, 0, im.width, im.height)
        cx, cy = (bb[0] + bb[2]) // 2, (bb[1] + bb[3]) // 2
        s = max(bb[2] - bb[0], bb[3] - bb[1]) // 2 + 12
        im = im.crop((cx - s, cy - s, cx + s, cy + s))
    else:
        s = min(im.width, im.height)
        im = im.crop(((im.width - s) // 2, (im.height - s) // 2, (im.width + s) // 2, (im.height + s) // 2))
    sheet.paste(im.resize((tile, tile)), ((i % 4) * tile, (i // 4) * tile))
sheet.save(out, quality=88)
