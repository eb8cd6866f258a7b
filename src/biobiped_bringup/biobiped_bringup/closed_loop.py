"""The closed loop plant <-> controller in one process, written once.

:func:`run_closed_loop` is what the study's in-process path (which also writes the bags),
``scripts/calibrate.py``, ``scripts/energy_budget.py`` and the tests run. Each control period k:
the plant's read-out of its state (what the sim publishes, stamped t_k), the controller's command
for that state, the plant advanced one period under it. It returns the run's samples as a
:class:`biobiped_data.runs.Run`, equal to what :func:`biobiped_data.runs.load_run` reads from
the bag of the same run (tests/test_closed_loop.py checks it to the bit), so the metrics are the
same code on either.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from biobiped_control.controller import Controller
from biobiped_data.runs import Run
from biobiped_model.motor import IMPEDANCE, MotorCommand
from biobiped_sim.plant import Plant
from biobiped_sim.sensors import Sensors


def run_closed_loop(plant: Plant, controller: Controller, periods: int, *, sensors: Sensors | None = None,
                    on_state: Callable[[int, np.ndarray, np.ndarray], None] | None = None,
                    on_command: Callable[[int, MotorCommand, str], None] | None = None,
                    progress: Callable[[int], None] | None = None) -> Run:
    """Closes the loop for ``periods`` control periods from the plant's current state.

    Args:
        plant: The simulated robot, reset where the run starts (its time is the run's t = 0).
        controller: Computes the command for each state, from what the sensors deliver.
        periods: Control periods to run; the run has ``periods + 1`` samples (the last state too).
        sensors: The robot's sensors and driver (:class:`biobiped_sim.sensors.Sensors`, reset here);
            None: the controller sees the exact read-out.
        on_state: Called with the stamp [ns] of each state, its exact read-out and the measured one,
            before its command (e.g. to record it).
        on_command: Called with the stamp, the command computed for it, and the controller's fault
            ("" when none; the command is then the safe one).
        progress: Called with k after each period.

    Returns:
        The samples of every period, as a bag of the run would give them: the exact state, and in
        ``measured_q`` / ``measured_effort`` / ``measured_theta`` / ``measured_theta_dot``
        what the sensors delivered.
    """
    layout = plant.readout_layout()
    period_ns = int(round(plant.control_period * 1e9))
    rows = np.zeros((periods + 1, layout["base_velocity"].stop))
    measured = rows if sensors is None else np.zeros_like(rows)
    if sensors is not None:
        sensors.reset()
    feedforward = np.zeros((periods + 1, len(plant.index.motor_names)))
    q, q_dot = layout["joint_position"], layout["joint_velocity"]
    theta, theta_dot = layout["motor_position"], layout["motor_velocity"]
    for k in range(periods + 1):
        ns = k * period_ns
        plant.readout(rows[k])
        r = rows[k] if sensors is None else sensors.measure(rows[k], measured[k])
        if on_state is not None:
            on_state(ns, rows[k], r)
        if k == periods:
            break
        command, fault = controller.command(ns, r[q].copy(), r[q_dot].copy(), r[theta].copy(), r[theta_dot].copy())
        if on_command is not None:
            on_command(ns, command, fault)
        feedforward[k] = np.where(np.asarray(command.mode) == IMPEDANCE, command.feedforward_voltage, 0.0)
        plant.set_command(command)
        plant.advance()
        if progress is not None:
            progress(k)
    return run_from_readouts(plant, rows, feedforward, period_ns, measured)


def run_from_readouts(plant: Plant, rows: np.ndarray, feedforward: np.ndarray, period_ns: int,
                      measured: np.ndarray | None = None) -> Run:
    """A :class:`Run` from per-period plant read-outs (``rows``, :meth:`Plant.readout_layout`) and
    what the sensors delivered (``measured``, the same layout; None: the exact read-out)."""
    L = plant.readout_layout()
    n = rows.shape[0]
    measured = rows if measured is None else measured

    def take(name, source=rows):
        return source[:, L[name]].copy()

    force = take("foot_force").reshape(n, 2, 3)
    return Run(stamps=np.arange(n, dtype=np.int64) * period_ns, q=take("joint_position"),
               q_dot=take("joint_velocity"), effort=take("joint_effort"), theta=take("motor_position"),
               theta_dot=take("motor_velocity"), voltage=take("motor_voltage"), current=take("motor_current"),
               energy=take("motor_energy"), in_contact=take("foot_in_contact") != 0.0, grf=force[:, :, 2].copy(),
               height=rows[:, L["base_height"].start].copy(), tendon_names=tuple(plant.index.structure_names),
               tendon_force=take("tendon_force"), slack=take("tendon_slack") != 0.0, feedforward=feedforward,
               measured_q=take("joint_position", measured), measured_effort=take("joint_effort", measured),
               measured_theta=take("motor_position", measured), measured_theta_dot=take("motor_velocity", measured),
               measured_current=take("motor_current", measured),
               source="ground_truth")
