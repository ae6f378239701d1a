"""ObjectFolder layouts on disk: objects.csv and its materials, object selection, format detection, the
ObjectFolder Real layout end to end (recordings through the strike detector, contacts seen by the camera)."""

from __future__ import annotations

import dataclasses
import shutil

import numpy as np
import pytest

from caver_cli.config import load_config
from caver_cli.datasets.fixture import FIXTURE_OBJECTS, write_objectfolder_fixture
from caver_cli.datasets.objectfolder import (
    ObjectFolder2,
    ObjectFolderReal,
    detect_format,
    material_class,
    open_dataset,
    parse_selection,
    read_objects_csv,
)
from caver_cli.errors import DatasetError


def test_objects_csv_maps_objectfolder_materials_to_the_six_classes(tmp_path):
    (tmp_path / "objects.csv").write_text(
        "1,GothicCabinet_01,2.361,Wood,https://x\n2,Barrel_01,0.88,Steel,None\n30,038_padlock,0.065,Iron,None\n"
        "13,WetFloorSign_01,0.63,Polycarbonate,None\n52,Ramekin,0.132,Ceramic,None\n95,Tonic,0.199,Glass,None\n"
        "21,019_pitcher_base,0.235,Plastic,None\n\n")
    entries = read_objects_csv(tmp_path / "objects.csv")
    assert [e.category for e in entries] == ["wood", "metal", "metal", "plastic", "ceramic", "glass", "plastic"]
    assert entries[2].index == "30" and entries[2].name == "038_padlock" and entries[2].size_m == pytest.approx(0.065)
    assert material_class(" steel ", where="x") == "metal"


def test_unknown_material_and_missing_csv_are_one_line(tmp_path):
    (tmp_path / "objects.csv").write_text("1,statue,0.3,Marble,None\n")
    with pytest.raises(DatasetError) as info:
        read_objects_csv(tmp_path / "objects.csv")
    line = info.value.one_line()
    assert "objects.csv:1: unknown material 'Marble'" in line and "Polycarbonate" in line
    empty = tmp_path / "empty"
    empty.mkdir()
    with pytest.raises(DatasetError, match=f"no objects.csv in {empty}"):
        ObjectFolder2(empty)
    with pytest.raises(DatasetError, match="is not an ObjectFolder data set"):
        open_dataset(empty)
    with pytest.raises(DatasetError, match="data set folder not found"):
        open_dataset(tmp_path / "nowhere")
    with pytest.raises(DatasetError, match="is a file; a data set is a folder"):
        open_dataset(tmp_path / "objects.csv")


def test_object_selection(tmp_path):
    assert parse_selection("1-3,7, 9-9") == {1, 2, 3, 7, 9}
    assert parse_selection(None) is None
    for bad in ("a-3", "5-2", "1,,x"):
        with pytest.raises(DatasetError, match="--objects"):
            parse_selection(bad)
    (tmp_path / "objects.csv").write_text("".join(f"{i},obj{i},0.1,Wood,None\n" for i in range(1, 11)))
    assert [e.index for e in open_dataset(tmp_path, objects="2-4,10").objects] == ["2", "3", "4", "10"]
    with pytest.raises(DatasetError, match="no object of objects.csv is selected"):
        open_dataset(tmp_path, objects="50-60")


def test_format_detection(tmp_path):
    (tmp_path / "objects.csv").write_text("1,a,0.1,Wood,None\n")
    assert detect_format(tmp_path) == "objectfolder2"
    (tmp_path / "audio").mkdir()
    (tmp_path / "contacts").mkdir()
    assert detect_format(tmp_path) == "objectfolder-real"
    with pytest.raises(DatasetError, match="unknown data set format 'of3'"):
        open_dataset(tmp_path, "of3")


@pytest.fixture(scope="module")
def real_dataset(tmp_path_factory):
    """An ObjectFolder Real folder made from the fixture's mug: contacts at vertices the camera sees, one it
    cannot see, and one recording without a strike."""
    import soundfile as sf

    from caver_cli.datasets.audionet import load_audionet
    from caver_cli.datasets.mesh import read_obj
    from caver_cli.datasets.views import TableRenderer

    src = tmp_path_factory.mktemp("of2")
    write_objectfolder_fixture(src, FIXTURE_OBJECTS[:1])
    root = tmp_path_factory.mktemp("real")
    shutil.copytree(src / "1", root / "7")  # <obj>/model.obj (+ its texture)
    (root / "objects.csv").write_text("7,ceramic_mug,0.095,Ceramic,None\n")
    mesh = read_obj(root / "7" / "model.obj")
    config = _config()
    with TableRenderer(config) as renderer:
        view, = renderer.views(root / "7" / "model.obj", mesh, name="7-ceramic_mug", scale=1.0, yaws=[0.0],
                               up_axis="z")
    seen = view.vertex[np.linspace(0, len(view.vertex) - 1, 3).astype(int)]
    hidden = int(np.flatnonzero(mesh.normals[:, 2] < -0.99)[0])  # the underside, on the table
    net = load_audionet(root / "7" / "ObjectFile.pth")
    rng = np.random.default_rng(5)
    for sub in ("audio/7", "contacts/7"):
        (root / sub).mkdir(parents=True)
    for k, v in enumerate([*seen, hidden, seen[0]]):
        np.save(root / "contacts" / "7" / f"{k}.npy", np.append(mesh.vertices[v], [0.0, 0.0, 1.0]))
        y = 1e-3 * rng.standard_normal(48000)  # 1 s of background at 48 kHz
        if k < 4:  # contact 4 is a failed strike: background only
            y[9600:] += 0.5 * net.render(mesh.vertices[v][None], -mesh.normals[v][None], duration_s=0.8,
                                         sample_rate=48000)[0]
        sf.write(root / "audio" / "7" / f"{k}.wav", y, 48000, subtype="PCM_16")
    return root, seen


