"""What the model-based plan is made from (biobiped_bringup.pipeline.make_plan), and whether the
plan depends on the planner's model as the actuation law says it must.

One open-loop recording (the robot: the nominal config, exact sensors); the planner's model with
the hip b-SEA 1.3x stiffer. The hip b-SEA carries tau = k (theta - q), so a plan made from the
motion (q, tau_e,J) must have theta_d - q_hat scaled by 1/1.3 where the hip carries torque: the
``paper`` route (the simulator's own q and tau_e,J) and the ``positions`` route (Step 1 on the
angles, then Step 2) do. The ``replay`` route does not, and the test says so: its tau_e,J is
the driver's estimate from the measured angles with the planner's own model, so Step 2 inverts the
very estimate made from the measured motor angles, and theta_d is the measured theta whatever
the model — a replay of the open loop.
"""

from __future__ import annotations

import numpy as np
import pytest

HIP = 0                  # left hip, in joint and motor order
STIFFER = 1.3


@pytest.fixture(scope="module")
def recording(config):
    from biobiped_bringup import pipeline
    from biobiped_bringup.configs import planning_config

    planning = planning_config(None, [], 2.0, 2)
    runner = pipeline.InProcess(config, config, planning, 2.0, 2)
    runner.run("open_loop", None)
    return runner, planning


def stiffer_model(config):
    from biobiped_model import params

    k = params.flatten(config)["structures.gl_ilio.stiffness"]
    return params.override(config, [f"structures.gl_ilio.stiffness={k * STIFFER}"])


def hip_deflection_ratio(references, config, planning, route):
    """(theta_d - q_hat) of the stiffer model's plan over the nominal's, at the hip, where the hip's
    tau_hat is above a fifth of its peak; ``references``: what each model plans from."""
    from biobiped_bringup.pipeline import make_plan

    nominal = make_plan(references[0], config, planning, route)
    stiff = make_plan(references[1], stiffer_model(config), planning, route)
    tau = nominal.joint_torque[:, HIP]
    loaded = np.abs(tau) > 0.2 * np.abs(tau).max()
    a = nominal.position[loaded, HIP] - nominal.joint_position[loaded, HIP]
    b = stiff.position[loaded, HIP] - stiff.joint_position[loaded, HIP]
    return b / a, loaded.mean()


@pytest.mark.parametrize("route", ["paper", "positions"])
def test_the_paper_and_positions_routes_scale_the_hip_deflection_by_the_stiffness(recording, config, route):
    runner, planning = recording
    reference = runner.truth("open_loop") if route == "paper" else runner.recording("open_loop")
    ratio, share = hip_deflection_ratio((reference, reference), config, planning, route)
    assert share > 0.15, "the hip carries torque over a good part of the run"
    np.testing.assert_allclose(ratio, 1 / STIFFER, rtol=0.01)


def test_the_replay_route_replays_the_measured_motor_angles_whatever_the_model(recording, config):
    """With the driver's estimate made by the planner's own model (as on a robot whose driver runs
    that model), theta_d is the measured theta: the deflection does not scale."""
    from biobiped_model.actuation import Actuation
    from biobiped_planning.reference import JointReference

    runner, planning = recording
    run = runner.samples("open_loop")

    def driver(model):
        estimate = np.array([Actuation(model).elastic_torques(q, theta)
                             for q, theta in zip(run.measured_q, run.theta, strict=True)])
        return JointReference(run.time, run.measured_q, estimate, "open loop, the driver's estimate")

    ratio, _ = hip_deflection_ratio((driver(config), driver(stiffer_model(config))), config, planning, "replay")
    np.testing.assert_allclose(ratio, 1.0, rtol=0.01)          # not 1/1.3: the model does not enter


def test_the_paper_route_reads_the_simulators_truth_from_a_bag_as_from_the_run(recording, config, tmp_path):
    """A runner that records bags (the study's) gives the paper route the ground-truth topic's q and
    tau_e,J: the run's own, sample for sample."""
    from biobiped_bringup import pipeline

    runner, planning = recording
    bagged = pipeline.InProcess(config, config, planning, 2.0, 2, bags=tmp_path)
    bagged.run("open_loop", None)
    from_bag, in_memory = bagged.truth("open_loop"), runner.truth("open_loop")
    np.testing.assert_allclose(from_bag.position, in_memory.position, rtol=0, atol=1e-12)
    np.testing.assert_allclose(from_bag.torque, in_memory.torque, rtol=0, atol=1e-9)
    assert not np.allclose(from_bag.torque, bagged.recording("open_loop").torque, atol=1e-3), \
        "the truth is not the driver's estimate (the robot's unmodelled physics make them differ)"
