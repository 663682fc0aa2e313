"""Space carving: what the depth images did not see, and the envelope a held object is planned with."""

import math

import numpy as np
import pytest
import trimesh

from chairprep.errors import InputError
from chairprep.perception import DepthNoise, look_at, place_on_table, render_depth, scan
from chairprep.perception.unseen import UnseenSpace, _well_composed, unseen_space
from chairprep.robots import franka

BOX = (0.2, 0.16, 0.12)


@pytest.fixture(scope="module")
def box_scene():
    return place_on_table(trimesh.creation.box(extents=BOX), seed=0)


def _table(size=1.2):
    return trimesh.creation.box(extents=(size, size, 0.05)).apply_translation((0, 0, -0.025))


def test_a_scanned_box_is_inside_its_unseen_space_and_the_air_around_it_is_seen(box_scene):
    frames = scan(box_scene, seed=0)   # ten noisy views around and above
    box = box_scene.object_world()
    lo, hi = box.bounds
    floor = lo[2] + 0.01  # the box starts 1 cm up: below, the rays that stop at the table carve nothing
    U = unseen_space(frames, lo - [0.05, 0.05, 0.0] + [0, 0, 0.01], hi + 0.05, 0.01)
    # Conservative: every point of the surface the cameras saw, and of its inside, is unseen.
    surface = trimesh.sample.sample_surface(box, 4000, seed=1)[0]
    assert U.contains(surface[surface[:, 2] > floor]).all()
    inside = lo + (hi - lo) * np.random.default_rng(2).uniform(0.1, 0.95, (500, 3))
    assert U.contains(inside).all()
    # The air 3 cm and more above and beside it was looked through.
    c = (lo + hi) / 2
    air = [[c[0], c[1], hi[2] + 0.03], [hi[0] + 0.03, c[1], c[2]], [c[0], lo[1] - 0.03, c[2]],
           [lo[0] - 0.04, hi[1] + 0.04, hi[2] + 0.03]]
    assert not U.contains(air).any()
    # ... so what is unseen is the box, grown by no more than about two voxels all round.
    assert U.unseen.sum() * 0.01**3 < np.prod(np.asarray(BOX) + 0.04)


def test_a_camera_straight_above_leaves_the_shadow_of_a_slab_unseen():
    # A 0.3 x 0.3 x 2 cm slab 0.2 m above the table (no legs: the camera cannot see them anyway),
    # exact depth, one camera 1 m above its centre. The shadow is the frustum behind the slab:
    # a voxel centre is unseen iff the ray from the camera to it crosses the slab, up to the
    # carving margin and the voxel's own projected size near the shadow's edge.
    slab = trimesh.creation.box(extents=(0.3, 0.3, 0.02)).apply_translation((0, 0, 0.21))
    eye = np.array([0.0, 0.0, 1.2])
    frame = render_depth([_table(), slab], None, look_at(eye, (0, 0, 0), up=(0, 1, 0)), DepthNoise.none())
    U = unseen_space([frame], (-0.3, -0.3, 0.01), (0.3, 0.3, 0.3), 0.01)
    c = U.origin + (np.argwhere(np.ones(U.unseen.shape, dtype=bool)) + 0.5) * U.voxel
    below = (c[:, 2] < 0.2) & (c[:, 2] > 0.03)   # nearer the table, the carving margin keeps it unseen
    # Where the ray to the centre crosses the slab's bottom plane z = 0.2.
    t = (eye[2] - 0.2) / (eye[2] - c[:, 2])
    cross = eye[:2] + t[:, None] * (c[:, :2] - eye[:2])
    edge = np.abs(cross).max(axis=1) - 0.15            # < 0: the ray crosses the slab
    expected = below & (edge < 0)
    got = U.unseen.ravel()
    clear = np.abs(edge) > 0.02                        # away from the shadow's edge
    np.testing.assert_array_equal(got[clear & below], expected[clear & below])
    # The slab itself is unseen, the air above it seen.
    assert U.contains([[0.0, 0.0, 0.21], [0.1, -0.1, 0.205]]).all()
    assert not U.contains([[0.0, 0.0, 0.26], [0.25, 0.25, 0.1]]).any()


