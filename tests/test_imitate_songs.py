"""Songs (notes, truth CSV, MIDI), instruments, scoring by time, and assembling a performance."""

from __future__ import annotations

import numpy as np
import pytest

from caver_cli.errors import DatasetError, SceneError
from caver_cli.scenes import load_environment
from caver_cli.tasks.imitate import pair_by_time, score
from caver_cli.tasks.songs import Song, find_instrument, parse_notes, read_midi, read_truth, write_truth

XYLOPHONE = ("C5", "D5", "E5", "F5", "G5", "A5", "B5", "C6")
DRUMS = ("kick", "snare", "tom-high", "tom-low", "floor-tom", "hihat")


def test_notes_without_octave_are_octave_5_and_rests_keep_the_beat():
    song = parse_notes("E D C - c6", XYLOPHONE, tempo_bpm=120, start_s=0.5)
    assert song.labels == ("E5", "D5", "C5", "C6")
    assert song.times_s == (0.5, 1.0, 1.5, 2.5)


def test_drum_names_match_case_insensitively_and_unknown_notes_name_the_instrument():
    assert parse_notes("Kick SNARE hihat", DRUMS, tempo_bpm=60, start_s=0).labels == ("kick", "snare", "hihat")
    with pytest.raises(DatasetError, match=r"'F#' \(position 2\)") as err:
        parse_notes("C F# E", XYLOPHONE, tempo_bpm=120, start_s=0)
    assert "C5, D5, E5" in err.value.one_line()
    with pytest.raises(DatasetError, match="no notes"):
        parse_notes(" - - ", XYLOPHONE, tempo_bpm=120, start_s=0)


def test_truth_csv_round_trip_and_errors_name_the_line(tmp_path):
    path = write_truth(tmp_path / "s.csv", [{"time_s": 1.0, "label": "snare", "extra": 3},
                                            {"time_s": 0.5, "label": "kick", "extra": 4}])
    song = read_truth(path, DRUMS)
    assert song.labels == ("kick", "snare") and song.times_s == (0.5, 1.0)
    (tmp_path / "bad.csv").write_text("time_s,label\n0.5,kick\nsoon,snare\n")
    with pytest.raises(DatasetError, match=r"bad.csv:3: time_s 'soon'"):
        read_truth(tmp_path / "bad.csv")
    (tmp_path / "cols.csv").write_text("t,note\n0.5,kick\n")
    with pytest.raises(DatasetError, match="missing time_s, label"):
        read_truth(tmp_path / "cols.csv")
    with pytest.raises(DatasetError, match="'cowbell' is not on this instrument"):
        (tmp_path / "cow.csv").write_text("time_s,label\n0.5,cowbell\n")
        read_truth(tmp_path / "cow.csv", DRUMS)


def _midi(path, notes, *, drum=False):
    import pretty_midi

    midi = pretty_midi.PrettyMIDI()
    track = pretty_midi.Instrument(program=0, is_drum=drum)
    for start, pitch in notes:
        track.notes.append(pretty_midi.Note(velocity=100, pitch=pitch, start=start, end=start + 0.2))
    midi.instruments.append(track)
    midi.write(str(path))
    return path


def test_midi_melody_is_shifted_by_octaves_onto_the_instrument_and_drums_map_by_general_midi(tmp_path):
    # E4 D4 C4 (one octave below the xylophone), starting at 1.0 s in the file
    song = read_midi(_midi(tmp_path / "m.mid", [(1.0, 64), (1.5, 62), (2.0, 60)]), XYLOPHONE, start_s=0.5)
    assert song.labels == ("E5", "D5", "C5")
    assert song.times_s == pytest.approx((0.5, 1.0, 1.5))
    drums = read_midi(_midi(tmp_path / "d.mid", [(0, 36), (0.3, 42), (0.6, 38), (0.9, 45)], drum=True), DRUMS,
                      start_s=0.0)
    assert drums.labels == ("kick", "hihat", "snare", "tom-low")


