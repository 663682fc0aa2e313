"""Evaluation dataset folders: writing generated objects, loading, validation, the CLI."""

from __future__ import annotations

import json
import shutil
import subprocess
import sys
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest
import trimesh
from scipy.spatial.transform import Rotation

import chairprep.datasets as datasets
from chairprep.cli import main
from chairprep.errors import InputError
from chairprep.objects import generate as gen
from chairprep.poses import rzyx

CALIBRATION = Path(__file__).resolve().parents[1].parent / "shared" / "data" / "calibration"
KINDS = ["four_leg_chair", "box"]


@pytest.fixture(scope="module")
def written(tmp_path_factory):
    root = tmp_path_factory.mktemp("generated")
    return root, datasets.write_generated(root, kinds=KINDS, per_kind=2, seed=5)


# --------------------------------------------------------------------------------------------
# Round trip of generated objects
# --------------------------------------------------------------------------------------------


def test_round_trip_names_labels_kinds(written):
    root, ds = written
    expected = gen.generate_set(KINDS, per_kind=2, seed=5)
    assert ds.root == root.resolve()
    assert ds.name == root.resolve().name
    assert len(ds) == 4
    assert [o.name for o in ds] == [g.name for g in expected] == ["four_leg_chair_s5", "four_leg_chair_s6",
                                                                  "box_s5", "box_s6"]
    assert [o.label for o in ds] == ["chair", "chair", "non_chair", "non_chair"]
    assert [o.kind for o in ds] == ["four_leg_chair", "four_leg_chair", "box", "box"]
    assert [o.name for o in ds.chairs] == ["four_leg_chair_s5", "four_leg_chair_s6"]
    assert [o.name for o in ds.non_chairs] == ["box_s5", "box_s6"]
    assert ds["box_s6"] is ds[3] is ds[-1]
    with pytest.raises(KeyError, match="nope"):
        ds["nope"]
    for obj in ds:
        assert obj.mesh_path.is_absolute() and obj.mesh_path.is_file()
        assert obj.mesh_path.parent == ds.root / "meshes" and obj.mesh_path.suffix == ".obj"


def test_round_trip_meshes_and_ground_truth(written):
    _, ds = written
    for g in gen.generate_set(KINDS, per_kind=2, seed=5):
        obj = ds[g.name]
        loaded = obj.load_mesh()
        # Default: vertices exactly as written, in order.
        assert loaded.vertices.shape == g.mesh.vertices.shape
        np.testing.assert_allclose(loaded.vertices, g.mesh.vertices, rtol=0, atol=1e-6)
        np.testing.assert_array_equal(loaded.faces, g.mesh.faces)
        # With trimesh's processing, the same as processing the generated mesh the same way.
        processed = obj.load_mesh(process=True)
        reference = trimesh.Trimesh(g.mesh.vertices.copy(), g.mesh.faces.copy(), process=True)
        np.testing.assert_allclose(processed.vertices, reference.vertices, rtol=0, atol=1e-6)
        np.testing.assert_array_equal(processed.faces, reference.faces)

        np.testing.assert_array_equal(obj.upright_rotation, g.upright_rotation)
        assert not obj.upright_rotation.flags.writeable
        assert obj.upright_height == pytest.approx(0.0, abs=1e-12)
        assert obj.upright_height == pytest.approx(-loaded.vertices[:, 2].min(), abs=1e-12)
        assert obj.metadata["params"] == g.params
        assert obj.metadata["seat_height"] == g.seat_height
        assert obj.metadata["front"] == (None if g.front is None else g.front.tolist())
        # Handles, if the generator makes any, in the mesh frame.
        expected_handles = list(getattr(g, "handles", None) or ())
        assert len(obj.handles) == len(expected_handles)
        for h, e in zip(obj.handles, expected_handles):
            np.testing.assert_allclose(h.pose, e.pose, rtol=0, atol=1e-12)
            np.testing.assert_allclose(h.size, e.size, rtol=0, atol=1e-12)


