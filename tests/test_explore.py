"""caver explore: policies as the paper defines them, faults handled, resume equal to no interruption."""

from __future__ import annotations

import json
import shlex
import shutil
import signal
import subprocess
import sys
import time

import numpy as np
import pytest

from caver_cli.config import load_config
from caver_cli.explore.loop import ExploreOptions, run_exploration
from caver_cli.store import SampleStore
from tests.conftest import REPO, run_caver
from tests.explore_helpers import FAST, small_environment


def _explore(tmp_path, strategy, *overrides, seed=0, budget=None, name=None):
    env = small_environment(tmp_path)
    store = tmp_path / (name or f"{strategy}.h5")
    config = load_config(overrides=[*FAST, *overrides])
    summary = run_exploration(config, ExploreOptions(scene=str(env), strategy=strategy, seed=seed, store=store,
                                                     budget=budget))
    return summary, SampleStore.open(store)


def _objects_per_scene(store):
    ok, scenes, objects = store.column("ok"), store.column("scene"), store.column("object")
    return {s: [o for o, k, sc in zip(objects, ok, scenes) if k and sc == s] for s in dict.fromkeys(scenes)}


@pytest.mark.slow
@pytest.mark.parametrize("strategy", ["curious", "cycling"])
def test_cycling_rule_every_object_before_any_revisit(tmp_path, strategy):
    summary, store = _explore(tmp_path, strategy, budget=6)
    with store:
        assert summary.complete and all(s["ok"] == 6 for s in summary.scenes)
        for scene, objects in _objects_per_scene(store).items():
            detected = set(json.loads(store.h5["captures/0000"].attrs["objects"])) if scene == "small-1" else None
            first, second = objects[:3], objects[3:]
            assert len(set(first)) == 3 and len(set(second)) == 3, (scene, objects)
            if detected:
                assert set(first) == detected
        assert set(store.column("strategy")) == {strategy}
        assert verify(store.path) == []


def verify(path):
    from caver_cli.store_verify import verify_store

    return verify_store(path)


@pytest.mark.slow
def test_fault_injection_completes_the_budget_and_records_every_failure(tmp_path):
    summary, store = _explore(tmp_path, "curious", "robot.faults.motion=0.3", "robot.faults.missed_strike=0.3",
                              "robot.faults.mic_dropout=0.1", "exploration.max_attempts_per_sample=30", budget=3)
    with store:
        assert summary.complete and all(s["ok"] == 3 for s in summary.scenes)
        failure = store.column("failure")[~store.column("ok")]
        assert {"motion_fault", "no_impact", "tool_fault"} <= set(failure)
        assert (failure != "").all()
        assert verify(store.path) == []


@pytest.mark.slow
def test_a_scene_that_defeats_the_robot_is_named(tmp_path):
    summary, store = _explore(tmp_path, "curious", "robot.faults.motion=1.0", "exploration.max_attempts_per_sample=2",
                              budget=1)
    with store:
        assert summary.complete and summary.gave_up == ["small-1", "small-2"]
        assert [s["ok"] for s in summary.scenes] == [0, 0] and len(store) == 4
    assert summary.seconds_per_sample is None  # no successful sample to divide by


@pytest.mark.slow
def test_time_per_successful_sample_counts_perception(small_exploration, tmp_path):
    """Perception is charged to the step after a capture, before its t_start: the time per sample adds it."""
    store = tmp_path / "store.h5"
    shutil.copyfile(small_exploration, store)
    options = ExploreOptions(scene=str(small_exploration.parent / "small-kitchen.yaml"), strategy="curious", seed=0,
                             store=store, budget=1)
    summary = run_exploration(load_config(overrides=FAST), options)  # a finished run: resumed, nothing to do
    with SampleStore.open(store) as done:
        ok = done.column("ok")
        wall = float((done.column("t_end") - done.column("t_start")).sum())
        perception = float(done.column("timing")[:, 0].sum())
    assert summary.resumed_from == len(ok) and perception > 0
    assert summary.seconds_per_sample == pytest.approx((wall + perception) / ok.sum(), rel=1e-6)


@pytest.mark.slow
def test_a_finished_run_is_read_without_the_robot_or_a_writable_open(small_exploration, tmp_path, monkeypatch):
    """Resuming a finished run (classify and evaluate-mcd do it for every environment they are given) reads
    its store: no robot, no encoder, no lock, so it answers while another process holds the store open."""
    import caver_cli.robots.base as robots

    store = tmp_path / "store.h5"
    shutil.copyfile(small_exploration, store)
    options = ExploreOptions(scene=str(small_exploration.parent / "small-kitchen.yaml"), strategy="curious", seed=0,
                             store=store, budget=1)
    monkeypatch.setattr(robots, "make_adapter", lambda *a, **k: pytest.fail("a finished run needs no robot"))
    with SampleStore.open(store, "r+") as writer:  # holds the writers' lock
        n = len(writer)
        summary = run_exploration(load_config(overrides=FAST), options)
    assert summary.complete and summary.resumed_from == n and not summary.interrupted


