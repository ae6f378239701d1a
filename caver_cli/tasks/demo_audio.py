"""Human demonstrations rendered in the simulator: a song played by a person, a cup put down on a plate.

What makes a demonstration differ from the robot's own strikes (the paper's test sounds were played by
a person): the striker (a mallet or drumstick instead of the spring-loaded tool, struck harder and less
evenly), where it is heard (a recorder elsewhere in the room, ``DemoSettings.microphone_position``), and
the room noise (``snr_db``). Everything else is the simulator's physics: the struck points are surface
points of the parts, taken from a capture of the scene (the segmentation names the parts, the depth
gives the points), and the sound is the parts' modal response through the microphone model.

A placement is the sound of putting object A down on surface B: the contact drives both bodies, so the
surface rings as if struck by A (A's mass, A's material as the striker's tip) and A rings as if struck by
B, with the same contact speed, and the two sounds are heard together from the contact point. A's contact
is its lower rim or edge, the object tilted a little as a hand sets it down, which is what lets a cup's
wall modes ring at all.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace
from typing import TYPE_CHECKING, Any

import numpy as np

from caver_cli.errors import SceneError

if TYPE_CHECKING:
    from caver_cli.config import CaverConfig
    from caver_cli.scenes import Environment, PartSpec
    from caver_cli.tasks.songs import Instrument, Song

SAMPLE_RATE = 44_100
DEMO_MICROPHONE = (0.30, -0.60, 1.10)
"""The person's recorder: to the robot's left, nearer the table than the robot's microphone."""
DEMO_SNR_DB = 30.0
"""Its room noise: 5 dB more than the robot's microphone hears (``sim.snr_db``)."""
LEAD_IN_S = 0.5
"""Background before the first strike: the strike detector learns the room's noise from it."""
TAIL_S = 1.0
"""Recording kept after the last strike."""
EXCITATIONS = ("mallet", "drumstick", "hand", "tool")
DEFAULT_EXCITATION = {"xylophone_bar": "mallet", "drum": "drumstick"}
"""The striker a person uses on a part of each acoustic model (anything else: a knuckle, ``hand``)."""

PLACE_SPEED_M_S = 0.3
"""How fast a hand sets an object down (log-normal spread ``PLACE_SPEED_JITTER``)."""
PLACE_SPEED_JITTER = 0.3
PLACE_CONTACT_RADIUS_M = 0.004
"""Curvature radius of the rim or edge that meets the surface."""
PLACE_TILT_DEG = (5.0, 25.0)
"""The object's tilt when its rim first touches (uniform in this range)."""
PLACE_EDGE_MARGIN_M = 0.01
RECORDER_PEAK_DBFS = -6.0
"""Headroom the recorder keeps above the loudest strike (its reverberation adds a little)."""
RECORDER_ROOM_SEED_OFFSET = 1_000_003
"""Keeps the recorder's room response apart from the robot microphone's (seeded by the run's seed)."""
MIN_TOP_NORMAL_Z = 0.7
"""Struck points of an instrument are on its upper faces (a person plays the top of a bar or a head)."""


@dataclass(frozen=True)
class DemoSettings:
    """Where the demonstration is heard and how noisy the room is; everything random follows ``seed``."""

    microphone_position: tuple[float, float, float]
    snr_db: float
    seed: int
    excitation: str | None = None
    """Striker for every strike of a song (None: ``DEFAULT_EXCITATION`` by the part's acoustic model)."""
    room_seed: int | None = None
    """Seed of the recorder's room response (None: its own, ``seed + RECORDER_ROOM_SEED_OFFSET``). The
    robot's microphone of an exploration with seed S has room seed S: with its position, that is the
    demonstration heard by the robot's own microphone."""


@dataclass(frozen=True)
class Demonstration:
    """A rendered demonstration: mono float32 audio at ``SAMPLE_RATE`` and one truth row per event."""

    audio: np.ndarray
    sample_rate: int
    truth: list[dict[str, Any]]


def render_song(config: CaverConfig, env: Environment, instrument: Instrument, song: Song,
                settings: DemoSettings) -> Demonstration:
    """A person playing ``song`` on ``instrument``: one recording with every strike at its time."""
    from caver_cli.robots.sim import SimRobot
    from caver_cli.sim.acoustics import SoundSource

    if settings.excitation is not None and settings.excitation not in EXCITATIONS:
        raise SceneError(f"unknown excitation '{settings.excitation}'", f"Use one of: {', '.join(EXCITATIONS)}")
    rng = np.random.default_rng([settings.seed, 1])
    sources, truth = [], []
    with SimRobot(config, seed=settings.seed) as robot:
        robot.load_scene(env, instrument.scene_index)
        pools = _surface_points(robot, instrument)
        for time_s, label in zip(song.times_s, song.labels):
            key, hit = _draw_hit(robot.world, pools, instrument, label, rng)
            model = hit.part.part.acoustic.get("model", "")
            excitation = settings.excitation or DEFAULT_EXCITATION.get(model, "hand")
            length = song.duration_s - time_s + TAIL_S
            dry = robot.world.dry_strike(hit, _excitation(excitation), rng, length)
            sources.append(SoundSource(signal=dry, position=hit.position, onset_s=time_s))
            truth.append({"time_s": round(time_s, 6), "label": label, "object": key[0], "part": key[1],
                          "excitation": excitation, "x": round(float(hit.position[0]), 5),
                          "y": round(float(hit.position[1]), 5), "z": round(float(hit.position[2]), 5)})
    audio = _microphone(config, settings, sources).record(sources, duration_s=song.duration_s + TAIL_S, rng=rng)
    return Demonstration(audio=audio, sample_rate=SAMPLE_RATE, truth=truth)


