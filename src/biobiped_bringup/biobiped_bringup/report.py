"""report.md and the PNG plots of a study."""

from __future__ import annotations

import itertools
import pathlib

import numpy as np

from biobiped_bringup import metrics as m
from biobiped_data.report_html import write_html

JOINTS = ("hip", "knee", "ankle")



#: What each plan route made the model-based plan from (pipeline.make_plan), as the report says it.
ROUTES = {"replay": "Step 2 ran on the open loop's /joint_states (measured angles, the driver's τ_e,J estimate "
                    "from the measured motor angles with the planner's model): a replay of its measured motor "
                    "angles, the baseline — not the method",
          "positions": "Steps 1 and 2 ran on the open loop's measured joint angles alone",
          "paper": "Step 2 ran on the simulator's own q and τ_e,J of the open loop (its ground truth: the paper's "
                   "experiment, the one route that reads the simulator's truth)"}

def _plots(out: pathlib.Path, runs: dict, frequency: float) -> list[str]:
    import matplotlib  # noqa: PLC0415

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt  # noqa: PLC0415

    names = []
    colours = {"open_loop": "tab:blue", "model_based": "tab:orange"}
    labels = {"open_loop": "open loop", "model_based": "model based"}

    def series(filename, title, extract, ylabel):
        fig, axes = plt.subplots(3, 1, figsize=(10, 7), sharex=True)
        for j, ax in enumerate(axes):
            for r, run in runs.items():
                ax.plot(run.time, extract(run)[:, j], color=colours[r], lw=0.9, label=labels[r])
            ax.set_ylabel(f"{JOINTS[j]} {ylabel}")
            ax.grid(alpha=0.3)
        axes[0].legend(loc="upper right")
        axes[0].set_title(title)
        axes[-1].set_xlabel("time [s]")
        fig.tight_layout()
        fig.savefig(out / filename, dpi=110)
        plt.close(fig)
        names.append(filename)

    series("joint_angles.png", "Joint angles, left leg", lambda r: np.degrees(r.q[:, :3]), "[deg]")
    series("motor_angles.png", "Motor angles (output side), left leg", lambda r: np.degrees(r.theta[:, :3]), "[deg]")
    series("motor_voltage.png", "Motor voltage, left leg", lambda r: r.voltage[:, :3], "[V]")
    series("motor_current.png", "Motor current, left leg", lambda r: r.current[:, :3], "[A]")

    fig, axes = plt.subplots(1, 2, figsize=(11, 4), sharey=True)
    for ax, (r, run) in zip(axes, runs.items(), strict=True):
        for s in m.cycle_slices(run, frequency):
            t = run.time[s] - run.time[s.start]
            ax.plot(t, run.grf[s, 0], color="tab:green", lw=0.8, alpha=0.7)
            ax.plot(t, run.grf[s, 1], color="tab:red", lw=0.8, alpha=0.5, ls="--")
        ax.set_title(f"GRF per cycle, {labels[r]} (left solid, right dashed)")
        ax.set_xlabel("time in cycle [s]")
        ax.grid(alpha=0.3)
    axes[0].set_ylabel("vertical GRF [N]")
    fig.tight_layout()
    fig.savefig(out / "grf_per_cycle.png", dpi=110)
    plt.close(fig)
    names.append("grf_per_cycle.png")

    fig, axes = plt.subplots(2, 1, figsize=(10, 6), sharex=True)
    for ax, (r, run) in zip(axes, runs.items(), strict=True):
        for s, name in enumerate(run.tendon_names):
            if name.startswith("left_") and name != "left_gl_ilio":
                ax.plot(run.time, run.tendon_force[:, s], lw=0.8, label=name[5:].upper())
        ax.set_ylabel("cable force [N]")
        ax.set_title(f"Tendon forces, left leg, {labels[r]}")
        ax.grid(alpha=0.3)
        ax.legend(loc="upper right", ncol=4)
    axes[-1].set_xlabel("time [s]")
    fig.tight_layout()
    fig.savefig(out / "tendon_forces.png", dpi=110)
    plt.close(fig)
    names.append("tendon_forces.png")

    fig, ax = plt.subplots(figsize=(10, 3.5))
    for r, run in runs.items():
        ax.plot(run.time, run.height, color=colours[r], lw=0.9, label=labels[r])
    ax.set_ylabel("hip height [m]")
    ax.set_xlabel("time [s]")
    ax.grid(alpha=0.3)
    ax.legend()
    fig.tight_layout()
    fig.savefig(out / "hip_height.png", dpi=110)
    plt.close(fig)
    names.append("hip_height.png")
    return names


