//! The whole imagination in Rust: stable poses, then sitting drops in each, then the verdict.
//! Labelled examples: a child-size chair (seat block + back) is a chair whose functional pose is
//! upright; a table-like block and a low flat slab (a bench without a back) are not chairs.

mod common;

use chairprep_engine::classify::{imagine_sitting, SittingImaginationParams};
use chairprep_engine::pose::Pose;
use chairprep_engine::shape::{MassProps, RigidObject, TriMeshData};
use chairprep_engine::sitting::FixedObject;
use chairprep_engine::stable::{imagine_stable_poses, StablePoseParams};
use common::add_box;

fn boxes(parts: &[([f64; 3], [f64; 3])]) -> (TriMeshData, Vec<TriMeshData>) {
    let mut whole = TriMeshData::default();
    let mut pieces = Vec::new();
    for &(lo, hi) in parts {
        add_box(&mut whole, lo, hi);
        let mut p = TriMeshData::default();
        add_box(&mut p, lo, hi);
        pieces.push(p);
    }
    (whole, pieces)
}

/// The object made of touching boxes (its convex pieces) as the agent meets it, and its stable
/// poses, most probable first.
fn stable_poses(whole: &TriMeshData, pieces: Vec<TriMeshData>) -> (FixedObject, Vec<Pose>) {
    let mass = MassProps::from_closed_mesh(whole, 600.0).unwrap();
    let object = RigidObject::new(pieces, mass).unwrap();
    let set = imagine_stable_poses(&object, &StablePoseParams::default()).unwrap();
    (
        FixedObject::from_rigid(&object, &Pose::IDENTITY).unwrap(),
        set.poses.iter().map(|p| p.pose).collect(),
    )
}

#[test]
fn a_chair_is_a_chair_and_sits_upright() {
    // Seat block 0.3 × 0.3 m, top at 0.28 m; back 0.03 m thick, 0.3 m tall, at −x.
    let (whole, pieces) = boxes(&[
        ([-0.15, -0.15, 0.0], [0.15, 0.15, 0.28]),
        ([-0.15, -0.15, 0.28], [-0.12, 0.15, 0.58]),
    ]);
    let (object, poses) = stable_poses(&whole, pieces);
    let t = std::time::Instant::now();
    let r = imagine_sitting(&object, &poses, &SittingImaginationParams::default()).unwrap();
    eprintln!(
        "chair: {} stable poses, {} drops in {:?}",
        poses.len(),
        r.trials.len(),
        t.elapsed()
    );
    for (i, p) in r.poses.iter().enumerate() {
        eprintln!(
            "  pose {i}: up {:.2?} N_s {} N per yaw {:?}",
            poses[i].rotation.row(2),
            p.n_total,
            p.orientations
                .iter()
                .map(|o| o.n_correct)
                .collect::<Vec<_>>()
        );
    }
    assert!(r.is_chair, "a chair was not recognised");
    let f = r.functional.unwrap();

    // Every drop on every pose gives the same verdict, functional pose and counts there; the
    // default run skipped the odd positions exactly on the poses where no even-position drop sat.
    let full = imagine_sitting(
        &object,
        &poses,
        &SittingImaginationParams {
            prune: false,
            ..Default::default()
        },
    )
    .unwrap();
    assert_eq!((full.is_chair, full.functional), (r.is_chair, r.functional));
    assert_eq!(full.poses[f], r.poses[f]);
    assert!(!r.pruned[f] && full.pruned.iter().all(|p| !p));
    assert!(r.pruned.iter().any(|&p| p), "no pose was pruned: {:?}", r.pruned);
    for (s, &pruned) in r.pruned.iter().enumerate() {
        let sat_first = full
            .trials
            .iter()
            .any(|t| t.stable_pose == s && t.position % 2 == 0 && t.sam.correct);
        assert_eq!(pruned, !sat_first, "pose {s}");
        let ran = r.trials.iter().filter(|t| t.stable_pose == s).count();
        assert_eq!(ran, if pruned { 8 * 3 } else { 8 * 6 }, "pose {s}");
    }
    // The drops that ran are the same drops, in the same order.
    let kept: Vec<_> = full
        .trials
        .iter()
        .filter(|t| !r.pruned[t.stable_pose] || t.position % 2 == 0)
        .collect();
    assert_eq!(kept.len(), r.trials.len());
    assert!(kept.iter().zip(&r.trials).all(|(a, b)| *a == b));
    // Upright: the object's own z axis points up in the functional pose.
    assert!(
        poses[f].rotation.row(2).z > 0.99,
        "functional pose is not upright: {:?}",
        poses[f].rotation.row(2)
    );
    // Sitting positions lie over the seat (object frame: |x|, |y| < 0.15, above the seat top).
    for o in r.poses[f].orientations.iter().filter(|o| o.n_correct > 0) {
        let p = o.position.unwrap();
        assert!(p.x.abs() < 0.2 && p.y.abs() < 0.2 && p.z > 0.28, "{p:?}");
    }
}

#[test]
fn a_table_block_and_a_backless_bench_are_not_chairs() {
    for (name, parts) in [
        ("table block", vec![([-0.3, -0.3, 0.0], [0.3, 0.3, 0.45])]),
        ("bench", vec![([-0.4, -0.15, 0.0], [0.4, 0.15, 0.28])]),
    ] {
        let (whole, pieces) = boxes(&parts);
        let (object, poses) = stable_poses(&whole, pieces);
        let r = imagine_sitting(&object, &poses, &SittingImaginationParams::default()).unwrap();
        eprintln!(
            "{name}: N_s per pose {:?}",
            r.poses.iter().map(|p| p.n_total).collect::<Vec<_>>()
        );
        assert!(!r.is_chair, "{name} was taken for a chair");
    }
}

#[test]
fn bad_input_is_an_error() {
    let (whole, _) = boxes(&[([0.0; 3], [0.3, 0.3, 0.3])]);
    let object = FixedObject::new(&whole, &Pose::IDENTITY).unwrap();
    assert!(imagine_sitting(&object, &[], &SittingImaginationParams::default()).is_err());
    let p = SittingImaginationParams {
        n_yaw: 0,
        ..Default::default()
    };
    assert!(imagine_sitting(&object, &[Pose::IDENTITY], &p).is_err());
    let nan = Pose::new(Pose::IDENTITY.rotation, chairprep_engine::math::Vec3::NAN);
    assert!(imagine_sitting(&object, &[nan], &SittingImaginationParams::default()).is_err());
}
