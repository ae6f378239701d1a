"""caver demo-audio and caver imitate as a user runs them: a song heard, scored and played back; a
placement told apart; bad recordings and stores refused with one line."""

from __future__ import annotations

import contextlib
import csv
import json

import numpy as np
import pytest
import soundfile as sf

from caver_cli.config import load_config
from caver_cli.explore.loop import ExploreOptions, run_exploration
from tests.conftest import run_caver

FAST = ["motion.time_limit_s=0.5"]


@pytest.fixture(scope="module")
def stores(tmp_path_factory):
    """Small curious explorations of the instruments (both scenes) and of the pick-and-place table."""
    folder = tmp_path_factory.mktemp("imitate")
    config = load_config(overrides=FAST)
    out = {}
    for scene, budget in (("instruments", 24), ("pickplace", 18)):
        out[scene] = folder / f"{scene}.h5"
        run_exploration(config, ExploreOptions(scene=scene, strategy="curious", seed=0, store=out[scene],
                                               budget=budget))
    return out


def _json(proc):
    assert proc.returncode == 0, proc.stderr
    return json.loads(proc.stdout)


def _error(proc):
    assert proc.returncode == 2, (proc.returncode, proc.stderr)
    lines = [line for line in proc.stderr.splitlines() if line.startswith("error:")]
    assert len(lines) == 1 and "Traceback" not in proc.stderr, proc.stderr
    return lines[0]


def test_a_song_is_heard_scored_and_played_back_note_for_note(stores, tmp_path):
    demo = _json(run_caver("demo-audio", "song", "--instrument", "xylophone", "--notes", "C E G C6 A",
                           "-o", str(tmp_path / "song.wav"), "--seed", "100", "--json"))
    assert demo["events"] == 5 and [r["label"] for r in demo["rows"]] == ["C5", "E5", "G5", "C6", "A5"]
    y, sr = sf.read(tmp_path / "song.wav")
    sf.write(tmp_path / "stereo.wav", np.stack([y, 0.5 * y], axis=1), sr)  # a stereo recorder: mixed down

    report = _json(run_caver("imitate", str(tmp_path / "stereo.wav"), "--scene", "instruments", "--instrument",
                             "xylophone", "--store", str(stores["instruments"]), "--truth", str(tmp_path / "song.csv"),
                             "--play", "--json"))
    assert report["mixed_down"] is True
    strikes = report["strikes"]
    assert len(strikes) == 5 and all(s["label"] in report["labels"] for s in strikes)
    assert all(s["object"] == "xylophone" and s["part"] == f"bar-{s['label']}" for s in strikes)
    score = report["score"]
    assert (score["truth_strikes"], score["detected"], score["missed"], score["extra"]) == (5, 5, 0, 0)
    assert score["chance"] == pytest.approx(1 / 8)
    assert score["correct"] == sum(s["truth"] == s["label"] for s in strikes)
    # the must-show: what the robot played is heard back as exactly what it inferred
    performance = report["performance"]
    assert performance["played_count"] == 5 and (tmp_path / "stereo.performance.wav").is_file()
    assert performance["heard_back"] == [s["label"] for s in strikes]
    assert [p["struck"] for p in performance["played"]] == [s["label"] for s in strikes]  # the oracle agrees
    with open(report["csv"], newline="") as fh:
        rows = list(csv.DictReader(fh))
    assert [r["label"] for r in rows] == [s["label"] for s in strikes] and {"x", "y", "z", "mcd_db"} <= set(rows[0])


def test_a_placement_ranks_every_movable_object(stores, tmp_path):
    _json(run_caver("demo-audio", "placement", "--object", "metal-cup", "--on", "tray", "-o",
                    str(tmp_path / "demo.wav"), "--seed", "100", "--json"))
    proc = run_caver("imitate", "placement", str(tmp_path / "demo.wav"), "--scene", "pickplace", "--on", "tray",
                     "--store", str(stores["pickplace"]), "--truth", str(tmp_path / "demo.csv"))
    assert proc.returncode == 0, proc.stderr
    assert "predicted:" in proc.stdout and "it was metal-cup" in proc.stdout and "chance 16.7%" in proc.stdout
    with open(tmp_path / "demo.imitate.csv", newline="") as fh:
        ranking = list(csv.DictReader(fh))
    assert sorted(r["object"] for r in ranking) == sorted(
        ["wooden-cup", "ceramic-cup", "plastic-cup", "glass-cup", "metal-cup", "rubber-ball"])
    mcd = [float(r["mcd_db"]) for r in ranking]
    assert mcd == sorted(mcd) and [int(r["rank"]) for r in ranking] == list(range(1, 7))


