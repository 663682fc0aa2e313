"""Tests of chairprep.mesh: intake, validation, canonicalisation and mass properties.

Expectations come from geometry (cuboid, sphere and cylinder formulas, rigid-motion invariance)
and from the documented contracts (ascending canonical extents, digest definition), never from
earlier outputs of the code under test.
"""

from __future__ import annotations

import hashlib
import warnings
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np
import pytest
import trimesh
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from scipy.spatial import cKDTree
from scipy.spatial.transform import Rotation

from chairprep.errors import ChairprepError, InputError, MeshError
from chairprep.mesh import MassProperties, Mesh, load_mesh, mass_properties

DENSITY = 600.0
CALIBRATION = Path(__file__).resolve().parents[1].parent / "shared" / "data" / "calibration"
CHAIRS = sorted(p for p in CALIBRATION.glob("chair_*/chair_*.obj") if not p.stem.endswith("_vhacd"))


# --------------------------------------------------------------------------------------------
# helpers
# --------------------------------------------------------------------------------------------


def box(extents=(0.5, 0.3, 0.4), transform=None) -> trimesh.Trimesh:
    mesh = trimesh.creation.box(extents=extents)
    if transform is not None:
        mesh.apply_transform(transform)
    return mesh


def rigid(seed: int, translation_scale: float = 2.0) -> np.ndarray:
    rng = np.random.default_rng(seed)
    T = np.eye(4)
    T[:3, :3] = Rotation.random(random_state=seed).as_matrix()
    T[:3, 3] = rng.normal(scale=translation_scale, size=3)
    return T


def cuboid_inertia(mass: float, a: float, b: float, c: float) -> np.ndarray:
    """Inertia of a solid cuboid with edges a, b, c along x, y, z, about its centre."""
    return np.diag([mass * (b**2 + c**2) / 12, mass * (a**2 + c**2) / 12, mass * (a**2 + b**2) / 12])


def apply(T: np.ndarray, points: np.ndarray) -> np.ndarray:
    return points @ T[:3, :3].T + T[:3, 3]


def same_point_sets(a: np.ndarray, b: np.ndarray, atol: float) -> bool:
    if a.shape != b.shape:
        return False
    d_ab, _ = cKDTree(b).query(a)
    d_ba, _ = cKDTree(a).query(b)
    return bool(max(d_ab.max(), d_ba.max()) <= atol)


def remove_side(mesh: trimesh.Trimesh, normal) -> trimesh.Trimesh:
    """The mesh without the faces whose normal is ``normal`` (a whole box side)."""
    keep = ~np.all(np.isclose(mesh.face_normals, normal, atol=1e-9), axis=1)
    assert (~keep).sum() == 2
    return trimesh.Trimesh(mesh.vertices.copy(), mesh.faces[keep].copy(), process=False)


def load_quietly(source, **kwargs) -> Mesh:
    """load_mesh with every warning an error: for inputs that must not warn."""
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        return load_mesh(source, **kwargs)


def urdf_inertial(path: Path) -> tuple[float, np.ndarray]:
    inertial = ET.parse(path).getroot().find("link/inertial")
    mass = float(inertial.find("mass").get("value"))
    origin = np.array(inertial.find("origin").get("xyz").split(), dtype=float)
    return mass, origin


# --------------------------------------------------------------------------------------------
# a box: extents, exact mass properties, canonical frame
# --------------------------------------------------------------------------------------------


def test_box_loads_with_exact_mass_properties():
    a, b, c = 0.5, 0.3, 0.4
    mesh = load_quietly(box((a, b, c)))
    props = mesh.mass_properties

    assert isinstance(mesh, Mesh) and isinstance(props, MassProperties)
    assert mesh.watertight
    assert props.method == "exact"
    assert mesh.name == "mesh"
    # canonical contract: OBB extents ascending along x, y, z
    np.testing.assert_allclose(mesh.extents, sorted((a, b, c)), atol=1e-12)
    # AABB centred on the origin
    np.testing.assert_allclose(mesh.vertices.min(axis=0), -mesh.vertices.max(axis=0), atol=1e-12)

    volume = a * b * c
    assert props.volume == pytest.approx(volume, rel=1e-12)
    assert props.mass == pytest.approx(DENSITY * volume, rel=1e-12)
    assert props.density == DENSITY
    np.testing.assert_allclose(props.center_of_mass, 0.0, atol=1e-12)
    expected = cuboid_inertia(DENSITY * volume, *mesh.extents)
    np.testing.assert_allclose(props.inertia, expected, atol=1e-12)

    assert mesh.vertices.dtype == np.float64 and mesh.vertices.shape == (8, 3)
    assert mesh.faces.dtype == np.int64 and mesh.faces.shape == (12, 3)


