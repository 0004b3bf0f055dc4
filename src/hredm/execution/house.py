"""The house: an occupancy grid in ROS ``map_server`` format (PGM + YAML) and the named places in it.

A map file is the YAML that ``map_server`` reads (``image``, ``resolution``, ``origin``, ``negate``,
``occupied_thresh``, ``free_thresh``, ``mode``); a places file names poses in the map frame. The shipped house is
``maps/house.yaml`` with ``maps/house_places.yaml``; a user loads their own (for instance from their robot's SLAM)
with the same files. Both are validated on load, with messages naming the file and the field.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from importlib import resources
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from hredm.errors import ConfigError, DataFileError

_MAP_KEYS = ("image", "resolution", "origin")


@dataclass(frozen=True)
class Pose:
    """A pose in the map frame: metres and radians (yaw counter-clockwise from +x)."""

    x: float
    y: float
    yaw: float = 0.0

    def distance(self, other: Pose) -> float:
        return math.hypot(self.x - other.x, self.y - other.y)

    def as_dict(self) -> dict[str, float]:
        return {"x": round(self.x, 3), "y": round(self.y, 3), "yaw": round(self.yaw, 3)}


@dataclass(frozen=True)
class Place:
    """A named pose: where the robot goes for an activity."""

    name: str
    pose: Pose
    description: str = ""


@dataclass
class OccupancyMap:
    """An occupancy grid: ``occupied`` and ``free`` boolean arrays, row 0 at the top (largest y), as map_server.

    Cells that are neither (unknown) are not traversable.
    """

    occupied: np.ndarray
    free: np.ndarray
    resolution: float
    origin: tuple[float, float]
    path: Path | None = None
    _clearance: np.ndarray | None = field(default=None, repr=False)

    @property
    def shape(self) -> tuple[int, int]:
        return self.occupied.shape

    @property
    def size_m(self) -> tuple[float, float]:
        """Width and height in metres."""
        return self.shape[1] * self.resolution, self.shape[0] * self.resolution

    def to_cell(self, x: float, y: float) -> tuple[int, int]:
        """(row, col) of the cell holding map point (x, y)."""
        col = math.floor((x - self.origin[0]) / self.resolution)
        row = self.shape[0] - 1 - math.floor((y - self.origin[1]) / self.resolution)
        return row, col

    def to_world(self, row: int, col: int) -> tuple[float, float]:
        """The centre of a cell in map coordinates."""
        x = self.origin[0] + (col + 0.5) * self.resolution
        y = self.origin[1] + (self.shape[0] - 1 - row + 0.5) * self.resolution
        return x, y

    def contains(self, x: float, y: float) -> bool:
        row, col = self.to_cell(x, y)
        return 0 <= row < self.shape[0] and 0 <= col < self.shape[1]

    @property
    def clearance(self) -> np.ndarray:
        """Per cell, the distance in metres to the nearest cell that is not free (map edges count as walls)."""
        if self._clearance is None:
            import cv2

            padded = np.pad(self.free, 1, constant_values=False).astype(np.uint8)
            distance = cv2.distanceTransform(padded, cv2.DIST_L2, cv2.DIST_MASK_PRECISE)[1:-1, 1:-1]
            self._clearance = distance.astype(np.float64) * self.resolution
        return self._clearance

    def clearance_at(self, x: float, y: float) -> float:
        """Distance to the nearest obstacle from (x, y); 0 outside the map."""
        if not self.contains(x, y):
            return 0.0
        row, col = self.to_cell(x, y)
        return float(self.clearance[row, col])


@dataclass(frozen=True)
class House:
    """A map and its places."""

    map: OccupancyMap
    places: dict[str, Place]
    frame_id: str = "map"
    places_path: Path | None = None

    def place(self, name: str) -> Place:
        """The place called ``name``.

        Raises:
            ConfigError: If there is no such place.
        """
        try:
            return self.places[name]
        except KeyError:
            raise ConfigError(f"unknown place {name!r}; expected one of {', '.join(self.places)}") from None


def load_map(path: str | Path) -> OccupancyMap:
    """Read a ``map_server`` YAML and its image (PGM, PNG; as map_server, trinary mode).

    Raises:
        DataFileError: If the YAML or image is missing, malformed or inconsistent.
    """
    path = Path(path)
    meta = _read_yaml(path, "map")
    for key in _MAP_KEYS:
        if key not in meta:
            raise DataFileError(path, f"field {key!r} is missing; a map_server map needs {', '.join(_MAP_KEYS)}")
    resolution = _number(path, meta, "resolution", minimum=1e-4)
    origin = meta["origin"]
    if not (isinstance(origin, list) and len(origin) == 3 and all(isinstance(v, int | float) for v in origin)):
        raise DataFileError(path, f"field 'origin': expected [x, y, yaw] in metres and radians, got {origin!r}")
    if origin[2] != 0:
        raise DataFileError(path, f"field 'origin': a rotated map (yaw {origin[2]}) is not supported; expected 0")
    occupied_thresh = _number(path, meta, "occupied_thresh", default=0.65, minimum=0.0, maximum=1.0)
    free_thresh = _number(path, meta, "free_thresh", default=0.196, minimum=0.0, maximum=1.0)
    if free_thresh >= occupied_thresh:
        raise DataFileError(path, f"free_thresh {free_thresh} must be below occupied_thresh {occupied_thresh}")
    if meta.get("mode", "trinary") != "trinary":
        raise DataFileError(path, f"field 'mode': only 'trinary' is supported, got {meta.get('mode')!r}")
    image_path = path.parent / str(meta["image"])
    pixels = _read_image(path, image_path)
    occupancy = pixels / 255.0 if meta.get("negate", 0) else (255 - pixels) / 255.0
    free = occupancy < free_thresh
    if not free.any():
        raise DataFileError(image_path, "the map has no free cell")
    return OccupancyMap(occupancy > occupied_thresh, free, resolution, (float(origin[0]), float(origin[1])), path)


def load_places(path: str | Path, occupancy: OccupancyMap, clearance: float = 0.0) -> tuple[dict[str, Place], str]:
    """Read a places file and check that every place is inside the map, on free ground with ``clearance`` metres.

    Returns:
        The places by name and the frame id.

    Raises:
        DataFileError: If the file is malformed or a place is outside the map or too close to a wall.
    """
    path = Path(path)
    data = _read_yaml(path, "places")
    items = data.get("places")
    if not isinstance(items, dict) or not items:
        raise DataFileError(path, "field 'places': expected a mapping of place names to {x, y, yaw}")
    places = {}
    for name, item in items.items():
        where = f"places.{name}"
        if not isinstance(item, dict):
            raise DataFileError(path, f"field {where!r}: expected a mapping with x, y and yaw")
        x, y = _number(path, item, "x", where=where), _number(path, item, "y", where=where)
        pose = Pose(x, y, _number(path, item, "yaw", where=where, default=0.0))
        if not occupancy.contains(pose.x, pose.y):
            width, height = occupancy.size_m
            raise DataFileError(
                path, f"place {name!r} at ({pose.x}, {pose.y}) is outside the map (0..{width:g} x 0..{height:g} m)"
            )
        room = occupancy.clearance_at(pose.x, pose.y)
        if room <= clearance:
            what = "inside a wall or unknown space" if room == 0 else f"{room:.2f} m from a wall"
            raise DataFileError(
                path, f"place {name!r} at ({pose.x}, {pose.y}) is {what}; the robot needs {clearance:.2f} m"
            )
        places[str(name)] = Place(str(name), pose, str(item.get("description") or ""))
    return places, str(data.get("frame_id") or "map")


def load_house(
    map_path: str | Path | None = None, places_path: str | Path | None = None, clearance: float = 0.25
) -> House:
    """The shipped house, or a map and places of your own (both validated; see :func:`load_map`)."""
    with resources.as_file(resources.files("hredm.execution") / "maps") as shipped:
        map_file = Path(map_path) if map_path else shipped / "house.yaml"
        places_file = Path(places_path) if places_path else shipped / "house_places.yaml"
        occupancy = load_map(map_file)
        places, frame_id = load_places(places_file, occupancy, clearance)
    return House(occupancy, places, frame_id, places_file)


def _read_yaml(path: Path, what: str) -> dict[str, Any]:
    if not path.is_file():
        raise DataFileError(path, f"{what} file not found")
    try:
        data = yaml.safe_load(path.read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError, yaml.YAMLError) as exc:
        raise DataFileError(path, f"cannot read the {what} file: {exc}") from exc
    if not isinstance(data, dict):
        raise DataFileError(path, f"expected a YAML mapping, got {type(data).__name__}")
    return data


def _read_image(map_path: Path, image_path: Path) -> np.ndarray:
    from PIL import Image, UnidentifiedImageError

    if not image_path.is_file():
        raise DataFileError(map_path, f"field 'image': {image_path} not found")
    try:
        with Image.open(image_path) as image:
            return np.asarray(image.convert("L"), dtype=np.float64)
    except (OSError, UnidentifiedImageError) as exc:
        raise DataFileError(image_path, f"not a readable map image: {exc}") from exc


def _number(
    path: Path,
    data: dict[str, Any],
    key: str,
    *,
    where: str = "",
    default: float | None = None,
    minimum: float | None = None,
    maximum: float | None = None,
) -> float:
    name = f"{where}.{key}" if where else key
    value = data.get(key, default)
    if isinstance(value, bool) or not isinstance(value, int | float) or not math.isfinite(value):
        raise DataFileError(path, f"field {name!r}: expected a number, got {value!r}")
    if (minimum is not None and value < minimum) or (maximum is not None and value > maximum):
        raise DataFileError(path, f"field {name!r}: expected a number in [{minimum}, {maximum}], got {value}")
    return float(value)
