"""The robot plays what it heard (``caver imitate SONG --play``): the inferred strikes, with its own tool.

For every inferred strike the robot strikes where the matched sound was made: the point of the stored
sample whose sound matched (the memory's x, with its normal), since on a bar a few centimetres change
the sound (the fundamental's nodes lie 0.22 of the length from the ends) and a candidate point only
shares its part and look with it. Then the matched candidate point, then other candidate points of the
same part, nearest first, until a plan (``MotionPlanner.plan_strike``, the exploration's planner, on a
fresh capture) reaches one. The robot moves there, strikes, records and returns home.

The arm cannot move from bar to bar at a song's tempo, so the performance is assembled from the
strikes' recordings: each is placed so that its strike's peak lands at the song's time, and consecutive
recordings meet halfway between strikes (or where the later one's recording begins, if that is later)
with an equal-power crossfade, so the room noise stays level and nothing clicks; the time before the
first strike is the microphone listening. A strike's tail therefore ends where the next recording takes
over (at the latest halfway to the next strike) rather than ringing under it.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np

if TYPE_CHECKING:
    from caver_cli.config import CaverConfig
    from caver_cli.scenes import Environment
    from caver_cli.tasks.imitate import PredictedField
    from caver_cli.tasks.songs import Instrument

XFADE_S = 0.02
"""Crossfade between consecutive recordings."""
RING_S = 1.0
"""How long the last strike is heard."""
RECORD_MARGIN_S = 1.0
"""Each strike's recording window exceeds the time to the next strike by this (covers the tool's onset)."""
ALTERNATIVES = 8
"""Other candidate points of the same part tried when no plan reaches the inferred one."""
_STREAM_PLAN = 9201


@dataclass
class Performance:
    """The assembled recording and what happened at every strike."""

    audio: np.ndarray
    sample_rate: int
    played: list[dict[str, Any]]


def perform(config: CaverConfig, env: Environment, instrument: Instrument, strikes: list[dict[str, Any]],
            field: PredictedField, sample_normals: dict[int, np.ndarray], *, seed: int) -> Performance:
    """Play ``strikes`` (rows of ``SongImitator.imitate``: time, label, candidate, store_row, sample_point) on
    the configured robot; ``sample_normals`` maps a store row to its sample's surface normal."""
    from caver_cli.audio.impact import detect_strikes
    from caver_cli.errors import RobotError
    from caver_cli.motion.facade import MotionPlanner, PlanFailure
    from caver_cli.robots.base import make_adapter

    sr = config.audio.sample_rate
    times = [s["time_s"] for s in strikes]
    played: list[dict[str, Any]] = []
    recordings: list[tuple[float, np.ndarray, float]] = []  # (song time, recording, its peak time)
    with make_adapter(config, seed) as robot:
        robot.load_scene(env, instrument.scene_index)
        observation = robot.capture()
        oracle = robot.oracle()
        planner = MotionPlanner(robot.model, config.motion, seed=seed)
        for n, strike in enumerate(strikes):
            gap = (times[n + 1] - times[n]) if n + 1 < len(strikes) else RING_S
            row = {"time_s": strike["time_s"], "label": strike["label"], "part": strike["part"], "played": False}
            planner.reseed(int(np.random.default_rng([seed, _STREAM_PLAN, n]).integers(2**31)))
            plan = None
            reasons = []
            stored = _Point(np.asarray(strike["sample_point"], float), sample_normals[strike["store_row"]])
            targets = [("sample", stored)] + [(int(c), _Point(field.points[c], field.normals[c]))
                                              for c in _alternatives(field, strike["candidate"])]
            which, target = targets[0]
            for which, target in targets:  # noqa: B007 - the last tried is used below
                plan = planner.plan_strike(observation, target, robot.joint_positions())
                if not isinstance(plan, PlanFailure):
                    break
                reasons.append(plan.reason)
                plan = None
            if plan is None:
                row["reason"] = "no plan (" + ", ".join(sorted(set(reasons))) + ")"
                played.append(row)
                continue
            try:
                robot.execute(plan.path)
                recording = robot.strike(gap + RECORD_MARGIN_S)
                robot.execute(plan.path[::-1])
            except RobotError as exc:
                robot.home()
                row["reason"] = f"robot fault: {exc.message}"
                played.append(row)
                continue
            struck = oracle.last_strike() if oracle is not None else None
            audio = _at_rate(recording.audio, recording.sample_rate, sr)
            found = detect_strikes(audio, sr, noise_floor_dbfs=None, threshold_db=config.audio.threshold_db,
                                   min_separation_s=config.audio.min_strike_separation_s)
            if not found:
                row["reason"] = "no_impact"
                played.append(row)
                continue
            peak = max(found, key=lambda s: s.peak)
            recordings.append((strike["time_s"], audio, peak.index / sr))
            row.update({"played": True, "point": [round(float(v), 4) for v in target.point],
                        "target": "stored sample" if which == "sample" else (
                            "matched candidate" if which == strike["candidate"] else "another candidate"),
                        "struck": None if struck is None else (struck.label or struck.part)})
            played.append(row)
        first = recordings[0][0] - recordings[0][2] if recordings else RING_S
        background = robot.listen(max(first, 0.0) + 2 * XFADE_S)
        bed = _at_rate(background.audio, background.sample_rate, sr)
    return Performance(audio=assemble(bed, recordings, sr), sample_rate=sr, played=played)


