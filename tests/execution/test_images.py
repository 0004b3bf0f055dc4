"""A robot camera's images from CDR: CompressedImage (JPEG, PNG; ``format`` as compressed_image_transport writes
it) and Image (rgb8, bgr8, mono8, rows padded to ``step``); every bad frame refused with its reason; the interface
files shipped verbatim."""

from pathlib import Path

import numpy as np
import pytest

from hredm.execution import images, messages
from hredm.execution.images import BadFrame, compressed_image, decode_compressed, decode_raw, encode_file, raw_image
from hredm.execution.messages import Stamp

STAMP = Stamp(1_700_000_000, 123_456_789)
SHARED = Path(__file__).resolve().parents[2].parent / "shared" / "ros2_interfaces"


@pytest.fixture(scope="module")
def picture():
    """A 64×48 RGB picture with distinct red, green and blue parts (a swap of red and blue shows)."""
    rng = np.random.default_rng(3)
    image = rng.integers(0, 60, (48, 64, 3), dtype=np.uint8)
    image[:, :20, 0] = 230  # red on the left
    image[:, 22:42, 1] = 230  # green in the middle
    image[:, 44:, 2] = 230  # blue on the right
    return image


def close(a, b, tolerance=12.0):
    return a.shape == b.shape and float(np.abs(a.astype(int) - b.astype(int)).mean()) < tolerance


@pytest.mark.parametrize(
    "format",
    ["rgb8; jpeg compressed bgr8", "bgr8; jpeg compressed bgr8", "jpeg", "JPEG", "jpg", "", "rgb8; jpeg compressed"],
)
def test_a_jpeg_reads_in_its_true_colours_whatever_the_format_says_of_the_original(picture, format):
    frame = decode_compressed(compressed_image(encode_file(picture, "jpeg", 95), STAMP, format, "cam_optical"))
    assert close(frame.image, picture) and frame.image.dtype == np.uint8
    assert (frame.stamp, frame.frame_id) == (STAMP, "cam_optical")
    assert frame.jpeg is not None and frame.jpeg.startswith(b"\xff\xd8")  # kept as it came


def test_a_png_reads_exactly_and_a_mono_one_as_gray(picture):
    frame = decode_compressed(compressed_image(encode_file(picture, "png"), STAMP, "bgr8; png compressed bgr8"))
    assert np.array_equal(frame.image, picture) and frame.jpeg is None
    gray = picture.mean(axis=2).astype(np.uint8)
    mono = decode_compressed(compressed_image(encode_file(gray, "png"), STAMP, "mono8; png compressed "))
    assert np.array_equal(mono.image, np.repeat(gray[:, :, None], 3, axis=2))
    assert np.array_equal(decode_compressed(compressed_image(encode_file(picture, "png"), STAMP, "png")).image, picture)


def test_a_file_written_from_rgb_as_if_bgr_has_red_and_blue_swapped_back(picture):
    # compressed_image_transport's "… compressed rgb8": OpenCV wrote an RGB matrix, taking it for BGR
    swapped = encode_file(picture[:, :, ::-1], "png")
    frame = decode_compressed(compressed_image(swapped, STAMP, "rgb8; png compressed rgb8"))
    assert np.array_equal(frame.image, picture)


@pytest.mark.parametrize("encoding", ["rgb8", "bgr8", "mono8"])
@pytest.mark.parametrize("padding", [0, 5, 64])
def test_raw_images_read_exactly_with_their_rows_padded_to_step(picture, encoding, padding):
    data = raw_image(picture, STAMP, encoding, padding=padding)
    message = messages.decode(data, messages.IMAGE)
    channels = 1 if encoding == "mono8" else 3
    assert message.step == 64 * channels + padding and len(message.data) == message.step * 48
    frame = decode_raw(data)
    expected = picture if encoding != "mono8" else np.repeat(picture.mean(axis=2).astype(np.uint8)[:, :, None], 3, 2)
    assert np.array_equal(frame.image, expected) and frame.image.flags.c_contiguous
    assert frame.stamp == STAMP and images.decode_camera(data, messages.IMAGE).stamp == STAMP


def _raw(picture, **fields):
    """An Image message of ``picture`` (rgb8) with some of its fields replaced."""
    types = messages.typestore().types
    height, width = picture.shape[:2]
    values = {
        "header": messages.header(STAMP, "camera"),
        "height": height,
        "width": width,
        "encoding": "rgb8",
        "is_bigendian": 0,
        "step": width * 3,
        "data": picture.reshape(-1),
    } | fields
    return messages.encode(types[messages.IMAGE](**values))


def reason(call, *args, **kwargs):
    with pytest.raises(BadFrame) as caught:
        call(*args, **kwargs)
    assert caught.value.reason in images.REASONS
    return caught.value.reason


@pytest.mark.parametrize("encoding", ["yuv422", "16UC1", "rgba8", "bayer_rggb8", "RGB8", ""])
def test_an_unknown_raw_encoding_is_refused_as_such(picture, encoding):
    assert reason(decode_raw, _raw(picture, encoding=encoding)) == "encoding"


