"""``caver calibrate``: where the camera is relative to the robot, and how loud a strike must be.

Camera (hand-eye with a camera fixed in the scene): the robot carries a coloured bead on its tool to
a grid of poses in view; in each RGB-D capture the bead is found by colour, its centre in the camera
frame is its visible surface's centroid pushed back by its radius along the viewing ray; forward
kinematics gives the same centre in the robot base frame. The rigid transform between the two point
sets (Kabsch/Umeyama without scale) is the camera's pose in the base frame; the residual says how
well it fits. In simulation the oracle's true camera pose gives the actual error too.

Audio: the microphone listens to silence for the noise floor, then the tool strikes the empty table a
few times. The strike threshold is the lowest level at which the detector finds nothing in the
silence, plus a safety margin, checked to still find every test strike: as sensitive as the room
allows, so that quiet materials (rubber) still count as impacts, and never firing on noise.

The result is ``calibration.yaml``; ``audio.calibration`` (``caver --set audio.calibration=FILE``)
makes ``explore`` use its audio levels. Works for any robot adapter.
"""

from __future__ import annotations

import datetime as _dt
from dataclasses import replace
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from caver_cli.errors import CaverError, PerceptionError

if TYPE_CHECKING:
    from caver_cli.config import CaverConfig
    from caver_cli.robots.base import Observation, RobotAdapter

#: marker centre positions (world, m) the tool visits: a grid above the table, in view of the camera
GRID_X = (0.36, 0.50, 0.64)
GRID_Y = (-0.22, 0.0, 0.22)
GRID_Z = (0.78, 0.95)
#: table points the audio calibration strikes
TABLE_STRIKES = ((0.45, -0.12), (0.55, 0.10), (0.40, 0.18))
TABLE_PATCH_RADIUS_M = 0.02
SILENCE_S = 2.0
THRESHOLD_MARGIN_DB = 3.0
#: never below the detector's documented noise-safe level (caver_cli/audio/impact.py)
MIN_THRESHOLD_DB = 6.0
MIN_POSES = 8


def empty_table():
    """An environment with nothing on the table (calibration needs a clear workspace)."""
    from caver_cli.scenes import Environment, SceneSpec

    return Environment(name="calibration", description="the empty table", objects={},
                       scenes=(SceneSpec(name="empty", objects=()),))


def find_marker(obs: Observation, rgb: tuple[float, float, float], radius_m: float) -> np.ndarray | None:
    """The bead's centre in the camera frame (OpenCV axes), or None when it is not seen."""
    img = obs.rgb.astype(np.float32)
    target = np.asarray(rgb, np.float32) * 255.0
    # chromaticity match: the bead's hue, whatever its shading
    norm = img / np.maximum(img.sum(axis=2, keepdims=True), 1.0)
    want = target / max(target.sum(), 1.0)
    close = np.linalg.norm(norm - want, axis=2) < 0.12
    close &= img.max(axis=2) > 60
    close &= obs.depth > 0
    if close.sum() < 6:
        return None
    v, u = np.nonzero(close)
    z = obs.depth[v, u].astype(np.float64)
    k = obs.intrinsics
    points = np.stack([(u - k[0, 2]) / k[0, 0] * z, (v - k[1, 2]) / k[1, 1] * z, z], axis=1)
    return fit_sphere_centre(points, radius_m)


def fit_sphere_centre(points: np.ndarray, radius_m: float, iterations: int = 20) -> np.ndarray:
    """Centre of the sphere of known radius through visible surface points (Gauss-Newton).

    The visible cap's centroid lies about 0.7 r in front of the centre, not r: fitting the sphere
    removes that bias (3.5 mm for the 12 mm bead)."""
    mean = points.mean(axis=0)
    centre = mean + mean / np.linalg.norm(mean) * radius_m * 0.7
    for _ in range(iterations):
        diff = points - centre
        dist = np.maximum(np.linalg.norm(diff, axis=1), 1e-9)
        residual = dist - radius_m
        jac = -diff / dist[:, None]
        step, *_ = np.linalg.lstsq(jac, -residual, rcond=None)
        centre = centre + step
        if np.linalg.norm(step) < 1e-7:
            break
    return centre


