"""The imitation study (paper sections 4.3 and 4.4): accuracy of playing by ear and of telling which object
was put down, from simulated human demonstrations, beside chance and beside an audio-only retrieval.

    .venv/bin/python benchmarks/bench_imitate.py [--budget N] [--demo-seeds 3] [--exploration-seeds 3]
        [--first-seed 0] [--first-demo-seed 100] [--tasks music,placement] [--work runs/bench-imitate]

1. Explores ``instruments`` and ``pickplace`` with the curious policy (``--exploration-seeds`` seeds from
   ``--first-seed``;
   stores under ``--work``, resumed when they exist).
2. Renders every song of ``datasets/songs`` (mallet on the xylophone, drumstick on the drums) and every
   movable object of ``pickplace`` put on every surface, once per demonstration seed (``--first-demo-seed``, ...),
   heard twice (``RECORDERS``): by a recorder at ``DEMO_MICROPHONE`` with its own room response (the
   headline protocol) and by the robot's own microphone; ``DEMO_SNR_DB`` of room noise in both.
3. Imitates each with the paper's procedure (``caver_cli.tasks.imitate``) and scores it.

Ratios printed: accuracy over chance, and the full audio -> vision procedure over "audio retrieval" (the
heard strike's nearest stored strike by MCD among the instrument's samples, labelled by the annotator:
what the procedure would give if vision -> audio prediction were perfect), the time to imitate a song
over the song's length (real-time factor), and the default placement matcher's accuracy over each other
one of ``VARIANTS`` (the paper's plain MCD among them), on the same demonstrations.

``--tasks placement`` runs only the placement study (about 3.5 min per three explorations on an idle 2-core
VM; the music study about 2 min).
"""

from __future__ import annotations

import argparse
import json
import sys
import tempfile
import time
from collections import defaultdict
from pathlib import Path

import numpy as np

from caver_cli.tasks.imitate import PLACEMENT_LIFTER

REPO = Path(__file__).resolve().parent.parent
SONGS = REPO / "datasets" / "songs"
DEMO_SEED_BASE = 100
RECORDERS = ("recorder", "robot-microphone")
"""``recorder``: the person's recorder elsewhere in the room (the issue's protocol, the headline figures);
``robot-microphone``: the robot's own microphone (its position and room response), the same demonstrations."""
VARIANTS = {"default": ("search", PLACEMENT_LIFTER), "paper-mcd": ("search", 1),
            "recorded-levels": ("recorded", PLACEMENT_LIFTER), "equal-levels": ("equal", PLACEMENT_LIFTER),
            "recorded-paper-mcd": ("recorded", 1)}
"""Placement matchers compared, (levels, lifter): the default (``caver imitate placement``) first; the
paper's plain MCD (c0 left out only) with the same levels; other superposition levels."""
TASKS = ("music", "placement")


