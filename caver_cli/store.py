"""SampleStore: the crash-safe HDF5 file that holds one exploration run.

Layout and field meanings are documented in ``docs/store.md``. How it survives ``kill -9``:

* Every per-sample column is a *contiguous, pre-allocated* HDF5 dataset of ``capacity`` rows.
  Appending a sample writes raw bytes into rows past the committed count and never touches HDF5
  metadata (object headers, B-trees, heaps), so a kill during an append cannot break the file's
  structure; ``tests/test_store_crash.py`` checks that appends change no byte outside raw data.
* ``commit()`` flushes the rows, then writes a commit record (sequence number, committed count,
  run state, CRC32) into the *inactive* of two fixed slots and flushes again. Opening picks the
  valid slot with the highest sequence number; rows past its count are ignored. A torn slot write
  fails its CRC and the other slot still holds the previous commit.
* Structural changes (first arrays, growth when full, captures, weights, test sets) are
  copy-on-write: a complete new file is written beside the store, fsynced, and atomically renamed
  over it. A kill leaves either the old file or the new one, never a mixture; a stale temporary
  file is removed the next time the store is opened for writing.

One process writes at a time (an exclusive ``flock`` on the store file); readers may open the
store while it is being written and see its last commit.
"""

from __future__ import annotations

import datetime as _dt
import fcntl
import json
import os
import struct
import zlib
from collections.abc import Iterator, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import h5py
import numpy as np

from caver_cli import __version__
from caver_cli.errors import (
    CaverError,
    CorruptStoreError,
    IncompatibleStoreError,
    NotAStoreError,
    StoreError,
    StoreLockedError,
    StoreNotFoundError,
)

FORMAT = "caver-store"
SCHEMA_VERSION = 1

#: stages of one exploration step, in the order of the ``timing`` column
STAGES = ("perception", "selection", "planning", "motion", "strike", "audio")

#: per-sample columns that every store has: name -> (HDF5 dtype, shape of one row)
COLUMNS: dict[str, tuple[str, tuple[int, ...]]] = {
    "ok": ("bool", ()),
    "failure": ("S64", ()),
    "scene": ("S64", ()),
    "scene_index": ("i4", ()),
    "step": ("i8", ()),
    "strategy": ("S32", ()),
    "object": ("S64", ()),
    "part": ("S64", ()),
    "material": ("S32", ()),
    "label": ("S32", ()),
    "capture": ("i4", ()),
    "pixel": ("i4", (2,)),
    "point": ("f8", (3,)),
    "normal": ("f8", (3,)),
    "tool_pose": ("f8", (7,)),
    "t_start": ("f8", ()),
    "t_end": ("f8", ()),
    "timing": ("f4", (len(STAGES),)),
    "peak": ("f4", ()),
    "snr_db": ("f4", ()),
    "padded": ("bool", ()),
    "mixed_down": ("bool", ()),
}
STRING_COLUMNS = tuple(k for k, (dt, _) in COLUMNS.items() if dt.startswith("S"))

_SLOT_BYTES = 1 << 16
_SLOT_MAGIC = b"CVRC"
_SLOT_HEADER = struct.Struct("<4sIQQII")  # magic, version, seq, committed, payload length, crc32


@dataclass
class Sample:
    """One attempt to strike a point: a success carries features and audio, a failure its reason."""

    ok: bool
    scene: str
    scene_index: int
    step: int
    strategy: str
    t_start: float
    t_end: float
    failure: str = ""
    object: str = ""
    part: str = ""
    material: str = ""
    label: str = ""
    capture: int = -1
    pixel: np.ndarray = field(default_factory=lambda: np.full(2, -1, np.int32))
    point: np.ndarray = field(default_factory=lambda: np.full(3, np.nan))
    normal: np.ndarray = field(default_factory=lambda: np.full(3, np.nan))
    tool_pose: np.ndarray = field(default_factory=lambda: np.full(7, np.nan))
    timing: np.ndarray = field(default_factory=lambda: np.zeros(len(STAGES), np.float32))
    peak: float = 0.0
    snr_db: float = 0.0
    padded: bool = False
    mixed_down: bool = False
    visual: dict[str, np.ndarray] | None = None
    clip: np.ndarray | None = None
    mcep: np.ndarray | None = None

    def has_arrays(self) -> bool:
        return self.visual is not None or self.clip is not None or self.mcep is not None


