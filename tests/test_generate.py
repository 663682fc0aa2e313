"""Tests of chairprep.objects.generate: seeded child-size objects and their ground truth.

Expectations come from the documented contract (units, frame, size ranges, labels) and from
geometry (closed parts, a ray down onto the seat, the centre of mass over the footprint), never
from earlier outputs of the generator.
"""

from __future__ import annotations

import warnings

import numpy as np
import pytest
import trimesh
from scipy.spatial import ConvexHull

from chairprep import load_mesh
from chairprep.objects.generate import KINDS, GeneratedObject, generate, generate_set

CHAIRS = ["four_leg_chair", "block_chair", "sled_chair", "armchair", "round_seat_chair"]
NON_CHAIRS = ["stool", "bench", "table", "box", "crate", "bowl", "bucket", "cup", "shelf", "cubby", "bed"]
SEATED = CHAIRS + ["stool", "bench"]
SEEDS = (0, 1, 2)
SIZE_SEEDS = range(12)

# (x, y, z) ranges of the axis-aligned extents, metres, from the documented dimension ranges
# (chairs: seat 0.26-0.36 plus a leaning back or rail overhang; height = seat + back).
EXTENTS = {
    "four_leg_chair": ((0.26, 0.48), (0.26, 0.36), (0.44, 0.67)),
    "block_chair": ((0.28, 0.42), (0.26, 0.36), (0.44, 0.67)),
    "sled_chair": ((0.26, 0.48), (0.26, 0.36), (0.44, 0.67)),
    "armchair": ((0.26, 0.36), (0.26, 0.36), (0.44, 0.67)),
    "round_seat_chair": ((0.26, 0.42), (0.26, 0.36), (0.44, 0.67)),
    "stool": ((0.2, 0.36), (0.2, 0.36), (0.22, 0.35)),
    "bench": ((0.6, 0.9), (0.2, 0.35), (0.22, 0.32)),
    "table": ((0.5, 0.8), (0.35, 0.65), (0.45, 0.6)),
    "box": ((0.2, 0.5), (0.2, 0.5), (0.15, 0.45)),
    "crate": ((0.3, 0.5), (0.25, 0.4), (0.2, 0.35)),
    "bowl": ((0.12, 0.24), (0.12, 0.24), (0.05, 0.1)),
    "bucket": ((0.2, 0.3), (0.2, 0.3), (0.2, 0.3)),
    "cup": ((0.06, 0.09), (0.06, 0.09), (0.07, 0.11)),
    "shelf": ((0.2, 0.3), (0.4, 0.8), (0.5, 0.9)),
    "cubby": ((0.25, 0.35), (0.5, 0.8), (0.5, 0.8)),
    "bed": ((0.8, 1.2), (0.45, 0.7), (0.35, 0.65)),
}


def parts_of(mesh: trimesh.Trimesh) -> list[trimesh.Trimesh]:
    """The primitives of a generated mesh: concatenation keeps each part's vertices separate."""
    return trimesh.Trimesh(mesh.vertices, mesh.faces, process=False).split(only_watertight=False)


def load_quietly(mesh: trimesh.Trimesh):
    """load_mesh, allowing only the documented warning about overlapping parts."""
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        result = load_mesh(mesh)
    unexpected = [str(w.message) for w in caught if "overlap" not in str(w.message)]
    assert not unexpected, unexpected
    return result


# --------------------------------------------------------------------------------------------
# API and ground truth
# --------------------------------------------------------------------------------------------


def test_kinds_and_labels():
    assert sorted(KINDS) == sorted(CHAIRS + NON_CHAIRS)
    assert all(KINDS[k] == "chair" for k in CHAIRS)
    assert all(KINDS[k] == "non_chair" for k in NON_CHAIRS)
    for kind in KINDS:
        obj = generate(kind, 3)
        assert isinstance(obj, GeneratedObject)
        assert (obj.name, obj.kind, obj.label) == (f"{kind}_s3", kind, KINDS[kind])
        assert isinstance(obj.mesh, trimesh.Trimesh)
        assert isinstance(obj.params, dict) and obj.params


@pytest.mark.parametrize("kind", sorted(KINDS))
def test_determinism(kind):
    a, b, c = generate(kind, 5), generate(kind, 5), generate(kind, 6)
    np.testing.assert_array_equal(a.mesh.vertices, b.mesh.vertices)
    np.testing.assert_array_equal(a.mesh.faces, b.mesh.faces)
    assert a.params == b.params
    assert a.mesh.vertices.shape != c.mesh.vertices.shape or not np.array_equal(a.mesh.vertices, c.mesh.vertices)
    assert a.params != c.params


def test_generate_set_is_deterministic_and_ordered():
    first = generate_set(per_kind=2, seed=4)
    second = generate_set(per_kind=2, seed=4)
    assert [o.name for o in first] == [f"{k}_s{s}" for k in KINDS for s in (4, 5)]
    for x, y in zip(first, second):
        np.testing.assert_array_equal(x.mesh.vertices, y.mesh.vertices)
    # Each member is what generate() gives for its kind and seed.
    np.testing.assert_array_equal(first[1].mesh.vertices, generate(first[1].kind, 5).mesh.vertices)
    subset = generate_set(["cup", "armchair"], per_kind=3, seed=0)
    assert [o.name for o in subset] == ["cup_s0", "cup_s1", "cup_s2", "armchair_s0", "armchair_s1", "armchair_s2"]
    assert generate_set(per_kind=0) == []


def test_kinds_with_one_seed_are_not_copies():
    # Chairs generated from one seed must not share their seat dimensions.
    heights = {generate(k, 0).seat_height for k in CHAIRS}
    assert len(heights) == len(CHAIRS)