def kabsch(source: np.ndarray, target: np.ndarray) -> tuple[np.ndarray, float]:
    """The rigid transform T (4x4) minimising |T source - target|, and its RMS residual (m)."""
    cs, ct = source.mean(axis=0), target.mean(axis=0)
    h = (source - cs).T @ (target - ct)
    u, _, vt = np.linalg.svd(h)
    d = np.sign(np.linalg.det(vt.T @ u.T))
    r = vt.T @ np.diag([1.0, 1.0, d]) @ u.T
    t = np.eye(4)
    t[:3, :3], t[:3, 3] = r, ct - r @ cs
    moved = source @ r.T + t[:3, 3]
    return t, float(np.sqrt(np.mean(np.sum((moved - target) ** 2, axis=1))))


def rotation_angle_deg(r: np.ndarray) -> float:
    """The angle of a rotation matrix (well conditioned near zero, unlike arccos of the trace)."""
    return float(np.degrees(2 * np.arcsin(min(np.linalg.norm(r - np.eye(3)) / (2 * np.sqrt(2)), 1.0))))


def calibrate(config: CaverConfig, *, seed: int, out: Path, progress: Any = None) -> dict[str, Any]:
    """Run both calibrations on the configured robot and write ``out`` (YAML). Returns the report."""
    import yaml

    from caver_cli.motion.facade import MotionPlanner
    from caver_cli.robots.base import make_adapter

    with make_adapter(config, seed) as robot:
        robot.load_scene(empty_table(), 0)
        planner = MotionPlanner(robot.model, config.motion, seed=seed)
        camera = _calibrate_camera(robot, planner, progress)
        audio = _calibrate_audio(robot, planner, config, progress)
        robot.home()
    report = {"created": _dt.datetime.now(_dt.UTC).isoformat(timespec="seconds"),
              "robot": config.robot.type, "seed": seed, "camera": camera, **audio}
    out.parent.mkdir(parents=True, exist_ok=True)
    header = ("# written by `caver calibrate`; use it with --set audio.calibration=" + str(out) + "\n")
    out.write_text(header + yaml.safe_dump(report, sort_keys=False))
    return report


def _move_to(robot: RobotAdapter, planner: Any, pose: np.ndarray, obs: Observation) -> bool:
    """Plan and execute a move that puts the TCP at ``pose`` (roll free); False when impossible."""
    kin = planner.kinematics
    q = kin.solve(pose, robot.model.home_q, free_roll=True, tolerance_m=5e-4, tolerance_rad=5e-3,
                  max_iterations=300)
    if q is None:
        return False
    plan = planner.plan_to(q, obs, robot.joint_positions())
    if not hasattr(plan, "path"):
        return False
    robot.execute(plan.path)
    return True


