"""The subcommands, one module per command family; each imports its library code lazily."""

from __future__ import annotations

import typer

from caver_cli.commands import audio as audio_cmd
from caver_cli.commands import calibrate as calibrate_cmd
from caver_cli.commands import classify as classify_cmd
from caver_cli.commands import datasets as datasets_cmd
from caver_cli.commands import evaluate as evaluate_cmd
from caver_cli.commands import explore as explore_cmd
from caver_cli.commands import imitate as imitate_cmd
from caver_cli.commands import scene as scene_cmd
from caver_cli.commands import store as store_cmd
from caver_cli.commands import weights as weights_cmd


def register_all(app: typer.Typer) -> None:
    """Attach every subcommand to the root app."""
    app.add_typer(store_cmd.app, name="store")
    app.add_typer(audio_cmd.app, name="audio")
    app.add_typer(scene_cmd.app, name="scene")
    app.command("calibrate")(calibrate_cmd.calibrate)
    app.command("explore")(explore_cmd.explore)
    app.add_typer(evaluate_cmd.testset_app, name="testset")
    app.command("evaluate-mcd")(evaluate_cmd.evaluate_mcd)
    app.add_typer(classify_cmd.app, name="classify")
    app.command("fit-weights")(weights_cmd.fit_weights)
    app.add_typer(datasets_cmd.app, name="datasets")
    app.command("imitate")(imitate_cmd.imitate)
    app.add_typer(imitate_cmd.demo_app, name="demo-audio")
