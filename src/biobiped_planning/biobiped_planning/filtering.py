"""Zero-phase low-pass filtering and differentiation of uniformly sampled signals.

Step 2 differentiates its inputs implicitly up to four times (tau_e,J already holds q_ddot, and
theta_ddot is taken of theta(q, tau)), so it filters (paper §4): a Butterworth filter run
forwards and backwards (scipy's filtfilt), which has no phase lag — the filtered signal is not
delayed against the unfiltered one — and twice the order's roll-off.
"""

from __future__ import annotations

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
