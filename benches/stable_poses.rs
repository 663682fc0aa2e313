//! Criterion benchmarks of stable-pose imagination: one drop, and the full 15 × 15 grid, on a
//! cuboid (baseline in the same run) and on a reference chair of `../shared/data` when present.
//!
//! The chair is decomposed once, outside the timed loop (the Python package caches it the same
//! way). Its mass properties here are those of the union of pieces: the timing does not depend
//! on them, and the pure-Rust bench has no voxel filler.

use std::path::PathBuf;

use chairprep_engine::math::Vec3;
use chairprep_engine::shape::{
    box_mesh, decompose, DecompositionParams, MassProps, RigidObject, TriMeshData,
};
use chairprep_engine::stable::{drop_once, imagine_stable_poses, StablePoseParams};
use criterion::{criterion_group, criterion_main, Criterion};

fn chair_path() -> Option<PathBuf> {
    let p = PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("../shared/data/calibration/chair_0890/chair_0890.obj");
    p.exists().then_some(p)
}

fn load_obj(path: &PathBuf) -> TriMeshData {
    let (models, _) = tobj::load_obj(
        path,
        &tobj::LoadOptions {
            triangulate: true,
            single_index: true,
            ..Default::default()
        },
    )
    .expect("readable OBJ");
    let mut mesh = TriMeshData::default();
    for m in models {
        let base = mesh.vertices.len() as u32;
        let p = &m.mesh.positions;
        mesh.vertices.extend(
            (0..p.len() / 3)
                .map(|i| Vec3::new(p[3 * i] as f64, p[3 * i + 1] as f64, p[3 * i + 2] as f64)),
        );
        mesh.faces.extend(
            m.mesh
                .indices
                .chunks(3)
                .map(|t| [base + t[0], base + t[1], base + t[2]]),
        );
    }
    mesh
}

fn chair_object() -> Option<RigidObject> {
    let mesh = load_obj(&chair_path()?);
    let pieces = decompose(&mesh, &DecompositionParams::default()).expect("decomposition");
    // Mass of the union of pieces, each an exact closed hull (the timing does not depend on it).
    let mass = pieces
        .iter()
        .map(|p| MassProps::from_closed_mesh(p, 600.0).expect("closed hull"))
        .reduce(|a, b| {
            let m = a.mass + b.mass;
            let c = (a.center_of_mass * a.mass + b.center_of_mass * b.mass) / m;
            let shift = |p: &MassProps| {
                let d = p.center_of_mass - c;
                chairprep_engine::math::Mat3::from_diagonal(chairprep_engine::math::Vec3::splat(
                    d.length_squared(),
                )) * p.mass
                    - chairprep_engine::math::Mat3::from_cols(d * d.x, d * d.y, d * d.z) * p.mass
            };
            MassProps {
                mass: m,
                center_of_mass: c,
                inertia: a.inertia + shift(&a) + b.inertia + shift(&b),
            }
        })
        .expect("at least one piece");
    Some(RigidObject::new(pieces, mass).expect("object"))
}

fn bench(c: &mut Criterion) {
    let cuboid_mesh = box_mesh(Vec3::new(0.15, 0.10, 0.05));
    let cuboid = RigidObject::new(
        vec![cuboid_mesh.clone()],
        MassProps::from_closed_mesh(&cuboid_mesh, 600.0).unwrap(),
    )
    .unwrap();
    let params = StablePoseParams::default();
    let tilted = chairprep_engine::pose::rzyx(0.0, 0.7, 0.4);

    let mut g = c.benchmark_group("stable_poses");
    g.sample_size(10);
    g.bench_function("cuboid/one_drop", |b| {
        b.iter(|| drop_once(&cuboid, tilted, &params, 3))
    });
    g.bench_function("cuboid/225_drops", |b| {
        b.iter(|| imagine_stable_poses(&cuboid, &params).unwrap())
    });
    match chair_object() {
        Some(chair) => {
            eprintln!("chair_0890: {} convex pieces", chair.pieces().len());
            g.bench_function("chair_0890/one_drop", |b| {
                b.iter(|| drop_once(&chair, tilted, &params, 3))
            });
            g.bench_function("chair_0890/225_drops", |b| {
                b.iter(|| imagine_stable_poses(&chair, &params).unwrap())
            });
        }
        None => eprintln!("../shared/data absent: chair benchmarks skipped"),
    }
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