@dataclass(frozen=True)
class Capture:
    """An observation the run used: what the camera saw when a scene's samples were chosen."""

    index: int
    scene: str
    scene_index: int
    timestamp: float
    rgb: np.ndarray
    depth: np.ndarray
    intrinsics: np.ndarray
    extrinsics: np.ndarray
    objects: tuple[str, ...] = ()
    segmentation: np.ndarray | None = None
    segment_labels: dict[int, tuple[str, str]] = field(default_factory=dict)


@dataclass(frozen=True)
class Weights:
    """Distance weights w_k of the visual components (paper eq. 2) and where they came from."""

    values: dict[str, float]
    provenance: dict[str, Any]


def _array_columns(sample: Sample) -> dict[str, tuple[str, tuple[int, ...]]]:
    """The array columns (visual components, clip, MCEP) a sample's arrays need."""
    out: dict[str, tuple[str, tuple[int, ...]]] = {}
    for name, vec in (sample.visual or {}).items():
        out[f"visual/{name}"] = ("f4", tuple(np.shape(vec)))
    if sample.clip is not None:
        out["audio/clip"] = ("f4", tuple(np.shape(sample.clip)))
    if sample.mcep is not None:
        out["audio/mcep"] = ("f4", tuple(np.shape(sample.mcep)))
    return out


def _dcpl() -> h5py.h5p.PropDCID:
    """Contiguous storage allocated at creation, never filled: rows can be written as raw bytes."""
    dcpl = h5py.h5p.create(h5py.h5p.DATASET_CREATE)
    dcpl.set_alloc_time(h5py.h5d.ALLOC_TIME_EARLY)
    dcpl.set_fill_time(h5py.h5d.FILL_TIME_NEVER)
    return dcpl


def _encode(value: str, column: str, width: int) -> bytes:
    raw = value.encode("utf-8")
    if len(raw) > width:
        raise StoreError(f"value for '{column}' is longer than {width} bytes: {value[:40]!r}...",
                         "Use a shorter name")
    return raw