def render_placement(config: CaverConfig, env: Environment, obj: str, on: str,
                     settings: DemoSettings) -> Demonstration:
    """A person putting ``obj`` down on ``on`` (both objects of one scene of ``env``)."""
    from caver_cli.robots.sim import SimRobot
    from caver_cli.sim.acoustics import SoundSource

    scene_index = placement_scene(env, obj, on)
    rng = np.random.default_rng([settings.seed, 2])
    with SimRobot(config, seed=settings.seed) as robot:
        robot.load_scene(env, scene_index)
        world = robot.world
        picked = min(_placed_parts(world, obj), key=lambda p: world.part_frame(p)[2, 3])  # its lowest part
        surface = max(_placed_parts(world, on), key=lambda p: world.part_frame(p)[2, 3])  # its top part
        top_local = _top_point(surface.part, rng)
        rim_local, rim_normal = _rim_contact(picked.part, rng)
        speed = PLACE_SPEED_M_S * float(np.exp(PLACE_SPEED_JITTER * rng.standard_normal()))
        frame = world.part_frame(surface)
        contact = (frame @ np.append(top_local, 1.0))[:3]
        on_surface = _body_striker(picked, speed)  # the object strikes the surface ...
        on_object = _body_striker(surface, speed)  # ... and the surface strikes the object
        length = TAIL_S
        y_surface = surface.acoustics.strike(top_local, np.array([0.0, 0.0, 1.0]), excitation=on_surface,
                                             rng=rng, duration_s=length)
        y_object = picked.acoustics.strike(rim_local, rim_normal, excitation=on_object, rng=rng,
                                           duration_s=length)
    sources = [SoundSource(signal=y_surface, position=contact, onset_s=LEAD_IN_S),
               SoundSource(signal=y_object, position=contact, onset_s=LEAD_IN_S)]
    audio = _microphone(config, settings, sources).record(sources, duration_s=LEAD_IN_S + TAIL_S, rng=rng)
    truth = [{"time_s": LEAD_IN_S, "label": obj, "object": obj, "on": on, "speed_m_s": round(speed, 4),
              "x": round(float(contact[0]), 5), "y": round(float(contact[1]), 5), "z": round(float(contact[2]), 5)}]
    return Demonstration(audio=audio, sample_rate=SAMPLE_RATE, truth=truth)


def placement_scene(env: Environment, obj: str, on: str) -> int:
    """The first scene of ``env`` holding both objects; ``obj`` must be movable."""
    for name in (obj, on):
        if name not in env.objects:
            raise SceneError(f"no object '{name}' in {env.name}", f"Objects: {', '.join(sorted(env.objects))}")
    if not env.objects[obj].movable:
        movable = sorted(n for n, o in env.objects.items() if o.movable)
        raise SceneError(f"'{obj}' cannot be picked (not movable in {env.source})",
                         f"Movable objects: {', '.join(movable) or 'none'}")
    for index, scene in enumerate(env.scenes):
        placed = {p.object for p in scene.objects}
        if {obj, on} <= placed:
            return index
    raise SceneError(f"no scene of {env.name} holds both '{obj}' and '{on}'")


# ---------------------------------------------------------------------- strikes on a song's parts
def _surface_points(robot: Any, instrument: Instrument) -> dict[tuple[str, str], np.ndarray]:
    """Upper-face surface points of every labelled part, from a capture: (object, part) -> (M, 3)."""
    from scipy.ndimage import binary_erosion

    from caver_cli.vision.pointcloud import backproject

    obs = robot.capture()
    pools = {}
    for index, key in obs.segment_labels.items():
        if key not in instrument.parts:
            continue
        mask = binary_erosion(obs.segmentation == index, iterations=1)
        points, _ = backproject(obs.depth, obs.intrinsics, obs.extrinsics, mask)
        if len(points):
            pools[key] = points
    return pools


