//! The Python binding `chairprep._engine`: numpy ↔ plain Rust data and errors → the
//! `chairprep.errors` tree. No physics here.

use numpy::ndarray::Array2;
use numpy::{IntoPyArray, PyArray2, PyArray3, PyReadonlyArray1, PyReadonlyArray2};
use pyo3::exceptions::{PyRuntimeError, PyValueError};
use pyo3::prelude::*;
use pyo3::types::PyDict;

use crate::body;
use crate::classify::{self, SittingImaginationParams};
use crate::error::EngineError;
use crate::math::{Mat3, Vec3};
use crate::pose::Pose;
use crate::pose::{self, mat_from_rows, mat_to_rows, Equivalence};
use crate::sam::SamParams;
use crate::settle::SettleParams;
use crate::shape::{self, DecompositionParams, MassProps, RigidObject, TriMeshData};
use crate::sitting::{FixedObject, SittingDropParams};
use crate::stable::{self, StablePoseParams};
use std::collections::HashMap;
use std::sync::atomic::Ordering;

fn to_py_err(py: Python<'_>, e: EngineError) -> PyErr {
    let class = match e {
        EngineError::InvalidMesh(_) => "MeshError",
        EngineError::InvalidParameter(_) => "InputError",
        EngineError::Simulation(_) => "SimulationError",
    };
    let msg = e.to_string();
    match py.import("chairprep.errors").and_then(|m| m.getattr(class)) {
        Ok(cls) => cls
            .call1((msg,))
            .map(PyErr::from_value)
            .unwrap_or_else(|err| err),
        Err(_) => match e {
            EngineError::Simulation(_) => PyRuntimeError::new_err(msg),
            _ => PyValueError::new_err(msg),
        },
    }
}

fn vec3s(name: &str, a: &PyReadonlyArray2<'_, f64>) -> PyResult<Vec<Vec3>> {
    let v = a.as_array();
    if v.ncols() != 3 {
        return Err(PyValueError::new_err(format!(
            "{name} must have shape (n, 3), got {:?}",
            v.shape()
        )));
    }
    Ok(v.rows()
        .into_iter()
        .map(|r| Vec3::new(r[0], r[1], r[2]))
        .collect())
}

/// A (k, 3, 3) array as k row-major matrices.
fn mat3s(name: &str, a: &numpy::PyReadonlyArray3<'_, f64>) -> PyResult<Vec<Mat3>> {
    let r = a.as_array();
    if r.shape()[1..] != [3, 3] {
        return Err(PyValueError::new_err(format!(
            "{name} must have shape (k, 3, 3), got {:?}",
            r.shape()
        )));
    }
    Ok((0..r.shape()[0])
        .map(|i| {
            let mut rows = [[0.0; 3]; 3];
            for (a, row) in rows.iter_mut().enumerate() {
                for (b, x) in row.iter_mut().enumerate() {
                    *x = r[[i, a, b]];
                }
            }
            mat_from_rows(rows)
        })
        .collect())
}

fn faces(name: &str, a: &PyReadonlyArray2<'_, i64>) -> PyResult<Vec<[u32; 3]>> {
    let f = a.as_array();
    if f.ncols() != 3 {
        return Err(PyValueError::new_err(format!(
            "{name} must have shape (m, 3), got {:?}",
            f.shape()
        )));
    }
    f.rows()
        .into_iter()
        .map(|r| {
            let mut t = [0u32; 3];
            for k in 0..3 {
                t[k] = u32::try_from(r[k]).map_err(|_| {
                    PyValueError::new_err(format!("{name} holds an invalid index {}", r[k]))
                })?;
            }
            Ok(t)
        })
        .collect()
}

fn mat3(name: &str, a: &PyReadonlyArray2<'_, f64>) -> PyResult<Mat3> {
    let m = a.as_array();
    if m.shape() != [3, 3] {
        return Err(PyValueError::new_err(format!(
            "{name} must have shape (3, 3), got {:?}",
            m.shape()
        )));
    }
    let mut rows = [[0.0; 3]; 3];
    for i in 0..3 {
        for j in 0..3 {
            rows[i][j] = m[[i, j]];
        }
    }
    Ok(mat_from_rows(rows))
}

fn mesh_data(
    vertices: &PyReadonlyArray2<'_, f64>,
    faces_: &PyReadonlyArray2<'_, i64>,
) -> PyResult<TriMeshData> {
    Ok(TriMeshData {
        vertices: vec3s("vertices", vertices)?,
        faces: faces("faces", faces_)?,
    })
}

fn array_of_vec3<'py>(py: Python<'py>, v: &[Vec3]) -> Bound<'py, PyArray2<f64>> {
    let mut a = Array2::<f64>::zeros((v.len(), 3));
    for (i, p) in v.iter().enumerate() {
        a[[i, 0]] = p.x;
        a[[i, 1]] = p.y;
        a[[i, 2]] = p.z;
    }
    a.into_pyarray(py)
}

