//! Stable-pose imagination against analytic expectations on convex solids.

use chairprep_engine::math::Vec3;
use chairprep_engine::pose::perceptible_difference;
use chairprep_engine::shape::{box_mesh, MassProps, RigidObject, TriMeshData};
use chairprep_engine::stable::{imagine_stable_poses, StablePoseParams};
use chairprep_engine::EngineError;

fn solid(mesh: TriMeshData) -> RigidObject {
    let mass = MassProps::from_closed_mesh(&mesh, 600.0).unwrap();
    RigidObject::new(vec![mesh], mass).unwrap()
}

/// A closed, outward-oriented convex mesh from points (fan triangulation of known faces).
fn tetrahedron(edge: f64) -> TriMeshData {
    let s = edge / (2.0 * 2f64.sqrt());
    let vertices = vec![
        Vec3::new(s, s, s),
        Vec3::new(s, -s, -s),
        Vec3::new(-s, s, -s),
        Vec3::new(-s, -s, s),
    ];
    let mut faces = vec![[0, 1, 2], [0, 3, 1], [0, 2, 3], [1, 3, 2]];
    orient_outward(&vertices, &mut faces);
    TriMeshData { vertices, faces }
}

/// Prism over a regular `n`-gon of circumradius `r`, along x with `length`; closed and outward.
fn ngon_prism(n: usize, r: f64, length: f64) -> TriMeshData {
    let mut vertices = Vec::new();
    for x in [-length / 2.0, length / 2.0] {
        for k in 0..n {
            let a = std::f64::consts::TAU * k as f64 / n as f64;
            vertices.push(Vec3::new(x, r * a.cos(), r * a.sin()));
        }
    }
    let n32 = n as u32;
    let mut faces = Vec::new();
    for k in 1..n32 - 1 {
        faces.push([0, k, k + 1]);
        faces.push([n32, n32 + k, n32 + k + 1]);
    }
    for k in 0..n32 {
        let j = (k + 1) % n32;
        faces.push([k, j, n32 + j]);
        faces.push([k, n32 + j, n32 + k]);
    }
    orient_outward(&vertices, &mut faces);
    TriMeshData { vertices, faces }
}

fn orient_outward(v: &[Vec3], faces: &mut [[u32; 3]]) {
    let c = v.iter().copied().sum::<Vec3>() / v.len() as f64;
    for f in faces {
        let (a, b, d) = (v[f[0] as usize], v[f[1] as usize], v[f[2] as usize]);
        if (b - a).cross(d - a).dot(a - c) < 0.0 {
            f.swap(1, 2);
        }
    }
}

fn sorted(mut v: Vec<f64>) -> Vec<f64> {
    v.sort_by(f64::total_cmp);
    v
}

#[test]
fn cuboid_has_six_cosets_resting_at_its_half_extents() {
    let object = solid(box_mesh(Vec3::new(0.15, 0.10, 0.05)));
    let set = imagine_stable_poses(&object, &StablePoseParams::default()).unwrap();
    assert_eq!(set.n_settled(), 225);
    assert_eq!(set.poses.len(), 6);
    let heights = sorted(set.poses.iter().map(|p| p.com_height).collect());
    for (got, want) in heights.iter().zip([0.05, 0.05, 0.10, 0.10, 0.15, 0.15]) {
        assert!((got - want).abs() < 2e-3, "{heights:?}");
    }
    // Opposite faces give the same height but are π apart in perceptible difference.
    let low: Vec<_> = set
        .poses
        .iter()
        .filter(|p| (p.com_height - 0.05).abs() < 2e-3)
        .collect();
    assert!(
        (perceptible_difference(&low[0].pose.rotation, &low[1].pose.rotation)
            - std::f64::consts::PI)
            .abs()
            < 0.05
    );
    let total: f64 = set.poses.iter().map(|p| p.probability).sum();
    assert!((total - 1.0).abs() < 1e-12);
}

#[test]
fn regular_tetrahedron_has_four_cosets_at_its_inradius() {
    let edge = 0.2;
    let object = solid(tetrahedron(edge));
    let set = imagine_stable_poses(&object, &StablePoseParams::default()).unwrap();
    assert_eq!(
        set.poses.len(),
        4,
        "{:?}",
        set.poses.iter().map(|p| p.com_height).collect::<Vec<_>>()
    );
    let inradius = edge / 24f64.sqrt();
    for p in &set.poses {
        assert!(
            (p.com_height - inradius).abs() < 2e-3,
            "{} vs {inradius}",
            p.com_height
        );
    }
}

