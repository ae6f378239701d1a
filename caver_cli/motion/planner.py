"""Joint-space path planning with OMPL 2 (RRTConnect or RRT), simplification and a dense re-check.

OMPL 2.0.1's nanobind bindings (not the 1.x Python API): a ``RealVectorStateSpace`` over the joint
limits, a plain Python callable as the state validity checker, every goal configuration the IK
found as a root of the search, ``SimpleSetup.solve`` under a time limit. The validity
checking resolution is a fraction of the space's extent (13.4 rad for the Panda), so it is kept
small, and the final path is interpolated and re-checked state by state.

OMPL seeds all its random generators from one process-wide seed that can only be set before the
first one is created: the first planner built in a process sets it, so a run is reproducible from
its seed when it starts in a fresh process.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Literal

import numpy as np

from caver_cli.errors import PlanningError

_OMPL_SEEDED: list[int] = []
#: joint readings this far outside the limits are clipped in (encoder noise), further is an error
_LIMIT_SLACK_RAD = 1e-3


@dataclass(frozen=True)
class PlannerSettings:
    """The OMPL settings (from ``MotionConfig``)."""

    algorithm: Literal["RRTConnect", "RRT"]
    time_limit_s: float
    validity_resolution: float
    simplify_time_s: float
    path_step_rad: float


def seed_ompl(seed: int) -> None:
    """Seed OMPL's process-wide generator once (later calls cannot change it: OMPL forbids it)."""
    from ompl import util as ou

    if not _OMPL_SEEDED:
        ou.setLogLevel(ou.LOG_WARN)
        ou.RNG.setSeed(int(seed) % 2_000_000_000 + 1)
        _OMPL_SEEDED.append(int(seed))


@dataclass(frozen=True)
class JointPath:
    """A planned path (K x n, no joint moving more than ``path_step_rad`` between rows) ending at
    goal number ``goal_index``; ``method`` is "straight" (the direct line was free) or the planner."""

    path: np.ndarray
    goal_index: int
    method: str


def densify(waypoints: np.ndarray, step_rad: float) -> np.ndarray:
    """``waypoints`` (K x n) linearly interpolated so that no joint moves more than ``step_rad``
    between consecutive rows; the waypoints themselves are kept."""
    waypoints = np.asarray(waypoints, float)
    rows = [waypoints[:1]]
    for a, b in zip(waypoints[:-1], waypoints[1:]):
        n = max(1, int(np.ceil(np.max(np.abs(b - a)) / step_rad - 1e-9)))
        t = np.arange(1, n)[:, None] / n
        rows.extend([a + t * (b - a), b[None]])
    return np.concatenate(rows)


