"""The analytic actuation model (paper eqs. 1-11) against the forces the simulator applies."""

from __future__ import annotations

import numpy as np
import pytest

from biobiped_model.actuation import Actuation, cable_tension
from biobiped_model.geometry import LegGeometry

RNG_SEED = 7


def random_states(n, rng):
    """Joint angles across the working range and motor angles that leave cables taut or slack."""
    low = np.radians([-20, -110, -40])
    high = np.radians([60, -5, 40])
    q_leg = rng.uniform(low, high, size=(n, 2, 3)).reshape(n, 6)
    theta = q_leg + rng.uniform(-0.3, 0.3, size=(n, 6))
    theta[:, [1, 2, 4, 5]] = rng.uniform(-1.0, 3.0, size=(n, 4))
    return q_leg, theta


@pytest.fixture(scope="module", params=["paper_structures", "with_biarticular"])
def plant(request, config, plant_factory):
    # the structures' laws alone: the robot without its own physics (its gearhead play would put
    # the SEAs on an output half a degree from the motor angle set, its damping needs motion)
    config = config.ideal()
    if request.param == "with_biarticular":
        config = config.replace(**{"structures.rf.enabled": True, "structures.bf.enabled": True,
                                   "structures.gas.enabled": True})
    return plant_factory(config)


def test_analytic_torques_equal_simulator_forces(plant):
    """tau_e,J and tau_e,M from eqs. 1-3, 9-11 equal MuJoCo's applied generalized forces."""
    rng = np.random.default_rng(RNG_SEED)
    actuation = Actuation(plant.config)
    q, theta = random_states(200, rng)
    taut = 0
    for qi, ti in zip(q, theta, strict=True):
        plant.set_state(q=qi, theta=ti, q_dot=np.zeros(6), theta_dot=np.zeros(6), base_height=0.8)
        sim_joint = plant.elastic_joint_torques()
        sim_motor = plant.motor_loads()
        np.testing.assert_allclose(sim_joint, actuation.elastic_torques(qi, ti), rtol=1e-9, atol=1e-9)
        np.testing.assert_allclose(sim_motor, actuation.motor_load_torques(qi, ti), rtol=1e-9, atol=1e-9)
        taut += int(np.count_nonzero(sim_motor[[1, 2, 4, 5]] > 1.0))
    assert taut > 200, "the random states must exercise taut u-SEA cables"


def test_slack_usea_transmits_nothing_on_either_side(config, plant_factory):
    config = config.ideal()
    plant = plant_factory(config)
    actuation = Actuation(config)
    q = np.radians([20, -40, 0, 20, -40, 0])
    theta = np.array([0.35, -2.0, -2.0, 0.35, -2.0, -2.0])   # cables paid out far: slack
    plant.set_state(q=q, theta=theta, q_dot=np.zeros(6), theta_dot=np.zeros(6))
    loads = plant.motor_loads()
    assert np.all(loads[[1, 2, 4, 5]] == 0.0)
    passive_only = np.concatenate([actuation.leg.passive_torques(q[:3])] * 2)
    np.testing.assert_allclose(plant.elastic_joint_torques()[[1, 2, 4, 5]], passive_only[[1, 2, 4, 5]],
                               rtol=1e-12, atol=1e-12)
    slack = dict(zip(plant.tendon_states().name, plant.tendon_states().slack, strict=True))
    assert slack["left_vas"] and slack["left_sol"] and slack["right_vas"] and slack["right_sol"]


def test_bsea_torque_is_linear_in_theta_minus_q(config, plant_factory):
    config = config.ideal()
    plant = plant_factory(config)
    k = config.structures.gl_ilio.stiffness
    for q_hip, delta in [(0.1, 0.0), (0.1, 0.02), (0.5, -0.03), (-0.2, 0.2)]:
        q = np.array([q_hip, -0.5, 0.0, q_hip, -0.5, 0.0])
        theta = np.array([q_hip + delta, 1.0, 1.0, q_hip + delta, 1.0, 1.0])
        plant.set_state(q=q, theta=theta, q_dot=np.zeros(6), theta_dot=np.zeros(6))
        assert plant.elastic_joint_torques()[0] == pytest.approx(k * delta, rel=1e-12, abs=1e-12)
        assert plant.motor_loads()[0] == pytest.approx(k * delta, rel=1e-12, abs=1e-12)


def test_usea_inverse_is_exact_on_the_forward_function(config):
    rng = np.random.default_rng(RNG_SEED + 1)
    actuation = Actuation(config)
    q, theta = random_states(2000, rng)
    loads = actuation.motor_load_torques(q, theta)
    tau = actuation.elastic_torques(q, theta)
    inv = actuation.inverse(q, tau)
    # Where a u-SEA is taut its inverse is unique and must give back theta; the b-SEA everywhere.
    taut = loads > 1e-3
    taut[:, [0, 3]] = True
    assert np.count_nonzero(taut[:, [1, 2, 4, 5]]) > 1000
    assert not inv.push[taut].any()
    np.testing.assert_allclose(inv.theta[taut], theta[taut], rtol=0, atol=1e-9)
    np.testing.assert_allclose(inv.motor_load[taut], loads[taut], rtol=1e-9, atol=1e-9)
    # Where it is slack, the inverse returns the just-taut angle, which reproduces the torque; the
    # tension it asks there is rounding error (either sign), not a push.
    np.testing.assert_allclose(actuation.elastic_torques(q, inv.theta), tau, rtol=1e-9, atol=1e-9)
    slack = loads == 0.0
    slack[:, [0, 3]] = False
    assert np.count_nonzero(slack) > 100
    assert np.abs(inv.tension[slack]).max() < 1e-9 and not inv.push[slack].any()


