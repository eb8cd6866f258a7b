"""The study's metrics, as functions of a run's arrays (:class:`Run`).

A :class:`biobiped_data.runs.Run` comes from a bag (:func:`biobiped_data.runs.load_run`, what the study does) or
straight from an in-process closed loop (:func:`biobiped_bringup.closed_loop.run_closed_loop`, what
scripts/calibrate.py does); both give the same arrays for the same run, so every figure is computed
by the same code whichever way the run was made.

Definitions (also written into report.md):
- samples: one per control period, by header stamp (copies of a stamp, e.g. states republished
  while the lockstep sim waited, count once);
- evaluation window: from the end of the first excitation cycle to the end of the run (the first
  cycle starts from standing and is a transient);
- duty factor: the fraction of the window in which the left foot is in contact (the legs move
  alike), i.e. the mean over its cycles of stance time / cycle period;
- hop height: per cycle of the window, highest minus lowest hip height (the trunk's vertical
  excursion, stance compression included), averaged over the cycles;
- electrical energy: the net electrical energy of the whole run, sum over the motors of the
  drives' energy counters (MotorStates.energy, u i integrated at the physics rate) at the run's
  last sample minus its first;
- energy of the samples: the same from the published u and i (the drive's means over each control
  period), sum over the samples after the first of u i times the period: within 1 % of the
  counters when the samples describe what the drives did;
- Table 2: per joint of the left leg, the standard deviation over the window of the model-based
  run minus the open-loop run, sample by sample: sigma_q, sigma_theta [deg], sigma_u [V], sigma_i [A].
"""

from __future__ import annotations

import numpy as np

from biobiped_bringup.errors import BringupError
from biobiped_data.runs import Run
from biobiped_model.config import motor_names

PAPER_TABLE2 = {
    "sigma_q_deg": {"hip": 0.8252, "knee": 1.7741, "ankle": 3.0559},
    "sigma_theta_deg": {"hip": 0.2789, "knee": 4.2434, "ankle": 3.2883},
    "sigma_u_V": {"hip": 0.22277, "knee": 3.1192, "ankle": 1.7518},
    "sigma_i_A": {"hip": 0.3485, "knee": 0.8337, "ankle": 0.5538},
}
PAPER_DUTY_FACTOR = 0.2557
PAPER_HOP_HEIGHT_M = 0.26
LEFT = {"hip": 0, "knee": 1, "ankle": 2}


def cycle_slices(run: Run, frequency: float) -> list[slice]:
    """Index ranges of the whole cycles of the evaluation window (the first cycle left out)."""
    per_cycle = int(round(1.0 / frequency / run.period))
    n_cycles = (run.stamps.size - 1) // per_cycle
    return [slice(c * per_cycle, (c + 1) * per_cycle) for c in range(1, n_cycles)]


class MetricsError(BringupError, ValueError):
    """A run too short (or otherwise unfit) for the metrics."""


def run_metrics(run: Run, frequency: float, cycles: int) -> dict:
    slices = cycle_slices(run, frequency)
    if not slices:
        raise MetricsError("the run is shorter than two cycles: nothing to evaluate after the first")
    duty = float(np.mean([run.in_contact[s, 0].mean() for s in slices]))
    hop = float(np.mean([np.ptp(run.height[s]) for s in slices]))
    energy = float(np.sum(run.energy[-1] - run.energy[0]))
    return {"duty_factor": duty, "hop_height_m": hop, "electrical_energy_J": energy,
            "samples_energy_J": samples_energy(run),
            "cycles": cycles, "frequency_hz": frequency,
            "duty_factor_per_cycle": [float(run.in_contact[s, 0].mean()) for s in slices],
            "hop_height_per_cycle_m": [float(np.ptp(run.height[s])) for s in slices]}


def samples_energy(run: Run) -> float:
    """The run's electrical energy from its samples' u and i [J]: each sample's are the means over
    the control period that ends at its stamp, so the first sample's period is before the run."""
    return float(np.sum(run.voltage[1:] * run.current[1:]) * run.period)


def table2(open_loop: Run, model_based: Run, frequency: float) -> dict:
    n = min(open_loop.stamps.size, model_based.stamps.size)
    window = slice(cycle_slices(open_loop, frequency)[0].start, n)
    out = {"sigma_q_deg": {}, "sigma_theta_deg": {}, "sigma_u_V": {}, "sigma_i_A": {}}
    for joint, j in LEFT.items():
        out["sigma_q_deg"][joint] = float(np.degrees(np.std(model_based.q[window, j] - open_loop.q[window, j])))
        out["sigma_theta_deg"][joint] = float(np.degrees(np.std(model_based.theta[window, j] - open_loop.theta[window, j])))
        out["sigma_u_V"][joint] = float(np.std(model_based.voltage[window, j] - open_loop.voltage[window, j]))
        out["sigma_i_A"][joint] = float(np.std(model_based.current[window, j] - open_loop.current[window, j]))
    return out


def drive_figures(run: Run) -> dict:
    """Peak and RMS voltage and current per motor, share of the voltage the feedforward carries,
    over the commanded periods (the run's last state ends it: whether a command for it went out
    before the controller stopped is up to timing, so it is left out)."""
    out = {}
    commanded = slice(0, run.stamps.size - 1)
    for m, name in enumerate(motor_names()):
        u, i = run.voltage[commanded, m], run.current[commanded, m]
        share = float(np.sum(np.abs(run.feedforward[commanded, m])) / max(np.sum(np.abs(u)), 1e-12))
        out[name] = {"peak_voltage_V": float(np.max(np.abs(u))), "rms_voltage_V": float(np.sqrt(np.mean(u**2))),
                     "peak_current_A": float(np.max(np.abs(i))), "rms_current_A": float(np.sqrt(np.mean(i**2))),
                     "feedforward_share": share}
    return out


def slack_events(run: Run) -> dict:
    """Per structure: how often it went slack (taut to slack transitions) and the time it spent slack."""
    out = {}
    for s, name in enumerate(run.tendon_names):
        slack = run.slack[:, s]
        out[name] = {"events": int(np.count_nonzero(slack[1:] & ~slack[:-1])),
                     "slack_fraction": float(slack.mean())}
    return out