def test_name_defaults_and_override(tmp_path):
    path = tmp_path / "stool.stl"
    box().export(path)
    assert load_quietly(path).name == "stool"
    assert load_quietly(path, name="my stool").name == "my stool"
    assert load_quietly(box(), name="seat").name == "seat"
    with pytest.raises(InputError, match="name"):
        load_mesh(box(), name="")


def test_density_scales_mass_not_volume():
    light = load_quietly(box(), density=100.0)
    heavy = load_quietly(box(), density=1000.0)
    assert heavy.mass_properties.volume == pytest.approx(light.mass_properties.volume)
    assert heavy.mass_properties.mass == pytest.approx(10 * light.mass_properties.mass)
    np.testing.assert_allclose(heavy.mass_properties.inertia, 10 * light.mass_properties.inertia, atol=1e-12)


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_rotated_translated_box_canonicalises_like_the_aligned_one(seed):
    T_world = rigid(seed)
    aligned = load_quietly(box())
    posed_source = box(transform=T_world)
    posed = load_quietly(posed_source)

    np.testing.assert_allclose(posed.extents, aligned.extents, atol=1e-9)
    np.testing.assert_allclose(
        np.linalg.eigvalsh(posed.mass_properties.inertia),
        np.linalg.eigvalsh(aligned.mass_properties.inertia),
        atol=1e-9,
    )
    # the same vertex set up to the box's axis-sign symmetries
    assert same_point_sets(np.abs(posed.vertices), np.abs(aligned.vertices), atol=1e-9)

    # T_canonical_from_file is a proper rigid transform mapping the file vertices onto vertices
    T = posed.T_canonical_from_file
    assert T.shape == (4, 4) and T.dtype == np.float64
    np.testing.assert_allclose(T[:3, :3] @ T[:3, :3].T, np.eye(3), atol=1e-12)
    assert np.linalg.det(T[:3, :3]) == pytest.approx(1.0)
    np.testing.assert_allclose(T[3], [0, 0, 0, 1])
    assert same_point_sets(apply(T, np.asarray(posed_source.vertices)), posed.vertices, atol=1e-9)
    np.testing.assert_allclose(posed.T_file_from_canonical @ T, np.eye(4), atol=1e-12)

    # back in the file frame the centre of mass is where the box was put
    in_file = posed.mass_properties.transformed(posed.T_file_from_canonical)
    np.testing.assert_allclose(in_file.center_of_mass, T_world[:3, 3], atol=1e-9)
    R = T_world[:3, :3]
    expected = R @ cuboid_inertia(DENSITY * 0.06, 0.5, 0.3, 0.4) @ R.T
    np.testing.assert_allclose(in_file.inertia, expected, atol=1e-9)


def test_scale_converts_units_and_file_frame_is_scaled():
    millimetres = box((500.0, 300.0, 400.0), transform=rigid(3, translation_scale=800.0))
    mesh = load_quietly(millimetres, scale=0.001)
    np.testing.assert_allclose(mesh.extents, [0.3, 0.4, 0.5], atol=1e-9)
    assert mesh.mass_properties.mass == pytest.approx(DENSITY * 0.06)
    # the file frame is the source coordinates times scale
    file_points = np.asarray(millimetres.vertices) * 0.001
    assert same_point_sets(apply(mesh.T_canonical_from_file, file_points), mesh.vertices, atol=1e-9)


# --------------------------------------------------------------------------------------------
# analytic solids
# --------------------------------------------------------------------------------------------


