"""``hredm watch`` end to end on a folder of images and on a video made from a real face."""

import json

import numpy as np
import pytest
from PIL import Image
from skimage import data

from tests.perception.videos import head_frames


def test_folder_of_images_json(cli, tiny_onnx, tmp_path):
    folder = tmp_path / "photos"
    folder.mkdir()
    Image.fromarray(data.astronaut()).save(folder / "astronaut.png")
    Image.fromarray(np.full((240, 320, 3), 80, np.uint8)).save(folder / "wall.png")
    (folder / "broken.jpg").write_bytes(b"\xff\xd8 not really")
    result = cli("watch", "--source", folder, "--model", tiny_onnx, "--json")
    assert result.exit_code == 0, result.output
    lines = [json.loads(line) for line in result.stdout.splitlines()]
    assert [line["source"] for line in lines] == ["astronaut.png", "wall.png"]
    face = lines[0]["faces"][0]
    assert set(face) >= {"box", "track_id", "emotion", "confidence", "probabilities"}
    assert lines[1]["faces"] == [] and lines[1]["target"]["emotion"] is None
    assert "skipped broken.jpg: not a readable image" in result.stderr


@pytest.mark.parametrize("detector", ["retinaface", "haar"])
def test_video_with_a_nod_writes_an_annotated_video(cli, tiny_onnx, tmp_path, detector):
    import cv2

    video = tmp_path / "nod.avi"
    writer = cv2.VideoWriter(str(video), cv2.VideoWriter_fourcc(*"MJPG"), 30, (640, 480))
    for frame in head_frames("nod"):
        writer.write(cv2.cvtColor(frame, cv2.COLOR_RGB2BGR))
    writer.release()
    out = tmp_path / "annotated.mp4"
    result = cli("watch", "--source", video, "--model", tiny_onnx, "--json", "--out", out, "--detector", detector)
    assert result.exit_code == 0, result.output
    lines = [json.loads(line) for line in result.stdout.splitlines()]
    assert len(lines) == 60
    gestures = [line["gesture"] for line in lines if "gesture" in line]
    assert gestures and all(g["gesture"] == "nod" and g["answer"] == "yes" for g in gestures)
    with_video = cv2.VideoCapture(str(out))
    assert int(with_video.get(cv2.CAP_PROP_FRAME_COUNT)) == 60
    with_video.release()


def test_bad_sources(cli, tiny_onnx, tmp_path):
    missing = cli("watch", "--source", tmp_path / "nope.mp4", "--model", tiny_onnx)
    assert missing.exit_code == 1 and "no such file or folder" in missing.stderr
    camera = cli("watch", "--source", "57", "--model", tiny_onnx)
    assert (
        camera.exit_code == 1 and camera.stderr.strip() == "error: no camera at index 57 (is it connected, and free?)"
    )
    (tmp_path / "x.png").write_bytes(b"png?")
    bad_out = cli("watch", "--source", tmp_path / "x.png", "--out", tmp_path / "o.gif", "--model", tiny_onnx)
    assert bad_out.exit_code == 1 and "--out must end in" in bad_out.stderr
    unreadable = cli("watch", "--source", tmp_path / "x.png", "--model", tiny_onnx)
    assert unreadable.exit_code == 1 and "not a readable image" in unreadable.stderr
    detector = cli("watch", "--source", "0", "--model", tiny_onnx, "--detector", "yolo")
    assert detector.exit_code == 1
    assert detector.stderr.strip() == "error: unknown face detector 'yolo'; expected one of retinaface, haar"
    narrow = cli("watch", "--source", "0", "--model", tiny_onnx, "--detect-width", "8")  # refused before the camera
    assert narrow.exit_code == 1 and narrow.stderr.strip() == "error: detect width must be at least 32 pixels, got 8"
