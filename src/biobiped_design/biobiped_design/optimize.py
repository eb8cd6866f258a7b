"""``biobiped optimize``: search a design space (:mod:`biobiped_design.space`) for the leg design
that asks least of the motors for a fixed motion, on an Optuna study kept in SQLite.

    biobiped optimize [SPACE.yaml] [--trials N] [--workers N] [--reference BAG | --plan PLAN.npz]
                      [--verify K] [--dimension] [--out DIR]

- **The motion is fixed**: q_hat and tau_hat of a recording or a plan, by default the nominal
  robot's open-loop excitation run here (as ``biobiped sweep``). Each candidate is planned by Step 2
  on its own actuation, or Steps 1-2 when it changes the rigid robot
  (:func:`biobiped_design.design.plan_design`), and scored by its requirements.
- **The study** is Optuna's, in ``DIR/study.db`` (RDB storage on SQLite): one objective with the
  CMA-ES sampler (categorical parameters sampled independently), several with NSGA-II (a Pareto
  front). A killed run resumes from the database (``--out DIR`` again): finished trials are kept,
  a trial that was running when its process died is failed by its stale heartbeat and run again
  with the same values (Optuna's ``RetryFailedTrialCallback``). ``--workers N`` runs N processes
  on the one study; ``optuna-dashboard sqlite:///DIR/study.db`` shows it live (on 127.0.0.1).
- **Feasibility** is a constraint, not an objective: no u-SEA push, within the supply and the
  drive's current limit, within the motor's speed (:func:`biobiped_design.space.violations`).
  NSGA-II takes the violations as its constraints; CMA-ES, which has none, ranks an infeasible
  candidate behind every feasible one by its total violation (:data:`INFEASIBLE`).
- **Winners are verified on the robot**: the best feasible designs (one objective) or the front's
  knee and each objective's best (several) are run in closed loop — the design's own plan, feedforward
  + PD, on the simulated robot of that design with its unmodelled losses and sensors — and
  compared with the nominal design's run the same way: duty factor and hop height within
  :data:`HOP_TOLERANCE` of the nominal's, or the design is reported as not hopping like it.

Writes ``study.db``, ``space.yaml`` (the space, for resuming), ``results.csv`` (every trial),
``best/<rank>-<id>.yaml`` (params files of the verified designs), ``report.md`` / ``report.html``
with the front or the convergence, the requirements and structure shares of the nominal and the
best side by side, and what made the infeasible candidates infeasible.
"""

from __future__ import annotations

import concurrent.futures
import dataclasses
import json
import math
import multiprocessing
import os
import pathlib
import socket
import time
from collections.abc import Callable

import numpy as np
import yaml

from biobiped_design import design
from biobiped_design.errors import DesignError
from biobiped_design.space import DesignSpace, objective_values, violations
from biobiped_design.sweep import fmt as _fmt

STUDY = "biobiped"
#: CMA-ES: an infeasible candidate's value, plus its total violation (every feasible value is below it)
INFEASIBLE = 1e9
#: a verified design hops like the nominal when its duty factor and hop height [m] are this close
HOP_TOLERANCE = 0.02
HEARTBEAT_S, GRACE_S = 1, 3     # a running trial's heartbeat; one silent this long is failed and retried


class OptimizeError(DesignError, ValueError):
    """An optimization that cannot start as asked."""


def _optuna():
    import warnings  # noqa: PLC0415

    import optuna  # noqa: PLC0415

    optuna.logging.set_verbosity(optuna.logging.WARNING)
    # the heartbeat's retry is marked experimental (it has been since Optuna 2.8); said once in docs/, not per trial
    warnings.filterwarnings("ignore", category=optuna.exceptions.ExperimentalWarning)
    return optuna


def _sqlite_pragmas(connection, _record) -> None:
    # Write-ahead log, synced at checkpoints rather than at every commit: a trial writes a dozen
    # rows, and with a sync per commit the study's SQLite cost 3x the Step 2 it stores
    # (bench/optimize.py). A killed process loses nothing committed (the log is in the file
    # system's cache); a power cut may lose the last commits. Readers do not block the writer,
    # so several workers share the file.
    cursor = connection.cursor()
    cursor.execute("PRAGMA journal_mode=WAL")
    cursor.execute("PRAGMA synchronous=NORMAL")
    cursor.close()


def storage(db: pathlib.Path):
    """The study's RDB storage on SQLite, with heartbeats (a dead worker's trial is retried)."""
    import sqlalchemy  # noqa: PLC0415

    optuna = _optuna()
    store = optuna.storages.RDBStorage(
        f"sqlite:///{db}", heartbeat_interval=HEARTBEAT_S, grace_period=GRACE_S,
        heartbeat_stale_trial_callback=optuna.storages.RetryHeartbeatStaleTrialCallback(max_retry=3),
        engine_kwargs={"connect_args": {"timeout": 60}})
    sqlalchemy.event.listen(store.engine, "connect", _sqlite_pragmas)
    store.engine.dispose()          # the connections made while setting the storage up: made anew, with the pragmas
    return store


def sampler(space: DesignSpace, seed: int):
    """CMA-ES (one objective; its mean starts at the space's centre; with margin, for the integer
    and ordinal parameters; choices of names drawn independently) or NSGA-II (several)."""
    optuna = _optuna()
    if len(space.objectives) == 1:
        return optuna.samplers.CmaEsSampler(seed=seed, warn_independent_sampling=False, with_margin=True,
                                            independent_sampler=optuna.samplers.RandomSampler(seed=seed))
    return optuna.samplers.NSGAIISampler(seed=seed)     # the constraints: each trial's (objective(): set_constraint)


