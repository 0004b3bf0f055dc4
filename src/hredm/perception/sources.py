"""Frame sources behind one small interface: a camera, a video file, an image, a folder of images, pushed frames.

Every source yields :class:`Frame` objects (RGB uint8 ``H×W×3`` with a timestamp in seconds) and is closed with
``close()`` (or used as a context manager). :func:`open_source` picks the source from a command-line string.
"""

from __future__ import annotations

import contextlib
import logging
import queue
import time
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from PIL import Image, UnidentifiedImageError

from hredm.errors import ConfigError, DataFileError, SourceError

log = logging.getLogger(__name__)

IMAGE_SUFFIXES = {".jpg", ".jpeg", ".png", ".bmp", ".gif", ".tif", ".tiff", ".webp", ".pgm", ".ppm"}


@dataclass(frozen=True)
class Frame:
    """One image of a stream.

    Attributes:
        image: RGB, uint8, ``H×W×3``.
        timestamp: Seconds since the source started (video: its own clock; camera: wall clock).
        index: Position in the stream.
        source: Where it came from (the file name for images).
    """

    image: np.ndarray
    timestamp: float
    index: int
    source: str


def as_rgb(image: np.ndarray) -> np.ndarray:
    """Any uint8 frame (gray ``H×W``, ``H×W×1``, RGB or RGBA) as contiguous RGB ``H×W×3``.

    Raises:
        ConfigError: If the array is no image (wrong rank or channel count, empty, not uint8-convertible).
    """
    array = np.asarray(image)
    if array.ndim == 3 and array.shape[2] == 1:
        array = array[:, :, 0]
    if array.ndim == 2:
        array = np.repeat(array[:, :, None], 3, axis=2)
    if array.ndim != 3 or array.shape[2] not in (3, 4) or array.shape[0] < 8 or array.shape[1] < 8:
        raise ConfigError(f"a frame must be H×W, H×W×3 or H×W×4 and at least 8×8 pixels, got shape {array.shape}")
    if array.dtype != np.uint8:
        if array.dtype.kind not in "uif":
            raise ConfigError(f"a frame must hold numbers, got dtype {array.dtype}")
        scale = 255.0 if array.dtype.kind == "f" and float(np.nanmax(array)) <= 1.0 else 1.0
        array = np.clip(np.nan_to_num(array.astype(np.float64) * scale), 0, 255).astype(np.uint8)
    return np.ascontiguousarray(array[:, :, :3])


def decode_image(data: bytes, name: str = "<bytes>", max_pixels: int | None = None) -> np.ndarray:
    """JPEG/PNG bytes as RGB.

    Args:
        max_pixels: Refuse an image of more pixels, read from its header before anything is decoded (a small
            file can decode to hundreds of megabytes); ``None``: Pillow's own limit.

    Raises:
        DataFileError: If the bytes are not a readable image, or one over ``max_pixels``.
    """
    import io

    try:
        with Image.open(io.BytesIO(data)) as image:
            width, height = image.size
            if max_pixels is not None and width * height > max_pixels:
                raise DataFileError(name, f"image of {width}×{height} pixels is over the limit of {max_pixels}")
            return np.asarray(image.convert("RGB"))
    except Image.DecompressionBombError:
        raise DataFileError(name, "image over the pixel limit (a decompression bomb?)") from None
    except (OSError, UnidentifiedImageError, ValueError) as exc:
        raise DataFileError(name, f"not a readable image ({type(exc).__name__})") from None


def read_image(path: Path) -> np.ndarray:
    """An image file as RGB (see :func:`decode_image`)."""
    try:
        data = path.read_bytes()
    except OSError as exc:
        raise DataFileError(path, f"cannot read image ({exc.strerror})") from None
    return decode_image(data, str(path))


class FrameSource:
    """Base of every source: iterate for frames, then ``close()``."""

    name = "source"
    independent = False
    """True where frames are unrelated images (a folder): no smoothing or tracking across them."""

    def __iter__(self) -> Iterator[Frame]:
        raise NotImplementedError

    def close(self) -> None:
        """Release the device or file."""

    def __enter__(self) -> FrameSource:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


class ImageSource(FrameSource):
    """One image file as a one-frame stream."""

    def __init__(self, path: str | Path) -> None:
        self.path = Path(path)
        self.name = self.path.name
        self.image = read_image(self.path)

    def __iter__(self) -> Iterator[Frame]:
        yield Frame(self.image, 0.0, 0, self.path.name)


class FolderSource(FrameSource):
    """Every image of a folder (sorted by name), each on its own; unreadable files are reported and skipped."""

    independent = True

    def __init__(self, path: str | Path) -> None:
        self.path = Path(path)
        self.name = self.path.name
        self.files = sorted(p for p in self.path.iterdir() if p.is_file() and p.suffix.lower() in IMAGE_SUFFIXES)
        if not self.files:
            raise DataFileError(self.path, "no image files in this folder")
        self.skipped: list[tuple[str, str]] = []

    def __iter__(self) -> Iterator[Frame]:
        index = 0
        for path in self.files:
            try:
                image = read_image(path)
            except DataFileError as exc:
                log.warning("skipping %s", exc)
                self.skipped.append((path.name, exc.problem))
                continue
            yield Frame(image, 0.0, index, path.name)
            index += 1


