"""The command line: instant help, version, one-line errors with exit status 2."""

from __future__ import annotations

import subprocess
import sys

from caver_cli import __version__
from tests.conftest import run_caver

HEAVY = ("torch", "torchvision", "open3d", "pybullet", "ompl", "pinocchio", "librosa", "h5py", "numpy",
         "matplotlib", "pysptk", "pyworld", "scipy", "sklearn")


def test_importing_the_cli_loads_no_heavy_module():
    code = (f"import sys, caver_cli.cli; heavy = {HEAVY!r}; "
            "print(','.join(m for m in heavy if m in sys.modules))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == ""


def test_help_and_version():
    proc = run_caver("--help")
    assert proc.returncode == 0 and "Example:" in proc.stdout
    proc = run_caver("--version")
    assert proc.stdout.strip() == f"caver {__version__}"


def _commands():
    """(path, click command) of every command and command group of ``caver``."""
    import typer

    from caver_cli.cli import app

    def walk(group, prefix):
        for name, cmd in group.commands.items():
            yield (*prefix, name), cmd
            if hasattr(cmd, "commands"):
                yield from walk(cmd, (*prefix, name))

    return list(walk(typer.main.get_command(app), ()))


def test_every_command_has_help_with_an_example():
    commands = _commands()
    assert commands
    for path, cmd in commands:
        assert "Example:" in (cmd.help or ""), f"caver {' '.join(path)} --help has no example"


def test_placeholders_in_help_survive_markdown_rendering():
    """Help is rendered as Markdown, which drops anything that looks like an HTML tag: a default such as
    runs/<scene>-testset.h5 must still read that way (written as inline code)."""
    import re

    from typer.testing import CliRunner

    from caver_cli.cli import app

    placeholder = re.compile(r"<[a-z][a-z_-]*>")
    checked = 0
    for path, cmd in _commands():
        texts = [cmd.help or ""] + [getattr(param, "help", None) or "" for param in cmd.params]
        wanted = {m for text in texts for m in placeholder.findall(text)}
        if not wanted:
            continue
        shown = CliRunner().invoke(app, [*path, "--help"], env={"COLUMNS": "400"}).output
        for token in wanted:
            assert token in shown, f"caver {' '.join(path)} --help lost {token}"
        checked += 1
    assert checked >= 5


def test_unknown_option_is_one_line_exit_2():
    proc = run_caver("store", "info", "--no-such-option")
    assert proc.returncode == 2
    assert proc.stderr.strip().count("\n") == 0
    assert "No such option" in proc.stderr and "Traceback" not in proc.stderr


def test_bad_override_is_one_line_exit_2():
    proc = run_caver("--set", "audio.nope=1", "store", "info", "x.h5")
    assert proc.returncode == 2
    assert proc.stderr.startswith("error:") and proc.stderr.strip().count("\n") == 0


def test_debug_shows_the_traceback(tmp_path):
    proc = run_caver("--debug", "store", "info", str(tmp_path / "none.h5"))
    assert proc.returncode == 2 and "Traceback" in proc.stderr


def test_debug_after_the_subcommand_is_a_usage_error_without_traceback(tmp_path):
    """--debug is a root option: after the subcommand it is unknown there, and a usage error never needs
    a traceback (not even with a real --debug before the subcommand)."""
    missing = str(tmp_path / "none.h5")
    for args in (["store", "info", missing, "--debug"], ["--debug", "store", "info", missing, "--nope"]):
        proc = run_caver(*args)
        assert proc.returncode == 2 and "No such option" in proc.stderr
        assert "Traceback" not in proc.stderr and proc.stderr.strip().count("\n") == 0
    misplaced = run_caver("store", "info", missing, "--debug").stderr
    assert "(see 'caver store info --help'; --debug is a global option: put it before the command)" in misplaced
    assert "--config is a global option" in run_caver("store", "info", missing, "--config=c.yaml").stderr


def test_an_options_parse_error_points_at_its_commands_help():
    proc = run_caver("classify", "predict", "m.pt", "--audio", "x.wav", "--point", "0.4", "-0.2")
    assert proc.returncode == 2 and "(see 'caver classify predict --help')" in proc.stderr


def test_a_closed_pipe_is_not_a_traceback():
    """`caver --help | head -1` closes stdout early: no traceback, no AttributeError."""
    proc = subprocess.Popen([sys.executable, "-m", "caver_cli", "--help"], stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE)
    proc.stdout.close()
    err = proc.stderr.read().decode()
    proc.wait()
    assert "Traceback" not in err
