"""``caver store info``: what a store holds, as plain data for tables and JSON."""

from __future__ import annotations

from collections import Counter
from pathlib import Path
from typing import Any

from caver_cli.store import STAGES, SampleStore


def summarize(path: str | Path) -> dict[str, Any]:
    """Counts of ok and failed samples per scene, object and material, plus everything else stored."""
    with SampleStore.open(path, "r") as store:
        n = len(store)
        ok = store.column("ok")
        by: dict[str, dict[str, dict[str, int]]] = {}
        for key in ("scene", "object", "material", "strategy"):
            values = store.column(key)
            table: dict[str, dict[str, int]] = {}
            for value, success in zip(values, ok):
                row = table.setdefault(str(value) or "-", {"ok": 0, "failed": 0})
                row["ok" if success else "failed"] += 1
            by[key] = table
        failures = Counter(str(f) for f, s in zip(store.column("failure"), ok) if not s)
        weights = store.weights()
        timing = store.column("timing")
        t0, t1 = store.column("t_start"), store.column("t_end")
        return {
            "path": str(path),
            "format": str(store.h5.attrs["format"]),
            "schema_version": store.schema_version,
            "caver_version": str(store.h5.attrs["caver_version"]),
            "created": str(store.h5.attrs["created"]),
            "seed": store.seed,
            "run": store.run,
            "samples": n,
            "ok": int(ok.sum()),
            "failed": int(n - ok.sum()),
            "by": by,
            "failures": dict(failures),
            "visual_components": store.visual_components,
            "weights": None if weights is None else {"values": weights.values, "provenance": weights.provenance},
            "testsets": {name: len(store.testset(name)) for name in store.testset_names()},
            "captures": store.n_captures,
            "seconds_per_sample": float((t1.max() - t0.min()) / max(int(ok.sum()), 1)) if n else None,
            "stage_seconds": {s: float(timing[:, i].sum()) for i, s in enumerate(STAGES)} if n else {},
            "state": store.state,
        }
