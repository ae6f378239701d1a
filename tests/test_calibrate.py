"""caver calibrate: camera extrinsics within 5 mm / 0.5 deg of the truth, a usable audio threshold."""

from __future__ import annotations

import json
from dataclasses import replace

import numpy as np
import pytest

from caver_cli.audio.calibration import detection_levels
from caver_cli.config import load_config
from caver_cli.robots.base import Observation
from caver_cli.tasks.calibrate import fit_sphere_centre, kabsch, rotation_angle_deg, table_height
from caver_cli.vision.pointcloud import backproject
from tests.conftest import run_caver


def test_kabsch_recovers_a_known_transform():
    rng = np.random.default_rng(0)
    points = rng.normal(size=(12, 3))
    angle = 0.3
    rot = np.array([[np.cos(angle), -np.sin(angle), 0], [np.sin(angle), np.cos(angle), 0], [0, 0, 1]])
    moved = points @ rot.T + [0.1, -0.2, 0.3]
    t, residual = kabsch(points, moved)
    np.testing.assert_allclose(t[:3, :3], rot, atol=1e-12)
    np.testing.assert_allclose(t[:3, 3], [0.1, -0.2, 0.3], atol=1e-12)
    assert residual < 1e-12
    assert rotation_angle_deg(rot) == pytest.approx(np.degrees(angle))


def test_sphere_fit_from_a_visible_cap():
    rng = np.random.default_rng(1)
    centre, radius = np.array([0.05, -0.02, 0.8]), 0.012
    directions = rng.normal(size=(400, 3))
    directions /= np.linalg.norm(directions, axis=1, keepdims=True)
    cap = directions[directions @ (-centre / np.linalg.norm(centre)) > 0.3]  # the half facing the camera
    np.testing.assert_allclose(fit_sphere_centre(centre + radius * cap, radius), centre, atol=1e-6)


def test_the_table_height_is_measured_in_the_capture_not_assumed():
    """A camera 1 m above a table whose top is at 0.8 m (not the simulator's): the test strikes'
    height comes from the depth image, and a spot the camera does not see has none."""
    h, w, f = 120, 160, 100.0
    intrinsics = np.array([[f, 0, w / 2], [0, f, h / 2], [0, 0, 1]])
    extrinsics = np.eye(4)
    extrinsics[:3, :3] = np.diag([1.0, -1.0, -1.0])  # looking straight down
    extrinsics[:3, 3] = [0.5, 0.0, 1.8]
    obs = Observation(rgb=np.zeros((h, w, 3), np.uint8), depth=np.full((h, w), 1.0, np.float32),
                      intrinsics=intrinsics, extrinsics=extrinsics, timestamp=0.0)
    points, _ = backproject(obs.depth, obs.intrinsics, obs.extrinsics)
    assert table_height(points, 0.45, -0.12) == pytest.approx(0.8, abs=1e-6)
    assert table_height(points, 3.0, 0.0) is None


@pytest.mark.slow
def test_calibrate_command_meets_the_accuracy_targets(tmp_path):
    out = tmp_path / "calibration.yaml"
    proc = run_caver("calibrate", "-o", str(out), "--json", check=True)
    report = json.loads(proc.stdout)
    cam = report["camera"]
    assert cam["poses"] >= 8
    assert cam["true_error_mm"] < 5.0 and cam["true_error_deg"] < 0.5
    floor, threshold = detection_levels(replace(load_config().audio, calibration=str(out)))
    assert floor == pytest.approx(report["audio"]["noise_floor_dbfs"])
    assert threshold >= 6.0
    assert min(report["table_strikes"]["snr_db"]) > threshold