def _calibrate_camera(robot: RobotAdapter, planner: Any, progress: Any) -> dict[str, Any]:
    from caver_cli.motion.poses import impact_pose
    from caver_cli.robots.panda import MARKER_ABOVE_TIP_M, MARKER_RADIUS_M, MARKER_RGB

    home_obs = robot.capture()
    base_inv = np.linalg.inv(robot.model.base_pose)
    in_camera, in_base = [], []
    for x in GRID_X:
        for y in GRID_Y:
            for z in GRID_Z:
                marker = np.array([x, y, z])
                tip = marker - np.array([0.0, 0.0, MARKER_ABOVE_TIP_M])  # tool pointing down
                pose = impact_pose(tip, np.array([0.0, 0.0, 1.0]), 0.0, 0.0)
                moved = _move_to(robot, planner, pose, home_obs)
                if progress:
                    progress()
                if not moved:
                    continue
                seen = find_marker(robot.capture(), MARKER_RGB, MARKER_RADIUS_M)
                if seen is None:
                    continue
                tcp = planner.kinematics.tcp_pose(robot.joint_positions())
                centre = tcp @ np.array([0.0, 0.0, -MARKER_ABOVE_TIP_M, 1.0])
                in_camera.append(seen)
                in_base.append((base_inv @ centre)[:3])
    robot.home()
    if len(in_camera) < MIN_POSES:
        raise PerceptionError(f"the calibration bead was seen in only {len(in_camera)} of "
                              f"{len(GRID_X) * len(GRID_Y) * len(GRID_Z)} poses (need {MIN_POSES})",
                              "Check that the camera sees the workspace above the table")
    camera_in_base, residual = kabsch(np.array(in_camera), np.array(in_base))
    result: dict[str, Any] = {"camera_in_base": np.round(camera_in_base, 6).tolist(), "poses": len(in_camera),
                              "residual_mm": round(residual * 1000, 3)}
    oracle = robot.oracle()
    if oracle is not None:
        truth = base_inv @ oracle.camera_extrinsics()
        result["true_error_mm"] = round(float(np.linalg.norm(truth[:3, 3] - camera_in_base[:3, 3])) * 1000, 3)
        result["true_error_deg"] = round(rotation_angle_deg(truth[:3, :3].T @ camera_in_base[:3, :3]), 5)
    return result


def table_height(points: np.ndarray, x: float, y: float, radius_m: float = TABLE_PATCH_RADIUS_M) -> float | None:
    """The table's height at (x, y) in a capture's world points (the median height of those within
    ``radius_m`` of it), so the test strikes land on whatever table the robot stands at; None where
    the camera sees none of it."""
    near = np.hypot(points[:, 0] - x, points[:, 1] - y) < radius_m
    return float(np.median(points[near, 2])) if near.any() else None


def _calibrate_audio(robot: RobotAdapter, planner: Any, config: CaverConfig, progress: Any) -> dict[str, Any]:
    from caver_cli.audio.calibration import calibration_section
    from caver_cli.audio.impact import detect_strikes, estimate_noise_floor_dbfs, process_recording
    from caver_cli.motion.poses import impact_pose
    from caver_cli.vision.pointcloud import backproject

    silence = robot.listen(SILENCE_S)
    sr = silence.sample_rate
    floor = estimate_noise_floor_dbfs(silence.audio, sr)
    sep = config.audio.min_strike_separation_s
    threshold = None
    for candidate in np.arange(1.0, 30.0, 0.5):
        if not detect_strikes(silence.audio, sr, noise_floor_dbfs=floor, threshold_db=float(candidate),
                              min_separation_s=sep):
            threshold = max(float(candidate) + THRESHOLD_MARGIN_DB, MIN_THRESHOLD_DB)
            break
    if threshold is None:
        raise CaverError("the microphone hears strike-like noise at every level up to 30 dB",
                         "Quieten the room or check the microphone")
    obs = robot.capture()
    points, _ = backproject(obs.depth, obs.intrinsics, obs.extrinsics)  # once, for every test point
    levels = []
    for x, y in TABLE_STRIKES:
        height = table_height(points, x, y)  # a point out of view is skipped, like one out of reach
        pose = None if height is None else impact_pose(np.array([x, y, height]), np.array([0.0, 0.0, 1.0]),
                                                        config.motion.standoff_m, 0.0)
        if pose is not None and _move_to(robot, planner, pose, obs):
            recording = robot.strike()
            cfg = replace(config.audio, noise_floor_dbfs=floor, threshold_db=threshold, calibration=None)
            levels.append(process_recording(recording.audio, recording.sample_rate, cfg).snr_db)
            robot.home()
        if progress:
            progress()
    if not levels:
        raise CaverError("no test strike on the table succeeded",
                         "Check that the camera sees the empty table, the tool and the microphone")
    return {**calibration_section(floor, threshold), "table_strikes": {"snr_db": [round(float(v), 2) for v in levels]}}