def assemble(bed: np.ndarray, recordings: list[tuple[float, np.ndarray, float]], sr: int) -> np.ndarray:
    """One recording from strike recordings (song time, samples, peak time within them), see the module
    doc; ``bed`` (background) fills the time before the first."""
    if not recordings:
        return bed.astype(np.float32)
    fade = max(1, round(XFADE_S * sr))
    starts = []  # where each recording's segment begins in the performance (samples)
    for n, (time_s, _, peak_s) in enumerate(recordings):
        begin = time_s - peak_s
        if n:
            begin = max(begin, 0.5 * (recordings[n - 1][0] + time_s))
        starts.append(max(0, round(begin * sr)))
    end = round((recordings[-1][0] + RING_S) * sr)
    out = np.zeros(end + fade, np.float64)
    segments = [(0, bed, 0)] + [(start, audio, round((time_s - peak_s) * sr))
                                for start, (time_s, audio, peak_s) in zip(starts, recordings)]
    bounds = [s for s, _, _ in segments[1:]] + [end]
    for k, (start, audio, origin) in enumerate(segments):
        stop = bounds[k] + fade
        piece = np.zeros(stop - start)
        src = audio[max(0, start - origin):max(0, stop - origin)]
        piece[:src.size] = src
        t = np.arange(min(fade, piece.size))
        if k:  # fade in (equal power: sin^2 + cos^2 = 1 keeps the noise level)
            piece[:t.size] *= np.sin(0.5 * math.pi * (t + 0.5) / fade)
        piece[-t.size:] *= np.cos(0.5 * math.pi * (t + 0.5) / fade)
        out[start:stop] += piece
    return out[:end].astype(np.float32)


@dataclass(frozen=True)
class _Point:
    point: np.ndarray
    normal: np.ndarray


def _alternatives(field: PredictedField, chosen: int) -> list[int]:
    """The chosen candidate, then up to ``ALTERNATIVES`` others of the same part, nearest first."""
    same = np.flatnonzero((field.objects == field.objects[chosen]) & (field.parts == field.parts[chosen]))
    same = same[same != chosen]
    order = same[np.argsort(np.linalg.norm(field.points[same] - field.points[chosen], axis=1))]
    return [chosen, *order[:ALTERNATIVES].tolist()]


def _at_rate(audio: np.ndarray, sr_from: int, sr_to: int) -> np.ndarray:
    from caver_cli.audio.io import resample

    return resample(np.asarray(audio, np.float32), sr_from, sr_to).astype(np.float64)
