"""The user's CSV files (labels, truths, recorded strikes): read whole, or one clear error naming the file."""

from __future__ import annotations

import csv
from collections.abc import Sequence
from pathlib import Path

from caver_cli.errors import DatasetError


def read_csv_rows(path: Path, what: str, *, columns: Sequence[str], missing_hint: str,
                  example: str) -> list[tuple[int, dict[str, str]]]:
    """The rows of the ``what`` (e.g. "labels file") at ``path``, each with its line number.

    The file must be UTF-8 text with a header naming every one of ``columns``; a missing file gives
    ``missing_hint`` as the fix, a wrong header ``example`` (its expected first line).
    """
    if not path.is_file():
        raise DatasetError(f"no {what} at {path}" + (" (it is a folder)" if path.is_dir() else ""), missing_hint)
    try:
        with path.open(newline="", encoding="utf-8-sig") as fh:  # a spreadsheet's "CSV UTF-8" starts with a BOM
            reader = csv.DictReader(fh)
            fields = reader.fieldnames or []
            rows = list(reader)
    except UnicodeDecodeError:
        raise DatasetError(f"{path} is not a text CSV file (it is not UTF-8), so not a {what}",
                           f"Pass the CSV; its first line is {example}") from None
    except csv.Error as exc:
        raise DatasetError(f"{path} is not a readable CSV file ({exc})", f"Its first line is {example}") from None
    missing = [c for c in columns if c not in fields]
    if missing:
        raise DatasetError(f"{path}: needs the columns {', '.join(columns)} (missing {', '.join(missing)})",
                           f"First line: {example}")
    return list(enumerate(rows, start=2))
