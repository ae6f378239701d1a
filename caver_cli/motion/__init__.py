"""Motion for the strike: impact poses from normals, IK, the point-cloud collision map, RRT planning.

``MotionPlanner(model, cfg, seed=...)`` is the entry point the explore loop uses. pinocchio, coal
and OMPL are imported only when a planner is built, so importing this package stays cheap.
"""

from caver_cli.motion.facade import (
    FAILURE_REASONS,
    MotionPlan,
    MotionPlanner,
    PlanFailure,
    StrikePlan,
)

__all__ = ["FAILURE_REASONS", "MotionPlan", "MotionPlanner", "PlanFailure", "StrikePlan"]