def _draw_hit(world: Any, pools: dict[tuple[str, str], np.ndarray], instrument: Instrument, label: str,
              rng: np.random.Generator) -> tuple[tuple[str, str], Any]:
    """A random visible upper-face point of a part playing ``label``: its part key and surface hit."""
    keys = [k for k in instrument.parts_playing(label) if k in pools]
    if not keys:
        raise SceneError(f"no part playing '{label}' is visible to the camera", "Check the scene layout")
    for _ in range(50):
        key = keys[int(rng.integers(len(keys)))]
        point = pools[key][int(rng.integers(len(pools[key])))]
        hit = world.surface_near(point, 0.01)
        if (hit is not None and hit.part is not None and (hit.part.object, hit.part.part.name) == key
                and hit.normal[2] >= MIN_TOP_NORMAL_Z):
            return key, hit
    raise SceneError(f"found no upper-face point on the part playing '{label}'")


def _excitation(name: str) -> Any:
    from caver_cli.sim.acoustics import Excitation

    return {"mallet": Excitation.mallet, "drumstick": Excitation.drumstick, "hand": Excitation.hand,
            "tool": Excitation.impact_tool}[name]()


def _microphone(config: CaverConfig, settings: DemoSettings, sources: list[Any]) -> Any:
    """The demonstration's recorder. It stands elsewhere in the room than the robot's microphone, so its
    room response (the microphone's seeded reverberation tail) is another one than any exploration's of
    the same seed. Its input gain is lowered (never raised) so that the loudest direct
    sound peaks at ``RECORDER_PEAK_DBFS``, as a person sets a recorder's level for loud drums: the
    noise is in pascals too, so the SNR does not change, and nothing clips."""
    from caver_cli.sim.acoustics import Microphone

    sim = replace(config.sim, microphone_position=tuple(settings.microphone_position), snr_db=settings.snr_db)
    room = settings.seed + RECORDER_ROOM_SEED_OFFSET if settings.room_seed is None else settings.room_seed
    microphone = Microphone(sim, seed=room)
    loudest = max(float(np.max(np.abs(s.signal))) / max(float(np.linalg.norm(np.asarray(s.position) -
                                                                                microphone.position)), 0.05)
                  for s in sources)
    if loudest > 0:
        microphone.gain = min(microphone.gain, 10.0 ** (RECORDER_PEAK_DBFS / 20.0) / loudest)
    return microphone


# ---------------------------------------------------------------------- placement contact
def _placed_parts(world: Any, obj: str) -> list[Any]:
    return [p for p in world.parts.values() if p.object == obj]


def _body_striker(placed: Any, speed: float) -> Any:
    """One body of a placement as the striker of the other: its mass and material, a rounded rim."""
    from caver_cli.sim.acoustics import Excitation

    acoustics = placed.acoustics
    primitive = getattr(acoustics, "primitive", None)
    mass = primitive.mass if primitive is not None else placed.part.mass_kg
    return Excitation(name=f"placement:{placed.object}", mass_kg=float(mass), tip_radius_m=PLACE_CONTACT_RADIUS_M,
                      tip_modulus_pa=float(acoustics.material.contact_modulus), speed_m_s=speed, speed_jitter=0.0,
                      position_jitter_m=0.0)


def _top_point(part: PartSpec, rng: np.random.Generator) -> np.ndarray:
    """A random point of the part's upper face, in its own frame (inside ``PLACE_EDGE_MARGIN_M``)."""
    size = part.size
    if part.shape == "box":
        half = np.maximum(np.array(size[:2]) / 2 - PLACE_EDGE_MARGIN_M, 0.0)
        return np.array([*rng.uniform(-half, half), size[2] / 2])
    if part.shape == "cylinder":
        radius = max(size[0] - PLACE_EDGE_MARGIN_M, 0.0) * math.sqrt(rng.random())
        angle = rng.uniform(0, 2 * math.pi)
        return np.array([radius * math.cos(angle), radius * math.sin(angle), size[1] / 2])
    raise SceneError(f"part '{part.name}' ({part.shape}) has no flat top to put things on",
                     "Placement surfaces are boxes or cylinders")


def _rim_contact(part: PartSpec, rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
    """Where a tilted object first touches the surface and the object's outward normal there (own frame):
    down, and outward by the tilt."""
    tilt = math.radians(rng.uniform(*PLACE_TILT_DEG))
    angle = rng.uniform(0, 2 * math.pi)
    radial = np.array([math.cos(angle), math.sin(angle), 0.0])
    normal = math.cos(tilt) * np.array([0.0, 0.0, -1.0]) + math.sin(tilt) * radial
    size = part.size
    if part.shape == "sphere":
        return size[0] * normal, normal
    if part.shape == "cylinder":
        return np.array([size[0] * radial[0], size[0] * radial[1], -size[1] / 2]), normal
    if part.shape == "box":
        corner = np.sign(radial[:2]) * np.array(size[:2]) / 2
        return np.array([corner[0], corner[1], -size[2] / 2]), normal
    raise SceneError(f"part '{part.name}' ({part.shape}) cannot be placed", "Give it a primitive shape")
