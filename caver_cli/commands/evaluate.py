"""``caver testset make|from-csv`` and ``caver evaluate-mcd``: held-out strikes and the paper's Figure 4."""

from __future__ import annotations

from pathlib import Path

import typer

from caver_cli.commands.common import JSON_OPTION, state

REPLACE_OPTION = typer.Option(False, "--replace", help="Replace a recorded test set of the same name (real "
                                                        "strikes cannot be made again, so this is never implied), "
                                                        "or an -o file's test set of another name.")

testset_app = typer.Typer(help="Build held-out test sets of strikes.\n\n"
                               "Example: caver testset make --scene kitchen -o runs/kitchen-testset.h5",
                          no_args_is_help=True)


@testset_app.command("make")
def testset_make(ctx: typer.Context,
                 scene: str = typer.Option(..., "--scene", help="Environment (kitchen) or a scene .yaml file."),
                 out: Path = typer.Option(None, "-o", "--out", help="Standalone test-set file "
                                                                   "(default `runs/<environment>-testset.h5`)."),
                 store: Path = typer.Option(None, "--store", help="Put the test set into this store instead."),
                 name: str = typer.Option(None, "--name", help="Test-set name (default: the environment's)."),
                 points_per_part: int = typer.Option(3, "--points-per-part", min=1, help="Strikes per part."),
                 seed: int = typer.Option(0, "--seed", help="The test set's own seed."),
                 replace_recorded: bool = REPLACE_OPTION,
                 as_json: bool = JSON_OPTION) -> None:
    """Strike every part of every object of every scene a few times (the oracle names the parts).

    A simulated test set of the same name is remade; a file holding an exploration is never replaced.

    Example: caver testset make --scene kitchen -o runs/kitchen-testset.h5
    """
    from caver_cli.console import emit, progress
    from caver_cli.errors import ConfigError
    from caver_cli.scenes import load_environment
    from caver_cli.tasks.testset import (
        check_store_environment,
        check_testset_target,
        default_testset_path,
        make_testset,
        write_testset,
    )

    if out is not None and store is not None:
        raise ConfigError("give -o FILE or --store STORE, not both", "A test set goes into one place")
    config = state(ctx).config()
    env = load_environment(scene)
    target = {"name": name or env.name, "store": store,
              "out": None if store else (out or default_testset_path(env.name)), "replace_recorded": replace_recorded}
    if store is not None:
        check_store_environment(store, env.name)
    check_testset_target(**target, config=config)
    with progress(f"test set {env.name}", len(env.scenes)) as advance:
        samples, meta = make_testset(config, scene, seed=seed, points_per_part=points_per_part, progress=advance)
    path = write_testset(samples, meta, config=config, seed=seed, **target)
    per_scene = {s: sum(1 for x in samples if x.scene == s) for s in meta["scenes"]}
    result = {"path": str(path), "name": name or env.name, "samples": len(samples), "per_scene": per_scene,
              "parts": len({(s.object, s.part) for s in samples}), "skipped": meta["skipped"]}

    def render(console) -> None:
        console.print(f"wrote test set '{result['name']}' ({len(samples)} strikes on {result['parts']} parts) "
                      f"to {path}")
        if meta["skipped"]:
            more = ", ..." if len(meta["skipped"]) > 5 else ""
            console.print(f"[yellow]skipped {len(meta['skipped'])}: {', '.join(meta['skipped'][:5])}{more}[/yellow]")

    emit(result, as_json=as_json, render=render)


@testset_app.command("from-csv")
def testset_from_csv(ctx: typer.Context,
                     csv_file: Path = typer.Argument(..., help="CSV: wav, capture, u, v, object, part, material"
                                                               "[, label]."),
                     store: Path = typer.Option(..., "--store", help="The store whose captures the pixels refer to."),
                     name: str = typer.Option("recorded", "--name", help="Test-set name."),
                     out: Path = typer.Option(None, "-o", "--out", help="Standalone file instead of the store."),
                     replace_recorded: bool = REPLACE_OPTION,
                     as_json: bool = JSON_OPTION) -> None:
    """A test set from a real robot's recordings: strikes at pixels of the store's captures.

    Example: caver testset from-csv strikes.csv --store runs/kitchen-curious-s0/store.h5
    """
    from caver_cli.console import emit
    from caver_cli.tasks.testset import check_testset_target, from_csv, write_testset

    config = state(ctx).config()
    target = {"name": name, "out": out, "store": None if out else store, "replace_recorded": replace_recorded}
    check_testset_target(**target, config=config)
    samples, meta = from_csv(config, csv_file, store)
    path = write_testset(samples, meta, config=config, seed=0, **target)
    emit({"path": str(path), "name": name, "samples": len(samples)}, as_json=as_json,
         render=lambda console: console.print(f"wrote test set '{name}' ({len(samples)} strikes) to {path}"))


