import numpy as np
import pytest
from PIL import Image

from hredm.errors import ConfigError, DataFileError
from hredm.perception.sources import (
    FolderSource,
    ImageSource,
    PushSource,
    SourceError,
    VideoSource,
    as_rgb,
    decode_image,
    open_source,
)


@pytest.mark.parametrize(
    ("array", "shape"),
    [
        (np.zeros((20, 30), np.uint8), (20, 30, 3)),
        (np.zeros((20, 30, 1), np.uint8), (20, 30, 3)),
        (np.zeros((20, 30, 4), np.uint8), (20, 30, 3)),
        (np.ones((20, 30, 3), np.float32), (20, 30, 3)),
    ],
)
def test_unusual_frames_become_rgb(array, shape):
    rgb = as_rgb(array)
    assert rgb.shape == shape and rgb.dtype == np.uint8


@pytest.mark.parametrize(
    "array", [np.zeros((5,)), np.zeros((20, 30, 2)), np.zeros((4, 4, 3)), np.array([["a"] * 9] * 9)]
)
def test_bad_frames_are_clear_errors(array):
    with pytest.raises(ConfigError, match="a frame must"):
        as_rgb(array)


def test_decode_bad_bytes():
    with pytest.raises(DataFileError, match="not a readable image"):
        decode_image(b"\xff\xd8 broken jpeg", "upload")


def test_folder_reports_and_skips_corrupt_images(tmp_path):
    Image.fromarray(np.zeros((40, 50, 3), np.uint8)).save(tmp_path / "a.png")
    (tmp_path / "b.jpg").write_bytes(b"not a jpeg")
    Image.fromarray(np.zeros((30, 30), np.uint8)).save(tmp_path / "c.png")
    (tmp_path / "notes.txt").write_text("ignored: not an image name")
    source = FolderSource(tmp_path)
    frames = list(source)
    assert [f.source for f in frames] == ["a.png", "c.png"] and source.independent
    assert source.skipped and source.skipped[0][0] == "b.jpg" and "not a readable image" in source.skipped[0][1]


def test_image_and_video_sources(tmp_path):
    import cv2

    Image.fromarray(np.full((40, 50, 3), 9, np.uint8)).save(tmp_path / "one.png")
    assert [f.image.shape for f in ImageSource(tmp_path / "one.png")] == [(40, 50, 3)]
    writer = cv2.VideoWriter(str(tmp_path / "v.avi"), cv2.VideoWriter_fourcc(*"MJPG"), 10, (64, 48))
    for i in range(5):
        writer.write(np.full((48, 64, 3), i * 40, np.uint8))
    writer.release()
    with VideoSource(tmp_path / "v.avi") as video:
        frames = list(video)
    assert len(frames) == 5 and frames[1].timestamp == pytest.approx(0.1) and frames[0].image.shape == (48, 64, 3)


def test_bad_sources(tmp_path):
    (tmp_path / "fake.mp4").write_text("not a video")
    with pytest.raises(DataFileError, match="not a readable video"):
        open_source(str(tmp_path / "fake.mp4"))
    with pytest.raises(DataFileError, match="no such file or folder"):
        open_source(str(tmp_path / "missing.mp4"))
    (tmp_path / "empty").mkdir()
    with pytest.raises(DataFileError, match="no image files"):
        open_source(str(tmp_path / "empty"))
    with pytest.raises(SourceError, match="no camera at index 57"):
        open_source("57")


def test_push_source_keeps_the_newest_frames():
    source = PushSource(maxsize=2)
    for value in range(4):
        source.push(np.full((10, 10), value, np.uint8))
    encoded = Image.fromarray(np.full((12, 12, 3), 200, np.uint8))
    import io

    buffer = io.BytesIO()
    encoded.save(buffer, format="JPEG")
    with pytest.raises(ConfigError):
        source.push(np.zeros((3,)))
    frames = []
    source.finish()
    frames = [int(f.image[0, 0, 0]) for f in source]
    assert frames == [2, 3]
    assert PushSource().push(buffer.getvalue()).image.shape == (12, 12, 3)


class FakeCapture:
    """Stands in for cv2.VideoCapture (no camera exists here): delivers ``frames`` reads, then fails for good."""

    opened = 0

    def __init__(self, index, frames=3):
        FakeCapture.opened += 1
        self.left = frames if FakeCapture.opened == 1 else 0

    def isOpened(self):
        return True

    def read(self):
        if self.left <= 0:
            return False, None
        self.left -= 1
        return True, np.zeros((48, 64, 3), np.uint8)

    def release(self):
        pass


def test_camera_that_disconnects_retries_with_backoff_then_stops_cleanly(monkeypatch):
    import cv2

    from hredm.perception.sources import CameraSource

    FakeCapture.opened = 0
    sleeps = []
    monkeypatch.setattr(cv2, "VideoCapture", FakeCapture)
    monkeypatch.setattr("hredm.perception.sources.time.sleep", sleeps.append)
    camera = CameraSource(0, retries=3, backoff=0.5)
    frames = list(camera)
    assert len(frames) == 3 and frames[0].image.shape == (48, 64, 3)
    assert sleeps == [0.5, 1.0, 2.0]
    assert camera.stopped_reason == "camera 0 disconnected; gave up after 3 retries"
