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
from scipy.spatial import ConvexHull, Delaunay

import chairprep
from chairprep import load_mesh
from chairprep.objects.generate import KINDS, GeneratedObject, Handle, generate, generate_set

CHAIRS = ["four_leg_chair", "block_chair", "sled_chair", "armchair", "round_seat_chair"]
NON_CHAIRS = ["stool", "bench", "table", "box", "crate", "bowl", "bucket", "cup", "shelf", "cubby", "bed"]
SEATED = CHAIRS + ["stool", "bench"]
SEEDS = (0, 1, 2)
SIZE_SEEDS = range(12)

# (x, y, z) ranges of the axis-aligned extents, metres, from the documented dimension ranges
# (chairs: seat 0.26-0.36 plus a leaning back or rail overhang, an armchair's seat 0.26-0.32
# between its 3-5 cm armrests; height = seat + back).
EXTENTS = {
    "four_leg_chair": ((0.26, 0.48), (0.26, 0.36), (0.44, 0.67)),
    "block_chair": ((0.28, 0.42), (0.26, 0.36), (0.44, 0.67)),
    "sled_chair": ((0.26, 0.48), (0.26, 0.36), (0.44, 0.67)),
    "armchair": ((0.26, 0.36), (0.32, 0.42), (0.44, 0.67)),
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
# Grasp handles under the seat
# --------------------------------------------------------------------------------------------

# Kinds whose handles hang from the underside of a seat slab (the block chair's from pockets).
SLAB_SEATS = ["four_leg_chair", "sled_chair", "armchair", "round_seat_chair"]


def split_handles(obj: GeneratedObject):
    """(body parts, bar parts in tag_id order) of a chair generated with handles."""
    bars, body = {}, []
    for part in parts_of(obj.mesh):
        match = [h.tag_id for h in obj.handles
                 if np.allclose(part.bounds, [h.corners.min(axis=0), h.corners.max(axis=0)], rtol=0, atol=1e-12)]
        if match:
            bars[match[0]] = part
        else:
            body.append(part)
    assert sorted(bars) == [0, 1, 2, 3]
    return body, [bars[i] for i in range(4)]


def interior_overlap(a_bounds, b_bounds) -> float:
    """Smallest of the three axis overlaps of two boxes; <= 0 when their interiors are disjoint."""
    return float(np.min(np.minimum(a_bounds[1], b_bounds[1]) - np.maximum(a_bounds[0], b_bounds[0])))


def handle_box(h: Handle, lo, hi) -> np.ndarray:
    """Mesh-frame bounds of the box lo-hi given in the handle frame (handles are axis-aligned)."""
    corners = np.array([[x, y, z] for x in (lo[0], hi[0]) for y in (lo[1], hi[1]) for z in (lo[2], hi[2])])
    points = corners @ h.pose[:3, :3].T + h.pose[:3, 3]
    return np.array([points.min(axis=0), points.max(axis=0)])


@pytest.mark.parametrize("kind", CHAIRS)
@pytest.mark.parametrize("seed", SEEDS)
def test_handles_fields_and_frames(kind, seed):
    obj = generate(kind, seed)
    assert isinstance(obj.handles, tuple) and len(obj.handles) == 4
    assert [h.tag_id for h in obj.handles] == [0, 1, 2, 3]
    for h in obj.handles:
        assert isinstance(h, Handle)
        assert h.pose.dtype == np.float64 and h.pose.shape == (4, 4) and not h.pose.flags.writeable
        assert h.size.dtype == np.float64 and h.size.shape == (3,) and not h.size.flags.writeable
        np.testing.assert_array_equal(h.pose[3], [0.0, 0.0, 0.0, 1.0])
        R = h.pose[:3, :3]
        np.testing.assert_allclose(R.T @ R, np.eye(3), atol=1e-12)
        assert np.linalg.det(R) == pytest.approx(1.0, abs=1e-12)
        np.testing.assert_allclose(R[:, 2], [0.0, 0.0, -1.0], atol=1e-12)  # the tag faces down
        # A bar 6-8 cm long, 2 cm square in section; the tag fits on its bottom face.
        assert 0.06 <= h.size[0] <= 0.08
        np.testing.assert_allclose(h.size[1:], 0.02)
        assert isinstance(h.tag_size, float) and 0.0 < h.tag_size <= min(h.size[:2])
        np.testing.assert_allclose(h.tag_center, h.pose[:3, 3] + h.size[0] / 2 * R[:, 0], atol=1e-12)
    with pytest.raises(AttributeError):
        obj.handles[0].tag_id = 7


@pytest.mark.parametrize("kind", CHAIRS)
def test_one_radial_handle_at_the_middle_of_each_side_of_the_seat(kind):
    # Front, left, back, right: tag k points k * 90 degrees counter-clockwise from the front (+x).
    outward = np.array([[1.0, 0.0], [0.0, 1.0], [-1.0, 0.0], [0.0, -1.0]])
    for seed in SEEDS:
        obj = generate(kind, seed)
        p = obj.params
        depth = p.get("seat_depth", p.get("seat_diameter"))
        width = p.get("seat_width", p.get("seat_diameter"))
        # The seat's front edge is the chair's, but for a sled's runners that may stick out; the
        # footprint is centred in y and the seat is symmetric about y = 0.
        centre = np.array([obj.mesh.bounds[1, 0] - p.get("rail_overhang", 0.0) - depth / 2, 0.0])
        for h, direction in zip(obj.handles, outward):
            x_axis = h.pose[:3, 0]
            assert x_axis[2] == pytest.approx(0.0, abs=1e-12)  # horizontal
            np.testing.assert_allclose(x_axis[:2], direction, atol=1e-12)  # radial, away from the centre
            rel = h.pose[:2, 3] - centre
            tangent = np.array([-direction[1], direction[0]])
            assert rel @ tangent == pytest.approx(0.0, abs=1e-9), (obj.name, h.tag_id)  # on the mid-line
            # Distances of the bar's ends from the centre, along its outward direction.
            outer = rel @ direction + h.size[0] / 2
            inner = rel @ direction - h.size[0] / 2
            assert 0.0 < inner < outer, (obj.name, h.tag_id, inner, outer)  # the inner end toward the centre
            if kind == "round_seat_chair":
                edge = depth / 2
            elif kind == "sled_chair" and h.tag_id in (1, 3):
                edge = width / 2 - p["rail_width"]  # the runner's inner face (and its uprights')
            else:
                edge = depth / 2 if h.tag_id in (0, 2) else width / 2
            assert 0.005 <= edge - outer <= 0.025, (obj.name, h.tag_id, edge - outer)


@pytest.mark.parametrize("kind", CHAIRS)
@pytest.mark.parametrize("seed", SEEDS)
def test_handles_keep_bounding_boxes_and_lie_strictly_inside_the_hull(kind, seed):
    obj, bare = generate(kind, seed), generate(kind, seed, handles=False)
    np.testing.assert_allclose(obj.mesh.bounds, bare.mesh.bounds, rtol=0, atol=1e-9)
    np.testing.assert_allclose(np.sort(obj.mesh.bounding_box_oriented.primitive.extents),
                               np.sort(bare.mesh.bounding_box_oriented.primitive.extents), rtol=0, atol=1e-6)
    # Strictly inside the hull of the bare chair: the hull, and so every face the chair can rest
    # on, is the same with handles as without.
    hull_points = bare.mesh.convex_hull.vertices
    hull = ConvexHull(hull_points)
    corners = np.vstack([h.corners for h in obj.handles])
    assert np.all(hull.equations[:, :3] @ corners.T + hull.equations[:, 3:] < -1e-4)
    assert np.all(Delaunay(hull_points).find_simplex(corners) >= 0)


@pytest.mark.parametrize("kind", CHAIRS)
@pytest.mark.parametrize("seed", SEEDS)
def test_chair_with_handles_is_closed_and_loads_without_warnings(kind, seed):
    mesh = generate(kind, seed).mesh
    assert mesh.is_watertight and mesh.is_winding_consistent
    parts = parts_of(mesh)
    assert all(p.is_watertight and p.volume > 0.0 for p in parts)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        loaded = load_mesh(mesh)
    assert loaded.watertight
    assert not [n for n in loaded.warnings if "overlap" in n or "voxel" in n], loaded.warnings
    # Parts only touch, so the exact integrals are those of the parts added up.
    assert loaded.mass_properties.method == "exact"
    assert loaded.mass_properties.volume == pytest.approx(sum(p.volume for p in parts), rel=1e-9)


@pytest.mark.parametrize("kind", CHAIRS)
@pytest.mark.parametrize("seed", SEEDS)
def test_handles_hang_from_the_seat_and_touch_nothing_else(kind, seed):
    obj = generate(kind, seed)
    body_parts, bars = split_handles(obj)
    body = trimesh.util.concatenate(body_parts)
    for h, bar in zip(obj.handles, bars):
        top = bar.bounds[1, 2]
        if kind in SLAB_SEATS:
            assert top == pytest.approx(obj.params["seat_height"] - obj.params["seat_thickness"], abs=1e-9)
        else:  # the block chair's handles hang from the ceiling of a pocket in its bottom
            assert 0.0 < bar.bounds[0, 2] < top < obj.seat_height
        # Face to face: straight up from all over the bar's bottom, the first thing above the
        # bar is a downward face of the body at the height of the bar's top.
        (x0, y0), (x1, y1) = bar.bounds[0, :2] + 1e-3, bar.bounds[1, :2] - 1e-3
        starts = np.array([[x, y, bar.bounds[0, 2]] for x, y in
                           [((x0 + x1) / 2, (y0 + y1) / 2), (x0, y0), (x0, y1), (x1, y0), (x1, y1)]])
        hits, rays, tris = body.ray.intersects_location(starts, np.tile([0.0, 0.0, 1.0], (5, 1)))
        for i in range(5):
            first = np.argmin(hits[rays == i, 2])
            assert hits[rays == i][first, 2] == pytest.approx(top, abs=1e-9)
            np.testing.assert_allclose(body.face_normals[tris[rays == i][first]], [0.0, 0.0, -1.0], atol=1e-9)
        # The bar shares no volume with any other part (box bounds cover cylinders and slabs).
        for part in body_parts + [b for b in bars if b is not bar]:
            assert interior_overlap(bar.bounds, part.bounds) <= 1e-9, (obj.name, h.tag_id)
        # Room for a parallel-jaw grasp across the bar (along handle y, tangential): on both
        # sides, 2 cm out from the bar along its whole length and its whole height, nothing but
        # the seat above; and a 2 cm x 1 cm finger each side, from the bar's top to 2 cm below it.
        size = h.size
        for side in (-1, 1):
            y_near, y_far = side * size[1] / 2, side * (size[1] / 2 + 0.02)
            room = handle_box(h, [-size[0] / 2, min(y_near, y_far), -size[2] / 2],
                              [size[0] / 2, max(y_near, y_far), size[2] / 2])
            y_near, y_far = side * (size[1] / 2 + 0.002), side * (size[1] / 2 + 0.012)
            finger = handle_box(h, [-0.01, min(y_near, y_far), -size[2] / 2],
                                [0.01, max(y_near, y_far), size[2] / 2 + 0.02])
            for part in body_parts:
                assert interior_overlap(room, part.bounds) <= 1e-9, (obj.name, h.tag_id, side)
                assert interior_overlap(finger, part.bounds) <= 1e-9, (obj.name, h.tag_id, side)


@pytest.mark.parametrize("kind", CHAIRS)
@pytest.mark.parametrize("seed", SEEDS)
def test_tags_face_outward_with_nothing_in_front_and_the_bars_are_reached_from_below(kind, seed):
    obj = generate(kind, seed)
    a = 0.0
    for h in obj.handles:
        a = h.tag_size / 2
        square = np.array([[0.0, 0.0], [-a, -a], [-a, a], [a, -a], [a, a]])
        # The tag (centre and corners, on the outer end face) sees out along the bar: nothing of
        # the chair in front of it (the block chair's pockets open through its sides) -- except
        # the block chair's back tag, which faces the back that runs down to the floor.
        end = np.column_stack([np.full(5, h.size[0] / 2 + 1e-6), square])
        origins = end @ h.pose[:3, :3].T + h.pose[:3, 3]
        hits = obj.mesh.ray.intersects_any(origins, np.tile(h.pose[:3, 0], (5, 1)))
        assert hits.all() if (kind, h.tag_id) == ("block_chair", 2) else not hits.any(), obj.name
        # The bar's bottom face, where the fingers come from, is free below.
        bottom = np.column_stack([square, np.full(5, h.size[2] / 2 + 1e-6)])
        origins = bottom @ h.pose[:3, :3].T + h.pose[:3, 3]
        assert not obj.mesh.ray.intersects_any(origins, np.tile([0.0, 0.0, -1.0], (5, 1))).any(), obj.name
    assert 0.0 < a <= 0.01  # the tag fits on the 2 x 2 cm end face


@pytest.mark.parametrize("kind", CHAIRS)
def test_handles_are_deterministic_and_change_nothing_else(kind):
    for seed in SEEDS:
        a, b, bare = generate(kind, seed), generate(kind, seed), generate(kind, seed, handles=False)
        for ha, hb in zip(a.handles, b.handles):
            np.testing.assert_array_equal(ha.pose, hb.pose)
        assert a.params == bare.params and a.seat_height == bare.seat_height
        assert bare.handles == ()
        if kind != "block_chair":
            # The bars come after the bare chair's parts, which are left exactly as they were.
            n = len(bare.mesh.vertices)
            np.testing.assert_array_equal(a.mesh.vertices[:n], bare.mesh.vertices)
            np.testing.assert_array_equal(a.mesh.faces[:len(bare.mesh.faces)], bare.mesh.faces)
            assert len(parts_of(a.mesh)) == len(parts_of(bare.mesh)) + 4
        else:
            # The bare block chair is a solid block and its back; the pockets only hollow it.
            assert len(parts_of(bare.mesh)) == 2
            assert a.mesh.convex_hull.volume == pytest.approx(bare.mesh.convex_hull.volume, rel=1e-9)
            assert a.mesh.volume < bare.mesh.volume
    np.testing.assert_array_equal(generate_set([kind], handles=False)[0].mesh.vertices,
                                  generate(kind, 0, handles=False).mesh.vertices)


@pytest.mark.parametrize("kind", NON_CHAIRS)
def test_non_chairs_have_no_handles(kind):
    for seed in SEEDS:
        a, b = generate(kind, seed), generate(kind, seed, handles=False)
        assert a.handles == () and b.handles == ()
        np.testing.assert_array_equal(a.mesh.vertices, b.mesh.vertices)
        np.testing.assert_array_equal(a.mesh.faces, b.mesh.faces)
        assert a.params == b.params


@pytest.mark.parametrize("kind", CHAIRS)
def test_handles_do_not_change_the_stable_poses(kind):
    with_handles = chairprep.imagine_stable_poses(generate(kind, 0).mesh, n_pitch=12, n_roll=12)
    bare = chairprep.imagine_stable_poses(generate(kind, 0, handles=False).mesh, n_pitch=12, n_roll=12)
    assert with_handles.n_settled == bare.n_settled == 144
    for result, other in ((with_handles, bare), (bare, with_handles)):
        for pose in result:
            if pose.probability > 0.05:
                assert other.find(pose.rotation, pose.height) is not None, (kind, pose.to_dict())


def test_handle_arrays_are_read_only_copies():
    pose = np.eye(4)
    h = Handle(pose=pose, size=[0.07, 0.02, 0.02], tag_size=0.016, tag_id=2)
    pose[0, 3] = 1.0
    assert h.pose[0, 3] == 0.0 and not h.pose.flags.writeable
    assert h.corners.shape == (8, 3)
    with pytest.raises(ValueError, match="pose"):
        Handle(pose=np.eye(3), size=[0.07, 0.02, 0.02], tag_size=0.016, tag_id=0)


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


@pytest.mark.parametrize("handles", ["no", 0, None])
def test_bad_handles_flag(handles):
    with pytest.raises(ValueError, match="handles must be True or False"):
        generate("four_leg_chair", 0, handles=handles)
    with pytest.raises(ValueError, match="handles must be True or False"):
        generate_set(handles=handles)


def test_bad_per_kind():
    with pytest.raises(ValueError, match="per_kind"):
        generate_set(per_kind=-1)


def test_numpy_integer_seed():
    np.testing.assert_array_equal(generate("bench", np.int64(2)).mesh.vertices, generate("bench", 2).mesh.vertices)
