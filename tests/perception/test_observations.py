import numpy as np

from hredm.emotions import Emotion
from hredm.perception.faces import Box
from hredm.perception.observations import EmotionObservation, EmotionSmoother
from hredm.perception.sources import Frame


def test_smoothing_window_and_threshold():
    smoother = EmotionSmoother(window=3, threshold=0.5)
    box = Box(0, 0, 10, 10)
    happy, sad = np.array([0, 0.9, 0.1, 0, 0]), np.array([0, 0.1, 0, 0.9, 0])
    first = smoother.update(1, box, happy, 0.0)
    assert first.emotion is Emotion.HAPPINESS and first.certain and first.ros4hri == "happy"
    mixed = smoother.update(1, box, sad, 0.1)  # mean 0.5 / 0.45: still happy, barely
    assert mixed.emotion is Emotion.HAPPINESS and mixed.confidence == 0.5
    third = smoother.update(1, box, sad, 0.2)
    assert third.emotion is Emotion.SADNESS
    flat = EmotionSmoother(window=1, threshold=0.5).update(2, box, np.full(5, 0.2), 0.0)
    assert flat.emotion is None and flat.state == "uncertain" and "below" in flat.reason


def test_lost_and_no_face_are_uncertain():
    smoother = EmotionSmoother()
    lost = smoother.lost(3, Box(0, 0, 5, 5), 1.0)
    assert lost.emotion is None and lost.reason == "face lost" and lost.confidence == 0
    none = EmotionObservation.no_face(2.0)
    assert none.to_dict()["emotion"] is None and none.to_dict()["state"] == "uncertain"


def test_frame_without_a_face_never_gets_a_confident_emotion(pipeline):
    for i in range(4):
        result = pipeline.process(Frame(np.full((480, 640, 3), 90, np.uint8), i / 30, i, "empty"))
        assert result.faces == [] and result.target.emotion is None and result.target.reason == "no face"
