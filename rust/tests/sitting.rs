//! Tests of sitting drops (`chairprep_engine::sitting`) and the sitting affordance model
//! (`chairprep_engine::sam`).

mod common;

use common::add_box;
use std::f64::consts::PI;
use std::time::Instant;

use chairprep_engine::agent::{
    scale_for_object, AgentSpec, Configuration, LinkContact, LinkContacts, LinkName,
    REFERENCE_HEIGHT,
};
use chairprep_engine::math::{Mat3, Vec3};
use chairprep_engine::sam::{
    contact_score, evaluate, heights, joint_score, link_score, symmetry, SamParams, SamResult,
};
use chairprep_engine::sitting::{sitting_drop, FixedObject, SittingDropParams, SittingOutcome};
use chairprep_engine::{EngineError, Pose, TriMeshData};

// ---------------------------------------------------------------- synthetic outcomes

fn contacts(list: &[(LinkName, usize, f64)]) -> LinkContacts {
    let mut c = LinkContacts::default();
    for &(n, count, h) in list {
        c.links[n.index()] = LinkContact {
            count,
            mean_height: h,
        };
    }
    c
}

/// An outcome with joint angles `q`, the pelvis upright at 0.3 m facing +x, and `c` contacts.
fn synthetic(q: Configuration, c: LinkContacts) -> SittingOutcome {
    let spec = AgentSpec::reference().scaled(0.125);
    let pelvis = Pose::new(Mat3::IDENTITY, Vec3::new(0.0, 0.0, 0.3));
    let pl = spec.link(LinkName::Pelvis);
    SittingOutcome {
        settled: true,
        steps: 100,
        joint_angles: q,
        link_poses: spec.forward_kinematics(&pelvis, &q),
        contacts: c,
        pelvis_bottom: pelvis.translation.z + pl.center.z - pl.shape.radius(),
        fell: false,
        failed: false,
    }
}

fn good_contacts() -> LinkContacts {
    contacts(&[
        (LinkName::Chest, 2, 0.45),
        (LinkName::Pelvis, 3, 0.29),
        (LinkName::LeftThigh, 2, 0.30),
        (LinkName::RightThigh, 2, 0.30),
    ])
}

const H_AGENT: f64 = 0.78;

#[test]
fn key_configuration_has_zero_joint_score() {
    let p = SamParams::default();
    assert_eq!(joint_score(&Configuration::key_sitting(), &p), 0.0);
}

#[test]
fn joint_score_is_weighted_l1_with_tripled_weights_outside_bands() {
    let p = SamParams::default();
    let k = Configuration::key_sitting();
    let with = |name: &str, d: f64| {
        let mut q = k;
        q.set(name, k.get(name).unwrap() + d);
        joint_score(&q, &p)
    };
    // chest_rotz: weight 1, band ±π/6 (0.524).
    assert!((with("chest_rotz", 0.2) - 0.2).abs() < 1e-12);
    assert!((with("chest_rotz", 0.7) - 3.0 * 0.7).abs() < 1e-12);
    // knee: weight 0.5, band −π/6…+π/3.
    assert!((with("left_knee", -0.3) - 0.5 * 0.3).abs() < 1e-12);
    assert!((with("left_knee", -0.6) - 3.0 * 0.5 * 0.6).abs() < 1e-12);
    assert!((with("right_knee", 0.9) - 0.5 * 0.9).abs() < 1e-12);
    // hip_rotz: weight 0.8, band −π/4…+π/3.
    assert!((with("right_hip_rotz", -0.9) - 3.0 * 0.8 * 0.9).abs() < 1e-12);
    // Zero-weight joints do not count.
    assert_eq!(with("neck_rotx", 0.5), 0.0);
    assert_eq!(with("left_shoulder_rotz", 1.5), 0.0);
}

