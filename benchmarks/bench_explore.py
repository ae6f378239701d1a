"""A full kitchen exploration (5 scenes x 20 successful samples), time per successful sample split by
stage, against the bare simulator in the same run (a capture per scene and a strike per sample, no
perception, selection or planning) and against the paper's physical robot (52.9 s per sample).

Target (issue 8): <= 1 s per successful sample end to end on this 2-core machine, >= 50x the paper.
"""

from __future__ import annotations

import platform
import tempfile
import time
from pathlib import Path

import numpy as np

from caver_cli.config import load_config
from caver_cli.explore.loop import ExploreOptions, run_exploration
from caver_cli.robots.sim import SimRobot
from caver_cli.scenes import load_environment
from caver_cli.store import STAGES, SampleStore

PAPER_S_PER_SAMPLE = 52.9
BUDGET = 20


def bare_simulator(config) -> float:
    """Seconds per sample of the simulator alone: one capture per scene, one strike per sample."""
    env = load_environment("kitchen")
    t0 = time.perf_counter()
    with SimRobot(config, seed=0) as robot:
        for index in range(len(env.scenes)):
            robot.load_scene(env, index)
            robot.capture()
            for _ in range(BUDGET):
                robot.strike()
    return (time.perf_counter() - t0) / (BUDGET * len(env.scenes))


def main() -> None:
    config = load_config()
    with tempfile.TemporaryDirectory() as tmp:
        store = Path(tmp) / "store.h5"
        t0 = time.perf_counter()
        summary = run_exploration(config, ExploreOptions(scene="kitchen", strategy="curious", seed=0, store=store,
                                                         budget=BUDGET))
        wall = time.perf_counter() - t0
        with SampleStore.open(store) as s:
            ok = s.column("ok")
            timing = s.column("timing")
            attempts = len(ok)
    bare = bare_simulator(config)
    n = int(ok.sum())
    per_sample = wall / n
    print(f"machine: {platform.machine()}, python {platform.python_version()}, 2 cores")
    print(f"kitchen, curious, {len(summary.scenes)} scenes x {BUDGET}: {n} successful samples, {attempts - n} failed "
          f"attempts ({', '.join(f'{k} {v}' for k, v in sorted(summary.failures.items()))})")
    print(f"  end to end (start-up included)   : {per_sample:6.3f} s per successful sample, {wall:.1f} s in all")
    for i, stage in enumerate(STAGES):
        print(f"    {stage:<12}: {timing[:, i].sum() / n:6.3f} s per sample ({timing[:, i].sum() / wall:5.1%})")
    print(f"  bare simulator (capture + strike): {bare:6.3f} s per sample  ->  the loop costs {per_sample / bare:.1f}x "
          "the simulator alone")
    speedup = PAPER_S_PER_SAMPLE / per_sample
    print(f"  paper's physical robot           : {PAPER_S_PER_SAMPLE:6.1f} s per sample  ->  {speedup:.0f}x faster "
          f"(target >= 50x, <= 1 s: {'met' if per_sample <= 1.0 else 'NOT met'})")
    assert np.isfinite(per_sample)


if __name__ == "__main__":
    main()
