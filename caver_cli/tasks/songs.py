"""Songs for the music imitation task (paper section 4.3): a sequence of strikes, each a time and a label.

A label is what the instrument's part is called in its scene file: a xylophone bar's pitch (``E5``) or a
drum's name (``snare``). Songs come from three sources:

* ``parse_notes("E D C D E E E", labels, tempo_bpm=...)``: one strike per beat; ``-`` (or ``.``) is a
  beat's rest. A pitch without an octave (``E``) means octave 5 (the xylophone's C5..B5; C6 is written
  out); drum names are matched case-insensitively.
* Truth CSV files (``read_truth`` / ``write_truth``): a header with at least ``time_s`` and ``label``; what
  ``caver demo-audio song`` writes beside its wav and what ``caver imitate --truth`` scores against.
* MIDI files (``read_midi``, through ``pretty_midi``): pitched notes by name (whole octaves shifted when the
  melody lies outside the instrument but fits it once shifted), General MIDI percussion by drum
  (``GM_DRUMS``). One strike at a time: notes that start together are refused, because strikes closer
  than the detector's separation merge into one (a chord cannot be told apart by onset).
"""

from __future__ import annotations

import csv
import re
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING

from caver_cli.errors import DatasetError, SceneError

if TYPE_CHECKING:
    from caver_cli.scenes import Environment

DEFAULT_OCTAVE = 5
REST_TOKENS = ("-", ".")
TRUTH_COLUMNS = ("time_s", "label")
SIMULTANEOUS_S = 0.05
"""Notes starting closer than this count as one chord (the detector's ``min_strike_separation_s``)."""

GM_DRUMS: dict[int, str] = {
    35: "kick", 36: "kick", 38: "snare", 40: "snare",
    48: "tom-high", 50: "tom-high", 45: "tom-low", 47: "tom-low", 41: "floor-tom", 43: "floor-tom",
    42: "hihat", 44: "hihat", 46: "hihat", 49: "cymbal", 51: "cymbal", 57: "cymbal", 59: "cymbal",
}
"""General MIDI percussion key -> drum name of the kit presets (``caver_cli.sim.instruments.DRUMS``)."""

_PITCH = re.compile(r"^([A-Ga-g])([#b]?)(-?\d)?$")


@dataclass(frozen=True)
class Instrument:
    """An instrument of an environment: the scene it stands in and what its labelled parts play.

    ``parts`` maps (object, part) to the part's label (``E5``, ``snare``); parts without a label (a
    xylophone's frame, a drum's shell) play no note and are not among them.
    """

    name: str
    scene_index: int
    scene: str
    parts: dict[tuple[str, str], str]

    @property
    def labels(self) -> tuple[str, ...]:
        """Every label once, in scene-file order."""
        return tuple(dict.fromkeys(self.parts.values()))

    def parts_playing(self, label: str) -> list[tuple[str, str]]:
        return [key for key, value in self.parts.items() if value == label]


def find_instrument(env: Environment, name: str) -> Instrument:
    """The instrument ``name``: a scene of ``env`` (``xylophone``, ``drums``) or an object in one."""
    for index, scene in enumerate(env.scenes):
        placed = [p.object for p in scene.objects]
        if name == scene.name or name in placed:
            objects = [name] if name in placed else placed
            parts = {(o, part.name): part.label for o in objects for part in env.objects[o].parts if part.label}
            if not parts:
                raise SceneError(f"{env.source}: '{name}' has no labelled parts to play",
                                 "Give the keys or drums a 'label' in the scene file")
            return Instrument(name=name, scene_index=index, scene=scene.name, parts=parts)
    choices = [s.name for s in env.scenes if any(p.label for o in s.objects for p in env.objects[o.object].parts)]
    raise SceneError(f"no instrument '{name}' in {env.name}", f"Instruments: {', '.join(choices) or 'none'}")


@dataclass(frozen=True)
class Song:
    """Strikes in time order: ``times_s[i]`` (seconds from the recording's start) and ``labels[i]``."""

    times_s: tuple[float, ...]
    labels: tuple[str, ...]
    name: str = ""

    def __post_init__(self) -> None:
        if len(self.times_s) != len(self.labels):
            raise ValueError("a song needs one label per strike time")
        if any(b < a for a, b in zip(self.times_s, self.times_s[1:])):
            raise ValueError("strike times must be in order")

    def __len__(self) -> int:
        return len(self.labels)

    @property
    def duration_s(self) -> float:
        return self.times_s[-1] if self.times_s else 0.0


def resolve_label(token: str, labels: Sequence[str]) -> str | None:
    """The instrument label ``token`` names (exact, case-insensitive, or a pitch without octave), or None."""
    by_lower = {label.lower(): label for label in labels}
    if token.lower() in by_lower:
        return by_lower[token.lower()]
    match = _PITCH.match(token)
    if match and match.group(3) is None:
        name = f"{match.group(1).upper()}{match.group(2)}{DEFAULT_OCTAVE}"
        return name if name in labels else None
    return None


