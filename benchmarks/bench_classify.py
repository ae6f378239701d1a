"""Material classification: a 20-run learning curve for one environment, against scikit-learn.

Ours: ``caver_cli.tasks.classify.learning_curve`` (audiovisual, audio and vision models, all runs of
one k trained at once). Baseline: scikit-learn's ``MLPClassifier`` (one hidden layer of 64, Adam,
its default 200 iterations with its own loss-plateau stop) behind a ``StandardScaler``, on the same
concatenated features the audiovisual model sees (the five visual components and the flattened
96 x frames audio features), trained on the same first k samples of the same 20 orders, one run at
a time, and scored the same way (class-balanced accuracy on the test set). Both are limited to one
BLAS/torch thread. The audio features are computed once and shared (their time is printed apart).

Needs an exploration and its test set, e.g.
    caver explore --scene kitchen --seed 0 && caver testset make --scene kitchen
Run: .venv/bin/python benchmarks/bench_classify.py [STORE] [TESTSET] [--runs 20]
"""

from __future__ import annotations

import argparse
import os
import platform
import time
import warnings
from pathlib import Path

import numpy as np

from caver_cli.tasks import classify as C
from caver_cli.tasks.testset import load_testset


def sklearn_curve(train: C.Strikes, test: C.Strikes, steps: list[int], runs: int, seed: int) -> np.ndarray:
    """(steps, runs) class-balanced accuracy of a scaled MLPClassifier on the concatenated features."""
    from sklearn.exceptions import ConvergenceWarning
    from sklearn.neural_network import MLPClassifier
    from sklearn.pipeline import make_pipeline
    from sklearn.preprocessing import StandardScaler

    def features(s: C.Strikes) -> np.ndarray:
        return np.concatenate([*(s.visual[c] for c in sorted(s.visual)), s.audio.reshape(len(s), -1)], axis=1)

    x, x_test = features(train), features(test)
    out = np.zeros((len(steps), runs))
    orders = C.run_orders(len(train), runs, seed)
    for i, k in enumerate(steps):
        for r, order in enumerate(orders):
            idx = order[:k]
            model = make_pipeline(StandardScaler(), MLPClassifier(hidden_layer_sizes=(64,), random_state=r))
            with warnings.catch_warnings():
                warnings.simplefilter("ignore", ConvergenceWarning)
                model.fit(x[idx], train.labels[idx])
            out[i, r] = C.balanced_accuracy(test.labels, model.predict(x_test))
    return out


def main() -> None:
    from threadpoolctl import threadpool_limits

    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("store", nargs="?", default="runs/kitchen-curious-s0/store.h5")
    parser.add_argument("testset", nargs="?", default="runs/kitchen-testset.h5")
    parser.add_argument("--runs", type=int, default=20)
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args()
    store, testset = Path(args.store), Path(args.testset)
    if not store.exists() or not testset.exists():
        raise SystemExit(f"needs {store} and {testset}: caver explore --scene kitchen --seed 0 && "
                         "caver testset make --scene kitchen")
    print(f"machine: {platform.machine()}, {os.cpu_count()} cores, load average {os.getloadavg()[0]:.1f}")
    t0 = time.perf_counter()
    train = C.load_store(store, default_sr=44100)
    test = C.load_test(load_testset(str(testset), [])[1], sr=train.sample_rate)
    t_features = time.perf_counter() - t0
    steps = C.steps_for(len(train), None)
    print(f"{store}: {len(train)} labelled strikes, test set {len(test)} strikes, steps {steps}, {args.runs} runs; "
          f"loading + audio features {t_features:.1f} s (shared)")

    t0 = time.perf_counter()
    ours = C.learning_curve(train, test, runs=args.runs, steps=steps, seed=args.seed)
    t_ours = time.perf_counter() - t0
    with threadpool_limits(limits=1):
        t0 = time.perf_counter()
        baseline = sklearn_curve(train, test, steps, args.runs, args.seed)
        t_sklearn = time.perf_counter() - t0

    trainings = len(steps) * args.runs
    print(f"\n{'k':>5} {'audiovisual':>13} {'audio':>13} {'vision':>13} {'sklearn MLP':>13} {'random':>8}")
    for i, k in enumerate(steps):
        cells = [f"{ours.accuracy[m][i].mean():.3f}±{ours.accuracy[m][i].std():.3f}"
                 for m in ("audiovisual", "audio", "vision")]
        print(f"{k:>5} {cells[0]:>13} {cells[1]:>13} {cells[2]:>13} "
              f"{baseline[i].mean():.3f}±{baseline[i].std():.3f} {ours.random[i].mean():>8.3f}")
    print(f"\nwall time of the {args.runs}-run curve ({trainings} trainings per model):")
    print(f"  ours, 3 models (audiovisual + audio + vision): {t_ours:7.1f} s  "
          f"({t_ours / (3 * trainings) * 1000:.0f} ms per model trained)")
    print(f"  scikit-learn MLPClassifier, 1 model:          {t_sklearn:7.1f} s  "
          f"({t_sklearn / trainings * 1000:.0f} ms per model trained)")
    print(f"  ratio sklearn / ours: {t_sklearn / t_ours:.2f}x for the whole curve, "
          f"{3 * t_sklearn / t_ours:.2f}x per model trained")
    final = {m: ours.accuracy[m][-1].mean() for m in ("audiovisual", "audio", "vision")}
    print(f"  final k={steps[-1]}: ours audiovisual {final['audiovisual']:.3f}, sklearn {baseline[-1].mean():.3f} "
          f"(difference {final['audiovisual'] - baseline[-1].mean():+.3f})")
    print(f"load average at the end: {os.getloadavg()[0]:.1f} (a shared machine: times scale with it)")


if __name__ == "__main__":
    main()