#[test]
fn symmetric_legs_give_zero_symmetry() {
    let mut q = Configuration::key_sitting();
    assert_eq!(symmetry(&q), 0.0);
    q.set("left_shoulder_rotz", 0.4);
    q.set("right_shoulder_rotz", 0.4);
    assert_eq!(symmetry(&q), 0.0);
    q.set("left_knee", -1.0);
    q.set("right_knee", -1.5);
    q.set("left_hip_rotz", 1.2);
    assert!((symmetry(&q) - (0.5 + (1.2 - 5.0 * PI / 12.0).abs())).abs() < 1e-12);
}

#[test]
fn contact_arithmetic_follows_the_paper() {
    let o = synthetic(
        Configuration::key_sitting(),
        contacts(&[
            (LinkName::Head, 2, 0.6),
            (LinkName::Chest, 1, 0.5),
            (LinkName::LeftUpperArm, 7, 0.4),
            (LinkName::Pelvis, 3, 0.28),
            (LinkName::LeftThigh, 2, 0.30),
            (LinkName::RightThigh, 1, 0.36),
            (LinkName::LeftShank, 4, 0.1),
        ]),
    );
    let c = contact_score(&o);
    assert_eq!(
        (c.upper, c.pelvis, c.left_thigh, c.right_thigh, c.total),
        (3.0, 3.0, 2.0, 1.0, 9.0)
    );
    let (h_t, h_p) = heights(&o);
    assert!((h_t - (2.0 * 0.30 + 0.36) / 3.0).abs() < 1e-12);
    assert_eq!(h_p, 0.28);
    // A pelvis touching nothing: H_p is its sphere's lowest point, pelvis frame at z = 0.3 plus
    // the sphere's centre offset (0.28 at unit scale) minus its radius (0.36), at s = 1/8.
    let mut no_pelvis = o.clone();
    no_pelvis.contacts.links[LinkName::Pelvis.index()] = LinkContact::default();
    let (_, h_p) = heights(&no_pelvis);
    assert!((h_p - (0.3 + (0.28 - 0.36) / 8.0)).abs() < 1e-12, "{h_p}");
    // No head or chest contact: the mean of the upper arms.
    let o = synthetic(
        Configuration::key_sitting(),
        contacts(&[
            (LinkName::LeftUpperArm, 3, 0.4),
            (LinkName::RightUpperArm, 2, 0.4),
            (LinkName::Pelvis, 1, 0.3),
        ]),
    );
    let c = contact_score(&o);
    assert_eq!((c.upper, c.total), (2.5, 3.5));
    assert_eq!(heights(&o), (0.0, 0.3));
}

#[test]
fn link_score_of_key_configuration_is_the_thigh_terms_only() {
    let p = SamParams::default();
    let o = synthetic(Configuration::key_sitting(), good_contacts());
    // Pelvis upright (0), chest reclined π/6 exactly on target (0), thighs at 75°: 1 − sin 75°.
    let expected = 2.0 * 0.5 * (1.0 - (5.0 * PI / 12.0).sin());
    assert!(
        (link_score(&o.link_poses, &p) - expected).abs() < 1e-9,
        "{}",
        link_score(&o.link_poses, &p)
    );
    // The same agent turned by 1 rad about z scores the same (chest target follows the heading).
    let spec = AgentSpec::reference().scaled(0.125);
    let turned = spec.forward_kinematics(
        &Pose::new(chairprep_engine::pose::rot_z(1.0), Vec3::new(0.2, 0.1, 0.3)),
        &Configuration::key_sitting(),
    );
    assert!((link_score(&turned, &p) - expected).abs() < 1e-9);
    // Pelvis lying on its back (pitched 90°): the pelvis term is 1, past the band: weight × 3.
    let lying = spec.forward_kinematics(
        &Pose::new(
            chairprep_engine::pose::rot_y(-PI / 2.0),
            Vec3::new(0.0, 0.0, 0.3),
        ),
        &Configuration::key_sitting(),
    );
    assert!(link_score(&lying, &p) > 3.0);
    assert_eq!(link_score(&[], &p), f64::INFINITY);
}

