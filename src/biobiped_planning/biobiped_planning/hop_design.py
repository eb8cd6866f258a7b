"""A hop designed from its height, frequency and duty factor, on the planner's model.

A hop is not a kinematic choice on this robot: its series elastic legs store the landing's energy,
and a joint motion written down from a height profile (feet held, a ballistic flight, a smooth
landing) asks the motors to wind the knee's cable within the stance — far beyond the drive (see
docs/planning.md, "Designed motions"). So the hop is found where the robot's own dynamics put it: the
planner's model (:func:`design_model`: the model the planner knows, without the robot's unmodelled
physics, with its drive's current limit) is driven by the paper's excitation family, per motor

    theta(t) = B + shift A + scale A sin(w t + phi),   A, B from the standing poses in q_flex and q_ex

(:mod:`biobiped_planning.excitation`; w = 2 pi f, phi = ``planning.excitation.phase_deg``), tracked
by the drives' PD from standing, and (scale, shift) are searched (Nelder-Mead, :func:`design_hop`)
until the model settles on a period-one hop of the asked height and duty factor — every contact,
the feet's sliding and the ballistic flights are the model's own physics, so the motion is
consistent with them by construction. The designed motion is the model's run of it from
standing, as the robot starts: Step 1 is that simulation run of the
planner's model — its q and tau_e,J, the paper's "tau_e,J and q obtained from the above simulation
run" — and Step 2 plans the motors from it (the rigid model's inverse on the same joint angles
follows the trunk within millimetres but rings at every touchdown, where a spline through 1 kHz
samples cannot carry the impact's accelerations). Nothing of the robot goes into it but what the
model identified of it (:func:`design_model`). How it starts from standing — the excitation's phase
and the first two cycles' amplitudes (``start``) — is learnt on the robot from trials
(:mod:`biobiped_design.execute`): from standing, the model and the robot each take several cycles
to settle, and not alike.

A bound no design can pass: the centre of mass of a hop at f, never pulled down faster than g,
travels at most g / (8 f^2) in a period (from its highest point it falls at most g t^2 / 2 in the
half period either side); the trunk moves more than the centre of mass only by the legs' swing.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from biobiped_model.config import PlantConfig
from biobiped_model.motor import MotorCommand
from biobiped_planning.errors import PlanningError
from biobiped_planning.reference import JointReference

#: Cycles the model runs per candidate, and the last ones it is judged on (the rest settle it).
DESIGN_CYCLES = 14
JUDGED = 4
#: What the search aims at: the hop's height within DESIGN_TOLERANCE[0] m of the asked and its duty
#: factor within DESIGN_TOLERANCE[1], every judged cycle alike within DESIGN_SPREAD (m, -).
DESIGN_TOLERANCE = (0.005, 0.005)
DESIGN_SPREAD = (0.003, 0.006)
STARTS = ((1.0, 0.0), (0.8, 0.0), (1.0, 0.3), (1.0, -0.3), (1.3, 0.0))


class HopDesignError(PlanningError, ValueError):
    """The hop asked for cannot be designed on the model; the message says the closest and why."""


@dataclasses.dataclass(frozen=True)
class ModelHop:
    """The planner's model driven by one member of the excitation family (module doc)."""

    scale: float
    shift: float
    frequency: float
    phase: float              # [rad]
    time: np.ndarray          # (N,) [s]
    q: np.ndarray             # (N, 6) joint angles
    torque: np.ndarray        # (N, 6) tau_e,J: what the elastic structures apply to the joints [N m]
    points: np.ndarray        # (N, 4) per contact point 0 off the ground, 1 slipping, 2 sticking
    height: np.ndarray        # (N,) hip height [m]
    velocity: np.ndarray      # (N,) the trunk's vertical speed [m/s]
    contact: np.ndarray       # (N,) the left foot on the ground
    heights: np.ndarray       # per cycle after the first: highest minus lowest hip height [m]
    duties: np.ndarray        # per cycle after the first: the left foot's share of the cycle on the ground
    start: tuple[float, ...] = ()   # the first cycles' amplitude scales (a start-up), then ``scale``

    @property
    def height_m(self) -> float:
        return float(self.heights[-JUDGED:].mean())

    @property
    def duty(self) -> float:
        return float(self.duties[-JUDGED:].mean())

    @property
    def spread(self) -> tuple[float, float]:
        return float(np.ptp(self.heights[-JUDGED:])), float(np.ptp(self.duties[-JUDGED:]))

    @property
    def transient(self) -> tuple[float, float]:
        """The largest departure of a cycle after the first from the settled hop (m, -)."""
        return (float(np.abs(self.heights - self.height_m).max()), float(np.abs(self.duties - self.duty).max()))

    def text(self) -> str:
        return (f"scale {self.scale:.3f}, shift {self.shift:+.3f}: hop {self.height_m:.3f} m, duty {self.duty:.3f} "
                f"(the last {JUDGED} cycles within {self.spread[0]:.3f} m, {self.spread[1]:.3f}; every cycle after "
                f"the first within {self.transient[0]:.3f} m, {self.transient[1]:.3f} of them)")


