"""What decides the hop on the hardware robot: diagnostics of docs/notes/hardware-hop.md.

    scripts/run.sh python scripts/hardware_hop.py [swaps | filters | reindex]

The default robot (hardware), its open loop (10 cycles at 2 Hz, exact sensors), the paper route's
plan with the identified model (biobiped learn --identify's identification) and variants of it,
each run once on the robot. The variants take parts of the open loop's own measured motor angles
(``OL``): DIAGNOSTICS, not routes — a plan judged against the open loop may not take its motor
angles (the brief's rule), so none of this is a result of the method, only a measurement of where
its plan has to be right. ``filters`` uses the robot's own friction values (an oracle) and low-passes
theta_d at several cutoffs: a sensitivity, not a setting (choosing one by sigma_q would tune it).
"""

from __future__ import annotations

import argparse
import dataclasses

import numpy as np

from biobiped_bringup import metrics
from biobiped_bringup.closed_loop import run_closed_loop
from biobiped_bringup.configs import controller_config, planning_config
from biobiped_bringup.learning import identified_model
from biobiped_bringup.pipeline import InProcess, make_plan
from biobiped_control.controller import Controller
from biobiped_model.config import load_plant_config
from biobiped_model.motor import MotorModel
from biobiped_planning.filtering import derivative, lowpass
from biobiped_planning.steps import motor_feedforward
from biobiped_sim.plant import Plant
from biobiped_sim.sensors import Sensors

FREQUENCY, CYCLES, PERIOD = 2.0, 10, 1e-3


class Bench:
    """The hardware robot's open loop and a runner for plans on it."""

    def __init__(self, model_kind: str = "identified"):
        self.robot = load_plant_config(None)
        self.planning = planning_config(None, [], FREQUENCY, CYCLES)
        pd = controller_config(None, "pd", [])
        if model_kind == "identified":
            self.model = identified_model(self.robot, self.robot, self.planning, pd, FREQUENCY, None)[0]
        else:            # the robot's own friction and play in the planner's model: an oracle
            u = self.robot.unmodelled
            self.model = self.robot.replace(**{
                "identified.cable_wrap_friction": float(u.cable_guide_friction * np.radians(u.cable_wrap_deg)),
                "identified.gearbox_backlash_deg": u.gearbox_backlash_deg,
                "identified.gearbox_friction": u.gearbox_friction, "identified.hip_friction": u.hip_friction,
                "identified.gearbox_load_friction": 1.0 - u.gearbox_efficiency, "identified.hip_damping": u.hip_damping})
        self.runner = InProcess(self.robot, self.model, self.planning, FREQUENCY, CYCLES)
        self.runner.run("open_loop", None)
        self.ol = self.runner.samples("open_loop")
        self.plan = make_plan(self.runner.truth("open_loop"), self.model, self.planning, "paper")
        self.n = self.plan.time.size
        self.e_open = metrics.run_metrics(self.ol, FREQUENCY, CYCLES)["electrical_energy_J"]

    def report(self, name: str, run) -> None:
        t = metrics.table2(self.ol, run, FREQUENCY)["sigma_q_deg"]
        f = metrics.run_metrics(run, FREQUENCY, CYCLES)
        print(f"{name:46s} duty {f['duty_factor']:.3f}  hop {f['hop_height_m']:.3f} m  sigma_q "
              f"{t['hip']:.2f} / {t['knee']:.2f} / {t['ankle']:.2f}  energy {f['electrical_energy_J'] / self.e_open:.3f}x",
              flush=True)

    def run(self, name: str, plan) -> None:
        self.runner.run(name, plan)
        self.report(name, self.runner.samples(name))

    def with_theta(self, position, velocity=None, feedforward: bool = False):
        """The plan with other motor angles (velocity: their derivative unless given); ``feedforward``:
        its tau_m,d and u_ff recomputed for them (steps.motor_feedforward)."""
        velocity = derivative(position, PERIOD) if velocity is None else velocity
        if not feedforward:
            return dataclasses.replace(self.plan, position=position, velocity=velocity)
        motor = MotorModel(self.model.motor)
        td, tdd, torque, u = motor_feedforward(position, self.plan.joint_position, PERIOD, self.model)
        u = motor.saturate(u)
        return dataclasses.replace(self.plan, position=position, velocity=td, acceleration=tdd, torque=torque,
                                   feedforward_voltage=u, feedforward_current=motor.current(u, td))


