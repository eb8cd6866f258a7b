"""Zero-phase low-pass filtering and differentiation of uniformly sampled signals.

Step 2 differentiates its inputs implicitly up to four times (tau_e,J already holds q_ddot, and
theta_ddot is taken of theta(q, tau)), so it filters (paper §4): a Butterworth filter run
forwards and backwards (scipy's filtfilt), which has no phase lag — the filtered signal is not
delayed against the unfiltered one — and twice the order's roll-off.
"""

from __future__ import annotations

import dataclasses

import numpy as np
from scipy import signal

from biobiped_planning.errors import PlanningError


class FilterError(PlanningError):
    """A signal is too short for its filter."""


def lowpass(x: np.ndarray, cutoff: float, sample_period: float, order: int = 2, what: str = "signal") -> np.ndarray:
    """Zero-phase Butterworth low-pass along axis 0.

    Args:
        x: Samples, shape (N, ...).
        cutoff: -3 dB frequency of one pass [Hz]; 0 (or at/above Nyquist) leaves x unchanged.
        sample_period: [s].
        order: Per pass.
        what: Name of the signal for error messages.

    Raises:
        FilterError: fewer samples than the filter needs to settle at both ends.
    """
    x = np.asarray(x, float)
    nyquist = 0.5 / sample_period
    if cutoff <= 0.0 or cutoff >= nyquist:
        return x.copy()
    b, a = signal.butter(order, cutoff / nyquist)
    padlen = 3 * max(len(a), len(b))
    needed = max(padlen + 1, int(np.ceil(2.0 / (cutoff * sample_period))))
    if x.shape[0] < needed:
        raise FilterError(f"{what}: {x.shape[0]} samples ({x.shape[0] * sample_period:.3f} s) are too short for "
                          f"the {cutoff:g} Hz filter; it needs at least {needed} ({needed * sample_period:.3f} s)")
    return signal.filtfilt(b, a, x, axis=0)


def derivative(x: np.ndarray, sample_period: float) -> np.ndarray:
    """Second-order central differences along axis 0 (one-sided, second order at the ends)."""
    return np.gradient(np.asarray(x, float), sample_period, axis=0, edge_order=2)


# The input filter chosen from the data (Step 1's input: a recording's joint angles). Encoders add
# white noise: quantization (step^2 / 12 per sample) and their own noise; a leg's motion is a
# low-pass signal whose spectrum falls steeply above its first harmonics. So the samples' power
# spectrum has a flat floor where the motion has fallen below the noise, and nothing else is flat.
NOISE_BAND = (0.7, 1.0)     # of Nyquist: the floor is read here (350-500 Hz at 1 kHz), above any leg motion's band
FLATNESS_BAND = (0.5, 0.7)  # of Nyquist: a white floor holds as much power here as in NOISE_BAND
WHITE_RATIO = 2.0           # ... within this factor (white noise: 1; the exact simulator's hop falls 9-18x there)
CROSSOVER = 2.0             # the cutoff: where the spectrum falls to this x the floor, the motion's power equal to the
                            # noise's — the crossover at which the Wiener filter S/(S + N) passes half, whatever
                            # derivative is taken after it (differentiating scales S and N alike)
LOWEST_CUTOFF = 5.0         # Hz: below this the floor rule would take the motion itself (a 2 Hz hop's 2nd harmonic)
SEGMENT = 1024              # samples per Welch segment (about 1 Hz of resolution at 1 kHz)


@dataclasses.dataclass(frozen=True)
class NoiseEstimate:
    """What :func:`noise_cutoffs` read of each column's spectrum."""

    floor: np.ndarray       # (M,) the noise floor's one-sided density [unit^2/Hz]; 0 where there is none
    white: np.ndarray       # (M,) bool: a white floor was found
    cutoff: np.ndarray      # (M,) [Hz]: the -3 dB frequency chosen (0: no filter)
    noise_std: np.ndarray   # (M,) the floor as a per-sample standard deviation [unit]

    def text(self, names) -> str:
        """One line per column: its floor and cutoff, or that the data is exact."""
        if not self.white.any():
            return "no noise floor in the data (exact samples): no input filter"
        parts = []
        for name, white, cut, std in zip(names, self.white, self.cutoff, self.noise_std, strict=True):
            parts.append(f"{name} {cut:.0f} Hz (noise {np.degrees(std) * 1e3:.1f} mdeg)" if white
                         else f"{name} none (no floor)")
        return "input filter from the data's noise floor: " + ", ".join(parts)


def noise_cutoffs(x: np.ndarray, sample_period: float) -> NoiseEstimate:
    """The input filter's cutoff per column of ``x`` (N, M), chosen from the samples themselves.

    The rule (its basis above :data:`NOISE_BAND`): Welch's power spectral density of each column
    (segments of :data:`SEGMENT`, linear detrend); the floor is its mean over :data:`NOISE_BAND`
    of Nyquist (the mean, not the median: a periodogram's bins are chi-square distributed, their
    median 4-11 % below their mean for the 3-9 segments of a 2-5 s recording), and it is white —
    noise, not motion — when the mean over :data:`FLATNESS_BAND` is within :data:`WHITE_RATIO` of
    it. Then the cutoff is the lowest frequency above :data:`LOWEST_CUTOFF` where the density
    (its mean over +-10 % of the frequency) falls to :data:`CROSSOVER` x the floor. A column
    without a white floor (exact samples, the simulator's truth) gets none (0).
    """
    from scipy import signal as sp  # noqa: PLC0415

    x = np.asarray(x, float)
    n, m = x.shape
    nyquist = 0.5 / sample_period
    floor, white, cutoff = np.zeros(m), np.zeros(m, bool), np.zeros(m)
    if n < 2 * SEGMENT // 4:
        return NoiseEstimate(floor, white, cutoff, np.zeros(m))
    freq, density = sp.welch(x, fs=1.0 / sample_period, nperseg=min(SEGMENT, n), detrend="linear", axis=0)
    top = (freq >= NOISE_BAND[0] * nyquist) & (freq <= NOISE_BAND[1] * nyquist)
    flat = (freq >= FLATNESS_BAND[0] * nyquist) & (freq < FLATNESS_BAND[1] * nyquist)
    for j in range(m):
        level = float(np.mean(density[top, j]))
        if not level > 0.0 or np.mean(density[flat, j]) > WHITE_RATIO * level:
            continue
        floor[j], white[j] = level, True
        for k in np.flatnonzero(freq >= LOWEST_CUTOFF):
            window = (freq >= freq[k] * 0.9) & (freq <= freq[k] * 1.1)
            if np.mean(density[window, j]) <= CROSSOVER * level:
                cutoff[j] = float(freq[k])
                break
        else:
            cutoff[j] = 0.0
    # the one-sided density of white noise of variance s^2 sampled every T is 2 s^2 T
    return NoiseEstimate(floor, white, cutoff, np.sqrt(floor / (2.0 * sample_period)))


def lowpass_columns(x: np.ndarray, cutoffs, sample_period: float, order: int = 2, what: str = "signal") -> np.ndarray:
    """:func:`lowpass` of each column of ``x`` (N, M) with its own cutoff (0: unchanged)."""
    x = np.asarray(x, float)
    out = x.copy()
    for j, cut in enumerate(np.broadcast_to(np.asarray(cutoffs, float), (x.shape[1],))):
        out[:, j] = lowpass(x[:, j], float(cut), sample_period, order, f"{what} [{j}]")
    return out
