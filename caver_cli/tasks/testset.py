"""Held-out test sets: strikes on every part of every object of every scene (paper section 4.1).

The paper curates its test set by hand, sampling with the robot each part of each object that occurs
in the scenes. In simulation the oracle names the parts: for each scene the camera captures the table,
the scene's segmenter gives the masks, and for every visible part a few points (drawn like
exploration's candidates, with the test set's own seed, and like them restricted to points the tool can
strike: the motion planner's instant checks) get their visual features through exactly the
exploration code path and their sound from a strike of the same tool through the same microphone.
A part seen only where the tool cannot reach (the far side of a tall object) has no test points; the
test set's ``skipped`` list names it. Each test sample records the scene it belongs to: it joins the
active test set when that scene starts.

For a real robot, ``from_csv`` builds a test set from recorded wavs and pixels of a store's captures.
"""

from __future__ import annotations

import os
from dataclasses import replace
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from caver_cli.errors import DatasetError, NoImpactError, OutputError, StoreError
from caver_cli.output_paths import check_output_file, check_writable_folder
from caver_cli.scenes import MATERIAL_CLASSES
from caver_cli.store import Sample, SampleStore, is_store_file

if TYPE_CHECKING:
    from caver_cli.config import CaverConfig

#: the test set's random streams are disjoint from any exploration's (another purpose key)
_STREAM_TEST = 7001
_ROBOT_SEED_OFFSET = 1_000_003
SIMULATED_SOURCE = "simulator oracle"
"""The ``source`` of a simulated test set's meta; any other source is a recording (``from_csv``)."""


def default_testset_path(environment: str) -> Path:
    """Where an environment's test set goes without -o, and where commands look for it: by the
    environment's name (as its stores record it), whatever its scene file is called."""
    return Path("runs") / f"{environment}-testset.h5"


def make_testset(config: CaverConfig, scene: str, *, seed: int = 0, points_per_part: int = 3,
                 progress: Any = None) -> tuple[list[Sample], dict[str, Any]]:
    """Test samples for every part of every object in every scene of ``scene``'s environment."""
    from caver_cli.audio.impact import process_recording
    from caver_cli.motion.facade import MotionPlanner
    from caver_cli.robots.sim import SimRobot
    from caver_cli.scenes import load_environment
    from caver_cli.vision.candidates import make_candidates
    from caver_cli.vision.features import VisualEncoder
    from caver_cli.vision.pointcloud import scene_cloud
    from caver_cli.vision.segment import make_segmenter

    env = load_environment(scene)
    if config.robot.type != "sim":
        raise DatasetError("`caver testset make` needs the simulator's oracle to name the parts",
                           "For a real robot, build the test set from recordings: caver testset from-csv")
    encoder = VisualEncoder(config.vision)
    segmenter = make_segmenter(config.vision)
    # many candidates per object, so that every visible part has points to draw from
    dense = replace(config.vision, candidates_per_object=max(config.vision.candidates_per_object, 60))
    samples: list[Sample] = []
    skipped: list[str] = []
    with SimRobot(config, seed=seed + _ROBOT_SEED_OFFSET) as robot:
        oracle = robot.oracle()
        planner = MotionPlanner(robot.model, config.motion, seed=seed)
        for index, spec in enumerate(env.scenes):
            robot.load_scene(env, index)
            obs = robot.capture()
            seg = segmenter.segment(obs)
            rng = np.random.default_rng([seed, _STREAM_TEST, index])
            cloud = scene_cloud(obs, config.vision, rng)
            candidates = [c for c in make_candidates(obs, seg, dense, rng, cloud) if planner.quick_check(c) is None]
            chosen = []
            for obj, part in seg.names:
                mine = [c for c in candidates if (c.object, c.part) == (obj, part)]
                if not mine:
                    skipped.append(f"{spec.name}/{obj}/{part}: no point the tool can strike")
                    continue
                picks = rng.choice(len(mine), size=min(points_per_part, len(mine)), replace=False)
                chosen += [mine[i] for i in sorted(picks)]
            features = encoder.encode(obs, seg, chosen)
            for i, cand in enumerate(chosen):
                truth = oracle.label_at(cand.point)
                audio = oracle.strike_sound(cand.point, seed=int(rng.integers(2**31)))
                if truth is None or audio is None:
                    skipped.append(f"{spec.name}/{cand.object}/{cand.part}: no surface at the point")
                    continue
                try:
                    impact = process_recording(audio, 44100, config.audio)
                except NoImpactError:
                    skipped.append(f"{spec.name}/{cand.object}/{cand.part}: strike below the threshold")
                    continue
                samples.append(Sample(
                    ok=True, scene=spec.name, scene_index=index, step=len(samples), strategy="testset",
                    t_start=0.0, t_end=0.0, object=truth.object, part=truth.part, material=truth.material_class,
                    label=truth.label, pixel=np.asarray(cand.pixel), point=np.asarray(cand.point),
                    normal=np.asarray(cand.normal), peak=impact.peak, snr_db=impact.snr_db, padded=impact.padded,
                    visual={k: v[i] for k, v in features.items()}, clip=impact.clip, mcep=impact.mcep))
            if progress:
                progress()
    meta = {"environment": env.name, "scene_file": env.source, "seed": seed, "points_per_part": points_per_part,
            "backbone": config.vision.backbone, "features": feature_settings(config.vision.__dict__),
            "scenes": [s.name for s in env.scenes], "skipped": skipped, "source": SIMULATED_SOURCE}
    return samples, meta