fn rotations<'py>(py: Python<'py>, rs: impl Iterator<Item = Mat3>) -> Bound<'py, PyArray3<f64>> {
    let flat: Vec<f64> = rs
        .flat_map(|r| mat_to_rows(&r).into_iter().flatten())
        .collect();
    let n = flat.len() / 9;
    numpy::ndarray::Array3::from_shape_vec((n, 3, 3), flat)
        .expect("9 entries per rotation")
        .into_pyarray(py)
}

fn mass_props(
    mass: f64,
    center_of_mass: &PyReadonlyArray1<'_, f64>,
    inertia: &PyReadonlyArray2<'_, f64>,
) -> PyResult<MassProps> {
    let c = center_of_mass.as_array();
    if c.len() != 3 {
        return Err(PyValueError::new_err(format!(
            "center_of_mass must have shape (3,), got {:?}",
            c.shape()
        )));
    }
    Ok(MassProps {
        mass,
        center_of_mass: Vec3::new(c[0], c[1], c[2]),
        inertia: mat3("inertia", inertia)?,
    })
}

/// A mesh handed to Python: `(vertices (n, 3) float64, faces (m, 3) int64)`.
type PyMesh<'py> = (Bound<'py, PyArray2<f64>>, Bound<'py, PyArray2<i64>>);

/// Convex decomposition (parry V-HACD); returns a list of (vertices, faces) pieces.
#[pyfunction]
#[pyo3(signature = (vertices, faces, *, resolution = 64, concavity = 0.01, max_hulls = 64))]
fn decompose<'py>(
    py: Python<'py>,
    vertices: PyReadonlyArray2<'py, f64>,
    faces: PyReadonlyArray2<'py, i64>,
    resolution: u32,
    concavity: f64,
    max_hulls: u32,
) -> PyResult<Vec<PyMesh<'py>>> {
    let mesh = mesh_data(&vertices, &faces)?;
    let params = DecompositionParams {
        resolution,
        concavity,
        max_hulls,
    };
    let pieces = py
        .detach(|| shape::decompose(&mesh, &params))
        .map_err(|e| to_py_err(py, e))?;
    Ok(pieces
        .iter()
        .map(|p| {
            let f: Vec<i64> = p
                .faces
                .iter()
                .flat_map(|t| t.iter().map(|&i| i as i64))
                .collect();
            let f = Array2::from_shape_vec((p.faces.len(), 3), f).expect("3 indices per face");
            (array_of_vec3(py, &p.vertices), f.into_pyarray(py))
        })
        .collect())
}

/// Stable-pose imagination of a rigid object given by convex pieces and mass properties.
///
/// Returns a dict of numpy arrays; poses are of the object's body frame in the world.
#[pyfunction]
#[pyo3(signature = (pieces, mass, center_of_mass, inertia, *, n_pitch = 15, n_roll = 15, seed = 0,
    dt = 1.0 / 60.0, substeps = 4, friction = 0.8, restitution = 0.0, drop_clearance = 0.02,
    perturbation = 0.05, perturbation_time = 0.3, angular_damping = 0.0, settle_speed = 0.05, settle_displacement = 0.002,
    settle_window = 0.25,
    max_time = 10.0, max_angle = 0.05, max_height = 0.01, threads = 0, drop_rotations = None))]
