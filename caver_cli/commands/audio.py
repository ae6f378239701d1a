"""``caver audio inspect``: the strikes the pipeline finds in a recording."""

from __future__ import annotations

from pathlib import Path
from typing import Optional

import typer

from caver_cli.commands.common import JSON_OPTION, state

app = typer.Typer(help="Look at impact recordings the way the pipeline does.\n\n"
                       "Example: caver audio inspect tap.wav -o tap.png", no_args_is_help=True)


@app.command("inspect")
def inspect(
    ctx: typer.Context,
    path: Path = typer.Argument(..., help="A recording (WAV, FLAC, OGG; any rate >= 16 kHz)."),
    output: Optional[Path] = typer.Option(None, "-o", "--output",
                                          help="Write a PNG: waveform with the strikes, mel spectrogram of the first."),
    as_json: bool = JSON_OPTION,
) -> None:
    """List the strikes in a recording (time, peak, SNR); a recording with none is a failed impact.

    Detection uses the calibrated levels when audio.calibration names a file, else the config's.

    Example: caver audio inspect tap.wav -o tap.png
    """
    from rich.table import Table

    from caver_cli.audio.report import inspect_recording, plot_inspection
    from caver_cli.console import emit
    from caver_cli.output_paths import IMAGE_SUFFIXES, check_output_file

    if output is not None:
        check_output_file(output, "plot", suffixes=IMAGE_SUFFIXES, inputs=(path,))
    cfg = state(ctx).config().audio
    report, y, strikes = inspect_recording(path, cfg)
    if output is not None:
        report["plot"] = str(plot_inspection(report, y, strikes, cfg, output))

    def render(console) -> None:
        console.print(f"[bold]{report['path']}[/bold]: {report['duration_s']:.3f} s at "
                      f"{report['file_sample_rate']} Hz" + (", mixed down to mono" if report["mixed_down"] else ""))
        console.print(f"noise floor {report['noise_floor_dbfs']:.1f} dBFS ({report['noise_floor_source']}), "
                      f"threshold {report['threshold_db']:g} dB")
        if not report["strikes"]:
            console.print("[yellow]no strike above the threshold: a failed impact[/yellow]")
        else:
            table = Table(title=f"{len(report['strikes'])} strike(s)")
            for name in ("#", "time (s)", "peak", "peak (dBFS)", "SNR (dB)"):
                table.add_column(name, justify="right")
            for i, s in enumerate(report["strikes"], 1):
                table.add_row(str(i), f"{s['time_s']:.4f}", f"{s['peak']:.4f}", f"{s['peak_dbfs']:.1f}",
                              f"{s['snr_db']:.1f}")
            console.print(table)
        if output is not None:
            console.print(f"plot: {report['plot']}")

    emit(report, as_json=as_json, render=render)
