"""Many independent tasks (designs, Monte Carlo samples) on the local cores or a Dask cluster,
resumable.

:func:`run_tasks` runs ``function(task)`` for every task not yet in ``journal`` (a JSON-lines
file, one finished row per line, flushed and fsynced as each row arrives), so a sweep killed at
any point resumes where it stopped: finished rows are read back and not redone. A task that
raises is recorded as failed with its reason, and the rest go on. Executors:

- ``workers`` = 1: in this process (what the tests and a debugger want);
- ``workers`` > 1 (default: the machine's cores): a process pool (``spawn``: each worker imports
  the stack afresh; the compiled kernels load from numba's cache);
- ``dask``: the address of an existing Dask distributed scheduler (``tcp://127.0.0.1:8786``), the
  same function and tasks submitted there.

A row depends only on its task (every random draw is seeded from the task), so the rows are the
same whatever the executor and however the work was split or resumed; :func:`run_tasks` returns
them in the tasks' order. Progress (done / total, rate, ETA) goes to stderr through tqdm.
"""

from __future__ import annotations

import concurrent.futures
import json
import multiprocessing
import os
import pathlib
import traceback
from collections.abc import Callable, Sequence

from tqdm import tqdm


def read_journal(path: pathlib.Path) -> dict[str, dict]:
    """The finished rows of a journal by key; a last line cut off by a kill is ignored."""
    rows: dict[str, dict] = {}
    if not path.exists():
        return rows
    for line in path.read_text().splitlines():
        try:
            row = json.loads(line)
        except json.JSONDecodeError:
            continue      # the line being written when the process died
        if isinstance(row, dict) and "key" in row:
            rows[row["key"]] = row
    return rows


def _guarded(function: Callable[[dict], dict], key: str, task: dict) -> dict:
    try:
        row = function(task)
        return {"key": key, "status": "ok", **row}
    except Exception as err:  # noqa: BLE001  (a failed design or sample is a result, not a crash)
        reason = f"{type(err).__name__}: {err}"
        return {"key": key, "status": "failed", "reason": reason,
                "traceback": traceback.format_exc(limit=4)}


def run_tasks(function: Callable[[dict], dict], tasks: Sequence[tuple[str, dict]], journal: pathlib.Path,
              workers: int | None = None, dask: str | None = None, label: str = "tasks") -> list[dict]:
    """Rows of ``function(task)`` for ``tasks`` (``(key, task)`` pairs, keys unique), in order.

    ``function`` must be importable by name (a module-level function) for the pool and Dask.
    """
    keys = [k for k, _ in tasks]
    if len(set(keys)) != len(keys):
        raise ValueError(f"{label}: task keys are not unique")
    journal.parent.mkdir(parents=True, exist_ok=True)
    done = read_journal(journal)
    todo = [(k, t) for k, t in tasks if k not in done]
    workers = workers or os.cpu_count() or 1
    bar = tqdm(total=len(tasks), initial=len(tasks) - len(todo), desc=label, unit="task", dynamic_ncols=True,
               disable=None)
    with journal.open("a") as out:
        def keep(row: dict) -> None:
            out.write(json.dumps(row, default=_jsonable) + "\n")
            out.flush()
            os.fsync(out.fileno())
            done[row["key"]] = row
            bar.update(1)

        if not todo:
            pass
        elif dask:
            from distributed import Client, as_completed  # noqa: PLC0415

            with Client(dask, timeout="30s") as client:
                announce_workers(client, dask, label)
                futures = [client.submit(_guarded, function, k, t, key=f"{label}-{k}", pure=False) for k, t in todo]
                for future in as_completed(futures):
                    keep(future.result())
        elif workers == 1 or len(todo) == 1:
            for k, t in todo:
                keep(_guarded(function, k, t))
        else:
            context = multiprocessing.get_context("spawn")
            with concurrent.futures.ProcessPoolExecutor(max_workers=min(workers, len(todo)), mp_context=context) as pool:
                futures = [pool.submit(_guarded, function, k, t) for k, t in todo]
                for future in concurrent.futures.as_completed(futures):
                    keep(future.result())
    bar.close()
    return [done[k] for k in keys]


def announce_workers(client, address: str, label: str, wait: float = 5.0, say=print) -> int:
    """Says how many workers the scheduler at ``address`` has; with none, says that the tasks wait
    for one, and again every ``wait`` s until one comes (a scheduler without workers runs
    nothing, silently). Returns the count it found last."""
    def count() -> int:
        return len(client.scheduler_info(n_workers=-1).get("workers", {}))

    found = count()
    say(f"{label}: the Dask scheduler at {address} has {found} worker(s)", flush=True)
    while found == 0:
        say(f"{label}: waiting for a worker to join {address} (start one with `dask worker {address}`)", flush=True)
        try:
            client.wait_for_workers(1, timeout=wait)
        except TimeoutError:
            continue
        found = count()
        say(f"{label}: {found} worker(s) joined", flush=True)
    return found


def _jsonable(value):
    try:
        import numpy as np  # noqa: PLC0415

        if isinstance(value, np.generic):
            return value.item()
        if isinstance(value, np.ndarray):
            return value.tolist()
    except ImportError:   # pragma: no cover
        pass
    raise TypeError(f"not JSON serializable: {type(value).__name__}")
