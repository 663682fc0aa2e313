//! Sitting drops: the passive agent dropped in its pre-sitting configuration onto a fixed object,
//! simulated until it comes to rest, and read back (joint angles, link poses, per-link contacts
//! with the object) for the sitting affordance model ([`crate::sam`]).
//!
//! One drop is one small [`PhysicsWorld`] configured like the stable-pose drops of
//! [`crate::stable`]: z-up gravity, `dt` 1/60 s, 4 solver iterations, contact clustering off,
//! CCD off, and a 1 m thick ground slab whose top face is the plane z = 0. The object is a fixed
//! triangle-mesh collider ([`FixedObject`]); the caller places it so that it rests on that plane
//! (e.g. in one of its stable poses).

use crate::guard::catch_quietly;

use rapier3d::prelude::*;

use crate::agent::{AgentSpec, Configuration, LinkContacts, LinkName, LinkShape, Ragdoll};
use crate::error::{invalid_mesh, invalid_param, Result};
use crate::math::{from_sim, pose_to_sim, to_sim};
use crate::pose::Pose;
use crate::settle::{SettleMonitor, SettleParams};
use crate::shape::TriMeshData;
use crate::stable::{check_stepping, GRAVITY};

/// Half the side of the square ground slab, metres.
const GROUND_HALF_WIDTH: f32 = 50.0;
/// Half the thickness of the ground slab, metres; its top face is the plane z = 0.
const GROUND_HALF_THICKNESS: f32 = 0.5;
/// Links whose touching the floor ends a drop as a fall.
const TORSO: [LinkName; 3] = [LinkName::Pelvis, LinkName::Chest, LinkName::Head];
/// A sphere whose lowest point is below this height touches the floor, metres.
const FLOOR_TOUCH: f64 = 1e-3;
/// Link speed above which a drop counts as diverged, m/s.
const MAX_LINK_SPEED: f64 = 50.0;
/// Coulomb friction of the object and of the ground (the authors' value).
pub const OBJECT_FRICTION: f64 = 1.0;

/// A fixed (static) rigid object in a world pose: either its convex pieces (the collision model
/// of stable-pose imagination, [`FixedObject::from_rigid`]) or its triangle mesh as a trimesh
/// collider ([`FixedObject::new`]). Friction [`OBJECT_FRICTION`], restitution 0.
#[derive(Clone)]
pub struct FixedObject {
    shape: SharedShape,
    /// Points whose hull bounds the collider, object frame (for placing the object and the
    /// agent).
    points: std::sync::Arc<Vec<crate::math::Vec3>>,
    pose: Pose,
}

impl std::fmt::Debug for FixedObject {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("FixedObject")
            .field("pose", &self.pose)
            .finish_non_exhaustive()
    }
}

impl FixedObject {
    /// The object's convex pieces as one compound collider (shared with `object`, not copied),
    /// at `pose` (body → world).
    ///
    /// The default for sitting imagination: the agent meets the same collision model the
    /// stable poses came from (as the authors' PyBullet agent met the V-HACD pieces), and a
    /// compound of a few dozen convex pieces gives a few contact points per piece where a
    /// trimesh gives one manifold per touched triangle; with the multibody agent every contact
    /// point costs a solve against its mass matrix (measured on chair_0891: most of the time).
    pub fn from_rigid(object: &crate::shape::RigidObject, pose: &Pose) -> Result<FixedObject> {
        FixedObject {
            shape: object.shape().clone(),
            points: std::sync::Arc::new(object.support_points().to_vec()),
            pose: Pose::IDENTITY,
        }
        .placed(pose)
    }

