"""``MotionPlanner``: from a candidate (point, normal) to an executable joint path, or a reason why not.

One strike plan, in order (each step can end it with a :class:`PlanFailure` whose ``reason`` the
store records):

1. ``normal_out_of_range``: the tool would have to point further from straight down than
   ``max_normal_angle_deg`` (undersides, overhangs). Instant. ``faces_away``: tilted more than
   ``max_tilt_towards_robot_deg``, the tool would point back towards the robot (its horizontal heading
   more than 90 + ``max_back_heading_deg`` degrees from the direction from the robot to the point): the
   far, camera-facing side of an object, which the arm cannot get behind. Instant.
2. ``unreachable``: the stand-off is beyond the arm's reach bound for every roll. Instant.
3. ``ik_failed``: damped least-squares IK (roll free) from ``ik_seeds`` seeds (the current
   configuration, home, then random) finds no solution within the joint limits. Each distinct arm
   solution is then rotated through ``rolls`` rolls about the tool axis.
4. ``collision_at_goal``: every IK solution collides at the stand-off (map with the target's
   neighbourhood cleared) or cannot back off ``approach_m`` along the tool axis collision-free.
5. ``start_in_collision``: the current configuration collides with the map.
6. ``no_path``: OMPL finds no path (time limit) to the pre-approach poses, or the dense re-check fails.

The path is the planned transit (full map) to a pre-approach pose ``approach_m`` behind the
stand-off, then the final approach along the tool axis onto the stand-off, checked against the map
with the target's neighbourhood (``clear_radius_m``) removed: only the final approach may come near
the surface it is about to strike. The stand-off configurations are ranked by how well-conditioned
the arm is there; the best few are all roots of the search and the path ends at the first reached.

The octree is built once per observation (the explore loop plans many candidates per capture); the
robot's own points are removed at the configuration given to the first call for that observation,
which must be where the robot was when it captured.
"""

from __future__ import annotations

import math
import time
from collections import Counter
from dataclasses import dataclass
from typing import TYPE_CHECKING, Protocol

import numpy as np

from caver_cli.errors import PlanningError
from caver_cli.motion import poses
from caver_cli.motion.planner import densify

if TYPE_CHECKING:
    from caver_cli.config import MotionConfig
    from caver_cli.motion.collision import CollisionScene, EnvironmentMap
    from caver_cli.robots.base import Observation, RobotModel

#: every reason a plan can fail with (the store's ``failure`` column holds one of these)
FAILURE_REASONS = ("normal_out_of_range", "faces_away", "unreachable", "ik_failed", "collision_at_goal",
                   "start_in_collision", "no_path")
#: at most this many goal configurations (the best conditioned) are handed to the planner
_MAX_GOALS = 4
#: the final approach is IK'd at this spacing along the tool axis (joint interpolation in between)
_APPROACH_STEP_M = 0.01
#: a larger joint change between two approach waypoints means the arm would swing, not slide
_APPROACH_MAX_JOINT_STEP_RAD = 0.1
#: IK solutions closer than this (max joint difference, rad) are the same arm configuration
_DISTINCT_RAD = 0.2


class Candidate(Protocol):
    """What the explore loop proposes: a surface point and its outward normal (world frame)."""

    point: np.ndarray
    normal: np.ndarray


@dataclass(frozen=True)
class MotionPlan:
    """A collision-free joint path: ``path`` (K x n, rad) starts at the current configuration and
    ends at ``goal_q``; no joint moves more than ``path_check_step_rad`` between rows. ``method`` is
    "straight" (the direct joint-space line was free) or the OMPL planner that found it."""

    path: np.ndarray
    goal_q: np.ndarray
    plan_s: float
    method: str


