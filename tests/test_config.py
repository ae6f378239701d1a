"""The typed config: defaults from configs/default.yaml, user files, --set overrides, clear errors."""

from __future__ import annotations

import pytest

from caver_cli.config import load_config
from caver_cli.errors import ConfigError


def test_default_config_loads_every_section():
    cfg = load_config()
    assert cfg.audio.sample_rate == 44100
    assert cfg.audio.mcep_order == 13 and cfg.audio.mcep_alpha == pytest.approx(0.65)
    assert cfg.robot.type == "sim"
    assert set(cfg.to_dict()) == {"audio", "vision", "memory", "exploration", "motion", "robot", "camera",
                                  "sim", "store", "fit_weights"}


def test_user_file_merges_over_defaults(tmp_path):
    path = tmp_path / "mine.yaml"
    path.write_text("exploration:\n  budget_per_scene: 3\n")
    cfg = load_config(path)
    assert cfg.exploration.budget_per_scene == 3
    assert cfg.exploration.strategy == "curious"


def test_override_parses_yaml_values():
    cfg = load_config(overrides=["camera.position=[1, 2, 3]", "audio.calibration=null", "vision.device=cpu"])
    assert cfg.camera.position == (1.0, 2.0, 3.0)
    assert cfg.audio.calibration is None


@pytest.mark.parametrize("text, fragment", [
    ("exploration:\n  budget: 3\n", "unknown key 'exploration.budget'"),
    ("exploration:\n  budget_per_scene: three\n", "'exploration.budget_per_scene' must be an integer"),
    ("nonsense:\n  a: 1\n", "unknown key 'nonsense'"),
    ("exploration: [1, 2\n", "invalid YAML at line"),
    ("camera:\n  position: [1, 2]\n", "'camera.position' must have 3 items"),
    ("memory:\n  backend: gpu\n", "'memory.backend' must be one of"),
])
def test_bad_user_file_names_key_and_file(tmp_path, text, fragment):
    path = tmp_path / "bad.yaml"
    path.write_text(text)
    with pytest.raises(ConfigError) as info:
        load_config(path)
    assert fragment in info.value.one_line()
    assert "bad.yaml" in info.value.one_line()


@pytest.mark.parametrize("override, fragment", [
    ("audio.nope=1", "unknown key 'audio.nope'"),
    ("audio=1", "must name a section and a key"),
    ("noequals", "not of the form"),
    ("audio.fft_size=1.5", "must be an integer"),
    ("audio.sample_rate=0", "'audio.sample_rate' must be above zero, got 0"),
    ("camera.width=-640", "'camera.width' must be above zero"),
    ("audio.pre_peak_s=-0.05", "'audio.pre_peak_s' must be at least 0"),
    ("audio.mcep_alpha=2", "'audio.mcep_alpha' must be between -1 and 1"),
    ("robot.faults.motion=5", "'robot.faults.motion' must be a probability"),
])
def test_bad_override(override, fragment):
    with pytest.raises(ConfigError, match=fragment):
        load_config(overrides=[override])


def test_missing_config_file(tmp_path):
    with pytest.raises(ConfigError, match="file not found"):
        load_config(tmp_path / "absent.yaml")


def test_robot_options_are_free_form_for_adapters():
    cfg = load_config(overrides=["robot.options.host=10.0.0.2"])
    assert cfg.robot.options == {"host": "10.0.0.2"}


def test_every_typed_error_names_where_the_keys_are_explained(tmp_path):
    from caver_cli.errors import SceneError
    from caver_cli.scenes import load_environment

    bad = tmp_path / "bad.yaml"
    bad.write_text("audio:\n  sample_rate: fast\n")
    with pytest.raises(ConfigError) as info:
        load_config(bad)
    assert info.value.hint and "configs/default.yaml" in info.value.hint
    scene = tmp_path / "shed.yaml"
    scene.write_text("name: shed\nobjects: {}\nscenes: []\n")
    with pytest.raises(SceneError, match="missing key 'description'") as info:
        load_environment(str(scene))
    assert "configs/scenes/kitchen.yaml" in info.value.hint


def test_a_stores_perception_settings_apply_but_this_machine_says_where_things_run_and_lie():
    from caver_cli.config import with_recorded_perception
    from caver_cli.errors import IncompatibleStoreError
    from caver_cli.typed import to_plain

    recorded = to_plain(load_config(overrides=["vision.crop_margin=0.3", "vision.weights=/their/mobilenet.pth",
                                               "vision.threads=7", "audio.post_peak_s=0.2"]))
    here = load_config(overrides=["vision.threads=1"])
    theirs = with_recorded_perception(here, recorded, source="s.h5")
    assert theirs.vision.crop_margin == 0.3 and theirs.audio.post_peak_s == 0.2  # how features are computed
    assert theirs.vision.threads == 1 and theirs.vision.weights == "/their/mobilenet.pth"
    mine = load_config(overrides=["vision.weights=/mine/mobilenet.pth"])
    assert with_recorded_perception(mine, recorded, source="s.h5").vision.weights == "/mine/mobilenet.pth"
    with pytest.raises(IncompatibleStoreError, match="s.h5: its recorded audio/vision settings cannot be read"):
        with_recorded_perception(here, {"audio": recorded["audio"]}, source="s.h5")
