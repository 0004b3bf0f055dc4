"""Small maps written to disk, and free loopback ports."""

from __future__ import annotations

import socket
from pathlib import Path

import numpy as np
from PIL import Image


def write_map(folder: Path, grid: np.ndarray, resolution: float = 0.1, name: str = "map", **fields: object) -> Path:
    """``grid`` (True = wall, row 0 at the top) as map_server PGM + YAML; extra YAML fields override."""
    folder.mkdir(parents=True, exist_ok=True)
    Image.fromarray(np.where(grid, 0, 254).astype(np.uint8)).save(folder / f"{name}.pgm")
    meta = {
        "image": f"{name}.pgm",
        "resolution": resolution,
        "origin": "[0.0, 0.0, 0.0]",
        "negate": 0,
        "occupied_thresh": 0.65,
        "free_thresh": 0.196,
        "mode": "trinary",
    } | fields
    text = "".join(f"{k}: {v}\n" for k, v in meta.items() if v is not None)
    (folder / f"{name}.yaml").write_text(text)
    return folder / f"{name}.yaml"


def two_rooms(closed: bool = False) -> np.ndarray:
    """A 6 x 4 m box (0.1 m cells) split by a wall at x = 3 m, with a 1 m doorway unless ``closed``."""
    grid = np.zeros((40, 60), bool)
    grid[[0, -1], :] = grid[:, [0, -1]] = True
    grid[:, 29:31] = True
    if not closed:
        grid[15:25, 29:31] = False
    return grid


def write_places(path: Path, places: dict[str, tuple[float, float]]) -> Path:
    lines = ["places:"] + [f"  {name}: {{x: {x}, y: {y}, yaw: 0.0}}" for name, (x, y) in places.items()]
    path.write_text("\n".join(lines) + "\n")
    return path


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])
