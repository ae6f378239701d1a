"""The typed run configuration: ``configs/default.yaml``, a user's ``--config`` file, ``--set`` overrides.

``configs/default.yaml`` is the single source of every default (the dataclasses below carry no
defaults of their own), so the file a user reads is the truth. A run's full resolved config is
written into its store, which is what makes a run reproducible from its config and seed.
"""

from __future__ import annotations

import math
import os
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Literal

from caver_cli.errors import ConfigError
from caver_cli.typed import build, to_plain

REPO_ROOT = Path(__file__).resolve().parent.parent


def config_dir() -> Path:
    """Where ``default.yaml``, ``materials.yaml`` and ``scenes/`` live (``CAVER_CONFIG_DIR`` overrides)."""
    path = Path(os.environ.get("CAVER_CONFIG_DIR", REPO_ROOT / "configs"))
    if not (path / "default.yaml").is_file():
        raise ConfigError(f"no default.yaml in the config directory {path}",
                          "Set CAVER_CONFIG_DIR to the repository's configs/ folder")
    return path


@dataclass(frozen=True)
class AudioConfig:
    """Impact detection, clipping and the paper's MCEP/MCD settings (section 4)."""

    sample_rate: int
    pre_peak_s: float
    post_peak_s: float
    mcep_sample_rate: int
    frame_period_ms: float
    fft_size: int
    mcep_order: int
    mcep_alpha: float
    mcd_include_c0: bool
    noise_floor_dbfs: float | None
    threshold_db: float
    min_strike_separation_s: float
    calibration: str | None


@dataclass(frozen=True)
class VisionConfig:
    """Point clouds, candidates and the five-component visual feature f(x) (paper eq. 1).

    Meanings and units of every key: the comments in ``configs/default.yaml``.
    """

    backbone: Literal["mobilenet_v2", "resnet18", "resnet50", "random"]
    weights: str | None
    device: Literal["cpu", "cuda"]
    threads: int
    input_size: int
    dense_size: int
    patch_input_size: int
    patch_size_m: float
    crop_margin: float
    candidates_per_object: int
    edge_margin_px: int
    max_view_angle_deg: float
    voxel_size_m: float
    normal_radius_m: float
    normal_max_nn: int
    table_plane_distance_m: float
    table_max_tilt_deg: float
    table_ransac_iterations: int
    segmenter: Literal["sim", "masks"]
    mask_dir: str | None
    mask_max_rgb_difference: float


@dataclass(frozen=True)
class MemoryConfig:
    """The KNN audiovisual memory: distance weights (eq. 2), normalisation, retrieval, search backend."""

    weights: str | None
    normalisation: Literal["median", "none"]
    k: int
    weighting: Literal["uniform", "distance"]
    backend: Literal["numpy", "faiss"]
    faiss_index: str
    faiss_rerank: int


@dataclass(frozen=True)
class ExplorationConfig:
    """The exploration loop (section 3.3 and 4.1)."""

    strategy: str
    budget_per_scene: int
    max_attempts_per_sample: int
    annotate: Literal["oracle", "none"]


@dataclass(frozen=True)
class MotionConfig:
    """Impact poses, IK, the collision map and RRT planning (section 4)."""

    standoff_m: float
    rolls: int
    max_normal_angle_deg: float
    max_tilt_towards_robot_deg: float
    max_back_heading_deg: float
    ik_seeds: int
    ik_tolerance_m: float
    ik_tolerance_rad: float
    ik_max_iterations: int
    planner: Literal["RRTConnect", "RRT"]
    time_limit_s: float
    validity_resolution: float
    simplify_time_s: float
    octree_resolution_m: float
    padding_m: float
    self_padding_m: float
    clear_radius_m: float
    approach_m: float
    path_check_step_rad: float
    table_lower: tuple[float, float, float]
    table_upper: tuple[float, float, float]
    table_margin_m: float
    self_filter_m: float
    occlusion_fill_m: float


@dataclass(frozen=True)
class FaultConfig:
    """Probabilities of injected faults, so reliability tests can exercise the loop."""

    motion: float
    missed_strike: float
    mic_dropout: float


@dataclass(frozen=True)
class RobotConfig:
    """Which adapter runs the robot (``type``) and the adapter's own options."""

    type: str
    options: dict[str, Any]
    faults: FaultConfig


@dataclass(frozen=True)
class CameraConfig:
    """The fixed RGB-D camera looking at the table."""

    width: int
    height: int
    fov_deg: float
    position: tuple[float, float, float]
    target: tuple[float, float, float]
    up: tuple[float, float, float]
    near_m: float
    far_m: float
    depth_noise_m: float


