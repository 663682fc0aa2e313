"""The paper's baselines and the evaluation protocol (Table I).

Expectations come from geometry (where a box released on a face rests, how far a ray travels
under a seat), from the authors' criterion applied to hand-made poses, and from the seeded
protocol (same seed, same orientations and report, whatever the executor).
"""

from __future__ import annotations

import json

import numpy as np
import pytest

import chairprep
from chairprep import baselines, datasets, evaluation
from chairprep.baselines import METHODS, Method, Prediction
from chairprep.cli import main
from chairprep.errors import InputError
from chairprep.objects import toy_chair
from chairprep.objects.generate import generate


def _random_rotation(seed: int) -> np.ndarray:
    from scipy.spatial.transform import Rotation

    return Rotation.random(random_state=seed).as_matrix()


def _rotated(mesh, Q):
    import trimesh

    return trimesh.Trimesh(mesh.vertices @ Q.T, mesh.faces, process=False)


# ---------------------------------------------------------------------------------------------
# OBB faces and the OBB baselines
# ---------------------------------------------------------------------------------------------


def test_obb_face_rotations_turn_each_face_down():
    Q = _random_rotation(3)
    mesh = chairprep.load_mesh(_rotated(chairprep.objects.cuboid((0.3, 0.2, 0.1)), Q))
    R_fc = mesh.T_file_from_canonical[:3, :3]
    rotations = baselines.obb_face_rotations(mesh)
    assert rotations.shape == (6, 3, 3)
    for R, n in zip(rotations, baselines.OBB_FACE_NORMALS):
        np.testing.assert_allclose(R @ R.T, np.eye(3), atol=1e-9)
        np.testing.assert_allclose(R @ (R_fc @ n), [0, 0, -1], atol=1e-9)


