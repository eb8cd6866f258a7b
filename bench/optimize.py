"""Design optimization throughput (``biobiped optimize``'s search), all measured in this run.

    scripts/run.sh python bench/optimize.py [--trials N]

- N Step-2 evaluations (default 200) of the default design space (config/design_space.yaml) on
  the nominal open-loop motion through the Optuna study in SQLite, one worker in this process:
  the wall time, and per trial the evaluation itself against the study's own cost (sampling,
  storage);
- the same N with two worker processes on one study, against one worker process: the ratio of
  the wall times (the workers' start-up, ~3 s of imports and compiled kernels, included) and of
  the steady throughputs (trials finished per second between the 10th and the 90th percentile of
  the finishing times, the start-up excluded);
- the baseline: the N evaluations alone, no study (the same candidates, read back from the study).
"""

from __future__ import annotations

import argparse
import os
import pathlib
import tempfile
import time

from biobiped_bringup.configs import planning_config
from biobiped_design import optimize, sweep
from biobiped_design.space import load_space
from biobiped_model.config import load_plant_config
from biobiped_ros.domains import private_domain

REPO = pathlib.Path(__file__).resolve().parents[1]


def main() -> None:
    os.environ["ROS_DOMAIN_ID"] = str(private_domain())      # not the workspace's (biobiped_ros.domains)
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--trials", type=int, default=200)
    args = parser.parse_args()
    n = args.trials
    base = load_plant_config(None, [])
    planning = planning_config(None, [], 2.0, 10)
    space = load_space(REPO / "config" / "design_space.yaml", REPO / "config" / "motors.yaml").bind(base)
    reference = sweep.nominal_reference(base, planning, 2.0, 10)
    evaluate = optimize.DesignEvaluator(space, base, planning, reference)
    nominal = space.nominal(base)
    evaluate(nominal)                                      # compiled kernels loaded, caches warm
    results = {}
    with tempfile.TemporaryDirectory() as tmp:
        tmp = pathlib.Path(tmp)
        for label, workers in (("in process", 1), ("1 worker", -1), ("2 workers", 2)):
            db = tmp / f"{label.replace(' ', '_')}.db"
            start = time.perf_counter()
            if workers == -1:       # one worker process: the pool's path, for the ratio with two
                optimize.create(db, space, nominal)
                import concurrent.futures  # noqa: PLC0415
                import multiprocessing  # noqa: PLC0415

                with concurrent.futures.ProcessPoolExecutor(1, mp_context=multiprocessing.get_context("spawn")) as pool:
                    pool.submit(optimize._work_task, (db, space, evaluate, n, 1)).result()
                study = optimize._optuna().load_study(study_name=optimize.STUDY, storage=optimize.storage(db))
            else:
                study = optimize.run_study(db, space, evaluate, n, workers, seed=1, nominal=nominal, progress=False)
            results[label] = (time.perf_counter() - start, optimize.done(study), study)
        # the baseline: the in-process study's candidates evaluated again, without the study
        trials = [t for t in results["in process"][2].trials if t.params]
        start = time.perf_counter()
        for t in trials:
            evaluate(optimize.decode(space, t.params))
        bare = time.perf_counter() - start
    def steady(study) -> float:
        ends = sorted(t.datetime_complete.timestamp() for t in study.trials if t.datetime_complete is not None)
        a, b = int(0.1 * len(ends)), int(0.9 * len(ends))
        return (b - a) / (ends[b] - ends[a])

    print(f"{n} candidates of {len(space.parameters)} parameters (config/design_space.yaml), Step 2 each")
    for label, (seconds, count, study) in results.items():
        print(f"  {label:>10}: {seconds:7.1f} s for {count} trials = {count / seconds:5.2f} trials/s "
              f"(steady {steady(study):5.2f} trials/s)")
    print(f"  evaluations alone (no study): {bare:.1f} s for {len(trials)} = {len(trials) / bare:.2f} /s; "
          f"the study's own share of the in-process run {100 * (1 - bare / results['in process'][0]):.0f} %")
    one, two = (results[k][1] / results[k][0] for k in ("1 worker", "2 workers"))
    print(f"throughput, 2 workers / 1 worker (both processes): {two / one:.2f}x with the start-up, "
          f"{steady(results['2 workers'][2]) / steady(results['1 worker'][2]):.2f}x steady; "
          f"2 workers / in process: {two / (results['in process'][1] / results['in process'][0]):.2f}x")


if __name__ == "__main__":
    main()