    /// Validates `mesh` (non-empty, finite, indices in range; metres, object frame) and builds
    /// a trimesh collider, to be placed at `pose` (body → world). Built with
    /// `TriMeshFlags::FIX_INTERNAL_EDGES` (which also merges duplicate vertices and computes
    /// pseudo-normals, but does not assume outward orientation), so open and noisy scans are
    /// safe.
    pub fn new(mesh: &TriMeshData, pose: &Pose) -> Result<FixedObject> {
        mesh.validate("object mesh")?;
        if !pose.is_finite() {
            return Err(invalid_param("object pose is not finite"));
        }
        let vertices: Vec<Vector> = mesh.vertices.iter().map(|v| to_sim(*v)).collect();
        let faces = mesh.faces.clone();
        let built = catch_quietly(move || {
            SharedShape::trimesh_with_flags(vertices, faces, TriMeshFlags::FIX_INTERNAL_EDGES)
        });
        let shape = match built {
            Some(Ok(s)) => s,
            Some(Err(e)) => {
                return Err(invalid_mesh(format!(
                    "object mesh cannot be a trimesh collider: {e}"
                )))
            }
            None => {
                return Err(invalid_mesh(
                    "object mesh cannot be a trimesh collider (the builder panicked)",
                ))
            }
        };
        Ok(FixedObject {
            shape,
            points: std::sync::Arc::new(mesh.vertices.clone()),
            pose: *pose,
        })
    }

    /// The same collider shape (shared, not rebuilt) at another world pose.
    pub fn placed(&self, pose: &Pose) -> Result<FixedObject> {
        if !pose.is_finite() {
            return Err(invalid_param("object pose is not finite"));
        }
        Ok(FixedObject {
            shape: self.shape.clone(),
            points: self.points.clone(),
            pose: *pose,
        })
    }

    /// Points whose convex hull contains the collider, object frame, metres.
    pub fn points(&self) -> &[crate::math::Vec3] {
        &self.points
    }

    /// The object's world pose.
    pub fn pose(&self) -> &Pose {
        &self.pose
    }

    /// Inserts the object into `world` as a fixed body; returns its collider.
    pub fn insert(&self, world: &mut PhysicsWorld) -> ColliderHandle {
        let body = world.insert_body(RigidBodyBuilder::fixed().pose(pose_to_sim(&self.pose)));
        world.insert_collider(
            ColliderBuilder::new(self.shape.clone())
                .friction(OBJECT_FRICTION as f32)
                .restitution(0.0),
            Some(body),
        )
    }
}

/// Parameters of one sitting drop.
///
/// Settle criterion of the agent: every link is watched by its own [`SettleMonitor`] (centre:
/// the link's centre of mass; radius: the link's bounding radius, sphere radius or capsule
/// half-length + radius), and the agent is settled at the first step where all nine links are
/// settled at once (each below `settle.speed` for `settle.window` s and moved less than
/// `settle.displacement` over that window). A drop not settled after `settle.max_time` s stops
/// there and is reported unsettled.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SittingDropParams {
    /// Physics step, seconds.
    pub dt: f64,
    /// Solver iterations per step (rapier's `num_solver_iterations`).
    pub substeps: usize,
    /// Settle criterion per link and the simulated-time cap (`settle.max_time`, seconds).
    pub settle: SettleParams,
    /// A contact point between a link and the object counts when its signed distance is at
    /// most this, metres. PyBullet's `getContactPoints`, which the authors' thresholds were
    /// tuned on, reports every manifold point closer than Bullet's contact breaking threshold,
    /// 0.02 m; the default mirrors it. (With exact contacts the agent's pelvis sphere never
    /// touches a flat seat while it sits on its thighs: at hip flexion ≥ 60° the thigh capsules
    /// reach 0.22·s below the hip axis and the pelvis sphere only 0.08·s. Counting only touching
    /// points, as [`Ragdoll::contact_counts`] does, gives P_pelvis = 0 on every seat.) Must be
    /// in [0, 0.1]; the world's prediction distance is raised to it if needed.
    pub contact_distance: f64,
}

impl Default for SittingDropParams {
    fn default() -> Self {
        // The authors judged every drop after 500 steps at 240 Hz (2.1 s). A sitting agent keeps
        // creeping (arms swinging, the pelvis sliding millimetres on a slanted seat) long after
        // it has found its pose: measured on the calibration chairs, most correct-looking
        // sittings were still "unsettled" at 4 s, so the drop is judged at 2.5 s whether it
        // settled or not, and the settle rule only ends a drop early. Four solver substeps: with
        // two (half the cost) the calibration still classified every object, but only with
        // N_min = 0 and a reference chair left with a single correct sitting in two orientations.
        SittingDropParams {
            dt: 1.0 / 60.0,
            substeps: 4,
            settle: SettleParams {
                speed: 0.05,
                displacement: 0.003,
                window: 0.25,
                max_time: 2.5,
            },
            contact_distance: 0.02,
        }
    }
}