#[test]
fn correct_flips_when_one_criterion_is_violated() {
    let p = SamParams::default();
    let base = synthetic(Configuration::key_sitting(), good_contacts());
    let r = evaluate(&base, H_AGENT, &p);
    assert!(r.correct, "{:?}", r.reasons);
    assert!(r.ss > 0.0 && r.reasons.is_empty());

    let check = |o: &SittingOutcome, reason: &str| {
        let r: SamResult = evaluate(o, H_AGENT, &p);
        assert!(!r.correct);
        assert_eq!(r.reasons, vec![reason], "{r:?}");
    };
    // No right-thigh contact (C drops to 7, still enough).
    let mut o = base.clone();
    o.contacts.links[LinkName::RightThigh.index()] = LinkContact::default();
    check(&o, "no right-thigh contact");
    // Joint score: chest_rotz 1.5 rad off, outside its band: J = 3 · 1.5 = 4.5 > J_max 4.
    let mut o = base.clone();
    o.joint_angles.set("chest_rotz", PI / 6.0 + 1.5);
    check(&o, "joint score J too high");
    // Not settled: judged anyway by default (as the authors judged at a fixed step count),
    // rejected when settling is required.
    let mut o = base.clone();
    o.settled = false;
    assert!(evaluate(&o, H_AGENT, &p).correct);
    let strict = SamParams {
        require_settled: true,
        ..p.clone()
    };
    assert_eq!(evaluate(&o, H_AGENT, &strict).reasons, vec!["not settled"]);
    // Fell to the floor.
    let mut o = base.clone();
    o.fell = true;
    check(&o, "fell to the floor");
    // No upper-body contact.
    let mut o = base.clone();
    o.contacts.links[LinkName::Chest.index()] = LinkContact::default();
    check(&o, "no upper-body contact");
    // Pelvis 0.2 m above the thighs (> 0.15 · 0.78).
    let mut o = base.clone();
    o.contacts.links[LinkName::Pelvis.index()].mean_height = 0.5;
    check(&o, "pelvis and thigh heights differ too much");
    // Thighs and pelvis below the band (0.15 · 0.78 = 0.117 m).
    let mut o = base.clone();
    for n in [LinkName::Pelvis, LinkName::LeftThigh, LinkName::RightThigh] {
        o.contacts.links[n.index()].mean_height = 0.1;
    }
    let r = evaluate(&o, H_AGENT, &p);
    assert_eq!(
        r.reasons,
        vec![
            "thigh height H_t out of band",
            "pelvis height H_p out of band"
        ]
    );
    // Contacts: C = 4: the loosened threshold (C > 3) passes while the
    // legs are symmetric, the full one (4) fails once S ≥ s_strict.
    let few = contacts(&[
        (LinkName::Chest, 1, 0.45),
        (LinkName::Pelvis, 1, 0.29),
        (LinkName::LeftThigh, 1, 0.30),
        (LinkName::RightThigh, 1, 0.30),
    ]);
    let o = synthetic(Configuration::key_sitting(), few);
    assert_eq!(contact_score(&o).total, 4.0);
    assert!(
        evaluate(&o, H_AGENT, &p).correct,
        "C = 4 > loosened 3 with S = 0"
    );
    let mut q = Configuration::key_sitting();
    q.set("left_shoulder_rotz", 0.6);
    let o = synthetic(q, few);
    check(&o, "too few contact points C");
    // A failed drop is never correct.
    let mut o = base.clone();
    o.failed = true;
    let r = evaluate(&o, H_AGENT, &p);
    assert!(!r.correct && r.reasons.contains(&"simulation failed"));
}

// ---------------------------------------------------------------- physics

