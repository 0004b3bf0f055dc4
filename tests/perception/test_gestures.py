import numpy as np
import pytest

from hredm.perception.gestures import Gesture, GestureConfig, HeadGestureDetector, turning_points
from hredm.perception.pipeline import PerceptionConfig, PerceptionPipeline
from hredm.perception.pose import HeadPose
from hredm.perception.sources import Frame
from hredm.recognition.recognizer import EmotionRecognizer
from tests.perception.videos import FPS, astronaut_frames, head_frames

DETECTORS = ["retinaface", "haar"]


@pytest.fixture(scope="module", params=DETECTORS)
def layer(request, tiny_onnx):
    """The whole layer with each detector (pose gestures with RetinaFace, optical-flow gestures with Haar)."""
    return PerceptionPipeline(EmotionRecognizer(tiny_onnx), config=PerceptionConfig(detector=request.param))


def run(pipeline, frames, name="clip"):
    pipeline.reset()
    events = []
    for i, image in enumerate(frames):
        events += pipeline.process(Frame(image, i / FPS, i, name)).gestures
    return events


@pytest.mark.parametrize("roll", [0.0, 25.0])
@pytest.mark.parametrize(("motion", "gesture"), [("nod", Gesture.NOD), ("shake", Gesture.SHAKE)])
def test_nods_and_shakes_of_a_real_face_are_found_upright_and_tilted(layer, motion, gesture, roll):
    events = run(layer, head_frames(motion, roll=roll))
    assert events and {e.gesture for e in events} == {gesture}
    assert all(0 < e.confidence <= 1 and e.track_id == 1 for e in events)
    assert events[0].gesture.answer is (gesture is Gesture.NOD)


@pytest.mark.parametrize("clip", ["still", "talk", "tilted still", "drift", "slow nod", "tiny nod"])
def test_stillness_talking_drift_and_small_or_slow_moves_give_nothing(layer, clip):
    frames = {
        "still": lambda: head_frames("still"),
        "talk": lambda: head_frames("talk"),
        "tilted still": lambda: head_frames("still", roll=25.0),
        "drift": lambda: astronaut_frames("drift"),
        "slow nod": lambda: head_frames("nod", frequency=0.3),  # looking down, then up, once in 3 s
        "tiny nod": lambda: head_frames("nod", degrees=2.0),
    }[clip]()
    assert run(layer, frames, clip) == []


def test_moving_the_head_without_turning_it_is_a_nod_only_to_optical_flow(tiny_onnx):
    recognizer = EmotionRecognizer(tiny_onnx)
    bob = astronaut_frames("nod")  # the whole picture moved up and down: a bob, not a nod
    assert run(PerceptionPipeline(recognizer, config=PerceptionConfig(detector="retinaface")), bob) == []
    events = run(PerceptionPipeline(recognizer, config=PerceptionConfig(detector="haar")), bob)
    assert events and {e.gesture for e in events} == {Gesture.NOD}


def test_gestures_from_pose_tracks():
    detector = HeadGestureDetector()
    t = [i / 10 for i in range(15)]  # the detector's poses, 10 a second
    nod = [detector.update_pose(1, HeadPose(8 * np.sin(2 * np.pi * 2 * s), 1.0, 0.0), s) for s in t]
    assert {e.gesture for e in nod if e} == {Gesture.NOD}
    shake = [detector.update_pose(2, HeadPose(0.0, 10 * np.sin(2 * np.pi * 2 * s), 0.0), s) for s in t]
    assert {e.gesture for e in shake if e} == {Gesture.SHAKE}
    both = [detector.update_pose(3, HeadPose(8 * np.sin(4 * np.pi * s), 8 * np.cos(4 * np.pi * s), 0), s) for s in t]
    assert not any(both)  # a circle is neither


def test_turning_points():
    t = np.linspace(0, 1.5, 45)
    assert turning_points(10 * np.sin(2 * np.pi * 2 * t), 4) >= 4
    assert turning_points(np.linspace(0, 30, 45), 4) == 0
    assert turning_points(np.random.default_rng(0).normal(0, 0.5, 45), 4) == 0


def test_small_motion_below_amplitude_is_ignored():
    detector = HeadGestureDetector(GestureConfig(min_amplitude=0.1))
    events = [detector.update(1, (0.0, 3 * np.cos(2 * np.pi * 2 * i / FPS)), 100.0, i / FPS) for i in range(60)]
    assert not any(events)
