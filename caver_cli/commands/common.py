"""Options and helpers shared by the command modules."""

from __future__ import annotations

import typer

from caver_cli.cli_state import AppState

JSON_OPTION = typer.Option(False, "--json", help="Print one JSON document on stdout instead of tables.")


def state(ctx: typer.Context) -> AppState:
    """The global options (config file, overrides, debug) of this invocation."""
    obj = ctx.find_root().obj
    return obj if isinstance(obj, AppState) else AppState()