def test_sphere_mass_and_inertia():
    r = 0.25
    mesh = load_quietly(trimesh.creation.icosphere(subdivisions=5, radius=r))
    props = mesh.mass_properties
    mass = DENSITY * 4.0 / 3.0 * np.pi * r**3
    assert props.method == "exact"
    # an inscribed polyhedron: a hair lighter than the sphere
    assert props.mass == pytest.approx(mass, rel=3e-3)
    assert props.mass < mass
    np.testing.assert_allclose(props.center_of_mass, 0.0, atol=1e-9)
    np.testing.assert_allclose(np.linalg.eigvalsh(props.inertia), [0.4 * mass * r**2] * 3, rtol=6e-3)
    np.testing.assert_allclose(mesh.extents, [2 * r] * 3, rtol=1e-3)


def test_cylinder_mass_and_inertia():
    r, h = 0.1, 0.5
    mesh = load_quietly(trimesh.creation.cylinder(radius=r, height=h, sections=256))
    props = mesh.mass_properties
    mass = DENSITY * np.pi * r**2 * h
    assert props.mass == pytest.approx(mass, rel=1e-3)
    axial = 0.5 * mass * r**2
    transverse = mass * (3 * r**2 + h**2) / 12
    np.testing.assert_allclose(np.linalg.eigvalsh(props.inertia), sorted([axial, transverse, transverse]), rtol=2e-3)
    # the cylinder axis is the longest extent, so canonical z
    assert mesh.extents[2] == pytest.approx(h)
    assert props.inertia[2, 2] == pytest.approx(axial, rel=2e-3)


def test_mass_properties_helper_reports_in_the_given_frame():
    T = rigid(7)
    source = box((0.2, 0.6, 0.3), transform=T)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        props = mass_properties(source.vertices, source.faces, density=800.0)
    mass = 800.0 * 0.2 * 0.6 * 0.3
    assert props.method == "exact"
    assert props.mass == pytest.approx(mass)
    np.testing.assert_allclose(props.center_of_mass, T[:3, 3], atol=1e-9)
    R = T[:3, :3]
    np.testing.assert_allclose(props.inertia, R @ cuboid_inertia(mass, 0.2, 0.6, 0.3) @ R.T, atol=1e-9)


def test_mass_properties_transformed_round_trip():
    props = load_quietly(box()).mass_properties
    T = rigid(11)
    back = props.transformed(T).transformed(np.linalg.inv(T))
    np.testing.assert_allclose(back.center_of_mass, props.center_of_mass, atol=1e-12)
    np.testing.assert_allclose(back.inertia, props.inertia, atol=1e-12)
    with pytest.raises(InputError, match="rigid"):
        props.transformed(np.diag([2.0, 1.0, 1.0, 1.0]))


# --------------------------------------------------------------------------------------------
# open meshes: the voxel method
# --------------------------------------------------------------------------------------------


@pytest.mark.parametrize("missing", ["one triangle", "one side"])
def test_voxel_mass_of_an_open_box(missing):
    a, b, c = 0.6, 0.5, 0.4
    closed = box((a, b, c))
    if missing == "one side":
        open_box = remove_side(closed, [0, 0, 1])
    else:
        open_box = trimesh.Trimesh(closed.vertices.copy(), closed.faces[1:].copy(), process=False)
    with pytest.warns(UserWarning, match="not watertight"):
        mesh = load_mesh(open_box)
    props = mesh.mass_properties
    mass = DENSITY * a * b * c
    assert props.method == "voxel"
    assert not mesh.watertight
    assert any("voxel" in w for w in mesh.warnings)
    assert props.mass == pytest.approx(mass, rel=0.05)
    assert props.volume == pytest.approx(a * b * c, rel=0.05)
    # canonical origin is the box centre, where the filled box has its centre of mass
    assert np.linalg.norm(props.center_of_mass) < 0.02 * a
    expected = np.sort(np.diag(cuboid_inertia(mass, a, b, c)))
    np.testing.assert_allclose(np.linalg.eigvalsh(props.inertia), expected, rtol=0.08)


