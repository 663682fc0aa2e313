"""Sitting imagination and chair classification (``chairprep.imagine``).

Known answers come from the seeded object generator: chairs with a back (their upright pose and
the direction a sitter faces are known by construction) and non-chairs that are hard negatives
(boxes, bowls, tables, shelves, stools and benches without a back).
"""

from __future__ import annotations

import json

import numpy as np
import pytest

import chairprep
from chairprep.cli import main
from chairprep.objects import example
from chairprep.objects.generate import generate
from chairprep.poses import functional_pose_correct

CHAIRS = ["four_leg_chair", "block_chair", "sled_chair"]
NON_CHAIRS = ["box", "bowl", "table", "shelf", "stool", "bench"]


@pytest.fixture(scope="module")
def imagined():
    cache = {}

    def get(kind: str, seed: int = 0):
        if (kind, seed) not in cache:
            g = generate(kind, seed)
            cache[kind, seed] = (g, chairprep.imagine(g.mesh))
        return cache[kind, seed]

    return get


@pytest.mark.parametrize("kind", CHAIRS)
def test_chairs_are_chairs_upright_and_sat_on_facing_away_from_the_back(imagined, kind):
    g, im = imagined(kind)
    assert im.is_chair, f"{kind}: N_s {list(im.correct_sittings)}"
    R = im.functional_pose.rotation
    # Upright: the generated (upright) frame's z axis is vertical in the functional pose.
    assert (R @ g.upright_rotation.T)[2, 2] > 0.99, R
    best = im.sitting_poses[0]
    front = R @ g.front
    cos = np.dot(front[:2], best.direction[:2]) / np.linalg.norm(front[:2])
    assert cos > np.cos(np.pi / 4), f"sits facing {np.degrees(best.yaw):.0f}°, front is {front}"
    # The sitting position is over the seat: above the seat top, inside the footprint.
    verts = im.functional_pose.transform[:3, :3] @ g.mesh.vertices.T + im.functional_pose.position[:, None]
    lo, hi = verts.min(axis=1), verts.max(axis=1)
    assert np.all(best.position[:2] > lo[:2]) and np.all(best.position[:2] < hi[:2]), (best.position, lo, hi)
    assert g.seat_height - 0.02 < best.position[2] < g.seat_height + 0.5 * im.agent_height
    # Ranked by the number of correct sittings.
    ns = [s.correct_sittings for s in im.sitting_poses]
    assert ns == sorted(ns, reverse=True)
    assert sum(ns) == im.correct_sittings[im.functional_index]


@pytest.mark.parametrize("kind", NON_CHAIRS)
def test_non_chairs_are_not_chairs(imagined, kind):
    _, im = imagined(kind)
    assert not im.is_chair, f"{kind}: N per orientation {im.correct_per_orientation.max(axis=1)}"


def test_report_is_json_with_the_documented_keys(imagined):
    g, im = imagined("four_leg_chair")
    d = json.loads(im.to_json())
    assert d["is_chair"] is True
    assert np.array(d["functional_pose"]["rotation"]).shape == (3, 3)
    assert len(d["functional_pose"]["position"]) == 3
    for p in d["stable_poses"]:
        assert {"rotation", "position", "probability", "correct_sittings"} <= set(p)
    for s in d["sitting_poses"]:
        assert {"position", "yaw", "correct_sittings", "mean_score"} <= set(s)
    assert {"stable", "sitting", "scoring", "total"} <= set(d["timings"])
    assert [p["pruned"] for p in d["stable_poses"]] == im.pruned.tolist()
    assert d["n_drops"] == sum(8 * (3 if pruned else 6) for pruned in im.pruned)


