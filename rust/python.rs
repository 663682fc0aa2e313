//! The Python binding `chairprep._engine`: numpy ↔ plain Rust data and errors → the
//! `chairprep.errors` tree. No physics here.

use numpy::ndarray::Array2;
use numpy::{IntoPyArray, PyArray2, PyArray3, PyReadonlyArray1, PyReadonlyArray2};
use pyo3::exceptions::{PyRuntimeError, PyValueError};
use pyo3::prelude::*;
use pyo3::types::PyDict;

use crate::error::EngineError;
use crate::math::{Mat3, Vec3};
use crate::pose::{self, mat_from_rows, mat_to_rows, Equivalence};
use crate::settle::SettleParams;
use crate::shape::{self, DecompositionParams, MassProps, RigidObject, TriMeshData};
use crate::stable::{self, StablePoseParams};

fn to_py_err(py: Python<'_>, e: EngineError) -> PyErr {
    let class = match e {
        EngineError::InvalidMesh(_) => "MeshError",
        EngineError::InvalidParameter(_) => "InputError",
        EngineError::Simulation(_) => "SimulationError",
    };
    let msg = e.to_string();
    match py.import("chairprep.errors").and_then(|m| m.getattr(class)) {
        Ok(cls) => cls.call1((msg,)).map(PyErr::from_value).unwrap_or_else(|err| err),
        Err(_) => match e {
            EngineError::Simulation(_) => PyRuntimeError::new_err(msg),
            _ => PyValueError::new_err(msg),
        },
    }
}

fn vec3s(name: &str, a: &PyReadonlyArray2<'_, f64>) -> PyResult<Vec<Vec3>> {
    let v = a.as_array();
    if v.ncols() != 3 {
        return Err(PyValueError::new_err(format!("{name} must have shape (n, 3), got {:?}", v.shape())));
    }
    Ok(v.rows().into_iter().map(|r| Vec3::new(r[0], r[1], r[2])).collect())
}

fn faces(name: &str, a: &PyReadonlyArray2<'_, i64>) -> PyResult<Vec<[u32; 3]>> {
    let f = a.as_array();
    if f.ncols() != 3 {
        return Err(PyValueError::new_err(format!("{name} must have shape (m, 3), got {:?}", f.shape())));
    }
    f.rows()
        .into_iter()
        .map(|r| {
            let mut t = [0u32; 3];
            for k in 0..3 {
                t[k] = u32::try_from(r[k])
                    .map_err(|_| PyValueError::new_err(format!("{name} holds an invalid index {}", r[k])))?;
            }
            Ok(t)
        })
        .collect()
}

fn mat3(name: &str, a: &PyReadonlyArray2<'_, f64>) -> PyResult<Mat3> {
    let m = a.as_array();
    if m.shape() != [3, 3] {
        return Err(PyValueError::new_err(format!("{name} must have shape (3, 3), got {:?}", m.shape())));
    }
    let mut rows = [[0.0; 3]; 3];
    for i in 0..3 {
        for j in 0..3 {
            rows[i][j] = m[[i, j]];
        }
    }
    Ok(mat_from_rows(rows))
}

