"""`caver datasets make-objectfolder-fixture` and `caver fit-weights` as a user runs them: on the fixture the
fitted weights rank held-out pairs' MCD better than uniform weights, the report shows both, the weights file
carries its provenance and is what `explore --weights` reads, and the saved samples refit from a store."""

from __future__ import annotations

import dataclasses
import json

import pytest

from tests.conftest import run_caver

pytestmark = pytest.mark.slow  # renders and encodes 14 objects (~40 s)

FAST = ("--set", "fit_weights.views=1", "--set", "fit_weights.points_per_view=12")


@pytest.fixture(scope="module")
def fitted(tmp_path_factory):
    work = tmp_path_factory.mktemp("fit")
    made = run_caver("datasets", "make-objectfolder-fixture", str(work / "of2"), "--json", check=True)
    run = run_caver(*FAST, "fit-weights", str(work / "of2"), "--out", str(work / "weights.yaml"),
                    "--save-samples", str(work / "samples.h5"), "--json", check=True)
    return work, json.loads(made.stdout), json.loads(run.stdout)


def test_fixture_command_writes_the_objectfolder_layout(fitted):
    work, made, _ = fitted
    assert len(made["objects"]) == 14
    lines = (work / "of2" / "objects.csv").read_text().splitlines()
    assert lines[0].startswith("1,ceramic_mug,") and lines[0].endswith(",Ceramic,None")
    assert {line.split(",")[3] for line in lines} == {"Ceramic", "Glass", "Plastic", "Steel", "Polycarbonate",
                                                      "Wood", "Iron"}
    for index in ("1", "14"):
        assert (work / "of2" / index / "model.obj").is_file() and (work / "of2" / index / "ObjectFile.pth").is_file()


def test_fitted_weights_beat_uniform_on_held_out_objects(fitted):
    _, _, report = fitted
    held = report["scores"]["held_out"]
    assert held["nnls"]["spearman"] > held["uniform"]["spearman"]
    assert held["nnls"]["r2"] > held["uniform"]["r2"]
    assert report["worse_than_uniform"] is False
    assert set(held) == {"uniform", "nnls", "least_squares"} and len(held["nnls"]["spearman_folds"]) == 4
    assert report["counts"]["objects"] == 14 and report["counts"]["samples"] == 14 * 12
    assert report["shared"] == [["obj_mask", "part_mask"], ["obj_crop", "part_crop"]]
    assert set(report["least_squares"]["weights"]) == set(report["weights"])
    assert all(v >= 0 for v in report["weights"].values()) and max(report["weights"].values()) > 0
    assert report["source"]["split"] == "objects" and report["source"]["skipped"] == {}


def test_weights_file_is_what_explore_reads(fitted):
    from caver_cli.config import load_config
    from caver_cli.memory import COMPONENTS, resolve_weights

    work, _, report = fitted
    memory_cfg = dataclasses.replace(load_config().memory, weights=str(work / "weights.yaml"))
    weights = resolve_weights(memory_cfg, COMPONENTS)  # what `caver explore --weights FILE` resolves
    assert weights.values == report["weights"]
    provenance = weights.provenance
    assert provenance["source"] == "fit-weights" and provenance["format"] == "objectfolder2"
    assert len(provenance["objects"]) == 14 and provenance["backbone"] == "mobilenet_v2"
    assert provenance["scores"]["held_out"]["nnls"]["spearman"] == report["scores"]["held_out"]["nnls"]["spearman"]
    assert provenance["counts"]["pairs"] == 20000


def test_saved_samples_refit_from_the_store(fitted):
    from caver_cli.store import SampleStore

    work, _, report = fitted
    with SampleStore.open(work / "samples.h5") as store:
        assert len(store) == report["counts"]["samples"]
        assert set(store.visual_components) == set(report["weights"])
    again = run_caver("fit-weights", "--store", str(work / "samples.h5"), "--pairs", "4000",
                      "--out", str(work / "refit.yaml"), check=True)
    text = again.stdout
    for expected in ("uniform (before)", "NNLS (after)", "least squares", "obj_mask = part_mask",
                     f"weights written to {work / 'refit.yaml'}"):
        assert expected in text
    assert (work / "refit.yaml").is_file()


def test_user_errors_are_one_line(tmp_path):
    neither = run_caver("fit-weights")
    assert neither.returncode == 2 and "give either a DATASET_DIR or --store PATH" in neither.stderr
    assert len(neither.stderr.strip().splitlines()) == 1
    empty = run_caver("fit-weights", str(tmp_path))
    assert empty.returncode == 2 and "is not an ObjectFolder data set" in empty.stderr
    (tmp_path / "objects.csv").write_text("1,statue,0.3,Marble,None\n")
    marble = run_caver("fit-weights", str(tmp_path), "--json")
    assert marble.returncode == 2 and "unknown material 'Marble'" in marble.stderr
    failure = json.loads(marble.stdout)  # with --json, the failure is the one JSON document on stdout
    assert failure["exit_code"] == 2 and "unknown material 'Marble'" in failure["error"]


def test_a_test_set_file_is_not_an_exploration_to_fit_on(tmp_path):
    from caver_cli.store import SampleStore
    from tests.conftest import make_sample

    testset = tmp_path / "kitchen-testset.h5"
    with SampleStore.create(testset, config={}, seed=0, run={"kind": "testset"}) as holder:
        holder.put_testset("kitchen", [make_sample(i, fail_every=0) for i in range(3)], {"environment": "kitchen"})
    proc = run_caver("fit-weights", "--store", str(testset), "-o", str(tmp_path / "w.yaml"))
    assert proc.returncode == 2 and "is a test-set file, not an exploration" in proc.stderr
    assert not (tmp_path / "w.yaml").exists()
