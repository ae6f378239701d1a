"""``caver classify label-sheet``: a real robot's strikes listed for a human annotator, with the
captures marked, and the filled-in sheet read back as ``--labels``."""

from __future__ import annotations

import csv
import hashlib
import json

import numpy as np

from caver_cli.store import SampleStore
from caver_cli.tasks.classify import load_store
from tests.conftest import make_sample, run_caver


def _real_robot_store(path, n=10):
    """Strikes in one capture, the odd ones without a material (as a real robot records them)."""
    rng = np.random.default_rng(0)
    with SampleStore.create(path, config={"audio": {"sample_rate": 44100}}, seed=0,
                            run={"environment": "lab"}) as store:
        store.add_capture(scene="lab-1", scene_index=0, timestamp=0.0,
                          rgb=rng.integers(0, 255, (60, 80, 3), dtype=np.uint8), depth=np.ones((60, 80), np.float32),
                          intrinsics=np.eye(3), extrinsics=np.eye(4))
        for i in range(n):
            sample = make_sample(i, clip_len=4410)
            if sample.ok:
                sample.capture, sample.pixel = 0, np.array([5 + 7 * i, 30])
                sample.material = "metal" if i % 2 == 0 else ""
            store.append(sample)
        store.commit()
    return path


def test_the_sheet_lists_every_strike_and_comes_back_as_labels(tmp_path):
    store = _real_robot_store(tmp_path / "lab.h5")
    sheet, images = tmp_path / "labels.csv", tmp_path / "captures"
    report = json.loads(run_caver("classify", "label-sheet", str(store), "-o", str(sheet), "--images", str(images),
                                  "--json", check=True).stdout)
    with SampleStore.open(store) as holder:
        ok_rows = np.flatnonzero(holder.column("ok")).tolist()
    assert report["strikes"] == len(ok_rows) and report["labelled"] == sum(r % 2 == 0 for r in ok_rows)
    assert report["images"] == [str(images / "capture-0000.png")] and (images / "capture-0000.png").stat().st_size
    with sheet.open(newline="") as fh:
        rows = list(csv.DictReader(fh))
    assert [int(r["row"]) for r in rows] == ok_rows
    assert {r["material"] for r in rows} == {"metal", ""} and {r["capture"] for r in rows} == {"0"}
    # the annotator fills in every blank but the last
    blanks = [r for r in rows if not r["material"]]
    for r in blanks[:-1]:
        r["material"] = "Wood "
    with sheet.open("w", newline="") as fh:
        writer = csv.DictWriter(fh, fieldnames=list(rows[0]))
        writer.writeheader()
        writer.writerows(rows)
    sheet.write_bytes(b"\xef\xbb\xbf" + sheet.read_bytes())  # saved by a spreadsheet as "CSV UTF-8"
    strikes = load_store(store, default_sr=44100, labels=sheet)
    assert strikes.unlabelled == 1 and len(strikes) == len(ok_rows) - 1
    assert strikes.class_counts() == {"metal": report["labelled"], "wood": len(blanks) - 1}


def test_a_filled_in_sheet_is_never_overwritten(tmp_path):
    store = _real_robot_store(tmp_path / "lab.h5")
    sheet = tmp_path / "labels.csv"
    run_caver("classify", "label-sheet", str(store), "-o", str(sheet), check=True)
    digest = hashlib.sha256(sheet.read_bytes()).hexdigest()
    again = run_caver("classify", "label-sheet", str(store), "-o", str(sheet))
    assert again.returncode == 2 and "already exists (it may hold an annotator's labels)" in again.stderr
    assert hashlib.sha256(sheet.read_bytes()).hexdigest() == digest
    wrong = run_caver("classify", "label-sheet", str(store), "-o", str(tmp_path / "labels.txt"))
    assert wrong.returncode == 2 and "not a .csv file" in wrong.stderr
    same = tmp_path / "other.csv"
    clash = run_caver("classify", "label-sheet", str(store), "-o", str(same), "--images", str(same))
    assert clash.returncode == 2 and "is the sheet's own path" in clash.stderr and not same.exists()