/// A child-size chair: a solid 0.3 × 0.3 m seat block, top at 0.28 m, and a 0.03 m thick back
/// 0.3 m tall at −x. Its open (front) side faces +x.
fn chair() -> TriMeshData {
    let mut m = TriMeshData::default();
    add_box(&mut m, [-0.15, -0.15, 0.0], [0.15, 0.15, 0.28]);
    add_box(&mut m, [-0.15, -0.15, 0.28], [-0.12, 0.15, 0.58]);
    m
}

/// A table-like flat box: 0.6 × 0.6 m, top at 0.45 m.
fn table() -> TriMeshData {
    let mut m = TriMeshData::default();
    add_box(&mut m, [-0.3, -0.3, 0.0], [0.3, 0.3, 0.45]);
    m
}

/// The middle of the sorted bounding-box extents (the object is axis-aligned here).
fn middle_extent(m: &TriMeshData) -> f64 {
    let (lo, hi) = m.bounds();
    let mut e = (hi - lo).to_array();
    e.sort_by(f64::total_cmp);
    e[1]
}

struct Drop {
    outcome: SittingOutcome,
    sam: SamResult,
    seconds: f64,
}

/// Drops the agent scaled for `scale_mesh` onto `mesh` (at `object_pose`), pelvis facing +x at
/// (x, 0, z).
fn drop(
    name: &str,
    mesh: &TriMeshData,
    object_pose: &Pose,
    scale_mesh: &TriMeshData,
    x: f64,
    z: f64,
) -> Drop {
    let s = scale_for_object(middle_extent(scale_mesh));
    let spec = AgentSpec::reference().scaled(s);
    let h_agent = REFERENCE_HEIGHT * s;
    let pelvis = Pose::new(Mat3::IDENTITY, Vec3::new(x, 0.0, z));
    let t0 = Instant::now();
    let outcome = sitting_drop(
        mesh,
        object_pose,
        &spec,
        &pelvis,
        &SittingDropParams::default(),
    )
    .unwrap();
    let seconds = t0.elapsed().as_secs_f64();
    let sam = evaluate(&outcome, h_agent, &SamParams::default());
    eprintln!(
        "{name}: s {s:.3} H_agent {h_agent:.3} m; settled {} in {} steps ({:.1} ms); J {:.3} L {:.3} C {} S {:.3} H_t {:.3} H_p {:.3} SS {:.3} correct {} {:?}",
        outcome.settled,
        outcome.steps,
        seconds * 1e3,
        sam.j,
        sam.l,
        sam.contacts.total,
        sam.s,
        sam.h_t,
        sam.h_p,
        sam.ss,
        sam.correct,
        sam.reasons
    );
    eprintln!(
        "  contacts (count, height) {:?}",
        outcome
            .contacts
            .links
            .map(|l| (l.count, (l.mean_height * 1e3).round() / 1e3))
    );
    eprintln!("  joints {:.2?}", outcome.joint_angles.angles);
    Drop {
        outcome,
        sam,
        seconds,
    }
}

/// Pelvis start height: 0.15 m above the object's top, as the authors dropped.
fn start_height(mesh: &TriMeshData) -> f64 {
    mesh.bounds().1.z + 0.15
}

