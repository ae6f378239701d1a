"""Outputs never replace a store or a command's own input, and a bad output path is one line before any work."""

from __future__ import annotations

import hashlib
import os
from pathlib import Path

import pytest

from caver_cli.errors import OutputError
from caver_cli.output_paths import check_output_file, check_output_folder
from caver_cli.store import SampleStore
from tests.conftest import make_sample, run_caver


def _store(path: Path, n: int = 3) -> Path:
    with SampleStore.create(path, config={}, seed=0, run={"environment": "kitchen"}) as store:
        for i in range(n):
            store.append(make_sample(i, fail_every=0))
        store.commit()
    return path


def _digest(path: Path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


def test_an_output_may_not_replace_a_store_or_an_input(tmp_path):
    store = _store(tmp_path / "s.h5")
    with pytest.raises(OutputError, match="holds a CAVER store"):
        check_output_file(store, "weights file")
    wav = tmp_path / "song.wav"
    wav.write_bytes(b"RIFF")
    with pytest.raises(OutputError, match="an input of this command"):
        check_output_file(wav, "performance", inputs=(None, wav))
    plain = tmp_path / "old.yaml"
    plain.write_text("a: 1\n")
    assert check_output_file(plain, "weights file", suffixes=(".yaml",)) == plain  # an old output is replaced


def test_an_output_path_is_checked_for_its_format_folder_and_permissions(tmp_path):
    with pytest.raises(OutputError, match="not a .png file"):
        check_output_file(tmp_path / "k.txt", "scene image", suffixes=(".png",))
    with pytest.raises(OutputError, match="is a folder"):
        check_output_file(tmp_path, "model file")
    blocker = tmp_path / "file"
    blocker.write_text("x")
    with pytest.raises(OutputError, match="it is a file, not a folder"):
        check_output_file(blocker / "deeper" / "m.pt", "model file")
    with pytest.raises(OutputError, match="is a file"):
        check_output_folder(blocker, "plots")
    assert check_output_folder(tmp_path / "new" / "plots", "plots") == tmp_path / "new" / "plots"
    assert not (tmp_path / "new").exists()  # checking creates nothing


def test_an_unwritable_folder_is_refused():
    # /proc takes no new files, whoever asks (a chmod'ed folder would not stop root)
    with pytest.raises(OutputError, match="cannot write the model file in /proc"):
        check_output_file(Path("/proc/m.pt"), "model file")


@pytest.mark.parametrize("args", [
    ("calibrate", "-o", "{store}"),
    ("fit-weights", "--store", "{store}", "-o", "{store}"),
    ("classify", "train", "{store}", "-o", "{store}"),
    ("testset", "make", "--scene", "kitchen", "-o", "{store}"),
])
def test_no_command_writes_over_an_exploration_store(tmp_path, args):
    store = _store(tmp_path / "store.h5")
    before = _digest(store)
    proc = run_caver(*(a.format(store=store) for a in args))
    assert proc.returncode == 2, proc.stderr
    assert "Traceback" not in proc.stderr
    assert len(proc.stderr.strip().splitlines()) == 1, proc.stderr
    assert _digest(store) == before


def test_a_recorded_test_set_is_replaced_only_when_asked(tmp_path):
    from caver_cli.config import load_config
    from caver_cli.tasks.testset import write_testset

    config = load_config()
    samples = [make_sample(i, fail_every=0) for i in range(2)]
    recorded = {"source": "strikes.csv"}
    store = _store(tmp_path / "store.h5")
    write_testset(samples, recorded, name="recorded", out=None, store=store, config=config, seed=0)
    with pytest.raises(OutputError, match="recorded from strikes.csv"):
        write_testset(samples[:1], recorded, name="recorded", out=None, store=store, config=config, seed=0)
    write_testset(samples[:1], recorded, name="recorded", out=None, store=store, config=config, seed=0,
                  replace_recorded=True)
    with SampleStore.open(store) as holder:
        assert len(holder.testset("recorded").columns["ok"]) == 1
        assert len(holder) == 3  # the exploration's samples are untouched

    standalone = tmp_path / "ts.h5"
    write_testset(samples, {"source": "simulator oracle"}, name="kitchen", out=standalone, store=None,
                  config=config, seed=0)
    write_testset(samples[:1], {"source": "simulator oracle"}, name="kitchen", out=standalone, store=None,
                  config=config, seed=0)  # simulated: remade
    with SampleStore.open(standalone) as holder:
        assert len(holder.testset("kitchen").columns["ok"]) == 1
    with pytest.raises(OutputError, match="holds test set 'kitchen', which test set 'recorded' would replace"):
        write_testset(samples, recorded, name="recorded", out=standalone, store=None, config=config, seed=0)
    with SampleStore.open(standalone) as holder:
        assert holder.testset_names() == ["kitchen"]
    write_testset(samples, recorded, name="recorded", out=standalone, store=None, config=config, seed=0,
                  replace_recorded=True)
    with SampleStore.open(standalone) as holder:
        assert holder.testset_names() == ["recorded"]
    with pytest.raises(OutputError, match="holds an exploration"):
        write_testset(samples, {"source": "simulator oracle"}, name="kitchen", out=store, store=None,
                      config=config, seed=0, replace_recorded=True)


def test_the_fixture_is_not_written_into_someone_elses_folder(tmp_path):
    folder = tmp_path / "objectfolder"
    folder.mkdir()
    (folder / "objects.csv").write_text("1,real-cup,0.1,Ceramic,http://x\n")
    proc = run_caver("datasets", "make-objectfolder-fixture", str(folder))
    assert proc.returncode == 2 and "not an earlier fixture" in proc.stderr
    assert (folder / "objects.csv").read_text().startswith("1,real-cup")


def test_a_binary_file_given_as_a_csv_is_one_clear_error(tmp_path):
    from caver_cli.datasets.csv_table import read_csv_rows
    from caver_cli.errors import DatasetError

    wav = tmp_path / "tap.wav"
    wav.write_bytes(b"RIFF\x24\x00\x00\x00WAVEfmt \x10\x00\x00\x00\x01\x00\x01\x00\x44\xac\xff\xfe")
    with pytest.raises(DatasetError, match="not a text CSV file"):
        read_csv_rows(wav, "labels file", columns=("row", "material"), missing_hint="", example="row,material")
    good = tmp_path / "labels.csv"
    good.write_text("row,material\n0,wood\n1,metal\n")
    rows = read_csv_rows(good, "labels file", columns=("row", "material"), missing_hint="", example="row,material")
    assert rows == [(2, {"row": "0", "material": "wood"}), (3, {"row": "1", "material": "metal"})]
    with pytest.raises(DatasetError, match="missing time_s"):
        read_csv_rows(good, "truth file", columns=("time_s", "label"), missing_hint="", example="time_s,label")


@pytest.mark.parametrize("command", [("evaluate-mcd",), ("classify", "curve")])
def test_a_report_folder_that_is_a_file_is_refused_before_any_work(tmp_path, command):
    store = _store(tmp_path / "store.h5")
    blocker = tmp_path / "report"
    blocker.write_text("notes\n")
    proc = run_caver(*command, str(store), "--out", str(blocker), "--json")
    assert proc.returncode == 2 and "is a file. Pass a folder path" in proc.stderr, proc.stderr
    assert blocker.read_text() == "notes\n"


def test_a_link_in_a_report_folder_does_not_lead_the_report_into_a_store(tmp_path):
    store = _store(tmp_path / "store.h5")
    before = _digest(store)
    report = tmp_path / "report"
    report.mkdir()
    (report / "mcd.json").symlink_to(store)
    proc = run_caver("evaluate-mcd", str(store), "--out", str(report))
    assert proc.returncode == 2 and "holds a CAVER store" in proc.stderr, proc.stderr
    assert _digest(store) == before


@pytest.mark.parametrize("args, message", [
    (("fit-weights", "--store", "{store}", "-o", "{dir}/same.yaml", "--save-samples", "{dir}/same.yaml"),
     "--save-samples and --out name one file"),
    (("--config", "{dir}/my.yaml", "calibrate", "-o", "{dir}/my.yaml"), "an input of this command"),
    (("--config", "{dir}/my.yaml", "fit-weights", "--store", "{store}", "-o", "{dir}/my.yaml"),
     "an input of this command"),
    (("explore", "--scene", "kitchen", "--store", "{testset}", "--fresh"), "is a test-set file, not an exploration"),
    (("classify", "train", "{testset}", "-o", "{dir}/m.pt"), "is a test-set file, not an exploration"),
    (("testset", "make", "--scene", "garage", "--store", "{store}"), "is an exploration of 'kitchen', not of 'garage'"),
    (("imitate", "placement", "{dir}/demo.wav", "--on", "plate", "--levels", "loud"), "unknown level mode 'loud'"),
    (("demo-audio", "song", "--instrument", "xylophone", "--notes", "E", "--snr-db", "nan", "-o", "{dir}/s.wav"),
     "is not a number of decibels"),
])
def test_more_mistakes_are_refused_before_anything_is_written(tmp_path, args, message):
    store = _store(tmp_path / "store.h5")
    testset = tmp_path / "testset.h5"
    with SampleStore.create(testset, config={}, seed=0, run={"kind": "testset"}) as holder:
        holder.put_testset("kitchen", [make_sample(i, fail_every=0) for i in range(2)], {"environment": "kitchen"})
    (tmp_path / "my.yaml").write_text("exploration:\n  budget_per_scene: 5\n")
    (tmp_path / "demo.wav").write_bytes(b"RIFF")
    before = {p.name: _digest(p) for p in tmp_path.iterdir()}
    proc = run_caver(*(a.format(store=store, dir=tmp_path, testset=testset) for a in args))
    assert proc.returncode == 2 and message in proc.stderr, proc.stderr
    assert {p.name: _digest(p) for p in tmp_path.iterdir()} == before


def test_copies_a_killed_testset_make_left_are_cleared_by_the_next(tmp_path):
    from caver_cli.config import load_config
    from caver_cli.tasks.testset import write_testset

    out = tmp_path / "ts.h5"
    dead = 2 ** 22 + 12345  # above the kernel's default pid_max: no process has it
    (tmp_path / f"ts.h5.new-{dead}").write_bytes(b"half")
    (tmp_path / f"ts.h5.new-{dead}.tmp-{dead}").write_bytes(b"half")
    (tmp_path / f"ts.h5.new-{os.getppid()}").write_bytes(b"another make, still running")
    write_testset([make_sample(0, fail_every=0)], {"source": "simulator oracle"}, name="k", out=out, store=None,
                  config=load_config(), seed=0)
    assert sorted(p.name for p in tmp_path.iterdir()) == sorted(["ts.h5", f"ts.h5.new-{os.getppid()}"])


def test_every_reader_of_an_exploration_refuses_a_test_set_file(tmp_path):
    """The CLI's one line for it is checked above (classify train); here every other reader."""
    from caver_cli.errors import CaverError
    from caver_cli.tasks.label_sheet import read_sheet
    from caver_cli.tasks.testset import check_store_environment, check_testset_matches

    testset = tmp_path / "testset.h5"
    with SampleStore.create(testset, config={}, seed=0, run={"kind": "testset"}) as holder:
        holder.put_testset("kitchen", [make_sample(i, fail_every=0) for i in range(2)], {"environment": "kitchen"})
    with SampleStore.open(testset) as holder:
        table = holder.testset("kitchen")
        with pytest.raises(CaverError, match="is a test-set file, not an exploration's store"):
            check_testset_matches(holder, table)  # evaluate-mcd and classify curve
    for read in (read_sheet, lambda path: check_store_environment(path, "kitchen")):
        with pytest.raises(CaverError, match="is a test-set file, not an exploration's store"):
            read(testset)
    store = _store(tmp_path / "store.h5")
    check_store_environment(store, "kitchen")
    with SampleStore.open(store) as explored:
        assert not explored.is_testset_file