@pytest.mark.parametrize("kind", sorted(KINDS))
def test_front_upright_and_seat_height_fields(kind):
    obj = generate(kind, 1)
    np.testing.assert_array_equal(obj.upright_rotation, np.eye(3))
    if KINDS[kind] == "chair":
        np.testing.assert_array_equal(obj.front, [1.0, 0.0, 0.0])
    else:
        assert obj.front is None
    if kind in SEATED:
        assert isinstance(obj.seat_height, float)
    else:
        assert obj.seat_height is None


# --------------------------------------------------------------------------------------------
# Geometry
# --------------------------------------------------------------------------------------------


@pytest.mark.parametrize("kind", sorted(KINDS))
@pytest.mark.parametrize("seed", SEEDS)
def test_every_part_is_a_closed_solid_and_load_mesh_accepts_it(kind, seed):
    mesh = generate(kind, seed).mesh
    parts = parts_of(mesh)
    for part in parts:
        assert part.is_watertight and part.is_winding_consistent
        assert part.volume > 0.0  # outward normals
    if kind == "crate":
        assert len(parts) == 5
    if kind in ("box", "bowl", "bucket", "cup"):
        assert len(parts) == 1
    loaded = load_quietly(mesh)
    assert loaded.watertight
    assert loaded.mass_properties.volume == pytest.approx(sum(p.volume for p in parts), rel=0.05)


@pytest.mark.parametrize("kind", sorted(KINDS))
def test_resting_on_the_floor_and_centred(kind):
    for seed in SEEDS:
        low, high = generate(kind, seed).mesh.bounds
        assert abs(low[2]) <= 1e-9
        np.testing.assert_allclose((low[:2] + high[:2]) / 2, 0.0, atol=1e-9)


@pytest.mark.parametrize("kind", sorted(KINDS))
def test_realistic_size(kind):
    for seed in SIZE_SEEDS:
        obj = generate(kind, seed)
        extents = obj.mesh.extents
        for axis, (lo, hi) in enumerate(EXTENTS[kind]):
            assert lo - 1e-9 <= extents[axis] <= hi + 1e-9, (obj.name, axis, extents)
        if KINDS[kind] == "chair":
            assert 0.22 <= obj.seat_height <= 0.32
            assert extents[2] < 0.75
            assert 0.22 - 1e-9 <= extents[2] - obj.seat_height <= 0.35 + 1e-9  # the backrest
        if kind == "table":
            assert 0.45 <= obj.params["top_height"] <= 0.6
            assert extents[2] == pytest.approx(obj.params["top_height"])
        if kind == "bed":
            assert 0.2 <= obj.params["mattress_top"] <= 0.3
        if kind == "four_leg_chair":
            assert 0.0 <= obj.params["back_slant_deg"] <= 15.0
        if kind == "crate":
            assert 0.012 <= obj.params["wall"] <= 0.018
        if kind == "shelf":
            assert obj.params["boards"] in (3, 4)
            assert len(parts_of(obj.mesh)) == 3 + obj.params["boards"]


@pytest.mark.parametrize("kind", SEATED)
def test_seat_top_is_at_seat_height(kind):
    for seed in SEEDS:
        obj = generate(kind, seed)
        mesh = obj.mesh
        # A point over the front of a chair's seat (the back is at -x), the middle of a stool or bench.
        x = mesh.bounds[1, 0] - 0.08 if kind in CHAIRS else 0.0
        hits, _, _ = mesh.ray.intersects_location([[x, 0.0, 2.0]], [[0.0, 0.0, -1.0]])
        assert len(hits)
        assert hits[:, 2].max() == pytest.approx(obj.seat_height, abs=1e-9)


@pytest.mark.parametrize("kind", CHAIRS)
def test_back_is_behind_the_seat(kind):
    for seed in SEEDS:
        obj = generate(kind, seed)
        v = obj.mesh.vertices
        # Armrests stay below 0.18 m above the seat; higher up there is only the backrest.
        high = v[v[:, 2] > obj.seat_height + 0.2]
        assert len(high)
        assert np.all(high @ obj.front < 0.0)


@pytest.mark.parametrize("kind", sorted(KINDS))
def test_upright_pose_stands_on_its_base(kind):
    for seed in SEEDS:
        obj = generate(kind, seed)
        mesh = obj.mesh.copy()
        T = np.eye(4)
        T[:3, :3] = obj.upright_rotation
        mesh.apply_transform(T)
        contact = mesh.vertices[mesh.vertices[:, 2] <= 1e-9][:, :2]
        hull = ConvexHull(contact)
        com = mesh.center_mass[:2]
        # Inside the footprint with at least 1 cm to spare: it neither tips nor balances.
        assert np.all(hull.equations[:, :2] @ com + hull.equations[:, 2] < -0.01), obj.name


# --------------------------------------------------------------------------------------------
# Errors
# --------------------------------------------------------------------------------------------


def test_unknown_kind_is_a_clear_error():
    with pytest.raises(ValueError, match=r"unknown object kind 'sofa'.*four_leg_chair"):
        generate("sofa")
    with pytest.raises(ValueError, match="unknown object kind"):
        generate_set(["cup", "sofa"])


@pytest.mark.parametrize("seed", [-1, 1.5, True, "3", None])
def test_bad_seed(seed):
    with pytest.raises(ValueError, match="seed must be a non-negative integer"):
        generate("cup", seed)
    with pytest.raises(ValueError, match="seed must be a non-negative integer"):
        generate_set(seed=seed)


def test_bad_per_kind():
    with pytest.raises(ValueError, match="per_kind"):
        generate_set(per_kind=-1)


def test_numpy_integer_seed():
    np.testing.assert_array_equal(generate("bench", np.int64(2)).mesh.vertices, generate("bench", 2).mesh.vertices)
