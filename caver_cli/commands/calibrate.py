"""``caver calibrate``: camera-to-robot extrinsics and the failed-impact threshold."""

from __future__ import annotations

from pathlib import Path

import typer

from caver_cli.commands.common import JSON_OPTION, state


def calibrate(ctx: typer.Context,
              out: Path = typer.Option(Path("calibration.yaml"), "-o", "--out", help="Calibration file to write."),
              seed: int = typer.Option(0, "--seed", help="Seed of the run (the simulator's noise)."),
              as_json: bool = JSON_OPTION) -> None:
    """Find the camera's pose from a bead on the tool, and the strike threshold from silence and test taps.

    The robot visits a grid of poses over the empty table, then listens to the room and taps the table.
    Use the result in later runs with --set audio.calibration=calibration.yaml.

    Example: caver calibrate -o runs/calibration.yaml
    """
    from rich.table import Table

    from caver_cli.console import emit, progress
    from caver_cli.output_paths import check_output_file
    from caver_cli.tasks.calibrate import GRID_X, GRID_Y, GRID_Z, TABLE_STRIKES
    from caver_cli.tasks.calibrate import calibrate as run

    check_output_file(out, "calibration file", suffixes=(".yaml", ".yml"), inputs=(state(ctx).config_path,))
    total = len(GRID_X) * len(GRID_Y) * len(GRID_Z) + len(TABLE_STRIKES)
    with progress("calibrating", total) as advance:
        report = run(state(ctx).config(), seed=seed, out=out, progress=advance)
    report["path"] = str(out)

    def render(console) -> None:
        table = Table(title=f"calibration written to {out}", show_header=False)
        cam, audio = report["camera"], report["audio"]
        table.add_row("camera poses used", str(cam["poses"]))
        table.add_row("camera fit residual", f"{cam['residual_mm']:.2f} mm")
        if "true_error_mm" in cam:
            table.add_row("error vs true pose (sim)", f"{cam['true_error_mm']:.2f} mm, {cam['true_error_deg']:.3f} deg")
        table.add_row("noise floor", f"{audio['noise_floor_dbfs']:.1f} dBFS")
        table.add_row("strike threshold", f"{audio['threshold_db']:.1f} dB over the floor")
        table.add_row("table test strikes", ", ".join(f"{v:.1f} dB" for v in report["table_strikes"]["snr_db"]))
        console.print(table)
        console.print(f"use it with: caver --set audio.calibration={out} explore ...")

    emit(report, as_json=as_json, render=render)