def ordinal(p) -> bool:
    """Choices that are numbers or booleans are ordered: the study draws their index as an integer,
    so that CMA-ES learns which end is better (a gearbox ratio, a current limit, a structure on or
    off); choices of names (a catalogue motor) are drawn independently."""
    return p.categorical and len(p.choices) > 1 and all(isinstance(c, (int, float, bool)) for c in p.choices)


def encode(space: DesignSpace, values: dict) -> dict:
    """A candidate's values as the study's parameters (an ordinal choice: its index)."""
    return {p.name: (list(p.choices).index(values[p.name]) if ordinal(p) else values[p.name]) for p in space.parameters}


def decode(space: DesignSpace, params: dict) -> dict:
    """The study's parameters as the candidate's values."""
    return {p.name: (p.choices[params[p.name]] if ordinal(p) else params[p.name])
            for p in space.parameters if p.name in params}


def suggest(trial, space: DesignSpace) -> dict:
    values = {}
    for p in space.parameters:
        if ordinal(p):
            values[p.name] = p.choices[trial.suggest_int(p.name, 0, len(p.choices) - 1)]
        elif p.categorical:
            values[p.name] = trial.suggest_categorical(p.name, list(p.choices))
        elif p.integer:
            values[p.name] = trial.suggest_int(p.name, int(p.low), int(p.high), log=p.log)
        else:
            values[p.name] = trial.suggest_float(p.name, p.low, p.high, log=p.log)
    return values


@dataclasses.dataclass
class Outcome:
    """What an evaluator says of one candidate."""

    objectives: list[float]
    violations: dict[str, float]
    row: dict


class DesignEvaluator:
    """A candidate's Step 2 (Steps 1-2) on the fixed motion and its requirements (picklable: the
    worker processes get one each)."""

    def __init__(self, space: DesignSpace, base, planning, reference, dimension: tuple | None = None):
        self.space, self.base, self.planning, self.reference = space, base, planning, reference
        self.dimension = dimension          # (motors, gears, margin): also rank the catalogue per candidate

    def __call__(self, values: dict) -> Outcome:
        overrides = self.space.overrides(values)
        row = design.evaluate({"overrides": overrides, "base": self.base, "planning": self.planning,
                               "reference": self.reference, "dimension": self.dimension})
        return Outcome(objective_values(row, self.space), violations(row, self.space.speed_limit(values)), row)


def _jsonable(row: dict) -> dict:
    out = {}
    for k, v in row.items():
        if isinstance(v, (np.floating, np.integer, np.bool_)):
            v = v.item()
        if isinstance(v, float) and not math.isfinite(v):
            v = str(v)
        out[k] = v
    return out


def objective(space: DesignSpace, evaluate: Callable[[dict], Outcome]):
    """The Optuna objective: the candidate's values, its violations as the trial's constraints, its
    evaluation kept in the trial's user
    attributes (``worker``, ``feasible``, and
    ``evaluation``: the objectives, the violations and the requirements row)."""
    single = len(space.objectives) == 1

    def run(trial):
        trial.set_user_attr("worker", f"{socket.gethostname()}:{os.getpid()}")
        values = suggest(trial, space)
        try:
            outcome = evaluate(values)
        except Exception as err:
            trial.set_user_attr("error", f"{type(err).__name__}: {err}")
            raise
        feasible = not any(v > 0 for v in outcome.violations.values())
        if not single:                                      # NSGA-II's constrained domination (<= 0: holds)
            for name, value in outcome.violations.items():
                trial.set_constraint(name, float(value))
        trial.set_user_attr("feasible", feasible)
        trial.set_user_attr("evaluation", {"objectives": outcome.objectives, "violations": outcome.violations,
                                           "row": _jsonable(outcome.row)})
        if single:
            return outcome.objectives[0] if feasible else INFEASIBLE + sum(outcome.violations.values())
        return outcome.objectives

    return run


def done(study) -> int:
    """Trials that count towards the run's total: completed, or failed by the evaluation itself
    (not those failed by a dead worker's stale heartbeat: they are run again)."""
    optuna = _optuna()
    states = (optuna.trial.TrialState.COMPLETE, optuna.trial.TrialState.FAIL)
    return sum(1 for t in study.get_trials(deepcopy=False, states=states)
               if t.state == optuna.trial.TrialState.COMPLETE or "error" in t.user_attrs)


def work(db: pathlib.Path, space: DesignSpace, evaluate, n_trials: int, seed: int | None,
         on_trial: Callable[[int], None] = lambda n: None) -> int:
    """One worker: trials on the study until it holds ``n_trials`` done (:func:`done`), calling
    ``on_trial(done)`` after each; returns how many this worker ran. The sampler's seed is drawn from
    ``seed`` and the trials already in the study (a resumed run does not draw its first candidates
    again); ``seed`` None: from the process id and the clock too, so that processes joining one
    study draw distinct candidates (give each its own ``seed`` otherwise). A retried trial
    (WAITING) is taken before a new one."""
    optuna = _optuna()
    store = storage(db)
    existing = optuna.load_study(study_name=STUDY, storage=store)
    entropy = [len(existing.trials)] + ([os.getpid(), time.time_ns()] if seed is None else [seed])
    drawn = int(np.random.SeedSequence(entropy).generate_state(1)[0] >> 1)
    study = optuna.load_study(study_name=STUDY, storage=store, sampler=sampler(space, drawn))
    run, ran = objective(space, evaluate), 0
    while (count := done(study)) < n_trials:
        study.optimize(run, n_trials=1, catch=(Exception,))
        ran += 1
        on_trial(count + 1)
    return ran


