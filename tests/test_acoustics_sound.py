"""What the synthesised strikes sound like, measured from the audio: pitch, decay, position, material."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from caver_cli.config import load_config
from caver_cli.scenes import Appearance, PartSpec
from caver_cli.sim.acoustics import (
    XYLOPHONE_PITCHES,
    Excitation,
    Microphone,
    SoundSource,
    load_materials,
    part_acoustics,
)
from caver_cli.sim.instruments import pitch_hz

SR = 44100
LOOK = Appearance(texture="matte", color=(0.5, 0.5, 0.5))
UP = np.array([0.0, 0.0, 1.0])
#: the scene's xylophone: bar lengths C5..C6, 4 cm wide, 18 mm thick
BAR_LENGTHS = (0.17, 0.162, 0.154, 0.15, 0.142, 0.134, 0.127, 0.123)


@pytest.fixture(scope="module")
def materials():
    return load_materials()


@pytest.fixture(scope="module")
def config():
    return load_config()


def make_part(shape: str, size: tuple[float, ...], material: str, acoustic: dict | None = None,
              label: str = "") -> PartSpec:
    return PartSpec(name="part", shape=shape, size=size, material=material, appearance=LOOK,
                    acoustic=acoustic or {}, label=label)


def t60(y: np.ndarray) -> float:
    """Reverberation time from Schroeder's backward-integrated energy decay, fitted from -5 to -25 dB."""
    energy = np.cumsum((np.asarray(y, float) ** 2)[::-1])[::-1]
    edc = 10 * np.log10(energy / energy[0] + 1e-300)
    start, stop = int(np.argmax(edc <= -5)), int(np.argmax(edc <= -25))
    slope = np.polyfit(np.arange(start, stop) / SR, edc[start:stop], 1)[0]
    return -60.0 / slope


def spectral_peaks(y: np.ndarray, rel: float = 0.05) -> np.ndarray:
    """Frequencies (Hz, ascending) of the spectral peaks above ``rel`` of the largest, refined parabolically."""
    from scipy.signal import find_peaks

    n = 1 << 19
    spectrum = np.abs(np.fft.rfft(np.asarray(y, float) * np.hanning(len(y)), n))
    peaks, _ = find_peaks(spectrum, height=rel * spectrum.max())
    a, b, c = (np.log(spectrum[peaks + k]) for k in (-1, 0, 1))
    return (peaks + 0.5 * (a - c) / (a - 2 * b + c)) * SR / n


def centroid(y: np.ndarray) -> float:
    spectrum = np.abs(np.fft.rfft(y)) ** 2
    freqs = np.fft.rfftfreq(len(y), 1 / SR)
    return float((spectrum * freqs).sum() / spectrum.sum())


def features(config, recordings: list[np.ndarray]) -> np.ndarray:
    """Peak-aligned clips -> MCEP (the audio pipeline of the store), stacked (N, T, D)."""
    from caver_cli.audio.impact import process_recording

    return np.stack([process_recording(y, SR, config.audio).mcep for y in recordings])


def mcd(config, a: np.ndarray, b: np.ndarray) -> np.ndarray:
    from caver_cli.audio.mcd import mcd_matrix

    return mcd_matrix(a, b, include_c0=config.audio.mcd_include_c0)


def test_tuned_bars_play_their_pitch_within_one_percent(materials):
    rng = np.random.default_rng(0)
    for pitch, length in zip(XYLOPHONE_PITCHES, BAR_LENGTHS):
        bar = part_acoustics(make_part("box", (length, 0.04, 0.018), "wood", {"model": "xylophone_bar"}, pitch),
                             materials, where="test")
        assert bar.label == pitch
        for excitation in (Excitation.impact_tool(), Excitation.mallet()):
            # a third of the way along: every mode sounds (the centre is a node of mode 2)
            y = bar.strike(np.array([-length / 6, 0.0, 0.009]), UP, excitation=excitation, rng=rng, duration_s=1.0)
            peaks = spectral_peaks(y, rel=0.002)
            assert peaks[0] == pytest.approx(pitch_hz(pitch), rel=0.01)
            assert peaks[1] / peaks[0] == pytest.approx(3.0, rel=0.01)  # xylophone tuning: a twelfth


def test_marimba_tuning_puts_the_first_overtone_two_octaves_up(materials):
    bar = part_acoustics(make_part("box", (0.3, 0.05, 0.02), "wood",
                                   {"model": "xylophone_bar", "pitch": "C4", "overtone_ratio": 4}),
                         materials, where="test")
    y = bar.strike(np.array([-0.05, 0.0, 0.01]), UP, excitation=Excitation.mallet(),
                   rng=np.random.default_rng(1), duration_s=1.0)
    peaks = spectral_peaks(y, rel=0.002)
    assert peaks[0] == pytest.approx(261.63, rel=0.01)
    assert peaks[1] / peaks[0] == pytest.approx(4.0, rel=0.01)


