"""kill -9 at random moments: the store always opens, verifies, and keeps every committed sample."""

from __future__ import annotations

import random
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from caver_cli.store import SampleStore
from caver_cli.store_verify import verify_store
from tests.conftest import make_sample

WRITER = Path(__file__).with_name("store_writer.py")
KILLS = 30


def _run_and_kill(path: Path, delay: float) -> tuple[int, int]:
    """Start the writer, SIGKILL it ``delay`` s after it is ready; (last commit it reported, captures)."""
    proc = subprocess.Popen([sys.executable, str(WRITER), str(path)], stdout=subprocess.PIPE, text=True)
    assert proc.stdout.readline().strip() == "READY"
    time.sleep(delay)
    proc.send_signal(signal.SIGKILL)
    out, _ = proc.communicate()
    lines = [ln for ln in out.splitlines() if ln.startswith(("C ", "K "))]
    commits = [int(ln.split()[1]) for ln in lines if ln.startswith("C ")]
    captures = sum(1 for ln in lines if ln.startswith("K "))
    return (max(commits) if commits else 0), captures


@pytest.mark.slow
def test_sigkill_at_random_moments_never_loses_a_committed_sample(tmp_path):
    rng = random.Random(2026)
    path = tmp_path / "store.h5"
    confirmed = 0
    captures_confirmed = 0
    torn_restructures = 0  # kills that landed inside a copy-on-write rewrite
    for round_ in range(KILLS):
        # early rounds kill during creation and the first growths; later ones anywhere
        delay = rng.uniform(0.0, 0.05) if round_ < 4 else rng.uniform(0.02, 0.6)
        reported, captures = _run_and_kill(path, delay)
        confirmed = max(confirmed, reported)
        captures_confirmed += captures
        if not path.exists():
            assert confirmed == 0, "a commit was reported but the store vanished"
            continue
        assert verify_store(path) == [], f"round {round_}"
        torn_restructures += bool(list(tmp_path.glob("store.h5.tmp-*")))
        with SampleStore.open(path, "r") as store:
            n = len(store)
            assert n >= confirmed, f"round {round_}: {confirmed} commits returned, {n} in the store"
            for i in range(n):
                expected, got = make_sample(i), store.sample(i)
                assert got.ok == expected.ok and got.step == i
                np.testing.assert_array_equal(got.point, expected.point)
                if expected.ok:
                    np.testing.assert_array_equal(got.clip, expected.clip)
                    np.testing.assert_array_equal(got.visual["patch"], expected.visual["patch"])
            assert len(store.captures()) >= captures_confirmed
            assert store.state == {"next": n} or n == 0
    assert confirmed > 50, "the writer should have committed plenty of samples over the kills"
    SampleStore.open(path, "r+").close()
    assert not list(tmp_path.glob("store.h5.tmp-*")), "a writable open removes half-written copies"
    print(f"{KILLS} kills, {confirmed} commits, {torn_restructures} kills inside a structural rewrite")
