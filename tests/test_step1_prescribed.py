"""Step 1 with the joints prescribed (biobiped_planning.steps.step1_prescribed, issue 13, not yet
wired into the planner's options): the joints follow the reference exactly, and on a recording of
the ideal robot (plant = model) its joint torques are the recorded tau_e,J almost everywhere."""

from __future__ import annotations

import numpy as np

from biobiped_bringup.closed_loop import run_closed_loop
from biobiped_bringup.study import controller_config
from biobiped_control.controller import Controller
from biobiped_planning.config import PlanningConfig
from biobiped_planning.excitation import excitation
from biobiped_planning.reference import JointReference
from biobiped_planning.steps import step1_prescribed
from biobiped_sim.plant import Plant
from biobiped_sim.sensors import Sensors


def test_prescribed_step1_follows_the_joints_exactly_and_recovers_the_recorded_torques(config):
    ideal = config.ideal()
    plant = Plant(ideal)
    plant.reset("q_flex")
    pattern = excitation(plant, 2.0, 3)
    run = run_closed_loop(plant, Controller(controller_config(None, "pd", []), ideal, pattern), 1200,
                          sensors=Sensors(ideal, ideal, plant.readout_layout()))
    time = np.arange(run.q.shape[0]) * 1e-3
    out = step1_prescribed(JointReference(time, run.measured_q, None, "recorded q"), ideal, PlanningConfig())
    np.testing.assert_allclose(out.position, run.measured_q, rtol=0, atol=1e-9)
    error = np.abs(out.torque - run.measured_effort)
    stance = run.in_contact[:, 0]
    assert stance.mean() > 0.3 and not stance.all(), "a hop: stance and flight"
    # where the contact state of the rigid model matches the robot's (most samples) it is the same
    # torque; around heel strikes it is not yet (the slide, integrated from q alone, drifts)
    assert np.median(error[stance, :3]) < 0.05, np.median(error[stance, :3])
    assert np.percentile(error[:, :3], 75) < 0.5
