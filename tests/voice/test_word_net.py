"""The voice channel's word classifier: its features, the shipped model and its metadata, the judges' rules, the
trainer end to end (tiny), and the clear errors for a missing or foreign model."""

import shutil

import numpy as np
import pytest

from hredm.errors import ConfigError, DataFileError, SourceError
from hredm.voice.hearing import RATE, Utterances, VoiceSettings, YesNoRecognizer
from hredm.voice.word_net import CLASSES, FRAMES, N_MELS, WEIGHTS, WordNet, above_floor, features

needs_espeak = pytest.mark.skipif(shutil.which("espeak-ng") is None, reason="espeak-ng is not installed")


def test_features_are_centred_and_scaled():
    rng = np.random.default_rng(0)
    word = (rng.standard_normal(RATE // 2) * 3000).astype(np.int16)
    f = features(word)
    assert f.shape == (N_MELS, FRAMES) and f.dtype == np.float32
    assert f.max() == pytest.approx(0.0) and f.min() >= -1.0
    filled = np.flatnonzero((f > -1.0).any(axis=0))
    assert abs((filled[0] + filled[-1]) / 2 - FRAMES / 2) <= 2  # centred, silence (-1) around it
    assert features(np.tile(word, 6)).shape == (N_MELS, FRAMES)  # longer: cut to the window
    assert features(np.zeros(10, np.int16)).shape == (N_MELS, FRAMES)  # shorter than a frame


def test_above_its_floor_a_word_in_steady_noise_looks_as_it_does_in_quiet():
    rng = np.random.default_rng(1)
    t = np.arange(RATE // 2) / RATE
    word = np.sin(2 * np.pi * 440 * t) * np.hanning(len(t)) * 8000  # a tone that swells and fades, with quiet around
    quiet = np.concatenate([np.zeros(RATE // 4), word, np.zeros(RATE // 4)])
    hiss = quiet + rng.standard_normal(len(quiet)) * 300  # steady noise about 20 dB below the tone's peak
    clean, noisy = features(quiet.astype(np.int16)), features(hiss.astype(np.int16))
    assert np.abs(above_floor(noisy) - above_floor(clean)).mean() < 0.5 * np.abs(noisy - clean).mean()
    assert above_floor(clean[None]).shape == (1, N_MELS, FRAMES) and above_floor(clean).max() <= 0.0
    padding = (clean == -1.0).all(axis=0)
    assert padding.any() and (above_floor(noisy)[:, (noisy == -1.0).all(axis=0)] == -1.0).all()


def test_the_shipped_model_loads_offline_with_its_thresholds():
    net = WordNet()
    assert 0.5 <= net.yes_threshold < 1 and 0.5 <= net.no_threshold < 1
    assert net.info["classes"] == list(CLASSES)
    scores = net.scores(np.zeros(RATE // 2, np.int16))
    assert sum((scores.yes, scores.no, scores.other, scores.noise)) == pytest.approx(1.0)


def test_a_missing_or_foreign_model_gets_a_clear_error(tmp_path):
    with pytest.raises(DataFileError, match="the voice channel's word model not found"):  # (tmp_path says missing)
        WordNet(tmp_path / "none.onnx")
    (tmp_path / "junk.onnx").write_bytes(b"not a model")
    with pytest.raises(DataFileError, match="not a readable ONNX model"):
        WordNet(tmp_path / "junk.onnx")
    onnx = pytest.importorskip("onnx")
    from onnx import TensorProto, helper

    graph = helper.make_graph(
        [helper.make_node("Identity", ["x"], ["y"])],
        "g",
        [helper.make_tensor_value_info("x", TensorProto.FLOAT, [1])],
        [helper.make_tensor_value_info("y", TensorProto.FLOAT, [1])],
    )
    onnx.save(helper.make_model(graph, opset_imports=[helper.make_opsetid("", 17)]), tmp_path / "other.onnx")
    with pytest.raises(DataFileError, match="not an hredm yes/no model"):
        WordNet(tmp_path / "other.onnx")
    model = onnx.load(tmp_path / "other.onnx")
    entry = model.metadata_props.add()
    entry.key, entry.value = "hredm_yesno", '{"yes_threshold": 0.9, "no_threshold": 0.9, "inputs": "mfcc"}'
    onnx.save(model, tmp_path / "newer.onnx")
    with pytest.raises(DataFileError, match="takes 'mfcc' inputs"):
        WordNet(tmp_path / "newer.onnx")
    for meta, message in (
        ('{"yes_threshold": 0.9, "no_threshold": 0.9}', r"takes input of shape \[1\]"),  # a graph of another shape
        ('{"yes_threshold": NaN, "no_threshold": 0.9}', "thresholds must be probabilities"),
        ('{"yes_threshold": 1.5, "no_threshold": 0.9}', "thresholds must be probabilities"),
    ):
        entry.value = meta
        onnx.save(model, tmp_path / "odd.onnx")
        with pytest.raises(DataFileError, match=message):
            WordNet(tmp_path / "odd.onnx")
    with pytest.raises(ConfigError, match="judges must be one of"):
        YesNoRecognizer(VoiceSettings(judges="whoever"))


def test_a_stream_that_ends_on_a_frame_edge_does_not_break_the_voice_detector():
    """Found while training: the detector's end_stream raised IndexError when no partial frame was left."""
    finder = Utterances()
    loud = (np.sin(np.arange(RATE) / 3) * 20000).astype(np.int16)
    frame = finder._frame // 2
    audio = np.concatenate([np.zeros(RATE // 2, np.int16), loud])
    audio = audio[: len(audio) // frame * frame]
    found = [*finder.feed(audio), *finder.end()]
    assert len(found) == 1 and len(found[0]) > RATE // 2


@needs_espeak
def test_a_short_word_between_digital_silences_is_found():
    """Found adding MBROLA's voices: between exact zeros (synthetic speech; a browser's noise suppression), the
    detector missed short words (these, 0.2 s long) that it found with any hiss; it is now fed a dither of one
    step."""
    from hredm.voice.samples import espeak

    silence = np.zeros(RATE // 2, np.int16)
    for word, voice, speed in (("yes", "en-us", 300), ("yet", "en-gb", 240), ("it", "en-gb", 160)):
        finder = Utterances()
        found = [*finder.feed(np.concatenate([silence, espeak(word, voice, speed, 50), silence])), *finder.end()]
        assert len(found) == 1, (word, voice)
    assert [*Utterances().feed(np.zeros(2 * RATE, np.int16))] == []  # the dither alone is no speech


@pytest.mark.parametrize(
    "bad", [np.zeros((800, 1), np.int16), np.zeros(800, np.float32), np.zeros(800, np.int32), [0] * 800, b"\0\0"]
)
def test_the_voice_detector_refuses_anything_but_one_channel_of_int16(bad):
    """Found by the hostile review: a column (n, 1) hung the detector (broadcast against the dither into n x n
    samples), and floats scaled to ±1 were truncated to silence without a word."""
    finder = Utterances()
    with pytest.raises(SourceError, match="1-D int16 array"):
        [*finder.feed(bad)]
    assert [*finder.feed(np.zeros(800, np.int16)), *finder.end()] == []  # and it still works


@needs_espeak
def test_the_judges_differ_and_both_decide_by_default():
    from hredm.voice.samples import espeak

    both, net, sphinx = (YesNoRecognizer(VoiceSettings(judges=j)) for j in ("net+sphinx", "net", "sphinx"))
    yes = espeak("yes", "en-us+f2", 150, 50)
    for recognizer in (both, net):
        heard = recognizer.hear(yes)
        assert heard.answer == "yes" and heard.scores is not None and heard.scores.yes >= 0.5
    assert sphinx.hear(yes).scores is None
    assert YesNoRecognizer().settings.judges == "kws"  # the default since 2026-12-23 (docs/consent.md)
    for recognizer in (both, net):
        for text in ("hello", "yes please", "not yes", "guess"):
            heard = recognizer.hear(espeak(text, "en-us+f2", 150, 50))
            assert heard.answer != "yes", (text, heard)


@needs_espeak
def test_pocketsphinx_must_agree_unless_the_classifier_is_sure():
    """The rule itself, on a real yes and the real classifier, with pocketsphinx's best path forced to another word
    (*the*, as it decodes many real voices' yes): a yes only where the classifier is surer than ``sure_yes``."""
    from hredm.voice.samples import espeak

    yes = espeak("yes", "en-us+f2", 150, 50)
    p_yes = YesNoRecognizer(VoiceSettings(judges="net")).hear(yes).scores.yes
    assert p_yes > WordNet().yes_threshold + 0.1  # above the threshold: a yes of the classifier
    for judges, sure_yes, answer in [("net+sphinx", p_yes - 0.01, "yes"), ("net+sphinx", p_yes + 0.001, None),
                                     ("net+sphinx", 1.0, None), ("net", 1.0, "yes")]:  # fmt: skip
        recognizer = YesNoRecognizer(VoiceSettings(judges=judges, sure_yes=sure_yes))
        recognizer._decode = lambda x: "the"
        heard = recognizer.hear(yes)
        assert heard.answer == answer, (judges, sure_yes, heard)
        assert answer or (heard.kind == "unclear" and "decoded 'the'" in heard.reason)
    # however sure the classifier, a no, a negation or a rhyme of yes decoded by pocketsphinx is not overruled
    # (the third review: "mess" decoded as *mess*, and "not [pause] yes" as *not*, were taken for yes)
    for rival in ("mess", "not", "no", "guess", "nah speech_"):
        recognizer = YesNoRecognizer(VoiceSettings(judges="net+sphinx", sure_yes=p_yes - 0.01))
        recognizer._decode = lambda x, rival=rival: rival
        assert recognizer.hear(yes).answer is None, rival
    with pytest.raises(ConfigError, match="sure_yes"):
        YesNoRecognizer(VoiceSettings(sure_yes=0.0))


@needs_espeak
def test_the_trainer_hears_a_yes_and_a_no_run_together_as_one_utterance_of_other():
    from hredm.voice.train import RUN_TOGETHER, TRAIN_OTHER, run_together, utterance

    rng = np.random.default_rng(3)
    pad = np.zeros(RATE // 2, np.int16)
    found = [utterance(np.concatenate([pad, run_together(a, b, "en-us", rng), pad])) for a, b in RUN_TOGETHER * 2]
    assert sum(f is not None for f in found) >= len(found) - 2  # one utterance, no pause to part the words
    assert {" ".join(pair) for pair in RUN_TOGETHER} <= set(TRAIN_OTHER)
    assert not [w for w in TRAIN_OTHER if "nope" in w and "yes" in w]  # the benchmark's unheard pairs


@needs_espeak
def test_the_trainer_writes_a_model_the_recogniser_loads(tmp_path):
    pytest.importorskip("torch")
    from hredm.voice.train import TrainSettings, train

    lines: list[str] = []
    tiny = TrainSettings(
        answer_takes=2,
        noises=12,
        epochs=1,
        voices=4,
        other_share=0.2,
        hard_takes=0,
        width=2,
        inputs="mel+floor",
        feature_noise=0.5,
        mixed_takes=1,
    )
    info = train(tmp_path / "tiny.onnx", tiny, lines.append)
    assert info["settings"]["width"] == 2 and info["inputs"] == "mel+floor"  # type: ignore[index]
    assert info["settings"]["mixed_takes"] == 1  # type: ignore[index]
    with pytest.raises(ConfigError, match="width must be in"):
        TrainSettings(width=0)
    with pytest.raises(ConfigError, match="inputs must be one of"):
        TrainSettings(inputs="mfcc")
    with pytest.raises(ConfigError, match=r"feature_noise must be in \[0, 1\]"):
        TrainSettings(feature_noise=1.5)
    with pytest.raises(ConfigError, match="mixed_takes must be 0 or more"):
        TrainSettings(mixed_takes=-1)
    assert (tmp_path / "tiny.onnx").is_file() and any(line.startswith("set:") for line in lines)
    net = WordNet(tmp_path / "tiny.onnx")
    assert net.yes_threshold == info["yes_threshold"] >= 0.5 and net.inputs == "mel+floor"
    recognizer = YesNoRecognizer(net_path=tmp_path / "tiny.onnx")
    assert recognizer.hear(np.zeros(RATE // 2, np.int16)).answer is None
    assert WEIGHTS.name == "yesno.onnx"


@needs_espeak
def test_noise_added_to_a_words_features_fills_in_around_it_as_it_would_in_the_samples():
    from hredm.voice.samples import espeak, mix
    from hredm.voice.train import NOISE_MARGIN, add_noise, noise_bank, utterance

    rng = np.random.default_rng(3)
    bank = noise_bank(rng, per_kind=4, kinds=("white",))
    word = espeak("yes", "en-us", 160, 50)
    pad = np.zeros(RATE // 4, np.int16)
    clean = features(utterance(np.concatenate([pad, word, pad])))
    speech = ~(clean == -1.0).all(axis=0)
    real = features(utterance(np.concatenate([pad, mix(word, "white", 0.0, rng), pad])))
    floors = [np.median(add_noise(clean, bank, snr, rng)[:, speech]) for snr in (40.0, 10.0, 0.0, -5.0)]
    assert np.median(clean[:, speech]) - 0.02 < floors[0] < floors[1] < floors[2] < floors[3]  # louder, fuller
    noised = add_noise(clean, bank, 0.0, rng)
    assert noised.max() == pytest.approx(0.0) and noised.min() >= -1.0 and noised.shape == clean.shape
    filled = (noised > -1.0).any(axis=0)
    assert filled[speech].all() and speech.sum() <= filled.sum() <= speech.sum() + 2 * NOISE_MARGIN
    assert not filled[0] and not filled[-1]  # noise alone a little around the utterance (as the detector cuts it)
    # within a tenth of the scale (8 dB) of mixing the noise into the samples at the same ratio
    assert abs(np.median(noised[:, speech]) - np.median(real[:, (real > -1.0).any(axis=0)])) < 0.1


def test_other_synthesisers_speak_or_say_why_not():
    from hredm.voice.samples import engines_available, synthesise, voices

    with pytest.raises(ConfigError, match="unknown speech engine"):
        synthesise("yes", "sapi:anna")
    with pytest.raises(ConfigError, match="half must be one of"):
        voices("all")
    from hredm.voice.samples import ENGINES_HELD_OUT, ENGINES_THRESHOLD, ENGINES_TRAIN, OTHER_ENGINES

    with pytest.raises(ConfigError, match="which must be"):
        engines_available("everything")
    train, test = engines_available("train"), engines_available("test")
    assert not set(train) & set(test) and set(train) | set(test) <= set(OTHER_ENGINES)
    assert set(train) <= set(ENGINES_TRAIN) and voices("engines") == test
    assert set(ENGINES_THRESHOLD) <= set(ENGINES_TRAIN) and not set(ENGINES_TRAIN) & set(ENGINES_HELD_OUT)
    # held out by speaker: no speaker of a held-out voice is trained on under another engine's name
    speaker = {"flite:slt": "slt", "festival:cmu_us_slt_arctic_hts": "slt", "festival:us3_mbrola": "us3",
               "mbrola:us3": "us3"}  # fmt: skip
    assert {speaker.get(v) for v in ENGINES_TRAIN} == {None}
    available = engines_available()
    if not available:
        pytest.skip("no other synthesiser is installed")
    audio = synthesise("yes", available[0], stretch=1.2, pitch=1.05)
    assert audio.dtype == np.int16 and 0.2 < len(audio) / RATE < 2.5 and np.abs(audio).max() > 1000


def test_festival_speaks_many_in_one_process_as_it_speaks_one():
    from hredm.voice.samples import engines_available, synthesise, synthesise_many

    festival = [v for v in engines_available() if v.startswith("festival:")]
    if not festival:
        pytest.skip("Festival is not installed")
    many = synthesise_many([("yes", 1.0, 1.0), ('say "no"', 1.3, 1.05)], festival[0])
    assert np.array_equal(many[0], synthesise("yes", festival[0]))
    assert len(many[1]) > len(many[0])


def test_a_missing_mbrola_voice_says_how_to_install_it():
    from hredm.voice.samples import synthesise

    with pytest.raises(ConfigError, match="MBROLA voice 'zz9-en' is not installed"):
        synthesise("yes", "mbrola:zz9-en")


@needs_espeak
def test_the_test_half_shares_no_voice_with_the_tuning_half():
    """Found on 2026-12-22: espeak-ng ignores every variant of en-gb, and the variant annie, so that seven voices
    of the test half were voices of the tuning half under other names. Each voice's audio is compared."""
    import hashlib

    from hredm.voice.samples import espeak, voices

    def heard(voice):
        return hashlib.sha256(espeak("yes", voice, 160, 50).tobytes()).hexdigest()

    tuned = {heard(v) for v in voices("tune")}
    shared = [v for v in voices("test") if heard(v) in tuned]
    assert not shared and len(voices("test")) == 66