def test_trials_hold_every_drop_with_its_scores(imagined):
    _, im = imagined("four_leg_chair")
    t = im.trials
    n = sum(8 * (3 if pruned else 6) for pruned in im.pruned)
    for key in ("J", "L", "C", "S", "H_t", "H_p", "SS", "correct", "settled", "fell", "steps"):
        assert t[key].shape == (n,), key
    assert t["joint_angles"].shape == (n, 17) and t["link_segments"].shape == (n, 9, 7)
    # A correct drop has no failed criterion and vice versa.
    assert all(bool(c) == (len(r) == 0) for c, r in zip(t["correct"], t["reasons"]))
    # The counts per orientation are the correct drops.
    for s in range(len(im.stable_poses)):
        for k in range(8):
            sel = (t["stable_pose"] == s) & (t["orientation"] == k)
            assert im.correct_per_orientation[s, k] == t["correct"][sel].sum()


def test_pruned_poses_are_those_where_no_drop_at_the_authors_positions_sat(imagined):
    g, im = imagined("four_leg_chair")
    full = chairprep.imagine(g.mesh, prune=False)
    assert not full.pruned.any() and im.pruned.any() and not im.pruned[im.functional_index]
    assert (full.is_chair, full.functional_index) == (im.is_chair, im.functional_index)
    np.testing.assert_array_equal(full.correct_per_orientation[im.functional_index],
                                  im.correct_per_orientation[im.functional_index])
    assert [s.to_dict() for s in full.sitting_poses] == [s.to_dict() for s in im.sitting_poses]
    t, f = im.trials, full.trials
    for s in range(len(im.stable_poses)):
        even = (f["stable_pose"] == s) & (f["position_index"] % 2 == 0)
        assert im.pruned[s] == (not f["correct"][even].any()), s
        ran = t["position_index"][t["stable_pose"] == s]
        assert set(ran) == ({0, 2, 4} if im.pruned[s] else set(range(6))), s
    # The drops that ran are the full run's, to the bit.
    keep = ~im.pruned[f["stable_pose"]] | (f["position_index"] % 2 == 0)
    np.testing.assert_array_equal(f["joint_angles"][keep], t["joint_angles"])


def test_rejudge_changes_verdicts_not_scores(imagined):
    _, im = imagined("four_leg_chair")
    same = im.rejudge()
    np.testing.assert_array_equal(same.correct_sittings, im.correct_sittings)
    np.testing.assert_array_equal(same.pruned, im.pruned)
    assert im.pruned.any()  # the drops a pruned run skipped stay skipped
    strict = im.rejudge(sam={"j_max": 0.0})
    assert strict.correct_sittings.sum() == 0 and not strict.is_chair and strict.functional_pose is None
    np.testing.assert_array_equal(strict.trials["J"], im.trials["J"])
    loose = im.rejudge(n_min=100)
    assert not loose.is_chair


def test_same_seed_same_report_and_thread_count_does_not_matter():
    mesh = example("kiddie_stool")
    a = chairprep.imagine(mesh, n_yaw=2, n_positions=2, seed=3, threads=1)
    b = chairprep.imagine(mesh, n_yaw=2, n_positions=2, seed=3, threads=2)
    for key in ("J", "L", "C", "joint_angles", "pelvis_position", "correct"):
        np.testing.assert_array_equal(a.trials[key], b.trials[key])
    da, db = a.to_dict(), b.to_dict()
    for d in (da, db):
        d.pop("timings")
        d["params"].pop("threads")
        d["params"]["stable_poses"].pop("threads")
    assert da == db


def test_progress_is_reported_up_to_the_total():
    seen = []
    im = chairprep.imagine(example("storage_box"), n_yaw=2, n_positions=2, progress=lambda d, t: seen.append((d, t)))
    # Nothing sits on a box: the first pass (position 0) prunes every pose, and the total drops
    # from every drop to the first pass's.
    assert im.pruned.all()
    ran = len(im.trials["J"])
    assert ran == len(im.stable_poses) * 2
    assert seen and seen[-1] == (ran, ran) and seen[0][1] in (ran, 2 * ran)
    assert all(a[0] <= b[0] and a[1] >= b[1] for a, b in zip(seen, seen[1:]))


def test_precomputed_stable_poses_are_used():
    mesh = chairprep.load_mesh(example("storage_box"))
    sp = chairprep.imagine_stable_poses(mesh, n_pitch=6, n_roll=6)
    im = chairprep.imagine(mesh, stable_poses=sp, n_yaw=1, n_positions=1)
    assert im.stable_poses is sp and len(im.correct_sittings) == len(sp)


