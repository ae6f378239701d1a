"""ObjectFolder 2.0's AudioNet: the reimplementation renders what the documented formula says, the fixture's
networks reproduce the simulator's modal gains, and bad checkpoints fail with one clear line."""

from __future__ import annotations

import math

import numpy as np
import pytest

from caver_cli.datasets.audionet import load_audionet
from caver_cli.datasets.fixture import FIXTURE_OBJECTS, vertex_gains, write_objectfolder_fixture
from caver_cli.datasets.mesh import read_obj
from caver_cli.errors import DatasetError

MUG, TUMBLER = FIXTURE_OBJECTS[0], FIXTURE_OBJECTS[1]


@pytest.fixture(scope="module")
def fixture_dir(tmp_path_factory):
    root = tmp_path_factory.mktemp("of2")
    write_objectfolder_fixture(root, (MUG, TUMBLER))
    return root


def documented_sound(checkpoint: dict, xyz: np.ndarray, force: np.ndarray, n: int, sr: int = 44100) -> np.ndarray:
    """FACTS.md's AudioNet, written out independently in numpy (float64) from the checkpoint's tensors."""
    net = checkpoint["AudioNet"]
    state = {k: v.double().numpy() for k, v in net["model_state_dict"].items()}
    norm = {k: np.asarray(v, np.float64) for k, v in net["normalizer"].items()}
    u = (xyz - norm["xyz_min"]) / (norm["xyz_max"] - norm["xyz_min"])
    e = np.concatenate([u] + [f(u * 2.0 ** k) for k in range(10) for f in (np.sin, np.cos)])
    assert e.shape == (63,)
    gains = []
    for axis, name in enumerate("xyz"):
        h = e
        for layer in range(8):
            h = np.maximum(state[f"model_{name}.pts_linears.{layer}.weight"] @ h
                           + state[f"model_{name}.pts_linears.{layer}.bias"], 0.0)
            if layer == 4:
                h = np.concatenate([e, h])
        out = state[f"model_{name}.output_linear.weight"] @ h + state[f"model_{name}.output_linear.bias"]
        lo, hi = norm[f"f{axis + 1}_min"], norm[f"f{axis + 1}_max"]
        gains.append(out * (hi - lo) + lo)
    gain = force[0] * gains[0] + force[1] * gains[1] + force[2] * gains[2]
    t = np.arange(n) / sr
    f = net["frequencies"].double().numpy()
    d = net["dampings"].double().numpy()
    s = (gain[:, None] * np.exp(-np.abs(d)[:, None] * t) * np.sin(2 * math.pi * f[:, None] * t)).sum(axis=0)
    return s / np.abs(s).max()


def test_rendered_sound_is_the_documented_formula(fixture_dir):
    import torch

    path = fixture_dir / "1" / "ObjectFile.pth"
    checkpoint = torch.load(path, weights_only=True)
    mesh = read_obj(fixture_dir / "1" / "model.obj")
    net = load_audionet(path)
    for vertex, force in ((100, -mesh.normals[100]), (1234, np.array([0.3, -1.2, 0.5]))):
        rendered = net.render(mesh.vertices[vertex][None], force[None], duration_s=0.05)[0]
        expected = documented_sound(checkpoint, mesh.vertices[vertex], force, len(rendered))
        assert rendered.shape == (2205,)
        np.testing.assert_allclose(rendered, expected, atol=2e-4)
        assert abs(rendered).max() == pytest.approx(1.0)


def test_fixture_networks_reproduce_the_simulators_modal_gains(fixture_dir):
    from caver_cli.datasets.fixture import object_acoustics
    from caver_cli.sim.materials import load_materials

    mesh = read_obj(fixture_dir / "1" / "model.obj")
    net = load_audionet(fixture_dir / "1" / "ObjectFile.pth")
    some = np.arange(0, len(mesh), 37)
    physical = vertex_gains(object_acoustics(MUG, load_materials()), mesh.vertices[some])  # (3, V, G)
    predicted = net.gains(mesh.vertices[some]).transpose(1, 0, 2)
    for axis in range(3):
        scale = np.ptp(physical[axis])
        assert np.abs(predicted[axis] - physical[axis]).max() < 0.02 * scale
    np.testing.assert_allclose(net.frequencies, object_acoustics(MUG, load_materials()).modes.frequency_hz, rtol=1e-6)