def parse_notes(text: str, labels: Sequence[str], *, tempo_bpm: float, start_s: float, name: str = "") -> Song:
    """A song from a note string: one strike per beat at ``tempo_bpm``, the first at ``start_s``."""
    if tempo_bpm <= 0:
        raise DatasetError(f"tempo must be positive, got {tempo_bpm} bpm")
    beat = 60.0 / tempo_bpm
    tokens = [t for t in re.split(r"[\s,]+", text.strip()) if t]
    times, out = [], []
    for i, token in enumerate(tokens):
        if token in REST_TOKENS:
            continue
        label = resolve_label(token, labels)
        if label is None:
            raise DatasetError(f"note '{token}' (position {i + 1}) is not on this instrument",
                               f"Its parts play: {', '.join(labels)}; '-' is a rest")
        times.append(round(start_s + i * beat, 6))
        out.append(label)
    if not out:
        raise DatasetError(f"no notes in '{text}'", 'Example: --notes "E D C D E E E"')
    return Song(times_s=tuple(times), labels=tuple(out), name=name)


def read_truth(path: str | Path, labels: Sequence[str] | None = None) -> Song:
    """A truth CSV (``time_s,label[,...]``); with ``labels``, every label must be one of them."""
    from caver_cli.datasets.csv_table import read_csv_rows

    path = Path(path)
    rows = []
    for n, row in read_csv_rows(path, "truth file", columns=TRUTH_COLUMNS, example="time_s,label",
                                missing_hint="Check the path (caver demo-audio writes one beside its wav)"):
        try:
            time_s = float(row["time_s"])
        except (TypeError, ValueError):
            raise DatasetError(f"{path}:{n}: time_s '{row['time_s']}' is not a number") from None
        label = (row["label"] or "").strip()
        if labels is not None:
            resolved = resolve_label(label, labels)
            if resolved is None:
                raise DatasetError(f"{path}:{n}: '{label}' is not on this instrument",
                                   f"Its parts play: {', '.join(labels)}")
            label = resolved
        rows.append((time_s, label))
    if not rows:
        raise DatasetError(f"{path}: no strikes", "Add rows: time_s,label")
    rows.sort(key=lambda r: r[0])
    return Song(times_s=tuple(r[0] for r in rows), labels=tuple(r[1] for r in rows), name=path.stem)


def write_truth(path: str | Path, rows: Sequence[dict[str, object]]) -> Path:
    """Write rows (dicts with at least ``time_s`` and ``label``) as a truth CSV; returns the path."""
    path = Path(path)
    fields = list(dict.fromkeys([*TRUTH_COLUMNS, *(k for row in rows for k in row)]))
    path.parent.mkdir(parents=True, exist_ok=True)
    with path.open("w", newline="", encoding="utf-8") as fh:
        writer = csv.DictWriter(fh, fieldnames=fields)
        writer.writeheader()
        writer.writerows(rows)
    return path


def read_midi(path: str | Path, labels: Sequence[str], *, start_s: float) -> Song:
    """The strikes of a MIDI file on an instrument whose parts play ``labels``, the first at ``start_s``.

    Percussion tracks map through ``GM_DRUMS``, pitched tracks by note name. A melody outside the
    instrument's range is shifted by whole octaves when that makes every note playable.
    """
    import pretty_midi

    path = Path(path)
    if not path.is_file():
        raise DatasetError(f"no MIDI file at {path}", "Check the path")
    try:
        midi = pretty_midi.PrettyMIDI(str(path))
    except Exception as exc:  # pretty_midi/mido raise many types for a malformed file
        raise DatasetError(f"{path}: not a readable MIDI file ({exc or type(exc).__name__})",
                           "Pass a standard .mid file") from exc
    notes = sorted((note.start, note.pitch, inst.is_drum) for inst in midi.instruments for note in inst.notes)
    if not notes:
        raise DatasetError(f"{path}: the MIDI file has no notes")
    for (t0, *_), (t1, *_) in zip(notes, notes[1:]):
        if t1 - t0 < SIMULTANEOUS_S:
            raise DatasetError(f"{path}: two notes start together at {t0:.3f} s",
                               "Demonstrations are one strike at a time: keep one note per onset")
    drum = [is_drum for _, _, is_drum in notes]
    if any(drum) and not all(drum):
        raise DatasetError(f"{path}: mixes percussion and pitched notes", "Keep one instrument's track")
    if all(drum):
        names = [GM_DRUMS.get(pitch) for _, pitch, _ in notes]
        unknown = sorted({pitch for (_, pitch, _), n in zip(notes, names) if n is None or n not in labels})
        if unknown:
            raise DatasetError(f"{path}: percussion keys {unknown} are no drum of this kit",
                               f"The kit has: {', '.join(labels)}")
        mapped = names
    else:
        mapped = _pitched(path, [pitch for _, pitch, _ in notes], labels)
    offset = start_s - notes[0][0]
    return Song(times_s=tuple(round(t + offset, 6) for t, _, _ in notes), labels=tuple(mapped), name=path.stem)


def _pitched(path: Path, pitches: list[int], labels: Sequence[str]) -> list[str]:
    import pretty_midi

    for shift in sorted(range(-48, 49, 12), key=abs):
        names = [pretty_midi.note_number_to_name(p + shift) for p in pitches]
        if all(n in labels for n in names):
            return names
    names = sorted({pretty_midi.note_number_to_name(p) for p in pitches})
    raise DatasetError(f"{path}: the notes {', '.join(names)} do not fit this instrument in any octave",
                       f"Its parts play: {', '.join(labels)}")