def test_voxel_mass_properties_helper_in_file_frame():
    T = rigid(5)
    open_box = remove_side(box((0.4, 0.4, 0.3)), [1, 0, 0])
    open_box.apply_transform(T)
    with pytest.warns(UserWarning, match="voxel"):
        props = mass_properties(open_box.vertices, open_box.faces)
    assert props.method == "voxel"
    assert props.mass == pytest.approx(DENSITY * 0.4 * 0.4 * 0.3, rel=0.05)
    np.testing.assert_allclose(props.center_of_mass, T[:3, 3], atol=0.01)


def test_overlapping_closed_parts_are_not_counted_twice():
    # a plus sign of two bars: exact integrals would count the 0.2 m cube in the middle twice
    bars = trimesh.util.concatenate([box((1.0, 0.2, 0.2)), box((0.2, 1.0, 0.2))])
    with pytest.warns(UserWarning, match="overlap"):
        mesh = load_mesh(bars)
    union = 2 * 1.0 * 0.2 * 0.2 - 0.2**3
    assert mesh.mass_properties.method == "voxel"
    assert mesh.mass_properties.mass == pytest.approx(DENSITY * union, rel=0.03)


def test_touching_closed_parts_keep_exact_mass():
    seat = box((0.45, 0.45, 0.05), transform=trimesh.transformations.translation_matrix([0, 0, 0.475]))
    leg = box((0.05, 0.05, 0.45), transform=trimesh.transformations.translation_matrix([0, 0, 0.225]))
    mesh = load_quietly(trimesh.util.concatenate([seat, leg]))
    assert mesh.mass_properties.method == "exact"
    assert mesh.mass_properties.mass == pytest.approx(DENSITY * (0.45 * 0.45 * 0.05 + 0.05 * 0.05 * 0.45))
    assert any("merged 2 touching parts" in w for w in mesh.warnings)
    np.testing.assert_allclose(mesh.extents, [0.45, 0.45, 0.5], atol=1e-9)


def test_boxes_stacked_on_a_shared_face_are_one_closed_solid():
    lower = box((0.3, 0.4, 0.5))
    upper = box((0.3, 0.4, 0.5), transform=trimesh.transformations.translation_matrix([0, 0, 0.5]))
    mesh = load_quietly(trimesh.util.concatenate([lower, upper]))
    assert mesh.watertight
    assert mesh.mass_properties.method == "exact"
    assert mesh.mass_properties.mass == pytest.approx(DENSITY * 0.12)
    np.testing.assert_allclose(mesh.extents, [0.3, 0.4, 1.0], atol=1e-9)


# --------------------------------------------------------------------------------------------
# files and scenes
# --------------------------------------------------------------------------------------------


@pytest.mark.parametrize("ext", ["obj", "stl", "ply", "off", "glb", "gltf"])
def test_file_format_round_trip(tmp_path, ext):
    T = rigid(4, translation_scale=0.5)
    source = box(transform=T)
    if ext == "gltf":
        # JSON plus separate buffer files; written by hand because trimesh's own file export
        # leaves a handle open (a ResourceWarning under -W error).
        for name, data in source.export(file_type="gltf").items():
            (tmp_path / name).write_bytes(data)
        path = next(tmp_path.glob("*.gltf"))
    else:
        path = tmp_path / f"seat.{ext}"
        source.export(path)
    mesh = load_quietly(path)
    assert mesh.name == path.stem
    np.testing.assert_allclose(mesh.extents, [0.3, 0.4, 0.5], atol=1e-6)
    assert mesh.mass_properties.method == "exact"
    assert mesh.mass_properties.mass == pytest.approx(DENSITY * 0.06, rel=1e-6)
    in_file = mesh.mass_properties.transformed(mesh.T_file_from_canonical)
    np.testing.assert_allclose(in_file.center_of_mass, T[:3, 3], atol=1e-6)
    # str paths work as well as PathLike
    assert load_quietly(str(path)).digest == mesh.digest


