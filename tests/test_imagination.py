"""Stable-pose imagination through the Python API, against analytic and independent expectations."""

from __future__ import annotations

import json

import numpy as np
import pytest
import trimesh
from scipy.spatial.transform import Rotation

import chairprep
from chairprep.collision import convex_pieces
from chairprep.errors import InputError, MeshError
from chairprep.objects import example


def lowest_vertex_height(mesh: trimesh.Trimesh, R: np.ndarray, p: np.ndarray) -> float:
    return float((mesh.vertices @ R.T + p)[:, 2].min())


@pytest.mark.parametrize(
    "name, n, heights",
    [
        ("cuboid", 6, [0.05, 0.05, 0.1, 0.1, 0.15, 0.15]),
        ("tetrahedron", 4, [0.2 / np.sqrt(24)] * 4),
        ("triangular_prism", 5, [0.2 / (2 * np.sqrt(3))] * 3 + [0.175] * 2),
    ],
)
def test_convex_solids_have_their_analytic_cosets(name, n, heights):
    mesh = example(name)
    result = chairprep.imagine_stable_poses(mesh)
    assert len(result) == n
    np.testing.assert_allclose(sorted(p.com_height for p in result), heights, atol=2e-3)
    assert result.n_settled == result.n_drops == 225
    assert sum(p.count for p in result) == 225
    assert sum(p.probability for p in result) == pytest.approx(1.0)
    assert sum(p.uniform_probability for p in result) == pytest.approx(1.0)


def test_poses_are_in_the_users_file_frame():
    # An off-centre, rotated box: every reported pose must put the *file* vertices on the plane.
    T = np.eye(4)
    T[:3, :3] = Rotation.from_euler("xyz", [0.4, -1.1, 2.0]).as_matrix()
    T[:3, 3] = [0.7, -0.3, 1.5]
    mesh = example("cuboid").apply_transform(T)
    result = chairprep.imagine_stable_poses(mesh)
    assert len(result) == 6
    for p in result:
        assert lowest_vertex_height(mesh, p.rotation, p.position) == pytest.approx(0.0, abs=2e-3)
        assert p.height == pytest.approx(p.position[2])
        com_file = mesh.center_mass
        assert (p.rotation @ com_file + p.position)[2] == pytest.approx(p.com_height, abs=1e-9)
        np.testing.assert_allclose(p.rotation @ p.rotation.T, np.eye(3), atol=1e-9)


def test_representative_is_yaw_free_and_in_the_coset():
    for p in chairprep.imagine_stable_poses(example("triangular_prism")):
        assert chairprep.perceptible_difference(p.rotation, p.representative_rotation) < 1e-9
        np.testing.assert_allclose(p.representative_rotation, chairprep.rzyx(0.0, p.pitch, p.roll), atol=1e-12)
        assert chairprep.equivalent((p.rotation, p.position), (p.representative_rotation, p.representative_position))


CONVEX = {
    "cuboid": example("cuboid"),
    "triangular_prism": example("triangular_prism"),
    "tetrahedron": example("tetrahedron"),
    "hexagonal_prism": trimesh.creation.cylinder(radius=0.1, height=0.3, sections=6),
}
# Absolute tolerances on landing probabilities. trimesh assumes uniformly random orientations;
# the plain drop-grid probability over-samples |pitch| near π/2, the |cos β|-weighted one does not.
GRID_PROBABILITY_TOLERANCE = 0.12
UNIFORM_PROBABILITY_TOLERANCE = 0.04


@pytest.mark.parametrize("name", sorted(CONVEX))
def test_agrees_with_trimesh_quasi_static_stable_poses(name):
    """Every quasi-static pose with p >= 2 % is found, every found pose is quasi-static, and the
    landing probabilities agree: within 0.04 for the uniform-orientation probability, within 0.12
    for the plain grid fraction."""
    mesh = CONVEX[name]
    result = chairprep.imagine_stable_poses(mesh)
    transforms, probabilities = trimesh.poses.compute_stable_poses(mesh, center_mass=mesh.center_mass, n_samples=1)
    matched = set()
    for T, prob in zip(transforms, probabilities):
        i = result.find(T[:3, :3], T[2, 3])
        if prob >= 0.02:
            assert i is not None, f"quasi-static pose with p={prob:.3f} not found"
        if i is not None:
            matched.add(i)
            assert abs(result[i].uniform_probability - prob) < UNIFORM_PROBABILITY_TOLERANCE
            assert abs(result[i].probability - prob) < GRID_PROBABILITY_TOLERANCE
    assert matched == set(range(len(result))), "a found pose is not a quasi-static stable pose"


def test_same_seed_same_result_and_threads_do_not_matter():
    mesh = chairprep.load_mesh(example("toy_chair"))
    a = chairprep.imagine_stable_poses(mesh, seed=3)
    b = chairprep.imagine_stable_poses(mesh, seed=3, threads=1)
    assert [p.count for p in a] == [p.count for p in b]
    for pa, pb in zip(a, b):
        np.testing.assert_array_equal(pa.rotation, pb.rotation)
        np.testing.assert_array_equal(pa.position, pb.position)
    np.testing.assert_array_equal(a.drop_cosets, b.drop_cosets)


