import numpy as np
import pytest
from skimage import data

from hredm.perception.faces import Box, HaarFaceDetector, face_crop, to_gray
from hredm.perception.tracking import FaceTracker, Track, select_target
from tests.perception.videos import astronaut_frames


def test_haar_finds_the_real_face_and_nothing_in_an_empty_frame():
    detector = HaarFaceDetector()
    boxes = detector.detect(to_gray(data.astronaut()))
    assert len(boxes) == 1
    x, y, w, _ = boxes[0].as_list()
    assert 160 < x < 200 and 50 < y < 90 and 80 < w < 120
    assert detector.detect(np.full((480, 640), 127, np.uint8)) == []


def test_crop_is_square_with_margin_and_padded_at_edges():
    gray = np.arange(100 * 120, dtype=np.uint32).reshape(100, 120).astype(np.uint8)
    crop = face_crop(gray, Box(10, 20, 40, 30), margin=0.1)
    assert crop.shape == (48, 48)
    edge = face_crop(gray, Box(-10, -10, 40, 40), margin=0.25)
    assert edge.shape == (60, 60)


def test_iou():
    assert Box(0, 0, 10, 10).iou(Box(0, 0, 10, 10)) == 1.0
    assert Box(0, 0, 10, 10).iou(Box(5, 0, 10, 10)) == pytest.approx(1 / 3)
    assert Box(0, 0, 10, 10).iou(Box(20, 20, 5, 5)) == 0.0


def test_track_id_is_stable_and_survives_occlusion():
    tracker = FaceTracker(HaarFaceDetector(), detect_every=3, max_missed=15)
    frames = astronaut_frames("nod", seconds=1.0)
    blank = np.full_like(to_gray(frames[0]), 100)
    ids = []
    for i, frame in enumerate(frames):
        gray = blank if 12 <= i < 18 else to_gray(frame)  # six frames with the face hidden
        ids.append({t.id for t in tracker.update(gray)})
    assert all(found == {1} for found in ids), ids
    assert tracker.tracks[0].visible


def test_target_rule():
    big, small = Track(1, Box(0, 0, 50, 50)), Track(2, Box(300, 200, 30, 30))
    assert select_target([small, big], (480, 640), None) is big
    assert select_target([small, big], (480, 640), last_target=2) is small
    assert select_target([], (480, 640), 1) is None


def test_an_unknown_cascade_is_a_clear_error():
    from hredm.errors import ConfigError
    from hredm.perception.faces import CascadeStage

    with pytest.raises(ConfigError, match="cannot load the Haar cascade 'sideways'"):
        HaarFaceDetector(stages=(CascadeStage("sideways", 3, 1.1),))
    with pytest.raises(ConfigError, match="at least one cascade stage"):
        HaarFaceDetector(stages=())


def test_the_second_stage_answers_only_when_the_first_finds_nothing():
    from hredm.perception.faces import CascadeStage

    astronaut = to_gray(data.astronaut())
    strict = CascadeStage("frontalface_default", 60, 1.1)  # so many votes that nothing passes
    assert HaarFaceDetector(stages=(strict,)).detect(astronaut) == []
    boxes = HaarFaceDetector(stages=(strict, CascadeStage("frontalface_alt2", 6, 1.1))).detect(astronaut)
    assert len(boxes) == 1


def test_an_angry_observation_says_anger():
    from hredm.emotions import Emotion
    from hredm.perception.observations import EmotionObservation

    observation = EmotionObservation(1, Box(0, 0, 10, 10), {"anger": 0.9}, Emotion.ANGER, 0.9, 0.0, "confident")
    assert observation.to_dict()["emotion"] == "anger" and observation.ros4hri == "angry"


@pytest.mark.parametrize(
    "stage",
    [
        {"angle": 20.0},
        {"angle": -20.0},
        {"mirror": True},
    ],
)
def test_rotated_and_mirrored_stages_give_upright_boxes_on_the_frame(stage):
    import cv2

    from hredm.perception.faces import CascadeStage

    astronaut = to_gray(data.astronaut())
    h, w = astronaut.shape
    view = astronaut
    if stage.get("angle"):  # a head tilted the other way, found by the stage that turns the frame back
        turn = cv2.getRotationMatrix2D((w / 2, h / 2), -stage["angle"], 1.0)
        view = cv2.warpAffine(astronaut, turn, (w, h), borderMode=cv2.BORDER_REPLICATE)
    if stage.get("mirror"):
        view = np.ascontiguousarray(astronaut[:, ::-1])
    (box,) = HaarFaceDetector(stages=(CascadeStage("frontalface_alt2", 6, 1.1, **stage),)).detect(view)
    (upright,) = HaarFaceDetector(stages=(CascadeStage("frontalface_alt2", 6, 1.1),)).detect(astronaut)
    cx, cy = upright.center
    if stage.get("angle"):
        cx, cy = cv2.getRotationMatrix2D((w / 2, h / 2), -stage["angle"], 1.0) @ np.array([cx, cy, 1.0])
    if stage.get("mirror"):
        cx = w - cx
    assert abs(box.center[0] - cx) < 12 and abs(box.center[1] - cy) < 12