def test_two_part_glb_scene_is_merged(tmp_path):
    scene = trimesh.Scene()
    scene.add_geometry(box((0.45, 0.45, 0.05)), node_name="seat", geom_name="seat",
                       transform=trimesh.transformations.translation_matrix([0, 0, 0.475]))
    scene.add_geometry(box((0.05, 0.05, 0.45)), node_name="leg", geom_name="leg",
                       transform=trimesh.transformations.translation_matrix([0, 0, 0.225]))
    path = tmp_path / "stool.glb"
    scene.export(path)
    mesh = load_quietly(path)
    assert mesh.name == "stool"
    np.testing.assert_allclose(mesh.extents, [0.45, 0.45, 0.5], atol=1e-6)
    assert mesh.mass_properties.mass == pytest.approx(DENSITY * (0.45 * 0.45 * 0.05 + 0.05 * 0.05 * 0.45), rel=1e-6)
    assert any("scene geometries" in w for w in mesh.warnings)
    assert any("merged 2 touching parts" in w for w in mesh.warnings)


def test_in_memory_scene_applies_instance_transforms_and_is_not_modified():
    part = box((0.3, 0.4, 0.5))
    scene = trimesh.Scene()
    scene.add_geometry(part, node_name="a", geom_name="block")
    scene.add_geometry(part, node_name="b", geom_name="block",
                       transform=trimesh.transformations.translation_matrix([0, 0, 0.5]))
    before = {name: np.array(g.vertices) for name, g in scene.geometry.items()}
    mesh = load_quietly(scene)
    np.testing.assert_allclose(mesh.extents, [0.3, 0.4, 1.0], atol=1e-9)
    assert mesh.mass_properties.mass == pytest.approx(DENSITY * 0.12)
    for name, g in scene.geometry.items():
        np.testing.assert_array_equal(g.vertices, before[name])


# --------------------------------------------------------------------------------------------
# bad input
# --------------------------------------------------------------------------------------------


def test_errors_are_value_errors():
    assert issubclass(MeshError, InputError)
    assert issubclass(MeshError, ValueError)
    assert issubclass(MeshError, ChairprepError)
    with pytest.raises(ValueError):
        load_mesh((np.zeros((3, 2)), np.array([[0, 1, 2]])))


def test_missing_file(tmp_path):
    with pytest.raises(MeshError, match="not found"):
        load_mesh(tmp_path / "nowhere.obj")


def test_directory_is_not_a_file(tmp_path):
    folder = tmp_path / "folder.obj"
    folder.mkdir()
    with pytest.raises(MeshError, match="not a file"):
        load_mesh(folder)


def test_unknown_extension(tmp_path):
    path = tmp_path / "chair.xyz"
    path.write_text("1 2 3\n")
    with pytest.raises(MeshError, match=r"extension '\.xyz'.*\.obj"):
        load_mesh(path)


def test_unreadable_file(tmp_path):
    path = tmp_path / "broken.glb"
    path.write_bytes(b"this is not a binary glTF file" * 4)
    with pytest.raises(MeshError, match="could not read"):
        load_mesh(path)


@pytest.mark.parametrize("kind", ["empty obj", "point cloud ply", "garbage stl"])
def test_files_without_triangles(tmp_path, kind):
    if kind == "empty obj":
        path = tmp_path / "empty.obj"
        path.write_text("")
    elif kind == "point cloud ply":
        path = tmp_path / "scan.ply"
        trimesh.PointCloud(np.random.default_rng(0).random((50, 3))).export(path)
    else:
        path = tmp_path / "garbage.stl"
        path.write_bytes(b"definitely not an STL file " * 8)
    with pytest.raises(MeshError, match="no triangles"):
        load_mesh(path)


def test_unsupported_source_type():
    with pytest.raises(MeshError, match="cannot read a mesh from a int"):
        load_mesh(42)


GOOD_V = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [0, 0, 1]], dtype=float)
GOOD_F = np.array([[0, 2, 1], [0, 1, 3], [0, 3, 2], [1, 2, 3]])


