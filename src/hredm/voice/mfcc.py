"""The MLPerf Tiny keyword-spotting model's front end in numpy: one second of audio → 49 × 10 MFCCs.

What upstream computes (mlcommons/tiny ``1afd2c98``, ``keyword_spotting/get_dataset.py``, with TensorFlow):

1. the clip as float, **divided by its maximum** (``wav / reduce_max(wav)``: the largest sample, not the largest
   magnitude), then zero-padded at the end to 16,000 samples;
2. ``tf.signal.stft``: 480-sample windows (TensorFlow's periodic Hann), 320 samples apart, no padding at the end
   (1 + (16000 − 480) // 320 = 49 frames), each zero-padded to a 512-point FFT; the magnitude (257 bins);
3. ``tf.signal.linear_to_mel_weight_matrix(40, 257, 16000, 20, 4000)``: HTK mel (``1127 ln(1 + f/700)``), 42
   edges evenly spaced in mel, triangles evaluated at the mel of each bin's frequency, the DC bin's row zero;
4. ``log(mel + 1e-6)``;
5. ``tf.signal.mfccs_from_log_mel_spectrograms``: an unnormalised DCT-II (``2 Σ x_n cos(π k (2n + 1) / 2N)``)
   times ``1/sqrt(2N)``, N = 40; the first 10 coefficients.

This module computes the same in float64 (TensorFlow works in float32; the difference is far below what the
network's output shows, see tests/voice/test_kws.py).

What upstream never had to decide, decided here:

- **Length.** A clip shorter than one second is zero-padded at its end (as upstream); a longer one is cut to its
  first second (upstream would fail). The maximum is taken over what is kept. :mod:`hredm.voice.kws` places
  utterances of other lengths in one-second windows itself.
- **No signal.** A clip whose largest sample is below :data:`FLOOR` (all zeros, all negative, a microphone's
  idle hiss of a few steps of 16-bit audio), an empty clip and one with a NaN or infinite sample are not
  features of anything: dividing by such a maximum is a division by zero, flips the sign of the waveform, or
  raises hiss to full scale, none of which the network was trained on. :func:`mfcc` returns ``None`` for them and
  :func:`mfcc_batch` marks them; the caller must take them for "no word" (:mod:`hredm.voice.kws` reports them as
  silence without running the network). Clips at or above the floor are computed exactly as upstream, including
  clipped ones and ones whose negative half is larger than their positive (they then exceed -1 after division,
  as upstream's do).
"""

from __future__ import annotations

from functools import lru_cache

import numpy as np

RATE = 16_000
"""Samples per second."""
SAMPLES = RATE
"""One clip: one second."""
WINDOW, HOP, FFT = 480, 320, 512
"""30 ms windows every 20 ms, zero-padded to 512 points."""
FRAMES = 1 + (SAMPLES - WINDOW) // HOP
"""49: ``tf.signal.stft`` with ``pad_end=False`` frames only whole windows."""
N_MELS, LOW_HZ, HIGH_HZ = 40, 20.0, 4000.0
COEFFICIENTS = 10
LOG_OFFSET = 1e-6
FULL_SCALE_INT = 32768.0
"""Integer samples are 16-bit: this is their full scale (floats' is 1.0)."""
FLOOR = 16 / FULL_SCALE_INT
"""The smallest maximum a clip must reach to be judged, as a share of full scale: 16 steps of 16-bit audio
(−66 dBFS). The quietest word in ``speech_dev`` peaks at 62 steps; a microphone's idle hiss stays below this."""


@lru_cache(maxsize=1)
def hann_window() -> np.ndarray:
    """``tf.signal.hann_window(480)``: periodic, ``0.5 − 0.5 cos(2π n / 480)``."""
    n = np.arange(WINDOW, dtype=np.float64)
    return 0.5 - 0.5 * np.cos(2.0 * np.pi * n / WINDOW)


def _hz_to_mel(hz: np.ndarray | float) -> np.ndarray:
    return 1127.0 * np.log1p(np.asarray(hz, np.float64) / 700.0)