def test_bad_recordings_and_stores_are_refused_with_one_line(stores, tmp_path):
    sr = 44_100
    rng = np.random.default_rng(0)
    sf.write(tmp_path / "noise.wav", 0.01 * rng.standard_normal(sr), sr)
    sf.write(tmp_path / "phone.wav", 0.1 * np.sin(np.arange(8000) / 5.0), 8000)
    song = ["--scene", "instruments", "--instrument", "xylophone", "--store", str(stores["instruments"])]
    assert "no strike rises 6 dB above the recording's background" in _error(
        run_caver("imitate", str(tmp_path / "noise.wav"), *song))
    assert "sample rate 8000 Hz is below the minimum 16000 Hz" in _error(
        run_caver("imitate", str(tmp_path / "phone.wav"), *song))
    assert "no store at" in _error(run_caver("imitate", str(tmp_path / "noise.wav"), "--instrument", "xylophone",
                                             "--store", str(tmp_path / "missing.h5")))
    assert "needs --on SURFACE" in _error(run_caver("imitate", "placement", str(tmp_path / "noise.wav")))
    assert "none of the objects that could be put down" in _error(
        run_caver("imitate", "placement", str(tmp_path / "noise.wav"), "--on", "plate", "--truth", "teapot"))
    assert "--levels, --lifter are for a placement, not a song" in _error(
        run_caver("imitate", str(tmp_path / "noise.wav"), *song, "--levels", "equal", "--lifter", "1"))
    assert "--on is for a placement, not a song" in _error(
        run_caver("imitate", str(tmp_path / "noise.wav"), *song, "--on", "plate"))
    assert "--instrument, --play are for a song, not a placement" in _error(
        run_caver("imitate", "placement", str(tmp_path / "noise.wav"), "--on", "plate", "--instrument",
                  "xylophone", "--play"))
    assert "lifter 14 is outside the MCEP's coefficients c0..c13" in _error(
        run_caver("imitate", "placement", str(tmp_path / "noise.wav"), "--on", "plate", "--lifter", "14",
                  "--store", str(stores["pickplace"])))


@pytest.mark.slow
def test_by_ear_accuracy_on_demo_songs_is_well_above_chance(stores, tmp_path):
    """A modest study (a 24-sample memory per instrument, one song each; the full one is
    benchmarks/bench_imitate.py): a person's mallet and drumstick, heard by another recorder."""
    from caver_cli.scenes import load_environment
    from caver_cli.tasks.demo_audio import DEMO_MICROPHONE, DEMO_SNR_DB, DemoSettings, render_song
    from caver_cli.tasks.imitate import SongImitator, score
    from caver_cli.tasks.songs import find_instrument, read_truth
    from tests.conftest import REPO

    config = load_config()
    env = load_environment("instruments")
    accuracy = {}
    for name, song_file in (("xylophone", "xylophone-mary-had-a-little-lamb.csv"), ("drums", "drums-rock-beat.csv")):
        instrument = find_instrument(env, name)
        song = read_truth(REPO / "datasets" / "songs" / song_file, instrument.labels)
        demo = render_song(config, env, instrument, song,
                           DemoSettings(microphone_position=DEMO_MICROPHONE, snr_db=DEMO_SNR_DB, seed=100))
        sf.write(tmp_path / f"{name}.wav", demo.audio, demo.sample_rate)
        result, _ = SongImitator(config, stores["instruments"], instrument, per_object=120, seed=0).imitate(
            tmp_path / f"{name}.wav")
        sc = score([s["time_s"] for s in result.strikes], [s["label"] for s in result.strikes], song,
                   len(instrument.labels))
        assert sc["missed"] <= 1 and sc["extra"] == 0, sc
        accuracy[name] = sc["accuracy"] / sc["chance"]
    assert accuracy["xylophone"] >= 2.0 and accuracy["drums"] >= 3.0, accuracy


@pytest.mark.slow
def test_liftered_placement_matching_tells_objects_apart_better_than_chance(stores, tmp_path):
    """A modest placement study (an 18-sample memory, every movable object on every surface once; the
    full one is benchmarks/bench_imitate.py): the liftered MCD, the default, against the plain one."""
    from caver_cli.errors import NoImpactError
    from caver_cli.scenes import load_environment
    from caver_cli.tasks.demo_audio import DEMO_MICROPHONE, DEMO_SNR_DB, DemoSettings, render_placement
    from caver_cli.tasks.imitate import PlacementImitator, placement_candidates

    config = load_config()
    env = load_environment("pickplace")
    settings = DemoSettings(microphone_position=DEMO_MICROPHONE, snr_db=DEMO_SNR_DB, seed=100)
    correct = {1: 0, 3: 0}
    total = 0
    for on in ("plate", "tray", "board"):
        imitators = {lifter: PlacementImitator(config, stores["pickplace"], env, on, per_object=40, seed=0,
                                               lifter=lifter) for lifter in correct}
        for obj in placement_candidates(env, on)[1]:
            demo = render_placement(config, env, obj, on, settings)
            sf.write(tmp_path / "demo.wav", demo.audio, demo.sample_rate)
            total += 1
            for lifter, imitator in imitators.items():
                with contextlib.suppress(NoImpactError):  # too quiet to hear: wrong
                    correct[lifter] += imitator.imitate(tmp_path / "demo.wav").predicted == obj
    print(f"placements right of {total}: {correct}")
    assert correct[3] > 1.5 * total / 6 and correct[3] > correct[1], correct
