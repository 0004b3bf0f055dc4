"""Draw the shipped house (src/hredm/execution/maps/house.pgm + house.yaml) from its room plan.

The plan is the simulation house of the paper's Fig. 7: one room or corner per activity of the `simulation`
catalog, plus the kitchen and the front door used by the `real` catalog. Run it after changing the plan:

    .venv/bin/python tools/make_house_map.py
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
from PIL import Image

RESOLUTION = 0.05  # metres per cell, as a typical SLAM map
WIDTH_M, HEIGHT_M = 12.0, 8.0
WALL = 0.15
OUT = Path(__file__).resolve().parents[1] / "src" / "hredm" / "execution" / "maps"

# Walls as (x0, y0, x1, y1) in metres; doorways are the gaps between segments.
WALLS = [
    (0.0, 0.0, 12.0, WALL),  # south outer wall ...
    (0.0, 8.0 - WALL, 12.0, 8.0),  # north
    (0.0, 0.0, WALL, 8.0),  # west
    (12.0 - WALL, 0.0, 12.0, 8.0),  # east
    # the wall between the ground row (kitchen | living room | rehabilitation) and the back row of rooms,
    # with a doorway into each back room
    (0.0, 4.0, 1.0, 4.0 + WALL),
    (2.0, 4.0, 4.3, 4.0 + WALL),
    (5.3, 4.0, 7.0, 4.0 + WALL),
    (8.0, 4.0, 10.0, 4.0 + WALL),
    (11.0, 4.0, 12.0, 4.0 + WALL),
    # kitchen | living room, living room | rehabilitation: a doorway each at y 1.5-2.5
    (4.0, 0.0, 4.0 + WALL, 1.5),
    (4.0, 2.5, 4.0 + WALL, 4.0),
    (8.0, 0.0, 8.0 + WALL, 1.5),
    (8.0, 2.5, 8.0 + WALL, 4.0),
    # back row: bathroom | study | counselling corner | assessment station
    (3.0, 4.0, 3.0 + WALL, 8.0),
    (6.5, 4.0, 6.5 + WALL, 8.0),
    (9.0, 4.0, 9.0 + WALL, 8.0),
]
FURNITURE = [
    (1.5, 1.2, 2.6, 1.9),  # dining table
    (0.15, 2.9, 0.75, 3.85),  # kitchen counter
    (5.5, 3.2, 6.8, 3.7),  # sofa
    (10.9, 0.4, 11.7, 1.4),  # parallel bars of the rehabilitation area
    (0.15, 7.1, 0.9, 7.85),  # bathtub
    (4.0, 7.2, 5.4, 7.85),  # desk in the study
    (11.2, 6.9, 11.85, 7.85),  # examination couch
]


def draw() -> np.ndarray:
    rows, cols = round(HEIGHT_M / RESOLUTION), round(WIDTH_M / RESOLUTION)
    image = np.full((rows, cols), 254, np.uint8)  # free
    for x0, y0, x1, y1 in WALLS + FURNITURE:
        c0, c1 = round(x0 / RESOLUTION), round(x1 / RESOLUTION)
        r0, r1 = rows - round(y1 / RESOLUTION), rows - round(y0 / RESOLUTION)  # row 0 is the top (largest y)
        image[r0:r1, c0:c1] = 0
    return image


def main() -> None:
    OUT.mkdir(parents=True, exist_ok=True)
    Image.fromarray(draw()).save(OUT / "house.pgm")
    (OUT / "house.yaml").write_text(
        "# The simulated house (Fig. 7 of the paper), drawn by tools/make_house_map.py; ROS map_server format.\n"
        "image: house.pgm\n"
        f"resolution: {RESOLUTION}\n"
        "origin: [0.0, 0.0, 0.0]\n"
        "negate: 0\n"
        "occupied_thresh: 0.65\n"
        "free_thresh: 0.196\n"
        "mode: trinary\n",
        encoding="utf-8",
    )
    print(f"wrote {OUT / 'house.pgm'} and {OUT / 'house.yaml'}")


if __name__ == "__main__":
    main()