@dataclass(frozen=True)
class StrikePlan(MotionPlan):
    """A path to the stand-off of a strike. ``standoff_pose`` is the TCP pose (4x4, world) at
    ``goal_q``; ``roll`` its roll about the tool axis (rad, see :func:`poses.roll_of`); rows from
    ``approach_start`` on are the final approach along the tool axis. ``ik_s`` is the time spent on
    IK and goal selection, ``plan_s`` on the path (the map of a new capture is built before both)."""

    standoff_pose: np.ndarray
    roll: float
    ik_s: float
    approach_start: int

    @property
    def tool_pose(self) -> np.ndarray:
        """The stand-off pose as (x, y, z, qx, qy, qz, qw), the store's ``tool_pose`` layout."""
        return np.concatenate([self.standoff_pose[:3, 3], _quaternion_xyzw(self.standoff_pose[:3, :3])])


@dataclass(frozen=True)
class PlanFailure:
    """Why no plan was made: ``reason`` is one of :data:`FAILURE_REASONS`, ``message`` says more."""

    reason: str
    message: str
    elapsed_s: float


@dataclass(frozen=True)
class _Goal:
    """A stand-off configuration and its final approach (waypoints from the pre-approach to ``q``)."""

    q: np.ndarray
    approach: np.ndarray
    pose: np.ndarray
    roll: float
    score: float


