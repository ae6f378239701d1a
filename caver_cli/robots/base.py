"""The robot adapter interface: what the exploration loop needs from any robot, real or simulated.

Shaped like the robot abstractions of robot-learning toolkits: an abstract class, a typed config
with a ``type`` name, a registry, and an entry-point group (``caver.robots``) so that an installed
package can add ``type: franka-ros`` without touching this repository. Ground truth is never part
of these types: the simulator exposes it only through :meth:`RobotAdapter.oracle`, for evaluation.
"""

from __future__ import annotations

import abc
from collections.abc import Callable
from dataclasses import dataclass, field
from importlib import metadata
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from caver_cli.errors import ConfigError, NotConnectedError

if TYPE_CHECKING:
    from caver_cli.config import CaverConfig
    from caver_cli.scenes import Environment


@dataclass(frozen=True)
class Observation:
    """One RGB-D capture of the fixed camera.

    ``extrinsics`` is camera-to-world (4x4, OpenCV convention: x right, y down, z forward).
    ``segmentation`` (optional, HxW int32, -1 = background) with ``segment_labels`` mapping each id to
    (object, part) is what a segmenter prompted with the scene's object list produces; the simulator
    provides it from its segmentation image. ``objects`` is that ground-truth object list (the paper
    prompts GroundedSAM with it).
    """

    rgb: np.ndarray
    depth: np.ndarray
    intrinsics: np.ndarray
    extrinsics: np.ndarray
    timestamp: float
    objects: tuple[str, ...] = ()
    segmentation: np.ndarray | None = None
    segment_labels: dict[int, tuple[str, str]] = field(default_factory=dict)

    @property
    def shape(self) -> tuple[int, int]:
        return self.depth.shape[0], self.depth.shape[1]


@dataclass(frozen=True)
class Recording:
    """What the microphone heard during one strike: mono float32 audio, its rate, its start time."""

    audio: np.ndarray
    sample_rate: int
    start_time: float


@dataclass(frozen=True)
class ExecutionResult:
    """The outcome of executing a joint path."""

    ok: bool
    final_q: np.ndarray
    duration_s: float
    message: str = ""


@dataclass(frozen=True)
class RobotModel:
    """The kinematic description motion planning needs, supplied by the adapter.

    ``base_pose`` is the robot base in the world frame (4x4). The tool centre point (the impact
    tool's tip) is ``tcp_offset`` (4x4) relative to the frame ``flange_frame`` of the URDF; the tool
    axis is the TCP's +z. ``tool_radius_m``/``tool_length_m`` describe the rod for collision checks.
    """

    urdf: Path
    package_dir: Path
    base_pose: np.ndarray
    arm_joints: tuple[str, ...]
    lower: np.ndarray
    upper: np.ndarray
    home_q: np.ndarray
    flange_frame: str
    tcp_offset: np.ndarray
    tool_radius_m: float
    tool_length_m: float
    gripper_q: tuple[float, ...] = ()


class RobotAdapter(abc.ABC):
    """A robot with an RGB-D camera, a microphone and the impact tool.

    Lifecycle: ``connect()`` ... ``disconnect()`` (or ``with adapter:``). Every method raises
    :class:`~caver_cli.errors.RobotError` subclasses on failure (``NotConnectedError``,
    ``MotionFault``, ``ToolFault``) so the explore loop can record a failed attempt and move on.
    """

    name: str = "robot"

    def __init__(self) -> None:
        self._connected = False

    # lifecycle ---------------------------------------------------------------------------
    def connect(self) -> None:
        """Open the connection to the robot, camera and microphone."""
        self._connect()
        self._connected = True

    def disconnect(self) -> None:
        if self._connected:
            self._disconnect()
        self._connected = False

    @property
    def connected(self) -> bool:
        return self._connected

    def __enter__(self) -> RobotAdapter:
        self.connect()
        return self

    def __exit__(self, *exc: object) -> None:
        self.disconnect()

    def _require_connected(self) -> None:
        if not self._connected:
            raise NotConnectedError(f"robot '{self.name}' is not connected", "Call connect() first")

    @abc.abstractmethod
    def _connect(self) -> None: ...

    @abc.abstractmethod
    def _disconnect(self) -> None: ...

    # scene -------------------------------------------------------------------------------
    @abc.abstractmethod
    def load_scene(self, environment: Environment, index: int) -> None:
        """Present scene ``index`` of ``environment`` (the simulator swaps objects; a real robot
        asks its operator to arrange them)."""

    # sensing and acting --------------------------------------------------------------------
    @property
    @abc.abstractmethod
    def model(self) -> RobotModel:
        """Kinematics and tool geometry for motion planning."""

    @abc.abstractmethod
    def capture(self) -> Observation:
        """One RGB-D capture of the fixed camera."""

    @abc.abstractmethod
    def joint_positions(self) -> np.ndarray:
        """Current arm joint angles (rad)."""

    @abc.abstractmethod
    def execute(self, path: np.ndarray) -> ExecutionResult:
        """Follow a joint path (K x n_joints, rad); raises MotionFault when the arm cannot."""

    @abc.abstractmethod
    def strike(self, duration_s: float | None = None) -> Recording:
        """Fire the impact tool along its axis from the current pose and record the microphone."""

    @abc.abstractmethod
    def listen(self, duration_s: float) -> Recording:
        """Record the microphone without striking (the noise floor for calibration)."""

    @abc.abstractmethod
    def home(self) -> None:
        """Move to the home configuration."""

    # reproducibility ---------------------------------------------------------------------
    def state(self) -> dict[str, Any]:
        """What the adapter needs to continue its random streams after a resume (JSON-able)."""
        return {}

    def restore(self, state: dict[str, Any]) -> None:  # noqa: B027 - optional for adapters without randomness
        """Continue from a :meth:`state` saved by an earlier run."""

    # evaluation only -----------------------------------------------------------------------
    @property
    def has_oracle(self) -> bool:
        """Whether :meth:`oracle` gives ground truth: true for an adapter that overrides it (a
        simulator); a real robot's materials come from a person (``caver classify label-sheet``)."""
        return type(self).oracle is not RobotAdapter.oracle

    def oracle(self) -> Any | None:
        """Ground truth for evaluation and test sets (simulators only; real robots return None)."""
        return None


AdapterFactory = Callable[["CaverConfig", int], RobotAdapter]
_REGISTRY: dict[str, str | AdapterFactory] = {"sim": "caver_cli.robots.sim:SimRobot"}


def register_adapter(type_name: str, factory: str | AdapterFactory) -> None:
    """Register an adapter class (or ``module:Class`` path) under a config ``type`` name."""
    _REGISTRY[type_name] = factory


def adapter_types() -> list[str]:
    """Every known adapter type: built in, registered, and installed entry points."""
    names = set(_REGISTRY)
    names.update(ep.name for ep in metadata.entry_points(group="caver.robots"))
    return sorted(names)


def make_adapter(config: CaverConfig, seed: int) -> RobotAdapter:
    """The adapter that ``robot.type`` names, built from the whole config and seed (not yet connected)."""
    type_name = config.robot.type
    factory = _REGISTRY.get(type_name)
    if factory is None:
        eps = {ep.name: ep for ep in metadata.entry_points(group="caver.robots")}
        if type_name not in eps:
            raise ConfigError(f"unknown robot type '{type_name}'",
                              f"Known types: {', '.join(adapter_types())}; install the package that provides it")
        factory = eps[type_name].load()
    if isinstance(factory, str):
        module, _, attr = factory.partition(":")
        factory = getattr(__import__(module, fromlist=[attr]), attr)
    return factory(config, seed)