def test_functional_pose_correct_against_the_annotation(written):
    _, ds = written
    for obj in ds:
        R, z = obj.upright_rotation, obj.upright_height
        assert obj.functional_pose_correct(rzyx(1.3, 0, 0) @ R, z + 0.004)
        tipped = rzyx(0, np.pi / 2, 0) @ R
        z_tipped = -(obj.load_mesh().vertices @ tipped.T)[:, 2].min()
        assert not obj.functional_pose_correct(tipped, z_tipped)
        assert not obj.functional_pose_correct(R, z + 0.05)
    upright = ds[0].upright_pose
    np.testing.assert_array_equal(upright[:3, :3], ds[0].upright_rotation)
    np.testing.assert_array_equal(upright[:3, 3], [0, 0, ds[0].upright_height])


def test_object_without_upright_pose_cannot_be_scored(tmp_path):
    _write_box(tmp_path / "m.obj")
    _manifest(tmp_path, [{"name": "ball", "mesh": "m.obj", "label": "non_chair"}])
    obj = datasets.load(tmp_path)["ball"]
    assert obj.upright_rotation is None and obj.upright_height is None and obj.upright_pose is None
    with pytest.raises(InputError, match="ball"):
        obj.functional_pose_correct(np.eye(3), 0.0)


def test_handles_are_written_and_read(tmp_path, monkeypatch):
    real = gen.generate("four_leg_chair", 0)
    pose = np.eye(4)
    pose[:3, :3] = rzyx(0.5, 0.0, 0.0)
    pose[:3, 3] = [0.1, -0.2, 0.3]
    handle = SimpleNamespace(pose=pose, size=(0.1, 0.02, 0.03), tag_size=0.04, tag_id=7)
    fake = SimpleNamespace(**{k: getattr(real, k) for k in ("name", "kind", "label", "mesh", "upright_rotation",
                                                             "front", "seat_height", "params")},
                           handles=(handle,))
    monkeypatch.setattr(gen, "generate_set", lambda kinds, per_kind, seed: [fake])
    ds = datasets.write_generated(tmp_path / "ds")
    (h,) = ds["four_leg_chair_s0"].handles
    np.testing.assert_allclose(h.rotation, pose[:3, :3], atol=1e-15)
    np.testing.assert_allclose(h.position, [0.1, -0.2, 0.3], atol=1e-15)
    np.testing.assert_allclose(h.size, [0.1, 0.02, 0.03])
    assert (h.tag_size, h.tag_id) == (0.04, 7)
    np.testing.assert_allclose(h.pose, pose, atol=1e-15)