def from_csv(config: CaverConfig, csv_path: Path, store_path: Path) -> tuple[list[Sample], dict[str, Any]]:
    """A test set from recordings on a real robot.

    CSV columns: ``wav`` (path, relative to the CSV), ``capture`` (index of a capture in the store),
    ``u``, ``v`` (pixel of the strike in that capture), ``object``, ``part``, ``material``, and
    optionally ``label``. The capture's stored segmentation and the store's camera data give the point
    and features through the exploration code path.
    """
    from caver_cli.audio.impact import process_recording
    from caver_cli.audio.io import read_audio
    from caver_cli.datasets.csv_table import read_csv_rows
    from caver_cli.vision.candidates import Candidate
    from caver_cli.vision.captured import perceived
    from caver_cli.vision.features import VisualEncoder
    from caver_cli.vision.pointcloud import backproject

    columns = ("wav", "capture", "u", "v", "object", "part", "material")
    rows = read_csv_rows(csv_path, "strikes CSV", columns=columns, missing_hint="Check the path",
                         example=",".join(columns) + "[,label]")
    if not rows:
        raise DatasetError(f"{csv_path} lists no strikes", "Add one row per recorded strike")
    samples: list[Sample] = []
    with SampleStore.open(store_path) as store:
        check_same_vision_settings(store, config)
        encoder = VisualEncoder(config.vision)
        for n, row in rows:
            where = f"{csv_path}:{n}"
            try:
                cap = store.capture(int(row["capture"]))
                u, v = int(row["u"]), int(row["v"])
            except (ValueError, StoreError) as exc:
                raise DatasetError(f"{where}: {exc}", "Fix the row") from exc
            if row["material"] not in MATERIAL_CLASSES:
                raise DatasetError(f"{where}: unknown material '{row['material']}'",
                                   f"Use one of: {', '.join(MATERIAL_CLASSES)}")
            height, width = cap.depth.shape
            if not (0 <= u < width and 0 <= v < height):
                raise DatasetError(f"{where}: pixel ({u}, {v}) lies outside capture {cap.index}, which is "
                                   f"{width} x {height}", f"Give u in 0..{width - 1} and v in 0..{height - 1}")
            try:
                obs, seg = perceived(cap)
            except StoreError as exc:
                raise DatasetError(f"{where}: {exc}", "Point the row at a capture `caver explore` wrote") from exc
            mask = np.zeros(cap.depth.shape, bool)
            mask[v, u] = True
            point, _ = backproject(cap.depth, cap.intrinsics, cap.extrinsics, mask)
            label = seg.label_at(u, v)
            if not len(point) or label is None:
                raise DatasetError(f"{where}: pixel ({u}, {v}) has no depth or lies on no segmented object")
            cand = Candidate(pixel=(u, v), point=point[0], normal=np.array([0.0, 0.0, 1.0]), object=label[0],
                             part=label[1])
            audio = read_audio(csv_path.parent / row["wav"])
            impact = process_recording(audio.y, audio.sr, config.audio)
            features = encoder.encode(obs, seg, [cand])
            samples.append(Sample(
                ok=True, scene=cap.scene, scene_index=cap.scene_index, step=len(samples), strategy="testset",
                t_start=0.0, t_end=0.0, object=row["object"], part=row["part"], material=row["material"],
                label=row.get("label", ""), pixel=np.array([u, v]), point=point[0], capture=cap.index,
                peak=impact.peak, snr_db=impact.snr_db, padded=impact.padded, mixed_down=audio.mixed_down,
                visual={k: val[0] for k, val in features.items()}, clip=impact.clip, mcep=impact.mcep))
    meta = {"source": str(csv_path), "store": str(store_path), "backbone": config.vision.backbone,
            "features": feature_settings(config.vision.__dict__)}
    return samples, meta


