"""The sample store: round trips, growth, structural changes, bad inputs that leave files untouched."""

from __future__ import annotations

import datetime
import hashlib
import json
from pathlib import Path

import h5py
import numpy as np
import pytest

from caver_cli import store as store_module
from caver_cli.errors import (
    CorruptStoreError,
    IncompatibleStoreError,
    StoreError,
    StoreLockedError,
    StoreNotFoundError,
)
from caver_cli.store import SampleStore, Weights, move_to_backup
from caver_cli.store_verify import verify_store
from tests.conftest import make_sample, run_caver


def _create(path, capacity=4):
    return SampleStore.create(path, config={"audio": {"x": 1}}, seed=7, run={"scene": "kitchen"},
                              capacity=capacity)


def _assert_same(a, b):
    for name in ("ok", "scene", "scene_index", "step", "failure", "object", "part", "material"):
        assert getattr(a, name) == getattr(b, name), name
    for name in ("point", "normal", "tool_pose", "timing", "pixel"):
        np.testing.assert_array_equal(np.asarray(getattr(a, name), getattr(b, name).dtype), getattr(b, name))
    if a.ok:
        np.testing.assert_array_equal(a.clip, b.clip)
        np.testing.assert_array_equal(a.mcep, b.mcep)
        for k in a.visual:
            np.testing.assert_array_equal(a.visual[k], b.visual[k])


def test_round_trip_through_growth(tmp_path):
    path = tmp_path / "s.h5"
    with _create(path, capacity=2) as store:
        for i in range(11):
            store.append(make_sample(i))
            store.commit({"step": i})
        assert store.capacity == 16
    with SampleStore.open(path) as store:
        assert len(store) == 11
        assert store.state == {"step": 10}
        assert store.seed == 7 and store.run == {"scene": "kitchen"} and store.config == {"audio": {"x": 1}}
        assert store.visual_components == ["obj_crop", "patch"]
        for i, got in enumerate(store.samples()):
            _assert_same(make_sample(i), got)
        assert store.column("ok").sum() == 9
        assert store.column("visual/patch").shape == (11, 16)
    assert verify_store(path) == []


def test_failed_samples_before_the_first_success(tmp_path):
    path = tmp_path / "s.h5"
    with _create(path) as store:
        failed = make_sample(3)
        assert not failed.ok
        store.append(failed)
        store.commit()
        store.append(make_sample(0))
        store.commit()
    with SampleStore.open(path) as store:
        assert store.column("ok").tolist() == [False, True]
        assert not store.column("audio/clip")[0].any()


def test_uncommitted_rows_are_not_visible(tmp_path):
    path = tmp_path / "s.h5"
    store = _create(path)
    store.append(make_sample(0))
    store.commit()
    store.append(make_sample(1))
    assert store.pending == 1
    store.close()
    with SampleStore.open(path) as store:
        assert len(store) == 1


def test_reader_follows_a_writer(tmp_path):
    path = tmp_path / "s.h5"
    writer = _create(path)
    writer.append(make_sample(0))
    writer.commit()
    reader = SampleStore.open(path, "r")
    assert len(reader) == 1
    writer.append(make_sample(1))
    writer.commit()
    reader.refresh()
    assert len(reader) == 2
    reader.close()
    writer.close()


def test_single_writer(tmp_path):
    path = tmp_path / "s.h5"
    with _create(path), pytest.raises(StoreLockedError):
        SampleStore.open(path, "r+")


def test_shape_mismatch_is_refused(tmp_path):
    with _create(tmp_path / "s.h5") as store:
        store.append(make_sample(0, dims=16))
        with pytest.raises(StoreError, match="shape"):
            store.append(make_sample(1, dims=8))