def _work_task(args) -> int:
    return work(*args)


def create(db: pathlib.Path, space: DesignSpace, nominal: dict | None):
    """The study in ``db`` (made, or loaded to resume); a new one gets the nominal design as its
    first trial."""
    optuna = _optuna()
    directions = ["minimize"] * len(space.objectives)
    study = optuna.create_study(study_name=STUDY, storage=storage(db), directions=directions, load_if_exists=True)
    if study.directions != [optuna.study.StudyDirection.MINIMIZE] * len(space.objectives):
        raise OptimizeError(f"{db}: the study has {len(study.directions)} objective(s), the space "
                            f"{len(space.objectives)}: use a new --out")
    if not study.trials and nominal is not None:
        study.set_user_attr("nominal", nominal)
        study.set_user_attr("objectives", list(space.objectives))
        study.enqueue_trial(encode(space, nominal), user_attrs={"nominal": True})
    recover(study)
    return study


def recover(study) -> int:
    """Trials left RUNNING by a process that died (a killed run being resumed): once their heartbeat
    is older than the grace period they are failed and enqueued again with the same values (what a
    live worker's trial, whose heartbeat is fresh, is not). Returns how many were recovered."""
    optuna = _optuna()
    running = study.get_trials(deepcopy=False, states=(optuna.trial.TrialState.RUNNING,))
    if not running:
        return 0
    time.sleep(GRACE_S + HEARTBEAT_S)
    optuna.storages.fail_stale_trials(study)
    return len(running) - len(study.get_trials(deepcopy=False, states=(optuna.trial.TrialState.RUNNING,)))


def run_study(db: pathlib.Path, space: DesignSpace, evaluate, n_trials: int, workers: int = 1, seed: int | None = None,
              nominal: dict | None = None, progress: bool = True):
    """Runs the study to ``n_trials`` done trials with ``workers`` processes (1: in this process);
    returns it."""
    from tqdm import tqdm  # noqa: PLC0415

    study = create(db, space, nominal)
    bar = tqdm(total=n_trials, initial=min(done(study), n_trials), desc="candidates", unit="trial",
               disable=not progress, dynamic_ncols=True)
    try:
        if workers <= 1:
            def advanced(count: int) -> None:
                bar.n = min(count, n_trials)
                bar.refresh()

            work(db, space, evaluate, n_trials, seed, advanced)
        else:
            context = multiprocessing.get_context("spawn")
            with concurrent.futures.ProcessPoolExecutor(workers, mp_context=context) as pool:
                futures = [pool.submit(_work_task, (db, space, evaluate, n_trials,
                                                    None if seed is None else seed + 1000 * (i + 1)))
                           for i in range(workers)]
                while not all(f.done() for f in futures):
                    concurrent.futures.wait(futures, timeout=0.5)
                    bar.n = min(done(study), n_trials)
                    bar.refresh()
                for f in futures:
                    f.result()
        bar.n = min(done(study), n_trials)
        bar.refresh()
    finally:
        bar.close()
    return study


# ----------------------------------------------------------------------------- results
def trials_table(study, space: DesignSpace) -> list[dict]:
    """Every finished trial as a row: number, state, the candidate's values, feasibility, the
    objectives and the requirements."""
    optuna = _optuna()
    rows = []
    for t in study.get_trials(deepcopy=False):
        if t.state not in (optuna.trial.TrialState.COMPLETE, optuna.trial.TrialState.FAIL):
            continue
        if t.state == optuna.trial.TrialState.FAIL and "error" not in t.user_attrs:
            continue        # a dead worker's trial: its retry is another trial
        row = {"trial": t.number, "status": "ok" if t.state == optuna.trial.TrialState.COMPLETE else "failed",
               "nominal": bool(t.user_attrs.get("nominal")), **decode(space, t.params),
               "feasible": t.user_attrs.get("feasible", False)}
        if "error" in t.user_attrs:
            row["reason"] = t.user_attrs["error"]
        evaluation = t.user_attrs.get("evaluation", {})
        for name, value in zip(study.user_attrs.get("objectives", []), evaluation.get("objectives", []), strict=False):
            row[f"objective:{name}"] = value
        row.update({f"violation:{k}": v for k, v in evaluation.get("violations", {}).items()})
        row.update({k: v for k, v in evaluation.get("row", {}).items() if k not in row})
        rows.append(row)
    return rows


def pareto(points: np.ndarray) -> np.ndarray:
    """Indices of the non-dominated rows of ``points`` (minimized)."""
    keep = []
    for i, p in enumerate(points):
        dominated = np.any(np.all(points <= p, axis=1) & np.any(points < p, axis=1))
        if not dominated:
            keep.append(i)
    return np.array(keep, dtype=int)


def knee(front: np.ndarray) -> int:
    """The front's knee: the point nearest the utopia point in objectives normalized to the front's range."""
    span = np.ptp(front, axis=0)
    span[span == 0] = 1.0
    normalized = (front - front.min(axis=0)) / span
    return int(np.argmin(np.linalg.norm(normalized, axis=1)))