def _columns(path):
    with SampleStore.open(path) as store:
        return {k: store.column(k) for k in ("ok", "failure", "object", "part", "point", "scene", "material",
                                              "audio/clip", "audio/mcep", "visual/patch")}


def _assert_same_samples(whole, resumed):
    """Column by column equality, with both runs' attempts listed when they differ."""
    a, b = _columns(whole), _columns(resumed)
    listing = "\n".join(f"{name}: " + ", ".join(f"{o}/{p}:{f or 'ok'}" for o, p, f in
                                                  zip(c["object"], c["part"], c["failure"]))
                        for name, c in (("uninterrupted", a), ("resumed", b)))
    for key in a:
        np.testing.assert_array_equal(a[key], b[key], err_msg=f"{key}\n{listing}")


@pytest.mark.slow
def test_kill_9_and_resume_equals_an_uninterrupted_run(tmp_path):
    env = small_environment(tmp_path)
    args = [*(a for o in FAST for a in ("--set", o)), "explore", "--scene", str(env), "--budget", "3", "--seed", "5"]
    whole = tmp_path / "whole.h5"
    run_caver(*args, "--store", str(whole), check=True)
    for attempt, target in enumerate((3, 2, 2)):
        cut = tmp_path / f"cut-{attempt}.h5"
        if _signal_after(args, cut, target) is not None:
            break
    else:
        pytest.fail("the run finished before it could be killed, three times: make it longer")
    with SampleStore.open(cut) as store:
        assert 0 < len(store) < len(SampleStore.open(whole))
    resumed = run_caver(*args, "--store", str(cut), "--json", check=True)
    assert json.loads(resumed.stdout)["resumed_from"] >= target
    _assert_same_samples(whole, cut)


def _signal_after(args: list[str], store_path, target: int, sig: int = signal.SIGKILL) -> tuple[int, str] | None:
    """Run ``caver ARGS --store STORE_PATH`` and send it ``sig`` once the store holds ``target`` samples
    (wherever in its next step it is then): its exit status and stdout, None when it ended first."""
    proc = subprocess.Popen([sys.executable, "-m", "caver_cli", *args, "--store", str(store_path)], cwd=REPO,
                            stdout=subprocess.PIPE, stderr=subprocess.DEVNULL, text=True)
    deadline = time.time() + 300
    while time.time() < deadline and proc.poll() is None:
        time.sleep(0.05)
        if store_path.exists():
            try:
                with SampleStore.open(store_path) as store:
                    if len(store) >= target:
                        break
            except Exception:  # mid-creation or mid-rewrite: try again
                continue
    finished = proc.poll() is not None
    proc.send_signal(sig)
    stdout, _ = proc.communicate()
    return None if finished else (proc.returncode, stdout)


def test_ctrl_c_commits_the_strike_prints_the_resume_command_and_exits_130(tmp_path):
    env = small_environment(tmp_path)
    args = [*(a for o in FAST for a in ("--set", o)), "explore", "--scene", str(env), "--budget", "3", "--seed", "5",
            "--json"]
    for attempt in range(3):
        stopped = _signal_after(args, tmp_path / f"stopped-{attempt}.h5", 2, signal.SIGINT)
        if stopped is not None:
            break
    else:
        pytest.fail("the run finished before it could be interrupted, three times: make it longer")
    status, stdout = stopped
    assert status == 130  # a script chaining `explore && evaluate-mcd` must not go on with half a run
    report = json.loads(stdout)
    assert report["interrupted"] and not report["complete"] and "--budget 3" in report["resume_command"]
    # the printed command resumes the run as it is, global --set options and all
    words = shlex.split(report["resume_command"])
    assert words[:3] == ["caver", "--set", FAST[0]]
    resumed = json.loads(run_caver(*words[1:], "--json", check=True).stdout)
    assert resumed["complete"] and resumed["resumed_from"] > 0 and resumed["resume_command"] is None


def test_a_store_of_another_run_is_refused_with_the_difference(tmp_path):
    env = small_environment(tmp_path)
    store = tmp_path / "s.h5"
    SampleStore.create(store, config=load_config().to_dict(), seed=0,
                       run={"kind": "exploration", "strategy": "random"}).close()
    proc = run_caver("explore", "--scene", str(env), "--strategy", "curious", "--store", str(store))
    assert proc.returncode == 2
    assert "was made by a different run" in proc.stderr and "strategy" in proc.stderr
    assert proc.stderr.strip().count("\n") == 0


