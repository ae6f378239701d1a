"""``caver classify curve|train|predict`` run as a user would: reports, figures, a model file, errors."""

from __future__ import annotations

import json

import numpy as np
import pytest

from caver_cli.store import SampleStore
from tests.conftest import run_caver
from tests.test_classify_curve import OBJECTS, SR, make_world, recording


@pytest.fixture(scope="module")
def world(tmp_path_factory):
    folder = tmp_path_factory.mktemp("classify-cli")
    store, test = make_world(folder, n=48, n_test=24)
    return folder, store, test


def test_curve_prints_a_table_and_writes_json_and_figures(world):
    folder, store, test = world
    # the test set by name inside the store (a copy of the file's)
    with SampleStore.open(test) as holder:
        tests = holder.testset("toyroom")
    with SampleStore.open(store, "r+") as writer:
        writer.put_testset("held-out", [_row(tests, i) for i in range(len(tests))], {"environment": "toyroom"})
    out = folder / "curve"
    table = run_caver("classify", "curve", str(store), "--testset", "held-out", "--runs", "2", "--steps", "12,48",
                      "--out", str(out), check=True).stdout
    assert "class-balanced accuracy" in table and "audiovisual >= both" in table
    report = json.loads((out / "classify.json").read_text())
    (curve,) = report["curves"]
    assert curve["steps"] == [12, 48] and curve["runs"] == 2 and curve["environment"] == "toyroom"
    assert set(curve["accuracy"]) == {"audiovisual", "audio", "vision", "random"}
    assert np.array(curve["accuracy"]["audiovisual"]).shape == (2, 2)
    assert [r["k"] for r in report["summary"]] == [12, 48]
    assert set(report["final"]["toyroom"]) >= {"audiovisual", "audio", "vision", "random", "audiovisual_best"}
    assert np.array(curve["confusion_final"]["counts"]).sum() == 2 * 24
    assert (out / "classify.png").stat().st_size > 20_000 and (out / "confusion.png").stat().st_size > 20_000


def _row(table, i):
    from caver_cli.store import Sample

    c = table.columns
    return Sample(ok=True, scene=str(c["scene"][i]), scene_index=int(c["scene_index"][i]), step=i, strategy="testset",
                  t_start=0.0, t_end=0.0, object=str(c["object"][i]), part=str(c["part"][i]),
                  material=str(c["material"][i]), point=c["point"][i],
                  visual={k: v[i] for k, v in table.visual().items()}, clip=c["audio/clip"][i], mcep=c["audio/mcep"][i],
                  peak=float(c["peak"][i]))


def test_train_then_predict_a_new_strike(world):
    import soundfile as sf

    folder, store, _ = world
    model = folder / "materials.pt"
    trained = json.loads(run_caver("classify", "train", str(store), "-o", str(model), "--json", check=True).stdout)
    assert trained["samples"] == 48 and set(trained["models"]) == {"audiovisual", "audio", "vision"}
    wav = folder / "hit.wav"
    sf.write(wav, recording("plastic", np.random.default_rng(123)), SR)
    alone = json.loads(run_caver("classify", "predict", str(model), "--audio", str(wav), "--json", check=True).stdout)
    assert alone["model"] == "audio" and alone["material"] == "plastic" and "look" not in alone
    assert sum(alone["probabilities"].values()) == pytest.approx(1, abs=1e-5)
    assert list(alone["probabilities"])[0] == "plastic"  # most probable first
    # the audiovisual model looks at the point in the store's captures: this synthetic store has none
    point = [str(v) for v in OBJECTS["white-plastic-mug"][2]]
    blind = run_caver("classify", "predict", str(model), "--audio", str(wav), "--store", str(store), "--point", *point)
    assert blind.returncode == 2 and "holds no segmented capture to see the point in" in blind.stderr


@pytest.mark.parametrize("args, message", [
    (["predict", "nowhere.pt", "--audio", "x.wav"], "no model file at nowhere.pt"),
    (["predict", "m.pt", "--audio", "x.wav", "--point", "0", "0", "0"], "--store and --point go together"),
    (["curve", "STORE"], "no test set for environment 'toyroom'"),
    (["train", "STORE", "-o", "m.pt", "--labels", "LABELS"], "unknown material 'unobtainium'"),
    (["curve", "STORE", "--testset", "TEST", "--steps", "ten"], "is not a comma-separated list"),
])
def test_errors_are_one_line(world, tmp_path, args, message):
    folder, store, test = world
    labels = tmp_path / "labels.csv"
    labels.write_text("row,material\n0,unobtainium\n")
    args = [{"STORE": str(store), "TEST": str(test), "LABELS": str(labels)}.get(a, a) for a in args]
    proc = run_caver("classify", *args, cwd=tmp_path)
    assert proc.returncode == 2, proc.stderr
    lines = [ln for ln in proc.stderr.splitlines() if ln.strip() and "pkg_resources" not in ln]
    assert message in proc.stderr and len(lines) == 1, proc.stderr


def test_a_store_without_materials_is_one_line(tmp_path):
    store, test = make_world(tmp_path, n=6, n_test=2, labelled=False)
    proc = run_caver("classify", "train", str(store), "-o", str(tmp_path / "m.pt"))
    assert proc.returncode == 2 and "has no material labels" in proc.stderr and "--labels" in proc.stderr
