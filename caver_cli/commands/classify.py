"""``caver classify curve|train|predict|label-sheet``: material classification from vision, audio and both."""

from __future__ import annotations

from pathlib import Path

import typer

from caver_cli.commands.common import JSON_OPTION, state

app = typer.Typer(help=("Classify materials from vision, audio and both (paper section 4.2).\n\n"
                        "Example: caver classify curve runs/kitchen-curious-s0/store.h5 "
                        "--testset runs/kitchen-testset.h5"), no_args_is_help=True)

LABELS_HELP = "CSV with columns row,material: labels for a store's samples (real data); repeat once per store."


def _steps(text: str | None) -> list[int] | None:
    from caver_cli.errors import ConfigError

    if not text:
        return None
    try:
        steps = [int(v) for v in text.split(",") if v.strip()]
    except ValueError:
        raise ConfigError(f"--steps '{text}' is not a comma-separated list of sample counts",
                          "Example: --steps 10,20,50,100") from None
    if not steps or min(steps) < 1:
        raise ConfigError(f"--steps '{text}' needs sample counts of at least 1", "Example: --steps 10,20,50,100")
    return steps


def _labels_for(stores: list[Path], labels: list[Path]) -> dict[Path, Path]:
    from caver_cli.errors import ConfigError

    if labels and len(labels) != len(stores):
        raise ConfigError(f"{len(labels)} --labels files for {len(stores)} stores",
                          "Give one labels CSV per store, in the order of the stores")
    return dict(zip(stores, labels))


@app.command("curve")
def curve(ctx: typer.Context,
          stores: list[Path] = typer.Argument(None, help="Exploration stores (labelled strikes)."),
          testset: list[str] = typer.Option([], "--testset", help="Test-set file, or a test-set name inside the "
                                                                  "stores; one per environment (default "
                                                                  "`runs/<environment>-testset.h5`)."),
          scene: str = typer.Option(None, "--scene", help="Run (or resume) curious explorations of these "
                                                          "environments (comma-separated) first, and make their "
                                                          "test sets if missing."),
          explore_seed: int = typer.Option(0, "--explore-seed", help="With --scene: the explorations' seed."),
          runs: int = typer.Option(20, "--runs", min=1, help="Random orders of the samples per store."),
          steps: str = typer.Option(None, "--steps", help="Sample counts k, comma-separated (default 10, 20, ... "
                                                          "and all)."),
          seed: int = typer.Option(0, "--seed", help="Seed of the orders and the models' initialisation."),
          labels: list[Path] = typer.Option([], "--labels", help=LABELS_HELP),
          out: Path = typer.Option(Path("runs/classify"), "--out", help="Folder for classify.png, confusion.png "
                                                                       "and classify.json."),
          as_json: bool = JSON_OPTION) -> None:
    """Learning curves of the audiovisual, audio and vision material classifiers (paper Figure 5).

    For each k, every model is trained on the first k samples of --runs random orders of each store's
    labelled strikes and scored by its class-balanced accuracy on the test set, beside a random guess.

    Example: caver classify curve runs/kitchen-curious-s0/store.h5 --testset runs/kitchen-testset.h5
    """
    import time

    from caver_cli.console import emit, json_document, progress
    from caver_cli.errors import ConfigError
    from caver_cli.output_paths import check_output_folder
    from caver_cli.tasks.classify import curve_to_dict, learning_curve, load_pairs, match_testsets, steps_for, summarise
    from caver_cli.tasks.classify_plots import plot_confusion, plot_curves

    check_output_folder(out, "curve plots and report", files=("classify.png", "confusion.png", "classify.json"))
    config = state(ctx).config()
    stores = list(stores or [])
    if scene:
        stores += _explorations(config, [s for s in scene.split(",") if s], explore_seed)
    if not stores:
        raise ConfigError("give stores to learn from, or --scene to run the explorations",
                          "Example: caver classify curve runs/kitchen-curious-s0/store.h5")
    wanted = _steps(steps)
    started = time.perf_counter()
    pairs = load_pairs(stores, match_testsets(stores, list(testset)), _labels_for(stores, list(labels)),
                       default_sr=config.audio.sample_rate)
    with progress("classify curve", sum(max(1, len(steps_for(len(t), wanted))) for t, _ in pairs)) as advance:
        curves = [learning_curve(train_set, test_set, runs=runs, steps=wanted, seed=seed, progress=advance)
                  for train_set, test_set in pairs]
    summary = summarise(curves)
    report = {"summary": summary, "final": _finals(summary), "curves": [curve_to_dict(c) for c in curves],
              "png": str(plot_curves(summary, out / "classify.png")),
              "confusion_png": str(plot_confusion(curves, out / "confusion.png")),
              "seconds": time.perf_counter() - started}
    out.mkdir(parents=True, exist_ok=True)
    (out / "classify.json").write_text(json_document(report, indent=1))
    report["json"] = str(out / "classify.json")

    def render(console) -> None:
        from rich.table import Table

        table = Table(title="class-balanced accuracy on the test set: mean ± std over runs")
        for col in ("environment", "k", "runs", "audiovisual", "audio", "vision", "random"):
            table.add_column(col, justify="left" if col == "environment" else "right")
        for row in summary:
            table.add_row(row["environment"], str(row["k"]), str(row["runs"]),
                          *(f"{row[m]['mean']:.3f} ± {row[m]['std']:.3f}" for m in ("audiovisual", "audio", "vision",
                                                                                   "random")))
        console.print(table)
        for env, final in report["final"].items():
            console.print(f"{env} (k={final['k']}): audiovisual {final['audiovisual']:.3f}, "
                          f"audio {final['audio']:.3f}, vision {final['vision']:.3f}; "
                          f"audiovisual >= both: {final['audiovisual_best']}")
        skipped = sorted({k for c in curves for k in c.skipped_steps})
        if skipped:
            console.print(f"[yellow]steps beyond a store's labelled strikes were left out: {skipped}[/yellow]")
        console.print(f"plot: {report['png']}   confusion: {report['confusion_png']}   report: {report['json']}   "
                      f"({report['seconds']:.1f} s)")

    emit(report, as_json=as_json, render=render)


