"""``caver fit-weights``: weights of the visual distance's components that make it predict the MCD."""

from __future__ import annotations

from pathlib import Path
from typing import Optional

import typer

from caver_cli.commands.common import JSON_OPTION, state


def fit_weights(
    ctx: typer.Context,
    dataset: Optional[Path] = typer.Argument(None, help="An ObjectFolder 2.0 or ObjectFolder Real folder."),
    store: Optional[Path] = typer.Option(None, "--store", help="Fit on a store's own samples instead of a data set."),
    fmt: str = typer.Option("auto", "--format", help="auto | objectfolder2 | objectfolder-real."),
    objects: Optional[str] = typer.Option(None, "--objects", help="Object indices to use, e.g. 1-100,120 "
                                                                 "(default: all)."),
    pairs: Optional[int] = typer.Option(None, "--pairs", min=10, help="Training pairs (default: fit_weights.pairs)."),
    out: Path = typer.Option(Path("weights.yaml"), "--out", "-o", help="Weights file to write."),
    save_samples: Optional[Path] = typer.Option(None, "--save-samples",
                                                help="Also write the data set's samples as a store (refit it later "
                                                     "with --store, without rendering)."),
    seed: int = typer.Option(0, "--seed", help="Seed of the hit points, the folds and the pairs."),
    as_json: bool = JSON_OPTION,
) -> None:
    """Fit the weights w_k of d_v = sum_k w_k ||f_k(x_i) - f_k(x_j)|| / sigma_k so that d_v predicts the MCD
    of two points' impact sounds (paper section 3.2); write them for `caver explore --weights`.

    Each object is rendered by the robot's camera; its visible vertices are the hit points.

    The report compares uniform weights with the fit on cross-validated held-out pairs (R^2, Spearman).

    Example: caver fit-weights /data/objectfolder --objects 1-100 --out weights.yaml
    """
    from dataclasses import replace

    from caver_cli.console import emit, progress
    from caver_cli.errors import ConfigError
    from caver_cli.memory import write_weights
    from caver_cli.output_paths import check_output_file, check_writable_folder
    from caver_cli.tasks.weights import fit_dataset, fit_store

    if (dataset is None) == (store is None):
        raise ConfigError("give either a DATASET_DIR or --store PATH", "Example: caver fit-weights /data/objectfolder")
    check_output_file(out, "weights file", suffixes=(".yaml", ".yml"), inputs=(store, state(ctx).config_path))
    if save_samples is not None:
        if save_samples.absolute() == out.absolute():
            raise ConfigError("--save-samples and --out name one file", "Pass two paths")
        if save_samples.exists():
            raise ConfigError(f"--save-samples {save_samples}: a file is already there", "Pass a new path")
        check_writable_folder(save_samples.parent, "samples store")
    config = state(ctx).config()
    if pairs is not None:
        config = replace(config, fit_weights=replace(config.fit_weights, pairs=pairs))
    if store is not None:
        run = fit_store(config, store, seed=seed)
    else:
        from caver_cli.datasets.objectfolder import open_dataset

        total = len(open_dataset(dataset, fmt, objects).objects)
        with progress("render and encode objects", total, extra="{task.fields[name]}") as advance:
            advance(0, name="")
            run = fit_dataset(config, dataset, fmt=fmt, objects=objects, seed=seed, save_samples=save_samples,
                              progress=lambda name: advance(1, name=name))
    out.parent.mkdir(parents=True, exist_ok=True)
    write_weights(out, run.weights())
    result = {"out": str(out), **run.report()}
    if save_samples is not None:
        result["samples_store"] = str(save_samples)

    def render(console) -> None:
        from rich.table import Table

        fit = run.fit
        where = run.source.get("dataset") or run.source.get("store")
        counts = fit.counts
        console.print(f"[bold]{where}[/bold]: {counts['samples']} samples of {counts['objects']} objects, "
                      f"{counts['pairs']} pairs drawn ({counts['within_object_pairs']} within one object; "
                      f"{counts['distinct_pairs']} distinct)")
        table = Table(title="weights of the normalised components")
        for name in ("component", "sigma_k", "w_k (NNLS, written)", "w_k (least squares)"):
            table.add_column(name, justify="left" if name == "component" else "right")
        for c, w, w_ls in zip(fit.components, fit.nnls.weights, fit.least_squares.weights):
            table.add_row(c, f"{fit.scales[c]:.4g}", f"{w:.4g}", f"{w_ls:.4g}")
        table.add_row("intercept (dB)", "", f"{fit.nnls.intercept:.4g}", f"{fit.least_squares.intercept:.4g}")
        console.print(table)
        held = fit.scores["held_out"]
        split = run.source["split"]
        scores = Table(title=f"held-out pairs, mean of {counts['folds']} folds holding out {split}")
        for name in ("weights", "R^2", "Spearman (d_v, MCD)"):
            scores.add_column(name, justify="left" if name == "weights" else "right")
        for model, label in (("uniform", "uniform (before)"), ("nnls", "NNLS (after)"), ("least_squares",
                                                                                         "least squares")):
            scores.add_row(label, f"{held[model]['r2']:.3f}", f"{held[model]['spearman']:.3f}")
        console.print(scores)
        if fit.worse_than_uniform:
            console.print(f"[yellow]the fitted weights predict held-out MCD worse than uniform ones (R^2 "
                          f"{held['nnls']['r2']:.3f} against {held['uniform']['r2']:.3f}): too few samples or "
                          "objects to fit them; uniform weights may serve better[/yellow]")
        if fit.shared:
            console.print("identical on every pair, weight shared equally: "
                          + "; ".join(" = ".join(g) for g in fit.shared))
        if run.source.get("skipped"):
            console.print(f"[yellow]skipped {len(run.source['skipped'])} objects:[/yellow] "
                          + "; ".join(f"{k}: {v}" for k, v in run.source["skipped"].items()))
        console.print(f"weights written to {out}" + (f"; samples to {save_samples}" if save_samples else ""))

    emit(result, as_json=as_json, render=render)
