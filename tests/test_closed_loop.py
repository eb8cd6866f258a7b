"""The one closed-loop runner (biobiped_bringup.closed_loop): its samples are the bag's."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from biobiped_bringup.closed_loop import run_closed_loop
from biobiped_bringup.configs import controller_config
from biobiped_bringup.metrics import run_metrics, table2
from biobiped_bringup.pipeline import run_in_process
from biobiped_control.controller import Controller
from biobiped_data.runs import load_run
from biobiped_planning.excitation import excitation
from biobiped_sim.plant import Plant
from biobiped_sim.sensors import Sensors

PERIODS = 1200        # 1.2 s: two and a bit cycles at 2 Hz, landing included


@pytest.fixture(scope="module")
def runs(config, tmp_path_factory):
    pattern = excitation(config, 2.0, 3)
    bag = tmp_path_factory.mktemp("loop") / "open_loop"
    # PD only, without the controller's current limit (which trims the PD's voltage by a
    # feedforward of its own where the PD asks for more)
    pd = controller_config(None, "pd", ["controller.limits.current=500.0", "controller.limits.voltage=200.0"])
    written = run_in_process(config, pattern, pd, PERIODS, bag, "test")
    plant = Plant(config)
    plant.reset("q_flex")
    direct = run_closed_loop(plant, Controller(pd, config, pattern), PERIODS,
                             sensors=Sensors(config, config, plant.readout_layout()))
    return written, direct, load_run(bag, PERIODS * config.simulation.control_period), plant


def test_the_runner_gives_what_the_bag_of_the_same_run_holds_to_the_bit(runs):
    written, direct, from_bag, _ = runs
    assert from_bag.stamps.size == PERIODS + 1
    for field in dataclasses.fields(from_bag):
        a, b, c = (getattr(r, field.name) for r in (written, direct, from_bag))
        if field.name in ("tendon_names", "source"):
            assert a == b == c
            continue
        assert np.array_equal(a, c), f"{field.name}: the runner's samples differ from the bag's"
        assert np.array_equal(b, c), f"{field.name}: a second in-process run differs"


def test_the_run_moves_and_its_samples_are_the_plants(runs):
    _, direct, _, plant = runs
    assert np.ptp(direct.height) > 0.05, "it hops"
    assert direct.in_contact[:, 0].any() and not direct.in_contact[:, 0].all()
    assert np.array_equal(direct.q[-1], plant.joint_positions())          # the last sample is the final state
    assert direct.energy[-1].sum() == pytest.approx(plant.electrical_energy, rel=1e-12)
    assert np.all(direct.feedforward == 0.0), "PD-only: no feedforward"


def test_the_metrics_are_the_same_on_either(runs):
    _, direct, from_bag, _ = runs
    assert run_metrics(direct, 2.0, 2) == run_metrics(from_bag, 2.0, 2)
    assert all(v == 0.0 for sigma in table2(direct, from_bag, 2.0).values() for v in sigma.values())