#[allow(clippy::too_many_arguments)]
fn imagine_stable_poses<'py>(
    py: Python<'py>,
    pieces: Vec<(PyReadonlyArray2<'py, f64>, PyReadonlyArray2<'py, i64>)>,
    mass: f64,
    center_of_mass: PyReadonlyArray1<'py, f64>,
    inertia: PyReadonlyArray2<'py, f64>,
    n_pitch: usize,
    n_roll: usize,
    seed: u64,
    dt: f64,
    substeps: usize,
    friction: f64,
    restitution: f64,
    drop_clearance: f64,
    perturbation: f64,
    perturbation_time: f64,
    angular_damping: f64,
    settle_speed: f64,
    settle_displacement: f64,
    settle_window: f64,
    max_time: f64,
    max_angle: f64,
    max_height: f64,
    threads: usize,
    drop_rotations: Option<numpy::PyReadonlyArray3<'py, f64>>,
) -> PyResult<Bound<'py, PyDict>> {
    let drop_rotations = drop_rotations
        .map(|r| mat3s("drop_rotations", &r))
        .transpose()?;
    let pieces = pieces
        .iter()
        .map(|(v, f)| mesh_data(v, f))
        .collect::<PyResult<Vec<_>>>()?;
    let props = mass_props(mass, &center_of_mass, &inertia)?;
    let params = StablePoseParams {
        n_pitch,
        n_roll,
        seed,
        dt,
        substeps,
        friction,
        restitution,
        drop_clearance,
        perturbation,
        perturbation_time,
        angular_damping,
        settle: SettleParams {
            speed: settle_speed,
            displacement: settle_displacement,
            window: settle_window,
            max_time,
        },
        equivalence: Equivalence {
            max_angle,
            max_height,
        },
        threads,
    };
    let set = py
        .detach(|| {
            let object = RigidObject::new(pieces, props)?;
            match &drop_rotations {
                Some(r) => stable::stable_poses_from(&object, r, &params),
                None => stable::imagine_stable_poses(&object, &params),
            }
        })
        .map_err(|e| to_py_err(py, e))?;

    let d = PyDict::new(py);
    let ps = &set.poses;
    d.set_item(
        "rotation",
        rotations(py, ps.iter().map(|p| p.pose.rotation)),
    )?;
    d.set_item(
        "translation",
        array_of_vec3(
            py,
            &ps.iter().map(|p| p.pose.translation).collect::<Vec<_>>(),
        ),
    )?;
    d.set_item(
        "pitch",
        ps.iter()
            .map(|p| p.pitch)
            .collect::<Vec<_>>()
            .into_pyarray(py),
    )?;
    d.set_item(
        "roll",
        ps.iter()
            .map(|p| p.roll)
            .collect::<Vec<_>>()
            .into_pyarray(py),
    )?;
    d.set_item(
        "height",
        ps.iter()
            .map(|p| p.height)
            .collect::<Vec<_>>()
            .into_pyarray(py),
    )?;
    d.set_item(
        "com_height",
        ps.iter()
            .map(|p| p.com_height)
            .collect::<Vec<_>>()
            .into_pyarray(py),
    )?;
    d.set_item(
        "count",
        ps.iter()
            .map(|p| p.count as i64)
            .collect::<Vec<_>>()
            .into_pyarray(py),
    )?;
    d.set_item(
        "probability",
        ps.iter()
            .map(|p| p.probability)
            .collect::<Vec<_>>()
            .into_pyarray(py),
    )?;
    d.set_item(
        "uniform_probability",
        ps.iter()
            .map(|p| p.uniform_probability)
            .collect::<Vec<_>>()
            .into_pyarray(py),
    )?;
    let dr = &set.drops;
    d.set_item(
        "drop_pitch",
        dr.iter()
            .map(|x| x.pitch)
            .collect::<Vec<_>>()
            .into_pyarray(py),
    )?;
    d.set_item(
        "drop_roll",
        dr.iter()
            .map(|x| x.roll)
            .collect::<Vec<_>>()
            .into_pyarray(py),
    )?;
    d.set_item(
        "drop_rotation",
        rotations(py, dr.iter().map(|x| x.pose.rotation)),
    )?;
    d.set_item(
        "drop_translation",
        array_of_vec3(
            py,
            &dr.iter().map(|x| x.pose.translation).collect::<Vec<_>>(),
        ),
    )?;
    d.set_item(
        "drop_settled",
        dr.iter()
            .map(|x| x.settled)
            .collect::<Vec<_>>()
            .into_pyarray(py),
    )?;
    d.set_item(
        "drop_failed",
        dr.iter()
            .map(|x| x.failed)
            .collect::<Vec<_>>()
            .into_pyarray(py),
    )?;
    d.set_item(
        "drop_steps",
        dr.iter()
            .map(|x| x.steps as i64)
            .collect::<Vec<_>>()
            .into_pyarray(py),
    )?;
    d.set_item(
        "drop_coset",
        dr.iter()
            .map(|x| x.coset.map_or(-1, |k| k as i64))
            .collect::<Vec<_>>()
            .into_pyarray(py),
    )?;
    Ok(d)
}

/// SAM thresholds by name over the defaults; an unknown name is an error.
fn sam_params(overrides: Option<HashMap<String, f64>>) -> PyResult<SamParams> {
    let mut p = SamParams::default();
    for (k, v) in overrides.unwrap_or_default() {
        if !v.is_finite() {
            return Err(PyValueError::new_err(format!(
                "SAM threshold {k} must be finite, got {v}"
            )));
        }
        match k.as_str() {
            "j_max" => p.j_max = v,
            "l_max" => p.l_max = v,
            "c_min" => p.c_min = v,
            "c_min_loose" => p.c_min_loose = v,
            "s_strict" => p.s_strict = v,
            "s_max" => p.s_max = v,
            "ss_min" => p.ss_min = v,
            "height_min_frac" => p.height_min_frac = v,
            "height_max_frac" => p.height_max_frac = v,
            "delta_h_frac" => p.delta_h_frac = v,
            "require_settled" => p.require_settled = v != 0.0,
            _ => {
                return Err(PyValueError::new_err(format!(
                    "unknown SAM threshold {k:?}"
                )))
            }
        }
    }
    Ok(p)
}