class VideoSource(FrameSource):
    """A video file, with timestamps from its frame rate."""

    def __init__(self, path: str | Path) -> None:
        import cv2

        self.path = Path(path)
        self.name = self.path.name
        if not self.path.is_file():
            raise DataFileError(self.path, "video file not found")
        self.capture = cv2.VideoCapture(str(self.path))
        ok, first = self.capture.read() if self.capture.isOpened() else (False, None)
        if not ok:
            self.capture.release()
            raise DataFileError(self.path, "not a readable video")
        self._first = first
        self.fps = float(self.capture.get(cv2.CAP_PROP_FPS)) or 30.0

    def __iter__(self) -> Iterator[Frame]:
        import cv2

        index, frame = 0, self._first
        while frame is not None:
            yield Frame(cv2.cvtColor(frame, cv2.COLOR_BGR2RGB), index / self.fps, index, self.name)
            ok, frame = self.capture.read()
            frame = frame if ok else None
            index += 1

    def close(self) -> None:
        self.capture.release()


class CameraSource(FrameSource):
    """A webcam by index. A camera that stops delivering is retried with backoff, then the stream ends cleanly.

    Args:
        index: OpenCV device index.
        retries: Reconnection attempts after a failed read before giving up.
        backoff: Seconds before the first retry; doubles each time.
    """

    def __init__(self, index: int, retries: int = 3, backoff: float = 0.5) -> None:
        import cv2

        self.index, self.retries, self.backoff = index, retries, backoff
        self.name = f"camera {index}"
        self.capture = cv2.VideoCapture(index)
        if not self.capture.isOpened():
            self.capture.release()
            raise SourceError(f"no camera at index {index} (is it connected, and free?)")
        self.stopped_reason: str | None = None

    def _reopen(self) -> bool:
        import cv2

        delay = self.backoff
        for attempt in range(1, self.retries + 1):
            log.warning(
                "camera %d stopped delivering frames; retry %d/%d in %.1fs", self.index, attempt, self.retries, delay
            )
            time.sleep(delay)
            self.capture.release()
            self.capture = cv2.VideoCapture(self.index)
            if self.capture.isOpened() and self.capture.read()[0]:
                return True
            delay *= 2
        return False

    def __iter__(self) -> Iterator[Frame]:
        import cv2

        start, index = time.monotonic(), 0
        while True:
            ok, frame = self.capture.read()
            if not ok:
                if self._reopen():
                    continue
                self.stopped_reason = f"camera {self.index} disconnected; gave up after {self.retries} retries"
                log.error(self.stopped_reason)
                return
            yield Frame(cv2.cvtColor(frame, cv2.COLOR_BGR2RGB), time.monotonic() - start, index, self.name)
            index += 1

    def close(self) -> None:
        self.capture.release()


class PushSource(FrameSource):
    """Frames pushed in by the service (numpy arrays or JPEG bytes); iteration ends after :meth:`finish`."""

    def __init__(self, name: str = "pushed", maxsize: int = 8) -> None:
        self.name = name
        self.maxsize = max(1, maxsize)
        self._queue: queue.Queue[Frame | None] = queue.Queue(self.maxsize + 1)  # one slot kept for finish()
        self._index = 0
        self._start = time.monotonic()

    def push(self, frame: np.ndarray | bytes, timestamp: float | None = None) -> Frame:
        """Validate and enqueue a frame; returns it. A full queue drops the oldest frame (stay real-time).

        Raises:
            ConfigError: For an array that is no image. DataFileError: For bytes that are no image.
        """
        image = decode_image(frame, self.name) if isinstance(frame, bytes | bytearray) else as_rgb(frame)
        stamp = time.monotonic() - self._start if timestamp is None else timestamp
        item = Frame(image, stamp, self._index, self.name)
        self._index += 1
        while self._queue.qsize() >= self.maxsize:
            with contextlib.suppress(queue.Empty):
                self._queue.get_nowait()
        self._queue.put_nowait(item)
        return item

    def finish(self) -> None:
        """End the stream after the frames already pushed."""
        self._queue.put(None)

    def __iter__(self) -> Iterator[Frame]:
        while (item := self._queue.get()) is not None:
            yield item


def open_source(spec: str) -> FrameSource:
    """A source from a command-line string: a camera index (``0``), a folder, an image file or a video file.

    Raises:
        SourceError: No camera at that index. DataFileError: A missing or unreadable file or folder.
    """
    if spec.isdigit():
        return CameraSource(int(spec))
    path = Path(spec)
    if path.is_dir():
        return FolderSource(path)
    if not path.exists():
        raise DataFileError(path, "no such file or folder (a source is a camera index, a video, an image or a folder)")
    if path.suffix.lower() in IMAGE_SUFFIXES:
        return ImageSource(path)
    return VideoSource(path)