class SampleStore:
    """An open store. Create with :meth:`create`, open with :meth:`open`; use as a context manager."""

    def __init__(self, path: Path, mode: str) -> None:
        self.path = Path(path)
        self.mode = mode
        self._h5: h5py.File | None = None
        self._lock_fd: int | None = None
        self._datasets: dict[str, h5py.Dataset] = {}
        self._committed = 0
        self._rows = 0  # rows written, committed or not
        self._seq = 0
        self._state: dict[str, Any] = {}

    # ------------------------------------------------------------------ opening and creating
    @classmethod
    def create(cls, path: str | Path, *, config: dict[str, Any], seed: int,
               run: dict[str, Any] | None = None, capacity: int = 64,
               fsync: bool = False) -> SampleStore:
        """Write a new empty store atomically (a kill leaves either no file or a whole one)."""
        from caver_cli.output_paths import check_writable_folder

        path = Path(path)
        if path.exists():
            raise StoreError(f"a file already exists at {path}",
                             "Pass another --store path or --fresh to start over")
        check_writable_folder(path.parent, "store")
        path.parent.mkdir(parents=True, exist_ok=True)
        tmp = path.with_name(f"{path.name}.tmp-{os.getpid()}")
        with h5py.File(tmp, "w", libver="earliest", locking=False) as h5:
            h5.attrs["format"] = FORMAT
            h5.attrs["schema_version"] = SCHEMA_VERSION
            h5.attrs["caver_version"] = __version__
            h5.attrs["created"] = _dt.datetime.now(_dt.UTC).isoformat(timespec="seconds")
            h5.attrs["config"] = json.dumps(config, sort_keys=True)
            h5.attrs["seed"] = int(seed)
            h5.attrs["run"] = json.dumps(run or {}, sort_keys=True)
            h5.attrs["fsync"] = bool(fsync)
            samples = h5.create_group("samples")
            samples.attrs["capacity"] = int(capacity)
            samples.attrs["visual_components"] = "[]"
            samples.attrs["stages"] = json.dumps(STAGES)
            for name, (dtype, shape) in COLUMNS.items():
                samples.create_dataset(name, shape=(capacity, *shape), dtype=dtype, dcpl=_dcpl())
            h5.create_group("captures")
            h5.create_group("testsets")
            state = h5.create_group("state")
            slots = state.create_dataset("commit", shape=(2, _SLOT_BYTES), dtype="u1", dcpl=_dcpl())
            slots[0] = np.frombuffer(_pack_slot(1, 0, {}), np.uint8)
            slots[1] = np.zeros(_SLOT_BYTES, np.uint8)
        _durable_publish(tmp, path)
        return cls.open(path, "r+")

    @classmethod
    def open(cls, path: str | Path, mode: str = "r") -> SampleStore:
        """Open a store for reading (``"r"``) or appending (``"r+"``), recovering to its last commit."""
        if mode not in ("r", "r+"):
            raise ValueError(f"mode must be 'r' or 'r+', not {mode!r}")
        path = Path(path)
        check_store_file(path)
        if mode == "r+":
            if not os.access(path, os.W_OK):
                raise StoreError(f"{path} is read-only", "Make it writable (chmod u+w, chattr -i), or pass another "
                                 "--store")
            # a link's target is the store: every rewrite swaps the target, never the link for a copy
            path = path.resolve()
            from caver_cli.output_paths import check_writable_folder

            check_writable_folder(path.parent, "store's rewrites")  # they are made beside it
        store = cls(path, mode)
        if mode == "r+":
            store._lock_fd = _lock(path)
            _remove_stale_temporaries(path)
        store._attach()
        return store

    def _attach(self) -> None:
        """Open the HDF5 file and read the committed count and run state from the commit slots."""
        try:
            self._h5 = h5py.File(self.path, self.mode, libver="earliest", locking=False)
        except OSError as exc:
            raise CorruptStoreError(f"{self.path} is truncated or corrupt ({_h5_reason(exc)})",
                                    "Restore it from a backup") from exc
        self._datasets = {}
        for name, obj in _iter_datasets(self._h5["samples"]):
            self._datasets[name] = obj
        seq, committed, state = _read_slots(self._h5["state/commit"], self.path)
        self._seq, self._committed, self._state = seq, committed, state
        self._rows = committed

    def close(self) -> None:
        """Close the file. Rows appended since the last ``commit()`` are discarded."""
        if self._h5 is not None:
            self._h5.close()
            self._h5 = None
        if self._lock_fd is not None:
            os.close(self._lock_fd)
            self._lock_fd = None

    def __enter__(self) -> SampleStore:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    # ------------------------------------------------------------------ metadata
    @property
    def h5(self) -> h5py.File:
        if self._h5 is None:
            raise StoreError(f"store {self.path} is closed")
        return self._h5

    @property
    def config(self) -> dict[str, Any]:
        """The resolved run config recorded at creation."""
        return json.loads(self.h5.attrs["config"])

    @property
    def run(self) -> dict[str, Any]:
        """What this run is (environment, strategy, robot, ...), as recorded at creation."""
        return json.loads(self.h5.attrs["run"])

    @property
    def seed(self) -> int:
        return int(self.h5.attrs["seed"])

    @property
    def schema_version(self) -> int:
        return int(self.h5.attrs["schema_version"])

    @property
    def capacity(self) -> int:
        return int(self.h5["samples"].attrs["capacity"])

    @property
    def visual_components(self) -> list[str]:
        return json.loads(self.h5["samples"].attrs["visual_components"])

    @property
    def state(self) -> dict[str, Any]:
        """The run state saved with the last commit (what ``explore`` needs to resume)."""
        return dict(self._state)

    def __len__(self) -> int:
        return self._committed

    @property
    def pending(self) -> int:
        """Rows appended but not yet committed."""
        return self._rows - self._committed

    def refresh(self) -> None:
        """Re-read the commit record (a reader following a store that another process writes)."""
        if self.mode == "r+":
            return
        self.close()
        self._attach()

    # ------------------------------------------------------------------ appending
    def append(self, sample: Sample) -> int:
        """Write a sample into the next row; it is durable only after :meth:`commit`. Returns its row."""
        self._require_writable()
        needed = _array_columns(sample)
        missing = {k: v for k, v in needed.items() if k not in self._datasets}
        for name, spec in needed.items():
            have = self._datasets.get(name)
            if have is not None and tuple(have.shape[1:]) != spec[1]:
                raise StoreError(f"sample's '{name}' has shape {spec[1]}, the store holds "
                                 f"{tuple(have.shape[1:])}", "Use a store made with the same settings")
        if missing:
            self._restructure(add_columns=missing,
                              components=sorted({*self.visual_components, *(sample.visual or {})}))
        if self._rows >= self.capacity:
            self._restructure(capacity=self.capacity * 2)
        row = self._rows
        self._write_row(row, sample)
        self._rows += 1
        return row

    def _write_row(self, row: int, sample: Sample) -> None:
        ds = self._datasets
        for name, (dtype, shape) in COLUMNS.items():
            value = getattr(sample, name)
            if name in STRING_COLUMNS:
                ds[name][row] = _encode(value, name, int(dtype[1:]))
            elif shape:
                ds[name][row] = np.asarray(value, dtype=dtype).reshape(shape)
            else:
                ds[name][row] = value
        arrays: dict[str, np.ndarray | None] = {"audio/clip": sample.clip, "audio/mcep": sample.mcep}
        for comp in self.visual_components:
            arrays[f"visual/{comp}"] = (sample.visual or {}).get(comp)
        for name, value in arrays.items():
            if name in ds:
                ds[name][row] = (np.zeros(ds[name].shape[1:], np.float32) if value is None
                                 else np.asarray(value, np.float32))

    def commit(self, state: dict[str, Any] | None = None) -> int:
        """Make every appended row durable, with the run state for resume. Returns the sample count."""
        self._require_writable()
        if state is not None:
            self._state = dict(state)
        h5 = self.h5
        h5.flush()
        self._sync()
        seq = self._seq + 1
        slot = _pack_slot(seq, self._rows, self._state)
        h5["state/commit"][seq % 2] = np.frombuffer(slot, np.uint8)
        h5.flush()
        self._sync()
        self._seq, self._committed = seq, self._rows
        return self._committed

    def _sync(self) -> None:
        if bool(self.h5.attrs.get("fsync", False)):
            os.fsync(self.h5.id.get_vfd_handle())

    def _require_writable(self) -> None:
        if self.mode != "r+":
            raise StoreError(f"store {self.path} is open read-only")

    # ------------------------------------------------------------------ structural changes
    def add_capture(self, *, scene: str, scene_index: int, timestamp: float, rgb: np.ndarray,
                    depth: np.ndarray, intrinsics: np.ndarray, extrinsics: np.ndarray,
                    objects: Sequence[str] = (), segmentation: np.ndarray | None = None,
                    segment_labels: dict[int, tuple[str, str]] | None = None) -> int:
        """Record an observation (atomically); returns its index for the samples' ``capture`` column.

        The segmentation (ids, -1 background, with their (object, part) labels) is what the segmenter
        produced for it: with it a resumed run rebuilds exactly the candidates it had."""
        index = len(self.h5["captures"])

        def write(h5: h5py.File) -> None:
            grp = h5["captures"].create_group(f"{index:04d}")
            grp.attrs.update(scene=scene, scene_index=int(scene_index), timestamp=float(timestamp),
                             objects=json.dumps(list(objects)),
                             segment_labels=json.dumps({str(k): list(v) for k, v in (segment_labels or {}).items()}))
            grp.create_dataset("rgb", data=np.asarray(rgb, np.uint8), compression="gzip")
            grp.create_dataset("depth", data=np.asarray(depth, np.float32), compression="gzip")
            grp.create_dataset("intrinsics", data=np.asarray(intrinsics, np.float64))
            grp.create_dataset("extrinsics", data=np.asarray(extrinsics, np.float64))
            if segmentation is not None:
                grp.create_dataset("segmentation", data=np.asarray(segmentation, np.int32), compression="gzip")

        self._restructure(extra=write)
        return index

    def set_weights(self, weights: Weights) -> None:
        """Record the distance weights in force for this run (atomically)."""
        names = list(weights.values)

        def write(h5: h5py.File) -> None:
            if "weights" in h5:
                del h5["weights"]
            ds = h5.create_dataset("weights", data=np.array([weights.values[k] for k in names], np.float64))
            ds.attrs["components"] = json.dumps(names)
            ds.attrs["provenance"] = json.dumps(weights.provenance, sort_keys=True)

        self._restructure(extra=write)

    def put_testset(self, name: str, samples: Sequence[Sample], attrs: dict[str, Any] | None = None) -> None:
        """Store a named held-out test set (atomically), replacing one of the same name."""
        if not samples:
            raise StoreError(f"test set '{name}' has no samples")

        def write(h5: h5py.File) -> None:
            grp_parent = h5["testsets"]
            if name in grp_parent:
                del grp_parent[name]
            grp = grp_parent.create_group(name)
            grp.attrs["meta"] = json.dumps(attrs or {}, sort_keys=True)
            _write_table(grp, samples)

        self._restructure(extra=write)

    def _restructure(self, *, capacity: int | None = None,
                     add_columns: dict[str, tuple[str, tuple[int, ...]]] | None = None,
                     components: list[str] | None = None, extra: Any = None) -> None:
        """Rewrite the whole store into a new file with the change applied, then swap it in atomically."""
        self._require_writable()
        old = self.h5
        capacity = capacity or self.capacity
        rows = self._rows
        tmp = self.path.with_name(f"{self.path.name}.tmp-{os.getpid()}")
        if tmp.exists():
            tmp.unlink()
        with h5py.File(tmp, "w", libver="earliest", locking=False) as new:
            for key, value in old.attrs.items():
                new.attrs[key] = value
            for key in old:
                if key not in ("samples", "state"):
                    old.copy(old[key], new, name=key)
            samples = new.create_group("samples")
            for key, value in old["samples"].attrs.items():
                samples.attrs[key] = value
            samples.attrs["capacity"] = int(capacity)
            if components is not None:
                samples.attrs["visual_components"] = json.dumps(components)
            specs = {name: (str(ds.dtype), tuple(ds.shape[1:])) for name, ds in self._datasets.items()}
            specs.update(add_columns or {})
            for name, (dtype, shape) in specs.items():
                ds = samples.create_dataset(name, shape=(capacity, *shape), dtype=dtype, dcpl=_dcpl())
                if name in self._datasets and rows:
                    ds[:rows] = self._datasets[name][:rows]
                elif rows:
                    ds[:rows] = np.zeros((rows, *shape), dtype)
            state = new.create_group("state")
            slots = state.create_dataset("commit", shape=(2, _SLOT_BYTES), dtype="u1", dcpl=_dcpl())
            slots[self._seq % 2] = np.frombuffer(_pack_slot(self._seq, self._committed, self._state), np.uint8)
            slots[(self._seq + 1) % 2] = np.zeros(_SLOT_BYTES, np.uint8)
            if extra is not None:
                extra(new)
        new_lock = _lock(tmp)
        self._h5.close()
        self._h5 = None
        _durable_replace(tmp, self.path)
        if self._lock_fd is not None:
            os.close(self._lock_fd)
        self._lock_fd = new_lock
        self._attach()
        self._rows = rows

    # ------------------------------------------------------------------ reading
    def column(self, name: str) -> np.ndarray:
        """A column's committed rows; string columns come back as numpy ``str`` arrays."""
        if name not in self._datasets:
            raise StoreError(f"store {self.path} has no column '{name}'",
                             f"Columns: {', '.join(sorted(self._datasets))}")
        data = self._datasets[name][: self._committed]
        if name in STRING_COLUMNS:
            return np.char.decode(data, "utf-8")
        return data

    def has_column(self, name: str) -> bool:
        return name in self._datasets

    def visual(self) -> dict[str, np.ndarray]:
        """Every visual component as an (N, D_k) float32 array."""
        return {c: self.column(f"visual/{c}") for c in self.visual_components}

    def columns(self) -> list[str]:
        return sorted(self._datasets)

    def sample(self, index: int) -> Sample:
        """One committed sample as a :class:`Sample`."""
        if not 0 <= index < self._committed:
            raise IndexError(index)
        return _read_sample(self._datasets, index, self.visual_components)

    def samples(self) -> Iterator[Sample]:
        """Every committed sample in collection order."""
        for i in range(self._committed):
            yield self.sample(i)

    @property
    def is_testset_file(self) -> bool:
        """Whether this is a standalone test-set file (``caver testset make -o``), not an exploration."""
        return self.run.get("kind") == "testset"

    def require_exploration(self, error: type[CaverError] = StoreError) -> None:
        """Raise ``error`` if this is a test-set file: a command that reads an exploration's samples would
        otherwise find none and send the user to explore what is already there."""
        if self.is_testset_file:
            raise error(f"{self.path} is a test-set file, not an exploration's store",
                        "Pass an exploration's store (`caver explore` writes one); a test set goes to --testset")

    @property
    def n_captures(self) -> int:
        """How many observations the store holds (their indices are 0 .. n_captures - 1)."""
        return len(self.h5["captures"])

    def capture_scenes(self) -> list[str]:
        """The scene of every capture, by index, without reading their images."""
        return [str(self.h5["captures"][f"{i:04d}"].attrs["scene"]) for i in range(self.n_captures)]

    def captures(self) -> list[Capture]:
        """Every recorded observation, in the order they were taken."""
        return [self.capture(i) for i in range(self.n_captures)]

    def capture(self, index: int) -> Capture:
        grp = self.h5["captures"].get(f"{index:04d}")
        if grp is None:
            raise StoreError(f"store {self.path} has no capture {index}")
        labels = json.loads(grp.attrs.get("segment_labels", "{}"))
        return Capture(index=index, scene=str(grp.attrs["scene"]), scene_index=int(grp.attrs["scene_index"]),
                       timestamp=float(grp.attrs["timestamp"]), rgb=grp["rgb"][()], depth=grp["depth"][()],
                       intrinsics=grp["intrinsics"][()], extrinsics=grp["extrinsics"][()],
                       objects=tuple(json.loads(grp.attrs.get("objects", "[]"))),
                       segmentation=grp["segmentation"][()] if "segmentation" in grp else None,
                       segment_labels={int(k): (v[0], v[1]) for k, v in labels.items()})

    def weights(self) -> Weights | None:
        """The distance weights recorded for this run, if any."""
        if "weights" not in self.h5:
            return None
        ds = self.h5["weights"]
        names = json.loads(ds.attrs["components"])
        return Weights(values=dict(zip(names, map(float, ds[()]))),
                       provenance=json.loads(ds.attrs["provenance"]))

    def testset_names(self) -> list[str]:
        return sorted(self.h5["testsets"])

    def testset_meta(self, name: str) -> dict[str, Any]:
        """What a named test set records about itself (its source, seed, ...), without reading its rows."""
        return json.loads(self.h5["testsets"][name].attrs["meta"])

    def testset(self, name: str) -> TestSetTable:
        """A named test set's columns."""
        if name not in self.h5["testsets"]:
            raise StoreError(f"store {self.path} has no test set '{name}'",
                             f"Test sets: {', '.join(self.testset_names()) or 'none'}; "
                             "make one with `caver testset make`")
        grp = self.h5["testsets"][name]
        return TestSetTable(name=name, meta=json.loads(grp.attrs["meta"]),
                            columns={k: _decode(k, ds[()]) for k, ds in _iter_datasets(grp)})


