"""The simulated robot (``robot.type: sim``): the pybullet world behind the RobotAdapter interface.

It behaves like the paper's hardware: a fixed RGB-D camera with depth noise, an arm that follows
joint paths (and stops on contact), a spring-loaded tool whose strike drives the rod along its axis
until it meets a surface, and a microphone near the camera. Randomness (depth noise, strike
variation, room noise, injected faults) comes from counter-based streams keyed by the run's seed,
so :meth:`state`/:meth:`restore` let a resumed run continue exactly where it stopped.
"""

from __future__ import annotations

import time
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np

from caver_cli.errors import MotionFault, ToolFault
from caver_cli.robots.base import ExecutionResult, Observation, Recording, RobotAdapter, RobotModel
from caver_cli.typed import build

if TYPE_CHECKING:
    from caver_cli.config import CaverConfig
    from caver_cli.scenes import Environment
    from caver_cli.sim.oracle import SimOracle
    from caver_cli.sim.world import SimWorld

_STREAMS = {"depth": 1, "strike": 2, "faults": 3, "listen": 4}
#: the tool fires this long after the microphone window opens (the detector needs some background first)
STRIKE_ONSET_S = 0.1


@dataclass(frozen=True)
class SimOptions:
    """``robot.options`` of the simulated robot (all optional)."""

    check_collisions: bool = True  # stop with a MotionFault when the arm touches anything
    joint_speed_rad_s: float = 1.0  # for the simulated duration of a motion
    render_scale: int = 1  # render at this multiple of the camera resolution (calibration uses more)


class SimRobot(RobotAdapter):
    """The Franka Panda with the impact tool in pybullet."""

    name = "sim"

    def __init__(self, config: CaverConfig, seed: int = 0) -> None:
        super().__init__()
        self.config = config
        self.seed = int(seed)
        self.options = build(SimOptions, config.robot.options, where="robot.options", source="config")
        self.world: SimWorld | None = None
        self._counters = dict.fromkeys(_STREAMS, 0)
        self._model: RobotModel | None = None
        self._last_contact: Any = None  # ground truth of the last strike: for the oracle only

    # lifecycle ---------------------------------------------------------------------------
    def _connect(self) -> None:
        from caver_cli.sim.acoustics import Microphone
        from caver_cli.sim.world import SimWorld

        self.world = SimWorld(self.config)
        self.world.connect()
        self.microphone = Microphone(self.config.sim, seed=self.seed)

    def _disconnect(self) -> None:
        if self.world is not None:
            self.world.disconnect()
            self.world = None

    def _rng(self, stream: str) -> np.random.Generator:
        """A fresh generator for the next event of ``stream`` (seed, stream, event number)."""
        self._counters[stream] += 1
        return np.random.default_rng([self.seed, _STREAMS[stream], self._counters[stream]])

    def state(self) -> dict[str, Any]:
        return {"counters": dict(self._counters)}

    def restore(self, state: dict[str, Any]) -> None:
        self._counters.update({k: int(v) for k, v in state.get("counters", {}).items() if k in _STREAMS})

    # scene -------------------------------------------------------------------------------
    def load_scene(self, environment: Environment, index: int) -> None:
        self._require_connected()
        self.world.load_scene(environment, index)
        self.home()

    @property
    def model(self) -> RobotModel:
        if self._model is None:
            from caver_cli.robots.panda import panda_model
            from caver_cli.sim.world import robot_base_pose

            self._model = panda_model(robot_base_pose())
        return self._model

    # sensing -----------------------------------------------------------------------------
    def capture(self) -> Observation:
        self._require_connected()
        scale = self.options.render_scale
        rgb, depth, seg, labels = self.world.render(scale=scale)
        noise = self.config.camera.depth_noise_m
        if noise > 0:
            rng = self._rng("depth")
            valid = depth > 0
            depth = depth + (rng.normal(0.0, 1.0, depth.shape) * noise * depth**2 * valid).astype(np.float32)
        return Observation(rgb=rgb, depth=depth, intrinsics=self.world.camera.intrinsics_at(scale),
                           extrinsics=self.world.camera.extrinsics.copy(), timestamp=time.time(),
                           objects=tuple(self.world.scene_objects), segmentation=seg, segment_labels=labels)

    def joint_positions(self) -> np.ndarray:
        self._require_connected()
        return self.world.arm_q()

    # acting ------------------------------------------------------------------------------
    def execute(self, path: np.ndarray) -> ExecutionResult:
        """Follow the path waypoint by waypoint; stop with a MotionFault on contact or injected fault."""
        self._require_connected()
        path = np.atleast_2d(np.asarray(path, float))
        rng = self._rng("faults")
        stop_at = len(path)
        if rng.random() < self.config.robot.faults.motion:
            stop_at = int(rng.integers(1, max(len(path), 2)))
        for i, q in enumerate(path[:stop_at]):
            self.world.set_arm(q)
            if self.options.check_collisions:
                touching = self.world.robot_contacts()
                if touching:
                    previous = path[max(i - 1, 0)]
                    self.world.set_arm(previous)
                    raise MotionFault(f"arm stopped on contact with {', '.join(touching)} at waypoint {i}")
        if stop_at < len(path):
            raise MotionFault(f"injected motion fault at waypoint {stop_at} of {len(path)}")
        travelled = float(np.abs(np.diff(path, axis=0)).max(axis=1).sum()) if len(path) > 1 else 0.0
        return ExecutionResult(ok=True, final_q=self.world.arm_q(),
                               duration_s=travelled / self.options.joint_speed_rad_s)

    def strike(self, duration_s: float | None = None) -> Recording:
        """Drive the rod along the tool axis; the sound is that of whatever it meets within its stroke."""
        self._require_connected()
        from caver_cli.sim.acoustics import Excitation, SoundSource

        duration = duration_s or self.config.sim.recording_s
        faults = self._rng("faults")
        rng = self._rng("strike")
        if faults.random() < self.config.robot.faults.mic_dropout:
            raise ToolFault("microphone dropout: no samples arrived")
        sources = []
        self._last_contact = None
        if faults.random() >= self.config.robot.faults.missed_strike:
            hit = self.world.cast_tool_ray(self.config.sim.tool_stroke_m + self.config.motion.standoff_m)
            self._last_contact = hit
            if hit is not None and hit.part is not None:
                sources.append(self._sound_of(hit, Excitation.impact_tool(), rng, SoundSource, duration))
        audio = self.microphone.record(sources, duration_s=duration, rng=rng)
        return Recording(audio=audio.astype(np.float32), sample_rate=44100, start_time=time.time())

    def _sound_of(self, hit: Any, excitation: Any, rng: np.random.Generator, source_type: Any,
                  duration_s: float | None = None) -> Any:
        """The sound source a strike at ``hit`` makes, starting ``STRIKE_ONSET_S`` into the recording."""
        length = (duration_s or self.config.sim.recording_s) - STRIKE_ONSET_S
        dry = self.world.dry_strike(hit, excitation, rng, length)
        return source_type(signal=dry, position=hit.position, onset_s=STRIKE_ONSET_S)

    def listen(self, duration_s: float) -> Recording:
        self._require_connected()
        audio = self.microphone.record([], duration_s=duration_s, rng=self._rng("listen"))
        return Recording(audio=audio.astype(np.float32), sample_rate=44100, start_time=time.time())

    def home(self) -> None:
        self._require_connected()
        self.world.set_arm(self.model.home_q)

    # evaluation only -----------------------------------------------------------------------
    def oracle(self) -> SimOracle:
        from caver_cli.sim.oracle import SimOracle

        self._require_connected()
        return SimOracle(self)
