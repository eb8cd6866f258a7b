"""Design studies, dimensioning, robustness and their executors: what they compute,
that they resume and survive failures, and that every executor gives the same rows."""

from __future__ import annotations

import dataclasses
import json
import math

import numpy as np
import pytest

from biobiped_design import design, dimensioning, parallel, robustness
from biobiped_design.sweep import SweepError, run_sweep
from biobiped_model.params import ConfigError
from biobiped_model.trajectory import MotorTrajectory
from biobiped_planning.config import PlanningConfig


# ---------------------------------------------------------------- axes and designs
def test_axes_are_parsed_and_checked_against_the_schema():
    assert design.parse_axis("structures.vas.stiffness=1e4,2e4").values == (1e4, 2e4)
    lin = design.parse_axis("structures.vas.stiffness=8e3:24e3:5").values
    np.testing.assert_allclose(lin, [8e3, 12e3, 16e3, 20e3, 24e3])
    log = design.parse_axis("motor.gear_ratio=33:132:3:log").values
    np.testing.assert_allclose(log, [33, 66, 132])
    assert design.parse_axis("structures.vas.attachment=1:4:4").values == (1, 2, 3, 4)      # an integer key
    grid = design.grid([design.parse_axis("structures.vas.stiffness=1e4,2e4"),
                        design.parse_axis("structures.sol.stiffness=1e4,2e4,3e4")])
    assert len(grid) == 6 and grid[1] == {"structures.vas.stiffness": 1e4, "structures.sol.stiffness": 2e4}
    assert design.design_id(grid[1]) == design.design_id(dict(reversed(list(grid[1].items()))))
    for text, pattern in (("structures.vas.stifness=1,2", "unknown key"),
                          ("structures.vas.stiffness=1e4:2e4:0", "range is empty"),
                          ("structures.vas.stiffness=", "no values"),
                          ("structures.vas.stiffness=-5,1e4", "out of range"),
                          ("structures.vas.stiffness=1:2", "start:stop:n"),
                          ("motor.gear_ratio=0:10:3:log", "positive ends")):
        with pytest.raises(ConfigError, match=pattern):
            design.parse_axis(text)


@pytest.fixture(scope="module")
def hop_plan(tmp_path_factory):
    """A 2-cycle study's own plan (in process)."""
    from biobiped_bringup.study import run_study

    out = tmp_path_factory.mktemp("hop")
    run_study(cycles=2, in_process=True, out=str(out / "study"), root=out)
    return out / "study" / "model_based_plan.npz"


def test_a_sweep_recomputes_the_requirements_and_its_nominal_row_is_the_study_plans(config, hop_plan, tmp_path):
    out = tmp_path / "sweep"
    rows = run_sweep(["structures.vas.stiffness=12e3,18e3", "structures.sol.stiffness=10e3,16e3"], out,
                     plan=str(hop_plan), workers=1, cycles=2)
    assert len(rows) == 5 and all(r["status"] == "ok" for r in rows)       # 4 designs and the nominal one
    nominal = [r for r in rows if r["nominal"]]
    assert len(nominal) == 1
    expected = design.requirements(MotorTrajectory.load(hop_plan), config)
    for key, value in expected.items():
        assert nominal[0][key] == value, key                                # the same numbers, to the bit
    # a stiffer SOL changes the ankle's requirement and nothing of the hip's (it does not span the hip)
    a, b = rows[0], rows[1]
    assert a["structures.sol.stiffness"] != b["structures.sol.stiffness"]
    assert a["ankle_torque_rms_Nm"] != b["ankle_torque_rms_Nm"] and a["hip_torque_rms_Nm"] == b["hip_torque_rms_Nm"]
    assert all(r["planned_from"] == "step 2" for r in rows)
    for name in ("results.csv", "report.md", "requirements.png", "nominal_shares.png", "journal.jsonl"):
        assert (out / name).stat().st_size > 0, name
    assert len(list((out / "designs").glob("*.yaml"))) == 4
    assert "share_vas_knee_rms_Nm" in rows[0]
    with pytest.raises(SweepError, match="unknown key"):
        run_sweep(["structures.vas.stifness=1,2"], tmp_path / "bad", plan=str(hop_plan), workers=1)
    with pytest.raises(SweepError, match="nothing to vary"):
        run_sweep([], tmp_path / "bad", plan=str(hop_plan), workers=1)