def test_toy_chair_rests_upright_among_its_stable_poses():
    # The example is built upright: identity rotation, legs on z = 0.
    result = chairprep.imagine_stable_poses(example("toy_chair"))
    assert result.find(np.eye(3), 0.0) is not None


def test_decomposition_is_cached_by_digest(tmp_path, monkeypatch):
    monkeypatch.setenv("CHAIRPREP_CACHE_DIR", str(tmp_path))
    chairprep.collision.clear_memory_cache()
    mesh = chairprep.load_mesh(example("toy_chair"))
    first = convex_pieces(mesh.vertices, mesh.faces, mesh.digest)
    assert first.method == "vhacd" and not first.from_cache and len(first) > 1
    assert list((tmp_path / "decompositions").glob("*.npz"))
    second = convex_pieces(mesh.vertices, mesh.faces, mesh.digest)
    assert second.from_cache
    chairprep.collision.clear_memory_cache()
    third = convex_pieces(mesh.vertices, mesh.faces, mesh.digest)
    assert third.from_cache  # from disk
    for (v1, f1), (v3, f3) in zip(first.pieces, third.pieces):
        np.testing.assert_array_equal(v1, v3)
        np.testing.assert_array_equal(f1, f3)


def test_decomposition_pieces_cover_the_mesh():
    mesh = chairprep.load_mesh(example("toy_chair"))
    pieces = convex_pieces(mesh.vertices, mesh.faces, mesh.digest, method="vhacd")
    all_points = np.vstack([v for v, _ in pieces.pieces])
    # Exact hulls of mesh vertices: the union's bounds are the mesh's bounds (to the f32
    # precision the decomposition runs at).
    np.testing.assert_allclose(all_points.min(axis=0), mesh.vertices.min(axis=0), atol=1e-6)
    np.testing.assert_allclose(all_points.max(axis=0), mesh.vertices.max(axis=0), atol=1e-6)


def test_result_serialises_to_json():
    result = chairprep.imagine_stable_poses(example("cuboid"), n_pitch=5, n_roll=5)
    data = json.loads(result.to_json())
    assert data["n_drops"] == 25
    assert len(data["stable_poses"]) == len(result)
    first = data["stable_poses"][0]
    np.testing.assert_allclose(first["rotation"], result[0].rotation)
    assert first["probability"] == pytest.approx(result[0].probability)


@pytest.mark.parametrize(
    "kwargs, match",
    [
        (dict(n_pitch=0), "n_pitch"),
        (dict(n_roll=2.5), "n_roll"),
        (dict(seed=-1), "seed"),
        (dict(seed=1.5), "seed"),
        (dict(friction=np.nan), "friction"),
        (dict(friction="high"), "friction"),
        (dict(dt=1.0), "dt"),
        (dict(max_time=1e9), "max_time"),
        (dict(perturbation=3), "perturbation"),
        (dict(decomposition="magic"), "decomposition"),
    ],
)
def test_bad_parameters_raise_input_error(kwargs, match):
    with pytest.raises(InputError, match=match):
        chairprep.imagine_stable_poses(example("cuboid"), **kwargs)


def test_bad_meshes_raise_mesh_error():
    v = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [np.nan, 0, 1]], float)
    f = np.array([[0, 1, 2], [0, 1, 3], [1, 2, 3], [0, 2, 3]])
    with pytest.raises(MeshError):
        chairprep.imagine_stable_poses((v, f))
    with pytest.raises(MeshError):
        chairprep.imagine_stable_poses((np.zeros((0, 3)), np.zeros((0, 3), int)))
    with pytest.raises(ValueError):
        chairprep.imagine_stable_poses("does/not/exist.obj")


def test_engine_errors_map_to_the_chairprep_tree():
    from chairprep import _engine

    with pytest.raises(MeshError, match="flat or degenerate"):
        flat = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [1, 1, 0]], float)
        _engine.imagine_stable_poses([(flat, np.array([[0, 1, 2]]))], 1.0, np.zeros(3), np.eye(3) * 0.1)
    with pytest.raises(InputError, match="mass"):
        cube = example("cuboid")
        _engine.imagine_stable_poses([(cube.vertices, cube.faces)], -1.0, np.zeros(3), np.eye(3))
    with pytest.raises(ValueError, match="shape"):
        _engine.imagine_stable_poses([(np.zeros((4, 2)), np.zeros((1, 3), np.int64))], 1.0, np.zeros(3), np.eye(3))


def test_users_mesh_is_not_modified():
    mesh = example("cuboid")
    mesh.apply_translation([1.0, 2.0, 3.0])
    before = mesh.vertices.copy(), mesh.faces.copy()
    chairprep.imagine_stable_poses(mesh, n_pitch=3, n_roll=3)
    np.testing.assert_array_equal(mesh.vertices, before[0])
    np.testing.assert_array_equal(mesh.faces, before[1])


