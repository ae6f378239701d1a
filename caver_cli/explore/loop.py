"""The resumable exploration loop (paper sections 3.3 and 4.1).

The environment's scenes are experienced in order; each gets its budget of successful samples. One
step: (capture when the scene starts) -> perceive -> score candidates -> select -> plan -> execute ->
strike -> return home along the same path -> detect the impact -> clip and MCEP -> append -> commit.
A failed attempt (no plan, a motion or tool fault, no impact above the calibrated threshold) is
committed as a failed sample with its reason, its point is excluded, and the loop moves on.

Every random choice comes from a stream keyed by (seed, purpose, counter), and the counters, the
policy's state and the robot's random streams are saved with each commit; a resumed run rebuilds the
capture, candidates and memory from the store and continues with exactly the samples an
uninterrupted run would have taken.
"""

from __future__ import annotations

import signal
import time
from collections import Counter
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from caver_cli.errors import IncompatibleStoreError, NoImpactError, RobotError, StoreError
from caver_cli.store import STAGES, Sample, SampleStore, Weights, move_to_backup

if TYPE_CHECKING:
    from caver_cli.config import CaverConfig, MemoryConfig
    from caver_cli.explore.policies import Choice, Policy
    from caver_cli.robots.base import RobotAdapter
    from caver_cli.scenes import Environment

_STREAM_CANDIDATES = 101
_STREAM_STEP = 102
_STREAM_PLAN = 103
RANDOM_POINT_TRIES = 200
EXCLUDE_RADIUS_M = 0.03
EXCLUDE_NORMAL_DEG = 30.0
#: the config sections that decide what an exploration samples: a resumed run must agree on them
#: (other sections, e.g. store or fit_weights, and sections added in later versions, do not count)
SAMPLING_SECTIONS = ("audio", "vision", "memory", "exploration", "motion", "robot", "camera", "sim")
#: keys within those sections that do not change the samples either
_NEUTRAL = {("vision", "device"), ("vision", "threads")}


@dataclass
class ExploreOptions:
    """What ``caver explore`` was asked to do."""

    scene: str
    strategy: str
    seed: int
    store: Path
    budget: int | None = None
    fresh: bool = False
    weights: str | None = None


@dataclass
class ExploreSummary:
    """What a run did, for the summary table and ``--json``."""

    store: str
    environment: str
    strategy: str
    seed: int
    complete: bool
    interrupted: bool
    scenes: list[dict[str, Any]] = field(default_factory=list)
    failures: dict[str, int] = field(default_factory=dict)
    seconds_per_sample: float | None = None
    stage_seconds_per_sample: dict[str, float] = field(default_factory=dict)
    resumed_from: int = 0
    backup: str | None = None
    gave_up: list[str] = field(default_factory=list)


def default_store_path(environment: str, strategy: str, seed: int) -> Path:
    """Where a run goes without --store: named by the environment's name (a scene file's ``name:``, not
    its file name, which is what the store records and later commands look up)."""
    return Path("runs") / f"{environment}-{strategy}-s{seed}" / "store.h5"


def _is_testset_file(path: Path) -> bool:
    """Whether ``path`` is a readable standalone test-set file (a damaged store may still be started over)."""
    try:
        with SampleStore.open(path) as existing:
            return existing.is_testset_file
    except StoreError:
        return False


def _run_identity(config: CaverConfig, env: Environment, options: ExploreOptions, weights: Weights,
                  budget: int) -> dict[str, Any]:
    """What makes a run the run it is, recorded in its store. The strike detector's levels are recorded
    themselves, not only the calibration file's path that the config holds: an edited file would
    otherwise change a resumed run's detection without a word."""
    from caver_cli.audio.calibration import detection_levels

    return {"kind": "exploration", "environment": env.name, "scene_file": env.source, "strategy": options.strategy,
            "robot": config.robot.type, "backbone": config.vision.backbone, "budget_per_scene": budget,
            "weights": weights.values, "scenes": [s.name for s in env.scenes],
            "detection_levels": list(detection_levels(config.audio))}


LATER_RUN_KEYS = ("detection_levels",)
"""Run-identity keys added after stores were first made: a store that lacks them resumes as before."""


def _differences(old: dict[str, Any], new: dict[str, Any], prefix: str = "") -> list[str]:
    out = []
    for key in sorted(set(old) | set(new)):
        a, b = old.get(key), new.get(key)
        name = f"{prefix}{key}"
        if isinstance(a, dict) and isinstance(b, dict):
            out += _differences(a, b, name + ".")
        elif a != b and tuple(name.split(".")[:2]) not in _NEUTRAL:
            out.append(f"{name}: stored {a!r}, now {b!r}")
    return out