@pytest.mark.parametrize(
    "vertices, faces, match",
    [
        (GOOD_V[:, :2], GOOD_F, r"vertices must have shape \(n, 3\)"),
        (GOOD_V.reshape(-1), GOOD_F, r"vertices must have shape \(n, 3\)"),
        (np.zeros((0, 3)), GOOD_F, r"vertices must have shape"),
        (GOOD_V.astype(complex), GOOD_F, "vertices must be real"),
        (GOOD_V.astype(bool), GOOD_F, "vertices must be real"),
        (GOOD_V.astype(str), GOOD_F, "vertices must be real"),
        (GOOD_V, GOOD_F.astype(float), "faces must be an integer array"),
        (GOOD_V, np.array([[0, 1, 2, 3]]), "triangulate"),
        (GOOD_V, GOOD_F.reshape(-1), r"faces must have shape \(m, 3\)"),
        (GOOD_V, np.zeros((0, 3), dtype=int), "no faces"),
        (GOOD_V, np.array([[0, 1, 4]]), r"indices must lie in \[0, 3\]"),
        (GOOD_V, np.array([[0, 1, -1]]), r"indices must lie in \[0, 3\]"),
    ],
)
def test_bad_arrays(vertices, faces, match):
    with pytest.raises(MeshError, match=match):
        load_mesh((vertices, faces))


def test_tuple_of_wrong_length():
    with pytest.raises(MeshError, match=r"\(vertices, faces\)"):
        load_mesh((GOOD_V, GOOD_F, GOOD_F))


@pytest.mark.parametrize("bad", [np.nan, np.inf, -np.inf])
def test_non_finite_vertices(bad):
    vertices = GOOD_V.copy()
    vertices[2, 1] = bad
    with pytest.raises(MeshError, match="NaN or infinite.*index 2"):
        load_mesh((vertices, GOOD_F))


def test_scale_overflow_is_reported():
    with pytest.raises(MeshError, match="after multiplying by scale"):
        load_mesh((GOOD_V * 1e300, GOOD_F), scale=1e10)


def test_only_degenerate_faces():
    faces = np.array([[0, 0, 1], [1, 2, 2], [3, 3, 3]])
    with pytest.raises(MeshError, match="no usable faces"):
        load_mesh((GOOD_V, faces))


def test_flat_quad():
    vertices = np.array([[0, 0, 0], [1, 0, 0], [1, 1, 0], [0, 1, 0]], dtype=float)
    faces = np.array([[0, 1, 2], [0, 2, 3]])
    with pytest.raises(MeshError, match="one plane"):
        load_mesh((vertices, faces))


def test_flat_quad_tilted_and_double_sided():
    vertices = np.array([[0, 0, 0], [1, 0, 0], [1, 1, 0], [0, 1, 0]], dtype=float)
    faces = np.array([[0, 1, 2], [0, 2, 3], [0, 2, 1], [0, 3, 2]])
    with pytest.raises(MeshError, match="zero volume"):
        load_mesh((apply(rigid(9), vertices), faces))


def test_nearly_collinear():
    vertices = np.array([[0, 0, 0], [1, 0, 0], [0.5, 1e-7, 0], [0.5, 0, 1e-7]])
    with pytest.raises(MeshError, match="on a line"):
        load_mesh((vertices, GOOD_F))


def test_too_small():
    with pytest.raises(MeshError, match="below min_extent=0.01 m"):
        load_mesh(box((0.005, 0.004, 0.003)))


def test_millimetres_suggest_scale_0_001():
    with pytest.raises(MeshError, match=r"above max_extent.*millimetres, pass scale=0\.001"):
        load_mesh(box((500.0, 450.0, 900.0)))


def test_centimetres_suggest_scale_0_01_first():
    with pytest.raises(MeshError, match=r"centimetres, pass scale=0\.01 .*millimetres, pass scale=0\.001"):
        load_mesh(box((50.0, 45.0, 90.0)))


def test_extent_limits_are_configurable():
    mesh = load_quietly(box((0.005, 0.004, 0.003)), min_extent=0.001)
    assert mesh.extents[2] == pytest.approx(0.005)
    with pytest.raises(MeshError, match="above max_extent=0.4 m"):
        load_mesh(box(), max_extent=0.4)


@pytest.mark.parametrize("n_objects", [2, 3])
def test_far_apart_objects(n_objects):
    parts = [box((0.3, 0.3, 0.3), transform=trimesh.transformations.translation_matrix([1.3 * k, 0, 0]))
             for k in range(n_objects)]
    with pytest.raises(MeshError, match=f"{n_objects} separate objects"):
        load_mesh(trimesh.util.concatenate(parts))