def evaluate_mcd(ctx: typer.Context,
                 stores: list[Path] = typer.Argument(None, help="Exploration stores to evaluate."),
                 testset: str = typer.Option(None, "--testset", help="Test-set file, or a test-set name inside the "
                                                                     "stores (default: "
                                                                     "`runs/<environment>-testset.h5`)."),
                 scene: str = typer.Option(None, "--scene", help="Run the explorations for these environments "
                                                                 "(comma-separated) before evaluating."),
                 strategies: str = typer.Option("curious,random,cycling", "--strategies", help="With --scene."),
                 runs: int = typer.Option(3, "--runs", min=1, help="With --scene: seeds 0..runs-1 per strategy."),
                 budget: int = typer.Option(None, "--budget", min=1, help="With --scene: samples per scene."),
                 workers: int = typer.Option(None, "--workers", min=1, help="Parallel explorations (default: cores)."),
                 out: Path = typer.Option(Path("runs/evaluate-mcd"), "--out", help="Folder for mcd.png and mcd.json."),
                 as_json: bool = JSON_OPTION) -> None:
    """MCD of vision -> audio prediction on a held-out test set as the runs' memories grow (paper Fig. 4).

    Either evaluate given stores, or (with --scene) run the explorations first, resuming any on disk.

    Example: caver evaluate-mcd --scene kitchen --strategies curious,random,cycling --runs 10
    """

    from caver_cli.console import emit, json_document, progress
    from caver_cli.errors import ConfigError
    from caver_cli.explore.loop import ExploreOptions, default_store_path
    from caver_cli.explore.policies import POLICIES, check_strategy
    from caver_cli.output_paths import check_output_folder
    from caver_cli.scenes import environment_names_of
    from caver_cli.tasks.evaluate import evaluate, plot_curves
    from caver_cli.tasks.runs import run_many
    from caver_cli.tasks.testset import default_testset_path, ensure_testset, load_testset

    config = state(ctx).config()
    stores = list(stores or [])
    envs = [s for s in (scene or "").split(",") if s]
    if not stores and not envs:
        raise ConfigError("give stores to evaluate, or --scene to run the explorations",
                          "Example: caver evaluate-mcd --scene kitchen --runs 3")
    check_output_folder(out, "MCD plot and report", files=("mcd.png", "mcd.json"))
    # every environment and strategy is checked before any test set or store is written
    names = list(dict.fromkeys(s for s in strategies.split(",") if s))
    if not names:
        raise ConfigError(f"--strategies '{strategies}' names no strategy", f"Give some of: {', '.join(POLICIES)}")
    for name in names:
        check_strategy(name)
    named = environment_names_of(envs)
    test_for = {}
    for env, name in named.items():
        path = Path(testset) if testset else default_testset_path(name)
        ensure_testset(config, env, name, path)
        test_for[name] = load_testset(str(path), [])[1]
        plan = [ExploreOptions(scene=env, strategy=s, seed=seed, store=default_store_path(name, s, seed), budget=budget)
                for s in names for seed in range(runs)]
        with progress(f"explorations {name}", len(plan)) as advance:
            stores += run_many(config, plan, workers=workers, on_done=lambda _: advance())
    if testset and not envs:
        test_for["*"] = load_testset(testset, stores)[1]
    elif not envs:
        for store in stores:
            from caver_cli.store import SampleStore

            with SampleStore.open(store) as s:
                env = s.run.get("environment", "?")
            if env not in test_for:
                test_for[env] = load_testset(str(default_testset_path(env)), stores)[1]
    result = evaluate(stores, test_for, config)
    png = plot_curves(result["curves"], out / "mcd.png", result["floors"])
    report = {"summary": result["summary"], "comparison": result["comparison"], "floors": result["floors"],
              "runs": [{"store": c.store, "environment": c.environment, "strategy": c.strategy, "seed": c.seed,
                        "auc_db": c.auc, "curve_db": c.mcd.tolist(), "scene_boundaries": c.boundaries(),
                        "per_object_final_db": c.per_object_final, "per_object_mean_db": c.per_object_mean}
                       for c in result["curves"]],
              "png": str(png)}
    out.mkdir(parents=True, exist_ok=True)
    (out / "mcd.json").write_text(json_document(report, indent=1))
    report["json"] = str(out / "mcd.json")

    def render(console) -> None:
        from rich.table import Table

        table = Table(title="audio prediction error: MCD (dB) of vision -> audio retrieval on the test set")
        for col in ("environment", "strategy", "runs", "k=1", "k=10", "k=25", "k=50", "final", "AUC",
                    "best stored clip", "random clip"):
            table.add_column(col, justify="left" if col in ("environment", "strategy") else "right")
        for row in result["summary"]:
            at = row["mcd_at"]
            table.add_row(row["environment"], row["strategy"], str(row["runs"]),
                          *(f"{at[k]:.2f}" if k in at else "-" for k in ("1", "10", "25", "50")),
                          f"{at[str(row['samples'])]:.2f}", f"{row['auc_db']:.2f} ± {row['auc_std_db']:.2f}",
                          f"{row['best_possible_db']:.2f}", f"{row['random_clip_db']:.2f}")
        for env, floor in result["floors"].items():
            table.add_row(env, "floor: same-part strike", "", "", "", "", "", f"{floor['same_part']:.2f}", "", "",
                          "")
        console.print(table)
        if result["comparison"]:
            comp = Table(title="paired by seed: AUC(curious) - AUC(baseline), dB (negative: curious learns faster)")
            for col in ("environment", "baseline", "runs", "mean difference", "95% bootstrap CI", "curious better"):
                comp.add_column(col)
            for row in result["comparison"]:
                lo, hi = row["ci95_db"]
                comp.add_row(row["environment"], row["baseline"], str(row["runs"]),
                             f"{row['mean_auc_difference_db']:+.3f}", f"[{lo:+.3f}, {hi:+.3f}]",
                             f"{row['reference_better_in']}/{row['runs']}")
            console.print(comp)
        console.print(f"plot: {png}   report: {out / 'mcd.json'}")

    emit(report, as_json=as_json, render=render)
