"""``caver imitate`` (play a tune by ear; tell which object was put down) and ``caver demo-audio`` (render
the demonstrations in simulation)."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import typer

from caver_cli.commands.common import JSON_OPTION, state
from caver_cli.output_paths import AUDIO_SUFFIXES, check_output_file

PLACEMENT = "placement"

demo_app = typer.Typer(help=("Render audio-only human demonstrations in simulation (a song, a placement).\n\n"
                             'Example: caver demo-audio song --instrument xylophone --notes "E D C D E E E" '
                             "-o song.wav"),
                       no_args_is_help=True)


def imitate(ctx: typer.Context,
            target: str = typer.Argument(..., metavar="SONG.wav | placement",
                                         help="A song's recording, or the word 'placement' followed by the "
                                              "demonstration's recording (a file named 'placement': ./placement)."),
            wav: Path = typer.Argument(None, metavar="[DEMO.wav]", help="With 'placement': the recording."),
            scene: str = typer.Option(None, "--scene", help="Environment (default: instruments for a song, "
                                                            "pickplace for a placement) or a scene .yaml file."),
            instrument: str = typer.Option(None, "--instrument", help="Song: the instrument's scene or object "
                                                                      "(xylophone, drums)."),
            on: str = typer.Option(None, "--on", help="Placement: the surface the object was put on (plate)."),
            store: Path = typer.Option(None, "--store", help="The exploration store (default: run or resume "
                                                             "`runs/<environment>-curious-s<seed>/store.h5` first)."),
            truth: str = typer.Option(None, "--truth", help="Song: truth CSV (time_s,label) to score against. "
                                                            "Placement: the object's name, or a truth CSV."),
            play: bool = typer.Option(False, "--play", help="Song: the robot plays what it heard; writes "
                                                            "<recording>.performance.wav and hears it back."),
            out: Path = typer.Option(None, "-o", "--out", help="CSV of the result (default "
                                                               "`<recording>.imitate.csv`)."),
            performance: Path = typer.Option(None, "--performance", help="With --play: where to write the "
                                                                          "performance (default: beside --out)."),
            candidates: int = typer.Option(None, "--candidates", min=1, help="Candidate points sampled per object "
                                                                             "(default 120 for a song, 40 for a "
                                                                             "placement)."),
            levels: str = typer.Option(None, "--levels", help="Placement: levels the two predicted sounds "
                                                              "are superimposed at: search (several, the best "
                                                              "kept; the default) | recorded | equal."),
            lifter: int = typer.Option(None, "--lifter", help="Placement: MCD over cepstral coefficients from "
                                                              "this one on (default 3: leaves out level, tilt and "
                                                              "curvature, which the contact shapes; 1 is the "
                                                              "paper's plain MCD)."),
            seed: int = typer.Option(0, "--seed", help="Seed of the exploration run and of the candidates."),
            budget: int = typer.Option(None, "--budget", min=1, help="Without --store: samples per scene."),
            as_json: bool = JSON_OPTION) -> None:
    """Imitate an audio-only demonstration with the memory inverted (audio -> vision).

    A song: every strike is matched to the candidate point of the instrument whose predicted sound is nearest
    (MCD); the answer is that point's key or drum. A placement: the sound of every movable object put on the
    surface is synthesised from predicted sounds and the nearest synthesis names the object.

    Example: caver imitate song.wav --scene instruments --instrument xylophone --truth song.csv

    Example: caver imitate placement demo.wav --scene pickplace --on plate --truth wooden-cup
    """
    from caver_cli.errors import ConfigError

    config = state(ctx).config()
    if target == PLACEMENT:
        if wav is None:
            raise ConfigError("'caver imitate placement' needs the demonstration's recording",
                              "Example: caver imitate placement demo.wav --scene pickplace --on plate")
        if on is None:
            raise ConfigError("a placement needs --on SURFACE (the object it was put on)", "Example: --on plate")
        _refuse_other_modes_options("a placement", {"--instrument": instrument, "--play": play or None,
                                                    "--performance": performance})
        levels = "search" if levels is None else levels
        _placement(config, wav, scene or "pickplace", on, store, truth, out, candidates or 40, levels, lifter, seed,
                   budget, as_json)
        return
    if wav is not None:
        raise ConfigError(f"unexpected second argument '{wav}'",
                          "A song takes one recording; a placement is 'caver imitate placement DEMO.wav'")
    _refuse_other_modes_options("a song", {"--on": on, "--levels": levels, "--lifter": lifter})
    if performance is not None and not play:
        raise ConfigError("--performance names where --play writes the performance", "Add --play, or leave it out")
    if instrument is None:
        raise ConfigError("a song needs --instrument (xylophone, drums)",
                          "Example: caver imitate song.wav --scene instruments --instrument xylophone")
    _song(config, Path(target), scene or "instruments", instrument, store, truth, play, out, performance,
          candidates or 120, seed, budget, as_json)


def _refuse_other_modes_options(mode: str, given: dict[str, Any]) -> None:
    """Refuse options only the other mode reads, rather than run without what the user asked for."""
    from caver_cli.errors import ConfigError

    used = [name for name, value in given.items() if value is not None]
    if used:
        other = "a song" if mode == "a placement" else "a placement"
        raise ConfigError(f"{', '.join(used)} {'is' if len(used) == 1 else 'are'} for {other}, not {mode}",
                          f"Leave {'it' if len(used) == 1 else 'them'} out")


def _song(config: Any, wav: Path, scene: str, name: str, store: Path | None, truth: str | None, play: bool,
          out: Path | None, performance: Path | None, candidates: int, seed: int, budget: int | None,
          as_json: bool) -> None:
    import soundfile as sf

    from caver_cli.audio.io import read_audio
    from caver_cli.console import emit, info
    from caver_cli.scenes import load_environment
    from caver_cli.tasks.imitate import SongImitator, score
    from caver_cli.tasks.songs import find_instrument, read_truth, write_truth

    env = load_environment(scene)
    instrument = find_instrument(env, name)
    read_audio(wav)  # a bad recording fails before any exploration
    song = read_truth(truth, instrument.labels) if truth else None
    inputs = (wav, store, Path(truth) if truth else None)
    csv_out = check_output_file(out or _default_out(wav), "result CSV", suffixes=(".csv",), inputs=inputs)
    if play:
        performance = check_output_file(performance or csv_out.parent / f"{wav.stem}.performance.wav", "performance",
                                        suffixes=AUDIO_SUFFIXES, inputs=inputs)
    store = _store(config, scene, store, seed, budget)
    imitator = SongImitator(config, store, instrument, per_object=candidates, seed=seed)
    result, _ = imitator.imitate(wav)
    if result.mixed_down:
        info(f"{wav}: several channels, mixed down to mono")
    times = [s["time_s"] for s in result.strikes]
    labels = [s["label"] for s in result.strikes]
    if song is not None:
        result.score = score(times, labels, song, len(instrument.labels))
        _annotate_truth(result.strikes, times, song)
    if play:
        from caver_cli.tasks.perform import perform

        played = perform(imitator.config, env, instrument, result.strikes, imitator.field, imitator.sample_normals,
                         seed=seed)
        performance.parent.mkdir(parents=True, exist_ok=True)
        sf.write(str(performance), played.audio, played.sample_rate, subtype="PCM_16")
        heard, _ = imitator.imitate(performance)
        back = score([s["time_s"] for s in heard.strikes], [s["label"] for s in heard.strikes],
                     _as_song(result.strikes), len(instrument.labels))
        result.performance = {"wav": str(performance), "played": played.played,
                              "played_count": sum(p["played"] for p in played.played),
                              "heard_back": [s["label"] for s in heard.strikes],
                              "matches_inferred": back["correct"], "inferred": len(result.strikes),
                              "heard_back_score": back}
    path = write_truth(csv_out, [_csv_row(s) for s in result.strikes])
    report = {**result.__dict__, "csv": str(path)}

    def render(console: Any) -> None:
        from rich.table import Table

        table = Table(title=f"{wav}: {len(result.strikes)} strikes on the {instrument.name} ({result.candidates} "
                            f"candidate points, store {store})")
        columns = ["time (s)", "predicted", "point (m)", "MCD (dB)", "SNR (dB)"] + (["truth"] if song else [])
        for col in columns:
            table.add_column(col, justify="left" if col in ("predicted", "truth") else "right")
        for s in result.strikes:
            cells = [f"{s['time_s']:.3f}", s["label"], " ".join(f"{v:.3f}" for v in s["point"]),
                     f"{s['mcd_db']:.2f}", f"{s['snr_db']:.0f}"]
            if song:
                mark = "" if s.get("truth") is None else ("[green]✓[/green]" if s["truth"] == s["label"] else "✗")
                cells.append(f"{s.get('truth') or '-'} {mark}")
            table.add_row(*cells)
        console.print(table)
        if result.score:
            sc = result.score
            console.print(f"accuracy {sc['accuracy']:.1%} ({sc['correct']}/{sc['truth_strikes']} strikes; chance "
                          f"{sc['chance']:.1%}); detected {sc['detected']}, missed {sc['missed']}, extra {sc['extra']}")
        if result.performance:
            perf = result.performance
            console.print(f"played {perf['played_count']}/{len(perf['played'])} strikes into {perf['wav']}; heard "
                          f"back: {perf['matches_inferred']}/{perf['inferred']} match the inferred notes")
        console.print(f"csv: {path}")

    emit(report, as_json=as_json, render=render)


def _placement(config: Any, wav: Path, scene: str, on: str, store: Path | None, truth: str | None,
               out: Path | None, candidates: int, levels: str, lifter: int | None, seed: int, budget: int | None,
               as_json: bool) -> None:
    from caver_cli.audio.io import read_audio
    from caver_cli.console import emit, info
    from caver_cli.scenes import load_environment
    from caver_cli.tasks.imitate import (
        PLACEMENT_LIFTER,
        PlacementImitator,
        check_placement_options,
        placement_candidates,
    )
    from caver_cli.tasks.songs import write_truth

    lifter = PLACEMENT_LIFTER if lifter is None else lifter
    check_placement_options(levels, lifter, config.audio.mcep_order)
    env = load_environment(scene)
    _, movable = placement_candidates(env, on)
    expected = _placement_truth(truth, movable) if truth else None
    read_audio(wav)
    inputs = (wav, store, Path(truth) if truth and truth.endswith(".csv") else None)
    csv_out = check_output_file(out or _default_out(wav), "result CSV", suffixes=(".csv",), inputs=inputs)
    store = _store(config, scene, store, seed, budget)
    result = PlacementImitator(config, store, env, on, per_object=candidates, seed=seed, levels=levels,
                               lifter=lifter).imitate(wav)
    if result.mixed_down:
        info(f"{wav}: several channels, mixed down to mono")
    if expected is not None:
        result.truth, result.correct = expected, result.predicted == expected
    rows = [{"time_s": result.strike_time_s, "label": r["object"], "rank": k + 1, **r}
            for k, r in enumerate(result.ranking)]
    path = write_truth(csv_out, rows)
    report = {**result.__dict__, "csv": str(path)}

    def render(console: Any) -> None:
        from rich.table import Table

        table = Table(title=f"{wav}: what was put on the {on} (strike at {result.strike_time_s:.3f} s)")
        mcd_column = f"MCD c{result.lifter}+ (dB)"  # liftered: coefficients from c<lifter> on
        for col in ("rank", "object", mcd_column, "level (dB)", "syntheses"):
            table.add_column(col, justify="left" if col == "object" else "right")
        for k, r in enumerate(result.ranking):
            name = f"[bold]{r['object']}[/bold]" if k == 0 else r["object"]
            table.add_row(str(k + 1), name, f"{r['mcd_db']:.2f}", f"{r['level_db']:+.1f}", str(r["syntheses"]))
        console.print(table)
        verdict = ""
        if result.truth is not None:
            verdict = f" ({'correct' if result.correct else 'wrong'}: it was {result.truth})"
        console.print(f"predicted: {result.predicted}{verdict}; chance {result.chance:.1%}")
        console.print(f"csv: {path}")

    emit(report, as_json=as_json, render=render)


# ---------------------------------------------------------------------- demo-audio
@demo_app.command("song")
def demo_song(ctx: typer.Context,
              instrument: str = typer.Option(..., "--instrument", help="xylophone, drums (a scene or object)."),
              notes: str = typer.Option(None, "--notes", help='Notes, one per beat: "E D C D E E E" (no octave: 5; '
                                                              "'-' rests) or drum names."),
              midi: Path = typer.Option(None, "--midi", help="A MIDI file (one note at a time)."),
              song_csv: Path = typer.Option(None, "--song", help="A song as a truth CSV (time_s,label)."),
              out: Path = typer.Option(..., "-o", "--out", help="The wav to write; the truth CSV goes beside it."),
              scene: str = typer.Option("instruments", "--scene", help="Environment or scene .yaml file."),
              tempo: float = typer.Option(150.0, "--tempo", min=1.0, help="With --notes: beats per minute."),
              excitation: str = typer.Option(None, "--excitation", help="mallet | drumstick | hand | tool "
                                                                        "(default: mallet on bars, drumstick on "
                                                                        "drums)."),
              microphone: str = typer.Option(None, "--microphone", help="x,y,z of the recorder (m, world)."),
              snr_db: float = typer.Option(None, "--snr-db", help="Room noise: dB below a typical strike."),
              seed: int = typer.Option(0, "--seed", help="Seed of the strike points, strikes, room and noise."),
              as_json: bool = JSON_OPTION) -> None:
    """A person plays a song on an instrument, heard by a recorder elsewhere in the simulated room.

    Example: caver demo-audio song --instrument xylophone --notes "E D C D E E E" -o song.wav
    """
    from caver_cli.errors import ConfigError
    from caver_cli.scenes import load_environment
    from caver_cli.tasks.demo_audio import LEAD_IN_S, render_song
    from caver_cli.tasks.songs import find_instrument, parse_notes, read_midi, read_truth

    if sum(x is not None for x in (notes, midi, song_csv)) != 1:
        raise ConfigError("give exactly one of --notes, --midi, --song", 'Example: --notes "E D C D E E E"')
    config = state(ctx).config()
    _check_demo_out(out, song_csv or midi)
    env = load_environment(scene)
    inst = find_instrument(env, instrument)
    if notes is not None:
        song = parse_notes(notes, inst.labels, tempo_bpm=tempo, start_s=LEAD_IN_S, name=out.stem)
    elif midi is not None:
        song = read_midi(midi, inst.labels, start_s=LEAD_IN_S)
    else:
        song = read_truth(song_csv, inst.labels)
    demo = render_song(config, env, inst, song, _settings(microphone, snr_db, seed, excitation))
    _write_demo(out, demo, as_json, f"{len(song)} strikes on the {inst.name}")


@demo_app.command("placement")
def demo_placement(ctx: typer.Context,
                   obj: str = typer.Option(..., "--object", help="The movable object put down (wooden-cup)."),
                   on: str = typer.Option(..., "--on", help="The surface it is put on (plate)."),
                   out: Path = typer.Option(..., "-o", "--out", help="The wav to write; the truth CSV goes beside."),
                   scene: str = typer.Option("pickplace", "--scene", help="Environment or scene .yaml file."),
                   microphone: str = typer.Option(None, "--microphone", help="x,y,z of the recorder (m, world)."),
                   snr_db: float = typer.Option(None, "--snr-db", help="Room noise: dB below a typical strike."),
                   seed: int = typer.Option(0, "--seed", help="Seed of the contact, the room and the noise."),
                   as_json: bool = JSON_OPTION) -> None:
    """A person puts an object down on a surface: the sound of both bodies ringing from the contact.

    Example: caver demo-audio placement --object wooden-cup --on plate -o demo.wav
    """
    from caver_cli.scenes import load_environment
    from caver_cli.tasks.demo_audio import render_placement

    _check_demo_out(out, None)
    config = state(ctx).config()
    env = load_environment(scene)
    demo = render_placement(config, env, obj, on, _settings(microphone, snr_db, seed, None))
    _write_demo(out, demo, as_json, f"'{obj}' put on the '{on}'")


def _settings(microphone: str | None, snr_db: float | None, seed: int, excitation: str | None) -> Any:
    import math

    from caver_cli.errors import ConfigError
    from caver_cli.tasks.demo_audio import DEMO_MICROPHONE, DEMO_SNR_DB, DemoSettings

    position = DEMO_MICROPHONE
    if microphone is not None:
        try:
            position = tuple(float(v) for v in microphone.split(","))
        except ValueError:
            position = ()
        if len(position) != 3 or not all(math.isfinite(v) for v in position):
            raise ConfigError(f"--microphone '{microphone}' is not x,y,z", "Example: --microphone 0.3,-0.6,1.1")
    if snr_db is not None and not math.isfinite(snr_db):
        raise ConfigError(f"--snr-db {snr_db} is not a number of decibels", "Example: --snr-db 25")
    return DemoSettings(microphone_position=position, snr_db=DEMO_SNR_DB if snr_db is None else snr_db, seed=seed,
                        excitation=excitation)


def _check_demo_out(out: Path, source: Path | None) -> None:
    """The demonstration's wav and the truth CSV beside it may be written, and neither is the song read."""
    check_output_file(out, "demonstration", suffixes=AUDIO_SUFFIXES, inputs=(source,))
    check_output_file(out.with_suffix(".csv"), "truth CSV", inputs=(source,))