fn mesh_data(vertices: &PyReadonlyArray2<'_, f64>, faces_: &PyReadonlyArray2<'_, i64>) -> PyResult<TriMeshData> {
    Ok(TriMeshData { vertices: vec3s("vertices", vertices)?, faces: faces("faces", faces_)? })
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
    let flat: Vec<f64> = rs.flat_map(|r| mat_to_rows(&r).into_iter().flatten()).collect();
    let n = flat.len() / 9;
    numpy::ndarray::Array3::from_shape_vec((n, 3, 3), flat).expect("9 entries per rotation").into_pyarray(py)
}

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
) -> PyResult<Vec<(Bound<'py, PyArray2<f64>>, Bound<'py, PyArray2<i64>>)>> {
    let mesh = mesh_data(&vertices, &faces)?;
    let params = DecompositionParams { resolution, concavity, max_hulls };
    let pieces = py.detach(|| shape::decompose(&mesh, &params)).map_err(|e| to_py_err(py, e))?;
    Ok(pieces
        .iter()
        .map(|p| {
            let f: Vec<i64> = p.faces.iter().flat_map(|t| t.iter().map(|&i| i as i64)).collect();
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
    max_time = 10.0, max_angle = 0.05, max_height = 0.01, threads = 0))]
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
) -> PyResult<Bound<'py, PyDict>> {
    let pieces = pieces.iter().map(|(v, f)| mesh_data(v, f)).collect::<PyResult<Vec<_>>>()?;
    let c = center_of_mass.as_array();
    if c.len() != 3 {
        return Err(PyValueError::new_err(format!("center_of_mass must have shape (3,), got {:?}", c.shape())));
    }
    let props = MassProps { mass, center_of_mass: Vec3::new(c[0], c[1], c[2]), inertia: mat3("inertia", &inertia)? };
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
        settle: SettleParams { speed: settle_speed, displacement: settle_displacement, window: settle_window, max_time },
        equivalence: Equivalence { max_angle, max_height },
        threads,
    };
    let set = py
        .detach(|| {
            let object = RigidObject::new(pieces, props)?;
            stable::imagine_stable_poses(&object, &params)
        })
        .map_err(|e| to_py_err(py, e))?;

    let d = PyDict::new(py);
    let ps = &set.poses;
    d.set_item("rotation", rotations(py, ps.iter().map(|p| p.pose.rotation)))?;
    d.set_item("translation", array_of_vec3(py, &ps.iter().map(|p| p.pose.translation).collect::<Vec<_>>()))?;
    d.set_item("pitch", ps.iter().map(|p| p.pitch).collect::<Vec<_>>().into_pyarray(py))?;
    d.set_item("roll", ps.iter().map(|p| p.roll).collect::<Vec<_>>().into_pyarray(py))?;
    d.set_item("height", ps.iter().map(|p| p.height).collect::<Vec<_>>().into_pyarray(py))?;
    d.set_item("com_height", ps.iter().map(|p| p.com_height).collect::<Vec<_>>().into_pyarray(py))?;
    d.set_item("count", ps.iter().map(|p| p.count as i64).collect::<Vec<_>>().into_pyarray(py))?;
    d.set_item("probability", ps.iter().map(|p| p.probability).collect::<Vec<_>>().into_pyarray(py))?;
    d.set_item("uniform_probability", ps.iter().map(|p| p.uniform_probability).collect::<Vec<_>>().into_pyarray(py))?;
    let dr = &set.drops;
    d.set_item("drop_pitch", dr.iter().map(|x| x.pitch).collect::<Vec<_>>().into_pyarray(py))?;
    d.set_item("drop_roll", dr.iter().map(|x| x.roll).collect::<Vec<_>>().into_pyarray(py))?;
    d.set_item("drop_rotation", rotations(py, dr.iter().map(|x| x.pose.rotation)))?;
    d.set_item("drop_translation", array_of_vec3(py, &dr.iter().map(|x| x.pose.translation).collect::<Vec<_>>()))?;
    d.set_item("drop_settled", dr.iter().map(|x| x.settled).collect::<Vec<_>>().into_pyarray(py))?;
    d.set_item("drop_failed", dr.iter().map(|x| x.failed).collect::<Vec<_>>().into_pyarray(py))?;
    d.set_item("drop_steps", dr.iter().map(|x| x.steps as i64).collect::<Vec<_>>().into_pyarray(py))?;
    d.set_item("drop_coset", dr.iter().map(|x| x.coset.map_or(-1, |k| k as i64)).collect::<Vec<_>>().into_pyarray(py))?;
    Ok(d)
}

/// d_pcp(R1, R2) = arccos(n_zᵀ R2 R1ᵀ n_z), radians.
#[pyfunction]
fn perceptible_difference(r1: PyReadonlyArray2<'_, f64>, r2: PyReadonlyArray2<'_, f64>) -> PyResult<f64> {
    Ok(pose::perceptible_difference(&mat3("R1", &r1)?, &mat3("R2", &r2)?))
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
    m.add("build_profile", if cfg!(debug_assertions) { "debug" } else { "release" })?;
    m.add_function(wrap_pyfunction!(decompose, m)?)?;
    m.add_function(wrap_pyfunction!(imagine_stable_poses, m)?)?;
    m.add_function(wrap_pyfunction!(perceptible_difference, m)?)?;
    m.add_function(wrap_pyfunction!(zyx_angles, m)?)?;
    Ok(())
}