/// The SAM thresholds in force by default, by name (what `sam` overrides).
#[pyfunction]
fn default_sam_thresholds() -> HashMap<&'static str, f64> {
    let p = SamParams::default();
    HashMap::from([
        ("j_max", p.j_max),
        ("l_max", p.l_max),
        ("c_min", p.c_min),
        ("c_min_loose", p.c_min_loose),
        ("s_strict", p.s_strict),
        ("s_max", p.s_max),
        ("ss_min", p.ss_min),
        ("height_min_frac", p.height_min_frac),
        ("height_max_frac", p.height_max_frac),
        ("delta_h_frac", p.delta_h_frac),
        ("require_settled", if p.require_settled { 1.0 } else { 0.0 }),
    ])
}

/// Result of sitting imagination, kept in Rust so that it can be judged again with other
/// thresholds (`rejudge`) without simulating again.
#[pyclass(frozen, module = "chairprep._engine")]
struct SittingRun {
    result: classify::SittingImagination,
    stable_poses: Vec<Pose>,
    n_yaw: usize,
}

#[pymethods]
impl SittingRun {
    /// Agent scale relative to the reference URDF.
    #[getter]
    fn agent_scale(&self) -> f64 {
        self.result.agent_scale
    }

    /// Agent standing height, metres.
    #[getter]
    fn agent_height(&self) -> f64 {
        self.result.agent_height
    }

    /// Per stable pose: whether its odd drop positions were skipped (no first-pass drop sat).
    #[getter]
    fn pruned(&self) -> Vec<bool> {
        self.result.pruned.clone()
    }

    /// The same drops judged with other SAM thresholds and N_min.
    #[pyo3(signature = (*, n_min, sam = None))]
    fn rejudge(&self, n_min: usize, sam: Option<HashMap<String, f64>>) -> PyResult<SittingRun> {
        let params = sam_params(sam)?;
        let mut trials = self.result.trials.clone();
        for t in &mut trials {
            t.sam.rejudge(self.result.agent_height, &params);
        }
        let result = classify::summarise(
            trials,
            &self.stable_poses,
            self.n_yaw,
            n_min,
            self.result.agent_scale,
            self.result.pruned.clone(),
        );
        Ok(SittingRun {
            result,
            stable_poses: self.stable_poses.clone(),
            n_yaw: self.n_yaw,
        })
    }