impl SittingDropParams {
    /// Checks every range; errors name the parameter.
    pub fn validate(&self) -> Result<()> {
        check_stepping(self.dt, self.substeps)?;
        if !(0.0..=0.1).contains(&self.contact_distance) {
            return Err(invalid_param(format!(
                "contact_distance must be in [0, 0.1] m, got {}",
                self.contact_distance
            )));
        }
        self.settle.validate()
    }
}

/// The result of one sitting drop.
#[derive(Clone, Debug, PartialEq)]
pub struct SittingOutcome {
    /// Whether the agent came to rest before the cap.
    pub settled: bool,
    /// Physics steps simulated.
    pub steps: u32,
    /// Final joint angles (C_res); [`Configuration::ZERO`] for a failed drop.
    pub joint_angles: Configuration,
    /// Final world pose of every link frame, [`LinkName::ALL`] order; empty for a failed drop.
    pub link_poses: Vec<(LinkName, Pose)>,
    /// Final contacts of each link with the object only (not the ground): manifold points with
    /// signed distance at most [`SittingDropParams::contact_distance`].
    pub contacts: LinkContacts,
    /// World height of the lowest point of the pelvis sphere at the end, metres (0 for a
    /// failed drop).
    pub pelvis_bottom: f64,
    /// The drop stopped because the pelvis, chest or head touched the floor (z = 0).
    pub fell: bool,
    /// The simulation panicked or produced a non-finite state.
    pub failed: bool,
}

impl SittingOutcome {
    fn failed(steps: u32) -> SittingOutcome {
        SittingOutcome {
            settled: false,
            steps,
            joint_angles: Configuration::ZERO,
            link_poses: Vec::new(),
            contacts: LinkContacts::default(),
            pelvis_bottom: 0.0,
            fell: false,
            failed: true,
        }
    }

    /// The final pose of one link, if the drop did not fail.
    pub fn link_pose(&self, name: LinkName) -> Option<Pose> {
        self.link_poses
            .iter()
            .find(|(n, _)| *n == name)
            .map(|(_, p)| *p)
    }
}

/// A world configured like the stable-pose drops, with z-up gravity and the ground slab.
fn new_world(params: &SittingDropParams) -> PhysicsWorld {
    let mut world = PhysicsWorld::new();
    world.gravity = Vector::new(0.0, 0.0, -GRAVITY as f32);
    world.integration_parameters.dt = params.dt as f32;
    world.integration_parameters.num_solver_iterations = params.substeps;
    world.integration_parameters.contact_clustering = false;
    world.integration_parameters.max_ccd_substeps = 0;
    let prediction = world.integration_parameters.prediction_distance();
    if (params.contact_distance as f32) > prediction {
        world.integration_parameters.normalized_prediction_distance =
            params.contact_distance as f32 / world.integration_parameters.length_unit;
    }
    let ground = world.insert_body(RigidBodyBuilder::fixed());
    world.insert_collider(
        ColliderBuilder::cuboid(GROUND_HALF_WIDTH, GROUND_HALF_WIDTH, GROUND_HALF_THICKNESS)
            .translation(Vector::new(0.0, 0.0, -GROUND_HALF_THICKNESS))
            .friction(OBJECT_FRICTION as f32)
            .restitution(0.0),
        Some(ground),
    );
    world
}

/// Drops the agent `spec` in the pre-sitting configuration C_pre, its pelvis frame at
/// `pelvis_start`, onto the fixed `object` (mesh in its own frame, placed at `object_pose`),
/// and simulates until the agent settles or `params.settle.max_time` is reached.
///
/// Input errors (bad mesh, bad parameters, non-finite poses) are returned as errors; a panic
/// inside the simulation or a non-finite state becomes an outcome with `failed = true`.
pub fn sitting_drop(
    object: &TriMeshData,
    object_pose: &Pose,
    spec: &AgentSpec,
    pelvis_start: &Pose,
    params: &SittingDropParams,
) -> Result<SittingOutcome> {
    drop_onto(
        &FixedObject::new(object, object_pose)?,
        spec,
        pelvis_start,
        params,
    )
}