def test_the_envelope_is_the_watertight_boundary_of_the_unseen_voxels():
    grid = np.zeros((4, 4, 3), dtype=bool)
    grid[0, 0, 0] = grid[1, 1, 0] = True           # touching only along an edge
    grid[3, 3, 2] = True                             # ...only at a corner of the block's cell (2, 2, 1)
    grid[2, 2, 1] = True
    grid[0:2, 2:4, 1:3] = True                       # a 2 x 2 x 2 block
    U = UnseenSpace(origin=np.array([0.1, -0.2, 0.05]), voxel=0.02, unseen=grid)
    m = U.mesh()
    # A closed 2-manifold (ray-parity inside tests need one): the edge and corner contacts are
    # filled with the seen cells between them; every unseen voxel stays inside.
    assert m.is_watertight
    filled = _well_composed(np.pad(grid, 1))[1:-1, 1:-1, 1:-1]
    assert filled[grid].all() and filled.sum() > grid.sum()
    assert filled[0, 1, 0] or filled[1, 0, 0]        # the edge contact is bridged
    assert m.volume == pytest.approx(filled.sum() * 0.02**3, rel=1e-9)
    # Every vertex on the grid; normals out of the filled cells.
    k = (m.vertices - U.origin) / U.voxel
    np.testing.assert_allclose(k, np.round(k), atol=1e-9)
    F = UnseenSpace(origin=U.origin, voxel=U.voxel, unseen=filled)
    assert not F.contains(m.triangles_center + 1e-3 * m.face_normals).any()
    assert F.contains(m.triangles_center - 1e-3 * m.face_normals).all()
    # A held object's envelope is solid for the arm's checks: every unseen centre is inside.
    q = franka._MeshQuery([m])
    centres = U.centres()
    assert q.hits(centres, np.zeros(len(centres))).all()
    # Air between the block and the single voxels is outside.
    assert not q.hits(np.array([[0.1 + 0.07, -0.2 + 0.01, 0.05 + 0.05]]), np.zeros(1)).any()
    assert UnseenSpace(origin=np.zeros(3), voxel=0.01, unseen=np.zeros((2, 2, 2), bool)).mesh().is_empty


def test_carving_marks_boxes_seen():
    U = UnseenSpace(origin=np.zeros(3), voxel=0.01, unseen=np.ones((10, 10, 10), dtype=bool))
    T = np.eye(4)
    T[:3, :3] = trimesh.transformations.rotation_matrix(math.pi / 4, (0, 0, 1))[:3, :3]
    T[:3, 3] = (0.05, 0.05, 0.05)
    V = U.carved([(T, (-0.02, -0.02, -0.02), (0.02, 0.02, 0.02))])
    c = U.centres()
    local = (c - T[:3, 3]) @ T[:3, :3]
    in_box = np.all(np.abs(local) <= 0.02, axis=1)
    np.testing.assert_array_equal(V.contains(c), ~in_box)
    assert U.unseen.all()   # the original is untouched
    with pytest.raises(InputError):
        U.carved([(np.eye(3), (0, 0, 0), (1, 1, 1))])


def test_the_arm_keeps_out_of_a_held_objects_envelope():
    # A held model that is only a plate (one face of a box seen from above) lets a link pass
    # through where the rest of the box is; its envelope, the whole box, does not.
    panda = franka.Panda()
    q = franka.HOME
    T_tcp = panda.fk(q)
    s = panda.spheres(q)[panda.link_of_sphere == 4][0]   # a sphere of link 4 (radius 6.7 cm)
    lo, hi = s[:3] - 0.09, s[:3] + 0.09
    box = trimesh.creation.box(bounds=(lo, hi))
    # Its face on the -x side, away from the rest of the arm (links 5-7 are at +x).
    plate = trimesh.Trimesh([[lo[0], lo[1], lo[2]], [lo[0], hi[1], lo[2]], [lo[0], hi[1], hi[2]], [lo[0], lo[1], hi[2]]],
                            [[0, 1, 2], [0, 2, 3]])
    scene = franka.CollisionScene(panda, table_center=(5.0, 5.0), margin=0.0)   # no table near
    seen_only = franka.Attachment.from_mesh(plate, T_tcp)
    assert scene.is_valid(q, attached=seen_only)
    enveloped = franka.Attachment.from_mesh(plate, T_tcp, envelope_world=box)
    assert not scene.is_valid(q, attached=enveloped)
    # The points (table checks) still come from the model.
    np.testing.assert_allclose(np.sort(enveloped.points[:, 2]), np.sort(seen_only.points[:, 2]))


def test_unseen_space_refuses_bad_input(box_scene):
    frames = scan(box_scene, seed=0)[:1]
    with pytest.raises(InputError):
        unseen_space([], (0, 0, 0), (1, 1, 1))
    with pytest.raises(InputError):
        unseen_space(frames, (0, 0, 0), (0, 1, 1))
    with pytest.raises(InputError):
        unseen_space(frames, (0, 0, np.nan), (1, 1, 1))
    with pytest.raises(InputError):
        unseen_space(frames, (0, 0, 0), (10, 10, 10), 0.001)   # 10^12 voxels
    with pytest.raises(InputError):
        unseen_space(frames, (0, 0, 0), (1, 1, 1), -0.01)