def test_drop_rotations_settle_where_geometry_says():
    # A 0.3 x 0.2 x 0.1 cuboid released flat on each face rests on it: its centre (the mesh
    # origin) ends half the vertical extent above the table, and each drop keeps its own coset.
    mesh = chairprep.objects.cuboid((0.3, 0.2, 0.1))
    rotations = [np.eye(3), chairprep.rzyx(0, 0, np.pi / 2), chairprep.rzyx(0.3, np.pi / 2, 0)]
    result = chairprep.imagine_stable_poses(mesh, drop_rotations=rotations)
    assert result.n_drops == 3
    heights = [result[c].height for c in result.drop_cosets]
    np.testing.assert_allclose(heights, [0.05, 0.1, 0.15], atol=2e-3)
    for R, c in zip(rotations, result.drop_cosets):
        assert chairprep.perceptible_difference(result[c].rotation, R) < 0.02


@pytest.mark.parametrize("bad", [np.eye(4), np.zeros((0, 3, 3)), [[np.nan] * 3] * 3, 2 * np.eye(3), "x"])
def test_drop_rotations_are_validated(bad):
    with pytest.raises(chairprep.InputError):
        chairprep.imagine_stable_poses(chairprep.objects.cuboid(), drop_rotations=bad)


@pytest.mark.parametrize("sections", [40, 6])
def test_rolling_facets_merge_but_distinct_faces_do_not(sections):
    # A 40-gon prism lying on its side rolls from facet to facet with its centre rising
    # r(1 - cos(π/40)) = 0.2 mm: its lying poses are one, its end faces stay apart. A hexagonal
    # prism rises r(1 - cos 30°) = 8 mm between facets: nothing merges.
    from chairprep.imagination import merge_rolling

    r = 0.06
    prism = trimesh.creation.cylinder(radius=r, height=0.25, sections=sections)
    mesh = chairprep.load_mesh(prism)
    result = chairprep.imagine_stable_poses(mesh)
    merged = merge_rolling(result, mesh)
    lying = [p for p in result if p.com_height < r + 2e-3]  # on the side, not on an end (0.125 m)
    assert len(lying) >= (10 if sections == 40 else 3)
    expected = len(result) - len(lying) + 1 if sections == 40 else len(result)
    assert len(merged) == expected
    assert sum(p.count for p in merged) == sum(p.count for p in result)
    assert sum(p.probability for p in merged) == pytest.approx(1.0)
    # Every drop still points at a pose at its own resting height.
    for c_old, c_new in zip(result.drop_cosets, merged.drop_cosets):
        assert (c_old < 0) == (c_new < 0)
        if c_old >= 0:
            assert abs(result[c_old].com_height - merged[c_new].com_height) < 2e-3


def test_cube_faces_do_not_merge():
    from chairprep.imagination import merge_rolling

    mesh = chairprep.load_mesh(trimesh.creation.box(extents=(0.2, 0.2, 0.2)))
    result = chairprep.imagine_stable_poses(mesh)
    assert len(merge_rolling(result, mesh)) == len(result) == 6


def test_merge_rolling_validates_its_input():
    from chairprep.imagination import merge_rolling

    mesh = chairprep.load_mesh(chairprep.objects.cuboid())
    result = chairprep.imagine_stable_poses(mesh, n_pitch=4, n_roll=4)
    with pytest.raises(InputError):
        merge_rolling("poses", mesh)
    with pytest.raises(InputError):
        merge_rolling(result, mesh, tolerance=-1.0)
    with pytest.raises(InputError):
        merge_rolling(result, mesh, samples=1)


def test_an_observed_resting_pose_is_kept_as_a_stable_pose():
    from chairprep.imagination import with_observed_pose

    box = trimesh.creation.box(extents=(0.3, 0.2, 0.1))
    result = chairprep.imagine_stable_poses(box)
    # Resting on a face: already among the drops' poses, nothing is added.
    flat = Rotation.from_euler("x", 90, degrees=True).as_matrix()
    same, index = with_observed_pose(result, box, flat)
    assert same is result
    assert abs(result[index].rotation.T[:, 2] @ flat.T[:, 2]) > np.cos(np.radians(10))
    # Balanced on an edge (rolled 45 degrees about x): no drop ends there, so it is appended,
    # resting on z = 0 with its centre (0.1 + 0.05) sin 45 above it (half-sides 0.1 and 0.05).
    edge = Rotation.from_euler("x", 45, degrees=True).as_matrix()
    added, index = with_observed_pose(result, box, edge)
    assert index == len(result) and len(added) == len(result) + 1
    pose = added[index]
    np.testing.assert_allclose(pose.rotation, edge, atol=1e-12)
    assert lowest_vertex_height(box, pose.rotation, pose.position) == pytest.approx(0.0, abs=1e-9)
    assert pose.com_height == pytest.approx((0.1 + 0.05) * np.sqrt(0.5), abs=1e-6)
    assert pose.count == 0 and pose.probability == 0.0
    with pytest.raises(InputError):
        with_observed_pose(result, box, np.full((3, 3), np.nan))
