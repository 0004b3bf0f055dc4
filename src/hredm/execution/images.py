"""A robot camera's images: ``sensor_msgs/msg/CompressedImage`` and ``sensor_msgs/msg/Image`` from CDR to RGB, and
back (for the simulated robot and the tests).

**CompressedImage** (image_transport's ``…/compressed`` topics): JPEG or PNG, its ``format`` read as
compressed_image_transport writes it, ``ORIG_PIXFMT; CODEC compressed [COMPRESSED_PIXFMT]`` (``"rgb8; jpeg
compressed bgr8"``, ``"mono8; png compressed "``), or a bare codec (``"jpeg"``, ``"png"``), or empty (JPEG, as the
message's own comment says). compressed_image_transport encodes colour images from a ``bgr8`` matrix, so the file's
colours are true; a ``COMPRESSED_PIXFMT`` of ``rgb8``/``rgb16`` means the file was written from an RGB matrix as if it
were BGR, and its red and blue are swapped back (as compressed_image_transport's own subscriber does). The data must
be the codec the format names (its magic bytes). ``compressedDepth``, TIFF and other codecs are unknown encodings.

**Image** (raw): ``rgb8``, ``bgr8`` or ``mono8``, rows of ``step`` bytes (``step`` ≥ width × channels: a row may be
padded), the data exactly ``step × height`` bytes; ``is_bigendian`` means nothing for 8-bit channels.

A frame that cannot be used raises :class:`BadFrame` with one of :data:`REASONS` (and a detail for the log): the
caller counts and drops it. The pixel limit is checked before anything is decoded (from the JPEG or PNG header,
or from ``width × height``).
"""

from __future__ import annotations

import io
from dataclasses import dataclass
from typing import Any

import numpy as np

from hredm.execution import messages
from hredm.execution.messages import COMPRESSED_IMAGE, IMAGE, Stamp

REASONS = ("malformed", "encoding", "size", "corrupt", "too_large", "out_of_order")
"""Why a frame was dropped: not a message of its type (``malformed``), an encoding or format hredm cannot read
(``encoding``), a size that does not match (``size``: ``step × height`` bytes, ``step`` ≥ width × channels, at least
8×8 pixels), an image that does not decode (``corrupt``), more pixels than the limit (``too_large``), or a stamp
before the last frame's (``out_of_order``, decided by the receiver's clock rule)."""
RAW_ENCODINGS = {"rgb8": 3, "bgr8": 3, "mono8": 1}
"""The raw encodings read, with their channels (``sensor_msgs/image_encodings.hpp``'s names)."""
CODECS = ("jpeg", "png")
COMPRESSED_PIXFMTS = ("bgr8", "rgb8", "bgr16", "rgb16", "mono8", "mono16")
MIN_SIDE = 8  # the smallest frame the perception layer takes (``perception.sources.as_rgb``)
_MAGIC = {"jpeg": b"\xff\xd8\xff", "png": b"\x89PNG\r\n\x1a\n"}
_OVERHEAD = 64 * 1024  # a message's bytes besides its pixels, at most: header, frame id, format, lengths


class BadFrame(ValueError):
    """A camera message that cannot be used: ``reason`` is one of :data:`REASONS`, ``detail`` says more."""

    def __init__(self, reason: str, detail: str) -> None:
        super().__init__(f"{reason}: {detail}")
        self.reason, self.detail = reason, detail


@dataclass(frozen=True)
class CameraImage:
    """One camera frame, decoded.

    Attributes:
        image: RGB, uint8, ``H×W×3``.
        stamp: The header's stamp (acquisition time, by the robot's clock; zero when the robot sets none).
        frame_id: The camera's optical frame.
        jpeg: The JPEG as it came (a CompressedImage of JPEG), else ``None``.
    """

    image: np.ndarray
    stamp: Stamp
    frame_id: str
    jpeg: bytes | None = None


def max_message_bytes(max_pixels: int) -> int:
    """The largest camera message worth decoding under a pixel limit (four bytes a pixel and the header): a
    larger one is ``too_large`` before its CDR is read."""
    return 4 * max_pixels + _OVERHEAD


