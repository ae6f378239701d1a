"""Acoustic entries of scene parts: default models, the recorded model, and clear errors for bad ones."""

from __future__ import annotations

import numpy as np
import pytest

from caver_cli.errors import MaterialError, SceneError
from caver_cli.scenes import Appearance, PartSpec, environment_names, load_environment
from caver_cli.sim.acoustics import Excitation, load_materials, part_acoustics

LOOK = Appearance(texture="matte", color=(0.5, 0.5, 0.5))
WHERE = "configs/scenes/kitchen.yaml: object 'mug', part 'body'"


@pytest.fixture(scope="module")
def materials():
    return load_materials()


def part(shape="box", size=(0.2, 0.1, 0.005), material="ceramic", acoustic=None, label="") -> PartSpec:
    return PartSpec(name="body", shape=shape, size=size, material=material, appearance=LOOK,
                    acoustic=acoustic or {}, label=label)


@pytest.mark.parametrize(("shape", "size", "model"), [
    ("box", (0.3, 0.04, 0.02), "bar"), ("box", (0.2, 0.15, 0.005), "plate"), ("box", (0.05, 0.05, 0.04), "block"),
    ("cylinder", (0.01, 0.2), "bar"), ("cylinder", (0.1, 0.01), "plate"), ("cylinder", (0.04, 0.1), "block"),
    ("sphere", (0.03,), "block"),
])
def test_parts_without_a_model_get_one_from_their_shape(materials, shape, size, model):
    assert part_acoustics(part(shape, size), materials, where=WHERE).model == model


def test_every_shipped_scene_part_builds(materials):
    for name in environment_names():
        env = load_environment(name)
        for obj in env.objects.values():
            for p in obj.parts:
                sound = part_acoustics(p, materials, where=f"{env.source}: object '{obj.name}', part '{p.name}'")
                y = sound.strike(np.zeros(3), np.array([0.0, 0.0, 1.0]), excitation=Excitation.impact_tool(),
                                 rng=np.random.default_rng(0), duration_s=0.2)
                assert y.shape == (8820,) and np.all(np.isfinite(y)) and np.abs(y).max() > 0


def test_a_recorded_part_plays_one_of_its_files(materials, tmp_path):
    import soundfile as sf

    folder = tmp_path / "audio" / "mug"
    folder.mkdir(parents=True)
    t = np.arange(4800) / 48000
    tones = {f"{i}.wav": (0.5 * np.exp(-30 * t) * np.sin(2 * np.pi * f * t)).astype(np.float32)
             for i, f in enumerate((500.0, 1500.0, 3000.0))}
    for name, y in tones.items():
        sf.write(folder / name, y, 48000)
    sound = part_acoustics(part(acoustic={"model": "recorded", "folder": "audio/mug"}), materials, where=WHERE,
                           base_dir=tmp_path)
    heard = set()
    for seed in range(12):
        y = sound.strike(np.zeros(3), np.array([0.0, 0.0, 1.0]), excitation=Excitation.impact_tool(),
                         rng=np.random.default_rng(seed))
        assert y.dtype == np.float32 and len(y) == 4410  # resampled to 44.1 kHz
        spectrum = np.abs(np.fft.rfft(y))
        heard.add(round(float(np.argmax(spectrum)) * 44100 / len(y), -2))
    assert heard == {500.0, 1500.0, 3000.0}
    assert sound.material.category == "ceramic"


