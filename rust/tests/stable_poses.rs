//! Stable-pose imagination against analytic expectations on convex solids.

use chairprep_engine::math::Vec3;
use chairprep_engine::shape::{box_mesh, MassProps, RigidObject, TriMeshData};
use chairprep_engine::stable::{imagine_stable_poses, StablePoseParams};

fn solid(mesh: TriMeshData) -> RigidObject {
    let mass = MassProps::from_closed_mesh(&mesh, 600.0).unwrap();
    RigidObject::new(vec![mesh], mass).unwrap()
}

#[test]
fn cuboid_has_six_cosets_resting_at_its_half_extents() {
    let h = Vec3::new(0.15, 0.10, 0.05);
    let object = solid(box_mesh(h));
    let t = std::time::Instant::now();
    let set = imagine_stable_poses(&object, &StablePoseParams::default()).unwrap();
    eprintln!("{:?}", t.elapsed());
    for p in &set.poses {
        eprintln!("h={:.4} n={} p={:.3}", p.height, p.count, p.probability);
    }
    eprintln!("settled {} / {}", set.n_settled(), set.drops.len());
    let steps: Vec<u32> = set.drops.iter().map(|d| d.steps).collect();
    eprintln!("mean steps {}", steps.iter().sum::<u32>() as f64 / steps.len() as f64);
    assert_eq!(set.poses.len(), 6);
    let mut heights: Vec<f64> = set.poses.iter().map(|p| p.com_height).collect();
    heights.sort_by(f64::total_cmp);
    for (got, want) in heights.iter().zip([0.05, 0.05, 0.10, 0.10, 0.15, 0.15]) {
        assert!((got - want).abs() < 2e-3, "{heights:?}");
    }
}