def _differences(result: dict) -> list[str]:
    """Every way the simulated robot differs from the planner's and controller's model: what only
    the robot has (its losses, drive and sensors, which the model does not know), and parameters
    the two hold different values of."""
    only, diff = result.get("robot_only", {}), result.get("robot_differs_from_model", {})
    diff = {k: v for k, v in diff.items() if k not in only}
    lines = []
    if only:
        lines += ["What only the simulated robot has (the planner's inverse and the controller do not know it):", "",
                  "| key | robot |", "|---|---|"] + [f"| `{k}` | {v} |" for k, v in only.items()] + [""]
    if diff:
        lines += ["Where the robot's and the model's parameters differ:", "", "| key | robot | model |", "|---|---|---|"]
        lines += [f"| `{k}` | {v['robot']} | {v['model']} |" for k, v in diff.items()] + [""]
    if not lines:
        lines = ["The simulated robot and the model are the same (no unmodelled physics, exact sensors, the same "
                 "parameters).", ""]
    return lines


def _routes(result: dict) -> list[str]:
    """The plan routes' model-based runs side by side."""
    routes = result.get("routes", {})
    if len(routes) + len(result.get("refused_routes", {})) < 2:
        return []
    e_open = result["runs"]["open_loop"]["electrical_energy_J"]
    lines = ["## The plan routes side by side", "",
             "Each route's model-based run against the same open loop (σ per joint hip / knee / ankle). "
             "`paper` is the study's own: the tables above are its.", "",
             "| route | made from | duty | hop [m] | σ_q [°] | σ_θ [°] | σ_u [V] | σ_i [A] | energy [J] | vs open loop |",
             "|---|---|---|---|---|---|---|---|---|---|"]
    for ref, route in routes.items():
        t = route["table2"]
        cells = [" / ".join(f"{t[key][j]:.2f}" for j in JOINTS)
                 for key in ("sigma_q_deg", "sigma_theta_deg", "sigma_u_V", "sigma_i_A")]
        lines.append(f"| `{ref}` | {ROUTES[ref]} | {route['duty_factor']:.3f} | {route['hop_height_m']:.3f} | "
                     + " | ".join(cells) + f" | {route['electrical_energy_J']:.1f} | "
                     f"{route['electrical_energy_J'] / e_open:.3f}× |")
    for ref, why in result.get("refused_routes", {}).items():
        lines.append(f"| `{ref}` | {ROUTES[ref]} | not run: {why} | | | | | | | |")
    p = result["paper_table2"]["sigma_q_deg"]
    lines += ["", f"The paper's Table 2: σ_q {p['hip']:.2f} / {p['knee']:.2f} / {p['ankle']:.2f}°. Bags: "
              + ", ".join(f"`{route['bag']}`" for route in routes.values()) + ".", ""]
    return lines


def _pictures(out: pathlib.Path, runs: dict, frequency: float, robot) -> list[str]:
    """The robot seen (biobiped_viz.render): the Fig. 3 filmstrip of both runs, a video of each
    and one of both side by side; the report's lines for them, or why there are none."""
    from biobiped_viz import render  # noqa: PLC0415

    labels = {"open_loop": "open loop", "model_based": "model based"}
    try:
        renderer = render.RobotRenderer(robot)
    except render.RenderUnavailable as err:
        return [f"No pictures: {err}. Everything else in this report stands.", ""]
    try:
        render.filmstrip(renderer, {labels[r]: run for r, run in runs.items()}, frequency, out / "filmstrip.png")
        # The videos: each frame of both runs drawn once, and handed to the three encoders (each in
        # its own ffmpeg process, encoding while the next frame is drawn).
        renderer.set_samples(render.VIDEO_SAMPLES)
        renderer.frame_run(list(runs.values()))        # one scale for both halves of the side-by-side
        writers = {r: render.VideoWriter(out / f"{r}.mp4") for r in runs}
        both = render.VideoWriter(out / "side_by_side.mp4")
        streams = [renderer.run_frames(run, render.frame_times(run), label=labels[r], clock=True)
                   for r, run in runs.items()]
        for frames in itertools.zip_longest(*streams):
            for writer, frame in zip(writers.values(), frames, strict=True):
                if frame is not None:
                    writer.add(frame)
            if all(f is not None for f in frames):
                both.add(np.concatenate(frames, axis=1))
        for writer in (*writers.values(), both):
            writer.close()
    finally:
        renderer.close()
    return ["![filmstrip](filmstrip.png)", "",
            "Snapshots over the second cycle of each run with the left foot's vertical GRF beneath, "
            "as the paper's Fig. 3 (cables orange while taut, grey while slack; a foot in contact red, "
            "its GRF a green arrow beside it). The videos name their run and its sim time on every frame:", "",
            "[open loop](open_loop.mp4) [model based](model_based.mp4)", "",
            "[both side by side](side_by_side.mp4) (left: open loop)", ""]