def run_differences(stored_run: dict[str, Any], stored_config: dict[str, Any], run: dict[str, Any],
                    config: dict[str, Any]) -> list[str]:
    """How a run differs from the one that made a store, most telling first (empty: it may resume)."""
    priority = ("environment", "strategy", "backbone", "weights", "robot", "budget_per_scene")
    run = {k: v for k, v in run.items() if k in stored_run or k not in LATER_RUN_KEYS}
    run_diffs = sorted(_differences(stored_run, run),
                       key=lambda d: next((i for i, k in enumerate(priority) if d.startswith(k)), len(priority)))
    return run_diffs + _differences({k: stored_config.get(k) for k in SAMPLING_SECTIONS},
                                    {k: config.get(k) for k in SAMPLING_SECTIONS})


class Exploration:
    """One exploration run over one store. Use :meth:`run`; ``stop()`` ends it after the current step."""

    def __init__(self, config: CaverConfig, options: ExploreOptions, *, progress: Any = None) -> None:
        from caver_cli.scenes import load_environment

        self.config = config
        self.options = options
        self.env = load_environment(options.scene)
        self.budget = options.budget or self.env.budget_per_scene or config.exploration.budget_per_scene
        self.progress = progress
        self._stop = False
        self.backup: str | None = None

    def stop(self) -> None:
        self._stop = True

    # ------------------------------------------------------------------ store
    def _open_store(self, weights: Weights) -> SampleStore:
        opts, path = self.options, self.options.store
        run = _run_identity(self.config, self.env, opts, weights, self.budget)
        if path.exists() and _is_testset_file(path):
            raise IncompatibleStoreError(f"{path} is a test-set file, not an exploration's store",
                                         "Pass another --store (test sets stay as they are)")
        if path.exists() and opts.fresh:
            self.backup = str(move_to_backup(path))
        if not path.exists():
            store = SampleStore.create(path, config=self.config.to_dict(), seed=opts.seed, run=run,
                                       capacity=self.config.store.initial_capacity, fsync=self.config.store.fsync)
            store.set_weights(weights)
            return store
        store = SampleStore.open(path, "r+")
        diffs = self._differences(store, run)
        if diffs:
            store.close()
            raise IncompatibleStoreError(f"{path} was made by a different run ({'; '.join(diffs[:3])}"
                                         + (f"; and {len(diffs) - 3} more" if len(diffs) > 3 else "") + ")",
                                         "Resume with the same settings; for new ones, explore into a new store "
                                         "(caver explore --store NEW), or start this one over with caver explore "
                                         "--fresh (the old store is kept as a backup)")
        return store

    # ------------------------------------------------------------------ the run
    def run(self) -> ExploreSummary:
        from caver_cli.memory import AudioVisualMemory
        from caver_cli.motion.facade import MotionPlanner

        cfg = self.config
        weights_cfg, weights = self._weights()
        finished = self._finished(weights)
        if finished is not None:
            return finished
        adapter = self._prepare()
        store = self._open_store(weights)
        try:
            state = store.state
            self.resumed_from = len(store)
            self.policy.restore(state.get("policy", {}))
            self.memory = AudioVisualMemory.from_store(store, weights_cfg, weights=weights)
            with adapter as robot:
                robot.restore(state.get("robot", {}))
                self.robot = robot
                self.planner = MotionPlanner(robot.model, cfg.motion, seed=self.options.seed)
                self.oracle = robot.oracle() if cfg.exploration.annotate == "oracle" else None
                self._loop(store, state)
            return self._summary(store)
        finally:
            store.close()

    def _weights(self) -> tuple[MemoryConfig, Weights]:
        """The memory settings and the weights (``--weights`` over the config's), checked."""
        from caver_cli.memory import resolve_weights
        from caver_cli.vision.features import COMPONENTS

        weights_cfg = self.config.memory if self.options.weights is None else _with_weights(self.config.memory,
                                                                                             self.options.weights)
        return weights_cfg, resolve_weights(weights_cfg, COMPONENTS)

    def _finished(self, weights: Weights) -> ExploreSummary | None:
        """The summary of this very run when its store holds it finished, read without a writable open, the
        robot or the encoder; else None (and :meth:`_open_store` creates, resumes or refuses as usual).
        Commands that resume every exploration they are given (classify, evaluate-mcd, imitate) then pay a
        read for a finished one instead of seconds of set-up, and several can share its store at once."""
        path = self.options.store
        if self.options.fresh or not path.exists() or _is_testset_file(path):
            return None
        run = _run_identity(self.config, self.env, self.options, weights, self.budget)
        with SampleStore.open(path, "r") as store:
            if not store.state.get("complete") or self._differences(store, run):
                return None
            self.resumed_from = len(store)
            return self._summary(store)

    def _differences(self, store: SampleStore, run: dict[str, Any]) -> list[str]:
        """How this run differs from the one that made ``store`` (empty: it may resume)."""
        diffs = run_differences(store.run, store.config, run, self.config.to_dict())
        if store.seed != self.options.seed:
            diffs.insert(0, f"seed: stored {store.seed}, now {self.options.seed}")
        return diffs

    def _prepare(self) -> RobotAdapter:
        """The robot (not yet connected); sets the policy, segmenter and encoder. Everything the options
        name is checked here or in :meth:`_weights`, before the store is created, resumed or moved aside:
        a bad strategy, robot type, weights file or vision setting leaves no store behind."""
        from caver_cli.explore.policies import make_policy
        from caver_cli.robots.base import make_adapter
        from caver_cli.vision.features import VisualEncoder
        from caver_cli.vision.segment import make_segmenter

        cfg = self.config
        self.policy: Policy = make_policy(self.options.strategy)
        adapter = make_adapter(cfg, self.options.seed)
        if cfg.exploration.annotate == "oracle" and not adapter.has_oracle:
            from caver_cli.errors import ConfigError

            raise ConfigError(f"robot '{cfg.robot.type}' has no oracle to label the materials it strikes",
                              "Explore with caver --set exploration.annotate=none explore ..., then label the "
                              "strikes with `caver classify label-sheet`")
        self.segmenter = make_segmenter(cfg.vision)
        self.encoder = VisualEncoder(cfg.vision)
        return adapter

    def _loop(self, store: SampleStore, state: dict[str, Any]) -> None:
        scene = int(state.get("scene_index", 0))
        self.counters = {"step": int(state.get("step", 0)), "captures": int(state.get("captures", 0))}
        scene_ok = int(state.get("scene_ok", 0))
        streak = int(state.get("streak", 0))
        self.excluded = set(state.get("excluded", []))
        gave_up = list(state.get("gave_up", []))
        capture_index = state.get("capture")
        self.capture_seq = int(state.get("capture_seq", 0))
        loaded = None
        while scene < len(self.env.scenes) and not self._stop:
            if loaded != scene:
                self.robot.load_scene(self.env, scene)
                loaded = scene
                if capture_index is None:
                    self.policy.new_scene()
                    capture_index = self._capture(store, scene)
                self._perceive(store.capture(capture_index))
            if scene_ok >= self.budget:
                scene, scene_ok, streak, capture_index = scene + 1, 0, 0, None
                self.excluded = set()
                continue
            sample = self._step(scene, capture_index)
            scene_ok += sample.ok
            streak = 0 if sample.ok else streak + 1
            if streak >= self.config.exploration.max_attempts_per_sample:
                gave_up.append(self.env.scene(scene).name)  # the scene defeats the robot: move on
                scene_ok = self.budget
            elif not self.available.any():  # every candidate has been tried: look again
                capture_index = self._capture(store, scene)
                self.excluded = set()
                self._perceive(store.capture(capture_index))
            row = store.append(sample)
            if sample.ok:
                self.memory.add(sample, row)
            store.commit({"scene_index": scene, "scene_ok": scene_ok, "streak": streak, "capture": capture_index,
                          "capture_seq": self.capture_seq, "excluded": sorted(self.excluded), "gave_up": gave_up,
                          "policy": self.policy.state(), "robot": self.robot.state(), **self.counters,
                          "complete": False})
            if self.progress:
                self.progress(sample, self.env.scene(scene).name)
        if not self._stop:
            final = dict(store.state)
            final.update({"scene_index": len(self.env.scenes), "complete": True, "capture": None})
            store.commit(final)

    # ------------------------------------------------------------------ perception
    def _capture(self, store: SampleStore, scene: int) -> int:
        """Capture, segment, and record the observation in the store (atomically); its index."""
        t0 = time.perf_counter()
        obs = self.robot.capture()
        seg = self.segmenter.segment(obs)
        self._perception_s = time.perf_counter() - t0
        self.counters["captures"] += 1
        self.capture_seq = self.counters["captures"]
        return store.add_capture(scene=self.env.scene(scene).name, scene_index=scene, timestamp=obs.timestamp,
                                 rgb=obs.rgb, depth=obs.depth, intrinsics=obs.intrinsics, extrinsics=obs.extrinsics,
                                 objects=obs.objects, segmentation=seg.labels,
                                 segment_labels=dict(enumerate(seg.names)))

    def _perceive(self, capture: Any) -> None:
        """Candidates and their features for a stored capture (the same after a resume)."""
        from caver_cli.vision.candidates import make_candidates
        from caver_cli.vision.captured import perceived
        from caver_cli.vision.pointcloud import scene_cloud

        t0 = time.perf_counter()
        self.observation, self.segmentation = perceived(capture)
        self.capture_index = capture.index
        # keyed by the run's own count of captures, not the store's index: a run killed between a capture
        # and its first commit leaves that capture in the store, and the resumed run captures again
        rng = np.random.default_rng([self.options.seed, _STREAM_CANDIDATES, self.capture_seq])
        self.cloud = scene_cloud(self.observation, self.config.vision, rng)
        self.candidates = make_candidates(self.observation, self.segmentation, self.config.vision, rng, self.cloud)
        self.features = self.encoder.encode(self.observation, self.segmentation, self.candidates)
        # points the tool can never reach (instant kinematic checks) are not hitting locations at all
        self.feasible = np.array([self.planner.quick_check(c) is None for c in self.candidates])
        self.available = self.feasible & np.array([i not in self.excluded for i in range(len(self.candidates))])
        self._perception_s = getattr(self, "_perception_s", 0.0) + time.perf_counter() - t0

    def _random_point(self, rng: np.random.Generator) -> tuple[Any, dict[str, np.ndarray]]:
        """A uniformly random valid hitting location: cloud points the tool cannot reach are redrawn."""
        from caver_cli.vision.candidates import random_cloud_point

        for _ in range(RANDOM_POINT_TRIES):
            candidate = random_cloud_point(self.observation, self.segmentation, self.config.vision, rng, self.cloud)
            if self.planner.quick_check(candidate) is None:
                break
        features = self.encoder.encode(self.observation, self.segmentation, [candidate])
        return candidate, {k: v[0] for k, v in features.items()}

    # ------------------------------------------------------------------ one step
    def _step(self, scene: int, capture_index: int) -> Sample:
        from caver_cli.explore.policies import Context
        from caver_cli.motion.facade import PlanFailure

        step = self.counters["step"]
        self.counters["step"] += 1
        timing = dict.fromkeys(STAGES, 0.0)
        timing["perception"], self._perception_s = getattr(self, "_perception_s", 0.0), 0.0
        t_start = time.time()
        t0 = time.perf_counter()
        rng = np.random.default_rng([self.options.seed, _STREAM_STEP, step])
        ctx = Context(candidates=self.candidates, features=self.features, available=self.available,
                      memory=self.memory, objects=self.segmentation.objects, rng=rng, random_point=self._random_point)
        choice = self.policy.select(ctx)
        timing["selection"] = time.perf_counter() - t0
        base = {"scene": self.env.scene(scene).name, "scene_index": scene, "step": step,
                "strategy": self.options.strategy, "capture": capture_index, "object": choice.candidate.object,
                "part": choice.candidate.part, "pixel": np.asarray(choice.candidate.pixel),
                "point": np.asarray(choice.candidate.point), "normal": np.asarray(choice.candidate.normal)}

        def failed(reason: str) -> Sample:
            self._exclude_around(choice)
            self.policy.observe(choice, False)
            return Sample(ok=False, failure=reason[:64], t_start=t_start, t_end=time.time(),
                          timing=np.array([timing[s] for s in STAGES], np.float32), **base)

        t0 = time.perf_counter()
        self.planner.reseed(int(np.random.default_rng([self.options.seed, _STREAM_PLAN, step]).integers(2**31)))
        plan = self.planner.plan_strike(self.observation, choice.candidate, self.robot.joint_positions())
        timing["planning"] = time.perf_counter() - t0
        if isinstance(plan, PlanFailure):
            return failed(plan.reason)
        base["tool_pose"] = plan.tool_pose
        t0 = time.perf_counter()
        try:
            self.robot.execute(plan.path)
        except RobotError:
            self.robot.home()
            timing["motion"] = time.perf_counter() - t0
            return failed("motion_fault")
        timing["motion"] = time.perf_counter() - t0
        t0 = time.perf_counter()
        try:
            recording = self.robot.strike()
        except RobotError:
            recording = None
        timing["strike"] = time.perf_counter() - t0
        t0 = time.perf_counter()
        try:
            self.robot.execute(plan.path[::-1])
        except RobotError:
            self.robot.home()
        timing["motion"] += time.perf_counter() - t0
        if recording is None:
            return failed("tool_fault")
        t0 = time.perf_counter()
        try:
            impact = _process(recording, self.config)
        except NoImpactError:
            timing["audio"] = time.perf_counter() - t0
            return failed("no_impact")
        timing["audio"] = time.perf_counter() - t0
        material, label = self._annotate()
        sample = Sample(ok=True, t_start=t_start, t_end=time.time(), material=material, label=label,
                        timing=np.array([timing[s] for s in STAGES], np.float32), peak=impact.peak,
                        snr_db=impact.snr_db, padded=impact.padded, visual=choice.features, clip=impact.clip,
                        mcep=impact.mcep, **base)
        self.policy.observe(choice, True)
        if choice.index is not None:
            self.excluded.add(choice.index)
            self.available[choice.index] = False
        return sample

    def _exclude_around(self, choice: Choice) -> None:
        """After a failed attempt, the point and its like neighbours (same object, within
        ``EXCLUDE_RADIUS_M``, normals within ``EXCLUDE_NORMAL_DEG``) are not tried again in this capture:
        the robot resamples elsewhere rather than failing the same way next door."""
        if choice.index is None:
            return
        here = self.candidates[choice.index]
        cos = np.cos(np.radians(EXCLUDE_NORMAL_DEG))
        for j, other in enumerate(self.candidates):
            near = np.linalg.norm(np.asarray(other.point) - here.point) < EXCLUDE_RADIUS_M
            alike = other.object == here.object and float(np.dot(other.normal, here.normal)) > cos
            if j == choice.index or (near and alike):
                self.excluded.add(j)
                self.available[j] = False

    def _annotate(self) -> tuple[str, str]:
        """The material (class) and label of what the tool struck: the simulator's oracle plays the
        paper's human annotator; nothing else in the loop looks at it."""
        if self.oracle is None:
            return "", ""
        truth = self.oracle.last_strike()
        return (truth.material_class, truth.label) if truth is not None else ("", "")

    # ------------------------------------------------------------------ reporting
    def _summary(self, store: SampleStore) -> ExploreSummary:
        ok = store.column("ok")
        scenes = []
        names = store.column("scene")
        for i, scene in enumerate(self.env.scenes):
            mine = names == scene.name
            scenes.append({"scene": scene.name, "index": i, "ok": int((ok & mine).sum()),
                           "failed": int((~ok & mine).sum())})
        failures = Counter(str(f) for f, s in zip(store.column("failure"), ok) if not s)
        timing = store.column("timing")
        t0, t1 = store.column("t_start"), store.column("t_end")
        n_ok = max(int(ok.sum()), 1)
        state = store.state
        return ExploreSummary(
            store=str(store.path), environment=self.env.name, strategy=self.options.strategy, seed=self.options.seed,
            complete=bool(state.get("complete")), interrupted=self._stop, scenes=scenes, failures=dict(failures),
            # perception is charged to the step after a capture, before its t_start
            seconds_per_sample=float(((t1 - t0).sum() + timing[:, STAGES.index("perception")].sum()) / n_ok)
            if ok.any() else None,
            stage_seconds_per_sample={s: float(timing[:, i].sum() / n_ok) for i, s in enumerate(STAGES)},
            resumed_from=self.resumed_from, backup=self.backup, gave_up=list(state.get("gave_up", [])))


def _process(recording: Any, config: CaverConfig) -> Any:
    from caver_cli.audio.impact import process_recording

    return process_recording(recording.audio, recording.sample_rate, config.audio)


def _with_weights(memory_cfg: Any, path: str) -> Any:
    from dataclasses import replace

    return replace(memory_cfg, weights=path)


def run_exploration(config: CaverConfig, options: ExploreOptions, *, progress: Any = None,
                    handle_sigint: bool = False) -> ExploreSummary:
    """Run (or resume) an exploration. With ``handle_sigint``, Ctrl-C finishes the current step first."""
    exploration = Exploration(config, options, progress=progress)
    if not handle_sigint:
        return exploration.run()
    previous = signal.getsignal(signal.SIGINT)

    def on_sigint(signum: int, frame: Any) -> None:
        if exploration._stop:  # a second Ctrl-C: stop now (committed samples are safe)
            raise KeyboardInterrupt
        exploration.stop()

    signal.signal(signal.SIGINT, on_sigint)
    try:
        return exploration.run()
    finally:
        signal.signal(signal.SIGINT, previous)