def test_write_objects_of_ones_own(tmp_path):
    # A box lying on its side in its file (upright: turned back by 90 degrees about x, origin at
    # its centre) and a generated chair with its handles and some metadata.
    box = trimesh.creation.box((0.3, 0.2, 0.1))
    R_box = Rotation.from_euler("x", 90, degrees=True).as_matrix()
    chair = gen.generate("four_leg_chair", 1)
    before = box.vertices.copy()
    ds = datasets.write(tmp_path / "mine", [
        SimpleNamespace(name="lying_box", mesh=box, label="non_chair", upright_rotation=R_box),
        SimpleNamespace(name="chair", mesh=chair.mesh, label="chair", upright_rotation=chair.upright_rotation,
                        kind="four_leg_chair", handles=chair.handles, metadata={"note": "mine", "n": 3}),
    ], description="my objects")
    np.testing.assert_array_equal(box.vertices, before)
    assert ds.names == ["lying_box", "chair"] and ds.name == "mine" and ds.description == "my objects"
    b, c = ds["lying_box"], ds["chair"]
    assert (b.label, b.kind, c.label, c.kind) == ("non_chair", None, "chair", "four_leg_chair")
    np.testing.assert_allclose(b.upright_rotation, R_box, atol=1e-15)
    # The lowest-vertex rule: the box's 0.2 m side stands vertical, its centre 0.1 m up.
    assert b.upright_height == pytest.approx(0.1, abs=1e-12)
    np.testing.assert_array_equal(b.load_mesh().vertices, box.vertices)
    assert len(c.handles) == 4 and c.metadata == {"note": "mine", "n": 3}
    np.testing.assert_allclose(c.handles[0].pose, chair.handles[0].pose, atol=1e-15)

    good = SimpleNamespace(name="a", mesh=box, label="chair", upright_rotation=np.eye(3))
    nan_box = box.copy()
    nan_box.vertices[0] = np.nan

    def bad(**change):
        return SimpleNamespace(**{**vars(good), **change})

    for i, (objects, match) in enumerate([
        ([good, good], "duplicate object names a"),
        ([bad(label="stool")], "label must be one of"),
        ([bad(mesh=(box.vertices, box.faces))], "mesh must be a trimesh"),
        ([bad(mesh=trimesh.Trimesh())], "mesh must be a trimesh.Trimesh with faces"),
        ([good, bad(name="b", mesh=nan_box)], "NaN"),
        ([bad(name="")], "file name"),
        ([bad(name=" a")], "file name"),
        ([bad(name="../../outside")], "file name"),
        ([bad(name="..")], "file name"),
        ([bad(kind=3)], "kind"),
        ([bad(metadata=[1, 2])], "metadata must be a mapping"),
        ([good, bad(name="b", metadata={"x": float("nan")})], "JSON"),
        ([bad(handles=[SimpleNamespace(pose=np.eye(3), size=(0.1, 0.02, 0.03))])], "handles"),
        ([good, bad(name="b", upright_rotation=np.diag([1.0, 1.0, -1.0]))], "upright_rotation"),
    ]):
        # Refused before anything is written, even after a good object.
        with pytest.raises(InputError, match=match):
            datasets.write(tmp_path / f"bad{i}", objects)
        assert not (tmp_path / f"bad{i}").exists(), match
    assert not (tmp_path.parent / "outside.obj").exists()


def test_missing_height_comes_from_the_lowest_vertex_rule(tmp_path):
    _write_box(tmp_path / "m.obj", lo=(-0.1, -0.2, -0.3), hi=(0.1, 0.2, 0.3))
    R = rzyx(0.0, np.pi / 2, 0.0)  # maps the file's x axis to -z: the box rests on its x = 0.1 face
    _manifest(tmp_path, [{"name": "b", "mesh": "m.obj", "label": "chair", "upright": {"rotation": R.tolist()}}])
    assert datasets.load(tmp_path)["b"].upright_height == pytest.approx(0.1, abs=1e-12)


# --------------------------------------------------------------------------------------------
# The annotated-folder layout
# --------------------------------------------------------------------------------------------


@pytest.mark.skipif(not CALIBRATION.is_dir(), reason=f"reference chairs not found in {CALIBRATION}")
def test_calibration_folder():
    ds = datasets.load(CALIBRATION)
    assert ds.name == "calibration"
    assert [o.name for o in ds] == ["chair_0890", "chair_0891", "chair_0892"]
    assert len(ds.chairs) == 3 and not ds.non_chairs
    for obj in ds:
        rows = np.loadtxt(CALIBRATION / obj.name / f"{obj.name}_annotation.csv", delimiter=",")
        vertices = trimesh.load(CALIBRATION / obj.name / f"{obj.name}.obj", force="mesh").vertices
        assert obj.mesh_path == CALIBRATION.resolve() / obj.name / f"{obj.name}.obj"
        np.testing.assert_allclose(obj.upright_rotation, rows[1:4], rtol=0, atol=1e-15)
        assert obj.upright_height == pytest.approx(-(vertices @ rows[1:4].T)[:, 2].min(), abs=1e-9)
        assert obj.metadata["annotated_com_height"] == rows[0, 2]
        assert obj.functional_pose_correct(rows[1:4], obj.upright_height)


