"""``biobiped robustness``: the paper's method on robots that differ from the model (Monte Carlo).

Each sample is a robot drawn from the distributions of a spec file (``config/robustness.yaml``):
its masses, stiffnesses, R_a, contact stiffness, ... differ from the nominal model, which the
planner and controller keep. Per sample, what a hardware user would do: run the open-loop
excitation on that robot, Step 2 on its measured recording (its encoders) with the nominal model,
then the model-based run; recorded are sigma_q (model based minus open loop), the energy of both
runs, and whether each hops: every evaluated cycle flies at least half as long as the nominal
robot's open loop does (:func:`biobiped_bringup.pipeline.hops`). Each plan route of ``routes`` is
run on the same open loop (:func:`biobiped_bringup.pipeline.hop`). This is the paper's single pass;
with ``trials`` above 1 (the spec's key or ``--trials``) each sample also learns from trials on the
first route (:func:`biobiped_bringup.learning.learn`: its own open loop, then ``trials`` model-based
runs, each plan updated from the run before): its best trial's sigma_q (by the encoders), and whether
sigma_q grew after trial 2 — every such sample is named in the report.

Spec::

    robustness:
      samples: 200
      seed: 1
      sensors: robot            # robot | ideal
      routes: [paper, positions, replay]   # the plan routes, each per sample (the first is the headline)
      trials: 1                 # > 1: each sample also learns from this many trials on the first route
      vary:                     # per key: relative: r -> nominal x (1 + U(-r, r));
        robot.trunk.mass: {relative: 0.10}          # factor: [lo, hi] -> nominal x log-uniform(lo, hi)
        contact.stiffness: {factor: [0.5, 2.0]}

Sample k's draw comes from ``numpy.random.default_rng([seed, k])`` (and its encoders' noise seed
from it), so a sample is the same whatever the executor and whichever samples ran before it. Every
sample's robot is built and validated before any run starts.
"""

from __future__ import annotations

import dataclasses
import json
import pathlib
import time

import numpy as np

from biobiped_bringup.pipeline import FLIGHT_S, JOINTS, REFERENCES, InProcess, hop, hop_figures
from biobiped_data.report_html import write_html
from biobiped_design.errors import DesignError
from biobiped_design.parallel import run_tasks
from biobiped_model import params
from biobiped_model.config import PlantConfig
from biobiped_model.params import ConfigError

SPEC_KEYS = ("samples", "seed", "sensors", "routes", "vary", "trials", "robot")
FOLDED_DEG = 20.0      # a route's run whose knee is this far (sigma_q) from the open loop's has folded the robot
FLIGHT_SHARE = 0.5    # a sample hops when every cycle flies at least this share of the nominal open loop's flight


class RobustnessError(DesignError, ValueError):
    """A Monte Carlo that cannot start as asked."""


@dataclasses.dataclass(frozen=True)
class Spec:
    samples: int
    seed: int
    sensors: str
    vary: dict          # key -> ("relative", r) | ("factor", lo, hi)
    routes: tuple[str, ...] = REFERENCES
    trials: int = 1     # > 1: learning from this many trials on the first route, per sample
    robot: str = "hardware"   # the named robot (config/robots.yaml) the samples are drawn around


