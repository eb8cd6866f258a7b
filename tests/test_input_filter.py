"""Step 1's input filter follows the data (biobiped_planning.filtering.noise_cutoffs): a recording
of encoders (a grid of 2 pi / counts and white noise) has a flat noise floor at the top of its
spectrum, exact samples have none; the cutoff is where the spectrum falls to twice that floor.
And the guard that refuses a plan asking more than DEMAND_MULTIPLE x the current limit."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

PERIOD = 1e-3
COUNTS = 16384
NOISE_DEG = 0.01


def encoder_std() -> float:
    """The per-sample std of a 14-bit encoder's reading with 0.01 deg of white noise [rad]: the
    grid's rounding, uniform over a step (step^2 / 12), and the noise, independent."""
    step = 2 * math.pi / COUNTS
    return math.sqrt(step**2 / 12 + math.radians(NOISE_DEG) ** 2)


def leg_motion(t: np.ndarray) -> np.ndarray:
    """Three joints moving at 2 Hz with harmonics falling as 1/h^4 (a smooth periodic motion)."""
    out = np.zeros((t.size, 3))
    rng = np.random.default_rng(3)
    for j in range(3):
        for h in range(1, 40):
            out[:, j] += 0.4 / h**4 * np.sin(2 * np.pi * 2.0 * h * t + rng.uniform(0, 2 * np.pi))
    return out


def measured(x: np.ndarray, seed: int = 0) -> np.ndarray:
    from biobiped_sim.sensors import quantize

    noisy = x + np.random.default_rng(seed).normal(0.0, math.radians(NOISE_DEG), x.shape)
    return quantize(noisy, COUNTS)


def test_the_noise_floor_of_an_encoder_is_found_and_exact_samples_have_none():
    from biobiped_planning.filtering import noise_cutoffs

    t = np.arange(5000) * PERIOD
    exact = leg_motion(t)
    estimate = noise_cutoffs(measured(exact), PERIOD)
    assert estimate.white.all()
    assert np.allclose(estimate.noise_std, encoder_std(), rtol=0.15), (np.degrees(estimate.noise_std), encoder_std())
    assert np.all((estimate.cutoff > 10.0) & (estimate.cutoff < 250.0)), estimate.cutoff
    none = noise_cutoffs(exact, PERIOD)
    assert not none.white.any() and np.all(none.cutoff == 0.0)
    assert "exact samples" in none.text(["a", "b", "c"])


def test_the_chosen_cutoff_recovers_the_motion_and_its_acceleration_better_than_the_samples():
    from biobiped_planning.filtering import derivative, lowpass_columns, noise_cutoffs

    t = np.arange(5000) * PERIOD
    exact = leg_motion(t)
    samples = measured(exact, seed=1)
    cut = noise_cutoffs(samples, PERIOD).cutoff
    filtered = lowpass_columns(samples, cut, PERIOD)
    inner = slice(250, -250)                    # away from the filter's ends

    def accel(x):
        return derivative(derivative(x, PERIOD), PERIOD)[inner]

    raw_error = np.sqrt(np.mean((accel(samples) - accel(exact)) ** 2, axis=0))
    filtered_error = np.sqrt(np.mean((accel(filtered) - accel(exact)) ** 2, axis=0))
    assert np.all(filtered_error < raw_error / 10), (filtered_error, raw_error)
    assert np.all(np.sqrt(np.mean((filtered - exact)[inner] ** 2, axis=0)) < encoder_std())
    # and a cutoff far below the chosen one loses the motion itself
    low = lowpass_columns(samples, cut / 8, PERIOD)
    assert np.all(np.sqrt(np.mean((accel(low) - accel(exact)) ** 2, axis=0)) > filtered_error)


def test_a_plan_that_asks_beyond_the_multiple_is_refused_by_the_controller_and_flagged(config):
    from biobiped_bringup.configs import controller_config
    from biobiped_control.controller import Controller
    from biobiped_model.trajectory import DEMAND_MULTIPLE, demand_problem
    from biobiped_planning.excitation import excitation
    from biobiped_planning.feasibility import report

    plan = excitation(config, 2.0, 2, 0.0)
    cfg = controller_config(None, "feedforward_pd", [])
    assert demand_problem(plan, cfg.limits.current) is None
    Controller(cfg, config, plan)
    limit = cfg.limits.current
    current = plan.feedforward_current.copy()
    current[700, 4] = 1.01 * DEMAND_MULTIPLE * limit
    bad = dataclasses.replace(plan, feedforward_current=current)
    problem = demand_problem(bad, limit)
    assert problem is not None and "right_knee" in problem and "0.700 s" in problem
    with pytest.raises(ValueError, match="plan refused: the plan asks right_knee"):
        Controller(cfg, config, bad)
    assert not report(bad, config).feasible and "refuses such a plan" in report(bad, config).text()
    current[700, 4] = 0.99 * DEMAND_MULTIPLE * limit
    Controller(cfg, config, dataclasses.replace(plan, feedforward_current=current))


