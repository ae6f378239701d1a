"""A small two-scene environment and config for exploration tests (kitchen objects, fewer of them)."""

from __future__ import annotations

from pathlib import Path

import yaml

from caver_cli.scenes import environment_path

SMALL_SCENES = [
    {"name": "small-1", "objects": [
        {"object": "white-ceramic-mug", "position": [0.42, -0.20], "yaw": 90},
        {"object": "wooden-cutting-board", "position": [0.60, 0.05]},
        {"object": "glass-jar", "position": [0.40, 0.18]}]},
    {"name": "small-2", "objects": [
        {"object": "white-plastic-mug", "position": [0.42, 0.18], "yaw": 270},
        {"object": "glass-jar", "position": [0.42, -0.05]},
        {"object": "rubber-mat", "position": [0.62, -0.12]}]},
]
#: fewer candidates for speed; the planner keeps its default time limit: a tighter one lets a loaded machine
#: time out searches an idle one finishes, and the kill-and-resume test would see two different runs
FAST = ["vision.candidates_per_object=12"]


def small_environment(folder: Path) -> Path:
    """Write the two-scene environment next to the tests' files; returns its path."""
    kitchen = yaml.safe_load(environment_path("kitchen").read_text())
    used = {o["object"] for s in SMALL_SCENES for o in s["objects"]}
    env = {"name": "small-kitchen", "description": "two small kitchen scenes for tests", "budget_per_scene": 4,
           "objects": {k: v for k, v in kitchen["objects"].items() if k in used}, "scenes": SMALL_SCENES}
    path = folder / "small-kitchen.yaml"
    path.write_text(yaml.safe_dump(env, sort_keys=False))
    return path
