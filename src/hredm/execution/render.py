"""Pictures of the house as in Fig. 10: map, places, robot, planned and travelled paths, the decision's label.

:class:`EpisodeRecorder` samples a simulated robot every ``every`` simulated seconds; :meth:`~EpisodeRecorder.save`
writes the frames as an animated GIF (Pillow) and the last one as a PNG.
"""

from __future__ import annotations

import io
import math
from pathlib import Path
from typing import Any

import numpy as np

from hredm.execution.house import House
from hredm.execution.robot import SimulatedRobot
from hredm.files import atomic_write_bytes
from hredm.plotting import pyplot


class EpisodeRecorder:
    """Frames of one episode.

    Args:
        house: The map and places to draw.
        robot: The robot to follow.
        every: Simulated seconds between frames.
        width_px: Width of a frame in pixels.
    """

    def __init__(self, house: House, robot: SimulatedRobot, every: float = 0.5, width_px: int = 720) -> None:
        self.house, self.robot, self.every = house, robot, every
        self.frames: list[np.ndarray] = []
        self.label = ""
        self._last = -math.inf
        self._figure = self._draw_house(width_px)

    def capture(self, label: str | None = None, force: bool = False) -> None:
        """Add a frame if ``every`` seconds have passed since the last one (or ``force``)."""
        if label is not None:
            self.label = label
        if not force and self.robot.clock - self._last < self.every:
            return
        self._last = self.robot.clock
        fig, artists = self._figure
        robot = self.robot
        plan = np.array(robot.plan) if robot.plan else np.empty((0, 2))
        trail = np.array(robot.trail)
        artists["plan"].set_data(plan[:, 0], plan[:, 1])
        artists["trail"].set_data(trail[:, 0], trail[:, 1])
        artists["body"].center = (robot.pose.x, robot.pose.y)
        heading = (robot.pose.x + 0.3 * math.cos(robot.pose.yaw), robot.pose.y + 0.3 * math.sin(robot.pose.yaw))
        artists["heading"].set_data([robot.pose.x, heading[0]], [robot.pose.y, heading[1]])
        artists["title"].set_text(f"{self.label}    t = {robot.clock:5.1f} s")
        fig.canvas.draw()
        self.frames.append(np.asarray(fig.canvas.buffer_rgba())[:, :, :3].copy())

    def save(self, gif: str | Path, png: str | Path | None = None, frame_ms: int = 100) -> Path:
        """Write the animated GIF (and the last frame as PNG); both atomically."""
        from PIL import Image

        if not self.frames:
            self.capture(force=True)
        images = [Image.fromarray(f).quantize(colors=64, method=Image.Quantize.MEDIANCUT) for f in self.frames]
        buffer = io.BytesIO()
        images[0].save(buffer, format="GIF", save_all=True, append_images=images[1:], duration=frame_ms, loop=0)
        atomic_write_bytes(gif, buffer.getvalue())
        if png is not None:
            buffer = io.BytesIO()
            Image.fromarray(self.frames[-1]).save(buffer, format="PNG")
            atomic_write_bytes(png, buffer.getvalue())
        return Path(gif)

    def save_frames(self, folder: str | Path) -> list[Path]:
        """Every frame as ``frame-0001.png``, ... in ``folder`` (each written atomically)."""
        from PIL import Image

        paths = []
        for n, frame in enumerate(self.frames, start=1):
            buffer = io.BytesIO()
            Image.fromarray(frame).save(buffer, format="PNG")
            paths.append(atomic_write_bytes(Path(folder) / f"frame-{n:04d}.png", buffer.getvalue()))
        return paths

    def close(self) -> None:
        pyplot().close(self._figure[0])

    def _draw_house(self, width_px: int) -> tuple[Any, dict[str, Any]]:
        plt = pyplot()
        grid = self.house.map
        width, height = grid.size_m
        dpi = 100
        fig, ax = plt.subplots(figsize=(width_px / dpi, width_px / dpi * height / width + 0.5), dpi=dpi)
        shade = np.where(grid.occupied, 0.15, np.where(grid.free, 1.0, 0.7))
        x0, y0 = grid.origin
        ax.imshow(shade, cmap="gray", vmin=0, vmax=1, extent=(x0, x0 + width, y0, y0 + height), interpolation="nearest")
        for place in self.house.places.values():
            ax.plot(place.pose.x, place.pose.y, marker="o", color="tab:blue", markersize=4)
            ax.annotate(
                place.name.replace("_", " "),
                (place.pose.x, place.pose.y),
                xytext=(4, 4),
                textcoords="offset points",
                fontsize=7,
                color="tab:blue",
            )
        artists = {
            "plan": ax.plot([], [], "--", color="tab:orange", linewidth=1.2, label="planned path")[0],
            "trail": ax.plot([], [], "-", color="tab:green", linewidth=2, label="travelled path")[0],
            "body": plt.Circle((0, 0), self.robot.config.planner.robot_radius, color="tab:red", zorder=5),
            "heading": ax.plot([], [], "-", color="black", linewidth=1.5, zorder=6)[0],
            "title": ax.set_title("", fontsize=10, loc="left"),
        }
        ax.add_patch(artists["body"])
        ax.set_xlim(x0, x0 + width)
        ax.set_ylim(y0, y0 + height)
        ax.set_xlabel("x (m)")
        ax.set_ylabel("y (m)")
        ax.legend(loc="lower right", bbox_to_anchor=(1.0, 1.0), ncol=2, fontsize=7, frameon=False)
        fig.tight_layout()
        return fig, artists
