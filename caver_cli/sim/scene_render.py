"""Render a scene's camera view with object names: how a user checks a scene file they wrote."""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

if TYPE_CHECKING:
    from caver_cli.config import CaverConfig


def render_scene_png(config: CaverConfig, environment: str | Path, index: int, out: Path) -> dict:
    """Write the camera view of scene ``index`` with each object's name at its mask centre."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from caver_cli.robots.sim import SimRobot
    from caver_cli.scenes import load_environment

    env = load_environment(environment)
    if not 0 <= index < len(env.scenes):
        from caver_cli.errors import SceneError

        raise SceneError(f"{env.name} has scenes 0..{len(env.scenes) - 1}, not {index}", "Pick another --index")
    with SimRobot(config, seed=0) as robot:
        robot.load_scene(env, index)
        obs = robot.capture()
    fig, ax = plt.subplots(figsize=(obs.rgb.shape[1] / 80, obs.rgb.shape[0] / 80), dpi=160)
    ax.imshow(obs.rgb)
    visible = {}
    for name in obs.objects:
        ids = [i for i, (o, _) in obs.segment_labels.items() if o == name]
        mask = np.isin(obs.segmentation, ids)
        visible[name] = int(mask.sum())
        if mask.any():
            v, u = np.nonzero(mask)
            ax.text(u.mean(), v.mean(), name, fontsize=5, ha="center", va="center", color="white",
                    bbox={"facecolor": "black", "alpha": 0.6, "pad": 1, "linewidth": 0})
    ax.set_title(f"{env.name} / {env.scene(index).name}", fontsize=7)
    ax.axis("off")
    fig.tight_layout()
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out)
    plt.close(fig)
    return {"environment": env.name, "scene": env.scene(index).name, "index": index, "png": str(out),
            "visible_pixels": visible}