@dataclass(frozen=True)
class TestSetTable:
    """A stored test set: the same columns as ``/samples`` (all rows committed)."""

    name: str
    meta: dict[str, Any]
    columns: dict[str, np.ndarray]

    def __len__(self) -> int:
        return len(self.columns["ok"])

    def visual(self) -> dict[str, np.ndarray]:
        return {k.split("/", 1)[1]: v for k, v in self.columns.items() if k.startswith("visual/")}


# ---------------------------------------------------------------------- helpers
def _write_table(grp: h5py.Group, samples: Sequence[Sample]) -> None:
    n = len(samples)
    for name, (dtype, shape) in COLUMNS.items():
        values = [getattr(s, name) for s in samples]
        if name in STRING_COLUMNS:
            data = np.array([_encode(v, name, int(dtype[1:])) for v in values], dtype=dtype)
        else:
            data = np.array(values, dtype=dtype).reshape((n, *shape))
        grp.create_dataset(name, data=data)
    first = next((s for s in samples if s.has_arrays()), None)
    for key, (_, shape) in (_array_columns(first) if first else {}).items():
        data = np.zeros((n, *shape), np.float32)
        for i, s in enumerate(samples):
            value = (s.visual or {}).get(key.split("/", 1)[1]) if key.startswith("visual/") else (
                s.clip if key == "audio/clip" else s.mcep)
            if value is not None:
                data[i] = value
        grp.create_dataset(key, data=data, compression="gzip")


