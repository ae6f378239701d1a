"""`classify predict --store --point`: the look of a new strike is computed from the store's capture of
the point, exactly as the exploration computed its own strikes' looks."""

from __future__ import annotations

import numpy as np
import pytest

from caver_cli.config import load_config
from caver_cli.errors import ClassifierError
from caver_cli.store import SampleStore
from caver_cli.tasks.classify_saved import look_at
from tests.conftest import run_caver

pytestmark = pytest.mark.slow


@pytest.fixture(scope="module")
def strikes(small_exploration):
    with SampleStore.open(small_exploration) as store:
        rows = np.flatnonzero(store.column("ok"))
        columns = {name: store.column(name)[rows] for name in ("point", "pixel", "scene", "object", "part", "capture")}
        visual = {c: store.column(f"visual/{c}")[rows] for c in store.visual_components}
        newest = store.n_captures - 1
    assert len(rows) == 2  # one strike per scene
    return columns, visual, newest


def test_the_look_at_a_struck_point_is_the_stored_strikes_look(small_exploration, strikes):
    columns, visual, _ = strikes
    config = load_config()
    for i, point in enumerate(columns["point"]):
        look, where = look_at(config, small_exploration, point, scene=str(columns["scene"][i]))
        assert where["capture"] == int(columns["capture"][i]) and where["pixel"] == list(columns["pixel"][i])
        assert (where["object"], where["part"]) == (str(columns["object"][i]), str(columns["part"][i]))
        for name, stored in visual.items():
            np.testing.assert_allclose(look[name][0], stored[i], atol=1e-5, err_msg=name)


def test_without_a_scene_the_newest_capture_that_sees_the_point_is_used(small_exploration, strikes):
    columns, _, newest = strikes
    last = int(np.argmax(columns["capture"]))
    _, where = look_at(load_config(), small_exploration, columns["point"][last])
    assert where["capture"] == newest == int(columns["capture"][last])


def test_an_unseen_point_or_unknown_scene_is_one_clear_error(small_exploration, strikes):
    columns, _, _ = strikes
    with pytest.raises(ClassifierError, match="lies on no segmented surface in the 2 captures"):
        look_at(load_config(), small_exploration, columns["point"][0] + np.array([0.0, 0.0, 0.3]))
    with pytest.raises(ClassifierError, match="holds no capture of the scene 'attic'") as info:
        look_at(load_config(), small_exploration, columns["point"][0], scene="attic")
    assert "small-1, small-2" in info.value.hint


def test_scene_without_a_store_is_refused(tmp_path):
    proc = run_caver("classify", "predict", "m.pt", "--audio", "x.wav", "--scene", "small-1", cwd=tmp_path)
    assert proc.returncode == 2 and "--scene needs --store and --point" in proc.stderr