@dataclass(frozen=True)
class SimConfig:
    """The simulated world's ears and physics: microphone, room, noise, tool."""

    microphone_position: tuple[float, float, float]
    microphone_directivity: float
    snr_db: float
    room_rt60_s: float
    room_volume_m3: float
    distractor_rate_hz: float
    recording_s: float
    tool_stroke_m: float


@dataclass(frozen=True)
class StoreConfig:
    """The HDF5 sample store."""

    initial_capacity: int
    fsync: bool


@dataclass(frozen=True)
class FitWeightsConfig:
    """``caver fit-weights``: pairs, split and the rendering of a data set's objects (paper section 3.2)."""

    pairs: int
    within_object_fraction: float
    split: Literal["objects", "samples"]
    folds: int
    views: int
    points_per_view: int
    max_object_size_m: float
    mesh_up_axis: Literal["z", "y"]
    depth_tolerance_m: float
    render_s: float
    contact_tolerance_m: float


@dataclass(frozen=True)
class CaverConfig:
    """The whole run configuration, one field per section of ``default.yaml``."""

    audio: AudioConfig
    vision: VisionConfig
    memory: MemoryConfig
    exploration: ExplorationConfig
    motion: MotionConfig
    robot: RobotConfig
    camera: CameraConfig
    sim: SimConfig
    store: StoreConfig
    fit_weights: FitWeightsConfig

    def to_dict(self) -> dict[str, Any]:
        """Plain data, as written into a store."""
        return to_plain(self)


def read_yaml(path: Path, *, error: type[Exception] = ConfigError) -> Any:
    """Parse a YAML file, turning a missing file or a syntax error into one clear line."""
    import yaml

    path = Path(path)
    if path.is_dir():
        raise error(f"{path} is a folder, not a YAML file", "Pass the .yaml file inside it")
    if not path.is_file():
        raise error(f"file not found: {path}", "Check the path")
    try:
        return yaml.safe_load(path.read_text(encoding="utf-8"))
    except yaml.YAMLError as exc:
        mark = getattr(exc, "problem_mark", None)
        where = f" at line {mark.line + 1}" if mark else ""
        raise error(f"{path}: invalid YAML{where}: {getattr(exc, 'problem', exc)}",
                    "Fix the syntax") from exc
    except UnicodeDecodeError as exc:
        raise error(f"{path}: not a UTF-8 text file", "Pass a YAML file") from exc


def deep_merge(base: dict[str, Any], top: dict[str, Any]) -> dict[str, Any]:
    """``top`` over ``base``: mappings merge key by key, anything else replaces."""
    out = dict(base)
    for key, value in top.items():
        if isinstance(value, dict) and isinstance(out.get(key), dict):
            out[key] = deep_merge(out[key], value)
        else:
            out[key] = value
    return out


def parse_override(text: str) -> tuple[list[str], Any]:
    """``section.key=value`` -> (path, value); the value is parsed as YAML (numbers, lists, null)."""
    import yaml

    if "=" not in text:
        raise ConfigError(f"--set '{text}' is not of the form section.key=value",
                          "Example: --set vision.candidates_per_object=60")
    key, _, raw = text.partition("=")
    path = [p for p in key.strip().split(".") if p]
    if len(path) < 2:
        raise ConfigError(f"--set '{text}' must name a section and a key",
                          "Example: --set audio.threshold_db=15")
    try:
        value = yaml.safe_load(raw) if raw.strip() else ""
    except yaml.YAMLError as exc:
        raise ConfigError(f"--set '{text}': value is not valid YAML", "Quote it") from exc
    return path, value


def apply_override(data: dict[str, Any], path: list[str], value: Any, text: str) -> None:
    """Set one dotted key in raw config data; the key must already exist (typos are errors)."""
    node = data
    for i, part in enumerate(path[:-1]):
        child = node.get(part) if isinstance(node, dict) else None
        if not isinstance(child, dict):
            raise ConfigError(f"--set '{text}': unknown key '{'.'.join(path[:i + 1])}'",
                              "See configs/default.yaml for the keys")
        node = child
    # robot.options is free-form (the adapter validates it); everything else must exist already
    if path[-1] not in node and path[:2] != ["robot", "options"]:
        raise ConfigError(f"--set '{text}': unknown key '{'.'.join(path)}'",
                          f"Valid keys under '{'.'.join(path[:-1])}': {', '.join(sorted(node))}")
    node[path[-1]] = value


