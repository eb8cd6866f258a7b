"""The calibration's objective (scripts/calibrate.py) reads only what the paper reports of its
open loop: a candidate's score comes from the open-loop run alone, never from the model-based run
or the comparison (sigma_q, the energy ratio)."""

from __future__ import annotations

import pathlib
import sys

import pytest

sys.path.insert(0, str(pathlib.Path(__file__).resolve().parents[1] / "scripts"))


def test_the_cost_reads_the_open_loop_figures_only():
    import calibrate

    open_loop = {"duty_factor": 0.30, "hop_height_m": 0.22, "spread": 0.01}
    base = calibrate.cost(open_loop)                     # no comparison figure is even given
    assert base > 0 and calibrate.cost(dict(open_loop, duty_factor=calibrate.PAPER_DUTY,
                                            hop_height_m=calibrate.PAPER_HOP)) < base
    with_comparison = dict(open_loop, sigma_q_deg=[9.0, 9.0, 9.0], energy_ratio=2.0)
    assert calibrate.cost(with_comparison) == base


def test_a_candidate_is_scored_without_running_the_model_based_run(monkeypatch):
    import calibrate

    runs = []
    monkeypatch.setattr(calibrate, "open_loop", lambda sets: runs.append(sets) or
                        {"duty_factor": 0.26, "hop_height_m": 0.25, "spread": 0.0})

    def comparison(*args, **kwargs):
        raise AssertionError("the search ran the comparison")

    monkeypatch.setattr(calibrate, "evaluate", comparison)
    monkeypatch.setattr(calibrate.pipeline, "hop", comparison)
    x, score, figures = calibrate._scored((calibrate.np.array([16.76, 0.1582, 0.0475, 20.0, 0.0427, 4.9676, 208.1,
                                                                1.23, 0.14858, 145.9]), []))
    assert len(runs) == 2 and score == pytest.approx(calibrate.cost(figures))      # the candidate and its nudge
