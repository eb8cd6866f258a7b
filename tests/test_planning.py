"""Planning: excitation, Step 1, Step 2, references, trajectory files."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from scipy import signal

from biobiped_model.config import joint_names
from biobiped_model.trajectory import MotorTrajectory, TrajectoryError
from biobiped_planning.config import PlanningConfig
from biobiped_planning.excitation import excitation
from biobiped_planning.filtering import FilterError, lowpass
from biobiped_planning.reference import InvalidReferenceError, JointReference, from_bag, from_csv, from_spec, sinusoid
from biobiped_planning.steps import PlanningError, bridge_slack, plan, step1_pd, step2
from biobiped_sim.plant import MotorCommand, Plant


def with_filter(planning: PlanningConfig, cutoff: float) -> PlanningConfig:
    return dataclasses.replace(planning, filtering=dataclasses.replace(planning.filtering, input_cutoff=cutoff,
                                                                         output_cutoff=cutoff))


@pytest.fixture(scope="module")
def excitation_run(config):
    """Two cycles of the open-loop excitation on the elastic plant, PD only, with ground contact:
    per control period q, tau_e,J, theta (at the sample) and the mean motor torque over the period.
    The ideal robot: the round trip inverts the model exactly, so the plant must be the model."""
    plant = Plant(config.ideal())
    plant.reset("q_flex")
    pattern = excitation(config, 2.0, 2)
    kp, kd = plant.gains()
    names = plant.index.motor_names
    q, tau, theta, torque, grf = [], [], [], [], []
    for k in range(pattern.time.size):
        q.append(plant.joint_positions())
        tau.append(plant.elastic_joint_torques())
        theta.append(plant.motor_positions())
        grf.append(plant.foot_forces()[1][:, 2].sum())
        plant.set_command(MotorCommand.impedance(names, pattern.position[k], pattern.velocity[k], kp, kd, 0.0))
        plant.advance()
        torque.append(plant.mean_motor_torques())
    return dict(time=pattern.time, q=np.array(q), tau=np.array(tau), theta=np.array(theta),
                torque=np.array(torque), grf=np.array(grf), plant=plant)


def test_inverse_round_trip_recovers_the_applied_motor_angles_and_torques(config, excitation_run):
    run = excitation_run
    stance = run["grf"] > 1.0
    assert stance.mean() > 0.5 and np.ptp(run["grf"]) > 50.0, "a motion with real ground contact"
    reference = JointReference(run["time"], run["q"], run["tau"], "excitation run")
    # Unfiltered, Step 2 inverts the simulator's own forces: theta comes back to rounding error
    # wherever the u-SEA cable is taut (a slack cable leaves theta undetermined; with a slack
    # threshold of 0 N only those samples are bridged).
    exact_cfg = dataclasses.replace(with_filter(PlanningConfig(), 0.0), slack_tension=0.0)
    exact = step2(reference, config, exact_cfg)
    loads = run["plant"].actuation.motor_load_torques(run["q"], run["theta"])
    taut = loads > 1e-3
    taut[:, [0, 3]] = True
    assert taut.mean() > 0.8
    np.testing.assert_allclose(exact.position[taut], run["theta"][taut], rtol=0, atol=1e-9)
    # With the default zero-phase filters (none on q and tau, 150 Hz on theta) the impacts are
    # smoothed: a few mrad at touch-down, a fraction of a mrad on average, where the cable carries
    # more than the slack threshold (below it the plan bridges the motor angle on purpose). The
    # same bounds hold with a 300 Hz input filter (for encoder data).
    planning = PlanningConfig()
    loaded = loads > planning.slack_tension * config.motor.spool_radius
    loaded[:, [0, 3]] = True
    with_input_filter = dataclasses.replace(planning, filtering=dataclasses.replace(planning.filtering,
                                                                                    input_cutoff=300.0))
    for cfg in (with_input_filter, planning):
        filtered = step2(reference, config, cfg)
        err = np.abs(filtered.position - run["theta"])[loaded]
        assert err.max() < 0.01 and np.sqrt(np.mean(err**2)) < 5e-4, (err.max(), np.sqrt(np.mean(err**2)))
    # tau_m,d (eq. 4 from theta samples) against what the drives delivered over each period, which
    # is the torque at the period's middle, in stance. Tolerance 10 % RMS: the 1 kHz samples do
    # not resolve the drive's 0.1 ms response to each new command (measured 5-8 %).
    mid = (filtered.torque[:-1] + filtered.torque[1:]) / 2
    delivered = run["torque"][:-1]
    rows = stance[:-1]
    rms_err = np.sqrt(np.mean((mid - delivered)[rows] ** 2, axis=0))
    rms = np.sqrt(np.mean(delivered[rows] ** 2, axis=0))
    assert np.all(rms_err < 0.1 * rms), f"relative RMS error {np.round(rms_err / rms, 3)}"


@pytest.mark.parametrize("keyframe", ["q_flex", "q_ex"])
def test_gravity_compensating_voltages_alone_hold_both_postures(config, keyframe):
    plant = Plant(config)
    plant.reset(keyframe)
    pose = plant.standing[keyframe]
    plant.set_command(MotorCommand.voltages(plant.index.motor_names, pose.voltage))   # feedforward only
    q0 = plant.joint_positions()
    drift = 0.0
    for _ in range(2000):
        plant.advance()
        drift = max(drift, float(np.max(np.abs(plant.joint_positions() - q0))))
    assert np.degrees(drift) < 0.5
    np.testing.assert_allclose(q0, pose.q, atol=1e-12)


def test_excitation_runs_between_the_two_postures_motor_positions(config):
    plant = Plant(config.ideal())          # the excitation's standing poses are the ideal model's
    pattern = excitation(config, 2.0, 3)
    flex, ex = plant.standing["q_flex"].theta, plant.standing["q_ex"].theta
    np.testing.assert_allclose(pattern.position[0], flex, atol=1e-12)
    np.testing.assert_allclose(pattern.velocity[0], 0.0, atol=1e-9)
    np.testing.assert_allclose(pattern.position[250], ex, atol=1e-9)       # half a period at 2 Hz
    np.testing.assert_allclose(pattern.position[500], flex, atol=1e-9)
    assert pattern.duration == pytest.approx(1.5)


def test_excitation_phase_shifts_the_start_on_the_same_sinusoid(config):
    plant = Plant(config.ideal())
    base = excitation(config, 2.0, 3)
    shifted = excitation(config, 2.0, 3, np.radians(-90.0 + 90.0))      # a quarter cycle later
    # the same sinusoid, 125 periods (a quarter of 500) ahead; the joint reference moves with it
    np.testing.assert_allclose(shifted.position[:-125], base.position[125:], atol=1e-9)
    np.testing.assert_allclose(shifted.velocity[:-125], base.velocity[125:], atol=1e-7)
    np.testing.assert_allclose(shifted.joint_position[:-125], base.joint_position[125:], atol=1e-9)
    flex, ex = plant.standing["q_flex"].theta, plant.standing["q_ex"].theta
    np.testing.assert_allclose(shifted.position[0], (flex + ex) / 2, atol=1e-12)   # sin(0): the offset B


def test_slack_spans_are_bridged_smoothly_and_stay_slack():
    """Inside a slack span any angle below the just-taut one gives zero tension; the bridge is the
    cubic through the taut neighbours (angle and rate), capped at the just-taut angle."""
    period = 1e-3
    t = np.arange(400) * period
    smooth = 0.5 * np.sin(2 * np.pi * 2.0 * t)                 # what a motor would do
    # just-taut angles chasing a swinging leg; at the span's ends the cable is just taut (= smooth)
    taut = smooth + 0.2 * np.sin(5 * np.pi * (t - 0.1495) / 0.1)
    slack = np.zeros((400, 1), dtype=bool)
    slack[150:250] = True
    theta = np.where(slack[:, 0], taut, smooth)[:, None]
    out = bridge_slack(theta, slack, period)
    np.testing.assert_array_equal(out[~slack[:, 0]], theta[~slack[:, 0]])       # taut samples untouched
    assert np.all(out[150:250, 0] <= taut[150:250] + 1e-15)                      # the cable stays slack
    # continuous: no step larger than the inputs' own per-sample change (none for the drive to chase)
    steps = np.abs(np.diff(out[:, 0]))
    assert steps.max() <= 1.05 * max(np.abs(np.diff(smooth)).max(), np.abs(np.diff(taut)).max())
    # where the cap does not bind, it is the cubic, close to the smooth motion across the span
    free = out[150:250, 0] < taut[150:250]
    assert free.mean() > 0.3 and np.abs(out[150:250, 0] - smooth[150:250])[free].max() < 0.05
    # a span touching the record's end has one taut neighbour: from it the motor comes to rest
    # (the just-taut angles there: the taut neighbour's, then well above the motion: a leg swinging away)
    away = {350: 0.25 * (1 - np.exp(-np.clip(t - 0.3495, 0, None) / 0.005)),
            None: 0.25 * (1 - np.exp(-np.clip(0.0495 - t, 0, None) / 0.005))}
    for edge_slack, inner in ((slice(350, None), slice(351, None)), (slice(None, 50), slice(None, 49))):
        edge = np.zeros((400, 1), dtype=bool)
        edge[edge_slack] = True
        chasing = smooth + np.where(edge[:, 0], away[edge_slack.start] * (1 + np.sin(40 * np.pi * t) ** 2), 0.0)
        held = bridge_slack(chasing[:, None], edge, period)[:, 0]
        np.testing.assert_array_equal(held[~edge[:, 0]], chasing[~edge[:, 0]])
        assert np.all(held[edge[:, 0]] <= chasing[edge[:, 0]] + 1e-15)               # stays slack
        rate = np.diff(held) / period
        taut_rate = rate[348] if edge_slack.start == 350 else rate[50]
        first = rate[349] if edge_slack.start == 350 else rate[49]
        assert abs(first - taut_rate) < 0.03 * abs(taut_rate)                        # leaves at the taut rate
        last = rate[-1] if edge_slack.start == 350 else rate[0]
        assert abs(last) < 0.03 * abs(taut_rate)                                      # and comes to rest
        # no faster than the motion itself (the chase is many times faster)
        assert np.abs(np.diff(held[inner])).max() <= 1.05 * np.abs(np.diff(smooth)).max()
        assert np.abs(np.diff(chasing[inner])).max() > 4 * np.abs(np.diff(smooth)).max()


def test_filter_has_no_phase_lag_where_a_causal_one_does():
    dt = 1e-3
    t = np.arange(0, 4, dt)
    clean = np.sin(2 * np.pi * 3.0 * t)
    noisy = clean + 0.2 * np.sin(2 * np.pi * 180.0 * t)
    zero_phase = lowpass(noisy, 25.0, dt)
    inner = slice(500, -500)
    assert np.max(np.abs(zero_phase[inner] - clean[inner])) < 0.01

    def lag(x):
        c = np.correlate(x[inner], clean[inner], mode="full")
        return int(np.argmax(c) - (len(clean[inner]) - 1))

    assert lag(zero_phase) == 0
    b, a = signal.butter(2, 25.0 / 500.0)
    assert lag(signal.lfilter(b, a, noisy)) > 3, "a causal filter lags: the test can tell"


def test_step1_tracks_a_sinusoid_with_ground_contact_and_step2_plans_it(config):
    planning = PlanningConfig()
    reference = sinusoid(np.radians([26, -63, 13]), np.radians([13, -26, -13]), 2.0, 1.0, 1e-3)
    rigid = step1_pd(reference, config, planning)
    assert rigid.torque is not None
    error = np.degrees(np.abs(rigid.position - reference.position)).max(axis=0)
    assert np.all(error < 6.0), f"low-gain PD tracking error {error.round(2)} deg"
    trajectory = step2(rigid, config, planning)
    assert trajectory.kind == "model_based" and trajectory.time.size == reference.time.size
    assert np.all(np.abs(trajectory.feedforward_voltage) <= config.motor.supply_voltage)
    motor_model_current = trajectory.torque / (config.motor.gear_ratio * config.motor.torque_constant)
    unsaturated = np.abs(trajectory.feedforward_voltage) < config.motor.supply_voltage
    np.testing.assert_allclose(trajectory.feedforward_current[unsaturated], motor_model_current[unsaturated], rtol=1e-9)


def test_violations_are_reported_with_joint_and_time_span_or_fail(config):
    planning = dataclasses.replace(PlanningConfig(), on_violation="fail")
    t = np.arange(0, 1.0, 1e-3)
    q = np.tile(np.radians([20, -40, 0, 20, -40, 0]), (t.size, 1))
    tau = np.zeros_like(q)
    tau[:, 1] = -60.0 * (t > 0.5)       # knee flexion asked of VAS for the second half: a push
    reference = JointReference(t, q, tau, "pushing knee")
    with pytest.raises(PlanningError, match=r"left_knee: u-SEA would have to push from 0\.[45]\d+ s to 0\.999 s"):
        step2(reference, config, planning)
    clamped = step2(reference, config, dataclasses.replace(planning, on_violation="clamp"))
    assert any(v.kind == "push" and v.name == "left_knee" for v in clamped.violations)


def test_sinusoid_spec_csv_and_bag_references(config, tmp_path, excitation_run):
    spec = from_spec({"flex_deg": [26, -63, 13], "ex_deg": [13, -26, -13], "frequency": 2.0, "duration": 1.0}, 1e-3)
    np.testing.assert_allclose(np.degrees(spec.position[0]), [26, -63, 13] * 2, atol=1e-9)
    path = tmp_path / "ref.csv"
    header = ["t"] + [f"{n}_deg" for n in reversed(joint_names())]
    rows = [",".join(header)] + [",".join(repr(float(v)) for v in [t, *np.degrees(q[::-1])]) for t, q in
                                 zip(spec.time, spec.position, strict=True)]
    path.write_text("\n".join(rows) + "\n")
    csv_ref = from_csv(path)
    np.testing.assert_allclose(csv_ref.position, spec.position, atol=1e-12)
    bag = write_joint_states_bag(tmp_path / "bag", excitation_run)
    bag_ref = from_bag(bag)
    np.testing.assert_array_equal(bag_ref.position, excitation_run["q"])
    np.testing.assert_array_equal(bag_ref.torque, excitation_run["tau"])
    # The paper's route: Step 2 on the recorded run, no Step 1.
    trajectory = plan(bag_ref, config, PlanningConfig())
    assert np.max(np.abs(trajectory.joint_position - excitation_run["q"])) < 0.01


def write_joint_states_bag(path, run):
    from rosbags.rosbag2 import StoragePlugin, Writer
    from rosbags.typesys import Stores, get_typestore

    store = get_typestore(Stores.ROS2_JAZZY)
    JointState = store.types["sensor_msgs/msg/JointState"]
    Header = store.types["std_msgs/msg/Header"]
    Time = store.types["builtin_interfaces/msg/Time"]
    with Writer(path, version=9, storage_plugin=StoragePlugin.MCAP) as writer:
        conn = writer.add_connection("/joint_states", JointState.__msgtype__, typestore=store)
        for t, q, tau in zip(run["time"], run["q"], run["tau"], strict=True):
            ns = int(round(t * 1e9))
            msg = JointState(Header(Time(sec=ns // 10**9, nanosec=ns % 10**9), ""), list(joint_names()),
                             q, np.zeros(6), tau)
            writer.write(conn, ns, store.serialize_cdr(msg, JointState.__msgtype__))
    return path


@pytest.mark.parametrize("make, pattern", [
    (lambda: JointReference(np.array([0, 1e-3, 2e-3]), np.array([[0.0] * 6, [np.nan] + [0.0] * 5, [0.0] * 6])),
     r"position of joint left_hip is nan at sample 1 \(t = 0\.001000 s\)"),
    (lambda: JointReference(np.array([0, 2e-3, 1e-3]), np.zeros((3, 6))), r"time is not increasing at sample 2"),
    (lambda: JointReference(np.array([0, 1e-3]), np.zeros((2, 5))), r"expected 2 samples of 6 joints"),
])
def test_bad_references_are_named(make, pattern):
    with pytest.raises(InvalidReferenceError, match=pattern):
        make()


def test_bad_csv_references(tmp_path):
    path = tmp_path / "bad.csv"
    path.write_text("t,left_hip,left_knee,left_ankle,right_hip,right_knee,right_elbow\n0,0,0,0,0,0,0\n")
    with pytest.raises(InvalidReferenceError, match=r"bad\.csv: unknown joint column 'right_elbow'; valid: left_hip"):
        from_csv(path)
    path.write_text("t,left_hip,left_knee,left_ankle,right_hip,right_knee\n0,0,0,0,0,0\n")
    with pytest.raises(InvalidReferenceError, match=r"missing joint column\(s\) right_ankle"):
        from_csv(path)
    path.write_text("t," + ",".join(joint_names()) + "\n0,0,0,0,0,0,x\n")
    with pytest.raises(InvalidReferenceError, match=r"line 2, column 'right_ankle': 'x' is not a number"):
        from_csv(path)


def test_a_reference_too_short_for_the_filters_is_refused(config):
    """Too short for an input filter (300 Hz: 10 samples; off by default) or for the output filter
    (150 Hz: 14): either way the error names the reference, the signal and what is needed."""
    planning = PlanningConfig()
    planning = dataclasses.replace(planning, filtering=dataclasses.replace(planning.filtering, input_cutoff=300.0))
    for n, pattern in ((8, r"short\.csv: joint positions: 8 samples \(0\.008 s\) are too short for the 300 Hz "
                           r"filter; it needs at least 10"),
                       (12, r"short\.csv: motor angles: 12 samples \(0\.012 s\) are too short for the 150 Hz "
                            r"filter; it needs at least 14")):
        t = np.arange(n) * 1e-3
        reference = JointReference(t, np.zeros((n, 6)), np.zeros((n, 6)), "short.csv")
        with pytest.raises(InvalidReferenceError, match=pattern):
            step2(reference, config, planning)
    with pytest.raises(FilterError):
        lowpass(np.zeros(10), 25.0, 1e-3)


def test_trajectory_file_round_trip(config, tmp_path, excitation_run):
    reference = JointReference(excitation_run["time"], excitation_run["q"], excitation_run["tau"], "run")
    trajectory = step2(reference, config, PlanningConfig())
    loaded = MotorTrajectory.load(trajectory.save(tmp_path / "plan.npz"))
    for field in dataclasses.fields(MotorTrajectory):
        a, b = getattr(trajectory, field.name), getattr(loaded, field.name)
        assert np.array_equal(a, b) if isinstance(a, np.ndarray) else a == b, field.name
    (tmp_path / "junk.npz").write_bytes(b"not a zip")
    with pytest.raises(TrajectoryError, match="junk.npz: not a trajectory file"):
        MotorTrajectory.load(tmp_path / "junk.npz")


def test_the_damped_deflection_solves_its_ode_exactly_for_a_ramp():
    """k x + c x' = tau for tau = r t from rest: x = (r / k) (t - T (1 - e^(-t/T))), T = c / k."""
    from biobiped_planning.steps import damped_deflection

    k, c, period, rate = 185.0, 0.19, 1e-3, 300.0
    t = np.arange(200) * period
    x = damped_deflection(rate * t, k, c, period)
    tc = c / k
    np.testing.assert_allclose(x, rate / k * (t - tc * (1 - np.exp(-t / tc))), rtol=1e-12, atol=1e-15)
    np.testing.assert_array_equal(damped_deflection(rate * t, k, 0.0, period), rate * t / k)