def test_close_parts_are_one_object():
    # a 1 cm gap on a 0.61 m object is under 2 % of the largest extent
    shifted = trimesh.transformations.translation_matrix([0.31, 0, 0])
    parts = [box((0.3, 0.3, 0.3)), box((0.3, 0.3, 0.3), transform=shifted)]
    mesh = load_quietly(trimesh.util.concatenate(parts))
    assert any("merged 2 touching parts" in w for w in mesh.warnings)
    assert mesh.mass_properties.mass == pytest.approx(DENSITY * 2 * 0.027)


@pytest.mark.parametrize(
    "kwargs, match",
    [
        ({"density": -1.0}, "density"),
        ({"density": 0.0}, "density"),
        ({"density": float("nan")}, "density"),
        ({"density": "heavy"}, "density"),
        ({"scale": 0.0}, "scale"),
        ({"scale": float("inf")}, "scale"),
        ({"max_faces": 3}, "max_faces"),
        ({"max_faces": 100.5}, "max_faces"),
        ({"min_extent": 2.0, "max_extent": 1.0}, "min_extent"),
    ],
)
def test_bad_arguments(kwargs, match):
    with pytest.raises(InputError, match=match):
        load_mesh(box(), **kwargs)


# --------------------------------------------------------------------------------------------
# the caller's data, cleaning, decimation, determinism
# --------------------------------------------------------------------------------------------


def test_callers_trimesh_is_not_modified():
    # inconsistent winding and an inverted part: intake has something to repair
    source = box(transform=rigid(2))
    faces = np.array(source.faces)
    faces[:3] = faces[:3, ::-1]
    source = trimesh.Trimesh(np.array(source.vertices), faces, process=False)
    vertices_before = np.array(source.vertices)
    faces_before = np.array(source.faces)
    hash_before = source.__hash__()
    mesh = load_quietly(source, scale=2.0)
    assert mesh.mass_properties.method == "exact"
    assert mesh.mass_properties.mass == pytest.approx(DENSITY * 0.06 * 8)
    np.testing.assert_array_equal(source.vertices, vertices_before)
    np.testing.assert_array_equal(source.faces, faces_before)
    assert source.__hash__() == hash_before


def test_callers_arrays_are_not_modified():
    vertices = np.array(box().vertices) * 10.0
    faces = np.array(box().faces)
    v0, f0 = vertices.copy(), faces.copy()
    load_quietly((vertices, faces), scale=0.1)
    np.testing.assert_array_equal(vertices, v0)
    np.testing.assert_array_equal(faces, f0)
    assert vertices.flags.writeable and faces.flags.writeable


def test_cleaning_is_recorded():
    source = box()
    faces = np.vstack([source.faces, source.faces[:1], [[0, 0, 1]]])
    mesh = load_quietly((np.array(source.vertices), faces))
    assert mesh.mass_properties.method == "exact"
    assert len(mesh.faces) == 12
    assert "removed 1 zero-area faces" in mesh.warnings
    assert "removed 1 duplicate faces" in mesh.warnings


def test_stl_style_unshared_vertices_are_merged():
    source = box()
    triangles = np.asarray(source.triangles).reshape(-1, 3)
    faces = np.arange(len(triangles)).reshape(-1, 3)
    mesh = load_quietly((triangles, faces))
    assert len(mesh.vertices) == 8
    assert mesh.watertight


def test_decimation_warns_and_respects_max_faces():
    r = 0.3
    sphere = trimesh.creation.icosphere(subdivisions=5, radius=r)
    assert len(sphere.faces) > 2000
    with pytest.warns(UserWarning, match="simplified from 20480"):
        mesh = load_mesh(sphere, max_faces=2000)
    assert len(mesh.faces) <= 2000
    assert any("quadric decimation" in w for w in mesh.warnings)
    assert mesh.mass_properties.mass == pytest.approx(DENSITY * 4 / 3 * np.pi * r**3, rel=0.02)


def test_canonicalisation_is_deterministic(tmp_path):
    path = tmp_path / "posed.obj"
    box(transform=rigid(8)).export(path)
    first, second = load_quietly(path), load_quietly(path)
    assert first.digest == second.digest
    assert first.vertices.tobytes() == second.vertices.tobytes()
    assert first.T_canonical_from_file.tobytes() == second.T_canonical_from_file.tobytes()
    assert first.mass_properties.inertia.tobytes() == second.mass_properties.inertia.tobytes()