@lru_cache(maxsize=1)
def mel_matrix() -> np.ndarray:
    """``tf.signal.linear_to_mel_weight_matrix(40, 257, 16000, 20, 4000)``: shape (257, 40).

    As TensorFlow builds it: the bins' frequencies are ``linspace(0, 8000, 257)`` with the DC bin left out (its
    row is zero), each bin's weight in band i is the triangle ``min(rising, falling)`` (at least 0) between the
    band's lower and upper edges, evaluated on the mel scale (not in Hz).
    """
    bins = np.linspace(0.0, RATE / 2, FFT // 2 + 1)[1:]
    mel = _hz_to_mel(bins)[:, None]
    edges = np.linspace(_hz_to_mel(LOW_HZ), _hz_to_mel(HIGH_HZ), N_MELS + 2)
    lower, centre, upper = edges[:-2][None], edges[1:-1][None], edges[2:][None]
    rising = (mel - lower) / (centre - lower)
    falling = (upper - mel) / (upper - centre)
    weights = np.maximum(0.0, np.minimum(rising, falling))
    return np.concatenate([np.zeros((1, N_MELS)), weights])


@lru_cache(maxsize=1)
def dct_matrix() -> np.ndarray:
    """``tf.signal.mfccs_from_log_mel_spectrograms``'s first 10 rows as a (40, 10) matrix: DCT-II without
    normalisation (``2 Σ x_n cos(π k (2n + 1) / 2N)``) times ``1/sqrt(2N)``. Row k = 0 is therefore
    ``Σ x_n / sqrt(20)``, not the orthonormal ``Σ x_n / sqrt(40)``."""
    n = np.arange(N_MELS)[:, None]
    k = np.arange(COEFFICIENTS)[None]
    return 2.0 * np.cos(np.pi * k * (2 * n + 1) / (2 * N_MELS)) / np.sqrt(2.0 * N_MELS)


def _as_clips(windows: np.ndarray) -> np.ndarray:
    """``windows`` (n, length) as float64 on the full scale of 1.0, cut or zero-padded to :data:`SAMPLES`."""
    scale = FULL_SCALE_INT if np.issubdtype(windows.dtype, np.integer) else 1.0
    x = windows.astype(np.float64) / scale
    if x.shape[1] >= SAMPLES:
        return x[:, :SAMPLES]
    return np.pad(x, ((0, 0), (0, SAMPLES - x.shape[1])))


def mfcc_batch(windows: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The MFCCs of many clips at once.

    Args:
        windows: Shape (n, length): int16 samples (any integer type is taken as 16-bit), or floats with full scale
            1.0. Each row is one clip, zero-padded at its end or cut to its first second (module docstring).

    Returns:
        ``(features, judged)``: float32 features of shape (n, 49, 10), and a bool array of shape (n,) that is
        False where a clip has no signal (module docstring: its maximum is below :data:`FLOOR`, it is empty, or it
        holds a NaN or infinity); those rows are zeros, never to be given to the network as a clip.

    Raises:
        ValueError: If ``windows`` is not two-dimensional.
    """
    windows = np.asarray(windows)
    if windows.ndim != 2:
        raise ValueError(f"windows must be (n, samples), got shape {windows.shape}")
    n = windows.shape[0]
    out = np.zeros((n, FRAMES, COEFFICIENTS), np.float32)
    if n == 0 or windows.shape[1] == 0:
        return out, np.zeros(n, bool)
    x = _as_clips(windows)
    finite = np.isfinite(x).all(axis=1)
    peak = np.where(finite, np.max(np.where(np.isfinite(x), x, 0.0), axis=1), 0.0)
    judged = finite & (peak >= FLOOR)
    if not judged.any():
        return out, judged
    x = x[judged] / peak[judged, None]  # upstream: wav / reduce_max(wav), the signed maximum
    frames = np.lib.stride_tricks.sliding_window_view(x, WINDOW, axis=1)[:, ::HOP][:, :FRAMES]
    magnitude = np.abs(np.fft.rfft(frames * hann_window(), n=FFT, axis=-1))
    log_mel = np.log(magnitude @ mel_matrix() + LOG_OFFSET)
    out[judged] = (log_mel @ dct_matrix()).astype(np.float32)
    return out, judged


def mfcc(samples: np.ndarray) -> np.ndarray | None:
    """The model's input for one clip: 49 frames × 10 MFCCs, float32.

    Args:
        samples: One clip, 16 kHz mono: int16 samples or floats with full scale 1.0. Zero-padded at the end to
            one second, or cut to its first second.

    Returns:
        Shape (49, 10), or ``None`` if the clip has no signal (the module docstring says when): the caller must
        take it for "no word".
    """
    features, judged = mfcc_batch(np.asarray(samples).reshape(1, -1))
    return features[0] if judged[0] else None