def _write_demo(out: Path, demo: Any, as_json: bool, what: str) -> None:
    import soundfile as sf

    from caver_cli.console import emit
    from caver_cli.tasks.songs import write_truth

    out.parent.mkdir(parents=True, exist_ok=True)
    sf.write(str(out), demo.audio, demo.sample_rate, subtype="PCM_16")
    truth = write_truth(out.with_suffix(".csv"), demo.truth)
    report = {"wav": str(out), "truth": str(truth), "events": len(demo.truth),
              "duration_s": len(demo.audio) / demo.sample_rate, "rows": demo.truth}
    emit(report, as_json=as_json,
         render=lambda console: console.print(f"wrote {out} ({what}, {report['duration_s']:.1f} s) and {truth}"))


# ---------------------------------------------------------------------- helpers
def _store(config: Any, scene: str, store: Path | None, seed: int, budget: int | None) -> Path:
    """The given store (which must exist), or the default exploration's, run or resumed first."""
    from caver_cli.store import check_store_file

    if store is not None:
        check_store_file(store)
        return store
    from caver_cli.console import info, progress
    from caver_cli.explore.loop import ExploreOptions, default_store_path, run_exploration
    from caver_cli.scenes import load_environment

    env = load_environment(scene)
    path = default_store_path(env.name, "curious", seed)
    info(f"no --store: exploring {env.name} into {path} (an existing run there is resumed)")
    per_scene = budget or env.budget_per_scene or config.exploration.budget_per_scene
    options = ExploreOptions(scene=scene, strategy="curious", seed=seed, store=path, budget=budget)
    with progress(f"explore {env.name}", per_scene * len(env.scenes)) as advance:
        run_exploration(config, options, progress=lambda sample, _: advance(int(sample.ok)), handle_sigint=True)
    return path


