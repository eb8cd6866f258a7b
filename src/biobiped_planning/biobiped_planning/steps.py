"""The paper's Steps 1 and 2 (§3).

Step 1 — rigid forward dynamics. The same MuJoCo model (bodies, masses, contact) with every
elastic structure removed; each joint is driven by a low-gain PD towards q_d(t), evaluated every
physics step. Its states and torques are q_hat(t) and tau_hat_e,J(t): what the elastic actuation
has to produce for the motion, ground contact included.

Step 2 — analytic inverse of the elastic actuation. q_hat and tau_hat are filtered (zero phase);
the motor angles follow from eqs. 5-8 (:meth:`biobiped_model.actuation.Actuation.inverse`, the code
the simulator's forces come from); theta_d is filtered again and differentiated; the transmission
torques tau_e,M (eq. 11) and eq. 4 give tau_m,d, and the motor model the feedforward voltage and
current. Spans where a u-SEA would have to push, or the voltage would exceed the supply, are
reported (clamped, or an error, by ``planning.on_violation``).

Slack cables. Where a u-SEA is asked for less tension than ``planning.slack_tension`` (in flight,
between the snaps of a swinging foot) its motor angle is not determined by the motion: every
angle that leaves the cable slack gives the same (zero) torque. Of that set the plan takes a smooth
one: per slack span, the cubic through the taut samples on either side (their angles and rates),
capped at the just-taut angle so that the cable stays slack. Taking the just-taut angle itself
would make the motor chase the leg's swing in flight (in the calibrated study the model-based
run then lost the hop); the cubic is what a motor with inertia does between two states.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from biobiped_model.actuation import Actuation
from biobiped_model.config import PlantConfig, joint_names, motor_names
from biobiped_model.motor import MotorModel
from biobiped_model.trajectory import MotorTrajectory, Violation
from biobiped_planning import prescribed
from biobiped_planning.config import PlanningConfig
from biobiped_planning.errors import PlanningError
from biobiped_planning.filtering import derivative, lowpass, lowpass_columns, noise_cutoffs
from biobiped_planning.reference import InvalidReferenceError, JointReference, resample
from biobiped_sim.plant import Plant


class OrbitNotFound(PlanningError):
    """Step 1 of a periodic reference found no periodic orbit of the rigid model's slide."""


def _uniform(reference: JointReference, period: float) -> JointReference:
    step = np.diff(reference.time)
    if np.allclose(step, period, rtol=1e-6, atol=1e-12):
        return reference
    return resample(reference, period)


def step1_pd(reference: JointReference, plant_config: PlantConfig, planning: PlanningConfig) -> JointReference:
    """Rigid forward dynamics with low-gain joint PD: q_hat(t) and tau_hat_e,J(t) at the control rate."""
    plant = Plant(plant_config.ideal(), rigid=True)     # the paper's model: no damping, no friction
    reference = _uniform(reference, plant.control_period)
    plant.reset(planning.step1.keyframe)
    plant.set_state(q=reference.position[0], q_dot=np.zeros(6))
    gains = [getattr(planning.step1, j.split("_")[1]) for j in joint_names()]
    kp = np.array([g.kp for g in gains])
    kd = np.array([g.kd for g in gains])
    q_dot_d = derivative(reference.position, plant.control_period)
    n = reference.time.size
    q_hat, tau_hat = np.zeros((n, 6)), np.zeros((n, 6))
    for k in range(n):
        plant.set_joint_pd(reference.position[k], q_dot_d[k], kp, kd)
        q_hat[k] = plant.joint_positions()
        tau_hat[k] = plant.elastic_joint_torques()
        if k < n - 1:
            plant.advance()
    return JointReference(reference.time.copy(), q_hat, tau_hat, f"step 1 of {reference.source}")