def test_a_plan_from_a_recording_with_encoder_noise_is_filtered_by_its_floor_and_within_the_multiple(config):
    """The robot's own encoders (ROBOT_SENSORS: 14-bit joints, 0.01 deg of noise) on the nominal
    robot's open loop; Steps 1-2 on its joint angles alone (the positions route)."""
    from biobiped_bringup import pipeline
    from biobiped_bringup.configs import controller_config, planning_config
    from biobiped_control.controller import Controller
    from biobiped_model.config import ROBOT_SENSORS, joint_names
    from biobiped_model.trajectory import DEMAND_MULTIPLE, demand_problem

    robot = config.replace(**ROBOT_SENSORS)
    planning = planning_config(None, [], 2.0, 4)
    runner = pipeline.InProcess(robot, config, planning, 2.0, 4)
    runner.run("open_loop", None)
    recording = runner.recording("open_loop")
    plan = pipeline.make_plan(recording, config, planning, "positions")
    note = next(n for n in plan.notes if "input filter" in n)
    for name in joint_names():
        assert f"{name} " in note
    step = 2 * math.pi / ROBOT_SENSORS["sensors.joint_counts"]
    expected = math.sqrt(step**2 / 12 + math.radians(ROBOT_SENSORS["sensors.joint_noise_deg"]) ** 2)
    from biobiped_planning.filtering import noise_cutoffs

    estimate = noise_cutoffs(recording.position, PERIOD)
    assert np.allclose(estimate.noise_std, expected, rtol=0.15), np.degrees(estimate.noise_std)
    assert np.all((estimate.cutoff >= 40.0) & (estimate.cutoff <= 300.0)), estimate.cutoff
    for name, cut in zip(joint_names(), estimate.cutoff, strict=True):
        assert f"{name} {cut:.0f} Hz" in note
    cfg = controller_config(None, "feedforward_pd", [])
    limit = cfg.limits.current
    assert plan.peak_current()[1] <= DEMAND_MULTIPLE * limit, plan.peak_current()
    Controller(cfg, config, plan)
    # the same recording planned without the filter: the noise through four derivatives is refused
    unfiltered = pipeline.make_plan(recording, config, dataclasses.replace(
        planning, filtering=dataclasses.replace(planning.filtering, angles="none")), "positions")
    assert demand_problem(unfiltered, limit) is not None, unfiltered.peak_current()
    with pytest.raises(ValueError, match="plan refused"):
        Controller(cfg, config, unfiltered)
    # exact samples: no floor, no filter, the same plan as before the rule existed
    truth = runner.truth("open_loop")
    exact = pipeline.make_plan(truth, config, planning, "positions")
    assert any("exact samples" in n for n in exact.notes)


def test_a_refused_route_is_named_and_the_others_still_run(config, monkeypatch):
    """The study's routes on one open loop: a route whose plan the controller would refuse is not
    run and says why; a refused first route (the study's own) is an error."""
    from biobiped_bringup import pipeline
    from biobiped_bringup.configs import planning_config
    from biobiped_design.robustness import summarize
    from biobiped_model.trajectory import DEMAND_MULTIPLE

    planning = planning_config(None, [], 2.0, 2)
    runner = pipeline.InProcess(config, config, planning, 2.0, 2)
    make_plan = pipeline.make_plan

    def spiked(recorded, model, planning, reference="paper"):
        plan = make_plan(recorded, model, planning, reference)
        if reference != "positions":
            return plan
        current = plan.feedforward_current.copy()
        current[100, 1] = 2 * DEMAND_MULTIPLE * runner.controllers["model_based"].limits.current
        return dataclasses.replace(plan, feedforward_current=current)

    monkeypatch.setattr(pipeline, "make_plan", spiked)
    said = []
    outcome = pipeline.hop(runner, config, planning, ("paper", "positions"), say=said.append)
    assert set(outcome.routes) == {"paper"} and set(outcome.refused) == {"positions"}
    assert "left_knee_motor" in outcome.refused["positions"] and any("refused" in s for s in said)
    row = pipeline.hop_figures(outcome, 2.0, 2)
    assert row["positions:refused"].startswith("plan refused") and row["positions:model_based_hops"] is False
    summary = summarize([{"status": "ok", "sample": 0, **row}], ("paper", "positions"))
    assert summary["routes"]["positions"]["refused"] == [0] and "median_sigma_q_deg" not in summary["routes"]["positions"]
    assert "median_sigma_q_deg" in summary["routes"]["paper"]
    with pytest.raises(pipeline.PipelineError, match="the positions route's plan: plan refused"):
        pipeline.hop(runner, config, planning, ("positions",))