def parse_format(text: str) -> tuple[str, bool]:
    """A CompressedImage's codec (``jpeg`` or ``png``) and whether its file holds red and blue swapped.

    Raises:
        BadFrame: ``encoding`` for a format hredm cannot read.
    """
    shown = text[:60]
    if ";" not in text:
        codec = text.strip().lower() or "jpeg"  # empty: JPEG, as CompressedImage.msg says
        codec = "jpeg" if codec == "jpg" else codec
        if codec not in CODECS:
            raise BadFrame("encoding", f"format {shown!r}: expected jpeg or png")
        return codec, False
    original, rest = text.split(";", 1)
    words = rest.split()
    if not original.strip() or not words:
        raise BadFrame("encoding", f"format {shown!r}: expected 'PIXFMT; CODEC compressed [PIXFMT]'")
    if words[0] == "compressedDepth":
        raise BadFrame("encoding", f"format {shown!r}: a depth image (compressedDepth), not a camera's picture")
    codec = words[0].lower()
    if codec not in CODECS or len(words) < 2 or words[1] != "compressed" or len(words) > 3:
        raise BadFrame("encoding", f"format {shown!r}: expected 'PIXFMT; jpeg|png compressed [PIXFMT]'")
    packed = words[2] if len(words) == 3 else ""
    if packed and packed not in COMPRESSED_PIXFMTS:
        raise BadFrame("encoding", f"format {shown!r}: compressed pixel format {packed!r} is unknown")
    return codec, packed.startswith("rgb")


def decode_compressed(data: bytes, max_pixels: int | None = None) -> CameraImage:
    """A ``sensor_msgs/msg/CompressedImage`` message (CDR) as an RGB frame.

    Raises:
        BadFrame: Why it cannot be used.
    """
    if max_pixels is not None and len(data) > max_message_bytes(max_pixels):
        raise BadFrame("too_large", f"a message of {len(data)} bytes, over the limit of {max_pixels} pixels")
    message = _decode(data, COMPRESSED_IMAGE)
    codec, swapped = parse_format(str(message.format))
    body = np.asarray(message.data, dtype=np.uint8).tobytes()
    if not body.startswith(_MAGIC[codec]):
        raise BadFrame("corrupt", f"the data is not a {codec.upper()} file (format {str(message.format)[:60]!r})")
    image = _decode_file(body, codec, max_pixels)
    if swapped:
        image = np.ascontiguousarray(image[:, :, ::-1])
    return CameraImage(
        image, Stamp.of(message.header.stamp), str(message.header.frame_id), body if codec == "jpeg" else None
    )


def _decode_file(body: bytes, codec: str, max_pixels: int | None) -> np.ndarray:
    from PIL import Image, UnidentifiedImageError

    try:
        with Image.open(io.BytesIO(body), formats=["JPEG" if codec == "jpeg" else "PNG"]) as picture:
            width, height = picture.size
            if max_pixels is not None and width * height > max_pixels:
                raise BadFrame("too_large", f"a {width}×{height} image, over the limit of {max_pixels} pixels")
            if width < MIN_SIDE or height < MIN_SIDE:
                raise BadFrame("size", f"a {width}×{height} image: at least {MIN_SIDE}×{MIN_SIDE} pixels")
            if picture.mode == "I;16":  # a 16-bit PNG (mono16): its high byte
                return np.repeat((np.asarray(picture, dtype=np.uint16) >> 8).astype(np.uint8)[:, :, None], 3, axis=2)
            return np.asarray(picture.convert("RGB"))
    except BadFrame:
        raise
    except Image.DecompressionBombError:
        raise BadFrame("too_large", "an image over Pillow's pixel limit") from None
    except (OSError, UnidentifiedImageError, ValueError, SyntaxError) as exc:  # what Pillow raises on bad data
        raise BadFrame(
            "corrupt", f"the {codec.upper()} data does not decode ({type(exc).__name__}: {str(exc)[:80]})"
        ) from None