@pytest.mark.parametrize(
    "format",
    ["h264", "tiff", "rgb8; tiff compressed bgr8", "16UC1; compressedDepth png", "rgb8; jpeg", "; jpeg compressed",
     "rgb8; jpeg compressed yuv", "rgb8; jpeg compressed bgr8 extra", "rgb8 jpeg compressed bgr8"],
)  # fmt: skip
def test_an_unknown_compressed_format_is_refused_as_such(picture, format):
    data = compressed_image(encode_file(picture), STAMP, format)
    assert reason(decode_compressed, data) == "encoding"


def test_a_size_that_does_not_match_step_times_height_is_refused(picture):
    flat = picture.reshape(-1)
    assert reason(decode_raw, _raw(picture, data=flat[:-1])) == "size"  # a byte short
    assert reason(decode_raw, _raw(picture, data=np.concatenate([flat, flat[:3]]))) == "size"  # bytes left over
    assert reason(decode_raw, _raw(picture, step=64 * 3 + 4)) == "size"  # padding said, not sent
    assert reason(decode_raw, _raw(picture, step=64 * 3 - 1, data=flat[: 48 * (64 * 3 - 1)])) == "size"  # short rows
    assert reason(decode_raw, _raw(picture, height=96)) == "size"  # the data of half the rows
    assert reason(decode_raw, _raw(picture[:4, :4], height=4, width=4, step=12)) == "size"  # below 8×8


def test_a_corrupt_or_mislabelled_file_is_refused_as_corrupt(picture):
    jpeg = encode_file(picture)
    assert reason(decode_compressed, compressed_image(jpeg[: len(jpeg) // 2], STAMP)) == "corrupt"  # truncated
    garbage = jpeg[:3] + bytes(np.random.default_rng(0).integers(0, 256, 3000, dtype=np.uint8))
    assert reason(decode_compressed, compressed_image(garbage, STAMP)) == "corrupt"  # a JPEG's magic, then noise
    assert reason(decode_compressed, compressed_image(encode_file(picture, "png"), STAMP, "jpeg")) == "corrupt"
    assert reason(decode_compressed, compressed_image(jpeg, STAMP, "rgb8; png compressed bgr8")) == "corrupt"
    assert reason(decode_compressed, compressed_image(b"", STAMP)) == "corrupt"


def test_more_pixels_than_the_limit_are_refused_before_decoding(picture):
    jpeg = compressed_image(encode_file(picture), STAMP)
    assert decode_compressed(jpeg, max_pixels=64 * 48).image.shape == (48, 64, 3)  # at the limit: taken
    assert reason(decode_compressed, jpeg, max_pixels=64 * 48 - 1) == "too_large"
    png = compressed_image(encode_file(picture, "png"), STAMP, "png")
    assert reason(decode_compressed, png, max_pixels=100) == "too_large"
    assert reason(decode_raw, _raw(picture), max_pixels=64 * 48 - 1) == "too_large"
    # a raw header claiming a huge image is refused on its header, before its (absent) data
    assert reason(decode_raw, _raw(picture, width=100_000, height=100_000), max_pixels=4096 * 4096) == "too_large"
    # a message larger than any frame under the limit is refused before its CDR is read
    assert reason(decode_raw, bytes(images.max_message_bytes(100) + 1), max_pixels=100) == "too_large"


def test_bytes_that_are_no_message_are_malformed(picture):
    assert reason(decode_compressed, b"\x00\x01\x00\x00garbage") == "malformed"
    assert reason(decode_raw, compressed_image(encode_file(picture), STAMP)) == "malformed"  # the other type
    assert reason(decode_raw, _raw(picture)[:-10]) == "malformed"


def test_the_camera_interface_files_are_shipped_verbatim_and_build_the_types():
    from rosbags.typesys import get_types_from_msg

    shipped = messages.INTERFACES
    files = [
        "sensor_msgs/msg/CompressedImage.msg",
        "sensor_msgs/msg/Image.msg",
        "sensor_msgs/image_encodings.hpp",
        "std_msgs/msg/Header.msg",
        "builtin_interfaces/msg/Time.msg",
    ]
    for name in files:
        assert (shipped / name).is_file(), name
        if SHARED.is_dir():
            assert (shipped / name).read_bytes() == (SHARED / name).read_bytes(), name
    store = messages.typestore()
    for name in ("sensor_msgs/msg/CompressedImage", "sensor_msgs/msg/Image"):
        parsed = get_types_from_msg((shipped / f"{name}.msg").read_text(), name)
        assert store.fielddefs[name] == parsed[name]
    # every raw encoding read is one of image_encodings.hpp's names
    names = (shipped / "sensor_msgs/image_encodings.hpp").read_text()
    assert all(f'= "{encoding}";' in names for encoding in images.RAW_ENCODINGS)
