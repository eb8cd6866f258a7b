"""Reading a study's bag: the run's samples as columns (biobiped_data.columns) against rosbags'
message-by-message deserializer, on the same bag in the same run.

    scripts/run.sh python bench/bags.py [--cycles 10] [--rounds 3]

The bag: the 2 Hz open-loop excitation in process (no ROS), the study's topics and sizes.
"""

from __future__ import annotations

import argparse
import pathlib
import statistics
import tempfile
import time

from biobiped_bringup.configs import controller_config
from biobiped_bringup.pipeline import run_in_process
from biobiped_data.runs import load_run, load_run_messages
from biobiped_model.config import load_plant_config
from biobiped_planning.excitation import excitation


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--cycles", type=int, default=10)
    parser.add_argument("--rounds", type=int, default=3)
    args = parser.parse_args()
    config = load_plant_config()
    with tempfile.TemporaryDirectory() as tmp:
        bag = pathlib.Path(tmp) / "bag"
        periods = int(args.cycles / 2.0 / config.simulation.control_period)
        run_in_process(config, excitation(config, 2.0, args.cycles), controller_config(None, "pd", []), periods,
                       bag, "bench")
        fast, slow = [], []
        for _ in range(args.rounds):
            for reader, times in ((load_run, fast), (load_run_messages, slow)):
                start = time.perf_counter()
                reader(bag)
                times.append(time.perf_counter() - start)
    f, s = statistics.median(fast), statistics.median(slow)
    print(f"load_run of a {args.cycles}-cycle bag ({periods + 1} periods): columns {f:.2f} s, "
          f"rosbags message by message {s:.2f} s (medians of {args.rounds}); ratio {s / f:.1f}x")


if __name__ == "__main__":
    main()