def _read_sample(ds: dict[str, h5py.Dataset], i: int, components: list[str]) -> Sample:
    values: dict[str, Any] = {}
    for name in COLUMNS:
        v = ds[name][i]
        if name in STRING_COLUMNS:
            v = bytes(v).decode("utf-8")
        elif isinstance(v, np.generic):
            v = v.item()
        values[name] = v
    visual = {c: ds[f"visual/{c}"][i] for c in components} if components else None
    clip = ds["audio/clip"][i] if "audio/clip" in ds else None
    mcep = ds["audio/mcep"][i] if "audio/mcep" in ds else None
    return Sample(**values, visual=visual, clip=clip, mcep=mcep)


def _decode(name: str, data: np.ndarray) -> np.ndarray:
    return np.char.decode(data, "utf-8") if name in STRING_COLUMNS else data


def _iter_datasets(group: h5py.Group) -> list[tuple[str, h5py.Dataset]]:
    found: list[tuple[str, h5py.Dataset]] = []
    group.visititems(lambda name, obj: found.append((name, obj)) if isinstance(obj, h5py.Dataset) else None)
    return found


def _pack_slot(seq: int, committed: int, state: dict[str, Any]) -> bytes:
    payload = json.dumps(state, sort_keys=True).encode("utf-8")
    room = _SLOT_BYTES - _SLOT_HEADER.size
    if len(payload) > room:
        raise StoreError(f"run state is {len(payload)} bytes, the commit record holds {room}")
    crc = zlib.crc32(struct.pack("<QQ", seq, committed) + payload)
    head = _SLOT_HEADER.pack(_SLOT_MAGIC, SCHEMA_VERSION, seq, committed, len(payload), crc)
    return (head + payload).ljust(_SLOT_BYTES, b"\0")


