"""``biobiped sweep``: a design study over one or more config keys for one reference motion.

    biobiped sweep --vary structures.vas.stiffness=8e3:24e3:8 --vary structures.sol.stiffness=7e3:20e3:8
                   [--reference BAG | --plan PLAN.npz] [--step3] [--dimension] [--out DIR] [--workers N]
                   [--dask ADDRESS]

The reference motion: a recording's ``/joint_states`` (``--reference BAG``: angles and tau_e,J,
e.g. ``bags/hop-<UTC>/open_loop``), a plan's q_hat and tau_hat (``--plan``, e.g. a study's
``model_based_plan.npz``), or by default the nominal robot's open-loop excitation run here (the
study's run 1, in process). Writes to the output folder: ``results.csv`` (one row per design),
``journal.jsonl`` (the rows as they finish: a killed sweep resumes from it), ``designs/<id>.yaml``
(each design's overrides; with ``--dimension`` each row also ranks the motor-gearbox catalogue
against the design's plan: ``dimension_*`` columns), ``report.md`` with a plot of each requirement against each swept key
(infeasible designs marked) and the nominal design's structure shares.
"""

from __future__ import annotations

import csv
import pathlib
import time

import numpy as np
import yaml

from biobiped_bringup import pipeline
from biobiped_data.report_html import write_html
from biobiped_design import design
from biobiped_design.errors import DesignError
from biobiped_design.parallel import run_tasks
from biobiped_model.config import PlantConfig

PLOTTED = ("knee_torque_peak_Nm", "ankle_torque_peak_Nm", "knee_current_rms_A", "ankle_current_rms_A",
           "knee_voltage_peak_V", "ankle_voltage_peak_V", "electrical_energy_J", "copper_loss_J")


class SweepError(DesignError, ValueError):
    """A sweep that cannot start as asked."""


def nominal_reference(base: PlantConfig, planning, frequency: float, cycles: int):
    """The nominal robot's open-loop excitation (the study's run 1, in process, exact sensors):
    its joint angles and tau_e,J."""
    from biobiped_planning.reference import JointReference  # noqa: PLC0415

    runner = pipeline.InProcess(base, base, planning, frequency, cycles)
    runner.run("open_loop", None)
    recorded = runner.recording("open_loop")
    return JointReference(recorded.time, recorded.position, recorded.torque, "the nominal open-loop excitation")


def load_reference(reference: str | None, plan: str | None, base, planning, frequency, cycles):
    from biobiped_model.trajectory import MotorTrajectory  # noqa: PLC0415
    from biobiped_planning.reference import JointReference, from_bag  # noqa: PLC0415

    if reference and plan:
        raise SweepError("give --reference or --plan, not both")
    if reference:
        return from_bag(reference)
    if plan:
        trajectory = MotorTrajectory.load(plan)
        return JointReference(trajectory.time, trajectory.joint_position, trajectory.joint_torque, f"plan {plan}")
    return nominal_reference(base, planning, frequency, cycles)


def run_sweep(vary: list[str], out: pathlib.Path, config: str | None = None, overrides=(), reference: str | None = None,
              plan: str | None = None, step3: bool = False, workers: int | None = None, dask: str | None = None,
              frequency: float = 2.0, cycles: int = 10, dimension: tuple | None = None) -> list[dict]:
    """The sweep (see the module doc); returns the rows in the designs' order. ``dimension``:
    the catalogue's (motors, gearboxes, margin), ranked against each design's plan too."""
    from biobiped_bringup.configs import planning_config, split_overrides  # noqa: PLC0415
    from biobiped_model.config import load_plant_config  # noqa: PLC0415

    if not vary:
        raise SweepError("nothing to vary: give --vary KEY=VALUES at least once")
    try:
        axes = [design.parse_axis(v) for v in vary]
        designs = design.grid(axes)
        both, node = split_overrides(overrides)
        base = load_plant_config(config, both)
        planning = planning_config(config, node, frequency, cycles)
        for overrides_ in designs:          # every design valid before any run starts
            design.apply(base, overrides_)
    except ValueError as err:
        raise SweepError(str(err)) from None
    out.mkdir(parents=True, exist_ok=True)
    (out / "designs").mkdir(exist_ok=True)
    for d in designs:
        (out / "designs" / f"{design.design_id(d)}.yaml").write_text(yaml.safe_dump(d, sort_keys=False))
    start = time.monotonic()
    try:
        ref = load_reference(reference, plan, base, planning, frequency, cycles)
    except ValueError as err:
        raise SweepError(str(err)) from None
    nominal = design.nominal_of(axes, base)
    if nominal not in designs:
        designs = [*designs, nominal]          # the base design, for comparison: its row says nominal
    tasks = [(design.design_id(d), {"overrides": d, "base": base, "planning": planning, "reference": ref,
                                    "step3": step3, "frequency": frequency, "cycles": cycles, "dimension": dimension})
             for d in designs]
    rows = run_tasks(design.evaluate, tasks, out / "journal.jsonl", workers, dask, label="designs")
    for d, row in zip(designs, rows, strict=True):
        row["nominal"] = d == nominal
    elapsed = time.monotonic() - start
    write_table(rows, out / "results.csv")
    write_report(rows, axes, base, ref, planning, out, elapsed, step3)
    return rows


