"""``biobiped optimize``: the design space file, the optimizer on objectives with a known optimum,
the study's SQLite store surviving a killed run and shared by two processes, and the whole command
on the robot's model."""

from __future__ import annotations

import json
import os
import pathlib
import sys
import textwrap
import time

import numpy as np
import pytest
import yaml

from biobiped_design import optimize
from biobiped_design.space import load_space
from biobiped_model.config import load_plant_config
from biobiped_model.params import ConfigError
from biobiped_ros.processes import Supervisor

REPO = pathlib.Path(__file__).resolve().parents[1]
CATALOGUE = REPO / "config" / "motors.yaml"

# A synthetic design objective with a known constrained optimum: minimize (x - 22)^2 + (y - 9)^2
# (x, y: the two stiffnesses in kN/m) subject to x <= 20 (its violation counted as u-SEA push):
# the optimum is (20, 9), value 4.
SYNTHETIC = textwrap.dedent('''
    import pathlib, sys, time
    from biobiped_design.optimize import Outcome, run_study
    from biobiped_design.space import load_space

    def evaluate(values):
        x, y = values["structures.vas.stiffness"] / 1e3, values["structures.sol.stiffness"] / 1e3
        time.sleep(float(sys.argv[3]))
        return Outcome([(x - 22.0) ** 2 + (y - 9.0) ** 2], {"push_s": max(0.0, x - 20.0)}, {"x": x, "y": y})

    if __name__ == "__main__":
        out = pathlib.Path(sys.argv[1])
        space = load_space(out / "space.yaml", sys.argv[4])
        seed = None if sys.argv[5] == "none" else int(sys.argv[5])
        run_study(out / "study.db", space, evaluate, int(sys.argv[2]), seed=seed, progress=False)
        print("done")
''')
SPACE = {"objectives": ["electrical_energy_J"],
         "parameters": {"structures.vas.stiffness": {"low": 5.0e3, "high": 30.0e3},
                        "structures.sol.stiffness": {"low": 5.0e3, "high": 30.0e3}}}


def _synthetic(tmp_path: pathlib.Path) -> tuple[pathlib.Path, pathlib.Path]:
    tmp_path.mkdir(parents=True, exist_ok=True)
    script = tmp_path / "synthetic.py"
    script.write_text(SYNTHETIC)
    out = tmp_path / "study"
    out.mkdir()
    (out / "space.yaml").write_text(yaml.safe_dump(SPACE))
    return script, out


def _start(procs: Supervisor, name: str, script, out, trials, sleep, seed="none"):
    return procs.start(name, [sys.executable, str(script), str(out), str(trials), str(sleep), str(CATALOGUE), str(seed)])


def _finish(procs: Supervisor, name: str, timeout: float = 300) -> None:
    code, output = procs.finish(name, None, timeout)
    assert code == 0, output


def _trials(out: pathlib.Path):
    optuna = optimize._optuna()
    return optuna.load_study(study_name=optimize.STUDY, storage=f"sqlite:///{out / 'study.db'}").get_trials()