def test_fixture_sounds_depend_on_material_and_hit_position(fixture_dir):
    from caver_cli.audio.features import mcep
    from caver_cli.audio.impact import extract_clip
    from caver_cli.audio.mcd import mcd
    from caver_cli.config import load_config

    cfg = load_config().audio

    loaded = {i: (read_obj(fixture_dir / i / "model.obj"), load_audionet(fixture_dir / i / "ObjectFile.pth"))
              for i in ("1", "2")}

    def mcep_at(index: str, rel_height: float) -> np.ndarray:
        mesh, net = loaded[index]
        outer = np.flatnonzero(np.abs(mesh.normals[:, 2]) < 0.1)  # side walls
        z = mesh.vertices[outer, 2]
        v = outer[np.argmin(np.abs(z - (z.min() + rel_height * np.ptp(z))))]
        y = net.render(mesh.vertices[v][None], -mesh.normals[v][None], duration_s=0.15)[0]
        clip = extract_clip(y, 44100, int(np.argmax(np.abs(y))), pre_s=cfg.pre_peak_s, post_s=cfg.post_peak_s)
        return mcep(clip.samples, 44100, cfg)

    low, high, glass = mcep_at("1", 0.1), mcep_at("1", 0.9), mcep_at("2", 0.1)
    assert mcd(low, high) > 1.0  # the same mug struck near its base and near its rim
    assert mcd(low, glass) > mcd(low, high)  # a glass tumbler sounds further from the mug


def test_module_prefix_numpy_arrays_and_the_legacy_format_load(fixture_dir, tmp_path):
    import torch

    checkpoint = torch.load(fixture_dir / "1" / "ObjectFile.pth", weights_only=True)
    net = checkpoint["AudioNet"]
    net["model_state_dict"] = {f"module.{k}": v for k, v in net["model_state_dict"].items()}
    net["frequencies"] = net["frequencies"].numpy().astype(np.float64)  # numpy arrays, as older files have
    net["normalizer"]["f1_min"] = np.float64(net["normalizer"]["f1_min"])
    path, legacy = tmp_path / "ObjectFile.pth", tmp_path / "legacy.pth"
    torch.save(checkpoint, path)
    torch.save(checkpoint, legacy, _use_new_zipfile_serialization=False)  # torch < 1.6's format
    original = load_audionet(fixture_dir / "1" / "ObjectFile.pth")
    xyz = read_obj(fixture_dir / "1" / "model.obj").vertices[:20]
    for copy in (load_audionet(path), load_audionet(legacy)):
        np.testing.assert_allclose(copy.gains(xyz), original.gains(xyz), rtol=1e-6, atol=1e-9)


def test_checkpoint_without_audionet_is_one_line(tmp_path):
    import torch

    path = tmp_path / "ObjectFile.pth"
    torch.save({"VisionNet": {}, "TouchNet": {}}, path)
    with pytest.raises(DatasetError, match=r"no 'AudioNet' in the checkpoint \(it holds VisionNet, TouchNet\)"):
        load_audionet(path)


def test_wrong_tensor_shape_names_the_tensor(fixture_dir, tmp_path):
    import torch

    checkpoint = torch.load(fixture_dir / "1" / "ObjectFile.pth", weights_only=True)
    checkpoint["AudioNet"]["model_state_dict"]["model_y.pts_linears.5.weight"] = torch.zeros(256, 256)
    path = tmp_path / "ObjectFile.pth"
    torch.save(checkpoint, path)
    with pytest.raises(DatasetError) as info:
        load_audionet(path)
    assert "model_y.pts_linears.5.weight has shape (256, 256), expected (256, 319)" in info.value.one_line()


class _Payload:
    """Unpickling this would create a file: a checkpoint must never run code."""

    def __init__(self, target: str) -> None:
        self.target = target

    def __reduce__(self):
        return (open, (self.target, "w"))


def test_untrusted_checkpoint_cannot_run_code(tmp_path):
    import torch

    marker = tmp_path / "pwned"
    path = tmp_path / "ObjectFile.pth"
    torch.save({"AudioNet": _Payload(str(marker))}, path)
    with pytest.raises(DatasetError, match="refused to load"):
        load_audionet(path)
    assert not marker.exists()


def test_not_a_checkpoint_and_missing_file(tmp_path):
    bad = tmp_path / "ObjectFile.pth"
    bad.write_bytes(b"not a zip file at all")
    with pytest.raises(DatasetError, match="not a readable torch checkpoint"):
        load_audionet(bad)
    with pytest.raises(DatasetError, match="checkpoint not found"):
        load_audionet(tmp_path / "missing.pth")
