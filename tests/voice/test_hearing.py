"""The voice channel on real decoding (pocketsphinx's own model) of espeak-ng's speech: yes and no are heard, and
noise, silence, other words, distorted or malformed audio never give a yes. Skipped without espeak-ng."""

import itertools
import shutil
import threading
import time
import wave

import numpy as np
import pytest

from hredm.errors import DataFileError, SourceError
from hredm.voice.hearing import (
    LEAD,
    MAX_CHUNK_BYTES,
    RATE,
    YES,
    Heard,
    VoiceListener,
    YesNoRecognizer,
    hear_file,
    hear_samples,
    pcm_samples,
    read_wav,
    split,
    spoken_parts,
)

needs_espeak = pytest.mark.skipif(shutil.which("espeak-ng") is None, reason="espeak-ng is not installed")
VOICE = ("en-us+f2", 150, 50)  # a voice pocketsphinx's model hears well (docs/consent.md: most it hears less well)


@pytest.fixture(scope="module")
def recognizer():
    return YesNoRecognizer()


def spoken(text):
    from hredm.voice.samples import espeak

    pad = np.zeros(RATE // 2, np.int16)
    return np.concatenate([pad, espeak(text, *VOICE), pad])


def write_wav(path, samples, rate=RATE, channels=1):
    with wave.open(str(path), "wb") as w:
        w.setnchannels(channels)
        w.setsampwidth(2)
        w.setframerate(rate)
        w.writeframes(samples.astype("<i2").tobytes())
    return path


@needs_espeak
def test_yes_and_no_are_heard_from_a_file(tmp_path, recognizer):
    assert [h.answer for h in hear_file(write_wav(tmp_path / "yes.wav", spoken("yes")), recognizer)] == ["yes"]
    assert [h.answer for h in hear_file(write_wav(tmp_path / "no.wav", spoken("no")), recognizer)] == ["no"]


@needs_espeak
def test_other_words_and_noise_are_never_a_yes(recognizer):
    from hredm.voice.samples import noise

    rng = np.random.default_rng(0)
    for text in ("hello", "maybe", "stop", "where is my phone", "thank you"):
        heard = recognizer.hear(spoken(text)[RATE // 2 : -RATE // 2])
        assert heard.answer is None and heard.kind in ("unclear", "ignored"), (text, heard)
    # "I don't know" ends in a "no" to the keyword networks: never a yes (docs/consent.md).
    assert recognizer.hear(spoken("I don't know")[RATE // 2 : -RATE // 2]).answer != "yes"
    for kind in ("white", "pink", "hum", "clicks", "tones", "babble"):
        heard = recognizer.hear(noise(kind, 0.8, rng, -20))
        assert heard.answer != "yes", (kind, heard)
    quiet = recognizer.hear((spoken("yes") * 0.001).astype(np.int16))
    assert quiet.answer is None and "too quiet" in quiet.reason
    long = recognizer.hear(np.tile(spoken("yes"), 3))
    assert long.answer is None and "too long" in long.reason


@needs_espeak
def test_a_clipped_yes_is_not_trusted(recognizer):
    yes = spoken("yes")[RATE // 2 : -RATE // 2].astype(np.int32) * 40
    heard = recognizer.hear(np.clip(yes, -32768, 32767).astype(np.int16))
    assert heard.answer is None and heard.kind == "unclear" and "clipped" in heard.reason


def test_malformed_audio_gets_a_clear_error(tmp_path, recognizer):
    with pytest.raises(SourceError, match="whole 16-bit samples"):
        pcm_samples(b"\x00\x01\x02")
    with pytest.raises(SourceError, match="empty"):
        pcm_samples(b"")
    with pytest.raises(SourceError, match="at most one second"):
        pcm_samples(b"\x00" * (MAX_CHUNK_BYTES + 2))
    with pytest.raises(SourceError, match="16-bit"):
        recognizer.hear(np.zeros(100, np.float32))
    with pytest.raises(DataFileError, match="expected 16 kHz mono"):
        read_wav(write_wav(tmp_path / "cd.wav", np.zeros(44100, np.int16), rate=44100))
    (tmp_path / "junk.wav").write_bytes(b"RIFF nonsense")
    with pytest.raises(DataFileError, match="not a readable WAV"):
        read_wav(tmp_path / "junk.wav")
    with pytest.raises(DataFileError, match="no such file"):
        read_wav(tmp_path / "missing.wav")
    whole = write_wav(tmp_path / "whole.wav", np.ones(RATE, np.int16)).read_bytes()
    (tmp_path / "cut.wav").write_bytes(whole[: len(whole) // 2])  # a recording never finished
    with pytest.raises(DataFileError, match="cut short: its header says 16000 samples, it holds 7989 "):
        read_wav(tmp_path / "cut.wav")
    assert (tmp_path / "cut.wav").read_bytes() == whole[: len(whole) // 2]  # read, never changed
    silence = recognizer.hear(np.zeros(RATE, np.int16))
    assert silence.answer is None and silence.kind == "ignored"


@needs_espeak
def test_the_listener_decodes_on_its_own_thread_from_chunks(recognizer):
    heard: list[Heard] = []
    done = threading.Event()
    threads = []

    def on_heard(h):
        threads.append(threading.current_thread().name)
        heard.append(h)
        done.set()

    listener = VoiceListener(on_heard, recognizer=recognizer)
    audio = np.concatenate([spoken("yes"), np.zeros(2 * RATE, np.int16)]).astype("<i2").tobytes()
    began = time.monotonic()
    for start in range(0, len(audio), 8000):  # quarter-second chunks, as the console sends them (as they are said)
        listener.feed(audio[start : start + 8000], at=began + (start + 8000) / 2 / RATE)
    assert done.wait(20)
    listener.close()
    assert [h.answer for h in heard] == ["yes"] and threads == ["voice"]
    assert heard[0].ended_at > 0 and listener.audio_seconds > 1
    assert listener.cpu_seconds < listener.audio_seconds  # faster than real time
    with pytest.raises(SourceError):
        listener.feed(b"\x01")


@needs_espeak
def test_a_yes_right_after_other_words_is_unclear_and_one_after_a_real_pause_counts(tmp_path, recognizer):
    """Found by a hostile review: "not [a quarter-second pause] yes" came as two utterances, the second a yes."""
    from hredm.voice.samples import espeak

    def said(*parts):
        return np.concatenate([np.zeros(RATE // 2, np.int16), *parts, np.zeros(RATE // 2, np.int16)])

    def pause(seconds):
        return np.zeros(int(seconds * RATE), np.int16)

    word, yes = espeak("not", *VOICE), espeak("yes", *VOICE)
    run_on = hear_file(write_wav(tmp_path / "run-on.wav", said(word, pause(0.5), yes)), recognizer)
    assert len(run_on) == 2 and run_on[1].kind == "unclear" and "after other speech" in run_on[1].reason
    assert "yes" not in [h.answer for h in run_on]
    later = hear_file(write_wav(tmp_path / "later.wav", said(word, pause(2.0), yes)), recognizer)
    assert [h.answer for h in later][-1] == "yes"  # a yes on its own, after a pause, is a yes
    # A click before the yes is too short for the voice detector: the yes stands.
    click = np.zeros(800, np.int16)
    click[::2] = 12000
    clicked = hear_file(write_wav(tmp_path / "click.wav", said(click, pause(0.5), yes)), recognizer)
    assert [h.answer for h in clicked if h.kind != "ignored"] == ["yes"]
    # Anything loud enough to be speech counts before a yes, even what was ignored (the second review: the
    # classifier took "never" and "I" for noise, and the yes after them stood).
    never = hear_file(write_wav(tmp_path / "never.wav", said(espeak("never", "en-us", 150, 50), pause(0.7), yes)),
                      recognizer)  # fmt: skip
    assert never[0].answer is None and never[1].kind == "unclear" and "after other speech" in never[1].reason
    hiss = (np.random.default_rng(0).standard_normal(RATE // 3) * 6000).astype(np.int16)  # noise, loud as speech
    noisy = hear_file(write_wav(tmp_path / "hiss.wav", said(hiss, pause(0.7), yes)), recognizer)
    assert noisy[0].answer is None and noisy[1].kind == "unclear" and "after other speech" in noisy[1].reason

    # a word whose pause is too short for the voice detector to part them: one utterance, two words
    def trimmed(x):
        loud = np.flatnonzero(np.abs(x) > 200)
        return x[loud[0] : loud[-1] + 1]

    merged = hear_file(write_wav(tmp_path / "merged.wav", said(trimmed(word), pause(0.2), trimmed(yes))), recognizer)
    assert len(merged) == 1 and merged[0].answer is None and merged[0].kind == "unclear"
    # ... also with two clicks in that pause (the third review: a lip smack ended the pause)
    clicks = pause(0.2)
    clicks[800:880] = clicks[2400:2480] = int(0.3 * np.sqrt(np.mean(yes.astype(np.float64) ** 2)) * 1.4)
    smacked = said(trimmed(word), clicks, trimmed(yes))
    assert spoken_parts(smacked) >= 2 and spoken_parts(trimmed(yes)) == 1
    # only what was too quiet to be speech does not count
    faint = hear_file(
        write_wav(tmp_path / "faint.wav", said((word // 400).astype(np.int16), pause(0.5), yes)), recognizer
    )
    assert [h.answer for h in faint] in (["yes"], [None, "yes"])

    # the same through the listener, in the console's quarter-second chunks
    heard: list[Heard] = []
    both = threading.Event()

    def on_heard(h):
        heard.append(h)
        if len(heard) == 2:
            both.set()

    listener = VoiceListener(on_heard, recognizer=recognizer)
    audio = np.concatenate([said(word, pause(0.5), yes), np.zeros(RATE, np.int16)]).astype("<i2").tobytes()
    for start in range(0, len(audio), 8000):
        listener.feed(audio[start : start + 8000])
        if start == 8000 * 2:
            time.sleep(1.2)  # a network stall in the pause: the gap is the stream's, not the arrival's (review 2)
    assert both.wait(20)
    listener.close()
    assert len(heard) == 2 and heard[1].kind == "unclear" and heard[1].answer is None


@needs_espeak
def test_an_utterance_is_dated_where_it_began(recognizer):
    """Found by the second review: the voice detector gives speech back a window late, and every utterance was
    dated 0.26 s after it began, so speech begun just before a proposal could answer it."""
    from hredm.voice.hearing import Utterances
    from hredm.voice.samples import espeak

    yes = espeak("yes", *VOICE)
    loud = np.flatnonzero(np.abs(yes) > 500)
    audio = np.concatenate([np.zeros(RATE, np.int16), yes[loud[0] :], np.zeros(RATE, np.int16)])  # begins at 1 s
    for chunk in (len(audio), 4000):  # at once, and in quarter-second chunks fed as if in real time
        finder, spans = Utterances(), []
        for at in range(0, len(audio), chunk):
            fed = audio[at : at + chunk]
            for _ in finder.feed(fed, at=(at + len(fed)) / RATE):
                spans.append((finder.start, finder.started_at))
        (start, started_at), *rest = spans or [(None, None)]
        assert not rest and start == pytest.approx(1.0, abs=0.04) and started_at == pytest.approx(1.0, abs=0.04)
    # after the stream paused (a flush), the clock goes on from the samples fed
    finder = Utterances()
    [*finder.feed(audio[: RATE // 2]), *finder.end()]
    found = [*finder.feed(audio)]
    assert found and finder.start == pytest.approx(1.5, abs=0.04)


@needs_espeak
def test_a_long_chunk_gives_the_utterances_that_small_chunks_give():
    """A chunk is given to the detector without copying the rest of it per frame (a long file was quadratic), and
    a caller that stops reading after one utterance loses no audio."""
    from hredm.voice.hearing import Utterances
    from hredm.voice.samples import espeak

    gap = np.zeros(RATE, np.int16)
    audio = np.concatenate([gap, *(np.concatenate([espeak(w, *VOICE), gap]) for w in ("yes", "no", "hello"))])

    def found(chunk: int) -> list[tuple[float, bytes]]:
        finder, out = Utterances(), []
        for at in range(0, len(audio), chunk):
            out += [(finder.start, u.tobytes()) for u in finder.feed(audio[at : at + chunk])]
        return out + [(finder.start, u.tobytes()) for u in finder.end()]

    whole = found(len(audio))
    assert len(whole) == 3 and whole == found(1600)
    finder = Utterances()
    first = next(finder.feed(audio))  # the caller stops reading here
    rest = [*finder.feed(np.zeros(0, np.int16)), *finder.end()]
    assert [first.tobytes(), *(u.tobytes() for u in rest)] == [u for _, u in whole]


@needs_espeak
def test_a_yes_inside_a_phrase_is_not_a_yes(recognizer):
    """Found by the hostile review: "not yes" reduced to yes when the rest was taken for noise."""
    from hredm.interaction.channels import ASK_AGAIN
    from hredm.voice.samples import espeak

    # Known and documented (docs/consent.md): short phrases with a yes in them ("not yes", "yes or no", "say yes"),
    # spoken fast, can still be heard as a yes. The robot's own prompt never is.
    for text in (ASK_AGAIN,):
        for voice in ("en-us", "en-us+f1", "en-us+f2", "en-us+f3", "en-us+f4", "en-us+f5"):
            for speed in (150, 230):
                heard = recognizer.hear(espeak(text, voice, speed, 50))
                assert heard.answer != "yes", (text, voice, speed, heard)


@needs_espeak
@pytest.mark.parametrize(
    ("text", "voice", "speed", "pitch"),
    [
        ("no yes", "en-gb", 170, 50), ("no yes", "en-gb", 190, 50), ("no yes", "en-gb-x-rp+robert", 170, 50),
        ("no yes", "en-gb-x-rp+steph", 150, 50), ("no yes", "en-gb-x-rp+m3", 210, 50),
        ("nah yes", "en-us+Andy", 210, 50), ("nah yes", "en-029+Andy", 190, 50),
        ("yes no", "en-gb", 110, 50), ("yes no", "en-gb-x-rp+m1", 100, 30), ("yes no", "en-gb-x-rp", 100, 50),
    ],
)  # fmt: skip
def test_a_no_and_a_yes_in_one_breath_is_not_a_yes(recognizer, text, voice, speed, pitch):
    """Found by the hostile review of 2026-12-21: a fast "no yes" has no pause for the pause check to find, comes as
    one utterance, and the classifier took it for a yes; so it did a slow "yes no" (found after it). Each of these
    was a yes before the classifier judged the utterance's parts. Since 2026-12-22 the classifier is trained on
    such pairs and no longer takes these for yes; the parts check would still catch each of them on its own. The
    keyword networks (the default since 2026-12-23) hear the no in a window or in a part
    (``YesNoRecognizer._another_keyword``). The same voice's yes alone still is a yes."""
    from hredm.voice.samples import espeak

    pad = np.zeros(RATE // 2, np.int16)
    said = np.concatenate([pad, espeak(text, voice, speed, pitch), pad])
    heard = hear_samples(said, recognizer)
    assert [h.answer for h in heard] == [None] and heard[0].kind == "unclear", heard
    alone = hear_samples(np.concatenate([pad, espeak("yes", voice, speed, pitch), pad]), recognizer)
    assert [h.answer for h in alone] == ["yes"], alone


@needs_espeak
def test_a_click_after_a_no_and_a_yes_in_one_breath_does_not_let_the_yes_through(recognizer):
    """Found by the hostile review of 2026-12-22: a 30 ms burst of noise 130 ms after a "no yes" moved the cut into
    the yes (too short to count as a word of its own, it still ended the speech later)."""
    from hredm.voice.samples import espeak

    said = espeak("no yes", "en-gb-x-rp+m3", 210, 50)
    loud = np.flatnonzero(np.abs(said.astype(np.int32)) > 300)
    said = said[loud[0] : loud[-1] + 1]
    burst = np.random.default_rng(0).normal(0, 32768 * 10 ** (-12 / 20), RATE * 3 // 100).astype(np.int16)
    pad, gap = np.zeros(RATE // 2, np.int16), np.zeros(RATE * 13 // 100, np.int16)
    heard = hear_samples(np.concatenate([pad, said, gap, burst, pad]), recognizer)
    assert "yes" not in [h.answer for h in heard], heard


def test_an_utterance_is_split_a_third_of_the_way_through_its_speech():
    rng = np.random.default_rng(0)
    silence, speech = np.zeros(RATE // 2, np.int16), (rng.normal(0, 3000, RATE)).astype(np.int16)
    head, tail = split(np.concatenate([silence, speech, silence]))
    assert len(head) + len(tail) == 2 * RATE
    assert abs(len(head) - (RATE // 2 + LEAD * RATE)) <= RATE // 50  # within two 10 ms frames
    assert split(np.zeros(0, np.int16))[1].size == 0


def test_a_failing_decoder_does_not_silence_the_listener_or_hang_its_close():
    class Failing:
        calls = 0

        def hear(self, samples):
            Failing.calls += 1
            raise RuntimeError("decoder failure")

    listener = VoiceListener(lambda h: None, recognizer=Failing(), max_queue=5)  # type: ignore[arg-type]
    loud = (np.sin(np.arange(RATE) / 3) * 20000).astype(np.int16)
    for _ in range(3):
        listener.feed(np.concatenate([np.zeros(RATE // 2, np.int16), loud]).tobytes()[:MAX_CHUNK_BYTES])
        listener.feed(np.zeros(RATE, np.int16).tobytes())
    listener.close(wait=5)
    assert not listener._thread.is_alive()


@needs_espeak
def test_a_yes_clipped_below_full_scale_or_made_loud_by_an_offset_is_not_trusted(recognizer):
    """Found by the hostile review: clipping at half the peak passed (only full-scale samples were counted), and a
    DC offset made an inaudible yes loud enough."""
    yes = spoken("yes")[RATE // 2 : -RATE // 2].astype(np.float64)
    peak = np.abs(yes).max()
    for level in (0.5, 0.1):
        heard = recognizer.hear(np.round(np.clip(yes, -peak * level, peak * level)).astype(np.int16))
        assert heard.answer is None and "clipped" in heard.reason, (level, heard)
    whisper = recognizer.hear(np.round(yes * 0.001 + 800).astype(np.int16))
    assert whisper.answer is None and "too quiet" in whisper.reason
    assert recognizer.hear(spoken("yes")[RATE // 2 : -RATE // 2]).answer == "yes"  # a clean one still is


def test_chunks_of_the_wrong_type_and_a_closed_listener_get_clear_errors(recognizer):
    with pytest.raises(SourceError, match="must be bytes"):
        pcm_samples(np.zeros(4, np.int16))  # type: ignore[arg-type]
    with pytest.raises(SourceError, match="must be bytes"):
        pcm_samples("ab")  # type: ignore[arg-type]
    listener = VoiceListener(lambda h: None, recognizer=recognizer)
    listener.close()
    with pytest.raises(SourceError, match="closed"):
        listener.feed(b"\x00\x00")


@needs_espeak
def test_speech_cut_as_too_long_then_flushed_keeps_its_place_on_the_clock(recognizer):
    """Found by the third review: the rest of an utterance cut at 3 s, flushed right after the cut, was dated where
    the cut-off part began, so a yes half a second after it stood."""
    from hredm.voice.hearing import RunOn, Utterances
    from hredm.voice.samples import espeak

    counting = espeak("one two three four five six seven eight nine ten eleven twelve", *VOICE)
    audio = np.concatenate([np.zeros(RATE // 2, np.int16), counting, counting])
    finder, run_on, heard = Utterances(), RunOn(), []

    def judge(utterances):
        heard.extend(run_on.judge(recognizer.hear(u), finder.start, finder.stop) for u in utterances)

    frame = finder._frame // 2
    for at in range(0, len(audio), frame):  # frame by frame, until the cut, then the stream pauses
        cut = list(finder.feed(audio[at : at + frame]))
        judge(cut)
        if cut:
            judge(finder.end())
            break
    assert heard and heard[0].reason.startswith("too long")
    judge(itertools.chain(finder.feed(np.concatenate([np.zeros(RATE // 2, np.int16), espeak("yes", *VOICE)])),
                          finder.end()))  # fmt: skip
    assert heard[-1].answer is None and "after other speech" in heard[-1].reason


@needs_espeak
def test_a_burst_of_held_up_audio_is_dated_when_it_was_said():
    """Found by a hostile review: chunks held up on the way and then sent in a burst were each dated by their
    arrival, so a yes said before a proposal was shown seemed said after it."""
    from hredm.voice.hearing import Utterances
    from hredm.voice.samples import espeak

    yes = espeak("yes", *VOICE)
    loud = np.flatnonzero(np.abs(yes) > 500)
    audio = np.zeros(5 * RATE, np.int16)
    audio[int(2.5 * RATE) : int(2.5 * RATE) + len(yes) - loud[0]] = yes[loud[0] :]  # said at 2.5 s
    finder, dates = Utterances(), []
    for k in range(20):  # quarter seconds: the first 8 arrive as said, the rest all at once at 5 s
        at = 0.25 * (k + 1) if k < 8 else 5.0
        for _ in finder.feed(audio[k * 4000 : (k + 1) * 4000], at=at):
            dates.append(finder.started_at)
    assert dates == [pytest.approx(2.5, abs=0.05)]  # when it was said, not when it arrived (about 4.5 s)
    assert finder.date(0) == pytest.approx(0.0) and finder.fed_seconds == 5.0


def test_a_yes_right_after_lost_audio_is_unclear():
    from hredm.voice.hearing import YES, RunOn

    yes = Heard(answer=YES, kind="answer", reason="yes")
    run_on = RunOn()
    run_on.lost(2.0)
    after = run_on.judge(yes, 2.5, 3.0)
    assert after.answer is None and after.kind == "unclear" and "after lost audio" in after.reason
    assert RunOn().judge(yes, 2.5, 3.0).answer == YES  # nothing lost, nothing said before: a yes
    later = RunOn()
    later.lost(2.0)
    assert later.judge(yes, 3.5, 4.0).answer == YES  # a real pause after the loss


def test_an_utterance_that_lost_audio_to_a_full_queue_is_never_a_yes():
    """Found by a hostile review: a flood of audio dropped the words before a yes (the oldest are dropped when the
    decoder falls behind), and what was left was heard as a lone yes."""
    from hredm.voice.hearing import YES

    started, release = threading.Event(), threading.Event()

    class SaysYes:
        calls = 0

        def hear(self, samples):
            SaysYes.calls += 1
            if SaysYes.calls == 1:  # the first utterance holds the decoder up while audio floods in
                started.set()
                release.wait(10)
            return Heard(answer=YES, kind="answer", reason="yes", seconds=len(samples) / RATE)

    heard: list[Heard] = []
    listener = VoiceListener(heard.append, recognizer=SaysYes(), max_queue=2)  # type: ignore[arg-type]
    loud = (np.sin(np.arange(RATE // 2) / 3) * 20000).astype(np.int16)
    silence = np.zeros(RATE // 2, np.int16)
    clock = itertools.count(1)  # each half second arrives as it is said
    for part in (silence, loud, silence, silence):  # fed as fast as it is decoded: nothing dropped
        listener.feed(part.tobytes(), at=next(clock) / 2)
        while not listener._queue.empty() and not started.is_set():
            time.sleep(0.01)
    assert started.wait(10)
    for part in (loud, loud, loud, silence, loud, silence):  # only the last two are left (the queue holds two)
        listener.feed(part.tobytes(), at=next(clock) / 2)
    release.set()
    listener.flush()
    deadline = time.monotonic() + 10
    while len(heard) < 2 and time.monotonic() < deadline:
        time.sleep(0.05)
    listener.close()
    assert listener.dropped > 0
    # before anything was lost, but held for the stream's pace, and audio was lost before that showed
    assert heard[0].answer is None and "audio was lost right after it" in heard[0].reason
    (after,) = heard[1:]  # what was left right after the loss: it may have ended a "not"
    assert after.answer is None and after.kind == "unclear" and "after lost audio" in after.reason


def _listen(feeds, recognizer, wait=20.0):
    """What a listener hears of ``feeds`` (chunk, arrived at, new stream, masked), in order."""
    heard: list[Heard] = []
    listener = VoiceListener(heard.append, recognizer=recognizer, max_queue=len(feeds) + 1)  # nothing dropped
    for chunk, at, new_stream, masked in feeds:
        listener.feed(chunk.astype("<i2").tobytes(), at, new_stream=new_stream, masked=masked)
    listener.flush()
    deadline = time.monotonic() + wait
    while not listener.caught_up(feeds[-1][1]) and time.monotonic() < deadline:
        time.sleep(0.05)
    listener.close()
    return [h for h in heard if not h.quiet]


def _quarters(audio):
    return [audio[i : i + RATE // 4] for i in range(0, len(audio), RATE // 4)]


@needs_espeak
def test_a_yes_in_a_burst_held_up_from_the_streams_first_chunk_is_dated_back_and_unclear(recognizer):
    """Found by a hostile review: a stream whose audio stalled after its first chunk (and for longer than the
    dating's window) had the yes in the burst dated by its arrival, as if said after a proposal shown meanwhile."""
    from hredm.voice.hearing import Utterances

    audio = np.zeros(40 * RATE, np.int16)
    yes = spoken("yes")
    audio[10 * RATE : 10 * RATE + len(yes)] = yes  # said about 10 s into the stream
    feeds = [(c, 0.25 if k == 0 else 40.0, k == 0, False) for k, c in enumerate(_quarters(audio))]
    finder = Utterances()
    for chunk, at, _, _ in feeds:
        for _ in finder.feed(chunk, at):
            assert finder.started_at == pytest.approx(10.5, abs=0.3)  # when it was said (it arrived at 40 s)
            assert finder.lag > 20  # and it came late
    (heard,) = _listen(feeds, recognizer)  # and nothing after it: the stream may still be catching up
    assert heard.answer is None and heard.kind == "unclear" and "stream ended" in heard.reason
    live_on = [(c, 40.0 + 0.25 * (k + 1), False, False) for k, c in enumerate(_quarters(np.zeros(2 * RATE, np.int16)))]
    (heard,) = _listen(feeds + live_on, recognizer)  # then goes on live: it came that much late
    assert heard.answer is None and heard.kind == "unclear" and heard.reason.endswith(" s late")
    assert float(heard.reason.split()[-3]) == pytest.approx(40 - 11.8, abs=0.5)  # said by 11.8 s, arrived at 40
    live = [(c, 0.25 * (k + 1), k == 0, False) for k, c in enumerate(_quarters(audio[: 14 * RATE]))]
    assert [h.answer for h in _listen(live, recognizer)] == ["yes"]  # the same audio, as it is said


@needs_espeak
def test_a_yes_right_after_silence_in_place_of_the_robots_voice_is_unclear(recognizer):
    """Found by a hostile review: a "not" said over the robot's voice is lost with it, and a yes right after
    seemed said alone."""
    audio = np.zeros(6 * RATE, np.int16)
    yes = spoken("yes")
    audio[2 * RATE : 2 * RATE + len(yes)] = yes  # the yes's padding starts the stream's third second
    audio[RATE : 2 * RATE] = (np.sin(np.arange(RATE) / 5) * 8000).astype(np.int16)  # the robot's voice, 1–2 s
    chunks = _quarters(audio)

    def feeds(masked_until):
        return [(c, 0.25 * (k + 1), k == 0, 0.25 * (k + 1) <= masked_until) for k, c in enumerate(chunks)]

    (right_after,) = _listen(feeds(2.0), recognizer)  # masked up to the yes
    assert right_after.answer is None and "after lost audio" in right_after.reason
    quiet = np.concatenate([np.zeros(2 * RATE, np.int16), audio[2 * RATE :]])  # nothing under the mask
    quiet_feeds = [(c, 0.25 * (k + 1), k == 0, 0.25 * (k + 1) <= 2.0) for k, c in enumerate(_quarters(quiet))]
    # found by the third review: a prompt yes right after the browser spoke, with nothing said over it, counts
    assert [h.answer for h in _listen(quiet_feeds, recognizer)] == ["yes"]


@needs_espeak
def test_a_new_stream_ends_the_utterance_under_way_and_a_yes_right_after_is_unclear(recognizer):
    """Found by hostile reviews: a new stream (PCM0) dropped the "not" its detector held, and the yes said right
    after it seemed alone; what came before a new stream's first sample is not known either (audio the sender
    could not send). A yes a while into a new stream counts."""
    nope, yes = spoken("not"), spoken("yes")
    first = np.concatenate([np.zeros(RATE, np.int16), nope[: len(nope) - len(nope) // 4]])  # cut in "not"'s tail
    second = np.concatenate([nope[len(nope) - len(nope) // 4 :], yes[RATE // 3 :], np.zeros(2 * RATE, np.int16)])

    def feeds(second, pause):
        one = [(c, 0.25 * (k + 1), k == 0, False) for k, c in enumerate(_quarters(first))]
        start = one[-1][1] + pause
        return one + [(c, start + 0.25 * (k + 1), k == 0, False) for k, c in enumerate(_quarters(second))]

    heard = _listen(feeds(second, 0.0), recognizer)
    assert YES not in [h.answer for h in heard] and len(heard) == 2  # the "not" was decided, and the yes unclear
    assert "after lost audio" in heard[-1].reason or "after other speech" in heard[-1].reason
    later = np.concatenate([np.zeros(3 * RATE // 2, np.int16), yes, np.zeros(2 * RATE, np.int16)])
    assert [h.answer for h in _listen(feeds(later, 5.0), recognizer)][-1] == YES


@needs_espeak
@pytest.mark.parametrize("speed", [1.6, 1.12])
def test_a_yes_in_a_stream_catching_up_a_little_faster_than_it_is_said_is_unclear(recognizer, speed):
    """Found by the second and third reviews: a stream held up from its first chunk, then sent at 1.6 times its
    pace, passed a half-second look at its pace; at 1.12 times, a second's look with its slack; and its yes was
    dated by the stall's end."""
    audio = np.zeros((30 if speed > 1.5 else 90) * RATE, np.int16)
    yes = spoken("yes")
    audio[2 * RATE : 2 * RATE + len(yes)] = yes  # said 2.5 s into the stream
    feeds = []
    for k, chunk in enumerate(_quarters(audio)):  # all held up until 8 s, then sent faster than its pace
        said = 0.25 * (k + 1)
        feeds.append((chunk, max(said, 8.0 + (said - 0.25) / speed), k == 0, False))
    (heard,) = _listen(feeds, recognizer)
    assert heard.answer is None and heard.kind == "unclear" and heard.reason.endswith(" s late")


@needs_espeak
def test_speech_right_after_a_yes_makes_it_unclear(recognizer):
    """Found by the third review: something unclear said within the second a yes is held ("yes … um, wait") asked
    again, and the yes held was then taken."""
    yes, other = spoken("yes"), spoken("wait")[int(0.15 * RATE) :]  # "wait" begun about half a second after
    audio = np.concatenate([np.zeros(2 * RATE, np.int16), yes[: -RATE // 3], other, np.zeros(2 * RATE, np.int16)])
    feeds = [(c, 0.25 * (k + 1), k == 0, False) for k, c in enumerate(_quarters(audio))]
    heard = _listen(feeds, recognizer)
    assert YES not in [h.answer for h in heard]
    assert any("speech followed it" in h.reason for h in heard), [h.reason for h in heard]