@pytest.mark.parametrize("bad", [("--strategy", "curios"), ("--robot", "panda"), ("--weights", "nope.yaml")])
def test_a_bad_option_creates_moves_and_changes_no_store(tmp_path, bad):
    """A bad option used to be noticed only after the store was made (recording the bad strategy, so the
    corrected rerun was refused) or, with --fresh, after the real store was moved aside."""
    env = small_environment(tmp_path)
    bad = (bad[0], str(tmp_path / bad[1])) if bad[0] == "--weights" else bad
    new = tmp_path / "new.h5"
    proc = run_caver("explore", "--scene", str(env), *bad, "--store", str(new))
    assert proc.returncode == 2 and proc.stderr.strip().count("\n") == 0, proc.stderr
    assert not new.exists()
    old = tmp_path / "old.h5"
    SampleStore.create(old, config=load_config().to_dict(), seed=0, run={"kind": "exploration"}).close()
    before = old.read_bytes()
    proc = run_caver("explore", "--scene", str(env), *bad, "--store", str(old), "--fresh")
    assert proc.returncode == 2, proc.stderr
    assert old.read_bytes() == before
    assert sorted(p.name for p in tmp_path.iterdir()) == ["old.h5", "small-kitchen.yaml"]


def test_fresh_runs_in_quick_succession_each_keep_the_previous_store(tmp_path):
    """Two --fresh runs in the same second used to give both backups one name: the second replaced the first."""
    from caver_cli.explore.loop import Exploration
    from caver_cli.memory import uniform_weights

    env = small_environment(tmp_path)
    store = tmp_path / "s.h5"
    options = ExploreOptions(scene=str(env), strategy="curious", seed=0, store=store, fresh=True)
    backups = []
    for n in range(3):
        exploration = Exploration(load_config(overrides=FAST), options)
        with exploration._open_store(uniform_weights()) as opened:
            opened.commit({"run": n})
        backups.append(exploration.backup)
    assert backups[0] is None and len(set(backups[1:])) == 2
    for n, backup in enumerate(backups[1:]):
        with SampleStore.open(backup) as kept:
            assert kept.state == {"run": n}
    with SampleStore.open(store) as current:
        assert current.state == {"run": 2}


def test_only_sampling_settings_decide_whether_a_store_resumes():
    from caver_cli.explore.loop import run_differences

    config = load_config().to_dict()
    run = {"environment": "kitchen", "strategy": "curious"}
    other = json.loads(json.dumps(config))
    other["store"]["fsync"] = not other["store"]["fsync"]
    other["vision"]["threads"] = 1
    other.pop("fit_weights", None)
    other["a_future_section"] = {"x": 1}
    assert run_differences(run, other, run, config) == []
    other["vision"]["backbone"] = "resnet18"
    assert run_differences(run, other, run, config) == ["vision.backbone: stored 'resnet18', now 'mobilenet_v2'"]
    assert run_differences({**run, "strategy": "random"}, config, run, config)[0].startswith("strategy")
    # the strike detector's levels (from a calibration file the config only names) are part of the run;
    # a store made before they were recorded resumes as before
    calibrated = {**run, "detection_levels": [-60.0, 6.0]}
    edited = {**run, "detection_levels": [-60.0, 40.0]}
    assert run_differences(calibrated, config, edited, config) == [
        "detection_levels: stored [-60.0, 6.0], now [-60.0, 40.0]"]
    assert run_differences(run, config, edited, config) == []


@pytest.mark.slow
def test_resume_after_a_kill_between_a_capture_and_its_first_commit(tmp_path):
    """A kill right after a scene's capture is stored (atomically) and before its first sample commits
    leaves an orphan capture; the resumed run captures again and must still take the same samples."""
    from caver_cli.explore.loop import Exploration

    env = small_environment(tmp_path)
    config = load_config(overrides=FAST)
    whole = tmp_path / "whole.h5"
    run_exploration(config, ExploreOptions(scene=str(env), strategy="curious", seed=2, store=whole, budget=2))
    cut = tmp_path / "cut.h5"
    options = ExploreOptions(scene=str(env), strategy="curious", seed=2, store=cut, budget=2)
    oks = []

    def stop_after_the_first_scene(sample, scene_name):
        oks.append(sample.ok)
        if sum(oks) == 2:
            exploration.stop()

    exploration = Exploration(config, options, progress=stop_after_the_first_scene)
    exploration.run()
    with SampleStore.open(cut, "r+") as store:  # what the killed process had written: the next capture
        first = store.capture(0)
        store.add_capture(scene="small-2", scene_index=1, timestamp=first.timestamp, rgb=first.rgb,
                          depth=first.depth, intrinsics=first.intrinsics, extrinsics=first.extrinsics,
                          objects=first.objects, segmentation=first.segmentation,
                          segment_labels=first.segment_labels)
    run_exploration(config, options)
    _assert_same_samples(whole, cut)