def load_spec(path: str | pathlib.Path) -> Spec:
    path = pathlib.Path(path)
    spec = params.read_section(path, "robustness", SPEC_KEYS)
    try:
        samples, seed, trials = int(spec.get("samples", 200)), int(spec.get("seed", 1)), int(spec.get("trials", 1))
    except (TypeError, ValueError):
        raise ConfigError(f"{path}: samples, seed and trials must be integers") from None
    if trials < 1:
        raise ConfigError(f"{path}: trials must be >= 1")
    robot = str(spec.get("robot", "hardware"))
    sensors = spec.get("sensors", "robot")
    if sensors not in ("robot", "ideal"):
        raise ConfigError(f"{path}: sensors {sensors!r}; valid: robot, ideal")
    if samples < 1:
        raise ConfigError(f"{path}: samples must be >= 1")
    routes = spec.get("routes", list(REFERENCES))
    if not (isinstance(routes, list) and routes and all(r in REFERENCES for r in routes)
            and len(set(routes)) == len(routes)):
        raise ConfigError(f"{path}: routes {routes!r}; expected a list of distinct routes of {', '.join(REFERENCES)}")
    vary = {}
    for key, law in (spec.get("vary") or {}).items():
        hint, _ = params.leaf(PlantConfig, key)
        if hint is not float:
            raise ConfigError(f"{path}: vary {key}: only real-valued keys can be drawn")
        if not isinstance(law, dict) or len(law) != 1 or next(iter(law)) not in ("relative", "factor"):
            raise ConfigError(f"{path}: vary {key}: expected {{relative: r}} or {{factor: [lo, hi]}}")
        kind, value = next(iter(law.items()))
        if kind == "relative":
            if not isinstance(value, int | float) or not 0 <= value < 1:
                raise ConfigError(f"{path}: vary {key}: relative {value!r} must be in [0, 1)")
            vary[key] = ("relative", float(value))
        else:
            if not (isinstance(value, list) and len(value) == 2 and all(isinstance(v, int | float) for v in value)
                    and 0 < value[0] <= value[1]):
                raise ConfigError(f"{path}: vary {key}: factor {value!r} must be [lo, hi] with 0 < lo <= hi")
            vary[key] = ("factor", float(value[0]), float(value[1]))
    return Spec(samples, seed, sensors, vary, tuple(routes), trials, robot)


def draw(spec: Spec, nominal: PlantConfig, k: int) -> dict:
    """Sample k's overrides of the robot (and its encoder noise seed)."""
    rng = np.random.default_rng([spec.seed, k])
    flat = params.flatten(nominal)
    out = {}
    for key, law in spec.vary.items():
        if law[0] == "relative":
            out[key] = float(flat[key] * (1.0 + rng.uniform(-law[1], law[1])))
        else:
            out[key] = float(flat[key] * np.exp(rng.uniform(np.log(law[1]), np.log(law[2]))))
    out["sensors.seed"] = int(rng.integers(0, 2**31 - 1))
    return out


def sample_tasks(spec: Spec, configs, planning, frequency: float, cycles: int,
                 min_flight: float = FLIGHT_S) -> list[tuple[str, dict]]:
    """The (key, task) of every sample: its robot drawn (:func:`draw`) and built (validated) on
    ``configs.robot``, the model ``configs.model``.

    Raises:
        ConfigError: a drawn robot is not a valid config (naming the sample)."""
    tasks = []
    for k in range(spec.samples):
        overrides = draw(spec, configs.robot, k)
        robot = params.override(configs.robot, [f"{key}={json.dumps(v)}" for key, v in overrides.items()], f"sample {k}:")
        tasks.append((f"sample-{k}", {"k": k, "overrides": overrides, "robot": robot, "model": configs.model,
                                      "planning": planning, "frequency": frequency, "cycles": cycles,
                                      "routes": spec.routes, "min_flight": min_flight, "trials": spec.trials}))
    return tasks


def sample_task(task: dict) -> dict:
    """One sample: the study's workflow on that robot (:func:`biobiped_bringup.pipeline.hop` and
    :func:`biobiped_bringup.pipeline.hop_figures`, as ``closed_loop_figures``), then, with trials,
    the learning on its first route from that hop's open loop and first model-based run."""
    row = {"sample": task["k"], **{f"robot:{k}": v for k, v in task["overrides"].items()}}
    runner = InProcess(task["robot"], task["model"], task["planning"], task["frequency"], task["cycles"])
    outcome = hop(runner, task["model"], task["planning"], task["routes"])
    row.update(hop_figures(outcome, task["frequency"], task["cycles"], task["min_flight"]))
    if task.get("trials", 1) > 1:
        row.update(learned_figures(task, runner, outcome))
    return row