@pytest.mark.parametrize("seed", range(4))
def test_obb_random_rests_on_the_drawn_face(seed):
    # Canonical extents ascend along x, y, z: 0.1, 0.2, 0.3; the cuboid's centre (its file
    # origin) rests half the extent normal to the face it lands on above the table.
    mesh = _rotated(chairprep.objects.cuboid((0.3, 0.2, 0.1)), _random_rotation(seed + 10))
    p = baselines.obb_random(mesh, seed=seed)
    face = int(np.random.default_rng(seed).integers(6))
    assert p.info["face"] == face
    assert p.is_chair is None
    assert p.height == pytest.approx([0.05, 0.1, 0.15][face // 2], abs=2e-3)


@pytest.mark.parametrize("seat_height, back_height, upright", [(0.4, 0.2, True), (0.2, 0.4, False)])
def test_obb_select_takes_the_longest_free_ray(seat_height, back_height, upright):
    # Under the seat the bottom ray travels seat_height - slab before meeting it; the top ray
    # travels back_height down to the seat. The longer one wins, and that face goes down.
    slab = 0.03
    chair = toy_chair(seat_height=seat_height, back_height=back_height, slab=slab)
    Q = _random_rotation(7)
    face, free = baselines.obb_select_face(_rotated(chair, Q))
    assert sorted(free[4:]) == pytest.approx(sorted([seat_height - slab, back_height]), abs=1e-6)
    assert np.nanmax(free) == pytest.approx(max(seat_height - slab, back_height), abs=1e-6)
    assert face in (4, 5)
    # Back in the chair's own frame, the chosen face turns its bottom (upright) or its top down.
    released = baselines.obb_face_rotations(_rotated(chair, Q))[face] @ Q
    assert released[2, 2] == pytest.approx(1.0 if upright else -1.0, abs=1e-6)
    p = baselines.obb_select(_rotated(chair, Q))
    assert p.info["face"] == face
    # Upright it stays; upside down on the top of its back it tips over.
    assert chairprep.functional_pose_correct(p.rotation @ Q, p.height, np.eye(3), 0.0) == upright


def test_obb_select_on_a_solid_box_sees_every_face_blocked_at_once():
    face, free = baselines.obb_select_face(chairprep.objects.cuboid())
    np.testing.assert_allclose(free, 0.0, atol=1e-6)
    assert face is not None


def test_icp_canonical_recovers_the_canonical_chair_in_any_orientation():
    chair = generate("four_leg_chair", 0)
    Q = _random_rotation(5)
    p = baselines.icp_canonical(_rotated(chair.mesh, Q), seed=0)
    assert p.info["settled"]
    assert chairprep.functional_pose_correct(p.rotation @ Q, p.height, chair.upright_rotation, 0.0)


def test_obb_stable_imagination_classifies_and_stands_a_chair_up():
    chair = generate("four_leg_chair", 1)
    Q = _random_rotation(2)
    p = baselines.obb_stable_imagination(_rotated(chair.mesh, Q))
    assert p.is_chair is True
    assert chairprep.functional_pose_correct(p.rotation @ Q, p.height, chair.upright_rotation, 0.0)
    assert p.info["n_stable_poses"] <= 6


def test_incomplete_imagination_sees_an_overturned_chair_from_one_scan():
    # Upside down on its seat, one scan sees the legs and the back but not the seat's top; the
    # incomplete model still sits, and its functional pose stands the real chair up.
    chair = generate("four_leg_chair", 1)
    Q = chairprep.rzyx(0.0, np.pi, 0.0)
    p = baselines.incomplete_imagination(_rotated(chair.mesh, Q))
    assert p.is_chair is True
    assert chairprep.functional_pose_correct(p.rotation @ Q, p.height, chair.upright_rotation, 0.0)
    assert p.info["model_vertices"] > 100


def test_predict_rejects_unknown_methods():
    with pytest.raises(InputError, match="unknown method"):
        baselines.predict("guess", chairprep.objects.cuboid())


# ---------------------------------------------------------------------------------------------
# The protocol
# ---------------------------------------------------------------------------------------------


@pytest.fixture(scope="module")
def small(tmp_path_factory):
    return datasets.write_generated(tmp_path_factory.mktemp("ds") / "small",
                                    kinds=["four_leg_chair", "sled_chair", "box"], per_kind=1)


def test_trial_rotations_are_seeded_per_object_name():
    a = evaluation.trial_rotation(0, "chair_a", 1)
    np.testing.assert_array_equal(a, evaluation.trial_rotation(0, "chair_a", 1))
    assert not np.allclose(a, evaluation.trial_rotation(0, "chair_a", 2))
    assert not np.allclose(a, evaluation.trial_rotation(0, "chair_b", 1))
    assert not np.allclose(a, evaluation.trial_rotation(1, "chair_a", 1))
    np.testing.assert_allclose(a @ a.T, np.eye(3), atol=1e-12)


def _oracle(answer):
    """A method predicting a hand-made pose, ``answer(rotated_mesh) -> Prediction``."""

    def predict(mesh, *, seed=0, threads=0):
        return answer(mesh)

    return predict


def test_success_criterion_on_hand_made_poses(small, monkeypatch):
    chair = small["four_leg_chair_s0"]
    base = chair.load_mesh()

    def q_of(mesh):
        """The trial's rotation Q, recovered from the chair's vertices (same order, rotated);
        the identity for the other objects, judged by their classification alone."""
        if len(mesh.vertices) != len(base.vertices):
            return np.eye(3)
        X, *_ = np.linalg.lstsq(base.vertices, np.asarray(mesh.vertices), rcond=None)
        return X.T

    cases = {
        # the upright pose, turned about the vertical: right
        "right": lambda m: Prediction("x", True, chairprep.rzyx(1.0, 0, 0) @ chair.upright_rotation @ q_of(m).T,
                                      chair.upright_height, 0.0),
        # tipped onto its back: wrong
        "tipped": lambda m: Prediction("x", True, chairprep.rzyx(0, np.pi / 2, 0) @ q_of(m).T, 0.1, 0.0),
        # right pose, 2 cm too high: wrong
        "high": lambda m: Prediction("x", True, q_of(m).T, chair.upright_height + 0.02, 0.0),
        # right pose but called not a chair: wrong
        "denied": lambda m: Prediction("x", False, q_of(m).T, chair.upright_height, 0.0),
        # says "not a chair" on a non-chair: right
        "no": lambda m: Prediction("x", False, None, None, 0.0),
    }
    for name, answer in cases.items():
        monkeypatch.setitem(METHODS, name, Method(name, name, True, None, _oracle(answer)))
    report = evaluation.evaluate(small, methods=list(cases), trials=2, executor="serial")
    by = {(r.object, r.method): [] for r in report.results}
    for r in report.results:
        by[(r.object, r.method)].append(r.success)
    assert by[("four_leg_chair_s0", "right")] == [True, True]
    assert by[("four_leg_chair_s0", "tipped")] == [False, False]
    assert by[("four_leg_chair_s0", "high")] == [False, False]
    assert by[("four_leg_chair_s0", "denied")] == [False, False]
    assert by[("box_s0", "no")] == [True, True]
    assert by[("box_s0", "right")] == [False, False]  # called a chair
    rows = {r["method"]: r for r in report.summary()}
    assert rows["no"]["non_chairs_classified"] == 1.0
    assert rows["right"]["non_chairs_classified"] == 0.0


def test_baselines_are_not_run_on_non_chairs_and_the_table_has_the_paper_layout(small):
    report = evaluation.evaluate(small, methods=["obb_random", "obb_select"], trials=1, executor="serial")
    assert {r.object for r in report.results} == {"four_leg_chair_s0", "sled_chair_s0"}
    md = report.markdown()
    for title in ["OBB Random", "OBB Select", "13.3%", "26.7%"]:
        assert title in md
    assert report.n_objects == 3
    d = json.loads(report.to_json())
    assert {"summary", "per_object", "results", "seconds"} <= set(d)


def test_report_is_the_same_whatever_the_executor(small):
    kw = dict(methods=["obb_random", "obb_select"], trials=2, seed=4)
    serial = evaluation.evaluate(small, executor="serial", **kw)
    pooled = evaluation.evaluate(small, executor="process", workers=2, **kw)

    def key(rep):
        return [(r.object, r.method, r.trial, r.success, np.round(r.rotation, 6).tolist(), round(r.height, 6))
                for r in rep.results]

    assert key(serial) == key(pooled)


# Ray's own subprocess handles are closed at its shutdown, after the test.
@pytest.mark.filterwarnings("ignore::ResourceWarning", "ignore::pytest.PytestUnraisableExceptionWarning")
def test_ray_executor_matches_serial(small):
    ray = pytest.importorskip("ray", reason="the optional ray extra is not installed")
    kw = dict(methods=["obb_select"], trials=1, seed=1)
    try:
        remote = evaluation.evaluate(small, executor="ray", workers=2, **kw)
    finally:
        ray.shutdown()
    serial = evaluation.evaluate(small, executor="serial", **kw)
    assert [(r.object, r.success, r.height) for r in remote.results] == \
           [(r.object, r.success, r.height) for r in serial.results]


@pytest.mark.parametrize("kw, match", [
    (dict(methods=["guess"]), "unknown method"),
    (dict(methods=[]), "no method"),
    (dict(methods=["obb_random", "obb_random"]), "repeat"),
    (dict(trials=0), "trials"),
    (dict(trials=1.5), "trials"),
    (dict(seed=-1), "seed"),
    (dict(executor="slurm"), "executor"),
    (dict(workers=0), "workers"),
    (dict(methods=["obb_random"], method_kwargs={"imagination": {}}), "not evaluated"),
])
def test_bad_evaluation_arguments(small, kw, match):
    with pytest.raises(InputError, match=match):
        evaluation.evaluate(small, **kw)


def test_empty_dataset_and_missing_folder(tmp_path):
    (tmp_path / "manifest.json").write_text(json.dumps({"format": "chairprep-dataset", "version": 1, "objects": []}))
    with pytest.raises(InputError, match="no objects"):
        evaluation.evaluate(tmp_path)
    with pytest.raises(InputError):
        evaluation.evaluate(tmp_path / "missing")


def test_cli_evaluate(small, tmp_path, capsys):
    out = tmp_path / "report.json"
    code = main(["evaluate", str(small.root), "--methods", "obb_select", "--trials", "1", "--executor", "serial",
                 "--json", str(out), "--quiet"])
    assert code == 0
    text = capsys.readouterr().out
    assert "| OBB Select |" in text and "four_leg_chair_s0" in text
    d = json.loads(out.read_text())
    assert d["summary"][0]["method"] == "obb_select" and d["trials"] == 1
    assert main(["evaluate", str(tmp_path / "nowhere"), "--quiet"]) == 1
