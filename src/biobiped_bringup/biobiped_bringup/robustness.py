"""``biobiped robustness``: the paper's method on robots that differ from the model (Monte Carlo).

Each sample is a robot drawn from the distributions of a spec file (``config/robustness.yaml``):
its masses, stiffnesses, R_a, contact stiffness, ... differ from the nominal model, which the
planner and controller keep. Per sample, what a hardware user would do: run the open-loop
excitation on that robot, Step 2 on its measured recording (its encoders) with the nominal model,
then the model-based run; recorded are sigma_q (model based minus open loop), the energy of both
runs, and whether each hops (:func:`biobiped_bringup.design.hops`). This is the paper's single pass;
no refinement of the plan from measured runs is done yet.

Spec::

    robustness:
      samples: 200
      seed: 1
      sensors: robot            # robot | ideal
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

from biobiped_bringup.design import JOINTS, closed_loop_figures
from biobiped_bringup.parallel import run_tasks
from biobiped_model import params
from biobiped_model.config import PlantConfig
from biobiped_model.params import ConfigError

SPEC_KEYS = ("samples", "seed", "sensors", "vary")


class RobustnessError(ValueError):
    """A Monte Carlo that cannot start as asked."""


@dataclasses.dataclass(frozen=True)
class Spec:
    samples: int
    seed: int
    sensors: str
    vary: dict          # key -> ("relative", r) | ("factor", lo, hi)


def load_spec(path: str | pathlib.Path) -> Spec:
    path = pathlib.Path(path)
    spec = params.read_section(path, "robustness", SPEC_KEYS)
    try:
        samples, seed = int(spec.get("samples", 200)), int(spec.get("seed", 1))
    except (TypeError, ValueError):
        raise ConfigError(f"{path}: samples and seed must be integers") from None
    sensors = spec.get("sensors", "robot")
    if sensors not in ("robot", "ideal"):
        raise ConfigError(f"{path}: sensors {sensors!r}; valid: robot, ideal")
    if samples < 1:
        raise ConfigError(f"{path}: samples must be >= 1")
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
    return Spec(samples, seed, sensors, vary)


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


def sample_tasks(spec: Spec, configs, planning, frequency: float, cycles: int) -> list[tuple[str, dict]]:
    """The (key, task) of every sample: its robot drawn (:func:`draw`) and built (validated) on
    ``configs.robot``, the model ``configs.model``.

    Raises:
        ConfigError: a drawn robot is not a valid config (naming the sample)."""
    tasks = []
    for k in range(spec.samples):
        overrides = draw(spec, configs.robot, k)
        robot = params.override(configs.robot, [f"{key}={json.dumps(v)}" for key, v in overrides.items()], f"sample {k}:")
        tasks.append((f"sample-{k}", {"k": k, "overrides": overrides, "robot": robot, "model": configs.model,
                                      "planning": planning, "frequency": frequency, "cycles": cycles}))
    return tasks


def sample_task(task: dict) -> dict:
    """One sample: the study's workflow on that robot (:func:`biobiped_bringup.design.closed_loop_figures`)."""
    row = {"sample": task["k"], **{f"robot:{k}": v for k, v in task["overrides"].items()}}
    row.update(closed_loop_figures(task["robot"], task["model"], task["planning"], task["frequency"], task["cycles"]))
    return row


def run_robustness(spec_path: str, out: pathlib.Path, config: str | None = None, samples: int | None = None,
                   seed: int | None = None, workers: int | None = None, dask: str | None = None,
                   frequency: float = 2.0, cycles: int = 10) -> list[dict]:
    from biobiped_bringup.study import planning_config, robot_and_model  # noqa: PLC0415

    try:
        spec = load_spec(spec_path)
        spec = dataclasses.replace(spec, samples=samples or spec.samples, seed=spec.seed if seed is None else seed)
        configs = robot_and_model(config, sensors=spec.sensors)
        planning = planning_config(config, [], frequency, cycles)
        tasks = sample_tasks(spec, configs, planning, frequency, cycles)
    except ValueError as err:
        raise RobustnessError(str(err)) from None
    out.mkdir(parents=True, exist_ok=True)
    (out / "spec.json").write_text(json.dumps(dataclasses.asdict(spec), indent=2) + "\n")
    start = time.monotonic()
    rows = run_tasks(sample_task, tasks, out / "journal.jsonl", workers, dask, label="samples")
    elapsed = time.monotonic() - start
    from biobiped_bringup.sweep import write_table  # noqa: PLC0415

    write_table(rows, out / "results.csv")
    summary = summarize(rows)
    (out / "summary.json").write_text(json.dumps(summary, indent=2) + "\n")
    write_report(rows, spec, summary, out, elapsed)
    return rows


def summarize(rows: list[dict]) -> dict:
    from biobiped_bringup.metrics import PAPER_TABLE2  # noqa: PLC0415

    ok = [r for r in rows if r["status"] == "ok"]
    out = {"samples": len(rows), "failed": len(rows) - len(ok)}
    if not ok:
        return out
    out["open_loop_hops"] = float(np.mean([bool(r["open_loop_hops"]) for r in ok]))
    out["model_based_hops"] = float(np.mean([bool(r["model_based_hops"]) for r in ok]))
    out["median_sigma_q_deg"] = {j: float(np.median([r[f"sigma_q_{j}_deg"] for r in ok])) for j in JOINTS}
    out["paper_sigma_q_deg"] = PAPER_TABLE2["sigma_q_deg"]
    out["median_energy_ratio"] = float(np.median([r["energy_ratio"] for r in ok]))
    out["energy_ratio_p90"] = float(np.percentile([r["energy_ratio"] for r in ok], 90))
    return out


def write_report(rows, spec: Spec, summary: dict, out: pathlib.Path, elapsed: float) -> None:
    import matplotlib  # noqa: PLC0415

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt  # noqa: PLC0415

    ok = [r for r in rows if r["status"] == "ok"]
    lines = [f"# Robustness: {len(rows)} robots that differ from the model", "",
             f"Seed {spec.seed}; sensors: {spec.sensors}; {elapsed:.0f} s. The model (planner, controller) is the "
             "nominal one; per sample the open-loop excitation on that robot, Step 2 on its measured recording, the "
             "model-based run (the paper's single pass).", "", "| drawn | law |", "|---|---|"]
    for key, law in spec.vary.items():
        lines.append(f"| `{key}` | " + (f"x (1 ± {law[1]:g}) uniform" if law[0] == "relative"
                                          else f"x {law[1]:g}-{law[2]:g} log-uniform") + " |")
    lines.append("")
    if ok:
        s = summary
        lines += ["| figure | value |", "|---|---|",
                  f"| hop kept, open loop | {100 * s['open_loop_hops']:.1f} % |",
                  f"| hop kept, model based | {100 * s['model_based_hops']:.1f} % |",
                  *[f"| median sigma_q {j} | {s['median_sigma_q_deg'][j]:.3f}° (paper {s['paper_sigma_q_deg'][j]:.3f}°) |"
                    for j in JOINTS],
                  f"| median energy, model based / open loop | {s['median_energy_ratio']:.4f} (90th percentile "
                  f"{s['energy_ratio_p90']:.4f}) |", f"| failed samples | {s['failed']} |", ""]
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
    (out / "report.md").write_text("\n".join(lines) + "\n")
