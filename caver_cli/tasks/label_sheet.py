"""``caver classify label-sheet``: what a human annotator needs to label a real robot's strikes.

The paper's material labels come from a person who looks at where the robot struck. A store from a
real robot has no oracle, so its ``material`` column is empty; the sheet lists every successful
strike with its store row (the key ``--labels`` reads), where it was (capture, pixel, point) and what
the segmenter called it, with the store's material already filled in where it has one. The optional
images show each capture with the rows numbered at their pixels, so the annotator sees what was hit.
"""

from __future__ import annotations

import csv
import os
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from caver_cli.errors import ClassifierError, OutputError
from caver_cli.store import SampleStore
from caver_cli.tasks.classify import CLASSES

SHEET_COLUMNS = ("row", "material", "scene", "capture", "u", "v", "x", "y", "z", "object", "part", "peak",
                 "snr_db")


@dataclass(frozen=True)
class LabelSheet:
    """The successful strikes of a store, one dict per strike with the ``SHEET_COLUMNS``."""

    rows: list[dict[str, object]]

    @property
    def labelled(self) -> int:
        """How many strikes already carry a material (the store's)."""
        return sum(1 for row in self.rows if row["material"])

    def captures(self) -> list[int]:
        """The captures the strikes were made in (a strike recorded without one has capture -1)."""
        return sorted({int(row["capture"]) for row in self.rows if int(row["capture"]) >= 0})


def read_sheet(store_path: Path) -> LabelSheet:
    """Every successful strike of the store, in row order (a material the store lacks is left blank)."""
    with SampleStore.open(store_path) as store:
        store.require_exploration(ClassifierError)
        ok = np.flatnonzero(store.column("ok")) if len(store) else np.zeros(0, np.int64)
        if not len(ok):
            raise ClassifierError(f"{store_path} has no successful strikes to label", "Run `caver explore` first")
        columns = {name: store.column(name)[ok] for name in ("scene", "capture", "pixel", "point", "object",
                                                               "part", "material", "peak", "snr_db")}
    rows = []
    for i, row in enumerate(ok):
        material = str(columns["material"][i])
        (u, v), (x, y, z) = columns["pixel"][i], columns["point"][i]
        rows.append({"row": int(row), "material": material if material in CLASSES else "",
                     "scene": str(columns["scene"][i]), "capture": int(columns["capture"][i]), "u": int(u),
                     "v": int(v), "x": round(float(x), 4), "y": round(float(y), 4), "z": round(float(z), 4),
                     "object": str(columns["object"][i]), "part": str(columns["part"][i]),
                     "peak": round(float(columns["peak"][i]), 5), "snr_db": round(float(columns["snr_db"][i]), 1)})
    return LabelSheet(rows)


def sheet_exists(path: Path) -> OutputError:
    """The refusal to write a sheet where a file is (checked first, and again as it is published)."""
    return OutputError(f"{path} already exists (it may hold an annotator's labels)",
                       "Pass another -o path, or delete it first")


def write_sheet(sheet: LabelSheet, path: Path) -> Path:
    """The sheet as a CSV that ``--labels`` reads back (a blank material adds no label). Published
    whole under its name by a hard link, which fails rather than replace a file that appeared
    meanwhile: a sheet may hold an annotator's work."""
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(f"{path.name}.tmp-{os.getpid()}")
    try:
        with tmp.open("w", newline="", encoding="utf-8") as fh:
            writer = csv.DictWriter(fh, fieldnames=SHEET_COLUMNS)
            writer.writeheader()
            writer.writerows(sheet.rows)
        os.link(tmp, path)
    except FileExistsError:
        raise sheet_exists(path) from None
    finally:
        tmp.unlink(missing_ok=True)
    return path


def capture_image_name(capture: int) -> str:
    """The PNG of capture ``capture`` in the images folder."""
    return f"capture-{capture:04d}.png"


def write_capture_images(sheet: LabelSheet, store_path: Path, folder: Path) -> list[Path]:
    """One PNG per capture: the camera image with every strike made in it marked and numbered by row."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    folder.mkdir(parents=True, exist_ok=True)
    written = []
    with SampleStore.open(store_path) as store:
        for index in sheet.captures():
            capture = store.capture(index)
            strikes = [row for row in sheet.rows if row["capture"] == index]
            height, width = capture.rgb.shape[:2]
            fig, ax = plt.subplots(figsize=(width / 40, height / 40), dpi=100)  # 2.5x: legible numbers
            ax.imshow(capture.rgb)
            for row in strikes:
                ax.plot(row["u"], row["v"], marker="+", color="yellow", markersize=9, markeredgewidth=1.5)
                ax.annotate(str(row["row"]), (row["u"], row["v"]), xytext=(4, -4), textcoords="offset points",
                            color="yellow", fontsize=9, weight="bold")
            ax.set_title(f"capture {index} ({capture.scene}): {len(strikes)} strikes, numbered by store row",
                         fontsize=11)
            ax.set_axis_off()
            fig.tight_layout()
            path = folder / capture_image_name(index)
            fig.savefig(path)
            plt.close(fig)
            written.append(path)
    return written