def _write_box(path: Path, lo=(-0.1, -0.15, 0.0), hi=(0.1, 0.15, 0.2)) -> trimesh.Trimesh:
    lo, hi = np.asarray(lo, float), np.asarray(hi, float)
    box = trimesh.creation.box(extents=hi - lo, transform=trimesh.transformations.translation_matrix((lo + hi) / 2))
    path.parent.mkdir(parents=True, exist_ok=True)
    box.export(path)
    return box


def _write_csv(path: Path, R: np.ndarray, com=(0.0, 0.0, 0.123)) -> None:
    path.write_text("\n".join(",".join(repr(float(x)) for x in row) for row in [com, *R]) + "\n")


def test_synthetic_annotated_folder(tmp_path):
    Q = Rotation.from_rotvec([0.3, -1.1, 0.4]).as_matrix()  # the file frame is the box tilted by Qᵀ
    for name, lift in (("box_b", 0.05), ("box_a", 0.0)):
        box = _write_box(tmp_path / name / f"{name}.obj", lo=(-0.1, -0.15, lift), hi=(0.1, 0.15, lift + 0.2))
        box.apply_transform(np.block([[Q.T, np.zeros((3, 1))], [0, 0, 0, 1]]))
        box.export(tmp_path / name / f"{name}.obj")
        _write_csv(tmp_path / name / f"{name}_annotation.csv", Q)
        (tmp_path / name / f"{name}_vhacd.obj").write_text("garbage, never read\n")
        (tmp_path / name / f"{name}.urdf").write_text("<robot/>")
    (tmp_path / ".hidden").mkdir()
    ds = datasets.load(tmp_path)
    assert ds.names == ["box_a", "box_b"] and len(ds.chairs) == 2
    # Upright, box_a rests on its bottom face (origin on the table), box_b's origin is 5 cm below
    # (to the 8 decimals of trimesh's OBJ export).
    assert ds["box_a"].upright_height == pytest.approx(0.0, abs=1e-7)
    assert ds["box_b"].upright_height == pytest.approx(-0.05, abs=1e-7)
    assert ds["box_a"].metadata["annotated_com_height"] == 0.123
    np.testing.assert_allclose(ds["box_a"].upright_rotation, Q, atol=1e-15)


def test_annotation_in_a_manifest(tmp_path):
    Q = rzyx(0.2, 0.0, np.pi)  # upside down in the file
    box = _write_box(tmp_path / "m.obj")
    box.apply_transform(np.block([[Q.T, np.zeros((3, 1))], [0, 0, 0, 1]]))
    box.export(tmp_path / "m.obj")
    (tmp_path / "ann").mkdir()
    _write_csv(tmp_path / "ann" / "x.csv", Q)
    _manifest(tmp_path, [{"name": "c", "mesh": "m.obj", "label": "chair", "annotation": "ann/x.csv"}])
    obj = datasets.load(tmp_path)["c"]
    assert obj.upright_height == pytest.approx(0.0, abs=1e-7)
    assert obj.metadata == {"annotation": "ann/x.csv", "annotated_com_height": 0.123}


def test_annotated_folder_missing_files(tmp_path):
    _write_box(tmp_path / "c1" / "c1.obj")
    with pytest.raises(InputError, match="c1_annotation.csv"):
        datasets.load(tmp_path)
    with pytest.raises(InputError, match="no manifest.json"):
        datasets.load(tmp_path / "c1")  # no subfolders at all