def test_the_hips_rotor_crosses_the_play_as_a_motor_does(config):
    """A case the inverse must solve: a rotor turning at a steady speed while the hip swings, the
    b-SEA's output across the gearhead's play of b (the spring's torque k dead(theta - q), zero
    while the output floats in the gap), as the robot's physics makes it. From q and that torque
    alone, hip_rotor gives the rotor back (to rounding while loaded; across each float the cubic
    between the loaded neighbours, the straight line the rotor took); Actuation.inverse's lead,
    (b/2) tanh(tau / (k b/2)), is degrees off and crosses the gap when the torque builds instead."""
    from biobiped_model.actuation import Actuation
    from biobiped_planning.steps import hip_rotor

    play, period = np.radians(1.0), 1e-3
    model = config.replace(**{"identified.gearbox_backlash_deg": 1.0})
    actuation = Actuation(model)
    leg = actuation.leg
    t = np.arange(600) * period
    rotor = 0.3 - 1.2 * t                                                     # the rotor, steady
    q = np.zeros((t.size, 6))
    q[:, 0] = q[:, 3] = rotor + 0.05 * np.sin(2 * np.pi * 3.0 * t)          # the hip swinging about it
    rel = rotor - q[:, 0]
    active = leg.hip_stiffness * np.where(rel > play / 2, rel - play / 2, np.where(rel < -play / 2, rel + play / 2, 0.0))
    floats = np.abs(active) < 0.15
    assert 0.1 < floats.mean() < 0.6, "the case crosses the gap several times"
    tau = np.zeros_like(q)
    tau[:, 0] = tau[:, 3] = active + leg.passive_torques(q[:, :3])[:, 0]
    inverse = actuation.inverse(q, tau)
    theta = hip_rotor(inverse.theta, q, tau, actuation, 0.0, 0.15, period)
    inner = slice(20, -20)
    error, lead_error = np.abs(theta[:, 0] - rotor)[inner], np.abs(inverse.theta[:, 0] - rotor)[inner]
    assert np.all(error[~floats[inner]] < 1e-9)
    assert error.max() < 0.05 * play, np.degrees(error.max())            # the floats bridged by the line
    assert lead_error.max() > 0.3 * play, np.degrees(lead_error.max())
    np.testing.assert_array_equal(theta[:, [1, 2, 4, 5]], inverse.theta[:, [1, 2, 4, 5]])     # hips only
    # nothing identified: the inverse as it was
    np.testing.assert_array_equal(hip_rotor(inverse.theta, q, tau, Actuation(config), 0.0, 0.15, period),
                                  inverse.theta)
