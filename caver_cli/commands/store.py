"""``caver store info|verify``: look inside a sample store and check that it is sound."""

from __future__ import annotations

from pathlib import Path

import typer

from caver_cli.commands.common import JSON_OPTION

app = typer.Typer(help="Inspect and check sample stores.\n\n"
                       "Example: caver store info runs/kitchen-curious-s0/store.h5", no_args_is_help=True)


@app.command("info")
def info(path: Path = typer.Argument(..., help="A store.h5 file."), as_json: bool = JSON_OPTION) -> None:
    """What a store holds: samples ok/failed per scene, object and material; weights; test sets.

    Example: caver store info runs/kitchen-curious-s0/store.h5
    """
    from rich.table import Table

    from caver_cli.console import emit
    from caver_cli.store_report import summarize

    report = summarize(path)

    def render(console) -> None:
        head = Table(title=f"{path}", show_header=False)
        for key in ("format", "schema_version", "caver_version", "created", "seed", "samples", "ok",
                    "failed", "captures"):
            head.add_row(key, str(report[key]))
        head.add_row("run", ", ".join(f"{k}={v}" for k, v in report["run"].items()) or "-")
        head.add_row("visual components", ", ".join(report["visual_components"]) or "-")
        weights = report["weights"]
        head.add_row("weights", "-" if weights is None else
                     ", ".join(f"{k}={v:.3g}" for k, v in weights["values"].items()))
        head.add_row("test sets", ", ".join(f"{k} ({v})" for k, v in report["testsets"].items()) or "-")
        if report["failures"]:
            head.add_row("failures", ", ".join(f"{k}: {v}" for k, v in report["failures"].items()))
        console.print(head)
        if not report["samples"]:
            return  # a test-set file, or a run that has not collected yet: no per-sample tables
        for key in ("scene", "object", "material", "strategy"):
            table = Table(title=f"samples per {key}")
            table.add_column(key)
            table.add_column("ok", justify="right")
            table.add_column("failed", justify="right")
            for name, row in sorted(report["by"][key].items()):
                table.add_row(name, str(row["ok"]), str(row["failed"]))
            console.print(table)

    emit(report, as_json=as_json, render=render)


@app.command("verify")
def verify(path: Path = typer.Argument(..., help="A store.h5 file."), as_json: bool = JSON_OPTION) -> None:
    """Check a store: exit 0 when it is sound, 1 with the reasons when not. Never modifies it.

    A path that is no store at all (missing, not HDF5, another program's file) is an error, exit 2.

    Example: caver store verify runs/kitchen-curious-s0/store.h5
    """
    from caver_cli.console import emit
    from caver_cli.store_verify import verify_store

    problems = verify_store(path)

    def render(console) -> None:
        if problems:
            console.print(f"[red]{path}: {len(problems)} problem(s)[/red]")
            for p in problems:
                console.print(f"  - {p}", markup=False)
        else:
            console.print(f"[green]{path}: sound[/green]")

    emit({"path": str(path), "sound": not problems, "problems": problems}, as_json=as_json, render=render)
    if problems:
        raise typer.Exit(1)