def total_violation(row: dict) -> float:
    return float(sum(v for k, v in row.items() if k.startswith("violation:")))


def candidates(rows: list[dict], objectives: tuple[str, ...], count: int) -> list[dict]:
    """The designs to verify, best first. With feasible designs: one objective, the ``count``
    best; several, the front's knee, then each objective's best on the front. With none: the
    ``count`` least infeasible (least total violation; verified, but never a winner)."""
    done_ = [r for r in rows if r["status"] == "ok" and not r["nominal"]]
    feasible = [r for r in done_ if r["feasible"]]
    if not feasible:
        return sorted(done_, key=total_violation)[:count]
    keys = [f"objective:{o}" for o in objectives]
    points = np.array([[r[k] for k in keys] for r in feasible], float)
    if len(objectives) == 1:
        order = np.argsort(points[:, 0], kind="stable")
        return [feasible[i] for i in order[:count]]
    front = pareto(points)
    chosen = [front[knee(points[front])]]
    for j in range(len(objectives)):
        best = front[int(np.argmin(points[front, j]))]
        if best not in chosen:
            chosen.append(best)
    return [feasible[i] for i in chosen[:count]]


# ----------------------------------------------------------------------------- verification
def closed_loop(overrides: dict, base, planning, reference, frequency: float, cycles: int) -> dict:
    """The design's own plan (Step 2, or Steps 1-2, on the fixed motion) run in closed loop
    (feedforward + PD) on the simulated robot of that design — its unmodelled losses and sensors
    as the config gives them: duty factor, hop height, electrical energy, whether it hops, and
    sigma_q per joint of the left leg against the motion (after the first cycle)."""
    from biobiped_bringup import metrics, pipeline  # noqa: PLC0415

    cfg = design.apply(base, overrides)
    plan = design.plan_design(reference, cfg, planning, overrides)
    runner = pipeline.InProcess(cfg, cfg, planning, frequency, cycles)
    runner.run("model_based", plan)
    run = runner.samples("model_based")
    figures = metrics.run_metrics(run, frequency, cycles)
    start = metrics.cycle_slices(run, frequency)[0].start
    n = min(run.q.shape[0], reference.position.shape[0])
    out = {"closed_loop_duty_factor": figures["duty_factor"], "closed_loop_hop_height_m": figures["hop_height_m"],
           "closed_loop_energy_J": figures["electrical_energy_J"],
           "closed_loop_hops": pipeline.hops(run, frequency, pipeline.FLIGHT_S)}
    for joint, j in metrics.LEFT.items():
        out[f"closed_loop_sigma_q_{joint}_deg"] = float(np.degrees(np.std(run.q[start:n, j] - reference.position[start:n, j])))
    return out


BIARTICULAR = ("rf", "bf", "gas")


def attachments(base, planning, reference, structures=BIARTICULAR, low: float = 1e3, high: float = 30e3,
                points: int = 25) -> list[dict]:
    """Each biarticular structure attached alone to the base design, at its best stiffness of
    ``points`` log-spaced in ``low``..``high`` [N/m] (best: the least time infeasible, then the least
    electrical energy), against the base (the first row): each motor's RMS current, the energy,
    the copper loss, the time infeasible and the structure's own RMS torque share."""
    from biobiped_bringup.pipeline import JOINTS  # noqa: PLC0415

    def row_of(overrides: dict) -> dict:
        return design.evaluate({"overrides": overrides, "base": base, "planning": planning, "reference": reference})

    def summary(name: str, stiffness, row: dict) -> dict:
        out = {"structure": name, "stiffness_N_m": stiffness,
               **{f"{j}_current_rms_A": row[f"{j}_current_rms_A"] for j in JOINTS},
               "electrical_energy_J": row["electrical_energy_J"], "copper_loss_J": row["copper_loss_J"],
               "infeasible_s": row["push_s"] + row["voltage_s"] + row["current_s"], "feasible": row["feasible"]}
        if name != "none":
            out["share_rms_Nm"] = {j: row.get(f"share_{name}_{j}_rms_Nm", 0.0) for j in JOINTS}
        return out

    rows = [summary("none", None, row_of({}))]
    for name in structures:
        best = None
        for k in np.geomspace(low, high, points):
            row = row_of({f"structures.{name}.enabled": True, f"structures.{name}.stiffness": float(k)})
            key = (round(row["push_s"] + row["voltage_s"] + row["current_s"], 3), row["electrical_energy_J"])
            if best is None or key < best[0]:
                best = (key, float(k), row)
        rows.append(summary(name, best[1], best[2]))
    return rows


def hops_like(verified: dict, nominal: dict) -> bool:
    """Duty factor and hop height within :data:`HOP_TOLERANCE` of the nominal design's closed loop."""
    return (abs(verified["closed_loop_duty_factor"] - nominal["closed_loop_duty_factor"]) <= HOP_TOLERANCE
            and abs(verified["closed_loop_hop_height_m"] - nominal["closed_loop_hop_height_m"]) <= HOP_TOLERANCE)


