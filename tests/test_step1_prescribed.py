"""Step 1 with the joints prescribed (biobiped_planning.steps.step1_prescribed, compiled in
biobiped_planning.prescribed): the joints follow the reference exactly, and on a recording of the ideal
robot (plant = model) its joint torques are the recorded tau_e,J where the rigid model's contact
state is the robot's. The re-stick rule at rounded kinks (biobiped_planning.prescribed) is what keeps
the feet's stick-slip state with the robot's through a stance: without it the friction force keeps
its sign where the robot's foot is stuck."""

from __future__ import annotations

import numpy as np
import pytest

from biobiped_bringup.closed_loop import run_closed_loop
from biobiped_bringup.configs import controller_config
from biobiped_control.controller import Controller
from biobiped_planning.config import PlanningConfig
from biobiped_planning.excitation import excitation
from biobiped_planning.reference import JointReference
from biobiped_planning.steps import PlanningError, run_step1, step1_prescribed
from biobiped_sim.plant import Plant
from biobiped_sim.sensors import Sensors


@pytest.fixture(scope="module")
def recording(config):
    """2.5 s (5 cycles) of the open-loop excitation on the ideal robot, its exact /joint_states."""
    ideal = config.ideal()
    plant = Plant(ideal)
    plant.reset("q_flex")
    pattern = excitation(ideal, 2.0, 5)
    return run_closed_loop(plant, Controller(controller_config(None, "pd", []), ideal, pattern), 2500,
                           sensors=Sensors(ideal, ideal, plant.readout_layout()))


def stance_rms(run, torque):
    stance = run.in_contact[:, 0]
    err = torque - run.measured_effort
    return np.sqrt(np.mean(err[stance, :3] ** 2, 0)) / np.sqrt(np.mean(run.measured_effort[stance, :3] ** 2, 0))


def test_prescribed_step1_follows_the_joints_exactly_and_recovers_the_recorded_torques(config, recording):
    run = recording
    time = np.arange(run.q.shape[0]) * 1e-3
    reference = JointReference(time, run.measured_q, None, "recorded q")
    out = step1_prescribed(reference, config.ideal(), PlanningConfig())
    np.testing.assert_allclose(out.position, run.measured_q, rtol=0, atol=1e-9)
    stance = run.in_contact[:, 0]
    assert stance.mean() > 0.3 and not stance.all(), "a hop: stance and flight"
    # the rigid model's feet are on the ground where the robot's are
    model_stance = out.extra["contact"][:, :2].any(axis=1)
    assert np.mean(model_stance != stance) < 0.01
    assert np.abs(out.extra["height"] - run.height).max() < 1e-3
    with_rule = stance_rms(run, out.torque)
    assert np.all(with_rule < 0.05), with_rule                  # measured: 0.041, 0.029, 0.005
    without = stance_rms(run, step1_prescribed(reference, config.ideal(), PlanningConfig(), kink_rule=False).torque)
    assert without[0] > 4 * with_rule[0] and without[1] > 4 * with_rule[1], (without, with_rule)   # 0.36, 0.25


def test_step1_method_is_chosen_by_the_planning_config(config, recording):
    from biobiped_model import params

    run = recording
    reference = JointReference(np.arange(301) * 1e-3, run.measured_q[:301], None, "recorded q")
    pd = run_step1(reference, config, params.override(PlanningConfig(), ["step1.method=pd"]))
    prescribed = run_step1(reference, config, PlanningConfig())
    assert "prescribed" in prescribed.source and "prescribed" not in pd.source
    assert np.abs(pd.position - reference.position).max() > 1e-4       # the PD lags; the prescribed does not
    np.testing.assert_allclose(prescribed.position, reference.position, atol=1e-12)
    with pytest.raises(params.ConfigError, match="step1.method"):
        params.override(PlanningConfig(), ["step1.method=exact"])
    with pytest.raises(PlanningError, match="slide"):
        step1_prescribed(reference, params.override(config, ["simulation.base=fixed"]), PlanningConfig())


#: A point at which the ideal robot's open loop settles into a periodic hop from its 6th cycle (the
#: calibration before the robot's datasheet-grade losses), fixed here so that these tests of Step
#: 1's orbit search do not move with the calibration (at the shipped point the ideal robot, without
#: the losses it was calibrated with, has not settled by its 10th cycle).
SETTLING_POINT = {"robot.trunk.mass": 4.9676, "robot.thigh.mass": 1.9128, "robot.shank.mass": 0.3338,
                  "robot.foot.mass": 0.2696, "robot.foot.length": 0.1582, "robot.foot.heel_distance": 0.0475,
                  "robot.foot.sole_pitch_at_zero_deg": 16.76, "structures.vas.guide_point": (0.0427, 0.15),
                  "structures.vas.lever_angle_deg": 20.0, "structures.gl_ilio.stiffness": 208.1,
                  "structures.attachment_levers": (0.0246, 0.0369, 0.0492, 0.0615)}
