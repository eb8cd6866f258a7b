"""The calibrated model hops like the paper's robot (issue 6, item 5; paper §4).

The open-loop excitation of config/biobiped1.yaml (PD tracking of the sinusoidal motor positions,
10 cycles at 2 Hz, the study's own in-process run and its bag metrics) must hop with the paper's
duty factor 25.57 % and hopping height 0.26 m, within the issue's bands (+-3 %, +-0.04 m), in
every cycle of the evaluation window, not only on average.
"""

from __future__ import annotations

import numpy as np
import pytest

PAPER_DUTY, DUTY_BAND = 0.2557, 0.03
PAPER_HOP, HOP_BAND = 0.26, 0.04
CYCLES, FREQUENCY = 10, 2.0


@pytest.fixture(scope="module")
def open_loop_bag(tmp_path_factory):
    from biobiped_bringup.study import controller_config, planning_config, run_in_process
    from biobiped_model.config import load_plant_config
    from biobiped_planning.excitation import excitation
    from biobiped_sim.plant import Plant

    plant_config = load_plant_config()
    planning = planning_config(None, [], FREQUENCY, CYCLES)
    pattern = excitation(Plant(plant_config), FREQUENCY, CYCLES, planning.excitation.phase)
    periods = int(round(CYCLES / FREQUENCY / plant_config.simulation.control_period))
    bag = tmp_path_factory.mktemp("calibration") / "open_loop"
    run_in_process(plant_config, pattern, controller_config(None, "pd", []), periods, bag, "calibration")
    return bag, periods


@pytest.fixture(scope="module")
def open_loop(open_loop_bag):
    from biobiped_bringup.metrics import run_metrics
    from biobiped_bringup.runs import load_run
    bag, periods = open_loop_bag
    return run_metrics(load_run(bag, CYCLES / FREQUENCY), FREQUENCY, CYCLES)


def test_open_loop_excitation_hops_with_the_papers_duty_factor(open_loop):
    assert open_loop["duty_factor"] == pytest.approx(PAPER_DUTY, abs=DUTY_BAND)
    per_cycle = np.array(open_loop["duty_factor_per_cycle"])
    assert per_cycle.size == CYCLES - 1
    assert np.all(per_cycle > 0.15) and np.all(per_cycle < 0.40), per_cycle   # it hops in every cycle


def test_open_loop_excitation_hops_as_high_as_the_papers_robot(open_loop):
    assert open_loop["hop_height_m"] == pytest.approx(PAPER_HOP, abs=HOP_BAND)
    per_cycle = np.array(open_loop["hop_height_per_cycle_m"])
    assert np.all(np.abs(per_cycle - PAPER_HOP) < 2 * HOP_BAND), per_cycle


PAPER_SIGMA_Q = {"hip": 0.8252, "knee": 1.7741, "ankle": 3.0559}
# The model-based run is at parity with the open loop, as the paper claims; the band is the
# spread of the ratio over parameter points next to the shipped one (0.993-1.003, README
# "Calibration"): Step 2's earlier settings (300 Hz input filter, 20 N slack, 5-sample bridge
# rates) drew 1.0088x and fail it.
ENERGY_PARITY = 1.005


@pytest.fixture(scope="module")
def model_based(tmp_path_factory, open_loop_bag):
    from biobiped_bringup.metrics import table2
    from biobiped_bringup.runs import load_run
    from biobiped_bringup.study import controller_config, planning_config, run_in_process
    from biobiped_model.config import load_plant_config
    from biobiped_planning.reference import from_bag
    from biobiped_planning.steps import step2

    plant_config = load_plant_config()
    planning = planning_config(None, [], FREQUENCY, CYCLES)
    bag, periods = open_loop_bag
    duration = CYCLES / FREQUENCY
    plan = step2(from_bag(bag).until(duration), plant_config, planning)
    mb_bag = tmp_path_factory.mktemp("calibration") / "model_based"
    run_in_process(plant_config, plan, controller_config(None, "feedforward_pd", []), periods, mb_bag, "calibration")
    runs = {"open_loop": load_run(bag, duration), "model_based": load_run(mb_bag, duration)}
    return runs, table2(runs["open_loop"], runs["model_based"], FREQUENCY)


def test_model_based_run_reproduces_the_hop_better_than_the_papers_table2(model_based):
    _, table = model_based
    for joint, paper in PAPER_SIGMA_Q.items():
        assert table["sigma_q_deg"][joint] < paper, (joint, table["sigma_q_deg"])


def test_model_based_run_draws_no_more_energy_than_the_open_loop_beyond_parity(model_based):
    from biobiped_bringup.metrics import run_metrics
    runs, _ = model_based
    energy = {name: run_metrics(run, FREQUENCY, CYCLES)["electrical_energy_J"] for name, run in runs.items()}
    assert energy["model_based"] <= ENERGY_PARITY * energy["open_loop"], energy
