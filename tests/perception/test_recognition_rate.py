"""How often the perception layer runs the recogniser on a face: every frame, or about so often a second."""

import pytest

from hredm.perception.pipeline import PerceptionConfig, PerceptionPipeline
from hredm.perception.sources import Frame
from hredm.recognition.recognizer import EmotionRecognizer
from tests.perception.videos import FPS, head_frames


class Counting(EmotionRecognizer):
    """The tiny test model, counting the crops it reads."""

    crops = 0

    def predict(self, crops):
        self.crops += len(crops)
        return super().predict(crops)


@pytest.mark.parametrize(("interval", "share"), [(0.0, 1.0), (1 / 15, 1 / 2), (0.2, 1 / 5)])
def test_a_face_is_recognised_about_once_an_interval_and_read_on_every_frame(tiny_onnx, interval, share):
    recognizer = Counting(tiny_onnx)
    config = PerceptionConfig(recognise_interval=interval, framing=PerceptionConfig().framing)
    pipeline = PerceptionPipeline(recognizer, config=config)
    frames = head_frames("still", seconds=2.0)
    results = [pipeline.process(Frame(image, k / FPS, k, "test")) for k, image in enumerate(frames)]
    assert all(r.target.confidence > 0 for r in results)  # an estimate on every frame, recognised or smoothed
    zooms = len(config.framing.zooms)
    assert recognizer.crops / zooms == pytest.approx(share * len(frames), abs=2)


def test_a_stream_whose_times_go_back_is_recognised_again_at_once(tiny_onnx):
    recognizer = Counting(tiny_onnx)
    pipeline = PerceptionPipeline(recognizer, config=PerceptionConfig(recognise_interval=10.0))
    image = head_frames("still", seconds=0.1)[0]
    pipeline.process(Frame(image, 100.0, 0, "test"))
    pipeline.process(Frame(image, 100.5, 1, "test"))  # within the interval: not again
    once = recognizer.crops
    pipeline.process(Frame(image, 3.0, 2, "test"))  # earlier than the last recognition: a new stream's times
    assert once > 0 and recognizer.crops == 2 * once