def _finals(summary: list[dict]) -> dict[str, dict]:
    """Per environment, the mean accuracies at its largest k and whether audiovisual is at least both."""
    out = {}
    for row in summary:
        out[row["environment"]] = row  # rows are sorted by k within an environment: the last one stays
    return {env: {"k": row["k"], **{m: row[m]["mean"] for m in ("audiovisual", "audio", "vision", "random")},
                  "audiovisual_best": bool(row["audiovisual"]["mean"] >= max(row["audio"]["mean"],
                                                                              row["vision"]["mean"]))}
            for env, row in out.items()}


def _explorations(config, envs: list[str], seed: int) -> list[Path]:
    """Run or resume the curious exploration of every environment, making missing test sets."""
    from caver_cli.console import progress
    from caver_cli.explore.loop import ExploreOptions, default_store_path
    from caver_cli.scenes import environment_names_of
    from caver_cli.tasks.runs import run_many
    from caver_cli.tasks.testset import default_testset_path, ensure_testset

    named = environment_names_of(envs)
    for env, name in named.items():
        ensure_testset(config, env, name, default_testset_path(name))
    plan = [ExploreOptions(scene=env, strategy="curious", seed=seed, store=default_store_path(name, "curious", seed))
            for env, name in named.items()]
    with progress("explorations", len(plan)) as advance:
        return run_many(config, plan, on_done=lambda _: advance())


@app.command("train")
def train(ctx: typer.Context,
          store: Path = typer.Argument(..., help="Exploration store (labelled strikes)."),
          out: Path = typer.Option(..., "-o", "--out", help="Model file to write (.pt)."),
          labels: Path = typer.Option(None, "--labels", help="CSV with columns row,material (real data)."),
          seed: int = typer.Option(0, "--seed", help="Seed of the models' initialisation."),
          as_json: bool = JSON_OPTION) -> None:
    """Train the audiovisual, audio and vision classifiers on every labelled strike of a store.

    Example: caver classify train runs/kitchen-curious-s0/store.h5 -o runs/kitchen-materials.pt
    """
    import time

    from caver_cli.console import emit
    from caver_cli.output_paths import check_output_file
    from caver_cli.tasks.classify import load_store
    from caver_cli.tasks.classify_saved import save_classifier, train_classifier

    check_output_file(out, "model file", suffixes=(".pt",), inputs=(store, labels))
    config = state(ctx).config()
    started = time.perf_counter()
    strikes = load_store(store, default_sr=config.audio.sample_rate, labels=labels)
    model = train_classifier(strikes, seed=seed)
    path = save_classifier(model, out)
    result = {"model": str(path), "store": str(store), "samples": len(strikes), "unlabelled": strikes.unlabelled,
              "class_counts": strikes.class_counts(), "models": list(model.trained.nets),
              "seconds": time.perf_counter() - started}
    counts = ", ".join(f"{k} {v}" for k, v in result["class_counts"].items())
    emit(result, as_json=as_json, render=lambda console: console.print(
        f"trained {', '.join(result['models'])} on {len(strikes)} strikes ({counts}) in {result['seconds']:.1f} s: "
        f"{path}"))


