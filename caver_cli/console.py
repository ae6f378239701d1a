"""Terminal output shared by all commands: Rich tables and progress on a TTY, one JSON document with --json.

Progress and messages go to stderr, results to stdout, so ``caver CMD --json | jq`` always works.
"""

from __future__ import annotations

import json
import math
import os
import sys
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from typing import Any

from rich.console import Console
from rich.progress import (
    BarColumn,
    MofNCompleteColumn,
    Progress,
    TextColumn,
    TimeElapsedColumn,
    TimeRemainingColumn,
)

#: tables keep their columns when stdout is a file or a pipe (Rich would assume 80 columns)
PIPE_WIDTH = 150
stdout = Console(highlight=False, soft_wrap=True, width=None if sys.stdout.isatty() else PIPE_WIDTH)
stderr = Console(stderr=True, highlight=False, soft_wrap=True)
_json_stream = None


def reserve_stdout_for_json() -> None:
    """Point file descriptor 1 at stderr for the rest of the process, keeping the real stdout for
    :func:`emit`: C libraries print to stdout (pybullet's ``argv[0]=``), and a ``--json`` document
    must be the only thing on it."""
    global _json_stream
    if _json_stream is None:
        sys.stdout.flush()
        _json_stream = os.fdopen(os.dup(1), "w")
        os.dup2(2, 1)


def _clean(value: Any) -> Any:
    """JSON cannot hold NaN/inf: report them as null."""
    if isinstance(value, float) and not math.isfinite(value):
        return None
    if isinstance(value, dict):
        return {str(k): _clean(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_clean(v) for v in value]
    if hasattr(value, "tolist"):
        return _clean(value.tolist())
    if hasattr(value, "item"):
        return _clean(value.item())
    return value


def json_document(value: Any, *, indent: int = 2) -> str:
    """``value`` as strict JSON (NaN and inf as null, numpy values as numbers), which every JSON reader
    accepts: for stdout and for the reports commands write to files alike."""
    return json.dumps(_clean(value), indent=indent, allow_nan=False)


def emit(result: dict[str, Any], *, as_json: bool, render: Callable[[Console], None]) -> None:
    """Print a command's result: one JSON document on stdout, or Rich output for a person."""
    if as_json:
        stream = _json_stream or sys.stdout
        stream.write(json_document(result) + "\n")
        stream.flush()
    else:
        render(stdout)


def emit_error(message: str, exit_code: int) -> None:
    """With ``--json``, a failed command's one JSON document: ``{"error": ..., "exit_code": ...}``, so a
    script reading stdout learns why (the same line goes to stderr for the person)."""
    if _json_stream is not None:
        _json_stream.write(json.dumps({"error": message, "exit_code": exit_code}) + "\n")
        _json_stream.flush()


def info(message: str) -> None:
    """A progress message for the person at the terminal (stderr, never mixed into JSON)."""
    stderr.print(message)


@contextmanager
def progress(description: str, total: int | None, *, extra: str = "") -> Iterator[Callable[..., None]]:
    """A Rich progress bar on stderr; yields ``advance(n=1, **fields)`` to move it and update fields."""
    columns = [TextColumn("[bold]{task.description}"), BarColumn(), MofNCompleteColumn(),
               TimeElapsedColumn(), TimeRemainingColumn()]
    if extra:
        columns.append(TextColumn(extra))
    bar = Progress(*columns, console=stderr, transient=False, disable=not stderr.is_terminal)
    with bar:
        task = bar.add_task(description, total=total)

        def advance(n: int = 1, **fields: Any) -> None:
            bar.update(task, advance=n, **fields)

        yield advance
