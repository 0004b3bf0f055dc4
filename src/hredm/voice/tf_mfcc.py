"""TensorFlow's legacy audio front end (``DecodeWav``, ``AudioSpectrogram``, ``Mfcc``) in numpy.

ARM's DS-CNN keyword spotters (``voice/weights/kws_arm_ds_cnn_*.onnx``) were trained on, and their frozen graphs
compute, these three ops of ``tf.raw_ops`` (``contrib_audio`` in TensorFlow 1). Their C++ kernels
(``tensorflow/core/kernels/spectrogram.cc``, ``mfcc.cc``, ``mfcc_mel_filterbank.cc``, ``mfcc_dct.cc``) are copied
here step by step, with the same precision (double inside each op, float32 between them), so the features match
TensorFlow's to float32 rounding and the network's outputs to about 1e-6 (``tests/voice/test_arm_kws.py``, against
TensorFlow's own outputs on real clips):

- ``DecodeWav``: 16-bit PCM scaled by 1/32768, the first channel, cut or zero-padded to ``desired_samples``.
- ``AudioSpectrogram``: a periodic Hann window (``0.5 - 0.5 cos(2πi/N)``), FFT length the next power of two ≥ the
  window, only whole windows (``1 + (samples - window) // stride`` frames), ``|X|²`` (or ``|X|``).
- ``Mfcc``: the square root of the power spectrum through ``MfccMelFilterbank``'s weights (each FFT bin between
  two mel centres ``1127 ln(1 + f/700)`` splits between them linearly in mel; DC and bins outside the limits
  excluded; HTK-like but not librosa's triangles), ``log(max(x, 1e-12))``, then a DCT-II with ``sqrt(2/N)``
  scaling for every coefficient (no special first one).

This module needs numpy only (no TensorFlow).
"""

from __future__ import annotations

import io
import math
import wave
from dataclasses import asdict, dataclass
from functools import lru_cache
from pathlib import Path
from typing import Any

import numpy as np

FILTERBANK_FLOOR = 1e-12
"""``kFilterbankFloor`` of ``mfcc.cc``: mel energies below it are raised to it before the log."""


@dataclass(frozen=True)
class FrontEnd:
    """The parameters of one graph's three ops (the attributes its converter read; ONNX metadata ``front_end``)."""

    sample_rate: int = 16_000
    desired_samples: int = 16_000
    desired_channels: int = 1
    window_size: int = 640
    stride: int = 320
    magnitude_squared: bool = True
    upper_frequency_limit: float = 4000.0
    lower_frequency_limit: float = 20.0
    filterbank_channel_count: int = 40
    dct_coefficient_count: int = 10

    @classmethod
    def from_dict(cls, values: dict[str, Any]) -> FrontEnd:
        """From the ONNX metadata's ``front_end`` (unknown keys are an error: a front end this code cannot copy)."""
        unknown = set(values) - set(cls.__dataclass_fields__)
        if unknown:
            raise ValueError(f"front-end parameters this hredm does not know: {sorted(unknown)}")
        return cls(**values)

    def to_dict(self) -> dict[str, Any]:
        return asdict(self)

    @property
    def frames(self) -> int:
        """The number of spectrogram frames of one clip of ``desired_samples``."""
        return spectrogram_frames(self.desired_samples, self.window_size, self.stride)

    def features(self, audio: np.ndarray) -> np.ndarray:
        """float32 ``[frames, dct_coefficient_count]`` of float audio in [-1, 1) (as :func:`decode_wav` gives it),
        cut or zero-padded to ``desired_samples`` first as the graph's ``DecodeWav`` does."""
        audio = fit_length(np.asarray(audio, dtype=np.float32).reshape(-1), self.desired_samples)
        spectrogram = audio_spectrogram(audio, self.window_size, self.stride, self.magnitude_squared)
        return mfcc(
            spectrogram,
            self.sample_rate,
            upper_frequency_limit=self.upper_frequency_limit,
            lower_frequency_limit=self.lower_frequency_limit,
            filterbank_channel_count=self.filterbank_channel_count,
            dct_coefficient_count=self.dct_coefficient_count,
        )


def fit_length(audio: np.ndarray, samples: int) -> np.ndarray:
    """The first ``samples`` of ``audio``, zero-padded at the end where it is shorter (``DecodeWav``)."""
    if len(audio) >= samples:
        return audio[:samples]
    return np.concatenate([audio, np.zeros(samples - len(audio), dtype=audio.dtype)])


def decode_wav(source: bytes | str | Path, desired_samples: int = -1) -> tuple[np.ndarray, int]:
    """``DecodeWav(desired_channels=1)``: float32 samples (int16 / 32768) of the first channel, and the sample rate.

    ``desired_samples`` ≥ 0 cuts or zero-pads to that length (-1: the file's own length). 16-bit PCM only.
    """
    data = Path(source).read_bytes() if isinstance(source, str | Path) else source
    with wave.open(io.BytesIO(data)) as wav:
        if wav.getsampwidth() != 2:
            raise ValueError(f"a {8 * wav.getsampwidth()}-bit WAV: DecodeWav reads 16-bit PCM")
        channels, rate = wav.getnchannels(), wav.getframerate()
        raw = np.frombuffer(wav.readframes(wav.getnframes()), dtype="<i2")
    audio = (raw.reshape(-1, channels)[:, 0].astype(np.float32) * np.float32(1.0 / 32768.0)).astype(np.float32)
    if desired_samples >= 0:
        audio = fit_length(audio, desired_samples)
    return audio, rate