# ---------------------------------------------------------------- the space
def test_the_space_file_is_read_and_checked(tmp_path):
    space = load_space(REPO / "config" / "design_space.yaml", CATALOGUE)
    assert space.objectives == ("electrical_energy_J",)
    names = [p.name for p in space.parameters]
    assert "structures.gas.enabled" in names and "catalogue.gearbox" in names
    base = load_plant_config(None, [])
    bound = space.bind(base)
    nominal = bound.nominal(base)
    assert nominal["structures.vas.stiffness"] == pytest.approx(15.5e3) and nominal["catalogue.motor"] == "paper"
    assert nominal["catalogue.gearbox"] == 66.0 and nominal["structures.gas.enabled"] is False
    overrides = bound.overrides({"catalogue.motor": "illustrative-larger", "catalogue.gearbox": 43.0})
    assert overrides["motor.torque_constant"] == pytest.approx(3.64e-2) and overrides["motor.gear_ratio"] == 43.0
    assert bound.speed_limit({"catalogue.motor": "illustrative-fast"}) == 12000.0
    # ordered choices go to the study as their index (CMA-ES learns their order), names as they are
    study_params = optimize.encode(bound, nominal)
    assert study_params["catalogue.gearbox"] == [p for p in bound.parameters if p.name == "catalogue.gearbox"][0].choices.index(66.0)
    assert study_params["structures.gas.enabled"] == 0 and study_params["catalogue.motor"] == "paper"
    assert optimize.decode(bound, study_params) == nominal
    element = tmp_path / "element.yaml"
    element.write_text(yaml.safe_dump({"parameters": {"structures.gas.rest_angles_deg[0]": {"low": -60, "high": 0}}}))
    e = load_space(element, CATALOGUE).bind(base)
    assert e.overrides({"structures.gas.rest_angles_deg[0]": -40.0})["structures.gas.rest_angles_deg"] == [-40.0, 13.0]
    for spec, pattern in (({"parameters": {"structures.vas.stifness": {"low": 1, "high": 2}}}, "stifness"),
                          ({"parameters": {"structures.vas.stiffness": {"low": 2e4, "high": 1e4}}}, "low < high"),
                          ({"parameters": {"structures.vas.stiffness": {"low": -1.0, "high": 1e4}}}, "out of range"),
                          ({"parameters": {"structures.vas.attachment": {"low": 1.5, "high": 4}}}, "integer bounds"),
                          ({"parameters": {"catalogue.motor": {"choices": ["nope"]}}}, "not in the catalogue"),
                          ({"objectives": ["speed"], "parameters": {"motor.gear_ratio": {"low": 40, "high": 90}}},
                           "objective 'speed'"),
                          ({"parameters": {"motor.gear_ratio": {"low": 40, "hgh": 90}}}, "unknown field"),
                          ({"parameters": {}}, "parameters")):
        bad = tmp_path / "bad.yaml"
        bad.write_text(yaml.safe_dump(spec))
        with pytest.raises(ConfigError, match=pattern):
            load_space(bad, CATALOGUE)


def test_pareto_front_and_its_knee():
    points = np.array([[0.0, 4.0], [1.0, 1.0], [4.0, 0.0], [2.0, 2.0], [3.0, 3.5]])
    assert sorted(optimize.pareto(points).tolist()) == [0, 1, 2]
    assert optimize.knee(points[[0, 1, 2]]) == 1


# ---------------------------------------------------------------- the optimizer and its store
def test_cma_es_finds_a_known_constrained_optimum(tmp_path):
    """300 trials from a seed drawn afresh: within 0.3 kN/m of the optimum along the constraint's
    axis and 1 kN/m (4 % of the range) along the other, the objective within 1.0 of its 4.0.
    Measured over ten seeds at 200 trials: x within 0.03, y within 0.31 but once 0.59 (CMA-ES creeps
    along the constraint's boundary); at 300, y within 0.31 over six."""
    script, out = _synthetic(tmp_path)
    with Supervisor(tmp_path / "logs") as procs:
        _start(procs, "cma", script, out, 300, 0.0)
        _finish(procs, "cma")
    feasible = [t for t in _trials(out) if t.user_attrs.get("feasible")]
    best = min(feasible, key=lambda t: t.value)
    assert best.params["structures.vas.stiffness"] == pytest.approx(20e3, abs=300)
    assert best.params["structures.sol.stiffness"] == pytest.approx(9e3, abs=1000)
    assert best.value == pytest.approx(4.0, abs=1.0)
    infeasible = [t for t in _trials(out) if not t.user_attrs.get("feasible")]
    assert infeasible and all(t.value > optimize.INFEASIBLE for t in infeasible)    # ranked behind every feasible one


