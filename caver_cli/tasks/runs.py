"""Many explorations at once, each in its own worker process, each an ordinary store on disk.

Used by ``caver evaluate-mcd --runs N`` (and ``classify``/``imitate`` when they need explorations):
stores that already exist are resumed (a finished one returns at once), so an interrupted batch is
continued by running the same command again.
"""

from __future__ import annotations

import os
from collections.abc import Callable
from concurrent.futures import ProcessPoolExecutor, as_completed
from pathlib import Path
from typing import TYPE_CHECKING, Any

_THREAD_VARIABLES = ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS")

if TYPE_CHECKING:
    from caver_cli.config import CaverConfig
    from caver_cli.explore.loop import ExploreOptions


def _worker(config: dict[str, Any], options: ExploreOptions) -> dict[str, Any]:
    from caver_cli.config import config_from_dict
    from caver_cli.explore.loop import run_exploration

    summary = run_exploration(config_from_dict(config), options)
    return {"store": summary.store, "complete": summary.complete, "strategy": summary.strategy,
            "seed": summary.seed}


def _die_with_parent() -> None:
    """Worker initialiser: on Linux, the kernel ends the worker when the ``caver`` that started it dies
    (kill -9 included), instead of leaving it exploring, then idle, with no one to collect its result.
    What it committed stays in its store, and the same command resumes it."""
    import ctypes
    import signal
    import sys

    if sys.platform.startswith("linux"):
        pr_set_pdeathsig = 1
        ctypes.CDLL(None, use_errno=True).prctl(pr_set_pdeathsig, signal.SIGKILL)


def run_many(config: CaverConfig, runs: list[ExploreOptions], *, workers: int | None = None,
             on_done: Callable[[dict[str, Any]], None] | None = None) -> list[Path]:
    """Run (or resume) every exploration; returns their store paths in the order given."""
    import multiprocessing

    workers = max(1, min(workers or os.cpu_count() or 1, len(runs)))
    data = config.to_dict()
    if workers == 1:
        for options in runs:
            result = _worker(data, options)
            if on_done:
                on_done(result)
        return [o.store for o in runs]
    # each worker gets its share of the cores: oversubscribed torch and BLAS threads spin-wait and
    # run several times slower than one thread each (vision.threads does not decide the samples)
    share = max(1, (os.cpu_count() or 1) // workers)
    data["vision"]["threads"] = share
    context = multiprocessing.get_context("spawn")  # torch and pybullet do not survive fork
    saved = {k: os.environ.get(k) for k in _THREAD_VARIABLES}
    os.environ.update(dict.fromkeys(_THREAD_VARIABLES, str(share)))  # inherited by the spawned workers
    try:
        with ProcessPoolExecutor(max_workers=workers, mp_context=context, initializer=_die_with_parent) as pool:
            futures = [pool.submit(_worker, data, options) for options in runs]
            for future in as_completed(futures):
                result = future.result()
                if on_done:
                    on_done(result)
    finally:
        for key, value in saved.items():
            if value is None:
                os.environ.pop(key, None)
            else:
                os.environ[key] = value
    return [o.store for o in runs]