# ----------------------------------------------------------------------------- the command
def run_optimize(space_path: str, out: pathlib.Path, trials: int = 200, workers: int = 1, seed: int | None = None,
                 config: str | None = None, overrides=(), reference: str | None = None, plan: str | None = None,
                 verify: int = 3, dimension: bool = False, margin: float = 0.2, catalogue: str | None = None,
                 frequency: float = 2.0, cycles: int = 10, say: Callable[[str], None] = print,
                 route: str = "recorded") -> dict:
    """The whole command (see the module doc); returns the summary written to ``summary.json``.
    ``route``: where the default motion's tau_hat comes from (:func:`motion`)."""
    from biobiped_bringup.cli import repo_root  # noqa: PLC0415
    from biobiped_bringup.configs import planning_config, split_overrides  # noqa: PLC0415
    from biobiped_design import dimensioning, sweep  # noqa: PLC0415
    from biobiped_design.space import load_space  # noqa: PLC0415
    from biobiped_model.config import load_plant_config  # noqa: PLC0415

    if trials < 1:
        raise OptimizeError(f"--trials {trials}: need at least 1")
    if route not in ROUTES:
        raise OptimizeError(f"--route {route!r}: valid are {', '.join(ROUTES)}")
    if route != "recorded" and (reference or plan):
        raise OptimizeError(f"--route {route} makes the motion from the nominal open loop: give it or --reference/--plan")
    catalogue = catalogue or str(repo_root() / "config" / "motors.yaml")
    out.mkdir(parents=True, exist_ok=True)
    kept = out / "space.yaml"
    try:
        space = load_space(space_path, catalogue)
        if kept.exists() and yaml.safe_load(kept.read_text()) != yaml.safe_load(pathlib.Path(space_path).read_text()):
            raise OptimizeError(f"{out} holds a study of another design space ({kept}); give a new --out to start one")
        both, node = split_overrides(overrides)
        base = load_plant_config(config, both)
        planning = planning_config(config, node, frequency, cycles)
        space = space.bind(base)
        nominal = space.nominal(base)
        design.apply(base, space.overrides(nominal))
        motors, gears = dimensioning.load_catalogue(catalogue)
    except ValueError as err:
        raise OptimizeError(str(err)) from None
    kept.write_text(pathlib.Path(space_path).read_text())
    start = time.monotonic()
    say(f"design space {space_path}: {len(space.parameters)} parameters, objective(s) {', '.join(space.objectives)} "
        f"({'CMA-ES' if len(space.objectives) == 1 else 'NSGA-II'}); study {out / 'study.db'}")
    try:
        ref = motion(route, base, planning, frequency, cycles) if reference is None and plan is None else \
            sweep.load_reference(reference, plan, base, planning, frequency, cycles)
    except ValueError as err:
        raise OptimizeError(str(err)) from None
    say(f"motion: {ref.source} ({ref.duration:.2f} s)")
    evaluate = DesignEvaluator(space, base, planning, ref, (motors, gears, margin) if dimension else None)
    study = run_study(out / "study.db", space, evaluate, trials, workers, seed, nominal)
    searched = time.monotonic() - start
    rows = trials_table(study, space)
    sweep.write_table(rows, out / "results.csv")
    nominal_row = next((r for r in rows if r["nominal"] and r["status"] == "ok"), None)
    if nominal_row is None:
        raise OptimizeError(f"{out / 'study.db'}: the nominal design's trial did not finish")
    chosen = candidates(rows, space.objectives, verify)
    verified = []
    if verify > 0:
        which = "feasible" if any(r["feasible"] for r in chosen) else "none feasible: the least infeasible"
        say(f"verifying {len(chosen)} design(s) ({which}) and the nominal in closed loop on the robot ({cycles} cycles each)")
        nominal_loop = closed_loop(space.overrides(nominal), base, planning, ref, frequency, cycles)
        nominal_row.update(nominal_loop)
        for row in chosen:
            values = {p.name: row[p.name] for p in space.parameters}
            row.update(closed_loop(space.overrides(values), base, planning, ref, frequency, cycles))
            row["hops_like_nominal"] = hops_like(row, nominal_loop)
            verified.append(row)
    best_dir = out / "best"
    best_dir.mkdir(exist_ok=True)
    for rank, row in enumerate(verified, start=1):
        values = {p.name: row[p.name] for p in space.parameters}
        write_params(config, space.overrides(values), best_dir / f"{rank}-trial{row['trial']}.yaml")
    winner = next((r for r in verified if r["hops_like_nominal"] and r["feasible"]), None)
    say("each biarticular structure attached alone, at its best stiffness")
    attached = attachments(base, planning, ref)
    summary = {"trials": len(rows), "feasible": sum(bool(r["feasible"]) for r in rows if r["status"] == "ok"),
               "failed": sum(r["status"] != "ok" for r in rows), "objectives": list(space.objectives),
               "search_s": searched, "nominal": _summary_row(nominal_row, space),
               "verified": [_summary_row(r, space) for r in verified],
               "winner": _summary_row(winner, space) if winner else None, "attachments": attached}
    (out / "summary.json").write_text(json.dumps(summary, indent=2, default=str) + "\n")
    write_report(rows, space, nominal_row, verified, winner, ref, base, out, summary)
    return summary


#: the default motion's tau_hat: ``recorded``, the open loop's /joint_states (the driver's estimate from
#: the measured motor angles: for the nominal design a replay); ``paper``, the simulator's own tau_e,J
#: of the open loop (its ground truth: the paper's route, read by nothing else of the design studies)
ROUTES = ("recorded", "paper")
PAPER_SOURCE = "the nominal open loop's own tau_e,J (the simulator's: the paper's route)"


