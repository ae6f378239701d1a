"""Shared fixtures: deterministic realistic samples and a CLI runner."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

REPO = Path(__file__).resolve().parent.parent


def make_sample(i: int, *, dims: int = 16, clip_len: int = 64, frames: int = 5, fail_every: int = 4):
    """The i-th sample of a deterministic sequence (every ``fail_every``-th one a failed attempt)."""
    from caver_cli.store import Sample

    rng = np.random.default_rng(i)
    ok = fail_every == 0 or i % fail_every != fail_every - 1
    return Sample(
        ok=ok, scene=f"kitchen-{i // 10}", scene_index=i // 10, step=i, strategy="curious",
        t_start=float(i), t_end=float(i) + 0.5, failure="" if ok else "no_path",
        object=f"obj{i % 3}" if ok else "", part="body" if ok else "", material="ceramic" if ok else "",
        point=rng.normal(size=3), normal=rng.normal(size=3), pixel=rng.integers(0, 100, 2),
        tool_pose=rng.normal(size=7), timing=rng.random(6).astype(np.float32), peak=float(rng.random()),
        visual={"obj_crop": rng.normal(size=dims).astype(np.float32),
                "patch": rng.normal(size=dims).astype(np.float32)} if ok else None,
        clip=rng.normal(size=clip_len).astype(np.float32) if ok else None,
        mcep=rng.normal(size=(frames, 14)).astype(np.float32) if ok else None,
    )


def run_caver(*args: str, cwd: Path | None = None, check: bool = False) -> subprocess.CompletedProcess:
    """Run the CLI as a user would, in a fresh process."""
    proc = subprocess.run([sys.executable, "-m", "caver_cli", *args], capture_output=True, text=True,
                          cwd=cwd or REPO)
    if check and proc.returncode != 0:
        raise AssertionError(f"caver {' '.join(args)} failed ({proc.returncode}):\n{proc.stderr}")
    return proc


@pytest.fixture
def sample_factory():
    return make_sample


@pytest.fixture(scope="session")
def small_exploration(tmp_path_factory) -> Path:
    """A one-strike-per-scene exploration of the two small kitchen scenes, shared read-only: tests that
    write into a store copy it first."""
    from tests.explore_helpers import FAST, small_environment

    folder = tmp_path_factory.mktemp("small-exploration")
    store = folder / "store.h5"
    run_caver(*(a for o in FAST for a in ("--set", o)), "explore", "--scene", str(small_environment(folder)),
              "--budget", "1", "--store", str(store), check=True)
    return store