    /// Per-pose and per-orientation summary as a dict of numpy arrays.
    fn summary<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let r = &self.result;
        let d = PyDict::new(py);
        d.set_item("is_chair", r.is_chair)?;
        d.set_item("functional", r.functional.map_or(-1, |f| f as i64))?;
        d.set_item(
            "n_total",
            r.poses
                .iter()
                .map(|p| p.n_total as i64)
                .collect::<Vec<_>>()
                .into_pyarray(py),
        )?;
        d.set_item(
            "n_max",
            r.poses
                .iter()
                .map(|p| p.n_max as i64)
                .collect::<Vec<_>>()
                .into_pyarray(py),
        )?;
        let (np_, ny) = (r.poses.len(), self.n_yaw);
        let mut n = numpy::ndarray::Array2::<i64>::zeros((np_, ny));
        let mut ss = numpy::ndarray::Array2::<f64>::zeros((np_, ny));
        let mut pos = numpy::ndarray::Array3::<f64>::from_elem((np_, ny, 3), f64::NAN);
        let mut dir = numpy::ndarray::Array3::<f64>::from_elem((np_, ny, 3), f64::NAN);
        for (i, p) in r.poses.iter().enumerate() {
            for (k, o) in p.orientations.iter().enumerate() {
                n[[i, k]] = o.n_correct as i64;
                ss[[i, k]] = o.mean_score;
                for (arr, v) in [(&mut pos, o.position), (&mut dir, o.direction)] {
                    if let Some(v) = v {
                        for c in 0..3 {
                            arr[[i, k, c]] = v[c];
                        }
                    }
                }
            }
        }
        d.set_item("n_correct", n.into_pyarray(py))?;
        d.set_item("mean_score", ss.into_pyarray(py))?;
        d.set_item("position", pos.into_pyarray(py))?;
        d.set_item("direction", dir.into_pyarray(py))?;
        Ok(d)
    }

    /// Every drop as a dict of numpy arrays (one row per drop).
    fn trials<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let ts = &self.result.trials;
        let d = PyDict::new(py);
        let ints =
            |f: &dyn Fn(&classify::SittingTrial) -> i64| ts.iter().map(f).collect::<Vec<_>>();
        let floats =
            |f: &dyn Fn(&classify::SittingTrial) -> f64| ts.iter().map(f).collect::<Vec<_>>();
        let bools =
            |f: &dyn Fn(&classify::SittingTrial) -> bool| ts.iter().map(f).collect::<Vec<_>>();
        d.set_item(
            "stable_pose",
            ints(&|t| t.stable_pose as i64).into_pyarray(py),
        )?;
        d.set_item(
            "orientation",
            ints(&|t| t.orientation as i64).into_pyarray(py),
        )?;
        d.set_item(
            "position_index",
            ints(&|t| t.position as i64).into_pyarray(py),
        )?;
        d.set_item("steps", ints(&|t| t.steps as i64).into_pyarray(py))?;
        d.set_item("yaw", floats(&|t| t.yaw).into_pyarray(py))?;
        d.set_item("offset", floats(&|t| t.offset).into_pyarray(py))?;
        d.set_item("J", floats(&|t| t.sam.j).into_pyarray(py))?;
        d.set_item("L", floats(&|t| t.sam.l).into_pyarray(py))?;
        d.set_item("C", floats(&|t| t.sam.contacts.total).into_pyarray(py))?;
        d.set_item(
            "P_upper",
            floats(&|t| t.sam.contacts.upper).into_pyarray(py),
        )?;
        d.set_item(
            "P_pelvis",
            floats(&|t| t.sam.contacts.pelvis).into_pyarray(py),
        )?;
        d.set_item(
            "P_lthigh",
            floats(&|t| t.sam.contacts.left_thigh).into_pyarray(py),
        )?;
        d.set_item(
            "P_rthigh",
            floats(&|t| t.sam.contacts.right_thigh).into_pyarray(py),
        )?;
        d.set_item("S", floats(&|t| t.sam.s).into_pyarray(py))?;
        d.set_item("H_t", floats(&|t| t.sam.h_t).into_pyarray(py))?;
        d.set_item("H_p", floats(&|t| t.sam.h_p).into_pyarray(py))?;
        d.set_item("SS", floats(&|t| t.sam.ss).into_pyarray(py))?;
        d.set_item("settled", bools(&|t| t.sam.settled).into_pyarray(py))?;
        d.set_item("fell", bools(&|t| t.sam.fell).into_pyarray(py))?;
        d.set_item("failed", bools(&|t| t.sam.failed).into_pyarray(py))?;
        d.set_item("correct", bools(&|t| t.sam.correct).into_pyarray(py))?;
        d.set_item(
            "reasons",
            ts.iter().map(|t| t.sam.reasons.clone()).collect::<Vec<_>>(),
        )?;
        d.set_item(
            "pelvis_position",
            array_of_vec3(
                py,
                &ts.iter()
                    .map(|t| t.pelvis_in_object.translation)
                    .collect::<Vec<_>>(),
            ),
        )?;
        d.set_item(
            "pelvis_rotation",
            rotations(py, ts.iter().map(|t| t.pelvis_in_object.rotation)),
        )?;
        d.set_item(
            "object_rotation",
            rotations(py, ts.iter().map(|t| t.object_pose.rotation)),
        )?;
        d.set_item(
            "object_position",
            array_of_vec3(
                py,
                &ts.iter()
                    .map(|t| t.object_pose.translation)
                    .collect::<Vec<_>>(),
            ),
        )?;
        let q: Vec<f64> = ts.iter().flat_map(|t| t.joint_angles.angles).collect();
        let q = Array2::from_shape_vec((ts.len(), crate::agent::N_JOINTS), q)
            .expect("17 angles per drop");
        d.set_item("joint_angles", q.into_pyarray(py))?;
        let mut seg = numpy::ndarray::Array3::<f64>::from_elem(
            (ts.len(), crate::agent::N_LINKS, 7),
            f64::NAN,
        );
        for (i, t) in ts.iter().enumerate() {
            for (k, (a, b, r)) in t.link_segments.iter().enumerate() {
                for c in 0..3 {
                    seg[[i, k, c]] = a[c];
                    seg[[i, k, 3 + c]] = b[c];
                }
                seg[[i, k, 6]] = *r;
            }
        }
        d.set_item("link_segments", seg.into_pyarray(py))?;
        Ok(d)
    }
}

/// Sitting imagination: the agent dropped onto the fixed object in each stable pose
/// `(rotations[i], positions[i])` (body frame → world, resting on z = 0), turned through `n_yaw`
/// orientations, at `n_positions` points along world +x. The object's collider is its convex
/// `pieces` or, when `mesh = (vertices, faces)` is given, that triangle mesh.
#[pyfunction]
#[pyo3(signature = (pieces, mass, center_of_mass, inertia, rotations, positions, *, mesh = None, n_yaw = 8,
    n_positions = 6, position_step = 0.05, drop_height = 0.15, n_min = 2, agent_scale = None, dt = 1.0 / 60.0,
    substeps = 4, max_time = 2.5, settle_speed = 0.05, settle_displacement = 0.003, settle_window = 0.25,
    contact_distance = 0.02, sam = None, threads = 0, prune = true, progress = None))]
