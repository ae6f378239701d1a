"""``caver scene list|show``: the scene catalogue, and a rendered check of one scene."""

from __future__ import annotations

from pathlib import Path

import typer

from caver_cli.commands.common import JSON_OPTION, state

app = typer.Typer(help="List environments and render their scenes.\n\n"
                       "Example: caver scene show --scene kitchen --index 2 -o kitchen2.png", no_args_is_help=True)


@app.command("list")
def list_scenes(as_json: bool = JSON_OPTION) -> None:
    """Every environment in configs/scenes/, its scenes and their objects.

    Example: caver scene list
    """
    from rich.table import Table

    from caver_cli.console import emit
    from caver_cli.scenes import environment_names, load_environment

    envs = [load_environment(name) for name in environment_names()]
    result = {"environments": [{"name": e.name, "description": e.description, "source": e.source,
                                "scenes": [{"name": s.name, "objects": [p.object for p in s.objects]}
                                           for s in e.scenes]} for e in envs]}

    def render(console) -> None:
        table = Table(title="environments")
        for col in ("environment", "index", "scene", "objects"):
            table.add_column(col)
        for env in result["environments"]:
            for i, scene in enumerate(env["scenes"]):
                table.add_row(env["name"] if i == 0 else "", str(i), scene["name"], ", ".join(scene["objects"]))
        console.print(table)

    emit(result, as_json=as_json, render=render)


@app.command("show")
def show(ctx: typer.Context,
         scene: str = typer.Option(..., "--scene", help="Environment name (kitchen) or a scene .yaml file."),
         index: int = typer.Option(0, "--index", help="Which scene of the environment (0-based)."),
         out: Path = typer.Option(None, "-o", "--out", help="PNG to write (default: `<scene>-<index>.png`)."),
         as_json: bool = JSON_OPTION) -> None:
    """Render the camera view of one scene with object names, to check a scene file.

    Example: caver scene show --scene kitchen --index 2 -o kitchen2.png
    """
    from caver_cli.console import emit
    from caver_cli.output_paths import IMAGE_SUFFIXES, check_output_file
    from caver_cli.sim.scene_render import render_scene_png

    out = check_output_file(out or Path(f"{Path(scene).stem}-{index}.png"), "scene image", suffixes=IMAGE_SUFFIXES)
    result = render_scene_png(state(ctx).config(), scene, index, out)
    hidden = [name for name, px in result["visible_pixels"].items() if px == 0]

    def render(console) -> None:
        console.print(f"wrote {result['png']}")
        if hidden:
            console.print(f"[yellow]not visible from the camera: {', '.join(hidden)}[/yellow]")

    emit(result, as_json=as_json, render=render)