def swaps() -> None:
    b = Bench()
    ol_theta = b.ol.theta[:b.n]
    ol_speed = derivative(ol_theta, PERIOD)
    e = np.degrees(b.plan.position - ol_theta)
    print("plan theta_d - OL theta, RMS [deg]:", np.sqrt((e**2).mean(0))[:3].round(3),
          " velocity [rad/s]:", np.sqrt(((b.plan.velocity - ol_speed) ** 2).mean(0))[:3].round(3))
    b.run("paper route, identified (as planned)", b.plan)
    b.run("DIAG theta_d = OL theta (all motors)", b.with_theta(ol_theta.copy()))
    hip = [0, 3]
    pos = b.plan.position.copy()
    pos[:, hip] = ol_theta[:, hip]
    b.run("DIAG OL theta at the hips only", b.with_theta(pos))
    vel = b.plan.velocity.copy()
    vel[:, hip] = ol_speed[:, hip]
    b.run("DIAG the hips' velocity reference from OL only", b.with_theta(b.plan.position.copy(), vel))
    pos = b.plan.position.copy()
    pos[:, hip] = ol_theta[:, hip]
    b.run("DIAG the hips' position from OL, velocity planned", b.with_theta(pos, b.plan.velocity.copy()))


def filters() -> None:
    b = Bench("oracle")
    b.run("oracle model (the robot's friction and play)", b.plan)
    for cutoff in (40.0, 20.0, 12.0, 8.0):
        b.run(f"SENSITIVITY theta_d low-passed at {cutoff:g} Hz", b.with_theta(
            lowpass(b.plan.position, cutoff, PERIOD, 2), feedforward=True))


class Reindexing:
    """A controller that, at each touchdown its left foot switch shows, moves its plan's clock to the
    nearest touchdown of the plan's reference (the open loop's contact times)."""

    def __init__(self, inner, touchdowns):
        self.inner, self.touchdowns, self.offset = inner, touchdowns, 0
        self.contact = self.previous = True
        self.shifts = []

    def command(self, ns, *state):
        if self.contact and not self.previous:
            at = (ns + self.offset) * 1e-9
            k = int(np.argmin(np.abs(self.touchdowns - at)))
            if abs(self.touchdowns[k] - at) < 0.1:
                shift = int(round((self.touchdowns[k] - at) * 1e3)) * 1_000_000
                self.offset += shift
                self.shifts.append(shift // 1_000_000)
        self.previous = self.contact
        return self.inner.command(ns + self.offset, *state)


def reindex() -> None:
    b = Bench()
    touch = b.ol.time[np.flatnonzero(np.diff(b.ol.in_contact[:, 0].astype(int)) == 1) + 1]
    b.run("paper route, identified", b.plan)
    plant = Plant(b.robot)
    plant.reset("q_flex")
    layout = plant.readout_layout()
    controller = Reindexing(Controller(controller_config(None, "feedforward_pd", []), b.model, b.plan), touch)

    def on_state(ns, truth, measured):
        controller.contact = bool(measured[layout["foot_in_contact"]][0])

    run = run_closed_loop(plant, controller, b.runner.periods, sensors=Sensors(b.robot, b.model, layout),
                          on_state=on_state)
    b.report("re-indexed at each touchdown", run)
    print("  the plan's clock moved at each touchdown by [ms]:", controller.shifts)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("what", nargs="?", default="swaps", choices=("swaps", "filters", "reindex"))
    {"swaps": swaps, "filters": filters, "reindex": reindex}[parser.parse_args().what]()


if __name__ == "__main__":
    main()