FEATURE_SETTINGS = ("backbone", "input_size", "dense_size", "patch_input_size", "patch_size_m", "crop_margin")
"""The vision settings a strike's visual features depend on: a test set and a store must share them."""


def feature_settings(vision: dict[str, Any]) -> dict[str, Any]:
    """The ``FEATURE_SETTINGS`` of a vision config section (as recorded in a store, or a live one)."""
    return {key: vision.get(key) for key in FEATURE_SETTINGS}


def differing_features(a: dict[str, Any], b: dict[str, Any]) -> list[str]:
    """The ``FEATURE_SETTINGS`` both record and set differently (what neither records cannot differ)."""
    return [key for key in FEATURE_SETTINGS if a.get(key) is not None and b.get(key) is not None and a[key] != b[key]]


def check_testset_matches(store: SampleStore, table: Any) -> None:
    """Raise unless the test set was made for the store's environment (when it names one) with the same
    visual feature settings: otherwise features or strikes do not compare, and the figures mean nothing."""
    store.require_exploration()
    env, tested = store.run.get("environment"), table.meta.get("environment")
    if tested and not env:
        raise StoreError(f"{store.path} records no environment (it is no exploration), so test set "
                         f"'{table.name}' of '{tested}' does not apply", "Pass an exploration's store")
    if env and tested and env != tested:
        raise StoreError(f"test set '{table.name}' is of environment '{tested}', not of {store.path} ('{env}')",
                         "Pass the test set made for that environment")
    mine = feature_settings(store.config.get("vision", {}))
    theirs = table.meta.get("features") or {"backbone": table.meta.get("backbone")}
    differ = [f"{key} {theirs[key]!r} vs {mine[key]!r}" for key in differing_features(theirs, mine)]
    if differ:
        raise StoreError(f"test set '{table.name}' and {store.path} were made with other vision settings "
                         f"({'; '.join(differ)})", "Make the test set with the exploration's vision settings")


def check_same_vision_settings(store: SampleStore, config: CaverConfig) -> None:
    """Raise unless this run computes visual features as the store's exploration did (a test set
    meant for the store, put into it or made from its captures, must compare with its samples)."""
    theirs = feature_settings(store.config.get("vision", {}))
    differ = [f"--set vision.{k}={theirs[k]}"
              for k in differing_features(feature_settings(config.vision.__dict__), theirs)]
    if differ:
        raise OutputError(f"{store.path} was made with other vision settings than this run's",
                          f"Make its test set with them: caver {' '.join(differ)} testset ...")


def check_store_environment(store_path: Path, environment: str) -> None:
    """Raise unless the store explores ``environment`` (or records none): a test set of another
    environment inside it would be scored against strikes on other objects."""
    with SampleStore.open(store_path) as store:
        store.require_exploration(OutputError)
        explored = store.run.get("environment")
    if explored and explored != environment:
        raise OutputError(f"{store_path} is an exploration of '{explored}', not of '{environment}'",
                          f"Put the test set into a store of {environment}, or into its own file with -o")