def test_digest_is_sha256_of_canonical_arrays():
    mesh = load_quietly(box(transform=rigid(12)))
    expected = hashlib.sha256(
        mesh.vertices.astype("<f8").tobytes() + mesh.faces.astype("<i8").tobytes()
    ).hexdigest()
    assert mesh.digest == expected
    assert load_quietly(box((0.5, 0.3, 0.41))).digest != mesh.digest


def test_arrays_are_read_only_and_to_trimesh_copies():
    mesh = load_quietly(box())
    for array in (mesh.vertices, mesh.faces, mesh.T_canonical_from_file,
                  mesh.mass_properties.center_of_mass, mesh.mass_properties.inertia):
        with pytest.raises(ValueError):
            array[0] = 1
    copy = mesh.to_trimesh()
    assert isinstance(copy, trimesh.Trimesh)
    np.testing.assert_array_equal(copy.vertices, mesh.vertices)
    copy.vertices[0] = [9.0, 9.0, 9.0]
    assert not np.any(mesh.vertices == 9.0)
    with pytest.raises(Exception):
        mesh.name = "other"  # frozen


# a fixed asymmetric convex body: canonicalisation should not depend on how it was posed
_HULL = trimesh.convex.convex_hull(np.random.default_rng(1).normal(size=(40, 3)) * [0.3, 0.2, 0.1])
_HULL_CANONICAL = load_mesh(_HULL)


@settings(max_examples=15, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(
    rotation_seed=st.integers(min_value=0, max_value=2**31 - 1),
    translation=st.tuples(*[st.floats(min_value=-3.0, max_value=3.0)] * 3),
)
def test_canonical_frame_is_independent_of_the_pose(rotation_seed, translation):
    T = np.eye(4)
    T[:3, :3] = Rotation.random(random_state=rotation_seed).as_matrix()
    T[:3, 3] = translation
    posed = load_quietly((apply(T, np.asarray(_HULL.vertices)), np.asarray(_HULL.faces)))
    ref = _HULL_CANONICAL
    assert posed.mass_properties.mass == pytest.approx(ref.mass_properties.mass, rel=1e-9)
    np.testing.assert_allclose(posed.extents, ref.extents, atol=1e-9)
    assert same_point_sets(posed.vertices, ref.vertices, atol=1e-7)
    np.testing.assert_allclose(posed.mass_properties.inertia, ref.mass_properties.inertia, atol=1e-9)
    # and the transform composes: canonical-from-posed-file equals canonical-from-original @ T^-1
    np.testing.assert_allclose(
        posed.T_canonical_from_file, ref.T_canonical_from_file @ np.linalg.inv(T), atol=1e-7
    )


# --------------------------------------------------------------------------------------------
# the reference chairs (development checkout only)
# --------------------------------------------------------------------------------------------


@pytest.mark.parametrize("path", CHAIRS or [None], ids=[p.stem for p in CHAIRS] or ["absent"])
def test_reference_chairs_load(path):
    if path is None:
        pytest.skip(f"reference chairs not found in {CALIBRATION} (shared data is only beside a development checkout)")
    with pytest.warns(UserWarning, match="not watertight"):
        mesh = load_mesh(path)
    props = mesh.mass_properties
    assert mesh.name == path.stem
    assert props.method == "voxel" and not mesh.watertight
    assert np.all(np.diff(mesh.extents) >= 0)
    assert 0.3 < mesh.extents[2] < 3.0
    assert np.isfinite(props.mass) and props.mass > 0
    assert np.all(np.linalg.eigvalsh(props.inertia) > 0)
    # loose agreement with the authors' URDF, whose mass came from (larger) V-HACD hulls
    urdf = path.with_suffix(".urdf")
    if urdf.exists():
        urdf_mass, urdf_com = urdf_inertial(urdf)
        in_file = props.transformed(mesh.T_file_from_canonical)
        assert urdf_mass / 3 < props.mass < urdf_mass * 3
        assert np.linalg.norm(in_file.center_of_mass - urdf_com) < 0.1 * mesh.extents[2]