def _unpack_slot(raw: bytes) -> tuple[int, int, dict[str, Any]] | None:
    magic, _, seq, committed, length, crc = _SLOT_HEADER.unpack_from(raw)
    if magic != _SLOT_MAGIC or length > _SLOT_BYTES - _SLOT_HEADER.size:
        return None
    payload = raw[_SLOT_HEADER.size:_SLOT_HEADER.size + length]
    if zlib.crc32(struct.pack("<QQ", seq, committed) + payload) != crc:
        return None
    return seq, committed, json.loads(payload.decode("utf-8"))


def _read_slots(ds: h5py.Dataset, path: Path) -> tuple[int, int, dict[str, Any]]:
    try:
        raw = ds[()]
    except OSError as exc:
        raise CorruptStoreError(f"{path}: commit record unreadable ({_h5_reason(exc)})",
                                "Restore it from a backup") from exc
    slots = [s for s in (_unpack_slot(bytes(raw[i])) for i in range(2)) if s is not None]
    if not slots:
        raise CorruptStoreError(f"{path}: no valid commit record", "Restore it from a backup")
    return max(slots, key=lambda s: s[0])


def read_commit_slots(path: str | Path) -> list[tuple[int, int] | None]:
    """(sequence, committed) of both commit slots, ``None`` for an invalid one (used by ``verify``)."""
    with h5py.File(path, "r", locking=False) as h5:
        raw = h5["state/commit"][()]
    return [None if (s := _unpack_slot(bytes(raw[i]))) is None else (s[0], s[1]) for i in range(2)]