#[allow(clippy::too_many_arguments)]
fn imagine_sitting<'py>(
    py: Python<'py>,
    pieces: Vec<(PyReadonlyArray2<'py, f64>, PyReadonlyArray2<'py, i64>)>,
    mass: f64,
    center_of_mass: PyReadonlyArray1<'py, f64>,
    inertia: PyReadonlyArray2<'py, f64>,
    rotations: numpy::PyReadonlyArray3<'py, f64>,
    positions: PyReadonlyArray2<'py, f64>,
    mesh: Option<(PyReadonlyArray2<'py, f64>, PyReadonlyArray2<'py, i64>)>,
    n_yaw: usize,
    n_positions: usize,
    position_step: f64,
    drop_height: f64,
    n_min: usize,
    agent_scale: Option<f64>,
    dt: f64,
    substeps: usize,
    max_time: f64,
    settle_speed: f64,
    settle_displacement: f64,
    settle_window: f64,
    contact_distance: f64,
    sam: Option<HashMap<String, f64>>,
    threads: usize,
    prune: bool,
    progress: Option<Bound<'py, PyAny>>,
) -> PyResult<SittingRun> {
    let pieces = pieces
        .iter()
        .map(|(v, f)| mesh_data(v, f))
        .collect::<PyResult<Vec<_>>>()?;
    let props = mass_props(mass, &center_of_mass, &inertia)?;
    let mesh = mesh.as_ref().map(|(v, f)| mesh_data(v, f)).transpose()?;
    let r = mat3s("rotations", &rotations)?;
    let t = vec3s("positions", &positions)?;
    if r.len() != t.len() {
        return Err(PyValueError::new_err(format!(
            "rotations and positions must have the same length, got {} and {}",
            r.len(),
            t.len()
        )));
    }
    let stable_poses: Vec<Pose> = r.iter().zip(&t).map(|(&r, &t)| Pose::new(r, t)).collect();
    let params = SittingImaginationParams {
        n_yaw,
        n_positions,
        position_step,
        drop_height,
        n_min,
        drop: SittingDropParams {
            dt,
            substeps,
            settle: SettleParams {
                speed: settle_speed,
                displacement: settle_displacement,
                window: settle_window,
                max_time,
            },
            contact_distance,
        },
        sam: sam_params(sam)?,
        agent_scale,
        threads,
        prune,
    };
    let progress = progress.map(|p| p.unbind());
    let counts = classify::Progress::default();
    let result = py
        .detach(|| {
            let object = match &mesh {
                Some(m) => FixedObject::new(m, &Pose::IDENTITY)?,
                None => {
                    FixedObject::from_rigid(&RigidObject::new(pieces, props)?, &Pose::IDENTITY)?
                }
            };
            let Some(callback) = &progress else {
                return classify::imagine_sitting(&object, &stable_poses, &params);
            };
            // The drops run on a scoped thread; this one reports progress to Python every
            // 0.1 s (re-attaching only for the call; a failing callback is ignored).
            std::thread::scope(|scope| {
                let job = scope.spawn(|| {
                    classify::imagine_sitting_with_progress(&object, &stable_poses, &params, &counts)
                });
                let mut reported = (usize::MAX, usize::MAX);
                loop {
                    let finished = job.is_finished();
                    let n = (
                        counts.done.load(Ordering::Relaxed),
                        counts.total.load(Ordering::Relaxed),
                    );
                    if n != reported && n.1 > 0 {
                        Python::attach(|py| {
                            let _ = callback.call1(py, n);
                        });
                        reported = n;
                    }
                    if finished {
                        break;
                    }
                    std::thread::sleep(std::time::Duration::from_millis(100));
                }
                job.join().unwrap_or_else(|_| {
                    Err(EngineError::Simulation(
                        "sitting imagination panicked".into(),
                    ))
                })
            })
        })
        .map_err(|e| to_py_err(py, e))?;
    Ok(SittingRun {
        result,
        stable_poses,
        n_yaw,
    })
}

/// One primitive from Python: `(kind, dims, rotation (3, 3), translation (3,))`.
type PyPrimitive<'py> = (
    String,
    Vec<f64>,
    PyReadonlyArray2<'py, f64>,
    PyReadonlyArray1<'py, f64>,
);

fn vec3_arg(name: &str, a: &PyReadonlyArray1<'_, f64>) -> PyResult<Vec3> {
    let v = a.as_array();
    if v.len() != 3 {
        return Err(PyValueError::new_err(format!(
            "{name} must have shape (3,), got {:?}",
            v.shape()
        )));
    }
    Ok(Vec3::new(v[0], v[1], v[2]))
}