def test_a_design_that_changes_the_rigid_robot_is_planned_through_step1(config, hop_plan):
    plan = MotorTrajectory.load(hop_plan)
    from biobiped_planning.reference import JointReference

    reference = JointReference(plan.time, plan.joint_position, plan.joint_torque, "plan")
    task = {"overrides": {"robot.trunk.mass": 5.5}, "base": config, "planning": PlanningConfig(),
            "reference": reference, "step3": False}
    row = design.evaluate(task)
    assert row["planned_from"] == "steps 1-2"
    # the torques are Step 1's for that robot, not the reference's: another trunk mass, other torques
    task["overrides"] = {"robot.trunk.mass": 4.5}
    lighter = design.evaluate(task)
    assert lighter["planned_from"] == "steps 1-2"
    assert lighter["knee_torque_rms_Nm"] != row["knee_torque_rms_Nm"]
    assert np.isfinite([row["knee_torque_rms_Nm"], lighter["knee_torque_rms_Nm"]]).all()


# ---------------------------------------------------------------- the executors
def square(task):
    if task["x"] == 3:
        raise RuntimeError("three is unlucky")
    return {"y": task["x"] ** 2}


def test_tasks_resume_after_a_kill_and_a_failure_is_a_row(tmp_path):
    journal = tmp_path / "journal.jsonl"
    tasks = [(f"t{x}", {"x": x}) for x in range(6)]
    rows = parallel.run_tasks(square, tasks, journal, workers=1)
    assert [r["status"] for r in rows] == ["ok", "ok", "ok", "failed", "ok", "ok"]
    assert "three is unlucky" in rows[3]["reason"] and rows[5]["y"] == 25
    # a kill: the last two rows lost, the one being written cut off
    lines = journal.read_text().splitlines()
    journal.write_text("\n".join(lines[:4]) + "\n" + lines[4][:10])
    calls = []

    def counting(task):
        calls.append(task["x"])
        return square(task)

    again = parallel.run_tasks(counting, tasks, journal, workers=1)
    assert calls == [4, 5]                                  # only the two lost rows are redone
    assert [r.get("y") for r in again] == [r.get("y") for r in rows]


def sample_rows(executor_kwargs, tmp_path, name):
    spec = robustness.Spec(2, 7, "robot", {"robot.trunk.mass": ("relative", 0.1), "contact.stiffness": ("factor", 0.5, 2.0)})
    from biobiped_bringup.configs import planning_config, robot_and_model

    configs = robot_and_model(None, sensors="robot")
    tasks = robustness.sample_tasks(spec, configs, planning_config(None, [], 2.0, 2), 2.0, 2)
    rows = parallel.run_tasks(robustness.sample_task, tasks, tmp_path / f"{name}.jsonl", **executor_kwargs)
    return [{k: v for k, v in r.items() if k != "key"} for r in rows]


@pytest.mark.slow
def test_every_executor_gives_the_same_rows(tmp_path):
    from distributed import LocalCluster

    local = sample_rows({"workers": 1}, tmp_path, "one")
    assert all(r["status"] == "ok" for r in local), local
    assert local[0]["robot:robot.trunk.mass"] != local[1]["robot:robot.trunk.mass"]
    pool = sample_rows({"workers": 2}, tmp_path, "pool")
    with LocalCluster(n_workers=2, threads_per_worker=1, host="127.0.0.1", dashboard_address=None,
                      processes=True) as cluster:
        assert cluster.scheduler_address.startswith("tcp://127.0.0.1:")
        dask = sample_rows({"dask": cluster.scheduler_address}, tmp_path, "dask")
    assert local == pool == dask


