"""Feasibility before execution (biobiped_planning.feasibility, `biobiped plan`): what a plan asks
that the actuation cannot give, per joint or motor, time span and reason."""

from __future__ import annotations

import re

import numpy as np
import pytest

from biobiped_bringup.cli import main
from biobiped_model.config import load_plant_config
from biobiped_model.trajectory import MotorTrajectory, Violation
from biobiped_planning import feasibility


def trajectory(current=0.0, violations=()):
    n = 101
    z = np.zeros((n, 6))
    i = np.full((n, 6), 0.0)
    i[40:60, 2] = current
    return MotorTrajectory("model_based", np.arange(n) * 1e-3, z, z, z, z, z, i, z, z, tuple(violations))


def test_a_plan_within_the_actuation_is_feasible_and_limits_are_named(config):
    ok = feasibility.report(trajectory(), config)
    assert ok.feasible and ok.text().startswith("feasible")
    over = feasibility.report(trajectory(current=45.0, violations=[Violation("push", "left_knee", 0.01, 0.02, -5.0)]),
                              config)
    assert not over.feasible
    kinds = {(v.kind, v.name) for v in over.spans}
    assert kinds == {("current", "left_ankle_motor"), ("push", "left_knee")}
    assert abs(over.infeasible_time["left_ankle_motor"] - 0.020) < 1e-12      # 20 samples of 1 ms
    text = over.text()
    assert "left_ankle_motor" in text and "drive's limit" in text and "0.040 s to 0.059 s" in text
    assert "left_knee" in text and "would have to push" in text
    ideal = feasibility.report(trajectory(current=45.0), config.ideal())     # no current limit in the ideal drive
    assert ideal.feasible


def test_biobiped_plan_reports_a_keyframe_reference_the_actuation_cannot_realise(tmp_path, capsys):
    # a squat whose feet slide on the ground (the trunk is on its rail): friction turns the knee's
    # torque to flexion on the way up, which the knee's u-SEA (an extensor cable) cannot give
    reference = tmp_path / "squat.yaml"
    reference.write_text("keyframes:\n  periodic: true\n  times: [0.0, 0.5, 1.0]\n"
                         "  postures_deg: [[26, -63, 13], [18, -40, -2], [26, -63, 13]]\n")
    out = tmp_path / "plan"
    assert main(["plan", str(reference), "--out", str(out)]) == 0
    text = capsys.readouterr().out
    assert "Step 1: prescribed" in text and "NOT feasible" in text
    # the knee's cause in the summary (the span list, in time order, may reach it after its first lines)
    assert re.search(r"left_knee: \d+ ms \([\d.]+ % of the plan\) — the u-SEA would have to push", text), text
    for name in ("plan.npz", "feasibility.txt", "plan.png", "config.yaml"):
        assert (out / name).stat().st_size > 0
    plan = MotorTrajectory.load(out / "plan.npz")
    assert plan.time.size == 1001
    shares = feasibility.structure_shares(plan, load_plant_config())
    given = sum(shares.values())           # what the structures give at the planned theta_d
    asked = plan.joint_torque[:, :3]       # tau_hat_e,J of Step 1
    push = np.zeros(plan.time.size, bool)
    for v in plan.violations:
        if v.kind == "push" and v.name == "left_knee":
            push[int(round(v.start / 1e-3)):int(round(v.end / 1e-3)) + 1] = True
    assert np.median(np.abs(given - asked)[~push]) < 0.05          # the structures give what is asked ...
    assert np.median(np.abs(given[push, 1] - asked[push, 1])) > 1.0  # ... except where the cable would push


def test_biobiped_plan_refuses_what_it_cannot_read(tmp_path, capsys):
    assert main(["plan", str(tmp_path / "nothing.csv")]) == 2
    assert "no such file" in capsys.readouterr().err
    odd = tmp_path / "motion.txt"
    odd.write_text("x")
    assert main(["plan", str(odd)]) == 2
    assert "give --source" in capsys.readouterr().err
    bad = tmp_path / "bad.yaml"
    bad.write_text("keyframes:\n  times: [0, 1]\n  posture: [[1, 2, 3]]\n")
    assert main(["plan", str(bad)]) == 2
    assert "unknown key 'posture'" in capsys.readouterr().err


def test_the_output_filter_is_fitted_to_the_drive_per_motor(config):
    """Step 2 on the nominal robot's own open loop (the paper route) with the paper's inverse: at
    150 Hz the knee's and ankle's plans ask several times the drive's 15 A (the guides' friction and
    the play the inverse neglects, differentiated twice); fitted, each such motor's theta_d is
    low-passed at the highest rung within the limit, the hips (beyond it at every rung: a stance
    demand, not a peak) keep 150 Hz, and the plan says so."""
    import dataclasses

    from biobiped_bringup import pipeline
    from biobiped_bringup.configs import planning_config
    from biobiped_model.config import motor_names
    from biobiped_planning.steps import DRIVE_FIT_RUNGS

    planning = planning_config(None, [], 2.0, 4)
    runner = pipeline.InProcess(config, config, planning, 2.0, 4)
    runner.run("open_loop", None)
    truth = runner.truth("open_loop")
    unfitted = pipeline.make_plan(truth, config, dataclasses.replace(
        planning, filtering=dataclasses.replace(planning.filtering, drive_fit=False)), "paper")
    fitted = pipeline.make_plan(truth, config, planning, "paper")
    limit = config.drive.current_limit
    before, after = (np.abs(p.feedforward_current).max(axis=0) for p in (unfitted, fitted))
    lowered = [j for j, name in enumerate(motor_names()) if f"{name} " in fitted.notes[0].split(";")[0]]
    assert lowered and all(before[j] > limit >= after[j] for j in lowered), (before, after, fitted.notes)
    for j, name in enumerate(motor_names()):
        if j not in lowered:           # kept at 150 Hz: the same angles as unfitted
            np.testing.assert_allclose(fitted.position[:, j], unfitted.position[:, j], atol=1e-12)
            assert before[j] <= limit or f"{name} (" in fitted.notes[0].split(";")[1]
    lowest = 150.0 * 2.0 ** (-(DRIVE_FIT_RUNGS - 1) / 2.0)
    assert lowest == pytest.approx(13.26, abs=0.01)