def learned_figures(task: dict, runner, outcome) -> dict:
    """One sample's learning from trials on its first route, on from the sample's hop (``outcome`` on
    ``runner``): the best trial's sigma_q by the encoders, trial 1's and the best one's sums, and
    whether sigma_q grew after trial 2 (with the run's words)."""
    from biobiped_bringup.learning import learn  # noqa: PLC0415

    result = learn(runner, task["model"], task["planning"], task["frequency"], task["routes"][0], task["trials"],
                   after=outcome)
    best = result.trials[result.best]
    sums = [sum(t.sigma_q_deg.values()) for t in result.trials]
    return {**{f"learned:sigma_q_{j}_deg": best.sigma_q_deg[j] for j in JOINTS},
            "learned:energy_ratio": best.energy_ratio, "learned:best_trial": result.best + 1,
            "learned:trial1_sigma_q_sum_deg": sums[0], "learned:best_sigma_q_sum_deg": sums[result.best],
            "learned:grew_after_trial2": bool(result.warnings), "learned:warnings": " | ".join(result.warnings)}


def nominal_flight(configs, planning, frequency: float, cycles: int) -> float:
    """The nominal robot's open-loop flight per cycle [s], the mean over the evaluated cycles."""
    from biobiped_bringup.pipeline import InProcess, flight_times  # noqa: PLC0415

    runner = InProcess(configs.robot, configs.model, planning, frequency, cycles)
    runner.run("open_loop", None)
    return float(np.mean(flight_times(runner.samples("open_loop"), frequency)))


def run_robustness(spec_path: str, out: pathlib.Path, config: str | None = None, samples: int | None = None,
                   seed: int | None = None, workers: int | None = None, dask: str | None = None,
                   frequency: float = 2.0, cycles: int = 10, trials: int | None = None,
                   robot: str | None = None) -> list[dict]:
    from biobiped_bringup.configs import planning_config, robot_and_model  # noqa: PLC0415

    try:
        spec = load_spec(spec_path)
        spec = dataclasses.replace(spec, samples=samples or spec.samples, seed=spec.seed if seed is None else seed,
                                   trials=spec.trials if trials is None else trials, robot=robot or spec.robot)
        if spec.trials < 1:
            raise ConfigError(f"--trials {spec.trials}: must be >= 1")
        configs = robot_and_model(config, sensors=spec.sensors, robot=spec.robot)
        planning = planning_config(config, [], frequency, cycles)
        tasks = sample_tasks(spec, configs, planning, frequency, cycles)      # every robot valid before any run
    except ValueError as err:
        raise RobustnessError(str(err)) from None
    flight = nominal_flight(configs, planning, frequency, cycles)
    print(f"[robustness] the nominal open loop flies {flight:.3f} s per cycle: a sample hops when every cycle "
          f"flies at least {FLIGHT_SHARE * flight:.3f} s", flush=True)
    for _, task in tasks:
        task["min_flight"] = FLIGHT_SHARE * flight
    out.mkdir(parents=True, exist_ok=True)
    (out / "spec.json").write_text(json.dumps({**dataclasses.asdict(spec), "nominal_flight_s": flight,
                                               "min_flight_s": FLIGHT_SHARE * flight}, indent=2) + "\n")
    start = time.monotonic()
    rows = run_tasks(sample_task, tasks, out / "journal.jsonl", workers, dask, label="samples")
    elapsed = time.monotonic() - start
    from biobiped_design.sweep import write_table  # noqa: PLC0415

    write_table(rows, out / "results.csv")
    summary = summarize(rows, spec.routes)
    summary["min_flight_s"] = FLIGHT_SHARE * flight
    (out / "summary.json").write_text(json.dumps(summary, indent=2) + "\n")
    write_report(rows, spec, summary, out, elapsed)
    return rows


