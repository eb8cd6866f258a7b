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
consistent with them by construction. From standing, that member takes the model three to five
cycles to settle, ringing between a high and a low hop; so the first cycle gets a member of its
own, per joint a scale, a shift and a phase lag, with the excitation's phase (a launch,
:func:`design_launch`), searched until every cycle after the first is on the hop. The designed
motion is the model's run of it from standing, as the robot starts: Step 1 is that simulation run
of the planner's model — its q and tau_e,J, the paper's "tau_e,J and q obtained from the above
simulation run" — and Step 2 plans the motors from it (the rigid model's inverse on the same joint
angles follows the trunk within millimetres but rings at every touchdown, where a spline through
1 kHz samples cannot carry the impact's accelerations). Nothing of the robot goes into it but what
the model identified of it (:func:`design_model`). The robot, which is not the model, then refines
the start from trials (:mod:`biobiped_design.execute`: the phase and factors on the first two
cycles' amplitudes, ``start``).

Bounds, in the refusal (:func:`reach`): the centre of mass of a hop at f, never pulled down faster
than g, travels at most g / (8 f^2) in a period (from its highest point it falls at most g t^2 / 2
in the half period either side); the trunk moves more than the centre of mass only by the legs'
swing (:func:`legs_swing`). A stance on springs (:func:`spring_hop`: the robot's mass on one
lossless linear spring) comes near that bound only when it is very stiff: what the asked height
needs, beside what the ground's contact law alone gives under the toes.
"""

from __future__ import annotations

import contextlib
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


def _words(value) -> str:
    """A family member's scale, shift or lag in words: one figure, or one per joint."""
    value = np.asarray(value, float)
    return f"{float(value):+.3f}" if value.ndim == 0 else "(" + ", ".join(f"{v:+.3f}" for v in value) + ")"


@dataclasses.dataclass(frozen=True)
class Launch:
    """The first cycle's own member of the family, per joint (hip, knee, ankle; both legs alike):
    what takes the model from standing onto its hop (:func:`design_launch`)."""

    scale: tuple[float, float, float]
    shift: tuple[float, float, float]
    lag: tuple[float, float, float]     # [rad] each motor's phase behind the hop's

    def text(self) -> str:
        return (f"launch scale {_words(self.scale)}, shift {_words(self.shift)}, lag "
                f"{_words(np.degrees(self.lag))} deg")


@dataclasses.dataclass(frozen=True)
class ModelHop:
    """The planner's model driven by one member of the excitation family (module doc)."""

    scale: float | np.ndarray
    shift: float | np.ndarray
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
    start: tuple[float, ...] = ()   # the first cycles' amplitudes times these (a start-up learnt on the robot)
    launch: Launch | None = None    # the first cycle's own member
    lag: float | np.ndarray = 0.0   # [rad] each motor's phase behind ``phase``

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
        return (f"scale {_words(self.scale)}, shift {_words(self.shift)}: hop {self.height_m:.3f} m, duty "
                f"{self.duty:.3f} (the last {JUDGED} cycles within {self.spread[0]:.3f} m, {self.spread[1]:.3f}; every "
                f"cycle after the first within {self.transient[0]:.3f} m, {self.transient[1]:.3f} of them)"
                + (f"; {self.launch.text()}" if self.launch is not None else ""))


def spring_hop(stiffness: float, mass: float, frequency: float, g: float) -> tuple[float, float] | None:
    """The period-one hop of a mass on one massless linear spring of ``stiffness`` [N/m] (the legs
    and the ground in series, no losses; it touches down and lifts off at the spring's rest length)
    at ``frequency``: (how far its centre of mass travels per period [m], its duty factor), or None
    when the spring is too soft to hop at that frequency (its stance alone lasts longer than a
    period). Closed form: a stance from touchdown at speed v compresses the spring by
    d(t) = g / w^2 (1 - cos w t) + v / w sin w t (w^2 = k / m), so it lasts
    (pi + 2 atan(g / (w v))) / w and reaches g / w^2 + sqrt((g / w^2)^2 + (v / w)^2); the flight
    of t_f = T - stance lands at v = g t_f / 2 and falls g t_f^2 / 8 from its top."""
    from scipy.optimize import brentq  # noqa: PLC0415

    w, period = np.sqrt(stiffness / mass), 1.0 / frequency

    def stance(v: float) -> float:
        return (np.pi + 2 * np.arctan2(g, w * v)) / w

    def excess(flight: float) -> float:
        return period - flight - stance(g * flight / 2)

    if excess(0.0) <= 0.0:                      # the stance alone outlasts a period (it shortens as t_f grows)
        return None
    flight = brentq(excess, 0.0, period, xtol=1e-12)
    a, b = g / w**2, g * flight / 2 / w
    return float(g * flight**2 / 8 + a + np.hypot(a, b)), float((period - flight) / period)


def spring_for(mass: float, frequency: float, g: float, travel: float | None = None,
               duty: float | None = None) -> float:
    """The stiffness [N/m] of :func:`spring_hop` whose hop travels ``travel`` [m] or has duty factor
    ``duty`` at ``frequency``; inf when no spring does (``travel`` at or beyond g / (8 f^2))."""
    from scipy.optimize import brentq  # noqa: PLC0415

    low = mass * (2 * np.pi * frequency) ** 2 * 1.000001     # below it the stance outlasts the period
    if travel is not None:
        if travel >= g / (8 * frequency**2):
            return float("inf")

        def miss(k):
            return spring_hop(k, mass, frequency, g)[0] - travel
    else:
        def miss(k):
            return duty - spring_hop(k, mass, frequency, g)[1]
    high = low
    while miss(high) < 0.0:
        high *= 2.0
        if high > 1e12:
            return float("inf")
    return float(brentq(miss, low, high, rtol=1e-10)) if high > low else low


def legs_swing(plant) -> float:
    """How much further the hip sits above the centre of mass with the legs in q_ex than in q_flex
    [m]: what the trunk's travel gains on the centre of mass's from the legs' swing (MuJoCo's centre
    of mass of the trunk's subtree, the whole robot, as a reset leaves it)."""
    offsets = []
    for pose in ("q_flex", "q_ex"):
        plant.reset(pose)
        offsets.append(plant.base_height() - float(plant.data.subtree_com[plant.index.trunk_body][2]))
    return offsets[1] - offsets[0]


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


def model_hop(model: PlantConfig, frequency: float, scale, shift, phase: float, cycles: int = DESIGN_CYCLES,
              start: tuple[float, ...] = (), lag=0.0, launch: Launch | None = None) -> ModelHop:
    """The planner's model (:func:`design_model`) from standing in q_flex, its motors on the
    excitation with ``scale`` and ``shift`` by the drives' PD, for ``cycles`` periods; the first
    cycle on ``launch`` instead when given; the first cycles' amplitudes times ``start`` (a
    start-up, :data:`ModelHop.start`). ``scale``, ``shift`` and ``lag`` (each motor's phase behind
    ``phase`` [rad]) may be given per joint (hip, knee, ankle; both legs alike): a wider family
    than the hop's own search."""
    from biobiped_planning.excitation import pattern  # noqa: PLC0415
    from biobiped_sim.plant import Plant  # noqa: PLC0415

    plant = Plant(design_model(model))
    amplitude, offset = pattern(plant)

    def per_motor(value) -> np.ndarray:
        return np.tile(np.broadcast_to(np.asarray(value, float), 3), 2)

    def member(c: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Cycle c's amplitude, offset and lag per motor."""
        spec = (launch.scale, launch.shift, launch.lag) if launch is not None and c == 0 else (scale, shift, lag)
        times = start[c] if c < len(start) else 1.0
        return times * per_motor(spec[0]) * amplitude, offset + per_motor(spec[1]) * amplitude, per_motor(spec[2])

    kp, kd = plant.gains()
    names = plant.index.motor_names
    plant.reset("q_flex")
    dt = plant.control_period
    per = int(round(1.0 / frequency / dt))
    if abs(per * dt * frequency - 1.0) > 1e-9:
        raise HopDesignError(f"designed hop: 1 / {frequency:g} Hz is not a whole number of control periods")
    n = per * cycles
    w = 2 * np.pi * frequency
    members = [member(c) for c in range(max(len(start), 1 if launch is not None else 0) + 1)]
    q, torque = np.empty((n + 1, 6)), np.empty((n + 1, 6))
    height, velocity, points = np.empty(n + 1), np.empty(n + 1), np.empty((n + 1, 4), np.int64)
    for k in range(n + 1):
        q[k], torque[k] = plant.joint_positions(), plant.elastic_joint_torques()
        height[k], velocity[k] = plant.base_height(), plant.base_velocity()
        state = plant.contact
        points[k] = np.where(state.in_contact, np.where(state.sticking, 2, 1), 0)
        if k == n:
            break
        a, b, late = members[min(k // per, len(members) - 1)]
        angle = w * k * dt + phase - late
        plant.set_command(MotorCommand.impedance(names, b + a * np.sin(angle), a * w * np.cos(angle), kp, kd, 0.0))
        plant.advance(1)
    contact = points[:, :2].any(axis=1)                         # the left foot (heel, toe)
    after = range(1, cycles)
    heights = np.array([np.ptp(height[c * per:(c + 1) * per]) for c in after])
    duties = np.array([contact[c * per:(c + 1) * per].mean() for c in after])
    return ModelHop(scale, shift, frequency, phase, np.arange(n + 1) * dt, q, torque, points, height, velocity,
                    contact, heights, duties, tuple(float(a) for a in start), launch, lag)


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
        f"closest: {closest}. {reach(model, height, frequency, best)} A lower height, another duty factor or a lower "
        "frequency")


def reach(model: PlantConfig, height: float, frequency: float, closest: ModelHop | None = None) -> str:
    """What bounds a hop of ``height`` [m] at ``frequency`` on the model, in words: g / (8 f^2) and
    the legs' swing (:func:`legs_swing`), and on springs (:func:`spring_hop`) the stiffness it
    needs beside the ground's own (the contact law's k_c on the two toes the robot hops on) and,
    given the closest hop found, the stiffness its stance acts as."""
    from biobiped_sim.plant import Plant  # noqa: PLC0415

    g = model.simulation.gravity
    plant = Plant(design_model(model))
    mass, swing = plant.total_mass(), legs_swing(plant)
    needed = spring_for(mass, frequency, g, travel=height - swing)
    text = (f"A hop at {frequency:g} Hz moves the centre of mass at most g / (8 f^2) = {g / (8 * frequency**2):.3f} m "
            f"per period, the trunk more only by the legs' swing ({1e3 * swing:.0f} mm). On springs (the "
            f"{mass:.1f} kg robot on one lossless linear spring, hop_design.spring_hop) {height - swing:.3f} m of the "
            "centre of mass needs " + ("more than any spring gives" if np.isinf(needed) else f"{needed / 1e3:.0f} kN/m")
            + f"; the ground alone under the two toes is {2 * model.contact.stiffness / 1e3:.0f} kN/m (k_c per point), "
            f"in series with the legs: on rigid legs the trunk would travel "
            f"{spring_hop(2 * model.contact.stiffness, mass, frequency, g)[0] + swing:.3f} m")
    if closest is not None:
        stiffness = spring_for(mass, frequency, g, duty=closest.duty)
        travel = spring_hop(stiffness, mass, frequency, g)[0]
        text += (f"; the closest's stance (duty {closest.duty:.3f}) acts as {stiffness / 1e3:.1f} kN/m, which moves "
                 f"the centre of mass {travel:.3f} m")
    return text + "."


def budgeted_search(evaluate, x0, steps, evaluations: int, enough: float) -> None:
    """Nelder-Mead on ``evaluate(x)`` (a miss; the caller keeps what it needs of each call) from
    ``x0``, its first simplex ``x0`` and ``x0`` plus each of ``steps`` in turn, over at most
    ``evaluations`` calls; stops at the first miss <= ``enough``. For searches whose every call is
    a run (of the model, or of the robot)."""
    from scipy.optimize import minimize  # noqa: PLC0415

    class Enough(Exception):
        pass

    calls = [0]

    def cost(x) -> float:
        if calls[0] >= evaluations:
            raise Enough
        calls[0] += 1
        miss = evaluate(x)
        if miss <= enough:
            raise Enough
        return miss

    x0 = np.asarray(x0, float)
    with contextlib.suppress(Enough):
        minimize(cost, x0, method="Nelder-Mead",
                 options={"maxfev": evaluations, "initial_simplex": [x0] + [x0 + d for d in np.diag(steps)]})


#: What a launch aims at (:func:`design_launch`): every cycle after the first within this of the
#: asked height [m] and duty factor — half what the robot is held to (biobiped_design.execute.HOP_TOLERANCE).
LAUNCH_TOLERANCE = (0.01, 0.01)
LAUNCH_EVALUATIONS = 150


def launch_miss(hop: ModelHop, height: float, duty: float) -> float:
    """How far a model hop's every cycle after the first is from the asked, in :data:`LAUNCH_TOLERANCE`."""
    return float(max(np.abs(hop.heights - height).max() / LAUNCH_TOLERANCE[0],
                     np.abs(hop.duties - duty).max() / LAUNCH_TOLERANCE[1]))


def design_launch(model: PlantConfig, hop: ModelHop, height: float, duty: float, progress=lambda text: None,
                  evaluations: int = LAUNCH_EVALUATIONS) -> ModelHop:
    """A launch for a designed hop (``hop``, found by :func:`design_hop`): the first cycle's own
    member of the family — per joint a scale, a shift and a phase lag — and the excitation's phase,
    searched by Nelder-Mead over at most ``evaluations`` model runs from standing until every cycle
    after the first is within :data:`LAUNCH_TOLERANCE` of the asked (:func:`launch_miss`; stops at
    half of it). From standing, the hop's own member takes the model three to five cycles to settle
    on its orbit, ringing between a high and a low hop; the launch is the push that lands on it.
    Returns the best run (``hop`` itself, without a launch, when none is better)."""
    best = [launch_miss(hop, height, duty), hop]
    runs = [0]

    def evaluate(x) -> float:
        runs[0] += 1
        launch = Launch(tuple(x[1:4]), tuple(x[4:7]), (0.0, float(x[7]), float(x[8])))
        try:
            candidate = model_hop(model, hop.frequency, hop.scale, hop.shift, float(x[0]), launch=launch)
        except PlanningError:
            raise
        except (ValueError, RuntimeError):          # a launch the model does not survive
            return 1e6
        miss = launch_miss(candidate, height, duty)
        if miss < best[0]:
            best[:] = [miss, candidate]
            progress(f"launch {runs[0]}: {miss:.2f} of the launch's tolerance: {candidate.text()}")
        return miss

    x0 = np.r_[hop.phase, np.broadcast_to(hop.scale, 3), np.broadcast_to(hop.shift, 3), 0.0, 0.0]
    budgeted_search(evaluate, x0, np.r_[np.radians(40.0), np.full(6, 0.3), 0.4, 0.4], evaluations, 0.5)
    return best[1]


def hop_reference(hop: ModelHop, source: str) -> JointReference:
    """The designed reference of a model hop: its run from standing, q and tau_e,J (Step 1, module
    doc), with the contact points' state (``extra['contact']``, as Step 1 gives it) and the hip's
    height (``extra['height']``), ``extra['design']`` the model hop."""
    return JointReference(hop.time.copy(), hop.q.copy(), hop.torque.copy(), source, period=round(1 / hop.frequency, 9),
                          extra={"contact": hop.points, "height": hop.height, "design": hop})


HOP_KEYS = ("height_m", "frequency_hz", "duty", "cycles")


def hop_motion(plant_config: PlantConfig, phase: float, height_m: float, frequency_hz: float, duty: float,
               cycles: int = 10, where: str = "designed hop", progress=lambda text: None) -> JointReference:
    """The designed hop (:func:`design_hop`) with its launch (:func:`design_launch`) as a reference
    of ``cycles`` periods from standing (:func:`hop_reference`)."""
    hop = design_hop(plant_config, float(height_m), float(frequency_hz), float(duty), phase, progress)
    progress(f"designing its launch from standing (at most {LAUNCH_EVALUATIONS} model runs)")
    hop = design_launch(plant_config, hop, float(height_m), float(duty), progress)
    hop = model_hop(plant_config, hop.frequency, hop.scale, hop.shift, hop.phase, int(cycles), launch=hop.launch)
    reference = hop_reference(hop, f"{where} ({hop.height_m:.3f} m, duty {hop.duty:.3f} at {float(frequency_hz):g} Hz "
                                   "on the planner's model: its q and tau_e,J)")
    reference.extra["asked"] = (float(height_m), float(duty))
    return reference