def _config():
    config = load_config()
    return dataclasses.replace(config, fit_weights=dataclasses.replace(config.fit_weights, views=1))


def test_real_layout_contacts_and_mesh(real_dataset):
    root, _ = real_dataset
    dataset = open_dataset(root)
    assert isinstance(dataset, ObjectFolderReal)
    entry, = dataset.objects
    assert (entry.name, entry.category, dataset.scale(entry)) == ("ceramic_mug", "ceramic", 1.0)
    contacts = dataset.contacts(entry)
    assert [c.id for c in contacts] == ["0", "1", "2", "3", "4"] and contacts[0].point.shape == (3,)
    assert dataset.mesh_file(entry) == root / "7" / "model.obj"


def test_real_recordings_become_samples_through_the_strike_detector(real_dataset):
    from caver_cli.audio.impact import process_recording
    from caver_cli.audio.io import load_audio
    from caver_cli.datasets.samples import collect_samples

    root, seen = real_dataset
    config = _config()
    collection = collect_samples(open_dataset(root), config, rng=np.random.default_rng(0))
    samples = collection.samples
    assert collection.objects == ["7-ceramic_mug"] and len(samples) == 3  # hidden and silent contacts dropped
    assert {s.material for s in samples} == {"ceramic"} and {s.part for s in samples} == {"whole"}
    expected = process_recording(*load_audio(root / "audio" / "7" / "0.wav"), config.audio)
    assert any(np.array_equal(s.mcep, expected.mcep) for s in samples)
    assert all(set(s.visual) == {"obj_mask", "part_mask", "obj_crop", "part_crop", "patch"} for s in samples)
    assert all(np.isfinite(s.visual["patch"]).all() and s.visual["patch"].shape == (1280,) for s in samples)


def test_real_layout_errors(tmp_path):
    with pytest.raises(DatasetError, match="has no audio/ folder"):
        ObjectFolderReal(tmp_path)
    (tmp_path / "audio" / "3").mkdir(parents=True)
    (tmp_path / "contacts" / "3").mkdir(parents=True)
    dataset = ObjectFolderReal(tmp_path)
    with pytest.raises(DatasetError, match="no mesh for object 3: neither meshes/3.obj nor 3/model.obj"):
        dataset.mesh_file(dataset.objects[0])
    (tmp_path / "audio" / "3" / "1.wav").write_bytes(b"")
    np.save(tmp_path / "contacts" / "3" / "1.npy", np.array([1.0, np.nan, 0.0]))
    with pytest.raises(DatasetError, match="a contact needs three finite coordinates"):
        dataset.contacts(dataset.objects[0])
    (tmp_path / "scale.json").write_text("[1, 2]")
    with pytest.raises(DatasetError, match="scale.json: expected a JSON object"):
        ObjectFolderReal(tmp_path)


def test_broken_and_oversized_objects_are_skipped_with_their_reason(tmp_path):
    from caver_cli.datasets.samples import collect_samples

    write_objectfolder_fixture(tmp_path, FIXTURE_OBJECTS[:1])
    for index in ("2", "3"):
        shutil.copytree(tmp_path / "1", tmp_path / index)
    (tmp_path / "2" / "ObjectFile.pth").write_bytes(b"truncated download")
    with (tmp_path / "objects.csv").open("a") as handle:
        handle.write("2,broken_mug,0.095,Ceramic,None\n3,GothicCabinet_01,2.361,Wood,None\n")
    config = _config()
    config = dataclasses.replace(config, fit_weights=dataclasses.replace(config.fit_weights, points_per_view=4))
    collection = collect_samples(open_dataset(tmp_path), config, rng=np.random.default_rng(0))
    assert collection.objects == ["1-ceramic_mug"] and len(collection.samples) == 4
    assert "not a readable torch checkpoint" in collection.skipped["2-broken_mug"]
    assert collection.skipped["3-GothicCabinet_01"].startswith("2.36 m long: larger than fit_weights.max_object_size_m")