def _default_out(wav: Path) -> Path:
    return wav.with_name(f"{wav.stem}.imitate.csv")


def _csv_row(strike: dict[str, Any]) -> dict[str, Any]:
    x, y, z = strike["point"]
    row = {k: v for k, v in strike.items() if k != "point"}
    return {**row, "x": x, "y": y, "z": z}


def _annotate_truth(strikes: list[dict[str, Any]], times: list[float], song: Any) -> None:
    import numpy as np

    from caver_cli.tasks.imitate import pair_by_time

    pairs = pair_by_time(np.asarray(times, float), np.asarray(song.times_s, float))
    by_detected = {d: t for t, d in pairs.items()}
    for n, strike in enumerate(strikes):
        strike["truth"] = song.labels[by_detected[n]] if n in by_detected else None


def _as_song(strikes: list[dict[str, Any]]) -> Any:
    from caver_cli.tasks.songs import Song

    return Song(times_s=tuple(s["time_s"] for s in strikes), labels=tuple(s["label"] for s in strikes))


def _placement_truth(truth: str, movable: list[str]) -> str:
    from caver_cli.errors import DatasetError

    if truth.endswith(".csv"):
        from caver_cli.datasets.csv_table import read_csv_rows

        path = Path(truth)
        rows = read_csv_rows(path, "truth file", columns=("object",), missing_hint="Check the path",
                             example="object (the CSV caver demo-audio placement writes)")
        if not rows:
            raise DatasetError(f"{path} names no object", "Use the CSV caver demo-audio placement writes")
        truth = rows[0][1]["object"]
    if truth not in movable:
        raise DatasetError(f"--truth '{truth}' is none of the objects that could be put down",
                           f"Movable objects: {', '.join(movable)}")
    return truth
