"""`classify predict --store --point`: the look of a new strike is computed from the store's capture of
the point, exactly as the exploration computed its own strikes' looks."""

from __future__ import annotations

import numpy as np
import pytest
import soundfile as sf

from caver_cli.config import load_config
from caver_cli.errors import ClassifierError
from caver_cli.store import SampleStore
from caver_cli.tasks.classify_saved import choose_sighting, look_at
from caver_cli.vision.captured import PointInCapture
from tests.conftest import run_caver


@pytest.fixture(scope="module")
def strikes(small_exploration):
    with SampleStore.open(small_exploration) as store:
        rows = np.flatnonzero(store.column("ok"))
        columns = {name: store.column(name)[rows] for name in ("point", "pixel", "scene", "object", "part", "capture")}
        visual = {c: store.column(f"visual/{c}")[rows] for c in store.visual_components}
        newest = store.n_captures - 1
    assert len(rows) == 2  # one strike per scene
    return columns, visual, newest


@pytest.mark.slow
def test_the_look_at_a_struck_point_is_the_stored_strikes_look(small_exploration, strikes):
    columns, visual, _ = strikes
    config = load_config()
    for i, point in enumerate(columns["point"]):
        look, where = look_at(config, small_exploration, point, scene=str(columns["scene"][i]))
        assert where["capture"] == int(columns["capture"][i]) and where["pixel"] == list(columns["pixel"][i])
        assert (where["object"], where["part"]) == (str(columns["object"][i]), str(columns["part"][i]))
        for name, stored in visual.items():
            np.testing.assert_allclose(look[name][0], stored[i], atol=1e-5, err_msg=name)


def _on(obj: str, part: str = "body") -> PointInCapture:
    return PointInCapture(pixel=(1, 2), object=obj, part=part, surface_gap_m=0.0)


def test_the_newest_sighting_is_taken_unless_scenes_disagree_on_what_is_there():
    point = np.array([0.36, -0.17, 0.69])
    mug, bowl = _on("plastic-bowl"), _on("wooden-bowl")
    assert choose_sighting([(4, "kitchen-5", mug), (1, "kitchen-2", mug)], point, "s.h5", searched=5,
                           scene=None) == (4, mug)
    # a scene captured twice (a resumed run captures again): its newest capture decides
    assert choose_sighting([(3, "kitchen-2", mug), (1, "kitchen-2", _on("plastic-bowl", "rim"))], point, "s.h5",
                           searched=5, scene=None) == (3, mug)
    with pytest.raises(ClassifierError, match="lies on wooden-bowl/body in kitchen-5, plastic-bowl/body in "
                                              "kitchen-2: which one was struck is not known") as info:
        choose_sighting([(4, "kitchen-5", bowl), (1, "kitchen-2", mug)], point, "s.h5", searched=5, scene=None)
    assert info.value.hint.endswith("--scene kitchen-5 | kitchen-2")
    with pytest.raises(ClassifierError, match=r"\(0.36, -0.17, 0.69\) lies on no segmented surface in the 1 "
                                              "capture of scene 'kitchen-2' of s.h5"):
        choose_sighting([], point, "s.h5", searched=1, scene="kitchen-2")


@pytest.mark.slow
def test_predict_reports_the_material_and_the_look_it_used(small_exploration, strikes, tmp_path):
    columns, _, _ = strikes
    labels = tmp_path / "labels.csv"  # a user's labels: the two strikes of two materials
    labels.write_text("row,material\n0,ceramic\n1,metal\n")
    model = tmp_path / "m.pt"
    run_caver("classify", "train", str(small_exploration), "--labels", str(labels), "-o", str(model), check=True)
    with SampleStore.open(small_exploration) as store:
        row = int(np.flatnonzero(store.column("ok"))[0])
        clip, peak = store.column("audio/clip")[row], float(store.column("peak")[row])
        sr = int(store.config["audio"]["sample_rate"])
    wav = tmp_path / "hit.wav"
    sf.write(wav, np.concatenate([np.zeros(sr // 10), clip * peak, np.zeros(sr // 10)]).astype(np.float32), sr)
    args = ["classify", "predict", str(model), "--audio", str(wav), "--store", str(small_exploration),
            "--point", *map(str, columns["point"][0]), "--scene", str(columns["scene"][0])]
    text = run_caver(*args, check=True).stdout
    obj, part = str(columns["object"][0]), str(columns["part"][0])
    assert "audiovisual model" in text and f"the look of {obj}/{part} at pixel" in text
    assert f"of capture {int(columns['capture'][0])} (scene {columns['scene'][0]})" in text
    # its JSON (look: capture, scene, pixel, object, part, typicality, vision_weight): tests/e2e/pipeline.sh


@pytest.mark.slow
def test_an_unseen_point_or_unknown_scene_is_one_clear_error(small_exploration, strikes):
    columns, _, _ = strikes
    with pytest.raises(ClassifierError, match="lies on no segmented surface in the 2 captures"):
        look_at(load_config(), small_exploration, columns["point"][0] + np.array([0.0, 0.0, 0.3]))
    with pytest.raises(ClassifierError, match="is not three finite numbers"):
        look_at(load_config(), small_exploration, np.array([np.inf, 0.0, 0.7]))
    with pytest.raises(ClassifierError, match="holds no capture of the scene 'attic'") as info:
        look_at(load_config(), small_exploration, columns["point"][0], scene="attic")
    assert "small-1, small-2" in info.value.hint


def test_scene_without_a_store_is_refused(tmp_path):
    proc = run_caver("classify", "predict", "m.pt", "--audio", "x.wav", "--scene", "small-1", cwd=tmp_path)
    assert proc.returncode == 2 and "--scene needs --store and --point" in proc.stderr
