"""OBJ meshes, the fixture's primitive meshes, and what the robot's camera sees of them (visible vertices)."""

from __future__ import annotations

import numpy as np
import pytest

from caver_cli.config import load_config
from caver_cli.datasets.fixture import FIXTURE_OBJECTS, object_mesh
from caver_cli.datasets.mesh import read_obj, write_obj
from caver_cli.errors import DatasetError


def test_obj_round_trip_and_polygons(tmp_path):
    mesh = object_mesh(FIXTURE_OBJECTS[0])
    write_obj(tmp_path / "m.obj", mesh, mtllib="m.mtl", material="surface")
    back = read_obj(tmp_path / "m.obj")
    np.testing.assert_allclose(back.vertices, mesh.vertices, atol=1e-6)
    np.testing.assert_allclose(back.normals, mesh.normals, atol=1e-4)
    np.testing.assert_array_equal(back.faces, mesh.faces)
    # a quad written with negative indices and no normals: fanned into two triangles, normals from the faces
    (tmp_path / "q.obj").write_text("v 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\nf -4 -3 -2 -1\n")
    quad = read_obj(tmp_path / "q.obj")
    assert quad.faces.tolist() == [[0, 1, 2], [0, 2, 3]]
    np.testing.assert_allclose(quad.normals, [[0, 0, 1]] * 4)


def test_malformed_obj_names_file_and_line(tmp_path):
    (tmp_path / "bad.obj").write_text("v 0 0 0\nv 1 0 zero\n")
    with pytest.raises(DatasetError, match=r"bad.obj:2: malformed OBJ line"):
        read_obj(tmp_path / "bad.obj")
    (tmp_path / "nofaces.obj").write_text("v 0 0 0\n")
    with pytest.raises(DatasetError, match="no vertices or no faces"):
        read_obj(tmp_path / "nofaces.obj")
    (tmp_path / "far.obj").write_text("v 0 0 0\nf 1 2 3\n")
    with pytest.raises(DatasetError, match="refers to a vertex that does not exist"):
        read_obj(tmp_path / "far.obj")


@pytest.mark.parametrize("obj", FIXTURE_OBJECTS[::3], ids=lambda o: o.name)
def test_fixture_meshes_are_closed_outward_facing_surfaces(obj):
    mesh = object_mesh(obj)
    a, b, c = (mesh.vertices[mesh.faces[:, k]] for k in range(3))
    face_normal = np.cross(b - a, c - a)
    corner_normals = mesh.normals[mesh.faces].sum(axis=1)
    assert np.all(np.einsum("ij,ij->i", face_normal, corner_normals) > 0)  # counter-clockwise seen from outside
    np.testing.assert_allclose(np.linalg.norm(mesh.normals, axis=1), 1.0, atol=1e-9)
    assert np.all((mesh.uv >= 0) & (mesh.uv <= 1))
    centre = (mesh.vertices.max(axis=0) + mesh.vertices.min(axis=0)) / 2
    assert np.abs(centre).max() < 0.6 * mesh.extent.max()  # the primitive's frame: about its centre


def test_visible_vertices_lie_on_the_rendered_object(tmp_path):
    from scipy.ndimage import map_coordinates

    from caver_cli.datasets.fixture import write_appearance
    from caver_cli.datasets.views import TableRenderer
    from caver_cli.vision.pointcloud import project

    config = load_config()
    mug = FIXTURE_OBJECTS[0]
    mesh = object_mesh(mug)
    write_appearance(tmp_path, mesh, mug, seed=1)
    with TableRenderer(config) as renderer:
        views = renderer.views(tmp_path / "model.obj", mesh, name="mug", scale=1.0, yaws=[0.0, 90.0], up_axis="z")
    cam = config.camera
    for view in views:
        obs = view.observation
        assert obs.rgb.shape == (cam.height, cam.width, 3) and obs.segment_labels == {0: ("mug", "whole")}
        assert len(view.vertex) > 100
        u, v = view.pixel.T
        assert np.all(obs.segmentation[v, u] == 0)
        z = (view.point - obs.extrinsics[:3, 3]) @ obs.extrinsics[:3, 2]
        assert np.abs(obs.depth[v, u] - z).max() <= config.fit_weights.depth_tolerance_m
        # the camera model (measured principal point) puts a vertex exactly where pybullet drew it: the depth
        # image interpolated at its projection matches its depth, half a pixel off it does not
        exact = project(view.point, obs.intrinsics, obs.extrinsics)
        for shift, bound in ((0.0, 0.4e-3), (0.5, None)):
            uv = exact + shift
            gap = np.median(np.abs(map_coordinates(obs.depth.astype(float), [uv[:, 1], uv[:, 0]], order=1) - z))
            assert gap < 0.4e-3 if bound else gap > 1.5e-3
        to_camera = obs.extrinsics[:3, 3] - view.point
        assert np.all(np.einsum("ij,ij->i", view.normal, to_camera) > 0)  # never a back face
        assert len(np.unique(view.pixel, axis=0)) == len(view.pixel)  # one vertex per pixel
        # the mug stands on the table, its underside is never seen
        assert not np.any(mesh.normals[view.vertex, 2] < -0.9)
        assert view.point[:, 2].min() >= 0.625 - 1e-9
    # turning the mug changes which vertices are seen
    assert len(np.setdiff1d(views[0].vertex, views[1].vertex)) > 0.2 * len(views[0].vertex)