def decode_raw(data: bytes, max_pixels: int | None = None) -> CameraImage:
    """A ``sensor_msgs/msg/Image`` message (CDR) as an RGB frame.

    Raises:
        BadFrame: Why it cannot be used.
    """
    if max_pixels is not None and len(data) > max_message_bytes(max_pixels):
        raise BadFrame("too_large", f"a message of {len(data)} bytes, over the limit of {max_pixels} pixels")
    message = _decode(data, IMAGE)
    encoding, width, height, step = str(message.encoding), int(message.width), int(message.height), int(message.step)
    channels = RAW_ENCODINGS.get(encoding)
    if channels is None:
        raise BadFrame("encoding", f"encoding {encoding[:40]!r}: expected one of {', '.join(RAW_ENCODINGS)}")
    if max_pixels is not None and width * height > max_pixels:
        raise BadFrame("too_large", f"a {width}×{height} image, over the limit of {max_pixels} pixels")
    if width < MIN_SIDE or height < MIN_SIDE:
        raise BadFrame("size", f"a {width}×{height} image: at least {MIN_SIDE}×{MIN_SIDE} pixels")
    if step < width * channels:
        raise BadFrame("size", f"step {step} is shorter than a row of {width} {encoding} pixels ({width * channels})")
    pixels = np.asarray(message.data, dtype=np.uint8)
    if pixels.size != step * height:
        raise BadFrame("size", f"{pixels.size} bytes of data, not step × height = {step} × {height} = {step * height}")
    rows = pixels.reshape(height, step)[:, : width * channels].reshape(height, width, channels)
    if encoding == "mono8":
        image = np.repeat(rows, 3, axis=2)
    elif encoding == "bgr8":
        image = np.ascontiguousarray(rows[:, :, ::-1])
    else:
        image = np.ascontiguousarray(rows)
    return CameraImage(image, Stamp.of(message.header.stamp), str(message.header.frame_id))


def decode_camera(data: bytes, type_name: str, max_pixels: int | None = None) -> CameraImage:
    """A camera message of ``type_name`` (:data:`~hredm.execution.messages.COMPRESSED_IMAGE` or ``IMAGE``).

    Raises:
        BadFrame: Why it cannot be used.
    """
    if type_name == COMPRESSED_IMAGE:
        return decode_compressed(data, max_pixels)
    return decode_raw(data, max_pixels)


def _decode(data: bytes, type_name: str) -> Any:
    try:
        return messages.decode(data, type_name)
    except ValueError as exc:
        raise BadFrame("malformed", str(exc)) from None


# -- writing (the simulated robot, the tests) -------------------------------------------------------------------


def encode_file(rgb: np.ndarray, codec: str = "jpeg", quality: int = 80) -> bytes:
    """An RGB (or gray) frame as a JPEG or PNG file, as compressed_image_transport writes it (OpenCV, from BGR)."""
    import cv2

    array = np.asarray(rgb, dtype=np.uint8)
    picture = array if array.ndim == 2 else cv2.cvtColor(array, cv2.COLOR_RGB2BGR)
    if codec == "jpeg":
        ok, data = cv2.imencode(".jpg", picture, [cv2.IMWRITE_JPEG_QUALITY, int(quality)])
    elif codec == "png":
        ok, data = cv2.imencode(".png", picture)
    else:
        raise ValueError(f"codec {codec!r}: expected jpeg or png")
    if not ok:
        raise ValueError("OpenCV could not encode the frame")
    return bytes(data)


def compressed_image(
    body: bytes, stamp: Stamp, format: str = "rgb8; jpeg compressed bgr8", frame_id: str = "camera"
) -> bytes:
    """A ``sensor_msgs/msg/CompressedImage`` (CDR) carrying an encoded file ``body``, in ``format``."""
    types = messages.typestore().types
    message = types[COMPRESSED_IMAGE](
        header=messages.header(stamp, frame_id), format=format, data=np.frombuffer(body, dtype=np.uint8)
    )
    return messages.encode(message)


def raw_image(
    image: np.ndarray, stamp: Stamp, encoding: str = "rgb8", frame_id: str = "camera", padding: int = 0
) -> bytes:
    """A ``sensor_msgs/msg/Image`` (CDR) of an RGB frame (``rgb8``, ``bgr8``) or a gray one (``mono8``), each row
    followed by ``padding`` bytes (``step`` = width × channels + padding)."""
    array = np.asarray(image, dtype=np.uint8)
    if encoding == "mono8":
        array = array if array.ndim == 2 else array.mean(axis=2).astype(np.uint8)
        array = array[:, :, None]
    elif encoding == "bgr8":
        array = array[:, :, ::-1]
    elif encoding != "rgb8":
        raise ValueError(f"encoding {encoding!r}: expected one of {', '.join(RAW_ENCODINGS)}")
    height, width, channels = array.shape
    rows = np.zeros((height, width * channels + padding), dtype=np.uint8)
    rows[:, : width * channels] = array.reshape(height, width * channels)
    types = messages.typestore().types
    message = types[IMAGE](
        header=messages.header(stamp, frame_id),
        height=height,
        width=width,
        encoding=encoding,
        is_bigendian=0,
        step=width * channels + padding,
        data=rows.reshape(-1),
    )
    return messages.encode(message)