@pytest.mark.parametrize("text, match", [
    ("", "not a CSV"),
    ("1,2,3\n1,0,0\n0,1,0\n", "4 rows"),
    ("1,2,3\n1,0,0\n0,1,0\n0,0,x\n", "not a CSV"),
    ("1,2,3\n1,0,0\n0,1,0\n0,0,nan\n", "NaN"),
    ("1,2,3\n1,0,0\n0,1,0\n0,0,-1\n", "not a rotation"),
])
def test_bad_annotation_csv(tmp_path, text, match):
    _write_box(tmp_path / "c1" / "c1.obj")
    (tmp_path / "c1" / "c1_annotation.csv").write_text(text)
    with pytest.raises(InputError, match=match) as e:
        datasets.load(tmp_path)
    assert "c1" in str(e.value)


# --------------------------------------------------------------------------------------------
# Validation of manifests
# --------------------------------------------------------------------------------------------


def _manifest(root: Path, objects, **top) -> Path:
    data = {"format": "chairprep-dataset", "version": 1, "name": "t", "objects": objects, **top}
    (root / "manifest.json").write_text(json.dumps(data))
    return root


def _good(name="obj1", **over):
    entry = {"name": name, "mesh": "m.obj", "label": "chair",
             "upright": {"rotation": np.eye(3).tolist(), "height": 0.0}}
    entry.update(over)
    return {k: v for k, v in entry.items() if v is not ...}


def test_good_manifest_loads(tmp_path):
    _write_box(tmp_path / "m.obj")
    _manifest(tmp_path, [_good(), _good("obj2", label="non_chair", upright=..., kind="box", metadata={"a": 1})],
              description="d", metadata={"source": "me"})
    ds = datasets.load(str(tmp_path))
    assert ds.name == "t" and ds.description == "d" and ds.metadata == {"source": "me"}
    assert ds.names == ["obj1", "obj2"]
    assert ds["obj2"].kind == "box" and ds["obj2"].metadata == {"a": 1}


ROT_BAD = [[1, 0, 0], [0, 1, 0], [0, 0, -1]]  # a reflection


@pytest.mark.parametrize("objects, match", [
    ([_good(name=...)], r"objects\[0\]: missing key 'name'"),
    ([_good(mesh=...)], "'obj1': missing key 'mesh'"),
    ([_good(label=...)], "'obj1': missing key 'label'"),
    ([_good(), _good()], "'obj1': duplicate name"),
    ([_good(label="stool")], "'obj1': unknown label 'stool'"),
    ([_good(mesh="nope.obj")], "'obj1': mesh file 'nope.obj' not found"),
    ([_good(mesh="m.xyz")], "'obj1': mesh 'm.xyz' has an unsupported extension"),
    ([_good(mesh="../m.obj")], "'obj1': mesh must stay inside the dataset folder"),
    ([_good(mesh="/etc/passwd")], "'obj1': mesh must be relative"),
    ([_good(upright={"rotation": [[1, 0], [0, 1]]})], "'obj1': upright.rotation must be a 3 x 3"),
    ([_good(upright={"rotation": ROT_BAD})], "'obj1': upright.rotation is not a rotation"),
    ([_good(upright={"rotation": [[2, 0, 0], [0, 1, 0], [0, 0, 1]]})], "'obj1': upright.rotation is not a rotation"),
    ([_good(upright={"rotation": np.eye(3).tolist(), "height": float("nan")})], "'obj1': upright.height must be finite"),
    ([_good(upright={"rotation": np.eye(3).tolist(), "height": "0"})], "'obj1': upright.height must be a number"),
    ([_good(upright={"height": 0.0})], "'obj1': upright: missing key 'rotation'"),
    ([_good(upright=...)], "'obj1': a chair needs an upright pose"),
    ([_good(annotation="x.csv")], "'obj1': give either 'upright' or 'annotation'"),
    ([_good(upright=..., annotation="../x.csv")], "'obj1': annotation must stay inside"),
    ([_good(upright=..., annotation="x.csv")], "'obj1': annotation file .* not found"),
    ([_good(uprigth={})], "'obj1': unknown key 'uprigth'"),
    ([_good(kind=3)], "'obj1': kind must be"),
    ([_good(metadata=[1])], "'obj1': metadata must be a JSON object"),
    ([_good(handles={})], "'obj1': handles must be a list"),
    ([_good(handles=[{"rotation": np.eye(3).tolist(), "position": [0, 0, 0]}])],
     r"'obj1': handles\[0\]: missing key 'size'"),
    ([_good(handles=[{"rotation": np.eye(3).tolist(), "position": [0, 0], "size": [1, 1, 1]}])],
     r"'obj1': handles\[0\].position must be a list of 3"),
    ([_good(handles=[{"rotation": np.eye(3).tolist(), "position": [0, 0, 0], "size": [1, 0, 1]}])],
     r"'obj1': handles\[0\].size must be positive"),
    ([_good(handles=[{"rotation": ROT_BAD, "position": [0, 0, 0], "size": [1, 1, 1]}])],
     r"'obj1': handles\[0\].rotation is not a rotation"),
    ([_good(handles=[{"rotation": np.eye(3).tolist(), "position": [0, 0, 0], "size": [1, 1, 1], "tag_id": -1}])],
     r"'obj1': handles\[0\].tag_id"),
    ([_good(name="")], r"objects\[0\].name must be a non-empty string"),
    (["x"], r"objects\[0\] must be a JSON object"),
])
def test_bad_objects(tmp_path, objects, match):
    _write_box(tmp_path / "m.obj")
    (tmp_path / "m.xyz").write_text("x")
    _manifest(tmp_path, objects)
    with pytest.raises(InputError, match=match):
        datasets.load(tmp_path)