class MotionPlanner:
    """Plans strikes and moves for ``model`` with the ``motion:`` settings; reproducible from ``seed``."""

    def __init__(self, model: RobotModel, cfg: MotionConfig, *, seed: int) -> None:
        from caver_cli.motion.collision import Box, MapSettings, RobotGeometry
        from caver_cli.motion.ik import ArmKinematics
        from caver_cli.motion.planner import JointPlanner, PlannerSettings

        check_config(cfg)
        self.model = model
        self.cfg = cfg
        self.kinematics = ArmKinematics(model)
        self.robot = RobotGeometry(self.kinematics, model, self_padding_m=cfg.self_padding_m, seed=seed)
        self.planner = JointPlanner(self.kinematics.lower, self.kinematics.upper,
                                    PlannerSettings(cfg.planner, cfg.time_limit_s, cfg.validity_resolution,
                                                    cfg.simplify_time_s, cfg.path_check_step_rad), seed=seed)
        self.map_settings = MapSettings(cfg.octree_resolution_m, cfg.padding_m,
                                        Box(tuple(cfg.table_lower), tuple(cfg.table_upper)),
                                        cfg.table_margin_m, cfg.self_filter_m, cfg.occlusion_fill_m)
        self._rng = np.random.default_rng(seed)
        self._map_key: Observation | None = None
        self._map: EnvironmentMap | None = None

    def reseed(self, seed: int) -> None:
        """Restart the planner's random choices (IK seeds) from ``seed``: the explore loop reseeds per
        step so that a resumed run plans exactly as an uninterrupted one. (IK, goal choice and
        straight-line paths then repeat exactly; an OMPL search draws from OMPL's process-wide
        generator, which its bindings do not let us reseed, so a searched path can differ.)"""
        self._rng = np.random.default_rng(seed)

    # the environment ---------------------------------------------------------------------
    def environment(self, observation: Observation, capture_q: np.ndarray) -> EnvironmentMap:
        """The collision map of ``observation`` (built on first use, then cached)."""
        from caver_cli.motion.collision import EnvironmentMap
        from caver_cli.vision.pointcloud import backproject

        if self._map is None or self._map_key is not observation:
            points, _ = backproject(observation.depth, observation.intrinsics, observation.extrinsics)
            self._map = EnvironmentMap(self.robot, points, observation.extrinsics[:3, 3],
                                       np.asarray(capture_q, float), self.map_settings)
            self._map_key = observation
        return self._map

    # planning ----------------------------------------------------------------------------
    def plan_strike(self, observation: Observation, candidate: Candidate,
                    current_q: np.ndarray) -> StrikePlan | PlanFailure:
        """A path from ``current_q`` to the stand-off of a strike at ``candidate``, or why not."""
        t0 = time.perf_counter()
        cfg = self.cfg
        point = np.asarray(candidate.point, float).reshape(3)
        normal = poses.unit(candidate.normal)
        current_q = np.asarray(current_q, float)
        rejected = self.quick_check(candidate)
        if rejected is not None:
            return rejected
        env = self.environment(observation, current_q)  # built on the first call per capture
        t_ik = time.perf_counter()
        solutions = self._inverse_kinematics(point, normal, current_q)
        if not solutions:
            return PlanFailure("ik_failed", f"no IK solution within the joint limits from {cfg.ik_seeds} seeds",
                               time.perf_counter() - t0)
        cleared = env.scene(point, cfg.clear_radius_m)
        full = env.scene()
        goals, blocked = self._goals(solutions, cleared, full)
        ik_s = time.perf_counter() - t_ik
        if not goals:
            return PlanFailure("collision_at_goal", f"all {len(solutions)} IK solutions collide at or on the "
                               f"approach to the stand-off ({blocked})", ik_s)
        if not full.is_free(current_q):
            return PlanFailure("start_in_collision", _collision_text(full, current_q), ik_s)
        t1 = time.perf_counter()
        try:
            transit = self.planner.plan(current_q, [g.approach[0] for g in goals], full.is_free)
        except PlanningError as exc:
            return PlanFailure(exc.reason, exc.message, time.perf_counter() - t0)
        goal = goals[transit.goal_index]
        path = np.concatenate([transit.path, densify(goal.approach, cfg.path_check_step_rad)[1:]])
        return StrikePlan(path=path, goal_q=goal.q, plan_s=time.perf_counter() - t1, method=transit.method,
                          standoff_pose=goal.pose, roll=goal.roll, ik_s=ik_s,
                          approach_start=len(transit.path) - 1)

    def quick_check(self, candidate: Candidate) -> PlanFailure | None:
        """The instant rejections of :meth:`plan_strike` (no IK, no map, well under a millisecond): the
        tool would point too far from straight down, or back towards the robot from beyond the point
        (the far side of an object, facing the camera), or the stand-off is beyond the arm's reach.
        The explore loop drops such candidates before choosing: they are not hitting locations."""
        t0 = time.perf_counter()
        cfg = self.cfg
        point = np.asarray(candidate.point, float).reshape(3)
        normal = poses.unit(candidate.normal)
        angle = poses.tool_angle_from_down_deg(normal)
        if angle > cfg.max_normal_angle_deg:
            return PlanFailure("normal_out_of_range", f"the tool would point {angle:.0f} deg from straight "
                               f"down (limit {cfg.max_normal_angle_deg:g})", time.perf_counter() - t0)
        heading = poses.heading_from_robot_deg(normal, point, self.model.base_pose[:3, 3])
        if angle > cfg.max_tilt_towards_robot_deg and heading > 90.0 + cfg.max_back_heading_deg:
            return PlanFailure("faces_away", f"the tool would point back towards the robot ({heading:.0f} deg from "
                               f"the outward direction, tilted {angle:.0f} deg)", time.perf_counter() - t0)
        first_pose = poses.impact_pose(point, normal, cfg.standoff_m, 0.0)
        if not self.kinematics.within_reach(first_pose):
            return PlanFailure("unreachable", f"the stand-off at {np.round(first_pose[:3, 3], 3).tolist()} is "
                               "beyond the arm's reach", time.perf_counter() - t0)
        return None

    def plan_to(self, q_goal: np.ndarray, observation: Observation,
                current_q: np.ndarray) -> MotionPlan | PlanFailure:
        """A path from ``current_q`` to ``q_goal`` (e.g. home) in the map of ``observation``, or why not."""
        t0 = time.perf_counter()
        q_goal = np.asarray(q_goal, float)
        current_q = np.asarray(current_q, float)
        full = self.environment(observation, current_q).scene()
        if not full.is_free(q_goal):
            return PlanFailure("collision_at_goal", _collision_text(full, q_goal), time.perf_counter() - t0)
        if not full.is_free(current_q):
            return PlanFailure("start_in_collision", _collision_text(full, current_q), time.perf_counter() - t0)
        try:
            transit = self.planner.plan(current_q, [q_goal], full.is_free)
        except PlanningError as exc:
            return PlanFailure(exc.reason, exc.message, time.perf_counter() - t0)
        return MotionPlan(path=transit.path, goal_q=q_goal, plan_s=time.perf_counter() - t0, method=transit.method)

    # steps -------------------------------------------------------------------------------
    def _inverse_kinematics(self, point: np.ndarray, normal: np.ndarray,
                            current_q: np.ndarray) -> list[tuple[np.ndarray, float]]:
        """(q, roll) IK solutions of the stand-off: distinct arm configurations from the seeds
        (roll free), each turned through the configured rolls about the tool axis.

        A roll variant starts from its arm configuration with the last joint turned by the roll:
        exact when the TCP lies on the last joint's axis (the Panda's does), a close seed otherwise.
        Rolls the last joint cannot reach within its limits are left out."""
        cfg = self.cfg
        kin = self.kinematics
        tol = {"tolerance_m": cfg.ik_tolerance_m, "tolerance_rad": cfg.ik_tolerance_rad,
               "max_iterations": cfg.ik_max_iterations}
        axis_pose = poses.impact_pose(point, normal, cfg.standoff_m, 0.0)
        seeds = [current_q, np.asarray(self.model.home_q, float)]
        seeds += list(self._rng.uniform(kin.lower, kin.upper, (max(cfg.ik_seeds - 2, 0), kin.nq)))
        branches: list[np.ndarray] = []
        for seed in seeds[:cfg.ik_seeds]:
            q = kin.solve(axis_pose, seed, free_roll=True, **tol)
            if q is not None and all(np.max(np.abs(q - b)) > _DISTINCT_RAD for b in branches):
                branches.append(q)
        solutions = []
        for branch in branches:
            natural = poses.roll_of(kin.tcp_pose(branch))
            for delta in poses.roll_angles(cfg.rolls):
                if delta == 0.0:
                    solutions.append((branch, natural))
                    continue
                roll = natural + delta
                seed = branch.copy()
                seed[-1] = _wrap_into(branch[-1] + delta, kin.lower[-1], kin.upper[-1])
                if math.isnan(seed[-1]):
                    continue  # the last joint cannot turn that far
                q = kin.solve(poses.impact_pose(point, normal, cfg.standoff_m, roll), seed, free_roll=False, **tol)
                if q is not None:
                    solutions.append((q, math.remainder(roll, 2 * math.pi)))
        return solutions

    def _goals(self, solutions: list[tuple[np.ndarray, float]], cleared: CollisionScene,
               full: CollisionScene) -> tuple[list[_Goal], str]:
        """The solutions whose stand-off is free (cleared map) and whose pre-approach pose, IK'd from
        them, is free (full map) with a free approach (cleared map), best conditioned first."""
        kin = self.kinematics
        ranked = sorted(solutions, key=lambda s: -kin.conditioning(s[0]))
        goals: list[_Goal] = []
        blocked: Counter[str] = Counter()
        for q, roll in ranked:
            if not cleared.is_free(q):
                blocked.update("-".join(pair) for pair in cleared.collisions(q))
                continue
            pose = kin.tcp_pose(q)
            approach, why = self._approach(q, pose, cleared, full)
            if approach is None:
                blocked[why] += 1
                continue
            goals.append(_Goal(q=q, approach=approach, pose=pose, roll=roll, score=kin.conditioning(q)))
            if len(goals) == _MAX_GOALS:
                break
        text = ", ".join(f"{name} x{n}" for name, n in blocked.most_common(3))
        return goals, text


    def _approach(self, q: np.ndarray, pose: np.ndarray, cleared: CollisionScene,
                  full: CollisionScene) -> tuple[np.ndarray | None, str]:
        """The final approach onto the stand-off ``q``: joint waypoints (first the pre-approach
        configuration ``approach_m`` back along the tool axis, free in the full map; last ``q``)
        whose tool tip moves straight along the axis, free in the cleared map; or (None, why).

        The waypoints are IK solutions every ``_APPROACH_STEP_M`` along the line, each seeded with
        the next, so the tip stays on the axis. At the edge of the workspace the full retreat may be
        out of reach: half of it is tried, then none (``q`` alone, which must be free in the full map).
        """
        cfg = self.cfg
        tol = {"tolerance_m": cfg.ik_tolerance_m, "tolerance_rad": cfg.ik_tolerance_rad,
               "max_iterations": cfg.ik_max_iterations}
        why = "no IK for the pre-approach pose"
        for distance in (cfg.approach_m, cfg.approach_m / 2, 0.0):
            if distance == 0.0:
                return (q[None], "") if full.is_free(q) else (None, why)
            steps = max(1, math.ceil(distance / _APPROACH_STEP_M))
            waypoints = [q]
            for k in range(1, steps + 1):
                nxt = self.kinematics.solve(poses.retreat(pose, distance * k / steps), waypoints[-1],
                                            free_roll=False, **tol)
                if nxt is None or np.max(np.abs(nxt - waypoints[-1])) > _APPROACH_MAX_JOINT_STEP_RAD:
                    break  # no solution, or one that swings the arm (near a limit or singularity)
                waypoints.append(nxt)
            if len(waypoints) <= steps:
                continue
            if not full.is_free(waypoints[-1]):
                pairs = full.collisions(waypoints[-1])
                why = "-".join(pairs[0]) if pairs else "pre-approach"
                continue
            approach = np.array(waypoints[::-1])
            if cleared.path_is_free(densify(approach, cfg.path_check_step_rad)) is None:
                return approach, ""
            why = "approach"
        return None, why