fn body_primitive(py: Python<'_>, i: usize, p: &PyPrimitive<'_>) -> PyResult<body::Primitive> {
    let (kind, dims, rotation, translation) = p;
    let want = |n: usize| -> PyResult<()> {
        if dims.len() == n {
            Ok(())
        } else {
            Err(to_py_err(
                py,
                EngineError::InvalidParameter(format!(
                    "primitive {i} ({kind}) needs {n} dimensions, got {}",
                    dims.len()
                )),
            ))
        }
    };
    let shape = match kind.as_str() {
        "ball" => {
            want(1)?;
            body::PrimitiveShape::Ball { radius: dims[0] }
        }
        "capsule" => {
            want(2)?;
            body::PrimitiveShape::Capsule {
                half_length: dims[0],
                radius: dims[1],
            }
        }
        "cuboid" => {
            want(3)?;
            body::PrimitiveShape::Cuboid {
                half_extents: Vec3::new(dims[0], dims[1], dims[2]),
            }
        }
        _ => {
            return Err(to_py_err(
                py,
                EngineError::InvalidParameter(format!(
                    "primitive {i}: unknown kind {kind:?}; use 'ball', 'capsule' or 'cuboid'"
                )),
            ))
        }
    };
    Ok(body::Primitive {
        shape,
        pose: Pose::new(
            mat3(&format!("primitive {i} rotation"), rotation)?,
            vec3_arg(&format!("primitive {i} translation"), translation)?,
        ),
    })
}

/// One rigid compound body of primitives released at rest at `(start_rotation,
/// start_position)` (body frame → world) onto the fixed object made of convex `pieces` at
/// `(object_rotation, object_position)` (object frame → world) on the ground z = 0, simulated for
/// `duration` s. An empty `pieces` list means the bare ground. Primitives are
/// `(kind, dims, rotation, translation)` in the body frame: `"ball"` `(radius,)`, `"capsule"`
/// `(half_length, radius)` along its local z, `"cuboid"` `(hx, hy, hz)` half extents. The mass is
/// spread uniformly over the primitives unless `center_of_mass` and `inertia` are given too.
#[pyfunction]
#[pyo3(signature = (primitives, mass, start_rotation, start_position, pieces, object_rotation,
    object_position, *, center_of_mass = None, inertia = None, duration = 3.0, dt = 1.0 / 60.0,
    substeps = 4, sample_every = 6, friction = 0.8, restitution = 0.0, linear_damping = 0.0,
    angular_damping = 0.0, contact_distance = 0.005))]