def motion(route: str, base, planning, frequency: float, cycles: int):
    """The nominal robot's open-loop excitation (in process) as the fixed motion: its measured joint
    angles with tau_hat by ``route`` (:data:`ROUTES`; ``recorded``: :func:`biobiped_design.sweep.nominal_reference`)."""
    from biobiped_bringup import pipeline  # noqa: PLC0415
    from biobiped_planning.reference import JointReference  # noqa: PLC0415

    if route == "recorded":
        from biobiped_design import sweep  # noqa: PLC0415

        return sweep.nominal_reference(base, planning, frequency, cycles)
    runner = pipeline.InProcess(base, base, planning, frequency, cycles)
    runner.run("open_loop", None)
    truth = runner.truth("open_loop")
    return JointReference(truth.time, truth.position, truth.torque, PAPER_SOURCE)


def _summary_row(row: dict, space: DesignSpace) -> dict:
    keep = ["trial", *[p.name for p in space.parameters], *[f"objective:{o}" for o in space.objectives],
            "electrical_energy_J", "copper_loss_J", "feasible", "infeasible_because", "closed_loop_duty_factor",
            "closed_loop_hop_height_m", "closed_loop_energy_J", "closed_loop_hops", "hops_like_nominal",
            "closed_loop_sigma_q_hip_deg", "closed_loop_sigma_q_knee_deg", "closed_loop_sigma_q_ankle_deg"]
    return {k: row[k] for k in keep if k in row}


def write_params(config: str | None, overrides: dict, path: pathlib.Path) -> None:
    """A ROS params file: ``config`` (default config/biobiped1.yaml) with the design's values in
    its shared section, for ``--config`` of every command."""
    from biobiped_bringup.cli import repo_root  # noqa: PLC0415

    source = pathlib.Path(config) if config else repo_root() / "config" / "biobiped1.yaml"
    doc = yaml.safe_load(source.read_text())
    shared = doc.setdefault("/**", {}).setdefault("ros__parameters", {})
    for key, value in overrides.items():
        node = shared
        *parents, leaf = key.split(".")
        for p in parents:
            node = node.setdefault(p, {})
        node[leaf] = value.item() if hasattr(value, "item") else value
    text = (f"# {source.name} with a design found by biobiped optimize:\n"
            + "".join(f"#   {k} = {v}\n" for k, v in overrides.items()))
    path.write_text(text + yaml.safe_dump(doc, sort_keys=False))


# ----------------------------------------------------------------------------- report
def cliffs(rows: list[dict], space: DesignSpace) -> list[str]:
    """What made the infeasible candidates infeasible: per cause (a kind and where), how many
    candidates, and the parameter that separates them best — the share of candidates with that
    cause in the lowest and the highest third of its range (a choice: per choice)."""
    ok = [r for r in rows if r["status"] == "ok"]
    causes: dict[str, list[int]] = {}
    for i, r in enumerate(ok):
        seen = set()
        for part in filter(None, str(r.get("infeasible_because", "")).split("; ")):
            cause = part.rsplit(" ", 2)[0].replace("left_", "").replace("right_", "")     # both legs as one
            if cause not in seen:
                seen.add(cause)
                causes.setdefault(cause, []).append(i)
        if r.get("violation:speed_excess", 0) > 0:
            causes.setdefault("speed: beyond the motor's speed limit", []).append(i)
    lines = []
    for cause, hit in sorted(causes.items(), key=lambda kv: -len(kv[1])):
        has = np.zeros(len(ok), bool)
        has[hit] = True
        best = None
        for p in space.parameters:
            if p.categorical:
                shares = {c: has[[i for i, r in enumerate(ok) if r.get(p.name) == c]].mean()
                          for c in p.choices if any(r.get(p.name) == c for r in ok)}
                if len(shares) < 2:
                    continue
                spread = max(shares.values()) - min(shares.values())
                text = ", ".join(f"{c}: {100 * s:.0f} %" for c, s in shares.items())
            else:
                x = np.array([float(r[p.name]) for r in ok])
                lo, hi = (np.log(p.low), np.log(p.high)) if p.log else (p.low, p.high)
                u = ((np.log(x) if p.log else x) - lo) / (hi - lo)
                low, high = has[u < 1 / 3], has[u > 2 / 3]
                if not low.size or not high.size:
                    continue
                spread = abs(low.mean() - high.mean())
                text = f"lowest third {100 * low.mean():.0f} %, highest third {100 * high.mean():.0f} %"
            if best is None or spread > best[0]:
                best = (spread, p.name, text)
        if len(hit) == len(ok):
            why = ": in every candidate (nothing in this space removes it)"
        else:
            why = f"; by `{best[1]}`: {best[2]}" if best else ""
        lines.append(f"- **{cause}**: {len(hit)} of {len(ok)} candidates{why}")
    return lines


