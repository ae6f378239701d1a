"""``caver store verify``: every structural and semantic check a sound store passes."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from caver_cli.errors import CorruptStoreError, NotAStoreError
from caver_cli.store import COLUMNS, STRING_COLUMNS, SampleStore, read_commit_slots


def verify_store(path: str | Path) -> list[str]:
    """The problems found in a store (an empty list means it is sound). Opens it read-only.

    A damaged CAVER store (truncated, missing groups, no valid commit) is a problem to report. A path
    that is no store this caver can read (missing, a directory, empty, not HDF5, another program's file,
    a newer schema) raises its ``StoreError``: that is the user's mistake, not an unsound store.
    """
    problems: list[str] = []
    try:
        store = SampleStore.open(path, "r")
    except NotAStoreError:
        raise
    except CorruptStoreError as exc:
        return [exc.one_line()]
    with store:
        n, capacity = len(store), store.capacity
        slots = read_commit_slots(path)
        if all(s is None for s in slots):
            problems.append("no valid commit record")
        if n > capacity:
            problems.append(f"committed count {n} exceeds capacity {capacity}")
        for name in COLUMNS:
            if not store.has_column(name):
                problems.append(f"column '{name}' is missing")
        for name in store.columns():
            ds = store.h5["samples"][name]
            if ds.shape[0] != capacity:
                problems.append(f"column '{name}' has {ds.shape[0]} rows, capacity is {capacity}")
        if problems:
            return problems
        try:
            problems += _check_rows(store)
        except (OSError, UnicodeDecodeError) as exc:
            problems.append(f"rows unreadable: {exc}")
        problems += _check_groups(store)
    return problems


def _check_rows(store: SampleStore) -> list[str]:
    problems: list[str] = []
    n = len(store)
    for name in STRING_COLUMNS:
        store.column(name)  # raises UnicodeDecodeError on damaged text
    ok = store.column("ok")
    failure = store.column("failure")
    if np.any(ok & (failure != "")):
        problems.append("some successful samples carry a failure reason")
    if np.any(~ok & (failure == "")):
        problems.append(f"{int(np.sum(~ok & (failure == '')))} failed samples have no failure reason")
    t0, t1 = store.column("t_start"), store.column("t_end")
    if np.any(t1 < t0):
        problems.append("some samples end before they start")
    if n and np.any(np.diff(store.column("step")) < 0):
        problems.append("steps are not in collection order")
    if ok.any():
        for name in ("audio/clip", "audio/mcep", *(f"visual/{c}" for c in store.visual_components)):
            if not store.has_column(name):
                problems.append(f"successful samples exist but column '{name}' is missing")
                continue
            data = store.column(name)[ok]
            if not np.isfinite(data).all():
                problems.append(f"column '{name}' holds NaN or infinite values in successful samples")
        if not store.visual_components:
            problems.append("successful samples exist but no visual components are recorded")
        point = store.column("point")[ok]
        if not np.isfinite(point).all():
            problems.append("successful samples with a non-finite point")
    captures = store.column("capture")
    if n and captures.max(initial=-1) >= store.n_captures:
        problems.append("samples refer to captures that are not stored")
    return problems


def _check_groups(store: SampleStore) -> list[str]:
    problems: list[str] = []
    weights = store.weights()
    if weights is not None:
        unknown = set(weights.values) - set(store.visual_components) if store.visual_components else set()
        if unknown:
            problems.append(f"weights name components the samples lack: {', '.join(sorted(unknown))}")
        if any(w < 0 or not np.isfinite(w) for w in weights.values.values()):
            problems.append("weights must be finite and non-negative")
    for name in store.testset_names():
        table = store.testset(name)
        lengths = {len(v) for v in table.columns.values()}
        if len(lengths) != 1:
            problems.append(f"test set '{name}' has columns of different lengths")
    for cap in store.captures():
        if cap.rgb.shape[:2] != cap.depth.shape:
            problems.append(f"capture {cap.index}: rgb and depth sizes differ")
    try:
        json.loads(store.h5.attrs["config"])
    except (KeyError, json.JSONDecodeError):
        problems.append("the recorded config is not valid JSON")
    return problems