def summarize(rows: list[dict], routes: tuple[str, ...] = ("paper",)) -> dict:
    """The share of samples that hop, the median sigma_q and energy ratio: of the first route, and
    per route under ``routes`` (columns ``<route>:...`` when several ran)."""
    from biobiped_bringup.metrics import PAPER_TABLE2  # noqa: PLC0415

    ok = [r for r in rows if r["status"] == "ok"]
    out = {"samples": len(rows), "failed": len(rows) - len(ok)}
    if not ok:
        return out
    out["open_loop_hops"] = float(np.mean([bool(r["open_loop_hops"]) for r in ok]))
    out["paper_sigma_q_deg"] = PAPER_TABLE2["sigma_q_deg"]

    def of(prefix: str) -> dict:
        """Hops over every sample that ran (a refused plan hops not); the medians over the runs made."""
        ran = [r for r in ok if not r.get(f"{prefix}refused")]
        out = {"model_based_hops": float(np.mean([bool(r[f"{prefix}model_based_hops"]) for r in ok])),
               "refused": [int(r["sample"]) for r in ok if r.get(f"{prefix}refused")]}
        if ran:
            ratio = [r[f"{prefix}energy_ratio"] for r in ran]
            out.update({"median_sigma_q_deg": {j: float(np.median([r[f"{prefix}sigma_q_{j}_deg"] for r in ran]))
                                               for j in JOINTS},
                        "median_energy_ratio": float(np.median(ratio)),
                        "energy_ratio_p90": float(np.percentile(ratio, 90))})
        return out

    out.update(of(""))
    out["routes"] = {ref: of(f"{ref}:" if len(routes) > 1 else "") for ref in routes}
    learned = [r for r in ok if "learned:sigma_q_hip_deg" in r]
    if learned:
        out["learned"] = {"route": routes[0], "samples": len(learned),
                          "median_sigma_q_deg": {j: float(np.median([r[f"learned:sigma_q_{j}_deg"] for r in learned]))
                                                 for j in JOINTS},
                          "median_energy_ratio": float(np.median([r["learned:energy_ratio"] for r in learned])),
                          "improved": int(sum(r["learned:best_trial"] > 1 for r in learned)),
                          "grew_after_trial2": [int(r["sample"]) for r in learned if r["learned:grew_after_trial2"]]}
    return out