# ---------------------------------------------------------------- robustness spec
def test_robustness_draws_are_seeded_per_sample_and_bad_specs_are_refused(config, tmp_path):
    spec = robustness.Spec(10, 3, "robot", {"robot.trunk.mass": ("relative", 0.1)})
    a, b = robustness.draw(spec, config, 4), robustness.draw(spec, config, 4)
    assert a == b and robustness.draw(spec, config, 5) != a
    assert abs(a["robot.trunk.mass"] / config.robot.trunk.mass - 1) <= 0.1
    for text, pattern in (("robustness: {vary: {robot.trunk.mass: {relative: 1.5}}}", "must be in"),
                          ("robustness: {vary: {robot.trunk.mas: {relative: 0.1}}}", "unknown key"),
                          ("robustness: {vary: {structures.vas.attachment: {relative: 0.1}}}", "real-valued"),
                          ("robustness: {vary: {contact.stiffness: {factor: [2, 1]}}}", "0 < lo <= hi"),
                          ("robustness: {samples: 0}", "samples must be"),
                          ("robustness: {sample: 3}", "unknown key 'sample'")):
        path = tmp_path / "spec.yaml"
        path.write_text(text)
        with pytest.raises(ConfigError, match=pattern):
            robustness.load_spec(path)
    # a distribution that yields an invalid robot: refused before any run, naming the sample
    path = tmp_path / "spec.yaml"
    path.write_text("robustness: {samples: 3, vary: {structures.vas.stiffness: {factor: [1000.0, 2000.0]}}}")
    with pytest.raises(robustness.RobustnessError, match=r"sample 0:.*structures\.vas\.stiffness"):
        robustness.run_robustness(str(path), tmp_path / "out", workers=1)
    assert not (tmp_path / "out").exists()


def test_robustness_with_trials_learns_per_sample_and_names_every_sample_whose_learning_grew(config, tmp_path):
    """``trials: 2``: each sample's row has the learning's best trial (its sigma_q by the encoders,
    which trial, whether sigma_q grew after trial 2); the summary and the report name every sample
    whose sigma_q grew; ``trials: 0`` is refused."""
    spec = tmp_path / "spec.yaml"
    spec.write_text("robustness: {samples: 2, seed: 3, sensors: ideal, routes: [paper], trials: 3, "
                    "vary: {robot.trunk.mass: {relative: 0.05}}}")
    rows = robustness.run_robustness(str(spec), tmp_path / "out", workers=1, cycles=2)
    summary = json.loads((tmp_path / "out" / "summary.json").read_text())
    assert summary["learned"]["samples"] == 2 and summary["learned"]["route"] == "paper"
    for row in rows:
        assert row["learned:best_trial"] in (1, 2, 3)
        assert row["learned:best_sigma_q_sum_deg"] <= row["learned:trial1_sigma_q_sum_deg"]
        assert row["learned:grew_after_trial2"] == bool(row["learned:warnings"])
    grew = [r["sample"] for r in rows if r["learned:grew_after_trial2"]]
    assert summary["learned"]["grew_after_trial2"] == grew
    report = (tmp_path / "out" / "report.md").read_text()
    assert f"σ_q grew after trial 2 in {len(grew)} samples" in report
    assert all(f"sample {k}" in report for k in grew)
    spec.write_text("robustness: {samples: 2, trials: 0}")
    with pytest.raises(ConfigError, match="trials must be"):
        robustness.load_spec(spec)


