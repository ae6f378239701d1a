"""Simulator latency: a full capture (render, segmentation labels, depth noise) and a strike (ray
cast, modal synthesis, microphone), against the bare pybullet getCameraImage call in the same run.

Targets (issue 5): capture <= 100 ms at 320x240, strike <= 50 ms.
"""

from __future__ import annotations

import platform
import statistics
import time

import numpy as np

from caver_cli.config import load_config
from caver_cli.robots.sim import SimRobot
from caver_cli.scenes import load_environment

REPEATS = 20


def timed(fn, repeats: int = REPEATS) -> float:
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return statistics.median(times)


def main() -> None:
    cfg = load_config()
    env = load_environment("kitchen")
    with SimRobot(cfg, seed=0) as robot:
        robot.load_scene(env, 4)  # the fullest kitchen scene: 8 objects
        world = robot.world
        cam = world.camera
        client = world.client

        def bare() -> None:
            client.getCameraImage(cam.width, cam.height, cam._view, cam._proj, renderer=client.ER_TINY_RENDERER,
                                  flags=client.ER_SEGMENTATION_MASK_OBJECT_AND_LINKINDEX)

        baseline = timed(bare)
        capture = timed(robot.capture)
        obs = robot.capture()
        # aim at the ceramic plate from its stand-off for the strike
        from caver_cli.motion.ik import ArmKinematics
        from caver_cli.motion.poses import impact_pose

        ids = [i for i, (o, _) in obs.segment_labels.items() if o == "ceramic-plate"]
        from caver_cli.vision.pointcloud import backproject

        points, _ = backproject(obs.depth, obs.intrinsics, obs.extrinsics, np.isin(obs.segmentation, ids))
        pose = impact_pose(np.median(points, axis=0), np.array([0, 0, 1.0]), cfg.motion.standoff_m, 0.0)
        q = ArmKinematics(robot.model).solve(pose, robot.model.home_q, free_roll=True, tolerance_m=5e-4,
                                            tolerance_rad=5e-3, max_iterations=300)
        world.set_arm(q)
        strike = timed(robot.strike)
        assert robot.oracle().last_strike().object == "ceramic-plate"
    print(f"machine: {platform.machine()}, python {platform.python_version()}; medians of {REPEATS}")
    print(f"  bare getCameraImage 320x240 : {baseline * 1000:7.1f} ms (baseline)")
    print(f"  capture (Observation)       : {capture * 1000:7.1f} ms  = {capture / baseline:.2f}x baseline"
          f"  (target <= 100 ms: {'met' if capture <= 0.1 else 'NOT met'})")
    print(f"  strike (0.5 s recording)    : {strike * 1000:7.1f} ms  = {strike / baseline:.2f}x baseline"
          f"  (target <= 50 ms: {'met' if strike <= 0.05 else 'NOT met'})")


if __name__ == "__main__":
    main()