def write_table(rows: list[dict], path: pathlib.Path) -> None:
    columns: list[str] = []
    for row in rows:
        for k in row:
            if k not in columns and k != "traceback":
                columns.append(k)
    with path.open("w", newline="") as f:
        writer = csv.DictWriter(f, columns)
        writer.writeheader()
        for row in rows:
            writer.writerow({k: row.get(k, "") for k in columns})


def write_report(rows, axes, base, reference, planning, out: pathlib.Path, elapsed: float, step3: bool) -> None:
    import matplotlib  # noqa: PLC0415

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt  # noqa: PLC0415

    from biobiped_planning import feasibility  # noqa: PLC0415

    ok = [r for r in rows if r["status"] == "ok"]
    failed = [r for r in rows if r["status"] != "ok"]
    lines = [f"# Design study: {' x '.join(f'{a.key} ({len(a.values)})' for a in axes)}", "",
             f"{len(rows)} designs ({len(ok)} planned, {len(failed)} failed) in {elapsed:.1f} s; reference: "
             f"{reference.source} ({reference.duration:.2f} s). Requirements per motor of the left leg (the legs "
             "move alike); energy and copper loss of all six motors; peak voltage before the supply clamps it. "
             f"Supply {base.motor.supply_voltage:g} V, drive current limit "
             f"{base.drive.current_limit:g} A{' (on)' if base.drive.limit_current else ' (off)'}.", ""]
    nominal = design.nominal_of(axes, base)
    lines.append("Nominal values (its row: nominal = yes): " + ", ".join(f"`{k}` = {v}" for k, v in nominal.items()))
    lines.append("")
    keys = [a.key for a in axes]
    show = ["nominal", "feasible", "knee_torque_peak_Nm", "ankle_torque_peak_Nm", "knee_current_rms_A", "ankle_current_rms_A",
            "knee_voltage_peak_V", "electrical_energy_J", "copper_loss_J"]
    if step3:
        show += ["model_based_duty_factor", "model_based_hop_height_m", "energy_ratio", "sigma_q_knee_deg"]
    lines.append("| " + " | ".join(keys + show) + " |")
    lines.append("|" + "---|" * (len(keys) + len(show)))
    for r in ok:
        lines.append("| " + " | ".join(("yes" if r.get(k) else "") if k == "nominal" else fmt(r.get(k))
                                       for k in keys + show) + " |")
    for r in failed:
        lines.append(f"| {r['key']} failed: {r['reason']} |")
    lines.append("")
    if ok:
        fig, grid = plt.subplots(len(PLOTTED) // 2, 2 * len(axes), figsize=(5 * 2 * len(axes), 2.6 * len(PLOTTED) // 2),
                                 squeeze=False)
        for a, axis in enumerate(axes):
            for p, name in enumerate(PLOTTED):
                ax = grid[p // 2, 2 * a + p % 2]
                x = np.array([r[axis.key] for r in ok], float)
                y = np.array([r[name] for r in ok], float)
                good = np.array([bool(r["feasible"]) for r in ok])
                ax.scatter(x[good], y[good], s=12, label="feasible")
                ax.scatter(x[~good], y[~good], s=16, marker="x", color="red", label="infeasible")
                ax.axvline(float(nominal[axis.key]), color="grey", lw=0.7, ls="--")
                ax.set_xlabel(axis.key, fontsize=8)
                ax.set_ylabel(name, fontsize=8)
        grid[0, 0].legend(fontsize=7)
        fig.tight_layout()
        fig.savefig(out / "requirements.png", dpi=80)
        plt.close(fig)
        lines += ["![requirements against each swept key](requirements.png)", "",
                  "Each point is a design; dashed: the nominal value; red crosses: infeasible (a u-SEA would "
                  "push, the supply or the current limit exceeded).", ""]
    nominal_design = design.apply(base, nominal)
    plan = design.plan_design(reference, nominal_design, planning, nominal)
    feasibility.plot(plan, nominal_design, reference.position, out / "nominal_shares.png")
    lines += ["## The nominal design's structures", "",
              "![q_d and each structure's share of the joint torque](nominal_shares.png)", "",
              feasibility.report(plan, nominal_design).text(limit=10).replace("\n", "  \n"), ""]
    (out / "report.md").write_text("\n".join(lines) + "\n")
    write_html(out / "report.md")


def fmt(value) -> str:
    """A table cell: yes / **no**, 4 significant digits, or the text."""
    if isinstance(value, bool):
        return "yes" if value else "**no**"
    if isinstance(value, float):
        return f"{value:.4g}"
    return "" if value is None else str(value)