def check_testset_target(*, name: str, out: Path | None, store: Path | None, replace_recorded: bool,
                         config: CaverConfig) -> None:
    """Raise unless the test set may be written there (see ``write_testset``): called before the strikes
    are made, so a refusal costs nothing, and again when they are written. Into a store, its features
    must be computed with the store's vision settings, or the two would not compare."""
    if store is not None:
        check_writable_folder(store.resolve().parent, "test set (written beside the store, then swapped in)")
        with SampleStore.open(store) as target:
            if name in target.testset_names():
                _check_replaceable(store, name, target.testset_meta(name), replace_recorded)
            check_same_vision_settings(target, config)
        return
    assert out is not None
    check_output_file(out, "test-set file", suffixes=(".h5",), may_replace_store=True)
    if is_store_file(out):
        with SampleStore.open(out) as old:
            if len(old):
                raise OutputError(f"{out} holds an exploration ({len(old)} samples), which the test set would "
                                  "replace", "Pass another -o path, or --store it to add the test set to it")
            for old_name in old.testset_names():
                if old_name != name and not replace_recorded:
                    raise OutputError(f"{out} holds test set '{old_name}', which test set '{name}' would replace",
                                      "Pass another -o path, or --replace to replace it")
                _check_replaceable(out, old_name, old.testset_meta(old_name), replace_recorded)


def write_testset(samples: list[Sample], meta: dict[str, Any], *, name: str, out: Path | None,
                  store: Path | None, config: CaverConfig, seed: int, replace_recorded: bool = False) -> Path:
    """Put the test set into an existing store (``store``) or a standalone file (``out``).

    What is there already is replaced only when it can be made again: a simulated test set of the same
    name (``caver testset make`` remakes it from its seed), or with ``replace_recorded`` a recorded one or
    a file's test set of another name. A file holding an exploration's samples is never replaced.
    """
    check_testset_target(name=name, out=out, store=store, replace_recorded=replace_recorded, config=config)
    if store is not None:
        with SampleStore.open(store, "r+") as target:
            target.put_testset(name, samples, meta)
        return store
    assert out is not None
    _remove_abandoned_copies(out)
    new = out.with_name(f"{out.name}.new-{os.getpid()}")
    with SampleStore.create(new, config=config.to_dict(), seed=seed, run={"kind": "testset", **meta}) as target:
        target.put_testset(name, samples, meta)
    os.replace(new, out)  # the old file stays whole until the new one is
    return out


def _remove_abandoned_copies(out: Path) -> None:
    """Delete new test-set files (and their temporaries) that a killed ``testset make`` left beside ``out``;
    a copy whose process still runs is another make's, and is left alone."""
    for copy in out.parent.glob(f"{out.name}.new-*"):
        pid = copy.name[len(out.name) + len(".new-"):].split(".", 1)[0]
        if pid.isdigit() and not _running(int(pid)):
            copy.unlink(missing_ok=True)


def _running(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:  # it runs, as someone else's process
        pass
    return True


def _check_replaceable(where: Path, name: str, meta: dict[str, Any], replace_recorded: bool) -> None:
    """Refuse to replace a recorded test set (real strikes cannot be made again) unless told to."""
    if meta.get("source") != SIMULATED_SOURCE and not replace_recorded:
        raise OutputError(f"{where} already holds test set '{name}', recorded from {meta.get('source', '?')}",
                          "Pass another --name, or --replace to replace it")


def ensure_testset(config: CaverConfig, scene: str, name: str, path: Path) -> None:
    """Make environment ``name``'s test set at ``path`` (``caver testset make``'s defaults) unless it is
    there: what the commands that run their own explorations (``--scene``) score against."""
    if not path.exists():
        samples, meta = make_testset(config, scene)
        write_testset(samples, meta, name=name, out=path, store=None, config=config, seed=0)


def load_testset(spec: str, stores: list[Path]) -> tuple[str, Any]:
    """A test set by file path (its only test set), or by name inside the first store that has it."""
    path = Path(spec)
    if path.suffix == ".h5" and not path.exists():
        raise StoreError(f"no test set at {path}",
                         f"Check the path, or make it: caver testset make --scene ENVIRONMENT -o {path}")
    if path.suffix == ".h5" or path.exists():
        with SampleStore.open(path) as holder:
            names = holder.testset_names()
            if len(names) != 1:
                raise StoreError(f"{path} holds {len(names)} test sets", "Name one: --testset NAME")
            return names[0], holder.testset(names[0])
    for store in stores:
        with SampleStore.open(store) as holder:
            if spec in holder.testset_names():
                return spec, holder.testset(spec)
    raise StoreError(f"no test set '{spec}' in {', '.join(map(str, stores))}",
                     "Make one with `caver testset make --scene ...` and pass its file")
