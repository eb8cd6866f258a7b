"""Designed references: keyframes and the mean cycle of a recording, with their
own smooth derivatives."""

from __future__ import annotations

import numpy as np
import pytest

from biobiped_planning.reference import InvalidReferenceError, JointReference, keyframes, mean_cycle, settled_cycles
from biobiped_planning.steps import smooth_derivatives

FLEX, EX = [26.0, -63.0, 13.0], [13.0, -26.0, -13.0]


def test_keyframes_pass_through_their_postures_at_their_times():
    ref = keyframes([0.0, 0.2, 0.5], [FLEX, EX, FLEX], 1e-3)
    assert ref.time[-1] == pytest.approx(0.5) and ref.position.shape == (501, 6)
    for t, posture in ((0.0, FLEX), (0.2, EX), (0.5, FLEX)):
        k = int(round(t / 1e-3))
        np.testing.assert_allclose(np.degrees(ref.position[k]), posture * 2, atol=1e-9)
    # clamped: at rest at both ends
    np.testing.assert_allclose(ref.smooth([0.0, 0.5], 1), 0.0, atol=1e-9)


def test_a_periodic_reference_joins_smoothly_and_repeats():
    ref = keyframes([0.0, 0.25, 0.5], [FLEX, EX, FLEX], 1e-3, periodic=True, repeat=4)
    assert ref.duration == pytest.approx(2.0)
    for nu in (0, 1, 2):
        before, after = ref.smooth([0.5 - 1e-9], nu), ref.smooth([0.5 + 1e-9], nu)
        np.testing.assert_allclose(before, after, atol=1e-4 * (1 + np.abs(before).max()))
    np.testing.assert_allclose(ref.position[250], ref.position[1250], atol=1e-12)


def test_derivatives_come_from_the_smooth_form_not_from_differences():
    ref = keyframes([0.0, 0.25, 0.5], [FLEX, EX, FLEX], 1e-3, periodic=True)
    t = np.array([0.1234567])
    q, q_dot, q_ddot = smooth_derivatives(ref, t)
    h = 1e-6
    np.testing.assert_allclose(q_dot, (ref.smooth(t + h) - ref.smooth(t - h)) / (2 * h), rtol=1e-6, atol=1e-6)
    np.testing.assert_allclose(q_ddot, ref.smooth(t, 2))


def test_the_mean_cycle_of_a_noisy_periodic_recording_is_its_cycle():
    rng = np.random.default_rng(0)
    t = np.arange(5001) * 1e-3
    clean = np.radians(20) * np.sin(2 * np.pi * 2.0 * t)[:, None] * np.ones(6)
    drift = np.where(t < 0.5, 0.05, 0.0)[:, None]                    # a first cycle unlike the rest
    recording = JointReference(t, clean + drift + rng.normal(0, 1e-3, clean.shape), None, "test")
    ref = mean_cycle(recording, 2.0, 10)
    assert ref.time.size == 5001 and "mean of cycles 2-10" in ref.source and ref.period == 0.5
    np.testing.assert_allclose(ref.position, clean, atol=1.5e-3)        # the noise averaged 9 times, the first cycle left out
    per = 500
    np.testing.assert_allclose(ref.position[per:2 * per], ref.position[3 * per:4 * per], atol=1e-12)   # strictly periodic


@pytest.mark.parametrize("args, pattern", [
    (([0.0, 0.5, 0.3], [FLEX, EX, FLEX], 1e-3), "times must start at 0 and increase"),
    (([0.0, 0.5], [FLEX, EX], 1e-3, True), "must end in the posture it starts in"),
    (([0.0, 0.5], [[1.0, 2.0], EX], 1e-3), "one posture of 3 or 6 angles"),
    (([0.0, 0.5], [FLEX, EX], 1e-3, False, 3), "needs a periodic reference"),
])
def test_bad_keyframes_are_named(args, pattern):
    with pytest.raises(InvalidReferenceError, match=pattern):
        keyframes(*args)


def test_a_recording_too_short_for_a_mean_cycle_is_refused():
    t = np.arange(600) * 1e-3
    with pytest.raises(InvalidReferenceError, match="holds 1 whole cycles"):
        mean_cycle(JointReference(t, np.zeros((600, 6)), None, "short"), 2.0, 10, skip=1)
    with pytest.raises(InvalidReferenceError, match="holds 0 whole cycles"):
        mean_cycle(JointReference(t[:400], np.zeros((400, 6)), None, "shorter"), 2.0, 10)


def test_the_mean_cycle_leaves_out_the_cycles_before_the_motion_settled():
    t = np.arange(5001) * 1e-3
    clean = np.radians(20) * np.sin(2 * np.pi * 2.0 * t)[:, None] * np.ones(6)
    # the first three cycles 3, 2.5, 2.1 deg off (RMS) in the knee, the later ones 1 deg and less
    offset = np.select([t < 0.5, t < 1.0, t < 1.5, t < 2.0], np.radians([3.0, 2.5, 2.1, 1.0]), 0.0)
    q = clean.copy()
    q[:, 1] += offset
    recording = JointReference(t, q, None, "settling")
    assert settled_cycles(recording, 2.0) == 3
    assert settled_cycles(recording, 2.0, tolerance_deg=0.5) == 4
    ref = mean_cycle(recording, 2.0, 4)
    assert "mean of cycles 4-10" in ref.source
    # the mean, less the ramp that closes the wrap (here the miss of a linear extrapolation of the sine, < 1e-6 rad)
    np.testing.assert_allclose(ref.position[:500, 1], clean[:500, 1] + np.radians(1.0) / 7, atol=1e-6)