@pytest.mark.parametrize("text, match", [
    ("{not json", "not valid JSON"),
    ("[]", "must hold a JSON object"),
    (json.dumps({"format": "other", "version": 1, "objects": []}), "format must be 'chairprep-dataset'"),
    (json.dumps({"format": "chairprep-dataset", "version": 2, "objects": []}), "unsupported version 2"),
    (json.dumps({"format": "chairprep-dataset", "version": True, "objects": []}), "unsupported version True"),
    (json.dumps({"format": "chairprep-dataset", "objects": []}), "missing key 'version'"),
    (json.dumps({"format": "chairprep-dataset", "version": 1}), "missing key 'objects'"),
    (json.dumps({"format": "chairprep-dataset", "version": 1, "objects": {}}), "objects must be a list"),
    (json.dumps({"format": "chairprep-dataset", "version": 1, "objects": [], "extra": 1}), "unknown key 'extra'"),
    (json.dumps({"format": "chairprep-dataset", "version": 1, "objects": [], "name": 5}), "name must be"),
])
def test_bad_manifests(tmp_path, text, match):
    (tmp_path / "manifest.json").write_text(text)
    with pytest.raises(InputError, match=match):
        datasets.load(tmp_path)


def test_missing_folder(tmp_path):
    with pytest.raises(InputError, match="does not exist"):
        datasets.load(tmp_path / "nope")
    (tmp_path / "f").write_text("")
    with pytest.raises(InputError, match="not a folder"):
        datasets.load(tmp_path / "f")
    (tmp_path / "empty").mkdir()
    with pytest.raises(InputError, match="no manifest.json"):
        datasets.load(tmp_path / "empty")
    with pytest.raises(InputError, match="must be a str or path"):
        datasets.load(None)


def test_unreadable_mesh(tmp_path):
    (tmp_path / "m.obj").write_text("this is not an obj\n")
    _manifest(tmp_path, [_good(upright={"rotation": np.eye(3).tolist()})])  # needs the mesh for the height
    with pytest.raises(InputError, match="'obj1'"):
        datasets.load(tmp_path)


# --------------------------------------------------------------------------------------------
# Writing: overwrite protection and arguments
# --------------------------------------------------------------------------------------------