def test_captures_weights_and_testsets(tmp_path):
    path = tmp_path / "s.h5"
    with _create(path) as store:
        store.append(make_sample(0))
        store.commit()
        k = store.add_capture(scene="kitchen-0", scene_index=0, timestamp=1.5,
                              rgb=np.zeros((4, 5, 3), np.uint8), depth=np.ones((4, 5), np.float32),
                              intrinsics=np.eye(3), extrinsics=np.eye(4))
        store.set_weights(Weights({"obj_crop": 0.5, "patch": 2.0}, {"source": "fit-weights", "r2": 0.4}))
        store.put_testset("kitchen", [make_sample(i) for i in range(3)], {"points_per_part": 3})
        store.append(make_sample(1))
        store.commit()
    with SampleStore.open(path) as store:
        assert k == 0 and store.capture(0).rgb.shape == (4, 5, 3)
        assert store.weights().values == {"obj_crop": 0.5, "patch": 2.0}
        table = store.testset("kitchen")
        assert len(table) == 3 and table.meta == {"points_per_part": 3}
        assert table.columns["object"].tolist() == ["obj0", "obj1", "obj2"]
        assert len(store) == 2
    assert verify_store(path) == []


def test_create_refuses_to_overwrite(tmp_path):
    path = tmp_path / "s.h5"
    _create(path).close()
    with pytest.raises(StoreError, match="already exists"):
        _create(path)


def test_too_long_names_are_refused(tmp_path):
    sample = make_sample(0)
    sample.object = "x" * 100
    with _create(tmp_path / "s.h5") as store, pytest.raises(StoreError, match="longer than"):
        store.append(sample)


def test_stale_temporary_from_a_killed_restructure_is_removed(tmp_path):
    path = tmp_path / "s.h5"
    with _create(path) as store:
        store.append(make_sample(0))
        store.commit()
    stale = tmp_path / "s.h5.tmp-99999"
    stale.write_bytes(b"\x89HDF\r\n\x1a\n half a file")
    with SampleStore.open(path, "r+") as store:
        assert len(store) == 1
    assert not stale.exists()


def test_torn_commit_record_falls_back_to_the_previous_commit(tmp_path):
    """A kill inside the commit-record write: the CRC fails and the other slot still holds a commit."""
    path = tmp_path / "s.h5"
    with _create(path) as store:
        for i in range(3):
            store.append(make_sample(i))
            store.commit({"n": i})
        seq = store._seq
    with h5py.File(path, "r+", locking=False) as h5:
        slot = h5["state/commit"][seq % 2]
        slot[24:36] ^= 0xFF  # a half-written record: length, CRC and payload disagree
        h5["state/commit"][seq % 2] = slot
    with SampleStore.open(path) as store:
        assert len(store) == 2 and store.state == {"n": 1}
    assert verify_store(path) == []


def test_appends_write_no_hdf5_metadata(tmp_path):
    """A kill during an append cannot damage HDF5 structures, because appends never write them."""
    path = tmp_path / "s.h5"
    with _create(path, capacity=64) as store:
        store.append(make_sample(0))
        store.commit()
        regions = [(ds.id.get_offset(), ds.id.get_storage_size())
                   for ds in store._datasets.values()]
        slot = store.h5["state/commit"]
        regions.append((slot.id.get_offset(), slot.id.get_storage_size()))
    before = path.read_bytes()
    with SampleStore.open(path, "r+") as store:
        for i in range(1, 40):
            store.append(make_sample(i))
            store.commit({"i": i})
    after = path.read_bytes()
    assert len(before) == len(after)
    diff = np.nonzero(np.frombuffer(before, np.uint8) != np.frombuffer(after, np.uint8))[0]
    assert diff.size > 0
    inside = np.zeros(diff.shape, bool)
    for offset, size in regions:
        inside |= (diff >= offset) & (diff < offset + size)
    assert inside.all(), f"{(~inside).sum()} bytes changed outside raw data"


class _FrozenClock(datetime.datetime):
    """Every ``now()`` is the same second: what two quick ``--fresh`` runs see."""

    @classmethod
    def now(cls, tz=None):
        return cls(2024, 5, 1, 12, 0, 0, tzinfo=tz)


