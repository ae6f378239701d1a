"""`caver testset from-csv`, the real robot's path to a test set: strikes recorded as wavs at pixels of a
store's captures become a test set through the exploration's own feature code; a recorded test set is
replaced only when asked, and a bad row is one line naming it."""

from __future__ import annotations

import json
import shutil

import numpy as np
import pytest
import soundfile as sf

from caver_cli.store import SampleStore
from tests.conftest import run_caver

pytestmark = pytest.mark.slow


@pytest.fixture(scope="module")
def recorded(tmp_path_factory, small_exploration):
    """A one-sample-per-scene exploration, and a CSV of one 'recorded' strike on a pixel of its first capture
    (the sound: the exploration's first stored clip at its level, between quiet room noise)."""
    folder = tmp_path_factory.mktemp("from-csv")
    store = folder / "store.h5"
    shutil.copyfile(small_exploration, store)  # the test sets are written into it
    with SampleStore.open(store) as holder:
        capture = holder.capture(0)
        row = int(np.flatnonzero(holder.column("ok"))[0])
        clip, peak = holder.column("audio/clip")[row], float(holder.column("peak")[row])
        sr = int(holder.config["audio"]["sample_rate"])
    ids, counts = np.unique(capture.segmentation[capture.segmentation > 0], return_counts=True)
    label = int(ids[np.argmax(counts)])
    vs, us = np.nonzero(capture.segmentation == label)
    u, v = int(np.median(us)), int(np.median(vs))
    obj, part = capture.segment_labels[label]
    noise = np.random.default_rng(0).normal(scale=1e-4, size=sr // 2).astype(np.float32)
    sf.write(folder / "hit.wav", np.concatenate([noise, clip * peak, noise]), sr)
    lines = ["wav,capture,u,v,object,part,material", f"hit.wav,0,{u},{v},{obj},{part},wood"]
    (folder / "strikes.csv").write_text("\n".join(lines) + "\n")
    return {"store": store, "folder": folder, "csv": folder / "strikes.csv", "row": lines[1]}


def test_recorded_strikes_become_a_test_set_replaced_only_when_asked(recorded):
    store, csv = str(recorded["store"]), str(recorded["csv"])
    made = json.loads(run_caver("testset", "from-csv", csv, "--store", store, "--json", check=True).stdout)
    assert made["samples"] == 1 and made["name"] == "recorded"
    with SampleStore.open(recorded["store"]) as holder:
        table = holder.testset("recorded")
        assert table.columns["material"][0] == "wood" and table.meta["source"] == csv
        assert set(table.visual()) == set(holder.visual_components)
    again = run_caver("testset", "from-csv", csv, "--store", store)
    assert again.returncode == 2 and "already holds test set 'recorded', recorded from" in again.stderr
    assert run_caver("testset", "from-csv", csv, "--store", store, "--replace").returncode == 0


@pytest.mark.parametrize("column, value, message", [
    (6, "unobtainium", "unknown material 'unobtainium'"),
    (2, "9999", "lies outside capture 0"),
    (0, "missing.wav", "no such audio file"),
])
def test_a_bad_row_is_one_line_naming_it(recorded, column, value, message):
    fields = recorded["row"].split(",")
    fields[column] = value
    bad = recorded["folder"] / "bad.csv"
    bad.write_text("wav,capture,u,v,object,part,material\n" + ",".join(fields) + "\n")
    proc = run_caver("testset", "from-csv", str(bad), "--store", str(recorded["store"]), "--name", "bad")
    assert proc.returncode == 2 and message in proc.stderr, proc.stderr
    assert len(proc.stderr.strip().splitlines()) == 1
    with SampleStore.open(recorded["store"]) as holder:
        assert "bad" not in holder.testset_names()


def test_a_standalone_test_set_is_refused_when_vision_settings_differ_from_the_stores(recorded, tmp_path):
    """Written to its own file, the test set still holds features of the store's captures, to be compared
    with the store's samples: computed with other vision settings, they would not compare."""
    out = tmp_path / "recorded.h5"
    proc = run_caver("--set", "vision.crop_margin=0.3", "testset", "from-csv", str(recorded["csv"]), "--store",
                     str(recorded["store"]), "-o", str(out))
    assert proc.returncode == 2 and "was made with other vision settings than this run's" in proc.stderr
    assert "--set vision.crop_margin=" in proc.stderr and not out.exists()