def write_report(rows, space: DesignSpace, nominal: dict, verified: list[dict], winner: dict | None, reference,
                 base, out: pathlib.Path, summary: dict) -> None:
    import matplotlib  # noqa: PLC0415

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt  # noqa: PLC0415

    from biobiped_bringup.pipeline import JOINTS  # noqa: PLC0415
    from biobiped_data.report_html import write_html  # noqa: PLC0415

    ok = [r for r in rows if r["status"] == "ok"]
    objectives = [f"objective:{o}" for o in space.objectives]
    feasible = [r for r in ok if r["feasible"]]
    lines = [f"# Design optimization: {', '.join(space.objectives)}", "",
             f"{summary['trials']} candidates ({summary['feasible']} feasible, {summary['failed']} failed) in "
             f"{summary['search_s']:.1f} s; sampler {'CMA-ES' if len(objectives) == 1 else 'NSGA-II'}; motion: "
             f"{reference.source} ({reference.duration:.2f} s). Each candidate planned by Step 2 on its actuation "
             "(Steps 1-2 when it changes the rigid robot). Feasible: no u-SEA push, within the "
             f"{base.motor.supply_voltage:g} V supply, the drive's {base.drive.current_limit:g} A current limit"
             f"{'' if base.drive.limit_current else ' (off)'} and the motor's speed limit.", "",
             "Parameters: " + "; ".join(
                 f"`{p.name}` " + (f"in {list(p.choices)}" if p.categorical else
                                   f"{p.low:g} .. {p.high:g}{' (log)' if p.log else ''}") for p in space.parameters), ""]
    if reference.source == PAPER_SOURCE:
        lines += ["The motion's tau_hat is the simulator's own tau_e,J of the nominal open loop (its ground truth, "
                  "as the paper's study plans): no design's plan, the nominal's included, is a replay of the open "
                  "loop. The planner's model knows the losses of its `identified` section (all 0: the paper's "
                  "inverse).", ""]
    if reference.source == "the nominal open-loop excitation":
        lines += ["The motion's tau_hat is the driver's estimate of tau_e,J from the measured motor angles with the "
                  "nominal model (what `biobiped sweep` uses by default): Step 2 of the nominal design gives back the "
                  "open loop's motor angles, so the nominal's closed loop below is a replay of the open loop, the "
                  "yardstick the designs are compared with. A design's plan is not: its structures differ.", ""]
    # the picture
    if ok:
        infeasible = [r for r in ok if not r["feasible"]]
        if len(objectives) >= 2:
            fig, ax = plt.subplots(figsize=(7, 5))
            x, y = objectives[0], objectives[1]
            ax.scatter([r[x] for r in infeasible], [r[y] for r in infeasible], s=10, marker="x", color="red",
                       alpha=0.5, label="infeasible")
            ax.scatter([r[x] for r in feasible], [r[y] for r in feasible], s=12, label="feasible")
            if feasible:
                pts = np.array([[r[x], r[y]] for r in feasible])
                front = pts[pareto(pts)]
                front = front[np.argsort(front[:, 0])]
                ax.plot(front[:, 0], front[:, 1], "k-", lw=1, label="Pareto front")
            ax.scatter([nominal[x]], [nominal[y]], s=120, marker="*", color="grey", label="nominal", zorder=5)
            for k, r in enumerate(verified, start=1):
                ax.annotate(str(k), (r[x], r[y]), fontsize=9, color="green")
            ax.set_xlabel(space.objectives[0])
            ax.set_ylabel(space.objectives[1])
            ax.legend(fontsize=8)
            name, caption = "front.png", "the candidates' objectives, the front of the feasible ones, the verified designs numbered"
        else:
            numeric = [p for p in space.parameters if not p.categorical]
            cols = 1 + len(numeric)
            fig, axes = plt.subplots(1, cols, figsize=(4 * cols, 3.4), squeeze=False)
            ax = axes[0, 0]
            o = objectives[0]
            ax.scatter([r["trial"] for r in feasible], [r[o] for r in feasible], s=8, label="feasible")
            ax.scatter([r["trial"] for r in infeasible], [r[o] for r in infeasible], s=8, marker="x", color="red",
                       alpha=0.5, label="infeasible")
            if feasible:
                order = sorted(feasible, key=lambda r: r["trial"])
                ax.step([r["trial"] for r in order], np.minimum.accumulate([r[o] for r in order]), "k-", where="post",
                        lw=1, label="best so far")
            ax.axhline(nominal[o], color="grey", ls="--", lw=0.8, label="nominal")
            ax.set_xlabel("trial")
            ax.set_ylabel(space.objectives[0])
            ax.legend(fontsize=7)
            for k, p in enumerate(numeric, start=1):
                ax = axes[0, k]
                ax.scatter([r[p.name] for r in feasible], [r[o] for r in feasible], s=8)
                ax.scatter([r[p.name] for r in infeasible], [r[o] for r in infeasible], s=8, marker="x", color="red",
                           alpha=0.5)
                ax.axvline(nominal[p.name], color="grey", ls="--", lw=0.8)
                if p.log:
                    ax.set_xscale("log")
                ax.set_xlabel(p.name, fontsize=8)
            name, caption = "convergence.png", "the objective per trial (best so far) and against each parameter"
        fig.tight_layout()
        fig.savefig(out / name, dpi=80)
        plt.close(fig)
        lines += [f"![{caption}]({name})", "", f"{caption[0].upper()}{caption[1:]}; red crosses: infeasible, "
                  "plotted at their planned objective; dashed: the nominal design.", ""]
    # the verified designs
    lines += ["## Verified on the robot", ""]
    if not verified:
        lines += ["No feasible candidate to verify." if not feasible else "Verification not asked (--verify 0).", ""]
    else:
        keys = [p.name for p in space.parameters]
        show = [*objectives, "feasible", "closed_loop_duty_factor", "closed_loop_hop_height_m", "closed_loop_energy_J",
                "closed_loop_sigma_q_knee_deg", "hops_like_nominal"]
        lines.append("| | trial | " + " | ".join(keys + show) + " |")
        lines.append("|" + "---|" * (2 + len(keys) + len(show)))
        for k, r in enumerate([nominal, *verified]):
            label = "nominal" if k == 0 else str(k)
            lines.append(f"| {label} | {r['trial']} | " + " | ".join(_fmt(r.get(c)) for c in keys + show) + " |")
        lines += ["", "Closed loop: the design's own plan, feedforward + PD, on the simulated robot of that design "
                  "(its losses and sensors); hops like nominal: duty factor and hop height within "
                  f"{HOP_TOLERANCE} of the nominal design's closed loop. Params files: `best/<n>-trial<k>.yaml`.", ""]
        if not any(r["feasible"] for r in verified):
            lines += ["**No candidate is feasible**: the designs verified are the least infeasible ones (least total "
                      "violation); none is a winner.", ""]
        elif winner is None:
            lines += ["**No verified design hops like the nominal**: none is reported as a winner.", ""]
        else:
            o = objectives[0]
            lines += [f"Winner: trial {winner['trial']}, {space.objectives[0]} {winner[o]:.4g} vs the nominal's "
                      f"{nominal[o]:.4g} ({100 * (winner[o] / nominal[o] - 1):+.1f} %); closed-loop energy "
                      f"{winner['closed_loop_energy_J']:.4g} J vs {nominal['closed_loop_energy_J']:.4g} J.", ""]
    # side by side
    best = winner or (verified[0] if verified else None)
    if best is not None:
        lines += ["## What each motor must deliver: nominal and best", "",
                  "| | " + " | ".join(f"{j} nominal | {j} best" for j in JOINTS) + " |",
                  "|---|" + "---|---|" * len(JOINTS)]
        for q, label in (("torque_peak_Nm", "peak torque [N m]"), ("torque_rms_Nm", "RMS torque [N m]"),
                         ("current_peak_A", "peak current [A]"), ("current_rms_A", "RMS current [A]"),
                         ("voltage_peak_V", "peak voltage [V]"), ("motor_speed_peak_rpm", "peak rotor speed [rpm]")):
            lines.append(f"| {label} | " + " | ".join(f"{_fmt(nominal.get(f'{j}_{q}'))} | {_fmt(best.get(f'{j}_{q}'))}"
                                                      for j in JOINTS) + " |")
        lines += ["", "| all six motors | nominal | best |", "|---|---|---|"]
        for q in ("electrical_energy_J", "copper_loss_J", "push_s", "voltage_s", "current_s"):
            lines.append(f"| {q} | {_fmt(nominal.get(q))} | {_fmt(best.get(q))} |")
        if "dimension_best" in nominal:
            for q in ("dimension_accepted", "dimension_best", "dimension_best_energy_J"):
                lines.append(f"| {q} | {_fmt(nominal.get(q))} | {_fmt(best.get(q))} |")
        shares = sorted({k for r in (nominal, best) for k in r if k.startswith("share_")})
        lines += ["", "Each structure's share of each joint torque (RMS over the motion, N m, left leg):", "",
                  "| structure, joint | nominal | best |", "|---|---|---|"]
        for k in shares:
            structure, _, joint = k.removeprefix("share_").removesuffix("_rms_Nm").rpartition("_")
            label = f"{structure}, {joint}"
            lines.append(f"| {label} | {_fmt(nominal.get(k, 0.0))} | {_fmt(best.get(k, 0.0))} |")
        lines.append("")
    attached = summary.get("attachments") or []
    if attached:
        lines += ["## Attaching RF, BF or GAS", "",
                  "Each biarticular structure attached alone to the base design at its best stiffness (25 values "
                  "1-30 N/mm, log-spaced; best: the least time infeasible, then the least energy):", "",
                  "| structure | stiffness [N/m] | hip RMS current [A] | knee | ankle | energy [J] | copper loss [J] | "
                  "time infeasible [s] | its RMS torque hip / knee / ankle [N m] |", "|---|---|---|---|---|---|---|---|---|"]
        for a in attached:
            share = a.get("share_rms_Nm")
            lines.append(f"| {a['structure']} | {_fmt(a['stiffness_N_m'])} | {_fmt(a['hip_current_rms_A'])} | "
                         f"{_fmt(a['knee_current_rms_A'])} | {_fmt(a['ankle_current_rms_A'])} | "
                         f"{_fmt(a['electrical_energy_J'])} | {_fmt(a['copper_loss_J'])} | {_fmt(a['infeasible_s'])} | "
                         + (" / ".join(f"{share[j]:.3g}" for j in JOINTS) if share else "") + " |")
        slack = [a["structure"] for a in attached if a.get("share_rms_Nm") and not any(a["share_rms_Nm"].values())]
        lines.append("")
        if slack:
            lines += [f"Slack along the whole motion at every stiffness tried (its rest angles are beyond the "
                      f"motion's joint angles): {', '.join(slack)}.", ""]
    lines += ["## What made candidates infeasible", ""]
    explained = cliffs(rows, space)
    lines += (explained or ["Every candidate was feasible."]) + [""]
    if explained:
        lines += ["Per cause, the parameter whose lowest and highest third (or whose choices) differ most in how "
                  "often the cause occurs, among the candidates the sampler drew: where the sampler moved several "
                  "parameters together, one can stand in for another.", ""]
    if nominal.get("infeasible_because"):
        lines += [f"The nominal design: {nominal['infeasible_because']}.", ""]
    (out / "report.md").write_text("\n".join(lines) + "\n")
    write_html(out / "report.md")