GEOMETRIES = {  # (shape, size, acoustic entry, hit, normal)
    "bar": ("box", (0.3, 0.04, 0.02), None, (0.05, 0.005, 0.01), (0, 0, 1)),
    "plate": ("box", (0.2, 0.15, 0.005), None, (0.03, 0.02, 0.0025), (0, 0, 1)),
    "mug": ("cylinder", (0.04, 0.10), {"model": "shell", "thickness": 0.004}, (0.04, 0.0, 0.01), (1, 0, 0)),
}


@pytest.mark.parametrize("geometry", sorted(GEOMETRIES))
def test_decay_order_rubber_wood_then_plastic_then_the_hard_materials(materials, geometry):
    shape, size, acoustic, hit, normal = GEOMETRIES[geometry]
    rng = np.random.default_rng(2)
    decay = {}
    for name in ("rubber", "wood", "plastic", "ceramic", "glass", "steel", "aluminium"):
        sound = part_acoustics(make_part(shape, size, name, acoustic), materials, where="test")
        decay[name] = t60(sound.strike(np.array(hit, float), np.array(normal, float),
                                       excitation=Excitation.impact_tool(), rng=rng, duration_s=4.0))
    assert max(decay["rubber"], decay["wood"]) < decay["plastic"]
    assert decay["plastic"] < min(decay[m] for m in ("ceramic", "glass", "steel", "aluminium"))
    assert decay["rubber"] < 0.1 and decay["steel"] > 1.0


def test_rubber_sounds_dull_and_metal_bright(materials):
    rng = np.random.default_rng(3)
    shape, size, acoustic, hit, normal = GEOMETRIES["plate"]
    brightness = {}
    for name in ("rubber", "wood", "steel"):
        sound = part_acoustics(make_part(shape, size, name, acoustic), materials, where="test")
        brightness[name] = centroid(sound.strike(np.array(hit), np.array(normal, float),
                                                 excitation=Excitation.impact_tool(), rng=rng, duration_s=0.3))
    assert brightness["rubber"] < brightness["wood"] < brightness["steel"]


def test_strikes_are_deterministic_for_a_seed(materials):
    sound = part_acoustics(make_part("box", (0.2, 0.15, 0.005), "ceramic"), materials, where="test")
    hit = np.array([0.02, 0.01, 0.0025])
    a = sound.strike(hit, UP, excitation=Excitation.impact_tool(), rng=np.random.default_rng(7))
    b = sound.strike(hit, UP, excitation=Excitation.impact_tool(), rng=np.random.default_rng(7))
    c = sound.strike(hit, UP, excitation=Excitation.impact_tool(), rng=np.random.default_rng(8))
    assert a.dtype == np.float32 and np.array_equal(a, b)
    assert a.shape == c.shape and not np.array_equal(a, c)
    assert 0 < np.max(np.abs(a - c)) < 0.5 * np.max(np.abs(a))  # small strike-to-strike variation


def record(config, sound, hit, normal, rng, *, snr_db: float = 35.0, excitation=None) -> np.ndarray:
    mic = Microphone(replace(config.sim, snr_db=snr_db))
    dry = sound.strike(np.asarray(hit, float), np.asarray(normal, float),
                       excitation=excitation or Excitation.impact_tool(), rng=rng, duration_s=0.4)
    source = SoundSource(signal=dry, position=mic.position - np.array([0.6, 0.1, 0.6]), onset_s=0.1)
    return mic.record([source], duration_s=0.5, rng=rng)


def test_hitting_a_bar_at_its_end_sounds_different_from_its_centre(materials, config):
    rng = np.random.default_rng(4)
    bar = part_acoustics(make_part("box", (0.3, 0.04, 0.02), "wood"), materials, where="test")
    centre = features(config, [record(config, bar, (0.0, 0.0, 0.01), UP, rng) for _ in range(6)])
    end = features(config, [record(config, bar, (0.145, 0.0, 0.01), UP, rng) for _ in range(6)])
    within = mcd(config, centre, centre)[np.triu_indices(6, 1)]
    across = mcd(config, centre, end)
    assert within.max() < across.min()


def test_same_point_strikes_are_closer_than_other_materials(materials, config):
    rng = np.random.default_rng(5)
    shape, size, acoustic, hit, normal = GEOMETRIES["mug"]
    bank = {}
    for name in ("ceramic", "glass", "steel", "plastic", "rubber", "wood"):
        sound = part_acoustics(make_part(shape, size, name, acoustic), materials, where="test")
        bank[name] = features(config, [record(config, sound, hit, normal, rng) for _ in range(5)])
    for name, own in bank.items():
        same = mcd(config, own, own)[np.triu_indices(5, 1)].mean()
        others = min(mcd(config, own, bank[o]).mean() for o in bank if o != name)
        assert same < others, name


