"""caver evaluate-mcd: the fast curve equals memory retrieval, test points join with their scene,
the paired comparison, the baselines, and the command's outputs."""

from __future__ import annotations

import json

import numpy as np
import pytest

from caver_cli.config import load_config
from caver_cli.store import Sample, SampleStore, Weights
from caver_cli.tasks.evaluate import RunCurve, curve, curve_by_memory, paired_comparison, retrieval_floor
from caver_cli.vision.features import COMPONENTS
from tests.conftest import run_caver


def _sample(i, scene, obj, rng, centre):
    """A strike whose features and sound both depend on the object (so retrieval can learn it)."""
    return Sample(ok=True, scene=f"s{scene}", scene_index=scene, step=i, strategy="curious", t_start=i, t_end=i,
                  object=obj, part="body", material="wood",
                  visual={c: (centre + rng.normal(scale=0.3, size=16)).astype(np.float32) for c in COMPONENTS},
                  mcep=(centre[:1] + rng.normal(scale=0.2, size=(6, 14))).astype(np.float32))


def _world(tmp_path, n_objects=6, per_scene=8, seed=0):
    rng = np.random.default_rng(seed)
    centres = {f"o{k}": rng.normal(scale=3.0, size=16) for k in range(n_objects)}
    path = tmp_path / f"run{seed}.h5"
    with SampleStore.create(path, config={}, seed=seed, run={"environment": "toy", "strategy": "curious"}) as store:
        store.set_weights(Weights({c: 1.0 + i for i, c in enumerate(COMPONENTS)}, {"source": "test"}))
        step = 0
        for scene in range(2):
            for _ in range(per_scene):
                obj = f"o{int(rng.integers(n_objects // 2)) + scene * (n_objects // 2)}"
                store.append(_sample(step, scene, obj, rng, centres[obj]))
                store.commit()
                step += 1
        tests = [_sample(j, scene, f"o{k + scene * (n_objects // 2)}", rng, centres[f"o{k + scene * (n_objects // 2)}"])
                 for scene in range(2) for k in range(n_objects // 2) for j in range(2)]
        store.put_testset("toy", tests)
        table = store.testset("toy")
    return path, table


def test_fast_curve_equals_rebuilding_the_memory_for_every_k(tmp_path):
    path, table = _world(tmp_path)
    cfg = load_config().memory
    fast = curve(path, table, cfg, include_c0=False)
    slow = curve_by_memory(path, table, cfg, include_c0=False)
    np.testing.assert_allclose(fast.mcd, slow, rtol=1e-5)
    assert fast.mcd[-1] < fast.mcd[0]


def test_test_points_join_when_their_scene_starts(tmp_path):
    path, table = _world(tmp_path)
    run = curve(path, table, load_config().memory, include_c0=False)
    assert run.boundaries() == [8]
    scene0 = table.columns["scene_index"] == 0
    # during scene 0 only scene-0 test points count: objects o3..o5 never appear in the breakdown's early part
    assert np.isfinite(run.mcd).all() and scene0.sum() == 6
    assert set(run.per_object_final) == {f"o{k}" for k in range(6)}


def test_floor_and_random_clip_bracket_the_curve(tmp_path):
    path, table = _world(tmp_path)
    run = curve(path, table, load_config().memory, include_c0=False)
    floor = retrieval_floor(table, include_c0=False)
    # perfect retrieval from the run's memory is a strict floor; random retrieval is the ceiling
    assert run.best_possible_mcd <= run.mcd[-1] < run.random_clip_mcd
    assert floor["same_part"] < run.random_clip_mcd


def test_paired_comparison_reports_mean_difference_and_bootstrap_interval():
    curves = []
    for seed in range(8):
        base = np.linspace(20, 10, 30)
        curves.append(RunCurve("", "toy", "curious", seed, base - 1.0 - 0.1 * seed, np.zeros(30, int)))
        curves.append(RunCurve("", "toy", "random", seed, base, np.zeros(30, int)))
    (row,) = paired_comparison(curves)
    assert row["baseline"] == "random" and row["runs"] == 8
    assert row["mean_auc_difference_db"] == pytest.approx(-1.35)
    lo, hi = row["ci95_db"]
    assert lo <= -1.35 <= hi < 0 and row["reference_better_in"] == 8


def test_command_writes_table_json_and_plot(tmp_path):
    path, _ = _world(tmp_path)
    out = tmp_path / "eval"
    proc = run_caver("evaluate-mcd", str(path), "--testset", "toy", "--out", str(out), "--json", check=True)
    report = json.loads(proc.stdout)
    (run,) = report["runs"]
    assert len(run["curve_db"]) == 16 and run["scene_boundaries"] == [8]
    assert set(run["per_object_final_db"]) == {f"o{k}" for k in range(6)}
    assert (out / "mcd.png").stat().st_size > 10_000 and json.loads((out / "mcd.json").read_text())["runs"]
    table = run_caver("evaluate-mcd", str(path), "--testset", "toy", "--out", str(out), check=True).stdout
    assert "floor: same-part strike" in table


def test_missing_test_set_is_one_clear_line(tmp_path):
    path, _ = _world(tmp_path)
    proc = run_caver("evaluate-mcd", str(path), "--testset", "nope")
    assert proc.returncode == 2 and "no test set 'nope'" in proc.stderr
    proc = run_caver("evaluate-mcd", str(path), "--testset", str(tmp_path / "nope.h5"))
    assert proc.returncode == 2 and f"no test set at {tmp_path / 'nope.h5'}" in proc.stderr
    assert "caver testset make --scene ENVIRONMENT -o" in proc.stderr


@pytest.mark.slow
def test_a_scene_file_named_unlike_its_environment_runs_end_to_end(tmp_path):
    """Default stores and test sets are named by the environment's name, which the stores record and
    later commands look up, not by the scene file's name."""
    import yaml

    from tests.explore_helpers import FAST, small_environment

    env = yaml.safe_load(small_environment(tmp_path).read_text())
    (tmp_path / "my.yaml").write_text(yaml.safe_dump({**env, "name": "mine", "budget_per_scene": 1}, sort_keys=False))
    options = [a for o in FAST for a in ("--set", o)]
    run_caver(*options, "evaluate-mcd", "--scene", "my.yaml", "--strategies", "curious", "--runs", "1", cwd=tmp_path,
              check=True)
    store = tmp_path / "runs" / "mine-curious-s0" / "store.h5"
    assert store.exists() and (tmp_path / "runs" / "mine-testset.h5").exists()
    again = json.loads(run_caver("evaluate-mcd", str(store), "--json", cwd=tmp_path, check=True).stdout)
    assert [r["environment"] for r in again["runs"]] == ["mine"]


def test_two_scene_files_of_one_environment_name_are_refused_before_any_work(tmp_path):
    """Their runs and test sets would share the default paths runs/mine-..."""
    import yaml

    from tests.explore_helpers import small_environment

    env = yaml.safe_load(small_environment(tmp_path).read_text())
    for name in ("a.yaml", "b.yaml"):
        (tmp_path / name).write_text(yaml.safe_dump({**env, "name": "mine"}, sort_keys=False))
    before = sorted(p.name for p in tmp_path.iterdir())
    proc = run_caver("evaluate-mcd", "--scene", "a.yaml,b.yaml", "--runs", "1", cwd=tmp_path)
    assert proc.returncode == 2 and "--scene names the environment 'mine' twice" in proc.stderr
    assert sorted(p.name for p in tmp_path.iterdir()) == before


@pytest.mark.parametrize("strategies, fragment", [("curious,bogus", "unknown strategy 'bogus'"),
                                                  (",", "names no strategy")])
def test_a_bad_strategy_list_is_refused_before_any_work(tmp_path, strategies, fragment):
    """It used to be noticed only after the test set was built and a store for the bad strategy was made
    (an empty list crashed in a worker)."""
    proc = run_caver("evaluate-mcd", "--scene", "kitchen", "--strategies", strategies, "--runs", "1",
                     cwd=tmp_path)
    assert proc.returncode == 2 and fragment in proc.stderr, proc.stderr
    assert proc.stderr.strip().count("\n") == 0 and list(tmp_path.iterdir()) == []


@pytest.mark.slow
def test_testset_make_strikes_every_visible_part(tmp_path):
    from tests.explore_helpers import small_environment

    env = small_environment(tmp_path)
    out = tmp_path / "test.h5"
    report = json.loads(run_caver("testset", "make", "--scene", str(env), "-o", str(out), "--json", check=True).stdout)
    with SampleStore.open(out) as store:
        table = store.testset("small-kitchen")
    parts = set(zip(table.columns["object"], table.columns["part"]))
    assert {("white-ceramic-mug", "body"), ("glass-jar", "lid"), ("rubber-mat", "mat"),
            ("wooden-cutting-board", "board")} <= parts
    assert report["samples"] == len(table) and set(table.columns["scene_index"]) == {0, 1}
    assert set(table.columns["material"]) >= {"ceramic", "glass", "metal", "wood", "rubber", "plastic"}