def test_backups_made_in_the_same_second_never_replace_one_another(tmp_path, monkeypatch):
    monkeypatch.setattr(store_module._dt, "datetime", _FrozenClock)
    path = tmp_path / "store.h5"
    backups = []
    for n in range(3):
        with _create(path) as store:
            for i in range(n + 1):
                store.append(make_sample(i))
            store.commit()
        backups.append(move_to_backup(path))
    assert not path.exists()
    assert [b.name for b in backups] == ["store.bak-20240501-120000.h5", "store.bak-20240501-120000-1.h5",
                                         "store.bak-20240501-120000-2.h5"]
    for n, backup in enumerate(backups):
        with SampleStore.open(backup) as store:
            assert len(store) == n + 1


def test_a_store_being_written_is_not_moved_to_a_backup(tmp_path):
    path = tmp_path / "store.h5"
    with _create(path), pytest.raises(StoreLockedError):
        move_to_backup(path)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["store.h5"]


# ---------------------------------------------------------------------- bad inputs, through the CLI
def _bad_files(tmp_path):
    good = tmp_path / "good.h5"
    with _create(good) as store:
        store.append(make_sample(0))
        store.commit()
    files = {
        "missing": (tmp_path / "missing.h5", StoreNotFoundError, "no store at"),
        "empty": (tmp_path / "empty.h5", CorruptStoreError, "is empty"),
        "not_hdf5": (tmp_path / "text.h5", CorruptStoreError, "not an HDF5 file"),
        "truncated": (tmp_path / "trunc.h5", CorruptStoreError, "truncated or corrupt"),
        "foreign": (tmp_path / "foreign.h5", IncompatibleStoreError, "not a CAVER store"),
        "newer": (tmp_path / "newer.h5", IncompatibleStoreError, "schema version 99"),
    }
    files["empty"][0].write_bytes(b"")
    files["not_hdf5"][0].write_text("hello, not a store\n")
    data = good.read_bytes()
    files["truncated"][0].write_bytes(data[: len(data) // 3])
    with h5py.File(files["foreign"][0], "w") as h5:
        h5["x"] = np.arange(3)
    newer = files["newer"][0]
    newer.write_bytes(data)
    with h5py.File(newer, "r+") as h5:
        h5.attrs["schema_version"] = 99
    return files


@pytest.mark.parametrize("kind", ["missing", "empty", "not_hdf5", "truncated", "foreign", "newer"])
def test_bad_store_files_give_one_line_and_stay_untouched(tmp_path, kind):
    path, error, fragment = _bad_files(tmp_path)[kind]
    digest = hashlib.sha256(path.read_bytes()).hexdigest() if path.exists() else None
    with pytest.raises(error, match=fragment):
        SampleStore.open(path, "r+")
    unsound = kind == "truncated"  # a damaged CAVER store; every other file is no store at all
    for command in (["store", "info", str(path)], ["store", "verify", str(path)]):
        proc = run_caver(*command)
        reported = command[1] == "verify" and unsound
        assert proc.returncode == (1 if reported else 2), proc.stderr
        text = proc.stdout if reported else proc.stderr
        assert fragment in text and "Traceback" not in text
        if not reported:
            assert proc.stderr.strip().count("\n") == 0
    after = hashlib.sha256(path.read_bytes()).hexdigest() if path.exists() else None
    assert after == digest
    assert sorted(p.name for p in tmp_path.iterdir() if ".tmp-" in p.name) == []


def test_verify_tells_a_wrong_path_from_an_unsound_store(tmp_path):
    """Exit 1 means "this store is not sound": a path that is no store is the user's mistake, exit 2,
    one line on stderr and, with --json, the error document on stdout (not a verify report)."""
    files = _bad_files(tmp_path)
    for path in (files["missing"][0], files["foreign"][0], tmp_path):
        proc = run_caver("store", "verify", str(path), "--json")
        assert proc.returncode == 2 and json.loads(proc.stdout) == {"error": proc.stderr.strip()[len("error: "):],
                                                                    "exit_code": 2}, proc.stdout
        assert proc.stderr.startswith("error:") and proc.stderr.strip().count("\n") == 0
    truncated = files["truncated"][0]
    proc = run_caver("store", "verify", str(truncated), "--json")
    assert proc.returncode == 1
    report = json.loads(proc.stdout)
    assert report["sound"] is False and "truncated or corrupt" in report["problems"][0]


@pytest.mark.parametrize("group,key,value,fragment", [
    ("", "seed", None, "lacks the attribute 'seed'"),
    ("", "run", None, "lacks the attribute 'run'"),
    ("", "config", "{not json", "unreadable attribute 'config'"),
    ("", "seed", "seven", "non-integer attribute 'seed'"),
    ("samples", "visual_components", None, "lacks the attribute 'visual_components' of '/samples'"),
])
def test_a_store_with_missing_metadata_is_unsound_not_a_traceback(tmp_path, group, key, value, fragment):
    """A hand-edited store that lost an attribute every reader uses: verify reports it (exit 1),
    info refuses it in one line (exit 2), and neither touches the file."""
    path = tmp_path / "s.h5"
    with _create(path) as store:
        store.append(make_sample(0))
        store.commit()
    with h5py.File(path, "r+") as h5:
        attrs = h5[group].attrs if group else h5.attrs
        del attrs[key]
        if value is not None:
            attrs[key] = value
    digest = hashlib.sha256(path.read_bytes()).hexdigest()
    verdict = run_caver("store", "verify", str(path))
    assert verdict.returncode == 1 and fragment in verdict.stdout, verdict.stdout
    info = run_caver("store", "info", str(path))
    assert info.returncode == 2 and fragment in info.stderr and "Traceback" not in info.stderr, info.stderr
    assert hashlib.sha256(path.read_bytes()).hexdigest() == digest


def test_info_and_verify_json(tmp_path):
    path = tmp_path / "s.h5"
    with _create(path) as store:
        for i in range(8):
            store.append(make_sample(i))
            store.commit()
    info = json.loads(run_caver("store", "info", str(path), "--json", check=True).stdout)
    assert info["samples"] == 8 and info["ok"] == 6 and info["failed"] == 2
    assert info["by"]["object"]["obj0"]["ok"] == 2
    assert info["failures"] == {"no_path": 2}
    verdict = json.loads(run_caver("store", "verify", str(path), "--json", check=True).stdout)
    assert verdict == {"path": str(path), "sound": True, "problems": []}
    table = run_caver("store", "info", str(path), check=True).stdout
    assert "samples per material" in table and "ceramic" in table


def test_creating_a_store_never_replaces_a_file_that_appeared_meanwhile(tmp_path, monkeypatch):
    """Two processes creating one store: the one that finishes second is refused, the first keeps its file."""
    path = tmp_path / "store.h5"
    real_publish = store_module._durable_publish

    def rival_first(tmp, target):
        target.write_bytes(b"the other process's store")
        real_publish(tmp, target)

    monkeypatch.setattr(store_module, "_durable_publish", rival_first)
    with pytest.raises(StoreError, match="a file already exists"):
        SampleStore.create(path, config={}, seed=0)
    assert path.read_bytes() == b"the other process's store"
    assert [p.name for p in tmp_path.iterdir()] == ["store.h5"]  # no temporary left behind


def test_a_store_opened_through_a_link_is_rewritten_in_place_of_its_target(tmp_path):
    real = tmp_path / "real.h5"
    with SampleStore.create(real, config={}, seed=0) as store:
        store.append(make_sample(0, fail_every=0))
        store.commit()
    link = tmp_path / "link.h5"
    link.symlink_to(real)
    with SampleStore.open(link, "r+") as store:
        store.put_testset("t", [make_sample(1, fail_every=0)])  # a rewrite swapped in beside the store
    assert link.is_symlink()
    with SampleStore.open(real) as store:
        assert store.testset_names() == ["t"] and len(store) == 1


def test_a_read_only_store_is_named_so_not_corrupt(tmp_path, monkeypatch):
    path = tmp_path / "store.h5"
    SampleStore.create(path, config={}, seed=0).close()
    real_access = store_module.os.access
    monkeypatch.setattr(store_module.os, "access", lambda p, mode: False if Path(p) == path else real_access(p, mode))
    with pytest.raises(StoreError, match="is read-only"):
        SampleStore.open(path, "r+")