def test_drums_differ_in_pitch_and_the_snare_buzzes(materials):
    rng = np.random.default_rng(6)
    fundamentals, buzz = {}, {}
    for drum in ("kick", "floor-tom", "tom-low", "tom-high", "snare"):
        head = part_acoustics(make_part("cylinder", (0.07, 0.004), "plastic", {"model": "drum"}, drum),
                              materials, where="test")
        assert head.label == drum
        y = head.strike(np.array([0.02, 0.0, 0.002]), UP, excitation=Excitation.drumstick(), rng=rng, duration_s=1.0)
        fundamentals[drum] = spectral_peaks(y, rel=0.05)[0]
        spectrum = np.abs(np.fft.rfft(y)) ** 2
        freqs = np.fft.rfftfreq(len(y), 1 / SR)
        buzz[drum] = spectrum[freqs > 2000].sum() / spectrum.sum()
    order = ("kick", "floor-tom", "tom-low", "tom-high", "snare")
    assert all(fundamentals[a] < fundamentals[b] for a, b in zip(order, order[1:]))
    assert fundamentals["kick"] == pytest.approx(55.0, rel=0.03)  # a heavily damped peak: broad
    assert buzz["snare"] > 10 * buzz["tom-high"]


def test_a_drum_hit_off_centre_sounds_richer_than_at_the_centre(materials):
    head = part_acoustics(make_part("cylinder", (0.1, 0.004), "plastic", {"model": "drum", "drum": "tom-low"}),
                          materials, where="test")
    rng = np.random.default_rng(9)
    steady = replace(Excitation.drumstick(), position_jitter_m=0.0)
    centre = head.strike(np.array([0.0, 0.0, 0.002]), UP, excitation=steady, rng=rng, duration_s=0.5)
    edge = head.strike(np.array([0.07, 0.0, 0.002]), UP, excitation=steady, rng=rng, duration_s=0.5)
    # only axisymmetric modes at the centre: the (1,1) mode at 1.59 f01 is missing there
    f01 = 130.0
    spectrum_c, spectrum_e = (np.abs(np.fft.rfft(y, 1 << 16)) for y in (centre, edge))
    freqs = np.fft.rfftfreq(1 << 16, 1 / SR)
    band = (freqs > 1.55 * f01) & (freqs < 1.63 * f01)
    assert spectrum_e[band].max() > 5 * spectrum_c[band].max()  # at the centre: only the skirts of neighbours


@pytest.mark.slow
def test_material_is_learnable_by_nearest_neighbour_mcd(materials, config):
    """20 strikes per (material, geometry) over 6 materials and 3 geometries at 30 dB SNR: leave-one-out
    1-NN by MCD recovers the material of >= 90 % of strikes (hit points spread over the struck face)."""
    names = ("ceramic", "glass", "steel", "plastic", "rubber", "wood")
    rng = np.random.default_rng(10)
    recordings, labels = [], []
    for shape, size, acoustic, _, _ in GEOMETRIES.values():
        for label, name in enumerate(names):
            sound = part_acoustics(make_part(shape, size, name, acoustic), materials, where="test")
            for _ in range(20):
                if shape == "cylinder":
                    angle = rng.uniform(0, 2 * np.pi)
                    normal = np.array([np.cos(angle), np.sin(angle), 0.0])
                    hit = np.append(size[0] * normal[:2], rng.uniform(-0.4, 0.4) * size[1])
                else:
                    hit = rng.uniform(-0.45, 0.45, 3) * np.array(size)
                    hit[2], normal = size[2] / 2, UP
                recordings.append(record(config, sound, hit, normal, rng, snr_db=30.0))
                labels.append(label)
    from caver_cli.audio.impact import process_recording
    from caver_cli.errors import NoImpactError

    bank, kept = [], []
    for recording, label in zip(recordings, labels):
        try:  # the robot drops a strike its impact detector misses (quiet rubber in 30 dB of noise)
            bank.append(process_recording(recording, SR, config.audio).mcep)
            kept.append(label)
        except NoImpactError:
            continue
    assert len(kept) >= 0.95 * len(labels)
    distances = mcd(config, np.stack(bank), np.stack(bank))
    np.fill_diagonal(distances, np.inf)
    kept = np.array(kept)
    accuracy = float(np.mean(kept[np.argmin(distances, axis=1)] == kept))
    assert accuracy >= 0.90, accuracy
