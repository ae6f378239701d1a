"""``caver datasets make-objectfolder-fixture``: a small data set in the ObjectFolder 2.0 layout."""

from __future__ import annotations

from pathlib import Path

import typer

from caver_cli.commands.common import JSON_OPTION

app = typer.Typer(help=("Data sets the toolkit reads: write the ObjectFolder-format fixture.\n\n"
                        "Example: caver datasets make-objectfolder-fixture /tmp/objectfolder-mini"),
                  no_args_is_help=True)


@app.command("make-objectfolder-fixture")
def make_objectfolder_fixture(
    directory: Path = typer.Argument(..., help="Folder to write: new, empty, or an earlier fixture (replaced)."),
    seed: int = typer.Option(0, "--seed", help="Seed of the textures and of the networks' unused weights."),
    as_json: bool = JSON_OPTION,
) -> None:
    """Write fourteen objects (cups, bowls, plates, bars; seven ObjectFolder materials) in the ObjectFolder 2.0 layout.

    `objects.csv`, `<index>/model.obj` and `<index>/ObjectFile.pth`, whose AudioNet sounds come from the simulator's
    modal models: `caver fit-weights DIRECTORY` runs without the real download.

    Example: caver datasets make-objectfolder-fixture /tmp/objectfolder-mini
    """
    from rich.table import Table

    from caver_cli.console import emit
    from caver_cli.datasets.fixture import write_objectfolder_fixture

    report = write_objectfolder_fixture(directory, seed=seed)
    result = {"root": str(report.root), "objects": report.objects}

    def render(console) -> None:
        table = Table(title=f"ObjectFolder 2.0 fixture: {report.root}")
        for name in ("index", "name", "material", "vertices", "modes", "gain fit R^2 (x, y, z)"):
            table.add_column(name, justify="left" if name in ("name", "material") else "right")
        for row in report.objects:
            table.add_row(str(row["index"]), row["name"], row["material"], str(row["vertices"]), str(row["modes"]),
                          ", ".join(f"{r:.3f}" for r in row["fit_r2"]))
        console.print(table)

    emit(result, as_json=as_json, render=render)