def test_nsga_ii_keeps_to_the_constraint_and_spans_the_front(tmp_path):
    """Two objectives x and 30 - x (x, y the stiffnesses in kN/m, plus (y - 9)^2 on both) with
    x >= 12 required: the feasible front runs along y = 9 from x = 12 to 30."""
    spec = dict(SPACE, objectives=["electrical_energy_J", "copper_loss_J"])
    (tmp_path / "space.yaml").write_text(yaml.safe_dump(spec))
    space = load_space(tmp_path / "space.yaml", CATALOGUE)

    def evaluate(values):
        x, y = values["structures.vas.stiffness"] / 1e3, values["structures.sol.stiffness"] / 1e3
        return optimize.Outcome([x + (y - 9) ** 2, 30 - x + (y - 9) ** 2], {"push_s": max(0.0, 12 - x)}, {})

    study = optimize.run_study(tmp_path / "study.db", space, evaluate, 300, seed=3, progress=False)
    rows = optimize.trials_table(study, space)
    assert len(rows) == 300
    front = [t for t in study.best_trials]
    xs = [t.params["structures.vas.stiffness"] / 1e3 for t in front]
    assert all(t.user_attrs["feasible"] for t in front) and min(xs) >= 12.0     # no infeasible point on the front
    assert min(xs) < 13.5 and max(xs) > 27.0                                   # it spans the front
    assert np.median([abs(t.params["structures.sol.stiffness"] / 1e3 - 9) for t in front]) < 1.0
    assert any(not r["feasible"] for r in rows)                                # infeasible ones were drawn


def test_the_same_seed_gives_the_same_trials(tmp_path):
    runs = []
    with Supervisor(tmp_path / "logs") as procs:
        for k in range(2):
            script, out = _synthetic(tmp_path / str(k))
            _start(procs, f"run{k}", script, out, 15, 0.0, seed=7)
            _finish(procs, f"run{k}")
            runs.append([t.params for t in _trials(out)])
    assert runs[0] == runs[1] and len(runs[0]) == 15


def test_a_killed_run_resumes_with_no_trial_lost_or_repeated(tmp_path):
    optuna = optimize._optuna()
    script, out = _synthetic(tmp_path)
    with Supervisor(tmp_path / "logs") as procs:
        _start(procs, "killed", script, out, 30, 0.25)
        deadline = time.monotonic() + 120
        while time.monotonic() < deadline:
            time.sleep(0.2)
            if (out / "study.db").exists():
                try:
                    trials = _trials(out)
                except Exception:  # noqa: BLE001 -- the study is being made
                    continue
                states = [t.state for t in trials]
                # killed inside the evaluation: the running trial has its values (one killed before
                # it drew them would be retried with what it had drawn, the rest drawn anew)
                if (states.count(optuna.trial.TrialState.COMPLETE) >= 6
                        and any(t.state == optuna.trial.TrialState.RUNNING and len(t.params) == 2 for t in trials)):
                    break
        procs.kill("killed")
        before = {t.number: t.params for t in _trials(out) if t.state == optuna.trial.TrialState.COMPLETE}
        killed = [t for t in _trials(out) if t.state == optuna.trial.TrialState.RUNNING]
        assert len(before) >= 6 and len(killed) == 1
        _start(procs, "resumed", script, out, 30, 0.0)
        _finish(procs, "resumed")
    trials = _trials(out)
    complete = [t for t in trials if t.state == optuna.trial.TrialState.COMPLETE]
    assert len(complete) == 30                                                   # none lost, none extra
    assert {t.number: t.params for t in complete if t.number in before} == before  # kept as they were
    values = [tuple(sorted(t.params.items())) for t in complete]
    assert len(set(values)) == len(values)                                       # none repeated
    failed = [t for t in trials if t.state == optuna.trial.TrialState.FAIL]
    assert [t.number for t in failed] == [killed[0].number]                      # the killed one failed...
    retried = [t for t in complete if optuna.storages.RetryHeartbeatStaleTrialCallback.retried_trial_number(t) == killed[0].number]
    assert len(retried) == 1 and retried[0].params == killed[0].params           # ...and run again with its values


def test_two_processes_sharing_one_study_make_distinct_trials(tmp_path):
    optuna = optimize._optuna()
    script, out = _synthetic(tmp_path)
    with Supervisor(tmp_path / "logs") as procs:
        _start(procs, "first", script, out, 1, 0.0)          # makes the study and its first trial
        _finish(procs, "first")
        for name in ("a", "b"):
            _start(procs, name, script, out, 24, 0.3)
        for name in ("a", "b"):
            _finish(procs, name)
    complete = [t for t in _trials(out) if t.state == optuna.trial.TrialState.COMPLETE]
    assert 24 <= len(complete) <= 25                 # the two stop together at the total (one may overshoot by one)
    values = [tuple(sorted(t.params.items())) for t in complete]
    assert len(set(values)) == len(values)           # distinct candidates
    workers = {t.user_attrs["worker"] for t in complete if t.number > 0}
    assert len(workers) == 2                         # both processes ran trials of it