def check_config(cfg: MotionConfig) -> None:
    """Raise a ConfigError naming the first ``motion:`` value that cannot work."""
    from caver_cli.errors import ConfigError

    positive = ("standoff_m", "ik_tolerance_m", "ik_tolerance_rad", "time_limit_s", "validity_resolution",
                "octree_resolution_m", "path_check_step_rad", "rolls", "ik_seeds", "ik_max_iterations")
    non_negative = ("padding_m", "self_padding_m", "clear_radius_m", "approach_m", "simplify_time_s",
                    "table_margin_m", "self_filter_m", "occlusion_fill_m")
    for key in positive:
        if not getattr(cfg, key) > 0:
            raise ConfigError(f"motion.{key} must be positive, got {getattr(cfg, key)!r}",
                              f"Set it in your config (default.yaml: see motion.{key})")
    for key in non_negative:
        if not getattr(cfg, key) >= 0:
            raise ConfigError(f"motion.{key} must not be negative, got {getattr(cfg, key)!r}",
                              f"Set it in your config (default.yaml: see motion.{key})")
    if not 0 < cfg.max_normal_angle_deg <= 180:
        raise ConfigError(f"motion.max_normal_angle_deg must be in (0, 180], got {cfg.max_normal_angle_deg!r}",
                          "Angles are degrees from straight down: 90 allows vertical faces")
    if not all(lo < hi for lo, hi in zip(cfg.table_lower, cfg.table_upper)):
        raise ConfigError(f"motion.table_lower {list(cfg.table_lower)} must be below motion.table_upper "
                          f"{list(cfg.table_upper)} on every axis", "They are the table box's min and max corners")
    if cfg.validity_resolution >= 0.5:
        raise ConfigError(f"motion.validity_resolution {cfg.validity_resolution!r} is a fraction of the joint "
                          "space's extent and far too coarse", "Use about 0.003 (0.04 rad on the Panda)")


def _wrap_into(angle: float, lower: float, upper: float) -> float:
    """``angle`` shifted by whole turns into [lower, upper], or NaN when no turn fits."""
    for turns in (0, -1, 1, -2, 2):
        shifted = angle + turns * 2 * math.pi
        if lower <= shifted <= upper:
            return shifted
    return math.nan


def _collision_text(scene: CollisionScene, q: np.ndarray) -> str:
    pairs = scene.collisions(q)
    return "collides: " + ", ".join("-".join(p) for p in pairs[:3]) if pairs else "collides"


def _quaternion_xyzw(rotation: np.ndarray) -> np.ndarray:
    """Unit quaternion (x, y, z, w) of a rotation matrix."""
    from scipy.spatial.transform import Rotation

    return Rotation.from_matrix(rotation).as_quat()