def test_overwrite_protection(tmp_path):
    (tmp_path / "notes.txt").write_text("mine")
    with pytest.raises(InputError, match="not empty"):
        datasets.write_generated(tmp_path, kinds=["box"])
    assert sorted(p.name for p in tmp_path.iterdir()) == ["notes.txt"]
    ds = datasets.write_generated(tmp_path, kinds=["box"], overwrite=True)
    assert ds.names == ["box_s0"] and (tmp_path / "notes.txt").read_text() == "mine"
    ds = datasets.write_generated(tmp_path, kinds=["cup"], overwrite=True)
    assert ds.names == ["cup_s0"]
    (tmp_path / "file").write_text("")
    with pytest.raises(InputError, match="not a folder"):
        datasets.write_generated(tmp_path / "file", kinds=["box"], overwrite=True)


def test_write_generated_rejects_bad_arguments(tmp_path):
    with pytest.raises(InputError, match="unknown object kind"):
        datasets.write_generated(tmp_path / "a", kinds=["nope"])
    with pytest.raises(InputError, match="duplicate object names box_s0"):
        datasets.write_generated(tmp_path / "b", kinds=["box", "box"])
    assert not (tmp_path / "a").exists() and not (tmp_path / "b").exists()


def test_default_kinds_cover_every_kind(tmp_path):
    ds = datasets.write_generated(tmp_path)
    assert [o.kind for o in ds] == list(gen.KINDS)
    assert [o.label for o in ds] == list(gen.KINDS.values())


# --------------------------------------------------------------------------------------------
# Command line
# --------------------------------------------------------------------------------------------


def test_cli_generate_and_show(tmp_path, capsys):
    out = tmp_path / "ds"
    assert main(["dataset", "generate", str(out), "--kinds", "four_leg_chair", "stool", "--per-kind", "2",
                 "--seed", "3"]) == 0
    line = capsys.readouterr().out.strip()
    assert line == f"wrote 4 objects (2 chairs, 2 non-chairs) to {out.resolve()}"
    assert datasets.load(out).names == ["four_leg_chair_s3", "four_leg_chair_s4", "stool_s3", "stool_s4"]

    assert main(["dataset", "show", str(out)]) == 0
    lines = capsys.readouterr().out.splitlines()
    assert lines[0].startswith("ds: 4 objects (2 chairs, 2 non-chairs)")
    assert lines[1].split() == ["name", "label", "kind", "height", "m", "mesh"]
    assert lines[2].split() == ["four_leg_chair_s3", "chair", "four_leg_chair", "0.0000", "meshes/four_leg_chair_s3.obj"]
    assert lines[5].split() == ["stool_s4", "non_chair", "stool", "0.0000", "meshes/stool_s4.obj"]

    assert main(["dataset", "generate", str(out)]) == 1
    assert "not empty" in capsys.readouterr().err
    assert main(["dataset", "show", str(tmp_path / "missing")]) == 1
    assert "does not exist" in capsys.readouterr().err
    (out / "manifest.json").write_text("{")
    assert main(["dataset", "show", str(out)]) == 1
    assert "not valid JSON" in capsys.readouterr().err


def test_cli_dataset_without_action_prints_help(capsys):
    assert main(["dataset"]) == 2
    out = capsys.readouterr().out
    assert "generate" in out and "show" in out


def test_cli_subprocess(tmp_path):
    exe = shutil.which("chairprep")
    cmd = [exe] if exe else [sys.executable, "-m", "chairprep"]
    done = subprocess.run([*cmd, "dataset", "generate", str(tmp_path / "d"), "--kinds", "box"],
                          capture_output=True, text=True, timeout=60)
    assert done.returncode == 0, done.stderr
    assert "1 objects (0 chairs, 1 non-chairs)" in done.stdout
    done = subprocess.run([*cmd, "dataset", "generate", str(tmp_path / "d"), "--kinds", "box"],
                          capture_output=True, text=True, timeout=60)
    assert done.returncode == 1 and "Traceback" not in done.stderr and "not empty" in done.stderr