def load_config(path: str | Path | None = None, overrides: list[str] | tuple[str, ...] = ()) -> CaverConfig:
    """The default config, with a user's file merged over it, then ``--set`` overrides."""
    default_path = config_dir() / "default.yaml"
    data = read_yaml(default_path) or {}
    source = str(default_path)
    if path is not None:
        user = read_yaml(Path(path))
        if user is not None and not isinstance(user, dict):
            raise ConfigError(f"{path}: a config file must be a mapping of sections",
                              "See configs/default.yaml")
        _check_known(user or {}, data, str(path))
        data = deep_merge(data, user or {})
        source = str(path)
    for text in overrides:
        key_path, value = parse_override(text)
        apply_override(data, key_path, value, text)
        source = "--set"
    config = build(CaverConfig, data, where="", source=source)
    _check_ranges(config, source)
    return config


POSITIVE_KEYS = ("audio.sample_rate", "audio.mcep_sample_rate", "audio.frame_period_ms", "audio.fft_size",
                 "audio.mcep_order", "audio.post_peak_s", "vision.input_size",
                 "vision.dense_size", "vision.patch_input_size", "vision.patch_size_m",
                 "vision.candidates_per_object", "vision.voxel_size_m", "exploration.budget_per_scene",
                 "camera.width", "camera.height", "camera.fov_deg", "sim.recording_s", "store.initial_capacity",
                 "fit_weights.pairs", "fit_weights.folds", "fit_weights.views", "fit_weights.points_per_view")
"""Keys whose value must be above zero (a rate, a size, a count): the type alone does not say so."""

RANGES: dict[str, tuple[float, float, str]] = {
    "audio.pre_peak_s": (0.0, math.inf, "at least 0"),
    "audio.mcep_alpha": (-0.999, 0.999, "between -1 and 1 (an all-pass constant)"),
    "robot.faults.motion": (0.0, 1.0, "a probability, 0 to 1"),
    "robot.faults.missed_strike": (0.0, 1.0, "a probability, 0 to 1"),
    "robot.faults.mic_dropout": (0.0, 1.0, "a probability, 0 to 1"),
}
"""Other keys with a range, inclusive: (low, high, how to say it)."""


def with_recorded_perception(config: CaverConfig, recorded: dict[str, Any], *, source: str) -> CaverConfig:
    """``config`` with a store's recorded audio and vision sections: whatever is described from a store's
    captures or compared with its samples (candidate points, heard strikes, the look of a new strike)
    must be described exactly as its samples were (same backbone, clip window, MCEP). Where the encoder
    runs (``vision.device``, ``vision.threads``) stays this machine's, and so does where the backbone's
    weights file lies when this machine's config names one (``--set vision.weights=FILE``): the store's
    path may be another machine's."""
    from dataclasses import replace

    from caver_cli.errors import CaverError, IncompatibleStoreError

    try:
        audio = build(AudioConfig, recorded["audio"], where="audio", source=source)
        vision = build(VisionConfig, recorded["vision"], where="vision", source=source)
    except (KeyError, CaverError) as exc:
        raise IncompatibleStoreError(f"{source}: its recorded audio/vision settings cannot be read ({exc})",
                                     "Use a store made by this version of caver explore") from exc
    vision = replace(vision, device=config.vision.device, threads=config.vision.threads,
                     weights=config.vision.weights if config.vision.weights is not None else vision.weights)
    return replace(config, audio=replace(audio, calibration=None), vision=vision)


def _check_ranges(config: CaverConfig, source: str) -> None:
    limits = {**{key: (math.nextafter(0.0, 1.0), math.inf, "above zero") for key in POSITIVE_KEYS}, **RANGES}
    for key, (low, high, wanted) in limits.items():
        value = config
        for part in key.split("."):
            value = getattr(value, part)
        if not low <= value <= high:
            raise ConfigError(f"{source}: '{key}' must be {wanted}, got {value!r}",
                              "Correct it (its meaning: the comment in configs/default.yaml)")


def config_from_dict(data: dict[str, Any], source: str = "store") -> CaverConfig:
    """Rebuild a config recorded in a store."""
    return build(CaverConfig, data, where="", source=source)


def _check_known(user: dict[str, Any], default: dict[str, Any], source: str, where: str = "") -> None:
    """Name the first key of a user file that the default config does not have."""
    for key, value in user.items():
        full = f"{where}.{key}" if where else key
        if key not in default:
            if where == "robot.options":
                continue
            raise ConfigError(f"{source}: unknown key '{full}'",
                              f"Valid keys: {', '.join(sorted(default))}")
        if isinstance(value, dict) and isinstance(default[key], dict):
            _check_known(value, default[key], source, full)