def spectrogram_frames(samples: int, window_size: int, stride: int) -> int:
    return 0 if samples < window_size else 1 + (samples - window_size) // stride


@lru_cache(maxsize=8)
def _hann(window_size: int) -> np.ndarray:
    return 0.5 - 0.5 * np.cos(2.0 * math.pi * np.arange(window_size) / window_size)


def audio_spectrogram(audio: np.ndarray, window_size: int, stride: int, magnitude_squared: bool = True) -> np.ndarray:
    """``AudioSpectrogram`` of one channel: float32 ``[frames, fft_length // 2 + 1]``."""
    x = np.asarray(audio, dtype=np.float32).reshape(-1).astype(np.float64)
    n = spectrogram_frames(len(x), window_size, stride)
    fft_length = 1 << max(window_size - 1, 0).bit_length()  # the next power of two ≥ the window
    if n == 0:
        return np.zeros((0, fft_length // 2 + 1), dtype=np.float32)
    starts = np.arange(n) * stride
    windows = x[starts[:, None] + np.arange(window_size)] * _hann(window_size)
    spectrum = np.fft.rfft(windows, n=fft_length, axis=1)
    power = spectrum.real**2 + spectrum.imag**2
    return (power if magnitude_squared else np.sqrt(power)).astype(np.float32)


@lru_cache(maxsize=8)
def mel_weights(
    input_length: int, sample_rate: float, channels: int, lower: float, upper: float
) -> tuple[int, int, np.ndarray]:
    """``MfccMelFilterbank::Initialize`` as a matrix: (start bin, end bin, weights ``[end - start + 1, channels]``),
    so that the filterbank of a magnitude frame ``m`` is ``m[start:end + 1] @ weights``."""

    def to_mel(f: np.ndarray | float) -> np.ndarray:
        return 1127.0 * np.log(1.0 + np.asarray(f, dtype=np.float64) / 700.0)

    mel_low, mel_high = float(to_mel(lower)), float(to_mel(upper))
    spacing = (mel_high - mel_low) / (channels + 1)
    centres = mel_low + spacing * np.arange(1, channels + 2)  # one more at the top: the last triangle's right edge
    hz_per_bin = 0.5 * sample_rate / (input_length - 1)
    start = int(1.5 + lower / hz_per_bin)  # DC always excluded
    end = int(upper / hz_per_bin)
    table = np.zeros((input_length, channels), dtype=np.float64)
    channel = 0
    for i in range(start, min(end, input_length - 1) + 1):
        melf = float(to_mel(i * hz_per_bin))
        while channel < channels and centres[channel] < melf:
            channel += 1
        band = channel - 1  # the channel whose right (falling) side this bin is on; -1: below the first centre
        if band >= 0:
            weight = (centres[band + 1] - melf) / (centres[band + 1] - centres[band])
            table[i, band] += weight
        else:
            weight = (centres[0] - melf) / (centres[0] - mel_low)
        if band + 1 < channels:
            table[i, band + 1] += 1.0 - weight  # the next channel's rising side
    return start, end, table[start : end + 1]


@lru_cache(maxsize=8)
def dct_matrix(input_length: int, coefficient_count: int) -> np.ndarray:
    """``MfccDct``: ``[input_length, coefficient_count]``, ``sqrt(2/N) cos(πi(j + 1/2)/N)``."""
    i = np.arange(coefficient_count)[None, :]
    j = np.arange(input_length)[:, None]
    return math.sqrt(2.0 / input_length) * np.cos(i * (math.pi / input_length) * (j + 0.5))


def mfcc(
    spectrogram: np.ndarray,
    sample_rate: float,
    *,
    upper_frequency_limit: float = 4000.0,
    lower_frequency_limit: float = 20.0,
    filterbank_channel_count: int = 40,
    dct_coefficient_count: int = 13,
) -> np.ndarray:
    """``Mfcc`` of a spectrogram ``[frames, bins]``: float32 ``[frames, dct_coefficient_count]``.

    Like the op, it takes the square root of its input, which is meant to be ``AudioSpectrogram``'s
    ``magnitude_squared=True`` output (the DS-CNN graphs' is)."""
    s = np.asarray(spectrogram, dtype=np.float32).astype(np.float64)
    start, end, weights = mel_weights(
        s.shape[-1], float(sample_rate), filterbank_channel_count, lower_frequency_limit, upper_frequency_limit
    )
    if s.shape[-1] <= end:
        raise ValueError(f"{s.shape[-1]} spectrogram bins: too few for a filterbank up to {upper_frequency_limit} Hz")
    mel = np.sqrt(s[..., start : end + 1]) @ weights
    log_mel = np.log(np.maximum(mel, FILTERBANK_FLOOR))
    return (log_mel @ dct_matrix(filterbank_channel_count, dct_coefficient_count)).astype(np.float32)
