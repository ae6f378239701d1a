"""Strike planning on the kitchen scenes of the simulated robot, as the explore loop will run it.

Candidates come from the perception pipeline (simulated segmentation, open3d normals estimated from
the noisy capture), the planner sees only the capture, and the simulated robot executes every path:
its own contact check (arm, hand and tool links vs the table and the objects) must never stop it,
pybullet must find no self-contact, and the tool must end at the stand-off pointing at the target.
"""

from __future__ import annotations

from collections import Counter

import numpy as np
import pytest
from motion_scenes import panda_self_collisions, reachable

from caver_cli.config import load_config
from caver_cli.motion import FAILURE_REASONS, MotionPlanner, StrikePlan
from caver_cli.robots.panda import TOOL_LINK_INDEX

CFG = load_config()
M = CFG.motion
#: every n-th perception candidate is planned (they come 40 per object, many close together)
EVERY = 8


def _collides(world, q: np.ndarray, margin: float) -> bool:
    """pybullet's verdict on the kitchen world: arm, hand and tool vs table and objects (the base
    stands on the table), and the arm's self-contacts."""
    c = world.client
    world.set_arm(q)
    for body in (world.table, *world._bodies):
        for point in c.getClosestPoints(world.robot, body, margin):
            if not (body == world.table and point[3] == -1):
                return True
    return bool(panda_self_collisions(c, c._client, world.robot, margin, rod_link=TOOL_LINK_INDEX))


def _first_hit(world, length: float):
    """(object, part) of the first surface along the tool axis, starting just past the rod's own tip."""
    pose = world.tcp_pose()
    start = pose[:3, 3] + 0.002 * pose[:3, 2]
    body, link = world.client.rayTestBatch([start.tolist()], [(start + length * pose[:3, 2]).tolist()])[0][:2]
    placed = world.parts.get((body, link))
    return (placed.object, placed.part.name) if placed else ("table" if body == world.table else None)


@pytest.mark.slow
def test_kitchen_strikes_are_planned_executed_and_aimed():
    from caver_cli.robots.sim import SimRobot
    from caver_cli.scenes import load_environment
    from caver_cli.vision.candidates import make_candidates
    from caver_cli.vision.segment import SimSegmenter

    env = load_environment("kitchen")
    robot = SimRobot(CFG, seed=0)
    robot.connect()
    tally: Counter[str] = Counter()
    missed = []
    try:
        world = robot.world
        home = robot.model.home_q
        for index in range(len(env.scenes)):
            robot.load_scene(env, index)
            observation = robot.capture()
            rng = np.random.default_rng(index)
            candidates = make_candidates(observation, SimSegmenter().segment(observation), CFG.vision, rng)
            planner = MotionPlanner(robot.model, M, seed=index)
            for candidate in candidates[::EVERY]:
                world.set_arm(home)
                result = planner.plan_strike(observation, candidate, home)
                if not isinstance(result, StrikePlan):
                    assert result.reason in FAILURE_REASONS
                    if result.reason != "unreachable" and reachable(
                            lambda q, m: _collides(world, q, m), planner.kinematics, candidate, M, rng):
                        tally["missed"] += 1
                        missed.append((candidate.object, candidate.part, result.reason, result.message))
                    else:
                        tally["not reachable"] += 1
                    continue
                tally["planned"] += 1
                robot.execute(result.path)  # raises MotionFault on any contact with table or objects
                for q in result.path:
                    world.set_arm(q)
                    assert not panda_self_collisions(world.client, world.client._client, world.robot, 0.0,
                                                     rod_link=TOOL_LINK_INDEX)
                world.set_arm(result.goal_q)
                tcp = world.tcp_pose()
                n = candidate.normal / np.linalg.norm(candidate.normal)
                assert np.linalg.norm(tcp[:3, 3] - (candidate.point + M.standoff_m * n)) < 5e-3
                assert np.degrees(np.arccos(np.clip(tcp[:3, 2] @ -n, -1, 1))) < 1.0
                hit = _first_hit(world, M.standoff_m + CFG.sim.tool_stroke_m)
                tally["aimed"] += hit is not None and hit[0] == candidate.object
    finally:
        robot.disconnect()
    reachable_count = tally["planned"] + tally["missed"]
    assert reachable_count >= 90, tally
    assert tally["planned"] >= 0.95 * reachable_count, (tally, missed)
    # the strike axis meets the candidate's own object (estimated normals; edges may graze past)
    assert tally["aimed"] >= 0.95 * tally["planned"], tally