def is_store_file(path: Path) -> bool:
    """Whether ``path`` is an HDF5 file that calls itself a CAVER store (of any schema version)."""
    try:
        if not h5py.is_hdf5(path):
            return False
        with h5py.File(path, "r", locking=False) as h5:
            return h5.attrs.get("format") == FORMAT
    except OSError:
        return False


def check_store_file(path: Path) -> None:
    """Raise a clear error unless ``path`` is a CAVER store this version can read; never modifies it."""
    if not path.exists():
        raise StoreNotFoundError(f"no store at {path}", "Check the path, or run `caver explore` to make one")
    if path.is_dir():
        raise StoreError(f"{path} is a directory, not a store file", "Pass the store.h5 inside it")
    if path.stat().st_size == 0:
        raise NotAStoreError(f"{path} is empty (0 bytes), not a CAVER store", "Delete it or pass another path")
    if not h5py.is_hdf5(path):
        raise NotAStoreError(f"{path} is not an HDF5 file, so not a CAVER store",
                             "Pass a store.h5 written by `caver explore`")
    try:
        with h5py.File(path, "r", locking=False) as h5:
            fmt = h5.attrs.get("format")
            version = h5.attrs.get("schema_version")
            if fmt != FORMAT:
                raise IncompatibleStoreError(
                    f"{path} is an HDF5 file but not a CAVER store (format {fmt!r})",
                    "Pass a store.h5 written by `caver explore`")
            if version is None or int(version) > SCHEMA_VERSION:
                raise IncompatibleStoreError(
                    f"{path} has store schema version {version}, this caver ({__version__}) reads up to "
                    f"{SCHEMA_VERSION}", "Upgrade caver to open it")
            for group in ("samples", "state/commit", "captures", "testsets"):
                if group not in h5:
                    raise CorruptStoreError(f"{path} lacks '/{group}'", "Restore it from a backup")
            _check_metadata(h5, path)
    except OSError as exc:
        raise CorruptStoreError(f"{path} is truncated or corrupt ({_h5_reason(exc)})",
                                "Restore it from a backup") from exc


_JSON_ATTRS = {"": {"config": dict, "run": dict}, "samples": {"visual_components": list}}
_INT_ATTRS = {"": ("seed",), "samples": ("capacity",)}


