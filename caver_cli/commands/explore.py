"""``caver explore``: the curious exploration loop (or a baseline) on the configured robot."""

from __future__ import annotations

from pathlib import Path

import typer

from caver_cli.commands.common import JSON_OPTION, state


def explore(ctx: typer.Context,
            scene: str = typer.Option(..., "--scene", help="Environment: kitchen, garage, playroom, instruments, "
                                                            "pickplace, or a scene .yaml file."),
            strategy: str = typer.Option(None, "--strategy", help="curious | random | cycling "
                                                                  "(default: exploration.strategy)."),
            budget: int = typer.Option(None, "--budget", min=1, help="Successful samples per scene "
                                                                     "(default: the scene file's, else the config's)."),
            store: Path = typer.Option(None, "--store", help="Store to write (default "
                                                             "`runs/<environment>-<strategy>-s<seed>/store.h5`). "
                                                             "An existing one is resumed."),
            seed: int = typer.Option(0, "--seed", help="Seed of every random choice of the run."),
            robot: str = typer.Option(None, "--robot", help="Robot adapter type (default: robot.type, 'sim')."),
            weights: str = typer.Option(None, "--weights", help="Distance weights from `caver fit-weights` "
                                                                "(default: memory.weights, else uniform)."),
            fresh: bool = typer.Option(False, "--fresh", help="Start over; an existing store is kept as a backup."),
            as_json: bool = JSON_OPTION) -> None:
    """Explore an environment's scenes in order, striking where the memory is most uncertain.

    Running the same command again resumes an interrupted run exactly where it stopped. Ctrl-C finishes the
    current strike, commits it, prints the command that resumes, and exits with status 130.

    Example: caver explore --scene kitchen --budget 5 --seed 1
    """
    from dataclasses import replace

    from caver_cli.console import emit, info, progress
    from caver_cli.explore.loop import ExploreOptions, default_store_path, run_exploration
    from caver_cli.scenes import load_environment

    config = state(ctx).config()
    if robot is not None:
        config = replace(config, robot=replace(config.robot, type=robot))
    strategy = strategy or config.exploration.strategy
    env = load_environment(scene)
    path = store or default_store_path(env.name, strategy, seed)
    options = ExploreOptions(scene=scene, strategy=strategy, seed=seed, store=path, budget=budget, fresh=fresh,
                             weights=weights)
    per_scene = budget or env.budget_per_scene or config.exploration.budget_per_scene
    counts = {"failed": 0}
    with progress(f"explore {env.name} ({strategy})", per_scene * len(env.scenes),
                  extra="{task.fields[scene]} failed {task.fields[failed]}") as advance:
        advance(0, scene="", failed=0)

        def on_sample(sample, scene_name: str) -> None:
            counts["failed"] += not sample.ok
            advance(int(sample.ok), scene=scene_name, failed=counts["failed"])

        summary = run_exploration(config, options, progress=on_sample, handle_sigint=True)
    result = summary.__dict__
    resume = resume_command(ctx, scene=scene, strategy=strategy, seed=seed, store=path, budget=budget, robot=robot,
                            weights=weights)
    result["resume_command"] = None if summary.complete else resume

    def render(console) -> None:
        from rich.markup import escape
        from rich.table import Table

        table = Table(title=f"{env.name} / {strategy} / seed {seed}: {summary.store}")
        for col in ("scene", "ok", "failed"):
            table.add_column(col, justify="right" if col != "scene" else "left")
        for row in summary.scenes:
            table.add_row(row["scene"], str(row["ok"]), str(row["failed"]))
        console.print(table)
        if summary.failures:
            console.print("failures: " + ", ".join(f"{k} {v}" for k, v in sorted(summary.failures.items())))
        if summary.seconds_per_sample is not None:
            stages = ", ".join(f"{k} {v:.3f}" for k, v in summary.stage_seconds_per_sample.items())
            console.print(f"time per successful sample (perception and failed attempts included): "
                          f"{summary.seconds_per_sample:.2f} s ({stages})")
        if summary.gave_up:
            console.print(f"[yellow]gave up on {escape(', '.join(summary.gave_up))}: "
                          f"{config.exploration.max_attempts_per_sample} failed attempts in a row, so fewer samples "
                          "than the budget there[/yellow]")
        if summary.backup:
            console.print(f"the previous store was kept as {summary.backup}")
        if not summary.complete:
            console.print(f"[yellow]stopped before the end; resume with:[/yellow] {escape(resume)}")

    if summary.resumed_from:
        info(f"resumed a run that had {summary.resumed_from} attempts")
    emit(result, as_json=as_json, render=render)
    if summary.interrupted:
        raise typer.Exit(130)  # the shell's code for Ctrl-C: a chained next stage must not run on half a run


def resume_command(ctx: typer.Context, *, scene: str, strategy: str, seed: int, store: Path, budget: int | None,
                   robot: str | None, weights: str | None) -> str:
    """The command that resumes this run: every option that shaped it, global ones (--config, --set)
    included, since a store refuses to resume under another configuration."""
    import shlex

    cli = state(ctx)
    words = ["caver"]
    if cli.config_path is not None:
        words += ["--config", str(cli.config_path)]
    for override in cli.overrides:
        words += ["--set", override]
    words += ["explore", "--scene", scene, "--strategy", strategy, "--seed", str(seed), "--store", str(store)]
    for option, value in (("--budget", budget), ("--robot", robot), ("--weights", weights)):
        if value is not None:
            words += [option, str(value)]
    return shlex.join(words)