#[allow(clippy::too_many_arguments)]
fn simulate_body<'py>(
    py: Python<'py>,
    primitives: Vec<PyPrimitive<'py>>,
    mass: f64,
    start_rotation: PyReadonlyArray2<'py, f64>,
    start_position: PyReadonlyArray1<'py, f64>,
    pieces: Vec<(PyReadonlyArray2<'py, f64>, PyReadonlyArray2<'py, i64>)>,
    object_rotation: PyReadonlyArray2<'py, f64>,
    object_position: PyReadonlyArray1<'py, f64>,
    center_of_mass: Option<PyReadonlyArray1<'py, f64>>,
    inertia: Option<PyReadonlyArray2<'py, f64>>,
    duration: f64,
    dt: f64,
    substeps: usize,
    sample_every: usize,
    friction: f64,
    restitution: f64,
    linear_damping: f64,
    angular_damping: f64,
    contact_distance: f64,
) -> PyResult<Bound<'py, PyDict>> {
    let prims = primitives
        .iter()
        .enumerate()
        .map(|(i, p)| body_primitive(py, i, p))
        .collect::<PyResult<Vec<_>>>()?;
    let mass = match (&center_of_mass, &inertia) {
        (None, None) => body::BodyMass::Uniform(mass),
        (Some(c), Some(i)) => body::BodyMass::Given(mass_props(mass, c, i)?),
        _ => {
            return Err(to_py_err(
                py,
                EngineError::InvalidParameter(
                    "give both center_of_mass and inertia, or neither".into(),
                ),
            ))
        }
    };
    let spec = body::BodySpec {
        primitives: prims,
        mass,
    };
    let start = Pose::new(
        mat3("start_rotation", &start_rotation)?,
        vec3_arg("start_position", &start_position)?,
    );
    let object_pose = Pose::new(
        mat3("object_rotation", &object_rotation)?,
        vec3_arg("object_position", &object_position)?,
    );
    let pieces = pieces
        .iter()
        .map(|(v, f)| mesh_data(v, f))
        .collect::<PyResult<Vec<_>>>()?;
    let params = body::BodyDropParams {
        dt,
        substeps,
        duration,
        sample_every,
        friction,
        restitution,
        linear_damping,
        angular_damping,
        contact_distance,
    };
    let out = py
        .detach(|| {
            let object = if pieces.is_empty() {
                None
            } else {
                Some(body::fixed_object_from_pieces(pieces, &object_pose)?)
            };
            body::simulate_body(object.as_ref(), &spec, &start, &params)
        })
        .map_err(|e| to_py_err(py, e))?;

    let d = PyDict::new(py);
    d.set_item("steps", out.steps)?;
    d.set_item("times", out.times.clone().into_pyarray(py))?;
    d.set_item(
        "positions",
        array_of_vec3(
            py,
            &out.poses.iter().map(|p| p.translation).collect::<Vec<_>>(),
        ),
    )?;
    d.set_item(
        "rotations",
        rotations(py, out.poses.iter().map(|p| p.rotation)),
    )?;
    let fp = out.final_pose;
    d.set_item(
        "final_rotation",
        Array2::from_shape_vec((3, 3), mat_to_rows(&fp.rotation).concat())
            .expect("3 x 3")
            .into_pyarray(py),
    )?;
    d.set_item(
        "final_position",
        fp.translation.to_array().to_vec().into_pyarray(py),
    )?;
    d.set_item(
        "linear_velocity",
        out.linear_velocity.to_array().to_vec().into_pyarray(py),
    )?;
    d.set_item(
        "angular_velocity",
        out.angular_velocity.to_array().to_vec().into_pyarray(py),
    )?;
    d.set_item("linear_speed", out.linear_speed())?;
    d.set_item("angular_speed", out.angular_speed())?;
    d.set_item("mass", out.mass.mass)?;
    d.set_item(
        "center_of_mass",
        out.mass.center_of_mass.to_array().to_vec().into_pyarray(py),
    )?;
    d.set_item(
        "inertia",
        Array2::from_shape_vec((3, 3), mat_to_rows(&out.mass.inertia).concat())
            .expect("3 x 3")
            .into_pyarray(py),
    )?;
    d.set_item(
        "object_contacts",
        out.contacts
            .iter()
            .map(|c| c.object.len() as i64)
            .collect::<Vec<_>>()
            .into_pyarray(py),
    )?;
    d.set_item(
        "ground_contacts",
        out.contacts
            .iter()
            .map(|c| c.ground.len() as i64)
            .collect::<Vec<_>>()
            .into_pyarray(py),
    )?;
    // Every contact point, flattened: which primitive, with what (0 object, 1 ground), where.
    let mut prim = Vec::new();
    let mut with = Vec::new();
    let mut pos = Vec::new();
    let mut nrm = Vec::new();
    let mut dist = Vec::new();
    for (i, c) in out.contacts.iter().enumerate() {
        for (k, list) in [(0i64, &c.object), (1i64, &c.ground)] {
            for p in list {
                prim.push(i as i64);
                with.push(k);
                pos.push(p.position);
                nrm.push(p.normal);
                dist.push(p.distance);
            }
        }
    }
    d.set_item("contact_primitive", prim.into_pyarray(py))?;
    d.set_item("contact_with", with.into_pyarray(py))?;
    d.set_item("contact_position", array_of_vec3(py, &pos))?;
    d.set_item("contact_normal", array_of_vec3(py, &nrm))?;
    d.set_item("contact_distance", dist.into_pyarray(py))?;
    Ok(d)
}

/// d_pcp(R1, R2) = arccos(n_zᵀ R2 R1ᵀ n_z), radians.
#[pyfunction]
fn perceptible_difference(
    r1: PyReadonlyArray2<'_, f64>,
    r2: PyReadonlyArray2<'_, f64>,
) -> PyResult<f64> {
    Ok(pose::perceptible_difference(
        &mat3("R1", &r1)?,
        &mat3("R2", &r2)?,
    ))
}

/// ZYX Euler angles (yaw, pitch, roll) of a rotation matrix, radians.
#[pyfunction]
fn zyx_angles(r: PyReadonlyArray2<'_, f64>) -> PyResult<(f64, f64, f64)> {
    Ok(pose::zyx_angles(&mat3("R", &r)?))
}

#[pymodule]
#[pyo3(name = "_engine")]
fn chairprep_engine(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add("__version__", env!("CARGO_PKG_VERSION"))?;
    m.add(
        "build_profile",
        if cfg!(debug_assertions) {
            "debug"
        } else {
            "release"
        },
    )?;
    m.add_function(wrap_pyfunction!(decompose, m)?)?;
    m.add_function(wrap_pyfunction!(imagine_stable_poses, m)?)?;
    m.add_function(wrap_pyfunction!(perceptible_difference, m)?)?;
    m.add_function(wrap_pyfunction!(zyx_angles, m)?)?;
    m.add_function(wrap_pyfunction!(imagine_sitting, m)?)?;
    m.add_function(wrap_pyfunction!(default_sam_thresholds, m)?)?;
    m.add_function(wrap_pyfunction!(simulate_body, m)?)?;
    m.add_class::<SittingRun>()?;
    Ok(())
}