# ---------------------------------------------------------------- dimensioning
def test_dimensioning_follows_the_motor_law_and_names_each_exceeded_limit(config, hop_plan, tmp_path):
    from biobiped_bringup.cli import repo_root

    motors, gears = dimensioning.load_catalogue(repo_root() / "config" / "motors.yaml")
    paper = next(m for m in motors if m.name == "paper")
    assert (paper.k_t, paper.R_a) == (config.motor.torque_constant, config.motor.armature_resistance)
    plan = MotorTrajectory.load(hop_plan)
    rows = dimensioning.dimension(plan, config, motors, gears, 0.2)
    assert len(rows) == len(motors) * len(gears) >= 3 and [r["rank"] for r in rows] == list(range(1, len(rows) + 1))
    ours = next(r for r in rows if r["motor"] == "paper" and r["ratio"] == 66.0)
    # the paper's motor at its ratio on its own plan: the plan's own feedforward current and energy
    from biobiped_model.motor import MotorModel

    current = MotorModel(config.motor).current_for_torque(plan.torque)
    assert math.isclose(ours["knee_current_rms_A"], float(np.sqrt(np.mean(current[:, 1] ** 2))), rel_tol=1e-9)
    assert math.isclose(ours["electrical_energy_J"], design.requirements(plan, config)["electrical_energy_J"], rel_tol=1e-9)
    if not ours["accepted"]:
        assert "hip: RMS current beyond the continuous 3.6 A" in ours["exceeds"]
    # a static plan (held still): i = tau_e,M / (n k_t), u = R_a i, nothing else
    still = dataclasses.replace(plan, velocity=np.zeros_like(plan.velocity), acceleration=np.zeros_like(plan.acceleration))
    row = dimensioning.evaluate(still, config, paper, gears[0])
    from biobiped_model.actuation import Actuation

    load = Actuation(config).motor_load_torques(plan.joint_position, plan.position)
    i = load / (66.0 * paper.k_t)
    assert math.isclose(row["hip_current_peak_A"], float(np.abs(i[:, 0]).max()), rel_tol=1e-12)
    assert math.isclose(row["knee_voltage_peak_V"], float(np.abs(paper.R_a * i[:, 1]).max()), rel_tol=1e-12)
    assert row["knee_speed_peak_rpm"] == 0.0
    bad = tmp_path / "catalogue.yaml"
    bad.write_text("motors:\n  - {name: m, source: s, k_t: 0.02, k_v: 0.02, R_a: 1, I_r: 1e-6, nominal_voltage: 24,"
                   " max_speed: 9000}\ngearboxes:\n  - {ratio: 66, inertia: 0, damping: 0, source: s}\n")
    with pytest.raises(ConfigError, match=r"motors\[0\] \(m\): missing field 'continuous_current'"):
        dimensioning.load_catalogue(bad)


def test_a_dask_scheduler_without_workers_is_said_and_waited_on():
    """--dask: the worker count is said; with none, a message says the tasks wait for one, until
    one joins (a scheduler's client stand-in: no worker for two waits, then one)."""
    from biobiped_design.parallel import announce_workers

    class Scheduler:
        def __init__(self):
            self.waits = 0

        def scheduler_info(self, n_workers=-1):
            return {"workers": {"tcp://127.0.0.1:1": {}} if self.waits >= 2 else {}}

        def wait_for_workers(self, n, timeout=None):
            self.waits += 1
            if self.waits < 2:
                raise TimeoutError

    lines = []
    found = announce_workers(Scheduler(), "tcp://127.0.0.1:8786", "sweep", wait=0.01,
                             say=lambda text, flush=False: lines.append(text))
    assert found == 1
    assert lines[0] == "sweep: the Dask scheduler at tcp://127.0.0.1:8786 has 0 worker(s)"
    assert sum("waiting for a worker to join tcp://127.0.0.1:8786" in line for line in lines) == 2
    assert lines[-1] == "sweep: 1 worker(s) joined"


def test_a_sweep_with_dimension_ranks_the_catalogue_per_design(config, hop_plan, tmp_path):
    """Each row's dimension_* columns are dimensioning's ranking of the catalogue on that design's plan."""
    import pathlib

    catalogue = pathlib.Path(__file__).resolve().parents[1] / "config" / "motors.yaml"
    motors, gears = dimensioning.load_catalogue(catalogue)
    rows = run_sweep(["motor.gear_ratio=53,86"], tmp_path / "sweep", plan=str(hop_plan), workers=1, cycles=2,
                     dimension=(motors, gears, 0.2))
    plan = MotorTrajectory.load(hop_plan)
    from biobiped_planning.reference import JointReference
    from biobiped_planning.steps import step2

    reference = JointReference(plan.time, plan.joint_position, plan.joint_torque, "plan")
    for row in rows:
        cfg = design.apply(config, {"motor.gear_ratio": row["motor.gear_ratio"]})
        ranked = dimensioning.dimension(step2(reference, cfg, PlanningConfig()), cfg, motors, gears, 0.2)
        assert row["dimension_combinations"] == len(motors) * len(gears)
        assert row["dimension_accepted"] == sum(r["accepted"] for r in ranked)
        assert row["dimension_best"] == f"{ranked[0]['motor']} x {ranked[0]['ratio']:g}"
