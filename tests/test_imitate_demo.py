"""Simulated demonstrations: where a placed object touches down, and what a placement sounds like."""

from __future__ import annotations

import math

import numpy as np
import pytest

from caver_cli.config import load_config
from caver_cli.errors import SceneError
from caver_cli.scenes import load_environment
from caver_cli.tasks.demo_audio import (
    DEMO_MICROPHONE,
    LEAD_IN_S,
    PLACE_EDGE_MARGIN_M,
    PLACE_TILT_DEG,
    DemoSettings,
    _rim_contact,
    _top_point,
    placement_scene,
    render_placement,
)


def _part(env, obj):
    return env.objects[obj].parts[0]


def test_a_tilted_rim_touches_first_with_an_outward_downward_normal():
    env = load_environment("pickplace")
    cup = _part(env, "wooden-cup")
    rng = np.random.default_rng(0)
    for _ in range(20):
        point, normal = _rim_contact(cup, rng)
        assert np.linalg.norm(normal) == pytest.approx(1.0)
        tilt = math.degrees(math.acos(-normal[2]))
        assert PLACE_TILT_DEG[0] - 1e-9 <= tilt <= PLACE_TILT_DEG[1] + 1e-9
        assert math.hypot(point[0], point[1]) == pytest.approx(cup.size[0]) and point[2] == -cup.size[1] / 2
        assert normal[:2] @ point[:2] > 0  # tilted outward, towards the rim that touches
    ball = _part(env, "rubber-ball")
    point, normal = _rim_contact(ball, rng)
    assert np.linalg.norm(point) == pytest.approx(ball.size[0]) and np.allclose(point / ball.size[0], normal)


def test_the_contact_on_a_surface_lies_on_its_top_face_inside_the_margin():
    env = load_environment("pickplace")
    rng = np.random.default_rng(1)
    plate, tray = _part(env, "plate"), _part(env, "tray")
    for _ in range(50):
        p = _top_point(plate, rng)
        assert p[2] == plate.size[1] / 2 and math.hypot(p[0], p[1]) <= plate.size[0] - PLACE_EDGE_MARGIN_M
        q = _top_point(tray, rng)
        assert q[2] == tray.size[2] / 2
        assert np.all(np.abs(q[:2]) <= np.array(tray.size[:2]) / 2 - PLACE_EDGE_MARGIN_M)


def test_only_movable_objects_can_be_put_down():
    env = load_environment("pickplace")
    assert placement_scene(env, "wooden-cup", "plate") == 0
    with pytest.raises(SceneError, match="'tray' cannot be picked") as err:
        placement_scene(env, "tray", "plate")
    assert "metal-cup" in err.value.hint
    with pytest.raises(SceneError, match="no object 'teapot'"):
        placement_scene(env, "teapot", "plate")


def test_a_placement_rings_at_its_time_and_sounds_of_the_object_put_down():
    from caver_cli.audio.features import mcep
    from caver_cli.audio.impact import detect_strikes, extract_clip
    from caver_cli.audio.mcd import mcd

    config = load_config()
    env = load_environment("pickplace")
    settings = DemoSettings(microphone_position=DEMO_MICROPHONE, snr_db=30.0, seed=3)
    features = {}
    for obj in ("metal-cup", "plastic-cup"):
        demo = render_placement(config, env, obj, "tray", settings)
        (truth,) = demo.truth
        assert (truth["object"], truth["on"]) == (obj, "tray")
        strikes = detect_strikes(demo.audio, demo.sample_rate, noise_floor_dbfs=None, threshold_db=6.0,
                                 min_separation_s=0.05)
        assert len(strikes) == 1
        travel = np.linalg.norm(np.array([truth["x"], truth["y"], truth["z"]]) - DEMO_MICROPHONE) / 343.0
        assert strikes[0].time_s == pytest.approx(LEAD_IN_S + travel, abs=0.005)
        clip = extract_clip(demo.audio, demo.sample_rate, strikes[0].index, pre_s=0.01, post_s=0.1)
        features[obj] = mcep(clip.samples, demo.sample_rate, config.audio)
    again = render_placement(config, env, "metal-cup", "tray", settings)
    strike = detect_strikes(again.audio, 44100, noise_floor_dbfs=None, threshold_db=6.0, min_separation_s=0.05)[0]
    assert mcd(features["metal-cup"], mcep(extract_clip(again.audio, 44100, strike.index, pre_s=0.01,
                                                        post_s=0.1).samples, 44100, config.audio)) == 0.0
    assert mcd(features["metal-cup"], features["plastic-cup"]) > 2.0  # the object put down is heard