def test_midi_chords_and_unplayable_notes_are_refused(tmp_path):
    with pytest.raises(DatasetError, match="start together"):
        read_midi(_midi(tmp_path / "c.mid", [(0, 60), (0.01, 64)]), XYLOPHONE, start_s=0)
    with pytest.raises(DatasetError, match="C#4 do not fit"):
        read_midi(_midi(tmp_path / "s.mid", [(0, 61)]), XYLOPHONE, start_s=0)
    with pytest.raises(DatasetError, match="not a readable MIDI"):
        (tmp_path / "x.mid").write_text("not midi")
        read_midi(tmp_path / "x.mid", XYLOPHONE, start_s=0)


def test_instruments_are_scenes_whose_labelled_parts_play():
    env = load_environment("instruments")
    xylophone = find_instrument(env, "xylophone")
    assert xylophone.labels == XYLOPHONE and xylophone.scene_index == 0
    assert ("xylophone", "frame-left") not in xylophone.parts  # a frame plays no note
    drums = find_instrument(env, "drum-kit")  # an object name works too
    assert set(drums.labels) == set(DRUMS) and drums.scene == "drums"
    assert drums.parts_playing("snare") == [("drum-kit", "snare")]
    with pytest.raises(SceneError, match="no instrument 'piano'") as err:
        find_instrument(env, "piano")
    assert err.value.hint == "Instruments: xylophone, drums"


def test_pairing_by_time_takes_closest_pairs_within_the_tolerance():
    truth = np.array([1.0, 1.5, 2.0, 3.0])
    detected = np.array([1.003, 1.46, 1.52, 2.2, 3.01])
    assert pair_by_time(detected, truth) == {0: 0, 1: 2, 3: 4}  # 1.46 loses to the closer 1.52; 2.2 too far


def test_score_counts_missed_strikes_as_wrong_and_reports_extras_and_chance():
    truth = Song(times_s=(1.0, 2.0, 3.0, 4.0), labels=("C5", "D5", "E5", "F5"))
    result = score([1.0, 2.01, 3.0, 3.5], ["C5", "E5", "E5", "G5"], truth, n_choices=8)
    assert result["correct"] == 2 and result["accuracy"] == 0.5  # 4.0 was missed: wrong
    assert result["missed"] == 1 and result["extra"] == 1 and result["chance"] == 0.125
    assert result["confusions"] == {"D5 -> E5": 1}


def test_a_performance_puts_every_peak_at_its_time_with_level_noise_and_no_false_strike():
    from caver_cli.audio.impact import detect_strikes
    from caver_cli.tasks.perform import XFADE_S, assemble

    sr = 44_100
    rng = np.random.default_rng(0)
    times = [0.6, 0.9, 1.4, 1.55]  # the last two closer than a recording's lead-in
    recordings = []
    for k, t in enumerate(times):
        audio = 0.01 * rng.standard_normal(round(1.5 * sr))
        onset = round((0.1 + 0.01 * k) * sr)  # each recording's strike at its own offset
        decay = np.exp(-np.arange(audio.size - onset) / (0.05 * sr))
        audio[onset:] += 0.5 * decay * np.sin(2 * np.pi * (500 + 200 * k) * np.arange(audio.size - onset) / sr)
        recordings.append((t, audio, onset / sr))
    bed = 0.01 * rng.standard_normal(round((times[0] - 0.1 + 2 * XFADE_S) * sr))
    out = assemble(bed, recordings, sr)
    found = detect_strikes(out, sr, noise_floor_dbfs=None, threshold_db=6.0, min_separation_s=0.05)
    assert [round(s.time_s, 2) for s in found] == pytest.approx(times, abs=0.01)
    quiet = out[: round(0.45 * sr)]  # the bed and the first recording's lead-in, crossfaded
    assert np.std(quiet[: round(0.2 * sr)]) == pytest.approx(np.std(quiet[round(0.25 * sr):]), rel=0.15)
