"""The figures of ``caver classify curve``: the paper's Figure 5 and the final confusion matrices."""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from caver_cli.tasks.classify import CLASSES

if TYPE_CHECKING:
    from caver_cli.tasks.classify import StoreCurve

_STYLE = {"audiovisual": ("CAVER audiovisual", "tab:red"), "audio": ("audio-only", "tab:blue"),
          "vision": ("vision-only", "tab:green"), "random": ("random", "0.45")}


def plot_curves(summary: list[dict[str, Any]], out: Path) -> Path:
    """Figure 5 of the paper: one panel per environment, class-balanced accuracy against the number of
    samples for audiovisual, audio, vision and the random baseline, with +-1 std bands over runs."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    envs = sorted({r["environment"] for r in summary})
    fig, axes = plt.subplots(1, len(envs), figsize=(4.4 * len(envs), 3.4), squeeze=False)
    for ax, env in zip(axes[0], envs):
        rows = [r for r in summary if r["environment"] == env]
        k = np.array([r["k"] for r in rows])
        for kind, (label, colour) in _STYLE.items():
            mean = np.array([r[kind]["mean"] for r in rows])
            std = np.array([r[kind]["std"] for r in rows])
            ax.plot(k, mean, color=colour, label=label, linewidth=1.6, linestyle="--" if kind == "random" else "-",
                    marker="o", markersize=2.5)
            ax.fill_between(k, np.clip(mean - std, 0, 1), np.clip(mean + std, 0, 1), color=colour, alpha=0.15,
                            linewidth=0)
        ax.set_title(f"{env} ({rows[0]['runs']} runs)")
        ax.set_xlabel("interaction points sampled")
        ax.set_ylabel("class-balanced accuracy")
        ax.set_ylim(0, 1.02)
        ax.grid(alpha=0.3)
        ax.legend(fontsize=7, loc="lower right")
    fig.tight_layout()
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out, dpi=150)
    plt.close(fig)
    return out


def plot_confusion(curves: list[StoreCurve], out: Path) -> Path:
    """Row-normalised confusion matrices (true class rows) of the audiovisual model at the final k,
    summed over runs and the stores of each environment: one panel per environment."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    envs = sorted({c.environment for c in curves})
    fig, axes = plt.subplots(1, len(envs), figsize=(4.2 * len(envs), 3.8), squeeze=False)
    for ax, env in zip(axes[0], envs):
        counts = sum(c.confusion for c in curves if c.environment == env)
        present = np.flatnonzero(counts.sum(axis=1) + counts.sum(axis=0))
        block = counts[np.ix_(present, present)].astype(float)
        rates = block / np.maximum(block.sum(axis=1, keepdims=True), 1)
        ax.imshow(rates, vmin=0, vmax=1, cmap="Blues")
        names = [CLASSES[i] for i in present]
        ax.set_xticks(range(len(names)), names, rotation=45, ha="right", fontsize=8)
        ax.set_yticks(range(len(names)), names, fontsize=8)
        for (i, j), value in np.ndenumerate(rates):
            ax.text(j, i, f"{value:.2f}", ha="center", va="center", fontsize=7,
                    color="white" if value > 0.6 else "black")
        final = max(c.steps[-1] for c in curves if c.environment == env)
        ax.set_title(f"{env}: audiovisual, k={final}")
        ax.set_xlabel("predicted")
        ax.set_ylabel("true")
    fig.tight_layout()
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out, dpi=150)
    plt.close(fig)
    return out
