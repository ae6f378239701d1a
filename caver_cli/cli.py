"""The ``caver`` command line: global options, error handling, and the subcommands.

Commands are thin: they parse options and call the library. Nothing heavy is imported here so
``caver --help`` stays instant; each command imports what it needs when it runs.
"""

from __future__ import annotations

import sys
import traceback
from pathlib import Path
from typing import Any, Optional

import typer

from caver_cli import __version__
from caver_cli.cli_state import AppState
from caver_cli.commands import register_all
from caver_cli.errors import CaverError

try:  # typer >= 0.20 vendors click
    from typer._click import exceptions as click_exceptions
except ImportError:  # pragma: no cover - older typer uses click itself
    from click import exceptions as click_exceptions

app = typer.Typer(
    name="caver",
    help=(
        "CAVER: a robot that learns what objects sound like by tapping them.\n\n"
        "Each subcommand is one stage over an HDF5 sample store, so shell scripts chain them.\n\n"
        "Example: caver explore --scene kitchen --budget 5 && "
        "caver store info runs/kitchen-curious-s0/store.h5"
    ),
    no_args_is_help=True,
    pretty_exceptions_enable=False,
    add_completion=False,
    rich_markup_mode="markdown",  # docstring paragraphs reflow to the terminal's width
    context_settings={"help_option_names": ["-h", "--help"]},
)


def _version(value: bool) -> None:
    if value:
        print(f"caver {__version__}")
        raise typer.Exit()


@app.callback()
def root(
    ctx: typer.Context,
    config: Optional[Path] = typer.Option(None, "--config", help="YAML file merged over configs/default.yaml."),
    set_: list[str] = typer.Option([], "--set", help="Override one key: --set section.key=value (repeatable)."),
    debug: bool = typer.Option(False, "--debug", help="Show tracebacks for errors."),
    version: bool = typer.Option(False, "--version", callback=_version, is_eager=True, help="Print the version."),
) -> None:
    """Global options come before the subcommand: caver --set vision.candidates_per_object=60 explore ..."""
    ctx.obj = AppState(config_path=config, overrides=list(set_), debug=debug)
    if config is not None or set_:
        ctx.obj.config()  # a bad config file or override fails here, whatever the command


register_all(app)


def _command_path(root: Any, args: list[str]) -> str:
    """The (sub)command the words name, as a user types it: its --help is the one that helps (click
    reports an option's parse error in its parent's context)."""
    path, command = ["caver"], root
    for word in args:
        sub = getattr(command, "commands", {}).get(word)
        if sub is not None:
            path.append(word)
            command = sub
    return " ".join(path)


def _global_option_hint(root: Any, args: list[str], message: str) -> str:
    """Where a global option was given after the subcommand: say that it goes before it."""
    globals_ = {name for param in root.params for name in getattr(param, "opts", [])}
    words = [word.split("=", 1)[0] for word in args]
    misplaced = [word for word in words if word in globals_ and f"No such option: {word}" in message]
    return f"; {misplaced[0]} is a global option: put it before the command" if misplaced else ""


def main(argv: list[str] | None = None) -> int:
    """Entry point of the console script: user errors become one red line and exit status 2."""
    args = sys.argv[1:] if argv is None else list(argv)
    command = typer.main.get_command(app)
    debug = _root_debug(command, args)
    if "--json" in args:
        from caver_cli.console import reserve_stdout_for_json

        reserve_stdout_for_json()
    try:
        result = command.main(args=args, prog_name="caver", standalone_mode=False)
        return result if isinstance(result, int) else 0
    except CaverError as exc:
        return _fail(exc.one_line(), debug, exc.exit_code)
    except click_exceptions.NoArgsIsHelpError:
        return 2  # the help text is already printed
    except click_exceptions.UsageError as exc:
        hint = _global_option_hint(command, args, exc.format_message())
        where = _command_path(command, args)
        return _fail(f"{exc.format_message().rstrip('.')} (see '{where} --help'{hint})", False, 2)
    except typer.Exit as exc:
        return exc.exit_code
    except (typer.Abort, KeyboardInterrupt):
        print("interrupted", file=sys.stderr)
        return 130
    except BrokenPipeError:  # `caver ... | head` closed the pipe: not an error of ours
        sys.stderr.close()
        return 0
    except OSError as exc:  # a file the system refused (full disk, permissions) that no check foresaw
        if exc.filename is None:
            raise
        return _fail(f"cannot use {exc.filename}: {exc.strerror or exc}. Check the path, its permissions and the "
                     "free space", debug, 2)


def _root_debug(command: typer.core.TyperGroup, args: list[str]) -> bool:
    """Whether ``--debug`` is among the root options, before the subcommand. After it, ``--debug`` is
    no option (a usage error, which needs no traceback) or the value of one, so it must not count."""
    takes_value = {name for param in command.params if not getattr(param, "is_flag", False) for name in param.opts}
    i = 0
    while i < len(args) and args[i].startswith("-") and args[i] != "--":
        if args[i] == "--debug":
            return True
        i += 2 if args[i] in takes_value else 1
    return False


def _fail(message: str, debug: bool, code: int) -> int:
    from rich.markup import escape

    from caver_cli.console import emit_error, stderr

    if debug:
        traceback.print_exc()
    stderr.print(f"[red]error:[/red] {escape(message)}", highlight=False, soft_wrap=True)
    emit_error(message, code)
    return code


if __name__ == "__main__":
    raise SystemExit(main())