/// [`sitting_drop`] onto an already built [`FixedObject`], so that many drops share one
/// collider (building a trimesh's BVH costs more than a short drop on a small mesh).
pub fn drop_onto(
    object: &FixedObject,
    spec: &AgentSpec,
    pelvis_start: &Pose,
    params: &SittingDropParams,
) -> Result<SittingOutcome> {
    params.validate()?;
    if !pelvis_start.is_finite() {
        return Err(invalid_param("pelvis start pose is not finite"));
    }
    if !(spec.scale.is_finite() && spec.scale > 0.0) {
        return Err(invalid_param(format!(
            "agent scale must be positive, got {}",
            spec.scale
        )));
    }
    let mut steps_done = 0u32;
    let run = catch_quietly(|| simulate(object, spec, pelvis_start, params, &mut steps_done));
    Ok(match run {
        Some(Some(outcome)) => outcome,
        Some(None) | None => SittingOutcome::failed(steps_done),
    })
}

fn bounding_radius(shape: &LinkShape) -> f64 {
    match *shape {
        LinkShape::Ball { radius } => radius,
        LinkShape::Capsule {
            half_length,
            radius,
        } => half_length + radius,
    }
}

/// The drop itself; `None` on a non-finite state.
fn simulate(
    object: &FixedObject,
    spec: &AgentSpec,
    pelvis_start: &Pose,
    params: &SittingDropParams,
    steps_done: &mut u32,
) -> Option<SittingOutcome> {
    let mut world = new_world(params);
    let collider = object.insert(&mut world);
    let rag = Ragdoll::build(
        &mut world,
        spec,
        pelvis_start,
        &Configuration::pre_sitting(),
    );
    let mut monitors: Vec<SettleMonitor> = spec
        .links
        .iter()
        .map(|l| {
            SettleMonitor::new(
                &params.settle,
                l.center,
                bounding_radius(&l.shape),
                params.dt,
            )
        })
        .collect();
    let max_steps = (params.settle.max_time / params.dt).ceil() as u32;
    let mut settled = false;
    let mut fell = false;
    while *steps_done < max_steps {
        world.step();
        *steps_done += 1;
        let poses = rag.link_poses(&world);
        let mut all_quiet = true;
        for ((name, pose), monitor) in poses.iter().zip(monitors.iter_mut()) {
            if !pose.is_finite() {
                return None;
            }
            let rb = &world.bodies[rag.body(*name)];
            let v = from_sim(rb.linvel());
            // Nothing in a drop of a few metres moves this fast: the state is blowing up, and
            // rapier's solver panics on the NaNs a few steps later (a NaN speed stops it too).
            #[allow(clippy::neg_cmp_op_on_partial_ord)]
            if !(v.length() < MAX_LINK_SPEED) {
                return None;
            }
            let quiet = monitor.update(pose, v, from_sim(rb.angvel()));
            all_quiet &= quiet;
        }
        if all_quiet {
            settled = true;
            break;
        }
        // A torso lying on the floor cannot end up sitting on the object: stop early (most
        // failing drops end this way, and they would otherwise run to the time cap).
        fell = TORSO
            .iter()
            .any(|&n| rag.link_center(&world, n).z - spec.link(n).shape.radius() < FLOOR_TOUCH);
        if fell {
            break;
        }
    }
    let joint_angles = rag.joint_angles(&world);
    if joint_angles.angles.iter().any(|a| !a.is_finite()) {
        return None;
    }
    let pelvis = spec.link(LinkName::Pelvis);
    let pelvis_bottom = rag.link_center(&world, LinkName::Pelvis).z - pelvis.shape.radius();
    Some(SittingOutcome {
        fell,
        pelvis_bottom,
        settled,
        steps: *steps_done,
        joint_angles,
        link_poses: rag.link_poses(&world),
        contacts: rag.contacts_within(&world, collider, params.contact_distance),
        failed: false,
    })
}