SETTLING_PHASE_DEG = 145.9


@pytest.fixture(scope="module")
def settling(config):
    return config.replace(**SETTLING_POINT)


@pytest.fixture(scope="module")
def settled_open_loop(settling):
    """10 cycles of the open-loop excitation on the ideal robot, its exact joint angles."""
    ideal = settling.ideal()
    plant = Plant(ideal)
    plant.reset("q_flex")
    pattern = excitation(ideal, 2.0, 10, np.radians(SETTLING_PHASE_DEG))
    return run_closed_loop(plant, Controller(controller_config(None, "pd", []), ideal, pattern), 5000,
                           sensors=Sensors(ideal, ideal, plant.readout_layout()))


def test_a_periodic_reference_starts_the_rigid_model_on_its_periodic_orbit(settling, settled_open_loop):
    """The mean cycle of the ideal robot's settled hops, prescribed: the rigid model hops as the
    robot did, the same in every cycle from the first (the slide started on its stable orbit), and
    on the same orbit when the reference's last bits change (as they do between machines)."""
    from biobiped_planning.reference import mean_cycle

    ideal, run = settling.ideal(), settled_open_loop
    recorded = JointReference(run.time, run.measured_q, None, "open loop")
    reference = mean_cycle(recorded, 2.0, 4)
    assert reference.period == 0.5 and "mean of cycles 6-10" in reference.source     # the first 5 are its transient
    out = step1_prescribed(reference, ideal, PlanningConfig())
    assert isinstance(out.extra["orbit_cycles"], int)
    height, stance = out.extra["height"], out.extra["contact"][:, :2].any(axis=1)
    hops = [np.ptp(height[c * 500:(c + 1) * 500]) for c in range(4)]
    duty = [stance[c * 500:(c + 1) * 500].mean() for c in range(4)]
    assert np.ptp(hops) < 1e-3 and np.ptp(duty) <= 0.004, (hops, duty)      # measured: 0.2513-0.2514 m, 0.262
    robot_hop = np.mean([np.ptp(run.height[c * 500:(c + 1) * 500]) for c in range(5, 10)])
    robot_duty = run.in_contact[2500:, 0].mean()
    assert abs(np.mean(hops) - robot_hop) < 0.01 and abs(np.mean(duty) - robot_duty) < 0.02, (hops, robot_hop, duty)
    # the reference perturbed far beyond any machine's rounding: the same orbit (forward iteration
    # from standing needed 22-134 cycles for 1e-12 rad perturbations, and its cycle count was chaotic)
    for seed in range(2):
        noise = 1e-8 * np.random.default_rng(seed).standard_normal(run.measured_q.shape)
        other = mean_cycle(JointReference(run.time, run.measured_q + noise, None, "open loop"), 2.0, 4)
        other_height = step1_prescribed(other, ideal, PlanningConfig()).extra["height"]
        other_hops = [np.ptp(other_height[c * 500:(c + 1) * 500]) for c in range(4)]
        np.testing.assert_allclose(other_hops, hops, atol=2e-4)
    # from standing instead (no orbit: a plain reference), the first cycles are a transient
    plain = JointReference(reference.time, reference.position, None, "no period", reference.smooth)
    transient = step1_prescribed(plain, ideal, PlanningConfig()).extra["height"]
    assert abs(np.ptp(transient[:500]) - hops[0]) > 0.02


def test_a_periodic_reference_without_a_stable_orbit_in_the_search_is_an_error(settling, settled_open_loop,
                                                                               monkeypatch):
    """Searched from standing alone, Newton's method finds an unstable orbit (a 0.134 m hop whose
    cycle map has a multiplier of -3): the search rejects it and raises, naming it, rather than
    planning on it or from a slide that still drifts."""
    from biobiped_planning import steps
    from biobiped_planning.reference import mean_cycle

    run = settled_open_loop
    reference = mean_cycle(JointReference(run.time, run.measured_q, None, "open loop"), 2.0, 4)
    monkeypatch.setattr(steps, "ORBIT_GRID", ((), ()))
    with pytest.raises(steps.OrbitNotFound, match=r"mean of cycles 6-10 .*no stable periodic orbit in \d+ cycles "
                                                  r"\(unstable ones .* \(multiplier [2-9]\.\d\d\)\)"):
        step1_prescribed(reference, settling.ideal(), PlanningConfig())
