"""The simulated robot and world: scenes, camera geometry, strikes, oracle, faults, reproducibility."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from caver_cli.config import load_config
from caver_cli.errors import MotionFault, NoImpactError, SceneError, ToolFault
from caver_cli.robots.base import make_adapter
from caver_cli.robots.sim import SimRobot
from caver_cli.scenes import environment_names, load_environment
from caver_cli.vision.pointcloud import backproject
from tests.conftest import REPO, run_caver


def _config(*overrides):
    return load_config(overrides=["camera.depth_noise_m=0.0", *overrides])


@pytest.fixture(scope="module")
def kitchen_robot():
    robot = SimRobot(_config(), seed=3)
    robot.connect()
    robot.load_scene(load_environment("kitchen"), 0)
    yield robot
    robot.disconnect()


def _pixels_of(obs, obj, part=None):
    ids = [i for i, (o, p) in obs.segment_labels.items() if o == obj and (part is None or p == part)]
    return np.isin(obs.segmentation, ids)


def _aim(robot, point, normal=(0.0, 0.0, 1.0), standoff=None):
    """Put the tool at the stand-off above ``point`` pointing along -normal (IK, no planning)."""
    from caver_cli.motion.ik import ArmKinematics
    from caver_cli.motion.poses import impact_pose

    cfg = robot.config.motion
    kin = ArmKinematics(robot.model)
    for roll in np.linspace(0, 2 * np.pi, 8, endpoint=False):
        pose = impact_pose(np.asarray(point), np.asarray(normal), cfg.standoff_m if standoff is None else standoff,
                           roll)
        q = kin.solve(pose, robot.model.home_q, free_roll=True, tolerance_m=5e-4, tolerance_rad=5e-3,
                      max_iterations=300)
        if q is not None:
            robot.world.set_arm(q)
            return q
    raise AssertionError(f"no IK solution above {point}")


@pytest.mark.parametrize("name", environment_names())
def test_every_scene_loads_renders_and_has_a_sound_layout(name):
    env = load_environment(name)
    with SimRobot(_config(), seed=0) as robot:
        for index, scene in enumerate(env.scenes):
            robot.load_scene(env, index)
            assert robot.world.layout_problems() == [], scene.name
            obs = robot.capture()
            assert obs.rgb.shape == (240, 320, 3) and obs.depth.dtype == np.float32
            for obj in obs.objects:
                assert _pixels_of(obs, obj).sum() >= 40, f"{scene.name}: {obj} is barely visible"
            assert robot.world.robot_contacts() == [], "the arm at home touches something"


def test_backprojected_depth_lies_on_the_oracle_surfaces(kitchen_robot):
    obs = kitchen_robot.capture()
    oracle = kitchen_robot.oracle()
    mask = obs.segmentation >= 0
    points, pixels = backproject(obs.depth, obs.intrinsics, obs.extrinsics, mask)
    rng = np.random.default_rng(0)
    errors, agree = [], []
    for i in rng.choice(len(points), 400, replace=False):
        u, v = pixels[i]
        obj, part = obs.segment_labels[int(obs.segmentation[v, u])]
        errors.append(kitchen_robot.world.distance_to_part(points[i], obj, part))
        label = oracle.label_at(points[i], radius=0.01)
        agree.append(label is not None and (label.object, label.part) == (obj, part))
    # pybullet renders cylinders as polygons: up to ~2.5 mm from the exact collision surface
    assert max(errors) < 0.003, f"max back-projection error {max(errors) * 1000:.2f} mm"
    assert np.median(errors) < 0.001
    # where a thin part meets the table, the nearest surface can be the table: a few edge pixels
    assert np.mean(agree) > 0.97


def test_camera_pose_is_the_configured_one(kitchen_robot):
    cfg = kitchen_robot.config.camera
    ext = kitchen_robot.capture().extrinsics
    np.testing.assert_allclose(ext[:3, 3], cfg.position, atol=1e-9)
    forward = np.asarray(cfg.target) - np.asarray(cfg.position)
    np.testing.assert_allclose(ext[:3, 2], forward / np.linalg.norm(forward), atol=1e-6)


def test_strike_on_a_part_sounds_like_that_part(kitchen_robot):
    from caver_cli.audio.impact import process_recording

    obs = kitchen_robot.capture()
    oracle = kitchen_robot.oracle()
    for obj, part in [("wooden-cutting-board", "board"), ("glass-jar", "lid"), ("rubber-mat", "mat")]:
        points, _ = backproject(obs.depth, obs.intrinsics, obs.extrinsics, _pixels_of(obs, obj, part))
        target = np.median(points, axis=0)
        _aim(kitchen_robot, target)
        recording = kitchen_robot.strike()
        hit = oracle.last_strike()
        assert (hit.object, hit.part) == (obj, part)
        assert np.linalg.norm(hit.point - target) < 0.01
        clip = process_recording(recording.audio, recording.sample_rate, kitchen_robot.config.audio)
        assert clip.snr_db > 10
    kitchen_robot.home()


def test_strike_beside_an_object_hits_the_table_and_into_air_fails(kitchen_robot):
    from caver_cli.audio.impact import process_recording

    _aim(kitchen_robot, np.array([0.52, 0.0, 0.625]))
    kitchen_robot.strike()
    assert kitchen_robot.oracle().last_strike().object == "table"
    _aim(kitchen_robot, np.array([0.50, 0.0, 0.625]), standoff=0.30)  # the rod cannot reach the table
    recording = kitchen_robot.strike()
    assert kitchen_robot.oracle().last_strike() is None
    with pytest.raises(NoImpactError):
        process_recording(recording.audio, recording.sample_rate, kitchen_robot.config.audio)
    kitchen_robot.home()


def test_execute_stops_on_contact(kitchen_robot):
    home = kitchen_robot.model.home_q
    into_table = _aim(kitchen_robot, np.array([0.45, 0.0, 0.625]), standoff=-0.02)
    kitchen_robot.home()
    path = np.linspace(home, into_table, 30)
    with pytest.raises(MotionFault, match="arm stopped on contact"):
        kitchen_robot.execute(path)
    kitchen_robot.home()


def test_capture_and_strike_are_reproducible_and_resumable():
    env = load_environment("kitchen")
    cfg = _config("camera.depth_noise_m=0.002")
    runs = []
    for split in (False, True):
        robot = SimRobot(cfg, seed=11)
        robot.connect()
        robot.load_scene(env, 1)
        first = robot.capture().depth
        _aim(robot, np.array([0.60, -0.18, 0.64]))
        if split:  # a resumed run: a new adapter continues the saved streams
            state, q = robot.state(), robot.joint_positions()
            robot.disconnect()
            robot = SimRobot(cfg, seed=11)
            robot.connect()
            robot.load_scene(env, 1)
            robot.restore(state)
            robot.world.set_arm(q)
        runs.append((first, robot.strike().audio, robot.capture().depth))
        robot.disconnect()
    for a, b in zip(*runs):
        np.testing.assert_array_equal(a, b)
    assert not np.array_equal(runs[0][0], runs[0][2]), "depth noise differs between captures"


def test_injected_faults():
    env = load_environment("kitchen")
    cfg = _config("robot.faults.motion=1.0", "robot.faults.mic_dropout=1.0")
    with make_adapter(cfg, 0) as robot:
        robot.load_scene(env, 0)
        with pytest.raises(MotionFault, match="injected"):
            robot.execute(np.linspace(robot.model.home_q, robot.model.home_q + 0.2, 10))
        with pytest.raises(ToolFault):
            robot.strike()


def test_scene_file_errors_name_file_object_and_part(tmp_path):
    good = load_environment("kitchen").source
    text = Path(good).read_text()
    bad = tmp_path / "bad.yaml"
    bad.write_text(text)
    with pytest.raises(SceneError, match=r"bad.yaml: 'kitchen' is the name of the bundled environment") as info:
        load_environment(bad)  # a copy keeps the name: its runs would land on the kitchen's
    assert "its own name" in info.value.hint
    bad.write_text(text.replace("name: kitchen\n", "name: ../kitchen\n", 1))
    with pytest.raises(SceneError, match=r"environment name '../kitchen' is not a plain word"):
        load_environment(bad)
    text = text.replace("name: kitchen\n", "name: my-kitchen\n", 1)
    bad = tmp_path / "bad.yaml"
    bad.write_text(text.replace("size: [0.04, 0.10]", "size: [0.04, -0.10]", 1))
    with pytest.raises(SceneError, match=r"bad.yaml: object 'white-ceramic-mug', part 'body': sizes must be positive"):
        load_environment(bad)
    bad.write_text(text.replace("object: glass-jar", "object: glass-jug", 1))
    with pytest.raises(SceneError, match="unknown object 'glass-jug'"):
        load_environment(bad)
    bad.write_text(text.replace("name: kitchen-2", "name: kitchen-1", 1))
    with pytest.raises(SceneError, match="bad.yaml: scene name 'kitchen-1' is used twice"):
        load_environment(bad)
    bad.write_text(text.replace("material: ceramic", "material: unobtanium", 1))
    env = load_environment(bad)
    with SimRobot(_config(), seed=0) as robot, pytest.raises(Exception, match="unobtanium") as info:
        robot.load_scene(env, 0)
    assert "white-ceramic-mug" in str(info.value)


def test_the_simulator_prints_no_pybullet_banner(tmp_path):
    """pybullet's C code writes "pybullet build time: ..." to stderr on import: it made every error of a
    simulator command two lines. It is silenced, and stderr works again afterwards."""
    code = ("import sys; from caver_cli.sim.world import import_pybullet; import_pybullet(); "
            "print('stderr still works', file=sys.stderr)")
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, cwd=REPO, check=True)
    assert proc.stderr == "stderr still works\n" and proc.stdout == ""
    proc = run_caver("scene", "show", "--scene", "kitchen", "-o", str(tmp_path / "k.png"), "--json", check=True)
    assert proc.stderr == ""
    assert json.loads(proc.stdout)["png"] == str(tmp_path / "k.png")