def _check_metadata(h5: h5py.File, path: Path) -> None:
    """Raise ``CorruptStoreError`` when an attribute every reader relies on is missing or unreadable.

    A store edited by hand (or by another tool) can keep its groups and lose these; refusing it here
    gives one line at open time instead of a traceback in whichever command reads the attribute first.
    """
    def where(group: str, key: str) -> str:
        return f"attribute '{key}'" + (f" of '/{group}'" if group else "")

    for group, keys in _JSON_ATTRS.items():
        attrs = h5[group].attrs if group else h5.attrs
        for key, kind in keys.items():
            try:
                value = json.loads(attrs[key])
            except KeyError:
                raise CorruptStoreError(f"{path} lacks the {where(group, key)}", "Restore it from a backup") from None
            except (TypeError, ValueError):
                value = None
            if not isinstance(value, kind):
                raise CorruptStoreError(f"{path} has an unreadable {where(group, key)} (not a JSON {kind.__name__})",
                                        "Restore it from a backup")
    for group, keys in _INT_ATTRS.items():
        attrs = h5[group].attrs if group else h5.attrs
        for key in keys:
            value = attrs.get(key)
            if value is None:
                raise CorruptStoreError(f"{path} lacks the {where(group, key)}", "Restore it from a backup")
            if not isinstance(value, (int, np.integer)):
                raise CorruptStoreError(f"{path} has a non-integer {where(group, key)}", "Restore it from a backup")


def move_to_backup(path: Path) -> Path:
    """Move the store at ``path`` aside (``--fresh``) to a backup name no file has; returns that name.

    The backup is a hard link made before the store's own name is removed: unlike a rename, a link never
    replaces an existing file (two backups in the same second would otherwise overwrite the first), and
    at every moment, a kill -9 included, the data exists under at least one name. The store's write lock
    is held throughout, so no run is appending to it while it moves.
    """
    if path.is_dir():
        raise StoreError(f"{path} is a directory, not a store file", "Pass the store.h5 inside it")
    fd = _lock(path)
    try:
        backup = _link_to_free_name(path, _dt.datetime.now().strftime("%Y%m%d-%H%M%S"))
        path.unlink()
        _fsync_dir(path.parent)
    finally:
        os.close(fd)
    return backup


def _link_to_free_name(path: Path, stamp: str) -> Path:
    """Hard-link ``path`` as ``<stem>.bak-<stamp>[-N]<suffix>``, the first of these names that is free."""
    n = 0
    while True:
        backup = path.with_name(f"{path.stem}.bak-{stamp}{f'-{n}' if n else ''}{path.suffix}")
        try:
            os.link(path, backup)
            return backup
        except FileExistsError:
            n += 1
        except OSError as exc:
            raise StoreError(f"cannot keep a backup of {path} beside it ({exc.strerror})",
                             "Move the store away yourself, then run again without --fresh") from exc


def _h5_reason(exc: OSError) -> str:
    text = str(exc).split("(")[0].strip() or str(exc)
    return text.rstrip(":. ")


def _lock(path: Path) -> int:
    fd = os.open(path, os.O_RDONLY)
    try:
        fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
    except BlockingIOError:
        os.close(fd)
        raise StoreLockedError(f"{path} is being written by another process",
                               "Wait for it to finish, or use another --store") from None
    return fd


def _durable_replace(tmp: Path, path: Path) -> None:
    _fsync_file(tmp)
    os.replace(tmp, path)
    _fsync_dir(path.parent)


def _durable_publish(tmp: Path, path: Path) -> None:
    """Give the finished new store ``tmp`` its name ``path``, which must be free: a hard link, unlike a
    rename, never replaces a file, so of two processes creating one store at once the second is refused
    instead of swapping its empty file in under the first's."""
    _fsync_file(tmp)
    try:
        os.link(tmp, path)
    except FileExistsError:
        tmp.unlink()
        raise StoreError(f"a file already exists at {path}", "Pass another --store path or --fresh to start over") \
            from None
    except OSError:  # a file system without hard links: a rename, after one more look
        if path.exists():
            tmp.unlink()
            raise StoreError(f"a file already exists at {path}", "Pass another --store path") from None
        os.replace(tmp, path)
    else:
        tmp.unlink()
    _fsync_dir(path.parent)


def _fsync_file(path: Path) -> None:
    fd = os.open(path, os.O_RDONLY)
    try:
        os.fsync(fd)
    finally:
        os.close(fd)


def _fsync_dir(folder: Path) -> None:
    """Make a rename, link or unlink in ``folder`` durable (it is atomic already; this survives power loss)."""
    dir_fd = os.open(folder, os.O_RDONLY)
    try:
        os.fsync(dir_fd)
    finally:
        os.close(dir_fd)


def _remove_stale_temporaries(path: Path) -> None:
    """Delete half-written copies left by a process killed during a structural change."""
    for tmp in path.parent.glob(f"{path.name}.tmp-*"):
        tmp.unlink(missing_ok=True)