def write_report(out: pathlib.Path, result: dict, runs: dict, frequency: float, robot=None) -> pathlib.Path:
    """report.md with its plots; with ``robot`` (the simulated robot's PlantConfig) the pictures too."""
    plots = _plots(out, runs, frequency)
    pictures = _pictures(out, runs, frequency, robot) if robot is not None else []
    r = result["runs"]
    lines = ["# BioBiped1 hopping in place: open-loop excitation vs model-based control", "",
             f"{r['open_loop']['cycles']} cycles at {frequency:g} Hz, "
             f"{'in process' if result['execution'] == 'in_process' else 'over ROS 2 (lockstep, separate processes)'}; "
             f"bags: `{r['open_loop']['bag']}`, `{r['model_based']['bag']}`.", "",
             f"**Conditions**: {result['conditions']['text']}. The planner and controller use the model; "
             f"{ROUTES.get(result['plan_from']['reference'], result['plan_from']['reference'])}; "
             f"the metrics below are from the {result['conditions']['metrics_from'].replace('_', ' ')} topics.", "",
             *_differences(result), *(["## The robot", "", *pictures] if pictures else []),
             "## Hopping", "", "| | open loop | model based | paper |", "|---|---|---|---|",
             f"| duty factor | {r['open_loop']['duty_factor']:.3f} | {r['model_based']['duty_factor']:.3f} | "
             f"{result['paper']['duty_factor']:.4f} |",
             f"| hop height [m] | {r['open_loop']['hop_height_m']:.3f} | {r['model_based']['hop_height_m']:.3f} | "
             f"{result['paper']['hop_height_m']:.2f} |",
             f"| electrical energy [J] | {r['open_loop']['electrical_energy_J']:.2f} | "
             f"{r['model_based']['electrical_energy_J']:.2f} | — |", "",
             "## Table 2: standard deviations of the model-based from the open-loop trajectories (left leg)", "",
             "| | hip | knee | ankle | paper hip | paper knee | paper ankle |", "|---|---|---|---|---|---|---|"]
    labels = {"sigma_q_deg": "σ_q [°]", "sigma_theta_deg": "σ_θ [°]", "sigma_u_V": "σ_u [V]", "sigma_i_A": "σ_i [A]"}
    for key, label in labels.items():
        ours, paper = result["table2"][key], result["paper_table2"][key]
        lines.append(f"| {label} | " + " | ".join(f"{ours[j]:.4f}" for j in JOINTS) + " | "
                     + " | ".join(f"{paper[j]:.4f}" for j in JOINTS) + " |")
    lines += ["", *_routes(result)]
    lines += ["## Energy from the samples", "",
              "| run | energy counters [J] | u i of the samples [J] | ratio |", "|---|---|---|---|"]
    energies = {"open_loop": r["open_loop"]} | {
        (f"model_based ({ref})" if len(result.get("routes", {})) > 1 else "model_based"): route
        for ref, route in (result.get("routes") or {"": r["model_based"]}).items()}
    for run_name, run in energies.items():
        lines.append(f"| {run_name} | {run['electrical_energy_J']:.2f} | {run['samples_energy_J']:.2f} | "
                     f"{run['samples_energy_J'] / run['electrical_energy_J']:.4f} |")
    lines += ["", "The published u and i are the drive's means over each control period (as a drive reports its "
              "averaged current and applied voltage); the counters integrate u i at the physics rate.", ""]
    lines += ["## Drives", "", "| run | motor | peak |u| [V] | RMS u [V] | peak |i| [A] | RMS i [A] | feedforward share |",
              "|---|---|---|---|---|---|---|"]
    for run_name, drives in result["drives"].items():
        for motor, d in drives.items():
            if motor.startswith("left_"):
                lines.append(f"| {run_name} | {motor} | {d['peak_voltage_V']:.2f} | {d['rms_voltage_V']:.2f} | "
                             f"{d['peak_current_A']:.2f} | {d['rms_current_A']:.2f} | {d['feedforward_share']:.2f} |")
    lines += ["", f"Limits: supply {result['limits']['supply_voltage_V']:g} V, controller current limit "
                  f"{result['limits']['current_limit_A']:g} A, enforced on the current each command predicts "
                  "at the measured speed; within a control period the drive's PD can exceed it. The feedforward "
                  "share is Σ|u_ff| / Σ|u| of the commanded feedforward against the applied voltage; the open "
                  "loop has no model feedforward, so its share is the current limit's trim of the PD voltage.", "",
              "## Tendon slack", "", "| run | structure | slack events | time slack |", "|---|---|---|---|"]
    for run_name, slack in result["slack"].items():
        for name, s in slack.items():
            if name.startswith("left_") and s["events"]:
                lines.append(f"| {run_name} | {name} | {s['events']} | {100 * s['slack_fraction']:.1f} % |")
    if result.get("plan_notes"):
        lines += ["", "## What planning chose", ""] + [f"- {v}" for v in result["plan_notes"]]
    if result["plan_violations"]:
        lines += ["", "## Where the plan was clamped", ""] + [f"- {v}" for v in result["plan_violations"][:30]]
    lines += ["", "## Definitions", "", m.__doc__.split("Definitions (also written into report.md):")[1].strip(), "",
              "## Plots", ""] + [f"![{p}]({p})" for p in plots]
    path = out / "report.md"
    path.write_text("\n".join(lines) + "\n")
    write_html(path)              # report.html: the same, one self-contained page
    return path