@pytest.mark.parametrize(("acoustic", "shape", "size", "message"), [
    ({"model": "kazoo"}, "box", (0.2, 0.1, 0.005), "unknown acoustic model 'kazoo'"),
    ({"model": "plate", "colour": 3}, "box", (0.2, 0.1, 0.005), "unknown acoustic key 'colour'"),
    ({"model": "shell"}, "cylinder", (0.04, 0.1), "needs 'thickness'"),
    ({"model": "shell", "thickness": -0.003}, "cylinder", (0.04, 0.1), "must be a positive number"),
    ({"model": "shell", "thickness": 0.03}, "cylinder", (0.04, 0.1), "is not thin"),
    ({"model": "plate", "thickness": 0.01}, "box", (0.2, 0.1, 0.005), "exceeds the part's thinnest side"),
    ({"model": "block", "shape": "box", "size": [0.1, -0.1, 0.1]}, "mesh", (1.0,), "sizes must be positive"),
    ({"model": "block", "shape": "box", "size": [0.1, 0.1]}, "mesh", (1.0,), "needs 3 size value"),
    ({"model": "block"}, "mesh", (1.0,), "mesh part needs acoustic 'model', 'shape' and 'size'"),
    ({"model": "membrane", "tension": 100.0, "areal_density": 0.2}, "box", (0.2, 0.1, 0.005), "needs a cylinder"),
    ({"model": "xylophone_bar", "pitch": "H9"}, "box", (0.2, 0.04, 0.02), "not a pitch name"),
    ({"model": "xylophone_bar"}, "box", (0.2, 0.04, 0.02), "no pitch given"),
    ({"model": "xylophone_bar", "pitch": "C5", "overtone_ratio": 2.5}, "box", (0.2, 0.04, 0.02), "overtone_ratio"),
    ({"model": "drum", "drum": "cowbell"}, "cylinder", (0.1, 0.004), "unknown drum 'cowbell'"),
    ({"model": "recorded", "folder": "/no/such/folder"}, "box", (0.2, 0.1, 0.005), "does not exist"),
])
def test_bad_acoustic_entries_name_the_part(materials, acoustic, shape, size, message):
    with pytest.raises(SceneError, match=message) as info:
        part_acoustics(part(shape, size, acoustic=acoustic), materials, where=WHERE)
    assert info.value.message.startswith(WHERE)


def test_a_label_that_contradicts_the_pitch_is_an_error(materials):
    with pytest.raises(SceneError, match="differs from the part's label"):
        part_acoustics(part("box", (0.2, 0.04, 0.02), acoustic={"model": "xylophone_bar", "pitch": "C5"},
                            label="D5"), materials, where=WHERE)


def test_a_recording_folder_without_audio_is_an_error(materials, tmp_path):
    (tmp_path / "notes.txt").write_text("no audio here")
    with pytest.raises(SceneError, match="no .wav"):
        part_acoustics(part(acoustic={"model": "recorded", "folder": str(tmp_path)}), materials, where=WHERE)
    (tmp_path / "broken.wav").write_bytes(b"RIFF nonsense")
    with pytest.raises(SceneError, match="not a readable audio file"):
        part_acoustics(part(acoustic={"model": "recorded", "folder": str(tmp_path)}), materials, where=WHERE)


def test_an_unknown_material_names_the_part_and_the_choices(materials):
    with pytest.raises(MaterialError, match="unknown material 'unobtainium'") as info:
        part_acoustics(part(material="unobtainium"), materials, where=WHERE)
    assert info.value.message.startswith(WHERE)
    assert "ceramic" in info.value.hint


def test_the_material_library_has_the_six_classes(materials):
    from caver_cli.scenes import MATERIAL_CLASSES

    assert {m.category for m in materials.values()} == set(MATERIAL_CLASSES)
    ceramic = materials["ceramic"]
    assert (ceramic.density, ceramic.youngs_modulus, ceramic.poisson, ceramic.alpha, ceramic.beta) == (
        2700.0, 7.2e10, 0.19, 6.0, 1e-7)  # KleinPAT's table
    assert ceramic.contact_modulus == pytest.approx(7.2e10 / (1 - 0.19 ** 2))
    assert materials["wood"].contact_modulus < materials["wood"].youngs_modulus  # struck across the grain


@pytest.mark.parametrize(("entry", "message"), [
    ("category: cheese", "not one of the six classes"),
    ("density: -1.0", "density must be a positive number"),
    ("poisson: 0.5", "poisson must lie in"),
    ("alpha: 0.0\n    beta: 0.0", "Rayleigh damping"),
    ("colour: red", "unknown key 'materials.foam.colour'"),
])
def test_bad_material_files_are_rejected(tmp_path, entry, message):
    base = {"category": "rubber", "density": "500.0", "youngs_modulus": "1.0e+6", "poisson": "0.45",
            "alpha": "100.0", "beta": "1.0e-6"}
    key = entry.split(":")[0]
    lines = [f"    {k}: {v}" for k, v in base.items() if k != key and not (key == "alpha" and k == "beta")]
    path = tmp_path / "materials.yaml"
    path.write_text("materials:\n  foam:\n" + "\n".join(lines) + f"\n    {entry}\n")
    with pytest.raises(MaterialError, match=message):
        load_materials(path)