@app.command("label-sheet")
def label_sheet(store: Path = typer.Argument(..., help="Exploration store whose strikes are to be labelled."),
                out: Path = typer.Option(..., "-o", "--out", help="The sheet to write (.csv); never overwritten."),
                images: Path = typer.Option(None, "--images", help="Folder for one PNG per capture with the strikes "
                                                                   "numbered by row."),
                as_json: bool = JSON_OPTION) -> None:
    """A CSV for a human annotator: every successful strike's row, where it was and what was hit.

    Fill in the material column (ceramic, glass, metal, plastic, rubber, wood; a blank adds no label,
    so a strike the store has no material for stays unlabelled) and pass the sheet back as --labels to
    curve or train. The store's own materials are filled in.

    Example: caver classify label-sheet runs/lab-curious-s0/store.h5 -o labels.csv --images labels/
    """
    from caver_cli.console import emit
    from caver_cli.errors import OutputError
    from caver_cli.output_paths import check_output_file, check_output_folder
    from caver_cli.tasks.label_sheet import (
        capture_image_name,
        read_sheet,
        sheet_exists,
        write_capture_images,
        write_sheet,
    )

    check_output_file(out, "label sheet", suffixes=(".csv",), inputs=(store,))
    if out.exists():
        raise sheet_exists(out)
    sheet = read_sheet(store)
    if images is not None:
        if images.resolve() == out.resolve():
            raise OutputError(f"--images {images} is the sheet's own path", "Give the images a folder of their own")
        check_output_folder(images, "capture images", files=[capture_image_name(c) for c in sheet.captures()])
    pngs = write_capture_images(sheet, store, images) if images is not None else []  # first: a failure
    path = write_sheet(sheet, out)  # here leaves no sheet that a rerun would refuse to replace
    result = {"sheet": str(path), "strikes": len(sheet.rows), "labelled": sheet.labelled,
              "captures": len(sheet.captures()), "images": [str(p) for p in pngs]}
    emit(result, as_json=as_json, render=lambda console: console.print(
        f"wrote {path}: {len(sheet.rows)} strikes ({sheet.labelled} already labelled) in "
        f"{result['captures']} captures" + (f"; {len(pngs)} images in {images}" if pngs else "")))


@app.command("predict")
def predict(ctx: typer.Context,
            model: Path = typer.Argument(..., help="Model file from `caver classify train`."),
            audio: Path = typer.Option(..., "--audio", help="Recording of the new strike (WAV, FLAC, ...)."),
            store: Path = typer.Option(None, "--store", help="Exploration store whose capture shows the struck "
                                                             "point (audiovisual model)."),
            point: tuple[float, float, float] = typer.Option(None, "--point", help="World point x y z (metres) "
                                                                                   "of the strike, with --store."),
            scene: str = typer.Option(None, "--scene", help="The scene the strike was in: look in its captures "
                                                            "only (needed where scenes differ at the point)."),
            as_json: bool = JSON_OPTION) -> None:
    """The material of a new strike, with class probabilities.

    With --store and --point the audiovisual model answers, with the look of the point in the store's
    newest capture that sees it (of --scene, when given): its five visual components, computed as
    the exploration computed its strikes'. A point that lies on different objects in different
    scenes needs --scene. Otherwise the audio-only model answers.

    Example: caver classify predict runs/kitchen-materials.pt --audio hit.wav --store STORE --point 0.42 -0.19 0.726
    """
    import numpy as np

    from caver_cli.audio.impact import process_recording
    from caver_cli.audio.io import read_audio
    from caver_cli.console import emit
    from caver_cli.errors import ConfigError
    from caver_cli.tasks.classify import CLASSES, audio_features
    from caver_cli.tasks.classify_saved import check_model_inputs, load_classifier, look_at

    if (store is None) != (point is None):
        raise ConfigError("--store and --point go together", "Give both for the audiovisual model, or neither")
    if scene is not None and store is None:
        raise ConfigError("--scene needs --store and --point", "Give the store and the point to look at")
    config = state(ctx).config()
    classifier = load_classifier(model)
    recording = read_audio(audio)
    impact = process_recording(recording.y, recording.sr, config.audio)
    features = audio_features(impact.clip[None], np.array([impact.peak]), config.audio.sample_rate)
    visual, seen = (None, None) if store is None else look_at(config, store, np.asarray(point, float), scene)
    check_model_inputs(classifier, features, visual, sample_rate=config.audio.sample_rate, source=str(audio))
    kind, probs = classifier.predict(features, visual)
    order = np.argsort(-probs[0])
    result = {"material": CLASSES[int(order[0])], "model": kind,
              "probabilities": {CLASSES[i]: float(probs[0, i]) for i in order},
              "strike": {"time_s": impact.time_s, "peak": impact.peak, "snr_db": impact.snr_db,
                         "strikes_in_recording": impact.n_strikes},
              "audio": str(audio), "classifier": str(model)}
    if visual is not None:
        typicality, weight = classifier.look(visual)
        result["look"] = {**seen, "typicality": float(typicality[0]), "vision_weight": float(weight[0])}

    def render(console) -> None:
        console.print(f"[bold]{result['material']}[/bold] ({kind} model; strike at {impact.time_s:.3f} s, "
                      f"SNR {impact.snr_db:.1f} dB)")
        if visual is not None:
            look = result["look"]
            console.print(f"the look of {look['object']}/{look['part']} at pixel ({look['pixel'][0]}, "
                          f"{look['pixel'][1]}) of capture {look['capture']} (scene {look['scene']})")
            if look["vision_weight"] < 1:
                console.print(f"[yellow]its look is unlike the trained strikes' (typicality {look['typicality']:.2f}):"
                              f" vision counted at {look['vision_weight']:.0%}[/yellow]")
        console.print("  ".join(f"{m} {p:.3f}" for m, p in result["probabilities"].items()))

    emit(result, as_json=as_json, render=render)