#: The guide's wrap the design plant puts an identified mu phi on (only the product acts: the capstan law).
DESIGN_WRAP_DEG = 90.0


def design_model(model: PlantConfig) -> PlantConfig:
    """The plant the hop is designed on: the planner's model without the robot's unmodelled physics
    (``ideal()``), with its drive's current limit (the amplifier is a known part, as in the
    feasibility report: a hop that needs more current than the drive gives is not designed) and
    with what the model identified of the robot (section ``identified``: the guides' friction
    mu phi and the gearheads' play, from ``biobiped identify``), which damps its hops as the
    robot's losses do."""
    plant = model.ideal().unidentified().replace(**{"drive.limit_current": model.drive.limit_current})
    known = model.identified
    if known.cable_wrap_friction > 0.0 or known.gearbox_backlash_deg > 0.0:
        plant = plant.replace(**{
            "unmodelled.cable_wrap_deg": DESIGN_WRAP_DEG,
            "unmodelled.cable_guide_friction": known.cable_wrap_friction / np.radians(DESIGN_WRAP_DEG),
            "unmodelled.cable_slide_velocity": known.cable_slide_velocity,
            "unmodelled.gearbox_backlash_deg": known.gearbox_backlash_deg})
    return plant


def model_hop(model: PlantConfig, frequency: float, scale: float, shift: float, phase: float,
              cycles: int = DESIGN_CYCLES, start: tuple[float, ...] = ()) -> ModelHop:
    """The planner's model (:func:`design_model`) from standing in q_flex, its motors on the
    excitation with ``scale`` and ``shift`` by the drives' PD, for ``cycles`` periods; the first
    cycles' amplitudes scaled by ``start`` instead (a start-up, :data:`ModelHop.start`)."""
    from biobiped_planning.excitation import pattern  # noqa: PLC0415
    from biobiped_sim.plant import Plant  # noqa: PLC0415

    plant = Plant(design_model(model))
    amplitude, offset = pattern(plant)
    offset = offset + shift * amplitude
    kp, kd = plant.gains()
    names = plant.index.motor_names
    plant.reset("q_flex")
    dt = plant.control_period
    per = int(round(1.0 / frequency / dt))
    if abs(per * dt * frequency - 1.0) > 1e-9:
        raise HopDesignError(f"designed hop: 1 / {frequency:g} Hz is not a whole number of control periods")
    n = per * cycles
    w = 2 * np.pi * frequency
    q, torque = np.empty((n + 1, 6)), np.empty((n + 1, 6))
    height, velocity, points = np.empty(n + 1), np.empty(n + 1), np.empty((n + 1, 4), np.int64)
    for k in range(n + 1):
        q[k], torque[k] = plant.joint_positions(), plant.elastic_joint_torques()
        height[k], velocity[k] = plant.base_height(), plant.base_velocity()
        state = plant.contact
        points[k] = np.where(state.in_contact, np.where(state.sticking, 2, 1), 0)
        if k == n:
            break
        angle = w * k * dt + phase
        a = start[k // per] if k // per < len(start) else scale
        plant.set_command(MotorCommand.impedance(names, offset + a * amplitude * np.sin(angle),
                                                 a * amplitude * w * np.cos(angle), kp, kd, 0.0))
        plant.advance(1)
    contact = points[:, :2].any(axis=1)                         # the left foot (heel, toe)
    after = range(1, cycles)
    heights = np.array([np.ptp(height[c * per:(c + 1) * per]) for c in after])
    duties = np.array([contact[c * per:(c + 1) * per].mean() for c in after])
    return ModelHop(scale, shift, frequency, phase, np.arange(n + 1) * dt, q, torque, points, height, velocity,
                    contact, heights, duties, tuple(float(a) for a in start))


def mismatch(hop: ModelHop, height: float, duty: float) -> float:
    """How far a model hop is from the asked one, in tolerances (<= 1: designed)."""
    return float(max(abs(hop.height_m - height) / DESIGN_TOLERANCE[0], abs(hop.duty - duty) / DESIGN_TOLERANCE[1],
                     hop.spread[0] / DESIGN_SPREAD[0], hop.spread[1] / DESIGN_SPREAD[1]))


def design_hop(model: PlantConfig, height: float, frequency: float, duty: float, phase: float,
               progress=lambda text: None, starts=STARTS, evaluations: int = 60) -> ModelHop:
    """The member of the excitation family on which the model hops ``height`` [m] high with duty
    factor ``duty`` at ``frequency`` [Hz], every judged cycle alike (module doc): Nelder-Mead on
    (scale, shift) from each of ``starts`` in turn, ``evaluations`` model runs each, until one is
    within :data:`DESIGN_TOLERANCE` and :data:`DESIGN_SPREAD`. Raises :class:`HopDesignError` with
    the closest hop found when none is."""
    from scipy.optimize import minimize  # noqa: PLC0415

    g = model.simulation.gravity
    bound = g / (8 * frequency ** 2)
    if not (0.0 < duty < 1.0):
        raise HopDesignError(f"designed hop: duty factor {duty} must lie between 0 and 1")
    if height <= 0.0:
        raise HopDesignError(f"designed hop: height {height} m must be positive")
    seen: dict[tuple[float, float], ModelHop] = {}

    def run(x) -> ModelHop:
        key = (round(float(x[0]), 4), round(float(x[1]), 4))
        if key not in seen:
            try:
                seen[key] = model_hop(model, frequency, key[0], key[1], phase)
            except PlanningError:
                raise
            except (ValueError, RuntimeError):          # a candidate the model does not survive (it diverged)
                seen[key] = None
        return seen[key]

    def cost(x) -> float:
        if not (0.2 <= x[0] <= 2.0 and -1.0 <= x[1] <= 1.0):
            return 1e6
        hop = run(x)
        return 1e6 if hop is None else mismatch(hop, height, duty) ** 2

    best = None
    for start in starts:
        found = minimize(cost, np.array(start), method="Nelder-Mead",
                         options={"xatol": 1e-3, "fatol": 0.05, "maxfev": evaluations, "initial_simplex": [
                             start, (start[0] + 0.1, start[1]), (start[0], start[1] + 0.1)]})
        hop = run(found.x)
        if hop is not None and (best is None or mismatch(hop, height, duty) < mismatch(best, height, duty)):
            best = hop
        progress(f"from scale {start[0]:g}, shift {start[1]:+g}: {hop.text() if hop else 'the model fell'}")
        if best is not None and mismatch(best, height, duty) <= 1.0:
            return best
    closest = best.text() if best is not None else "none survived"
    raise HopDesignError(
        f"designed hop: no hop of {height:g} m with duty factor {duty:g} at {frequency:g} Hz on the model within "
        f"+-{DESIGN_TOLERANCE[0]:g} m, +-{DESIGN_TOLERANCE[1]:g} and period one ({len(seen)} candidates); the "
        f"closest: {closest}. A hop at {frequency:g} Hz moves the centre of mass at most g / (8 f^2) = {bound:.3f} m "
        "(the trunk more only by the legs' swing); a lower height, another duty factor or a lower frequency")


def hop_reference(hop: ModelHop, source: str) -> JointReference:
    """The designed reference of a model hop: its run from standing, q and tau_e,J (Step 1, module
    doc), with the contact points' state (``extra['contact']``, as Step 1 gives it) and the hip's
    height (``extra['height']``), ``extra['design']`` the model hop."""
    return JointReference(hop.time.copy(), hop.q.copy(), hop.torque.copy(), source, period=round(1 / hop.frequency, 9),
                          extra={"contact": hop.points, "height": hop.height, "design": hop})


HOP_KEYS = ("height_m", "frequency_hz", "duty", "cycles")


def hop_motion(plant_config: PlantConfig, phase: float, height_m: float, frequency_hz: float, duty: float,
               cycles: int = 10, where: str = "designed hop", progress=lambda text: None) -> JointReference:
    """The designed hop (:func:`design_hop`) as a reference of ``cycles`` periods from standing
    (:func:`hop_reference`)."""
    hop = design_hop(plant_config, float(height_m), float(frequency_hz), float(duty), phase, progress)
    hop = model_hop(plant_config, hop.frequency, hop.scale, hop.shift, hop.phase, int(cycles))
    reference = hop_reference(hop, f"{where} ({hop.height_m:.3f} m, duty {hop.duty:.3f} at {float(frequency_hz):g} Hz "
                                   "on the planner's model: its q and tau_e,J)")
    reference.extra["asked"] = (float(height_m), float(duty))
    return reference