# ---------------------------------------------------------------- the command on the robot's model
def test_optimize_on_the_hop_writes_a_verified_report(tmp_path):
    space = tmp_path / "space.yaml"
    space.write_text(yaml.safe_dump({
        "objectives": ["electrical_energy_J", "copper_loss_J"],
        "parameters": {"structures.vas.stiffness": {"low": 12e3, "high": 20e3},
                       "catalogue.gearbox": {"choices": [53.0, 66.0]}}}))
    out = tmp_path / "run"
    summary = optimize.run_optimize(str(space), out, trials=6, verify=1, dimension=True, cycles=3, say=lambda s: None)
    assert summary["trials"] == 6 and summary["objectives"] == ["electrical_energy_J", "copper_loss_J"]
    for name in ("study.db", "results.csv", "report.md", "report.html", "front.png", "summary.json", "space.yaml"):
        assert (out / name).exists(), name
    assert len(summary["verified"]) == 1
    verified = summary["verified"][0]
    assert 0.0 < verified["closed_loop_duty_factor"] <= 1.0 and verified["closed_loop_hop_height_m"] > 0.0
    assert summary["nominal"]["objective:electrical_energy_J"] > 0
    best = sorted((out / "best").glob("*.yaml"))
    assert len(best) == 1
    config = load_plant_config(str(best[0]), [])                 # a params file every command takes
    assert config.structures.vas.stiffness == pytest.approx(verified["structures.vas.stiffness"])
    report = (out / "report.md").read_text()
    assert "## Verified on the robot" in report and "## Attaching RF, BF or GAS" in report
    assert "## What made candidates infeasible" in report
    assert [a["structure"] for a in summary["attachments"]] == ["none", "rf", "bf", "gas"]
    rows = (out / "results.csv").read_text().splitlines()
    assert len(rows) == 7 and "dimension_best" in rows[0]
    # the same folder with another space is refused, not mixed into the study
    other = tmp_path / "other.yaml"
    other.write_text(yaml.safe_dump({"parameters": {"structures.sol.stiffness": {"low": 8e3, "high": 20e3}}}))
    with pytest.raises(optimize.OptimizeError, match="another design space"):
        optimize.run_optimize(str(other), out, trials=6, say=lambda s: None)
    assert json.loads((out / "summary.json").read_text())["trials"] == 6
    assert os.path.getsize(out / "study.db") > 0


def test_the_paper_route_plans_on_the_simulators_own_torques(tmp_path):
    space = tmp_path / "space.yaml"
    space.write_text(yaml.safe_dump({"parameters": {"structures.vas.stiffness": {"low": 12e3, "high": 20e3}}}))
    with pytest.raises(optimize.OptimizeError, match="--route paper"):
        optimize.run_optimize(str(space), tmp_path / "bad", trials=2, route="paper", plan="x.npz", say=lambda s: None)
    with pytest.raises(optimize.OptimizeError, match="--route"):
        optimize.run_optimize(str(space), tmp_path / "bad", trials=2, route="truth", say=lambda s: None)
    base = load_plant_config(None, [])
    planning = optimize_planning(3)
    paper = optimize.motion("paper", base, planning, 2.0, 3)
    recorded = optimize.motion("recorded", base, planning, 2.0, 3)
    np.testing.assert_allclose(paper.position, recorded.position, atol=1e-9)   # exact sensors: the same angles
    assert np.abs(paper.torque - recorded.torque).max() > 0.1                  # the simulator's own tau_e,J differs
    summary = optimize.run_optimize(str(space), tmp_path / "run", trials=3, verify=0, cycles=3, route="paper",
                                    say=lambda s: None)
    assert summary["trials"] == 3
    assert "the simulator's own tau_e,J" in (tmp_path / "run" / "report.md").read_text()


def optimize_planning(cycles: int):
    from biobiped_bringup.configs import planning_config

    return planning_config(None, [], 2.0, cycles)