def test_inverse_reports_a_usea_that_would_have_to_push(config):
    actuation = Actuation(config)
    q = np.radians([20, -40, 0, 20, -40, 0])
    tau = np.array([0.0, -50.0, 0.0, 0.0, 0.0, 20.0])   # knee flexion asked of VAS, dorsiflexion of SOL
    inv = actuation.inverse(q, tau)
    assert inv.push.tolist() == [False, True, False, False, False, True]
    assert inv.tension[1] < 0.0 and inv.tension[5] < 0.0       # the push that would be needed
    assert abs(inv.motor_load[1]) < 1e-9 and abs(inv.motor_load[5]) < 1e-9   # theta leaves the cable just taut (to rounding)


def test_one_sample_into_a_buffer_equals_the_batch_form_bit_for_bit(config):
    """The sensors' per-period form (elastic_torques_into, a view of the read-out as ``out``) is the
    batch form's compiled law on the same values: the same bits."""
    actuation = Actuation(config)
    rng = np.random.default_rng(11)
    q = rng.uniform(-0.6, 0.6, (50, 6))
    theta = q + rng.normal(0.0, 0.2, (50, 6))
    batch = actuation.elastic_torques(q, theta)
    assert np.any(batch != 0.0)
    readout = np.zeros((50, 10))
    for k in range(50):
        actuation.elastic_torques_into(q[k], theta[k], readout[k, 2:8])
    assert np.array_equal(readout[:, 2:8], batch)
    assert np.all(readout[:, :2] == 0.0) and np.all(readout[:, 8:] == 0.0), "only the view is written"


def test_vectorized_equals_elementwise(config):
    rng = np.random.default_rng(3)
    actuation = Actuation(config)
    q, theta = random_states(50, rng)
    batch = actuation.elastic_torques(q, theta)
    single = np.array([actuation.elastic_torques(a, b) for a, b in zip(q, theta, strict=True)])
    np.testing.assert_array_equal(batch, single)


def test_geometry_matches_mujoco_kinematics(config, plant_factory):
    """Contact points and cable attachment points: the analytic planar chain equals MuJoCo's."""
    plant = plant_factory(config)
    leg = LegGeometry.from_config(config)
    actuation = Actuation(config)
    rng = np.random.default_rng(11)
    for _ in range(20):
        q, theta = random_states(1, rng)
        plant.set_state(q=q[0], theta=theta[0], base_height=0.9)
        hip_z = plant.base_height()
        sites = plant.data.site_xpos[plant.index.contact_site]
        analytic_left = leg.contact_points(q[0, :3])
        np.testing.assert_allclose(sites[:2][:, [0, 2]] - [0, hip_z], analytic_left, atol=1e-12)
        for name in ("vas", "sol", "pl", "ta"):
            tendon = plant.model.tendon(f"left_{name}").id
            assert plant.data.ten_length[tendon] == pytest.approx(float(actuation.leg.length(name, q[0, :3])), abs=1e-12)


def test_cable_tension_is_tension_only():
    lengths = np.array([0.09, 0.1, 0.11])
    np.testing.assert_allclose(cable_tension(lengths, 0.1, 1000.0), [0.0, 0.0, 10.0], atol=1e-12)
    np.testing.assert_allclose(cable_tension(lengths, 0.1, 1000.0, winding=0.02), [10.0, 20.0, 30.0])


def test_the_rotors_load_across_the_play(config):
    """With the identified play b the spring pulls the output, b/2 behind the rotor towards the load:
    the b-SEA's torque is k dead(theta - q) (zero across the gap), a u-SEA's tension the one at
    theta - b/2; without play the two are the motor load of eq. 11."""
    import numpy as np

    from biobiped_model.actuation import LegActuation

    plain = LegActuation.from_config(config)
    leg = LegActuation.from_config(config.replace(**{"identified.gearbox_backlash_deg": 1.0}))
    half = np.radians(0.5)
    q = np.tile(np.radians([20.0, -45.0, 5.0]), (5, 1))
    theta = plain.inverse(q, np.tile([8.0, -20.0, -5.0], (5, 1))).theta
    offsets = np.radians([-2.0, -0.4, 0.0, 0.3, 2.0])
    rotor = theta.copy()
    rotor[:, 0] = q[:, 0] + offsets
    load = leg.rotor_load_torques(q, rotor)
    expected = plain.hip_stiffness * np.sign(offsets) * np.maximum(np.abs(offsets) - half, 0.0)
    np.testing.assert_allclose(load[:, 0], expected, atol=1e-12)
    assert load[1, 0] == load[2, 0] == load[3, 0] == 0.0                 # inside the gap: no torque
    np.testing.assert_allclose(load[:, 1:], plain.motor_load_torques(q, rotor - half)[:, 1:], atol=1e-12)
    np.testing.assert_array_equal(plain.rotor_load_torques(q, rotor), plain.motor_load_torques(q, rotor))