#[test]
fn triangular_prism_has_five_cosets() {
    let (a, length) = (0.2, 0.35);
    let object = solid(ngon_prism(3, a / 3f64.sqrt(), length));
    let set = imagine_stable_poses(&object, &StablePoseParams::default()).unwrap();
    let heights = sorted(set.poses.iter().map(|p| p.com_height).collect());
    assert_eq!(set.poses.len(), 5, "{heights:?}");
    // Three rectangular sides at the triangle's inradius, two triangular ends at half the length.
    let r = a / (2.0 * 3f64.sqrt());
    for (got, want) in heights.iter().zip([r, r, r, length / 2.0, length / 2.0]) {
        assert!((got - want).abs() < 2e-3, "{heights:?}");
    }
}

#[test]
fn hexagonal_prism_stands_on_its_ends_too() {
    // Eight cosets: six sides at the apothem, two ends at half the length. A half-space ground
    // loses the two ends (its contact keeps a single support feature).
    let (r, length) = (0.1, 0.3);
    let object = solid(ngon_prism(6, r, length));
    let set = imagine_stable_poses(&object, &StablePoseParams::default()).unwrap();
    let heights = sorted(set.poses.iter().map(|p| p.com_height).collect());
    assert_eq!(set.poses.len(), 8, "{heights:?}");
    let apothem = r * (std::f64::consts::PI / 6.0).cos();
    for (got, want) in heights
        .iter()
        .zip([apothem; 6].iter().chain(&[length / 2.0; 2]))
    {
        assert!((got - want).abs() < 2e-3, "{heights:?}");
    }
}

#[test]
fn same_seed_gives_the_same_result_on_any_thread_count() {
    let object = solid(box_mesh(Vec3::new(0.12, 0.09, 0.04)));
    let params = StablePoseParams {
        n_pitch: 8,
        n_roll: 8,
        seed: 7,
        ..Default::default()
    };
    let a = imagine_stable_poses(
        &object,
        &StablePoseParams {
            threads: 1,
            ..params
        },
    )
    .unwrap();
    let b = imagine_stable_poses(
        &object,
        &StablePoseParams {
            threads: 2,
            ..params
        },
    )
    .unwrap();
    let c = imagine_stable_poses(&object, &params).unwrap();
    assert_eq!(a, b);
    assert_eq!(a, c);
}

#[test]
fn invalid_parameters_are_errors_not_panics() {
    let object = solid(box_mesh(Vec3::splat(0.1)));
    for params in [
        StablePoseParams {
            n_pitch: 0,
            ..Default::default()
        },
        StablePoseParams {
            dt: f64::NAN,
            ..Default::default()
        },
        StablePoseParams {
            friction: -1.0,
            ..Default::default()
        },
        StablePoseParams {
            perturbation: 2.0,
            ..Default::default()
        },
    ] {
        assert!(matches!(
            imagine_stable_poses(&object, &params),
            Err(EngineError::InvalidParameter(_))
        ));
    }
}

#[test]
fn drops_from_given_rotations_rest_on_the_face_released_down() {
    use chairprep_engine::pose::rzyx;
    use chairprep_engine::stable::stable_poses_from;
    use std::f64::consts::FRAC_PI_2;
    // Released flat on a face, a box stays on it: its centre rests half that extent high.
    let object = solid(box_mesh(Vec3::new(0.15, 0.1, 0.05)));
    let rotations = [
        rzyx(0.0, 0.0, 0.0),
        rzyx(0.0, 0.0, FRAC_PI_2),
        rzyx(0.4, FRAC_PI_2, 0.0),
    ];
    let set = stable_poses_from(&object, &rotations, &StablePoseParams::default()).unwrap();
    assert_eq!(set.drops.len(), 3);
    for (d, (r, h)) in set.drops.iter().zip(rotations.iter().zip([0.05, 0.1, 0.15])) {
        let pose = &set.poses[d.coset.expect("settled")];
        assert!((pose.height - h).abs() < 2e-3, "height {} vs {h}", pose.height);
        assert!(perceptible_difference(&pose.pose.rotation, r) < 0.02);
    }
    let bad = [rzyx(0.0, 0.0, 0.0) * 2.0];
    assert!(matches!(
        stable_poses_from(&object, &bad, &StablePoseParams::default()),
        Err(EngineError::InvalidParameter(_))
    ));
    assert!(stable_poses_from(&object, &[], &StablePoseParams::default()).is_err());
}
