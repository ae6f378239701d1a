"""Benchmark: strike planning time per candidate (median, p95), IK time and map building, against a
straight-line joint interpolation check as the baseline, in the same run.

Scenes are random table tops (boxes and cylinders) rendered by pybullet from the configured camera;
the planner sees only the capture. For every candidate that gets a plan, the baseline checks the
straight joint-space line from the start to the same stand-off configuration against the same map,
state by state at ``path_check_step_rad``: the cost of the cheapest possible "planner", and how often
it would have been enough. pybullet judges every returned path against the real geometry.

Run: .venv/bin/python benchmarks/bench_motion.py [--scenes 6] [--candidates 30]
"""

from __future__ import annotations

import argparse
import sys
import time
from collections import Counter
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent.parent / "tests"))

from motion_scenes import BulletScene, random_shapes  # noqa: E402

from caver_cli.config import load_config  # noqa: E402
from caver_cli.motion import MotionPlanner, StrikePlan  # noqa: E402
from caver_cli.motion.planner import densify  # noqa: E402


def stats(values: list[float]) -> str:
    v = np.asarray(values) * 1e3
    return f"median {np.median(v):7.1f} ms   p95 {np.percentile(v, 95):7.1f} ms   (n={len(v)})"


class Tally:
    """Timings and outcomes of one way of choosing start configurations."""

    def __init__(self) -> None:
        self.total: list[float] = []
        self.ik: list[float] = []
        self.plan: list[float] = []
        self.searched: list[float] = []
        self.failed: list[float] = []
        self.line: list[float] = []
        self.line_free = self.line_hits = self.collisions = 0
        self.reasons: Counter[str] = Counter()

    def report(self, title: str) -> None:
        print(f"  {title}: {dict(self.reasons)}")
        print(f"    plan_strike, planned candidates:       {stats(self.total)}")
        print(f"      IK + goal selection (ik_s):          {stats(self.ik)}")
        print(f"      straight line or OMPL (plan_s):      {stats(self.plan)}")
        if self.searched:
            print(f"      of which OMPL searches:              {stats(self.searched)}")
        print(f"    plan_strike, failed candidates:        {stats(self.failed)}")
        print(f"    baseline straight-line joint check:    {stats(self.line)}")
        ratio = np.median(self.total) / np.median(self.line)
        print(f"    ratio plan_strike / straight-line check (medians): {ratio:.1f}x")
        n = len(self.line)
        print(f"    straight line start -> stand-off free in the map for {self.line_free}/{n} plans, colliding "
              f"in pybullet for {self.line_hits}/{n}; planner paths colliding in pybullet: {self.collisions}/{n}")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--scenes", type=int, default=6)
    parser.add_argument("--candidates", type=int, default=30)
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args()
    cfg = load_config()
    m = cfg.motion
    maps: list[float] = []
    runs = {"from home": Tally(), "chained (each strike starts at the previous stand-off)": Tally()}
    for index in range(args.scenes):
        rng = np.random.default_rng(args.seed + index)
        scene = BulletScene(random_shapes(rng, int(rng.integers(3, 7))))
        home = scene.model.home_q
        observation = scene.capture(cfg.camera, home, rng)
        candidates = scene.candidates(observation, rng, args.candidates)
        for name, tally in runs.items():
            planner = MotionPlanner(scene.model, m, seed=args.seed + index)
            t0 = time.perf_counter()
            full = planner.environment(observation, home).scene()
            maps.append(time.perf_counter() - t0)
            start = home
            for candidate in candidates:
                t0 = time.perf_counter()
                result = planner.plan_strike(observation, candidate, start)
                elapsed = time.perf_counter() - t0
                if not isinstance(result, StrikePlan):
                    tally.reasons[result.reason] += 1
                    tally.failed.append(elapsed)
                    continue
                tally.reasons["planned"] += 1
                tally.total.append(elapsed)
                tally.ik.append(result.ik_s)
                tally.plan.append(result.plan_s)
                if result.method != "straight":
                    tally.searched.append(result.plan_s)
                tally.collisions += bool(scene.path_collisions(result.path))
                straight = densify(np.stack([start, result.goal_q]), m.path_check_step_rad)
                t0 = time.perf_counter()
                tally.line_free += full.path_is_free(straight) is None
                tally.line.append(time.perf_counter() - t0)
                tally.line_hits += bool(scene.path_collisions(straight))
                if name != "from home":
                    start = result.goal_q
        scene.close()

    print(f"motion benchmark: {args.scenes} scenes x {args.candidates} candidates, planner {m.planner}, "
          f"time limit {m.time_limit_s:g} s, 2-core VM")
    print(f"  map from capture (once per observation): {stats(maps)}")
    for name, tally in runs.items():
        tally.report(name)
    worst = max(np.median(t.total) for t in runs.values())
    print(f"  target median <= 500 ms: {'met' if worst <= 0.5 else 'NOT met'} (worst median {worst * 1e3:.0f} ms)")


if __name__ == "__main__":
    main()