@pytest.mark.parametrize(
    "kwargs",
    [
        dict(n_yaw=0),
        dict(n_positions=100),
        dict(position_step=-0.1),
        dict(drop_height=float("nan")),
        dict(sam={"bogus": 1.0}),
        dict(sam={"j_max": float("nan")}),
        dict(sam=[1, 2]),
        dict(collider="voxels"),
        dict(prune="yes"),
        dict(progress=5),
        dict(stable_poses="all of them"),
        dict(agent_scale=5.0),
        dict(n_min=-1),
    ],
)
def test_bad_parameters_are_clear_errors(kwargs):
    with pytest.raises(chairprep.InputError):
        chairprep.imagine(example("cuboid"), **kwargs)


def test_bad_meshes_are_mesh_errors():
    with pytest.raises(chairprep.MeshError):
        chairprep.imagine((np.zeros((0, 3)), np.zeros((0, 3), int)))
    with pytest.raises(chairprep.MeshError):
        chairprep.imagine((np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0.0]]), np.array([[0, 1, 2]])))


def test_triangle_mesh_collider_gives_the_same_verdict(imagined):
    g, im = imagined("block_chair")
    tm = chairprep.imagine(g.mesh, collider="mesh", stable_poses=im.stable_poses)
    assert tm.is_chair and tm.functional_index == im.functional_index


def test_a_decimated_collider_keeps_the_whole_mesh_for_stable_poses():
    # The sitter meets 600 of the chair's 1920 triangles; the stable poses (and so the candidate
    # functional pose) are those of the whole mesh, and it is still a chair.
    from chairprep.sitting import _collider_triangles

    mesh = generate("four_leg_chair", 0).mesh.subdivide().subdivide()  # same shape, 1920 faces
    loaded = chairprep.load_mesh(mesh)
    vertices, faces = _collider_triangles(loaded, 600)
    assert 100 < len(faces) <= 600 and np.all(np.isfinite(vertices))
    np.testing.assert_allclose(vertices.min(axis=0), loaded.vertices.min(axis=0), atol=0.01)  # same frame
    np.testing.assert_allclose(vertices.max(axis=0), loaded.vertices.max(axis=0), atol=0.01)
    fewer = chairprep.imagine(mesh, collider="mesh", collider_faces=600)
    whole = chairprep.imagine(mesh, n_yaw=1, n_positions=1)  # its stable poses, cheaply
    assert fewer.params["collider_faces"] == 600
    assert len(fewer.stable_poses) == len(whole.stable_poses)
    for a, b in zip(fewer.stable_poses, whole.stable_poses):
        np.testing.assert_allclose(a.rotation, b.rotation)
    assert fewer.is_chair
    f = fewer.functional_pose
    assert functional_pose_correct(f.rotation, f.height, np.eye(3), 0.0)  # generated upright
    with pytest.raises(chairprep.InputError, match="collider_faces"):
        chairprep.imagine(mesh, collider="mesh", collider_faces=10)


def test_cli_imagine_writes_json_and_figure(tmp_path, capsys):
    out, fig = tmp_path / "r.json", tmp_path / "r.png"
    assert main(["imagine", "example:kiddie_chair", "--json", str(out), "--figure", str(fig), "--quiet"]) == 0
    text = capsys.readouterr().out
    assert "a chair" in text and "functional pose" in text
    d = json.loads(out.read_text())
    assert d["is_chair"] and d["sitting_poses"]
    # One line per pruned stable pose says so; --no-prune runs every drop.
    assert text.count("(pruned") == sum(p["pruned"] for p in d["stable_poses"]) > 0
    assert main(["imagine", "example:kiddie_chair", "--json", str(out), "--no-prune", "--quiet"]) == 0
    assert "(pruned" not in capsys.readouterr().out
    assert json.loads(out.read_text())["n_drops"] == len(d["stable_poses"]) * 8 * 6
    assert fig.stat().st_size > 10_000 and fig.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert main(["imagine", "example:nope"]) == 1
