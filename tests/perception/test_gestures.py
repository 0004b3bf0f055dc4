import numpy as np
import pytest

from hredm.perception.gestures import Gesture, GestureConfig, HeadGestureDetector, turning_points
from hredm.perception.sources import Frame
from tests.perception.videos import FPS, astronaut_frames


def run(pipeline, motion):
    events = []
    for i, image in enumerate(astronaut_frames(motion)):
        events += pipeline.process(Frame(image, i / FPS, i, motion)).gestures
    return events


@pytest.mark.parametrize(("motion", "gesture"), [("nod", Gesture.NOD), ("shake", Gesture.SHAKE)])
def test_nods_and_shakes_of_a_real_face_are_found(pipeline, motion, gesture):
    events = run(pipeline, motion)
    assert events and {e.gesture for e in events} == {gesture}
    assert all(0 < e.confidence <= 1 and e.track_id == 1 for e in events)
    assert events[0].gesture.answer is (gesture is Gesture.NOD)


@pytest.mark.parametrize("motion", ["still", "drift"])
def test_stillness_and_drift_give_nothing(pipeline, motion):
    assert run(pipeline, motion) == []


def test_turning_points():
    t = np.linspace(0, 1.5, 45)
    assert turning_points(10 * np.sin(2 * np.pi * 2 * t), 4) >= 4
    assert turning_points(np.linspace(0, 30, 45), 4) == 0
    assert turning_points(np.random.default_rng(0).normal(0, 0.5, 45), 4) == 0


def test_small_motion_below_amplitude_is_ignored():
    detector = HeadGestureDetector(GestureConfig(min_amplitude=0.1))
    events = [detector.update(1, (0.0, 3 * np.cos(2 * np.pi * 2 * i / FPS)), 100.0, i / FPS) for i in range(60)]
    assert not any(events)