def demo_settings(config, seed: int, recorder: str, exploration_seed: int):
    from caver_cli.tasks.demo_audio import DEMO_MICROPHONE, DEMO_SNR_DB, DemoSettings

    if recorder == "recorder":
        return DemoSettings(microphone_position=DEMO_MICROPHONE, snr_db=DEMO_SNR_DB, seed=seed)
    return DemoSettings(microphone_position=tuple(config.sim.microphone_position), snr_db=DEMO_SNR_DB, seed=seed,
                        room_seed=exploration_seed)


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--budget", type=int, default=None, help="samples per scene (default: the scene files')")
    parser.add_argument("--demo-seeds", type=int, default=3, help="renderings of every song and placement")
    parser.add_argument("--exploration-seeds", type=int, default=3, help="explorations (seeds 0, 1, ...) pooled")
    parser.add_argument("--work", type=Path, default=REPO / "runs" / "bench-imitate")
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--tasks", default=",".join(TASKS), help="music, placement or both")
    parser.add_argument("--first-seed", type=int, default=0, help="first exploration seed")
    parser.add_argument("--first-demo-seed", type=int, default=DEMO_SEED_BASE,
                        help="first demonstration seed (another than the default: demonstrations nothing was "
                             "tuned on)")
    args = parser.parse_args()

    from caver_cli.config import load_config
    from caver_cli.explore.loop import ExploreOptions
    from caver_cli.tasks.runs import run_many

    config = load_config()
    args.work.mkdir(parents=True, exist_ok=True)
    tag = f"b{args.budget or 'scene'}"
    explorations = range(args.first_seed, args.first_seed + args.exploration_seeds)
    tasks = [t for t in args.tasks.split(",") if t]
    if not tasks or set(tasks) - set(TASKS):
        parser.error(f"--tasks: choose from {', '.join(TASKS)}")
    envs = {"music": "instruments", "placement": "pickplace"}
    runs = {(envs[t], e): args.work / f"{envs[t]}-curious-s{e}-{tag}.h5"
            for e in explorations for t in tasks}
    t0 = time.perf_counter()
    run_many(config, [ExploreOptions(scene=env, strategy="curious", seed=e, store=path, budget=args.budget)
                      for (env, e), path in runs.items()], workers=args.workers)
    print(f"{len(runs)} explorations ready in {time.perf_counter() - t0:.0f} s under {args.work}")
    seeds = [args.first_demo_seed + k for k in range(args.demo_seeds)]
    report = {"budget": args.budget, "demo_seeds": seeds, "exploration_seeds": list(explorations)}
    for recorder in RECORDERS:
        per_run = []
        for e in explorations:
            print(f"--- exploration seed {e}, demonstrations heard by {recorder}")
            run = {}
            if "music" in tasks:
                run["music"] = music(config, runs[("instruments", e)], seeds, recorder, e)
            if "placement" in tasks:
                run["placement"] = placement(config, runs[("pickplace", e)], seeds, recorder, e)
            per_run.append(run)
        report[recorder] = {"runs": per_run, "pooled": pooled(per_run)}
        summary = [f"{k} {v['accuracy']:.1%} of {v['n']} (chance {v['chance']:.1%}, "
                   f"x{v['accuracy'] / v['chance']:.1f})" for k, v in report[recorder]["pooled"].items()]
        print(f"=== pooled over {args.exploration_seeds} exploration(s), heard by {recorder}: " + "; ".join(summary))
    out = args.work / f"imitate-{tag}-{'-'.join(tasks)}-s{args.first_seed}-d{args.first_demo_seed}.json"
    out.write_text(json.dumps(report, indent=1))
    print(f"report: {out}")
    return 0


def pooled(per_run: list[dict]) -> dict:
    """Accuracy over every strike / placement of every exploration."""
    out = {}
    for name in ("xylophone", "drums") if "music" in per_run[0] else ():
        n = sum(r["music"][name]["strikes"] for r in per_run)
        correct = sum(r["music"][name]["correct"] for r in per_run)
        out[name] = {"n": n, "accuracy": correct / n, "chance": per_run[0]["music"][name]["chance"]}
    if "placement" not in per_run[0]:
        return out
    n = sum(r["placement"]["placements"] for r in per_run)
    correct = sum(r["placement"]["correct_default"] for r in per_run)
    out["placement"] = {"n": n, "accuracy": correct / n, "chance": per_run[0]["placement"]["chance"]}
    return out


def music(config, store: Path, seeds: list[int], recorder: str, exploration_seed: int) -> dict:
    import soundfile as sf

    from caver_cli.audio.mcd import mcd_to_many
    from caver_cli.scenes import load_environment
    from caver_cli.store import SampleStore
    from caver_cli.tasks.demo_audio import render_song
    from caver_cli.tasks.imitate import SongImitator, pair_by_time, score
    from caver_cli.tasks.songs import find_instrument, read_truth

    env = load_environment("instruments")
    with SampleStore.open(store) as s:
        ok = s.column("ok")
        bank_labels, bank_mcep, bank_scene = s.column("label")[ok], s.column("audio/mcep")[ok], s.column("scene")[ok]
    results = {}
    for name in ("xylophone", "drums"):
        instrument = find_instrument(env, name)
        imitator = SongImitator(config, store, instrument, per_object=120, seed=0)
        mine = (bank_scene == instrument.scene) & np.isin(bank_labels, instrument.labels)
        totals = defaultdict(int)
        per_song, seconds, song_seconds = {}, 0.0, 0.0
        for path in sorted(SONGS.glob(f"{name}-*.csv")):
            song = read_truth(path, instrument.labels)
            for seed in seeds:
                demo = render_song(config, env, instrument, song,
                                   demo_settings(config, seed, recorder, exploration_seed))
                with tempfile.NamedTemporaryFile(suffix=".wav") as fh:
                    sf.write(fh.name, demo.audio, demo.sample_rate, subtype="PCM_16")
                    t0 = time.perf_counter()
                    result, heard = imitator.imitate(Path(fh.name))
                    seconds += time.perf_counter() - t0
                song_seconds += len(demo.audio) / demo.sample_rate
                times = [s["time_s"] for s in result.strikes]
                sc = score(times, [s["label"] for s in result.strikes], song, len(instrument.labels))
                # audio retrieval: the nearest stored strike of the instrument by MCD, the annotator's label
                retrieved = [str(bank_labels[mine][int(np.argmin(mcd_to_many(h.mcep, bank_mcep[mine])))])
                             for h in heard]
                pairs = pair_by_time(np.asarray(times), np.asarray(song.times_s))
                totals["retrieval_correct"] += sum(retrieved[d] == song.labels[t] for t, d in pairs.items())
                for key in ("truth_strikes", "correct", "missed", "extra"):
                    totals[key] += sc[key]
                per_song[f"{path.stem}@{seed}"] = round(sc["accuracy"], 3)
                if seed == seeds[0] and recorder == RECORDERS[0] and exploration_seed == 0:
                    for key, value in play_back(config, env, instrument, imitator, result).items():
                        totals[key] += value
        n = totals["truth_strikes"]
        accuracy, chance = totals["correct"] / n, 1.0 / len(instrument.labels)
        retrieval = totals["retrieval_correct"] / n
        if totals["played"]:
            print(f"{name:10s} --play: {totals['played']}/{totals['inferred']} strikes played, heard back as "
                  f"inferred {totals['heard_back_same']}/{totals['inferred']}, struck part plays the inferred "
                  f"label {totals['struck_same']}/{totals['inferred']}")
        results[name] = {"strikes": n, "correct": totals["correct"], "accuracy": accuracy, "chance": chance,
                         "audio_retrieval_accuracy": retrieval,
                         "play": {k: totals[k] for k in ("inferred", "played", "heard_back_same", "struck_same")},
                         "missed": totals["missed"], "extra": totals["extra"], "per_song": per_song,
                         "seconds_per_song_second": seconds / song_seconds}
        print(f"{name:10s} accuracy {accuracy:6.1%} over {n} strikes  chance {chance:5.1%}  "
              f"(x{accuracy / chance:.1f} chance)  audio retrieval {retrieval:6.1%} (procedure/retrieval "
              f"{accuracy / max(retrieval, 1e-9):.2f})  missed {totals['missed']} extra {totals['extra']}  "
              f"real-time factor {seconds / song_seconds:.3f}")
    return results


def play_back(config, env, instrument, imitator, result) -> dict:
    """``caver imitate --play``: the robot plays the inferred strikes; the performance is heard back."""
    import soundfile as sf

    from caver_cli.tasks.imitate import pair_by_time
    from caver_cli.tasks.perform import perform

    played = perform(imitator.config, env, instrument, result.strikes, imitator.field, imitator.sample_normals,
                     seed=0)
    with tempfile.NamedTemporaryFile(suffix=".wav") as fh:
        sf.write(fh.name, played.audio, played.sample_rate, subtype="PCM_16")
        heard, _ = imitator.imitate(Path(fh.name))
    inferred = [s["label"] for s in result.strikes]
    pairs = pair_by_time(np.asarray([s["time_s"] for s in heard.strikes]),
                         np.asarray([s["time_s"] for s in result.strikes]))
    return {"inferred": len(inferred), "played": sum(p["played"] for p in played.played),
            "heard_back_same": sum(heard.strikes[d]["label"] == inferred[t] for t, d in pairs.items()),
            "struck_same": sum(p.get("struck") == label for p, label in zip(played.played, inferred))}


def placement(config, store: Path, seeds: list[int], recorder: str, exploration_seed: int) -> dict:
    import soundfile as sf

    from caver_cli.errors import NoImpactError
    from caver_cli.scenes import load_environment
    from caver_cli.tasks.demo_audio import render_placement
    from caver_cli.tasks.imitate import PlacementImitator, placement_candidates

    env = load_environment("pickplace")
    surfaces = [name for name, obj in env.objects.items() if obj.category == "surface"]
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        for on in surfaces:
            imitators = {name: PlacementImitator(config, store, env, on, per_object=40, seed=0, levels=levels,
                                                 lifter=lifter) for name, (levels, lifter) in VARIANTS.items()}
            _, movable = placement_candidates(env, on)
            for seed in seeds:
                for obj in movable:
                    demo = render_placement(config, env, obj, on,
                                            demo_settings(config, seed, recorder, exploration_seed))
                    wav = Path(tmp) / f"{obj}-{on}-{seed}.wav"
                    sf.write(str(wav), demo.audio, demo.sample_rate, subtype="PCM_16")
                    row = {"object": obj, "on": on, "seed": seed}
                    for mode, imitator in imitators.items():
                        try:
                            row[mode] = imitator.imitate(wav).predicted
                        except NoImpactError:
                            row[mode] = None  # too quiet to detect: counts as wrong
                    rows.append(row)
    chance = 1.0 / len(placement_candidates(env, surfaces[0])[1])
    summary = {"placements": len(rows), "chance": chance, "undetected": sum(r["default"] is None for r in rows)}
    for mode in VARIANTS:
        summary[f"correct_{mode}"] = int(sum(r[mode] == r["object"] for r in rows))
        summary[f"accuracy_{mode}"] = summary[f"correct_{mode}"] / len(rows)
        summary[f"per_surface_{mode}"] = {
            on: float(np.mean([r[mode] == r["object"] for r in rows if r["on"] == on])) for on in surfaces}
    acc = summary["accuracy_default"]
    detected = len(rows) - summary["undetected"]
    print(f"placement  accuracy {acc:6.1%} over {len(rows)} placements  chance {chance:5.1%}  (x{acc / chance:.1f} "
          f"chance)  undetected {summary['undetected']} (of the detected: "
          f"{summary['correct_default'] / max(detected, 1):.1%})  per surface "
          + ", ".join(f"{k} {v:.0%}" for k, v in summary["per_surface_default"].items()))
    for mode, (levels, lifter) in list(VARIANTS.items())[1:]:
        print(f"  {mode:19s} (levels={levels}, lifter={lifter}) accuracy {summary[f'accuracy_{mode}']:6.1%}  "
              f"(ratio default/this {acc / max(summary[f'accuracy_{mode}'], 1e-9):.2f})")
    summary["rows"] = rows
    return summary


if __name__ == "__main__":
    sys.exit(main())