class JointPlanner:
    """Plans collision-free joint paths between configurations within ``lower``..``upper``."""

    def __init__(self, lower: np.ndarray, upper: np.ndarray, settings: PlannerSettings, *, seed: int) -> None:
        from ompl import base as ob

        seed_ompl(seed)
        self.settings = settings
        self.lower = np.asarray(lower, float)
        self.upper = np.asarray(upper, float)
        self.dof = len(self.lower)
        self.space = ob.RealVectorStateSpace(self.dof)
        bounds = ob.RealVectorBounds(self.dof)
        for i in range(self.dof):
            bounds.setLow(i, float(self.lower[i]))
            bounds.setHigh(i, float(self.upper[i]))
        self.space.setBounds(bounds)

    def plan(self, start: np.ndarray, goals: Sequence[np.ndarray],
             is_free: Callable[[np.ndarray], bool]) -> JointPath:
        """A dense collision-free path from ``start`` to one of ``goals``.

        First the straight joint-space line to the first goal is checked at the dense step: on an
        uncluttered table it is free most of the time and costs a fraction of a search. Otherwise
        OMPL searches, the query posed in reverse: every goal is a root of OMPL's start tree from the first
        iteration (RRTConnect adds extra *goal* states only as its goal tree grows, so one goal in a
        pocket would hide the others) and ``start`` is the goal; the path is then reversed. The
        planner validates motions every ``validity_resolution`` of the space's extent; when the
        dense re-check (every ``path_step_rad``) of the simplified path finds a collision that the
        coarser checks missed, the query is solved again with motions validated at the dense step.
        Raises :class:`PlanningError` (reason ``no_path``) when the time limit passes first.
        """
        import time

        s = self.settings
        given = np.asarray(start, float)
        start = self._within_limits(given, "start")
        goals = [self._within_limits(np.asarray(q, float), f"goal {i}") for i, q in enumerate(goals)]
        deadline = time.perf_counter() + s.time_limit_s
        straight = densify(np.stack([start, goals[0]]), s.path_step_rad)
        if all(is_free(q) for q in straight):
            straight[0] = given
            return JointPath(straight, 0, "straight")
        dense = s.path_step_rad / self.space.getMaximumExtent()
        collision = ""
        for resolution in (s.validity_resolution, dense) if dense < s.validity_resolution else (dense,):
            remaining = deadline - time.perf_counter()
            if remaining <= 0:
                break
            waypoints = self._solve(start, goals, is_free, resolution, remaining)
            if waypoints is None:
                break
            index = int(np.argmin([np.max(np.abs(waypoints[0] - q)) for q in goals]))
            waypoints[0] = goals[index]
            waypoints[-1] = start
            path = densify(waypoints[::-1], s.path_step_rad)
            bad = next((k for k, q in enumerate(path) if not is_free(q)), None)
            if bad is None:
                path[0] = given
                return JointPath(path, index, s.algorithm)
            collision = f"; the dense re-check found a collision at state {bad} of {len(path)}"
        raise PlanningError("no_path", f"{s.algorithm} found no collision-free path in "
                                       f"{s.time_limit_s:g} s{collision}")

    def _solve(self, start: np.ndarray, goals: list[np.ndarray], is_free: Callable[[np.ndarray], bool],
               resolution: float, seconds: float) -> np.ndarray | None:
        """Simplified waypoints from one of ``goals`` to ``start`` (the reversed query), or None."""
        from ompl import base as ob
        from ompl import geometric as og

        s = self.settings
        dof = self.dof
        setup = og.SimpleSetup(self.space)
        # the checker must return a Python bool: a numpy bool makes OMPL's binding throw bad_cast
        setup.setStateValidityChecker(lambda state: bool(is_free(np.fromiter((state[i] for i in range(dof)),
                                                                                float, dof))))
        info = setup.getSpaceInformation()
        info.setStateValidityCheckingResolution(resolution)
        for q in goals:
            setup.addStartState(self._state(q))
        goal = ob.GoalState(info)
        goal.setState(self._state(start))
        setup.setGoal(goal)
        setup.setPlanner(og.RRTConnect(info) if s.algorithm == "RRTConnect" else og.RRT(info))
        setup.solve(seconds)
        if not setup.haveExactSolutionPath():
            return None
        if s.simplify_time_s > 0:
            setup.simplifySolution(s.simplify_time_s)
        return np.array([[state[i] for i in range(dof)] for state in setup.getSolutionPath().getStates()])

    def _within_limits(self, q: np.ndarray, what: str) -> np.ndarray:
        """``q`` clipped into the joint limits when it is outside by at most ``_LIMIT_SLACK_RAD``
        (encoder noise; OMPL would silently skip such a state); a ValueError beyond that."""
        excess = float(np.max(np.maximum(self.lower - q, q - self.upper)))
        if excess > _LIMIT_SLACK_RAD:
            raise ValueError(f"the {what} configuration {np.round(q, 4).tolist()} is {excess:.4f} rad outside "
                             "the joint limits")
        return np.clip(q, self.lower, self.upper)

    def straight_line_is_free(self, start: np.ndarray, goal: np.ndarray,
                              is_free: Callable[[np.ndarray], bool]) -> bool:
        """Whether the straight joint-space line ``start`` -> ``goal`` is free at ``path_step_rad``
        (the baseline the benchmark compares planning against)."""
        return all(is_free(q) for q in densify(np.stack([start, goal]), self.settings.path_step_rad))

    def _state(self, q: np.ndarray):
        state = self.space.allocState()
        for i, value in enumerate(np.asarray(q, float)):
            state[i] = float(value)
        return state
