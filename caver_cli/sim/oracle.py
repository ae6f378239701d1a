"""The simulator's ground truth, for evaluation, test sets and annotation only.

The exploration policy, the memory and the audio code never see this: they get observations and
recordings. Test-set generation and evaluation ask the oracle what really is at a point (object,
part, material, pitch or drum name) and what a strike there would sound like, the way the paper's
authors curated test sets and annotated materials by hand.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

if TYPE_CHECKING:
    from caver_cli.robots.sim import SimRobot


@dataclass(frozen=True)
class OracleLabel:
    """What is at a surface point: names, material (its library name and its class) and label."""

    object: str
    part: str
    material: str
    material_class: str
    label: str
    point: np.ndarray
    normal: np.ndarray


class SimOracle:
    """Ground-truth queries on a connected :class:`~caver_cli.robots.sim.SimRobot`."""

    def __init__(self, robot: SimRobot) -> None:
        self._robot = robot
        self._world = robot.world

    def label_at(self, point: np.ndarray, radius: float = 0.01) -> OracleLabel | None:
        """The part whose surface is nearest to ``point`` (within ``radius`` m), or None."""
        hit = self._world.surface_near(np.asarray(point, float), radius)
        if hit is None or hit.part is None:
            return None
        return self._label(hit)

    def _label(self, hit) -> OracleLabel:
        material = self._world.materials[hit.part.part.material]
        return OracleLabel(object=hit.part.object, part=hit.part.part.name, material=material.name,
                           material_class=material.category, label=hit.part.part.label,
                           point=hit.position, normal=hit.normal)

    def last_strike(self) -> OracleLabel | None:
        """What the last ``strike()`` really hit (None: nothing within the stroke, or a missed strike)."""
        hit = self._robot._last_contact
        if hit is None or hit.part is None:
            return None
        return self._label(hit)

    def camera_extrinsics(self) -> np.ndarray:
        """The camera's true pose (camera-to-world), for checking calibration."""
        return self._world.camera.extrinsics.copy()

    def strike_sound(self, point: np.ndarray, *, excitation: str = "tool", seed: int = 0,
                     microphone_position: tuple[float, float, float] | None = None,
                     snr_db: float | None = None, duration_s: float | None = None) -> np.ndarray | None:
        """The recording a strike at ``point`` would make (None when no part is there).

        ``excitation`` is ``tool`` (the robot's impact tool), ``mallet`` or ``hand`` (a person's
        demonstration); the microphone may be moved and the SNR changed for demonstrations.
        """
        from dataclasses import replace

        from caver_cli.sim.acoustics import Excitation, Microphone, SoundSource

        hit = self._world.surface_near(np.asarray(point, float), 0.01)
        if hit is None or hit.part is None:
            return None
        exc = {"tool": Excitation.impact_tool, "mallet": Excitation.mallet,
               "hand": Excitation.hand}[excitation]
        rng = np.random.default_rng(seed)
        sim_cfg = self._robot.config.sim
        if microphone_position is not None or snr_db is not None:
            sim_cfg = replace(sim_cfg, microphone_position=microphone_position or sim_cfg.microphone_position,
                              snr_db=sim_cfg.snr_db if snr_db is None else snr_db)
        duration = duration_s or sim_cfg.recording_s
        source = self._robot._sound_of(hit, exc(), rng, SoundSource, duration)
        microphone = Microphone(sim_cfg, seed=self._robot.seed)
        return microphone.record([source], duration_s=duration, rng=rng)
