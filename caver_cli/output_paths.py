"""Where a command will write, checked before it starts its work.

A bad output path (a folder, an unwritable place, a format the writer cannot produce) should cost one
line before minutes of simulation, not a traceback after them. And an output never replaces a sample
store (an exploration, or imported real recordings cannot be made again) nor one of the command's own
inputs.
"""

from __future__ import annotations

import os
import tempfile
from collections.abc import Iterable
from pathlib import Path

from caver_cli.errors import OutputError

IMAGE_SUFFIXES = (".png", ".pdf", ".svg")
"""Plot formats the commands write (all of them matplotlib's own)."""

AUDIO_SUFFIXES = (".wav", ".flac")
"""Audio formats the commands write, lossless (soundfile picks the format from the suffix)."""


def check_output_file(path: Path, what: str, *, suffixes: tuple[str, ...] = (),
                      inputs: Iterable[Path | None] = (), may_replace_store: bool = False) -> Path:
    """``path`` if the command may write its ``what`` (e.g. "weights file") there, else an OutputError.

    ``suffixes``: the formats the writer can produce; ``inputs``: files the command reads, which it must
    not overwrite; ``may_replace_store``: the caller has checked that the store at ``path`` is derived
    data it may replace.
    """
    if suffixes and path.suffix.lower() not in suffixes:
        raise OutputError(f"cannot write the {what} as '{path.name}': not a {'/'.join(suffixes)} file",
                          f"Pass a name ending in {' or '.join(suffixes)}")
    if path.is_dir():
        raise OutputError(f"the {what} path {path} is a folder", f"Pass a file path, e.g. {path / 'out'}"
                          f"{suffixes[0] if suffixes else ''}")
    for source in inputs:
        if source is not None and _same_file(path, Path(source)):
            raise OutputError(f"the {what} would overwrite {path}, an input of this command",
                              "Pass another output path")
    if not may_replace_store and _holds_store(path):
        raise OutputError(f"{path} holds a CAVER store, which writing the {what} there would destroy",
                          "Pass another output path")
    check_writable_folder(path.parent, what)
    return path


def check_output_folder(path: Path, what: str, *, files: Iterable[str] = ()) -> Path:
    """``path`` if the command may put its ``what`` (e.g. "plots") in that folder (made if missing),
    and each of the ``files`` it writes there passes :func:`check_output_file` (a link to a store, say)."""
    if path.exists() and not path.is_dir():
        raise OutputError(f"the {what} folder {path} is a file", "Pass a folder path")
    check_writable_folder(path, what)
    for name in files:
        check_output_file(path / name, what)
    return path


def check_writable_folder(folder: Path, what: str) -> None:
    """The nearest existing ancestor of ``folder`` is a folder this process can create files in."""
    existing = folder.absolute()
    while not existing.exists():
        existing = existing.parent
    if not existing.is_dir():
        raise OutputError(f"cannot write the {what} under {existing}: it is a file, not a folder",
                          "Pass a path inside a folder")
    try:  # a real probe: permission bits, read-only mounts and immutable folders all show here
        with tempfile.TemporaryFile(dir=existing, prefix=".caver-probe-"):
            pass
    except OSError as exc:
        raise OutputError(f"cannot write the {what} in {existing} ({exc.strerror or exc})",
                          "Pass a path in a folder you can write to") from exc


def _same_file(a: Path, b: Path) -> bool:
    try:
        return a.exists() and b.exists() and os.path.samefile(a, b)
    except OSError:
        return False


def _holds_store(path: Path) -> bool:
    if not path.is_file():
        return False
    from caver_cli.store import is_store_file

    return is_store_file(path)