#[test]
fn chair_drop_sits_and_is_deterministic() {
    let c = chair();
    let z = start_height(&c);
    // Offsets j · 0.1 · (smallest extent, 0.3 m) along +x, as the authors enumerated.
    for j in 0..3 {
        let x = j as f64 * 0.03;
        let a = drop(&format!("chair, x = {x:.2}"), &c, &Pose::IDENTITY, &c, x, z);
        assert!(!a.outcome.failed);
        // With the chest hold, the two drops over the seat's middle end in a correct sitting
        // (measured J 0.58 / 1.14, L 0.05 / 0.15, C 17 / 8; the first settles after 55 steps,
        // the second is still creeping at the 2.5 s cap, judged there); the front-most one slides
        // off the seat edge.
        if j < 2 {
            assert!(
                a.sam.correct,
                "a chair drop at x = {x} is not a correct sitting: {:?}",
                a.sam.reasons
            );
        }
        assert!(
            a.outcome.contacts.get(LinkName::Pelvis).count > 0,
            "no pelvis contact with the chair"
        );
        assert!(
            a.outcome.contacts.get(LinkName::LeftThigh).count
                + a.outcome.contacts.get(LinkName::RightThigh).count
                > 0,
            "no thigh contact with the chair"
        );
        // Everything rests on or above the seat top (0.28 m), within a few mm of solver slop.
        assert!(
            a.sam.h_p > 0.27 && a.sam.h_t > 0.27,
            "{} {}",
            a.sam.h_p,
            a.sam.h_t
        );
        if j == 0 {
            eprintln!("one sitting drop: {:.1} ms", a.seconds * 1e3);
            let b = drop("chair again", &c, &Pose::IDENTITY, &c, x, z);
            assert_eq!(a.outcome, b.outcome, "same drop, different result");
            assert_eq!(a.sam, b.sam);
        }
    }
}

#[test]
fn table_drop_is_not_a_correct_sitting() {
    let t = table();
    let d = drop("table", &t, &Pose::IDENTITY, &t, 0.0, start_height(&t));
    assert!(!d.outcome.failed);
    assert!(
        d.outcome.contacts.get(LinkName::Pelvis).count > 0,
        "the pelvis should land on the table top"
    );
    // A table top has no back: the agent lies on it, which is not sitting.
    assert!(!d.sam.correct);
    assert!(
        d.sam.reasons.contains(&"link score L too high"),
        "{:?}",
        d.sam.reasons
    );
}

#[test]
fn drop_far_from_the_object_has_no_object_contacts() {
    let c = chair();
    // The chair 5 m away; the agent falls onto the bare ground.
    let far = Pose::new(Mat3::IDENTITY, Vec3::new(5.0, 0.0, 0.0));
    let d = drop("ground", &c, &far, &c, 0.0, 0.3);
    assert!(!d.outcome.failed);
    assert_eq!(d.outcome.contacts.total(), 0);
    assert_eq!(contact_score(&d.outcome).upper, 0.0);
    assert!(!d.sam.correct);
    assert!(d.sam.reasons.contains(&"no upper-body contact"));
}

#[test]
fn bad_input_is_an_error() {
    let spec = AgentSpec::reference().scaled(0.125);
    let p = SittingDropParams::default();
    let pelvis = Pose::new(Mat3::IDENTITY, Vec3::new(0.0, 0.0, 1.0));
    let empty = TriMeshData::default();
    assert!(matches!(
        sitting_drop(&empty, &Pose::IDENTITY, &spec, &pelvis, &p),
        Err(EngineError::InvalidMesh(_))
    ));
    let mut bad = chair();
    bad.faces.push([0, 1, 999]);
    assert!(matches!(
        FixedObject::new(&bad, &Pose::IDENTITY),
        Err(EngineError::InvalidMesh(_))
    ));
    let mut nan = chair();
    nan.vertices[0].x = f64::NAN;
    assert!(matches!(
        FixedObject::new(&nan, &Pose::IDENTITY),
        Err(EngineError::InvalidMesh(_))
    ));
    let bad_dt = SittingDropParams { dt: 0.0, ..p };
    assert!(matches!(
        sitting_drop(&chair(), &Pose::IDENTITY, &spec, &pelvis, &bad_dt),
        Err(EngineError::InvalidParameter(_))
    ));
    let bad_pelvis = Pose::new(Mat3::IDENTITY, Vec3::new(f64::NAN, 0.0, 1.0));
    assert!(matches!(
        sitting_drop(&chair(), &Pose::IDENTITY, &spec, &bad_pelvis, &p),
        Err(EngineError::InvalidParameter(_))
    ));
}
