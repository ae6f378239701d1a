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

if TYPE_CHECKING:
    from caver_cli.config import CaverConfig
    from caver_cli.explore.loop import ExploreOptions


def _worker(config: dict[str, Any], options: ExploreOptions) -> dict[str, Any]:
    from caver_cli.config import config_from_dict
    from caver_cli.explore.loop import run_exploration

    summary = run_exploration(config_from_dict(config), options)
    return {"store": summary.store, "complete": summary.complete, "strategy": summary.strategy,
            "seed": summary.seed}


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
    context = multiprocessing.get_context("spawn")  # torch and pybullet do not survive fork
    with ProcessPoolExecutor(max_workers=workers, mp_context=context) as pool:
        futures = [pool.submit(_worker, data, options) for options in runs]
        for future in as_completed(futures):
            result = future.result()
            if on_done:
                on_done(result)
    return [o.store for o in runs]