def smooth_derivatives(reference: JointReference, times: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """q, q_dot, q_ddot of a reference at ``times`` from its own smooth form (a designed
    reference's spline), or else the quintic spline through its samples (not differences of samples)."""
    if reference.smooth is not None:
        return reference.smooth(times, 0), reference.smooth(times, 1), reference.smooth(times, 2)
    from scipy.interpolate import make_interp_spline  # noqa: PLC0415

    spline = make_interp_spline(reference.time, reference.position, k=5)
    return spline(times), spline(times, 1), spline(times, 2)


ORBIT_TOLERANCE = (1e-4, 1e-3)   # m, m/s: the slide's state at a cycle's start repeats to this on the periodic
                                 # orbit (small against the hop's 0.25 m and 2 m/s, and the contact's ~6 mm
                                 # static penetration)
ORBIT_MAX_CYCLES = 300           # cycles the search may run (the starts' first cycles and Newton's) before it gives up
ORBIT_GRID = ((0.0, 0.05, 0.1, 0.15, 0.2, 0.3), (-1.0, 0.0, 1.0, 2.0))   # m above standing, m/s: the search's
                                 # flight starts (a hop's height and take-off speed ranges: 0.25 m is 2.2 m/s)
ORBIT_WARMUP = 3                 # forward cycles from standing before the search (the slide leaves the ground)
ORBIT_NEWTON = 8                 # Newton iterations per attempt (it converges in 2-4 where it converges)
ORBIT_STEP = (1e-6, 1e-5)        # m, m/s: the finite-difference steps of F's Jacobian (100x below the tolerance)


def _find_orbit(run_cycle, contact, slide: np.ndarray, source: str) -> int:
    """Puts the rigid model on its periodic orbit: finds a stable fixed point x of the cycle map F
    (x: the slide's position and velocity at the cycle's start; F: one cycle of the prescribed
    joints, ``run_cycle``, which advances ``slide`` and ``contact`` in place) and leaves ``slide``
    and ``contact`` at F(x). Returns the cycles run.

    Forward iteration alone is not enough. A hop's cycle map has unstable periodic orbits beside
    the stable one (on the ideal robot's study hop: hops of 0.102, 0.129, 0.134 and 0.178 m, with
    multipliers of magnitude 2.5-5.3, beside the stable 0.251 m orbit, multipliers 0.005 and 0.49),
    and from standing the slide wanders among them before it settles: 22-134 cycles there, changed
    by a 1e-12 rad change of the reference. So the cycle count, and whether a fixed count reached
    the orbit, depended on a machine's last bits. Instead, Newton's method on F(x) - x (F's Jacobian
    by finite differences, :data:`ORBIT_STEP`; the step halved until the residual falls; at most
    :data:`ORBIT_NEWTON` iterations) from a fixed set of starts: standing (after
    :data:`ORBIT_WARMUP` cycles), and the slide in flight
    over :data:`ORBIT_GRID`, tried in the order of how little one cycle moves them. The first fixed
    point found (residual below :data:`ORBIT_TOLERANCE`) that is stable (both multipliers inside
    the unit circle: an orbit the robot settles on) is taken. Newton's quadratic convergence ends on
    the same orbit whatever the last bits of its start (tests/test_step1_prescribed.py perturbs the
    reference by 1e-8 rad).

    Raises:
        OrbitNotFound: no stable orbit within :data:`ORBIT_MAX_CYCLES` cycles.
    """
    tol, h = np.asarray(ORBIT_TOLERANCE), np.asarray(ORBIT_STEP)
    fields = ("anchor", "sticking", "in_contact", "slip_velocity")
    cycles, unstable = 0, []

    def evaluate(x: np.ndarray, state: tuple) -> tuple[np.ndarray, tuple]:
        nonlocal cycles
        for name, value in zip(fields, state, strict=True):
            getattr(contact, name)[:] = value
        slide[:] = x
        run_cycle()
        cycles += 1
        return slide.copy(), tuple(getattr(contact, name).copy() for name in fields)

    def size(residual: np.ndarray) -> float:
        return float(np.max(np.abs(residual) / tol))

    def jacobian(x: np.ndarray, state: tuple, fx: np.ndarray) -> np.ndarray:
        out = np.empty((2, 2))
        for i in range(2):
            out[:, i] = (evaluate(x + h[i] * np.eye(2)[i], state)[0] - fx) / h[i]
        return out

    def newton(x: np.ndarray, state: tuple) -> tuple | None:
        """A stable fixed point from ``x``: (F(x*), its contact state), or None."""
        fx, f_state = evaluate(x, state)
        for _ in range(ORBIT_NEWTON):
            jac = jacobian(x, state, fx)
            if size(fx - x) < 1.0:
                radius = float(np.max(np.abs(np.linalg.eigvals(jac))))
                if radius < 1.0:
                    return fx, f_state
                unstable.append(f"{x[0]:.4f} m, {x[1]:.3f} m/s (multiplier {radius:.2f})")
                return None
            try:
                delta = np.linalg.solve(jac - np.eye(2), x - fx)
            except np.linalg.LinAlgError:
                return None
            for _ in range(4):
                f_trial, f_t_state = evaluate(x + delta, state)
                if size(f_trial - (x + delta)) < size(fx - x):
                    break
                delta = delta / 2.0
            else:
                return None
            x, fx, f_state = x + delta, f_trial, f_t_state
            if cycles > ORBIT_MAX_CYCLES:
                return None
        return None

    at_rest = slide.copy()                               # standing, at rest
    standing = at_rest, tuple(getattr(contact, name).copy() for name in fields)
    for _ in range(ORBIT_WARMUP):                        # from standing, until the slide has left the ground
        standing = evaluate(*standing)
    # the starts: that, and the slide in flight (no point in contact) over
    # a grid of heights and velocities at the cycle's start, ranked by how far one cycle moves them
    airborne = tuple(np.zeros_like(v) for v in standing[1])
    starts = [standing] + [(at_rest + (dz, v), airborne) for dz in ORBIT_GRID[0] for v in ORBIT_GRID[1]]
    moved = [size(evaluate(*start)[0] - start[0]) for start in starts]
    found = None
    for i in np.argsort(moved, kind="stable"):
        found = newton(*starts[i])
        if found is not None or cycles >= ORBIT_MAX_CYCLES:
            break
    if found is None:
        raise OrbitNotFound(
            f"{source}: the rigid model's slide found no stable periodic orbit in {cycles} cycles"
            + (f" (unstable ones at the cycle's start: {'; '.join(unstable)})" if unstable else "")
            + ": the reference's motion may not be periodic for the rigid model")
    for name, value in zip(fields, found[1], strict=True):
        getattr(contact, name)[:] = value
    slide[:] = found[0]
    return cycles


def step1_prescribed(reference: JointReference, plant_config: PlantConfig,
                     planning: PlanningConfig, kink_rule: bool = True,
                     initial_height: float | None = None) -> JointReference:
    """Step 1 with the joints on the reference exactly (hybrid dynamics on the partitioned mass
    matrix, the alternative to the PD the paper names): the joints follow q_d(t), with q_dot_d and
    q_ddot_d from the reference's smooth form at every physics step; what it does not prescribe —
    the trunk's slide and the contact forces, with the paper's contact law — follows from the
    rigid robot's dynamics (:func:`biobiped_planning.prescribed.run`, compiled). Same MuJoCo model as
    the plant, without its elastic structures and the robot's unmodelled physics.

    The slide starts at rest, standing in ``planning.step1.keyframe`` (as the robot starts) or at
    ``initial_height`` (the hip's [m]). A periodic reference (``reference.period``, with its smooth
    form) starts instead on the rigid model's stable periodic orbit (:func:`_find_orbit`: Newton's
    method on the slide's state at the cycle's start), so that every cycle of the plan is the same;
    :class:`OrbitNotFound` when there is none. ``kink_rule``: re-stick a slipping point at a rounded
    kink of its speed (the rule and its basis: :mod:`biobiped_planning.prescribed`); False: the law's
    v_stic alone.

    Returns:
        q_hat (= q_d at the control rate) and tau_hat_e,J, with ``contact`` (per sample and point:
        0 off the ground, 1 slipping, 2 sticking), ``grf`` (vertical force per point), ``height``
        (the hip's) of the rigid model and, for a periodic reference, ``orbit_cycles`` (the cycles
        the orbit's search ran) in ``extra``.
    """
    plant = Plant(plant_config.ideal(), rigid=True)
    reference = _uniform(reference, plant.control_period)
    d, idx = plant.data, plant.index
    if idx.base_dof is None:
        raise PlanningError("step1 method 'prescribed' needs the trunk on its slide (simulation.base: slide)")
    plant.reset(planning.step1.keyframe)
    height_offset = plant.base_height() - float(d.qpos[idx.base_qpos])
    z0 = float(d.qpos[idx.base_qpos]) if initial_height is None else float(initial_height) - height_offset
    dt, sub = plant.dt, plant.substeps
    n_point = idx.contact_site.size
    resolution = plant.control_period if kink_rule else 0.0
    slide = np.array([z0, 0.0])

    def joints(times: np.ndarray) -> tuple[np.ndarray, ...]:
        q, q_dot, q_ddot = (np.ascontiguousarray(a) for a in smooth_derivatives(reference, times))
        if not (np.all(np.isfinite(q)) and np.all(np.isfinite(q_ddot))):
            raise InvalidReferenceError(f"{reference.source}: the reference's smooth form is not finite")
        return q, q_dot, q_ddot

    def run(motion: tuple[np.ndarray, ...]) -> tuple[np.ndarray, ...]:
        samples = (motion[0].shape[0] + sub - 1) // sub
        out = (np.zeros((samples, 6)), np.zeros(samples), np.zeros((samples, n_point), np.int64),
               np.zeros((samples, n_point)))
        b = plant.binding()
        prescribed.run(b.model, b.data, b.mj, b.law, b.contact, b.qfrc_bias, b.joint_qpos, b.joint_dof, b.base_qpos,
                       b.base_dof, b.motor_dof, *motion, plant.substeps, resolution, plant.dt, slide, *out)
        if not (np.all(np.isfinite(out[0])) and np.all(np.isfinite(slide))):
            raise PlanningError(f"{reference.source}: the rigid model diverged along the reference (non-finite torques)")
        return out

    extra = {}
    if reference.period is not None and reference.smooth is not None:
        per = int(round(reference.period / dt))
        if abs(per * dt - reference.period) > 1e-9:
            raise PlanningError(f"{reference.source}: period {reference.period} s is not a whole number of physics steps")
        cycle = joints(reference.time[0] + np.arange(per) * dt)          # the same in every cycle of the search
        extra["orbit_cycles"] = _find_orbit(lambda: run(cycle), plant.contact, slide, reference.source)
    n = reference.time.size
    fine = reference.time[0] + np.arange((n - 1) * sub + 1) * dt
    tau_hat, z, contact, grf = run(joints(np.minimum(fine, reference.time[-1])))
    extra.update(contact=contact, grf=grf, height=z + height_offset)
    return JointReference(reference.time.copy(), reference.position.copy(), tau_hat,
                          f"step 1 (prescribed) of {reference.source}", extra=extra)


def violation_spans(mask: np.ndarray, time: np.ndarray, values: np.ndarray, kind: str, names, worst) -> list[Violation]:
    """One :class:`Violation` per run of True in each column of ``mask``, its worst value by ``worst``."""
    out = []
    for j in range(mask.shape[1]):
        edges = np.diff(np.concatenate([[0], mask[:, j].astype(int), [0]]))
        for start, stop in zip(np.flatnonzero(edges == 1), np.flatnonzero(edges == -1), strict=True):
            out.append(Violation(kind, names[j], float(time[start]), float(time[stop - 1]),
                                 float(worst(values[start:stop, j]))))
    return out


def damped_deflection(torque: np.ndarray, stiffness: float, damping: float, period: float) -> np.ndarray:
    """The deflection x of a spring k with a damper c across it that carries ``torque`` (samples
    every ``period``): k x + c x' = torque, solved exactly for a torque linear between samples, from
    x = torque / k at the first. c = 0: torque / k."""
    u = np.asarray(torque, float) / stiffness
    if damping == 0.0:
        return u
    tc = damping / stiffness
    decay, lag = np.exp(-period / tc), tc / period
    x = np.empty_like(u)
    x[0] = u[0]
    for i in range(1, u.size):
        slope_lag = (u[i] - u[i - 1]) * lag
        x[i] = u[i] - slope_lag + (x[i - 1] - u[i - 1] + slope_lag) * decay
    return x


def hip_rotor(theta: np.ndarray, q: np.ndarray, tau: np.ndarray, actuation: Actuation, damping: float,
              float_torque: float, period: float) -> np.ndarray:
    """The hips' motor angles (columns 0 and 3 of ``theta``) with the b-SEA's identified damping and
    the gearhead's play as what they are: the rotor is q + x + (b/2) sign(tau) while the spring
    carries torque (x its deflection, :func:`damped_deflection`), and where it carries none
    (|tau| < ``float_torque``: the u-SEAs' slack rule, ``planning.slack_tension`` at the motor's
    spool) the output floats in the gap and the rotor crosses it as a motor with inertia does: the
    cubic between the loaded neighbours (:func:`_bridge_floats`, as :func:`bridge_slack` bridges a
    slack cable), within the gap q +- b/2.

    (:meth:`~biobiped_model.actuation.LegActuation.inverse` puts the rotor (b/2) tanh(tau / (k b/2))
    ahead, which moves it across the whole gap within the few milliseconds the torque takes to
    reverse — the physics moves the output, not the rotor — and leaves out the damper: with the
    hip's PD a velocity servo above kp/kd = 0.6 Hz, the plan's hip velocity was 0.65 rad/s RMS off
    the open loop's rotor; docs/notes/hardware-hop.md.) Unchanged without identified play or damping."""
    leg = actuation.leg
    if leg.play == 0.0 and damping == 0.0:
        return theta
    out = np.array(theta, float, copy=True)
    half = 0.5 * leg.play
    for side in (0, 3):
        active = tau[:, side] - leg.passive_torques(q[:, side:side + 3])[:, 0]
        rotor = q[:, side] + damped_deflection(active, leg.hip_stiffness, damping, period) + half * np.sign(active)
        if leg.play > 0.0:
            floating = np.abs(active) < float_torque
            rotor = np.where(floating, np.clip(_bridge_floats(rotor, floating, period), q[:, side] - half,
                                               q[:, side] + half), rotor)
        out[:, side] = rotor
    return out


def _bridge_floats(rotor: np.ndarray, floating: np.ndarray, period: float) -> np.ndarray:
    """``rotor`` with each span of ``floating`` replaced by the cubic Hermite between its loaded
    neighbours (their angles, and rates as one-sided differences over loaded samples only; 0 where
    the neighbour's own neighbour floats too); a span at an end of the record holds its one
    neighbour's angle; one that is the whole record, the record's mean (nothing loaded: no rotor)."""
    out = np.array(rotor, float, copy=True)
    n = out.size
    edges = np.diff(np.concatenate([[0], floating.astype(int), [0]]))
    for start, stop in zip(np.flatnonzero(edges == 1), np.flatnonzero(edges == -1), strict=True):
        if start == 0 and stop == n:
            return np.full(n, float(np.mean(rotor)))
        if start == 0 or stop == n:
            out[start:stop] = out[stop] if start == 0 else out[start - 1]
            continue
        a, b = start - 1, stop
        rate_a = (out[a] - out[a - 1]) / period if a >= 1 and not floating[a - 1] else 0.0
        rate_b = (out[b + 1] - out[b]) / period if b + 1 < n and not floating[b + 1] else 0.0
        span = (b - a) * period
        s = (np.arange(start, stop) - a) / (b - a)
        out[start:stop] = ((2 * s**3 - 3 * s**2 + 1) * out[a] + (s**3 - 2 * s**2 + s) * span * rate_a
                           + (-2 * s**3 + 3 * s**2) * out[b] + (s**3 - s**2) * span * rate_b)
    return out


def bridge_slack(theta: np.ndarray, slack: np.ndarray, period: float, edge: int = 1) -> np.ndarray:
    """``theta`` (N, M) with each slack span of each column replaced by a cubic Hermite between
    its taut neighbours (angle, and rate as the one-sided difference over ``edge`` samples),
    capped at the span's just-taut angles (the values ``theta`` has there), so that the cable
    stays slack. A span that touches an end of the record has one taut neighbour only: from it the
    motor comes to rest (its rate falling linearly to zero within :data:`END_REST`, then held),
    capped likewise. (The just-taut angles themselves there made the motor chase
    the swinging leg in the record's last flight: Step 2 on the ideal robot's own open loop asked
    the knee for 64-79 A and the ankle for up to 321 A in its last 50 ms, where that run drew at
    most 11 A, and nothing anywhere else beyond 15 A.)

    ``edge`` = 1, the rate at the taut sample itself: in flight a taut stretch between two slack
    spans is often shorter than a wider window, which then reaches into the previous bridge and
    lags the snap (in the study a 5-sample window drew 0.06-0.13 % more energy at six parameter
    points, `scripts/calibrate.py neighbours`)."""
    out = np.array(theta, float, copy=True)
    n = out.shape[0]
    for j in range(out.shape[1]):
        edges = np.diff(np.concatenate([[0], slack[:, j].astype(int), [0]]))
        for start, stop in zip(np.flatnonzero(edges == 1), np.flatnonzero(edges == -1), strict=True):
            if start == 0 and stop == n:
                continue                               # slack throughout: nothing to hold to
            if start == 0 or stop == n:
                out[start:stop, j] = np.minimum(_come_to_rest(out[:, j], start, stop, edge, period), out[start:stop, j])
                continue
            a, b = start - 1, stop                     # the taut samples either side
            ka, kb = max(0, a - edge), min(n - 1, b + edge)
            rate_a = (out[a, j] - out[ka, j]) / ((a - ka) * period) if a > ka else 0.0
            rate_b = (out[kb, j] - out[b, j]) / ((kb - b) * period) if kb > b else 0.0
            span = (b - a) * period
            s = (np.arange(start, stop) - a) / (b - a)
            h00, h10 = 2 * s**3 - 3 * s**2 + 1, s**3 - 2 * s**2 + s
            h01, h11 = -2 * s**3 + 3 * s**2, s**3 - s**2
            cubic = h00 * out[a, j] + h10 * span * rate_a + h01 * out[b, j] + h11 * span * rate_b
            out[start:stop, j] = np.minimum(cubic, out[start:stop, j])
    return out


END_REST = 0.02     # s: a slack span at an end of the record brings the motor to rest within this long (from the
                    # plans' <= 15 rad/s, under half the drive's 1700 rad/s^2 at 15 A) and holds it there


def _come_to_rest(column: np.ndarray, start: int, stop: int, edge: int, period: float) -> np.ndarray:
    """A slack span at an end of the record, from its one taut neighbour: the angle there, the
    rate (the one-sided difference over ``edge`` samples) falling linearly to zero over
    :data:`END_REST` (or the span, when shorter), then held."""
    n = column.size
    if stop == n:                                   # the neighbour before the span, time runs forward
        a, k = start - 1, max(0, start - 1 - edge)
        rate = (column[a] - column[k]) / ((a - k) * period) if a > k else 0.0
        elapsed = (np.arange(start, stop) - a) * period
    else:                                           # the neighbour after it: the same, time reversed
        a, k = stop, min(n - 1, stop + edge)
        rate = -(column[k] - column[a]) / ((k - a) * period) if k > a else 0.0
        elapsed = (a - np.arange(start, stop)) * period
    rest = min(END_REST, (stop - start + 1) * period)
    e = np.minimum(elapsed, rest)
    return column[a] + rate * (e - e**2 / (2 * rest))


def motor_feedforward(theta: np.ndarray, q: np.ndarray, period: float, plant_config: PlantConfig,
                      actuation: Actuation | None = None) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """The feedforward of motor angles theta (N, 6) at joint angles q, sampled every ``period``:
    theta_dot, theta_ddot (differentiated), tau_m,d (eq. 4 with the transmission torques of
    eq. 11, through the gearheads' identified friction: :meth:`MotorModel.geared_torque`; none by
    default, the paper's) and u_ff (the motor model; not yet limited to the supply)."""
    actuation = actuation or Actuation(plant_config)
    theta_dot = derivative(theta, period)
    theta_ddot = derivative(theta_dot, period)
    load = actuation.rotor_load_torques(q, theta)          # theta are the rotors' (across the play, if identified)
    motor = MotorModel(plant_config.motor)
    known = plant_config.identified
    friction, damping = known.gearhead([name.split("_")[1] for name in motor_names()])
    net = motor.required_torque(theta_ddot, theta_dot, load) + damping * theta_dot
    torque = motor.geared_torque(net, theta_dot, friction, known.gearbox_load_friction, known.gearbox_slide_velocity)
    return theta_dot, theta_ddot, torque, motor.voltage_for_torque(torque, theta_dot)


def step2(reference: JointReference, plant_config: PlantConfig, planning: PlanningConfig) -> MotorTrajectory:
    """theta_d, tau_m,d and the feedforward from q_hat and tau_hat_e,J (eqs. 4-11)."""
    if reference.torque is None:
        raise PlanningError(f"{reference.source}: Step 2 needs the joint torques tau_e,J (run Step 1 first)")
    period = plant_config.simulation.control_period
    reference = _uniform(reference, period)
    f = planning.filtering
    try:
        q = lowpass(reference.position, f.input_cutoff, period, f.order, f"{reference.source}: joint positions")
        tau = lowpass(reference.torque, f.input_cutoff, period, f.order, f"{reference.source}: joint torques")
    except ValueError as err:
        raise InvalidReferenceError(str(err)) from None
    actuation = Actuation(plant_config)
    inverse = actuation.inverse(q, tau, derivative(q, period))
    theta = hip_rotor(inverse.theta, q, tau, actuation, plant_config.identified.bsea_damping,
                      planning.slack_tension * plant_config.motor.spool_radius, period)
    theta = bridge_slack(theta, np.nan_to_num(inverse.tension, nan=np.inf) < planning.slack_tension, period)
    try:
        theta, fitted = drive_fit(theta, q, period, plant_config, f, actuation, f"{reference.source}: motor angles")
    except ValueError as err:
        raise InvalidReferenceError(str(err)) from None
    theta_dot, theta_ddot, torque, voltage = motor_feedforward(theta, q, period, plant_config, actuation)
    motor = MotorModel(plant_config.motor)
    supply = plant_config.motor.supply_voltage

    time = reference.time
    violations = violation_spans(inverse.push, time, np.nan_to_num(inverse.tension), "push", joint_names(), np.min)
    violations += violation_spans(np.abs(voltage) > supply, time, voltage, "voltage", motor_names(),
                         lambda v: v[np.argmax(np.abs(v))])
    if violations and planning.on_violation == "fail":
        raise PlanningError("the plan cannot be executed as computed:\n  " + "\n  ".join(map(str, violations)))
    voltage = np.clip(voltage, -supply, supply)
    current = motor.current(voltage, theta_dot)
    return MotorTrajectory("model_based", time.copy(), theta, theta_dot, theta_ddot, torque, voltage,
                           current, q, tau, tuple(violations), notes=(fitted,) if fitted else ())


DRIVE_FIT_RUNGS = 8     # the output cutoff and seven rungs below it, each 1/sqrt(2) of the last (half the power
                        # bandwidth per two rungs): 150 Hz down to 13 Hz, a 2 Hz hop's first six harmonics kept


def drive_fit(theta: np.ndarray, q: np.ndarray, period: float, plant_config: PlantConfig, filtering,
              actuation: Actuation, what: str) -> tuple[np.ndarray, str | None]:
    """theta (N, 6) low-passed per motor: at ``filtering.output_cutoff``, or, with
    ``filtering.drive_fit``, at the highest of :data:`DRIVE_FIT_RUNGS` rungs below it at which that
    motor's plan (its feedforward current, :func:`motor_feedforward`) is within the drive's current
    limit (``drive.current_limit``, where the drive limits) — the paper's "irrelevant peaks" (§4)
    taken as those the drive cannot give. A motor beyond the limit at every rung keeps the output
    cutoff (its demand is not in the peaks a filter removes). The supply is not a criterion: a
    voltage beyond it comes from speed (back-EMF), which no filter of the peaks lowers. Returns
    the angles and a sentence saying what was chosen (None when nothing was lowered)."""
    base = filtering.output_cutoff
    if not filtering.drive_fit or base <= 0.0:
        return lowpass(theta, base, period, filtering.order, what), None
    motor = MotorModel(plant_config.motor)
    limit = plant_config.drive.current_limit if plant_config.drive.limit_current else np.inf
    rungs = [base * 2.0 ** (-k / 2.0) for k in range(DRIVE_FIT_RUNGS)]
    candidates, within, peaks = [], [], []
    for cut in rungs:
        filtered = lowpass(theta, cut, period, filtering.order, what)
        torque = motor_feedforward(filtered, q, period, plant_config, actuation)[2]
        current = np.abs(motor.current_for_torque(torque))
        candidates.append(filtered)
        peaks.append(current.max(axis=0))
        within.append(current.max(axis=0) <= limit)
    chosen = [next((k for k in range(len(rungs)) if within[k][j]), 0) for j in range(theta.shape[1])]
    out = np.column_stack([candidates[k][:, j] for j, k in enumerate(chosen)])
    if not any(chosen) and all(within[0]):
        return out, None
    names = motor_names()
    parts = [f"{names[j]} {rungs[k]:.0f} Hz (at {base:g} Hz {peaks[0][j]:.0f} A)" for j, k in enumerate(chosen) if k]
    beyond = [f"{names[j]} ({peaks[-1][j]:.0f} A at {rungs[-1]:.0f} Hz)" for j in range(len(names))
              if not within[chosen[j]][j]]
    text = "Step 2's output filter fitted to the drive's current limit" + (" (" + ", ".join(parts) + ")" if parts else "")
    if beyond:
        text += (f"; beyond the drive's {limit:g} A at every cutoff, kept at {base:g} Hz: "
                 + ", ".join(beyond))
    return out, text


def run_step1(reference: JointReference, plant_config: PlantConfig, planning: PlanningConfig) -> JointReference:
    """Step 1 by ``planning.step1.method``."""
    if planning.step1.method == "prescribed":
        return step1_prescribed(reference, plant_config, planning)
    if planning.step1.method == "pd":
        return step1_pd(reference, plant_config, planning)
    raise PlanningError(f"planning.step1.method {planning.step1.method!r}: valid are prescribed, pd")


def filter_recording(reference: JointReference, plant_config: PlantConfig,
                     planning: PlanningConfig) -> tuple[JointReference, str | None]:
    """Step 1's input filter: a reference of samples only (a recording's joint angles, no smooth
    form) low-passed per joint at the cutoff its own noise floor gives
    (:func:`biobiped_planning.filtering.noise_cutoffs`; ``planning.filtering.angles`` ``data``),
    with a sentence saying what was chosen; unchanged (and no sentence) for a designed reference,
    or with ``angles`` ``none``. Exact samples have no floor and stay unfiltered."""
    if reference.smooth is not None or planning.filtering.angles == "none":
        return reference, None
    period = plant_config.simulation.control_period
    reference = _uniform(reference, period)
    estimate = noise_cutoffs(reference.position, period)
    text = f"Step 1's {estimate.text(joint_names())}"
    if not estimate.white.any():
        return reference, text
    try:
        position = lowpass_columns(reference.position, estimate.cutoff, period, planning.filtering.order,
                                   f"{reference.source}: joint positions")
    except ValueError as err:
        raise InvalidReferenceError(str(err)) from None
    filtered = JointReference(reference.time.copy(), position, None, f"{reference.source} (filtered)",
                              period=reference.period, extra={"input_filter": estimate})
    return filtered, text


def plan(reference: JointReference, plant_config: PlantConfig, planning: PlanningConfig) -> MotorTrajectory:
    """Steps 1 and 2; a reference that carries tau_e,J (a recorded bag) skips Step 1, one of joint
    angles alone is first filtered by what its own noise asks (:func:`filter_recording`)."""
    notes = []
    if reference.torque is None:
        reference, note = filter_recording(reference, plant_config, planning)
        notes += [note] if note else []
        reference = run_step1(reference, plant_config, planning)
    trajectory = step2(reference, plant_config, planning)
    return dataclasses.replace(trajectory, notes=(*trajectory.notes, *notes)) if notes else trajectory