def write_report(rows, spec: Spec, summary: dict, out: pathlib.Path, elapsed: float) -> None:
    import matplotlib  # noqa: PLC0415

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt  # noqa: PLC0415

    ok = [r for r in rows if r["status"] == "ok"]
    lines = [f"# Robustness: {len(rows)} robots that differ from the model", "",
             f"Robot: {spec.robot} (config/robots.yaml); seed {spec.seed}; sensors: {spec.sensors}; {elapsed:.0f} s. "
             "The model (planner, controller) is the "
             "nominal one; per sample the open-loop excitation on that robot, Step 2 on its measured recording, the "
             "model-based run (the paper's single pass).", "", "| drawn | law |", "|---|---|"]
    for key, law in spec.vary.items():
        lines.append(f"| `{key}` | " + (f"x (1 ± {law[1]:g}) uniform" if law[0] == "relative"
                                          else f"x {law[1]:g}-{law[2]:g} log-uniform") + " |")
    lines.append("")
    if ok:
        s = summary
        paper = s["paper_sigma_q_deg"]
        lines += [f"A hop is kept when every evaluated cycle flies at least {s.get('min_flight_s', 0):.3f} s (half "
                  "the nominal open loop's flight).", "",
                  f"Open loop: the hop kept in {100 * s['open_loop_hops']:.1f} % of the samples; failed samples: "
                  f"{s['failed']}.", "",
                  "| route | hop kept, model based | median σ_q hip / knee / ankle [°] | median energy vs open loop "
                  "(90th percentile) |", "|---|---|---|---|"]
        for ref, f in s["routes"].items():
            refused = f" ({len(f['refused'])} plans refused)" if f["refused"] else ""
            if "median_sigma_q_deg" not in f:
                lines.append(f"| `{ref}` | {100 * f['model_based_hops']:.1f} %{refused} | every plan refused | |")
                continue
            q = f["median_sigma_q_deg"]
            lines.append(f"| `{ref}` | {100 * f['model_based_hops']:.1f} %{refused} | {q['hip']:.3f} / {q['knee']:.3f} / "
                         f"{q['ankle']:.3f} | {f['median_energy_ratio']:.4f} ({f['energy_ratio_p90']:.4f}) |")
        lines += [f"| the paper's Table 2 | | {paper['hip']:.3f} / {paper['knee']:.3f} / {paper['ankle']:.3f} | |", ""]
        if "learned" in s:
            learned = s["learned"]
            q = learned["median_sigma_q_deg"]
            grew = learned["grew_after_trial2"]
            lines += [f"Learning from {spec.trials} trials on the `{learned['route']}` route, per sample: median σ_q of "
                      f"the best trial (by the encoders) {q['hip']:.3f} / {q['knee']:.3f} / {q['ankle']:.3f}°, median "
                      f"energy {learned['median_energy_ratio']:.4f}× the open loop's; a later trial better than the "
                      f"first in {learned['improved']} of {learned['samples']} samples. σ_q grew after trial 2 in "
                      f"{len(grew)} samples" + (": " + ", ".join(f"sample {k}" for k in grew) if grew else "") + ".", ""]
        fig, axes = plt.subplots(2, 3, figsize=(14, 7))
        k = np.array([r["sample"] for r in ok])
        for j, joint in enumerate(JOINTS):
            ax = axes[0, j]
            ax.scatter(k, [r[f"sigma_q_{joint}_deg"] for r in ok], s=8,
                       c=["tab:blue" if r["model_based_hops"] else "red" for r in ok])
            ax.axhline(summary["paper_sigma_q_deg"][joint], color="grey", ls="--", lw=0.8, label="paper")
            ax.set_title(f"sigma_q {joint} [deg] per sample (red: no hop)")
            ax.set_xlabel("sample")
        axes[0, 0].legend(fontsize=7)
        axes[1, 0].hist([r["energy_ratio"] for r in ok], bins=30)
        axes[1, 0].set_title("energy, model based / open loop")
        for ax, key in zip(axes[1, 1:], list(spec.vary)[:2], strict=False):
            ax.hist([r[f"robot:{key}"] for r in ok], bins=30)
            ax.set_title(f"drawn {key}", fontsize=8)
        fig.tight_layout()
        fig.savefig(out / "robustness.png", dpi=80)
        plt.close(fig)
        lines += ["![per sample and distributions](robustness.png)", ""]
    for r in rows:
        if r["status"] != "ok":
            lines.append(f"- {r['key']} failed: {r['reason']}")
        for ref in spec.routes:
            if r.get(f"{ref}:refused"):
                lines.append(f"- {r['key']}, `{ref}` route not run: {r[f'{ref}:refused']}")
    folded = [(r, ref) for r in ok for ref in spec.routes
              if not r.get(f"{ref}:refused") and r.get(f"{ref}:sigma_q_knee_deg", 0.0) > FOLDED_DEG]
    for r, ref in folded:
        lines.append(f"- sample {r['sample']}, `{ref}` route: the robot folded (σ_q knee "
                     f"{r[f'{ref}:sigma_q_knee_deg']:.1f}° > {FOLDED_DEG:g}°); its plan asked up to "
                     f"{r.get(f'{ref}:plan_peak_current_A', float('nan')):.0f} A")
    (out / "report.md").write_text("\n".join(lines) + "\n")
    write_html(out / "report.md")
