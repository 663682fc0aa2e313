//! One dynamic rigid compound body of primitives (balls, capsules, cuboids) released onto a fixed
//! object standing on the ground plane z = 0, simulated for a fixed duration: the physics of
//! putting a teddy bear on a chair's seat and watching whether it stays.
//!
//! The world is configured like the sitting drops of [`crate::sitting`] (z-up gravity, contact
//! clustering off, CCD off), with one world stepped on the calling thread (no rayon, no rapier
//! `parallel` feature), so the same inputs give bit-identical outputs. The ground is the
//! half-space z ≤ 0 rather than the sitting drops' 100 m slab: against a slab's huge face the
//! f32 capsule–cuboid manifold tilts its normal by ~1e-4 rad and a capsule lying on it keeps
//! rolling (measured: 2.5 cm in 2 s, undamped by angular damping); the half-space contact is
//! exact and the capsule stays.
//!
//! The body is one rigid body carrying one collider per primitive (so contacts are reported per
//! primitive; colliders of one body never collide with each other). Its mass properties are set
//! on the body, the colliders have zero density: either given ([`BodyMass::Given`]) or computed
//! from the primitives at a uniform density that gives the requested total mass
//! ([`BodyMass::Uniform`]). Overlapping primitives are summed, so the overlap counts twice
//! (the body is then slightly denser where parts overlap); for a plush toy of overlapping balls
//! and capsules this is within the uncertainty of the stuffing.

use rapier3d::prelude::*;

use crate::error::{invalid_param, EngineError, Result};
use crate::guard::catch_quietly;
use crate::math::{from_sim, pose_from_sim, pose_to_sim, Mat3, Vec3};
use crate::pose::Pose;
use crate::shape::{MassProps, RigidObject, TriMeshData};
use crate::sitting::FixedObject;
use crate::stable::{check_stepping, GRAVITY};

/// Speed of the body's centre of mass above which the state counts as diverged, m/s.
const MAX_SPEED: f64 = 50.0;
/// Tolerance of the orthonormality check of rotation matrices.
const ROTATION_TOL: f64 = 1e-6;

/// The geometry of one primitive, centred at the origin of its local frame.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum PrimitiveShape {
    /// A sphere.
    Ball {
        /// Radius, metres.
        radius: f64,
    },
    /// A capsule along its local z axis: the segment between the cap centres runs from
    /// `(0, 0, -half_length)` to `(0, 0, half_length)`.
    Capsule {
        /// Half the distance between the two cap centres, metres (0 gives a ball).
        half_length: f64,
        /// Radius, metres.
        radius: f64,
    },
    /// A box `[-h, h]` along the local axes.
    Cuboid {
        /// Half extents along local x, y, z, metres.
        half_extents: Vec3,
    },
}

impl PrimitiveShape {
    /// Checks that every dimension is finite and positive (a capsule's half-length may be 0).
    pub fn validate(&self, what: &str) -> Result<()> {
        let pos = |x: f64| x.is_finite() && x > 0.0;
        match *self {
            PrimitiveShape::Ball { radius } => {
                if !pos(radius) {
                    return Err(invalid_param(format!(
                        "{what}: ball radius must be positive and finite, got {radius}"
                    )));
                }
            }
            PrimitiveShape::Capsule {
                half_length,
                radius,
            } => {
                if !pos(radius) {
                    return Err(invalid_param(format!(
                        "{what}: capsule radius must be positive and finite, got {radius}"
                    )));
                }
                if !(half_length.is_finite() && half_length >= 0.0) {
                    return Err(invalid_param(format!(
                        "{what}: capsule half_length must be non-negative and finite, got {half_length}"
                    )));
                }
            }
            PrimitiveShape::Cuboid { half_extents: h } => {
                if !(pos(h.x) && pos(h.y) && pos(h.z)) {
                    return Err(invalid_param(format!(
                        "{what}: cuboid half extents must be positive and finite, got {h:?}"
                    )));
                }
            }
        }
        Ok(())
    }

    /// Volume, m³.
    pub fn volume(&self) -> f64 {
        use std::f64::consts::PI;
        match *self {
            PrimitiveShape::Ball { radius: r } => 4.0 / 3.0 * PI * r.powi(3),
            PrimitiveShape::Capsule {
                half_length: h,
                radius: r,
            } => PI * r * r * 2.0 * h + 4.0 / 3.0 * PI * r.powi(3),
            PrimitiveShape::Cuboid { half_extents: e } => 8.0 * e.x * e.y * e.z,
        }
    }

    /// Principal moments of inertia about the centre, along the local axes, at `density`
    /// (kg/m³), in kg·m².
    pub fn inertia(&self, density: f64) -> Vec3 {
        use std::f64::consts::PI;
        match *self {
            PrimitiveShape::Ball { radius: r } => {
                Vec3::splat(0.4 * density * self.volume() * r * r)
            }
            PrimitiveShape::Capsule {
                half_length: h,
                radius: r,
            } => {
                // Cylinder of height H = 2h plus two hemispheres (each of mass m_h, centre of
                // mass 3r/8 from its flat face): I_x = m_c (H²/12 + r²/4)
                // + 2 m_h (2r²/5 + H²/4 + 3Hr/8), I_z = m_c r²/2 + 2 m_h · 2r²/5.
                let big_h = 2.0 * h;
                let mc = density * PI * r * r * big_h;
                let mh = density * 2.0 / 3.0 * PI * r.powi(3);
                let ix = mc * (big_h * big_h / 12.0 + r * r / 4.0)
                    + 2.0 * mh * (0.4 * r * r + big_h * big_h / 4.0 + 3.0 * big_h * r / 8.0);
                let iz = mc * r * r / 2.0 + 2.0 * mh * 0.4 * r * r;
                Vec3::new(ix, ix, iz)
            }
            PrimitiveShape::Cuboid { half_extents: e } => {
                let m = density * self.volume();
                Vec3::new(
                    m * (e.y * e.y + e.z * e.z) / 3.0,
                    m * (e.x * e.x + e.z * e.z) / 3.0,
                    m * (e.x * e.x + e.y * e.y) / 3.0,
                )
            }
        }
    }

    /// Largest distance of a point of the primitive from its centre, metres.
    pub fn bounding_radius(&self) -> f64 {
        match *self {
            PrimitiveShape::Ball { radius } => radius,
            PrimitiveShape::Capsule {
                half_length,
                radius,
            } => half_length + radius,
            PrimitiveShape::Cuboid { half_extents } => half_extents.length(),
        }
    }

    fn collider(&self) -> ColliderBuilder {
        match *self {
            PrimitiveShape::Ball { radius } => ColliderBuilder::ball(radius as f32),
            PrimitiveShape::Capsule {
                half_length,
                radius,
            } => ColliderBuilder::capsule_z(half_length as f32, radius as f32),
            PrimitiveShape::Cuboid { half_extents: h } => {
                ColliderBuilder::cuboid(h.x as f32, h.y as f32, h.z as f32)
            }
        }
    }
}

/// One primitive of the body: its shape and its pose in the body frame (primitive → body).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Primitive {
    /// Geometry.
    pub shape: PrimitiveShape,
    /// Local pose, primitive frame → body frame.
    pub pose: Pose,
}

/// How the body's mass properties are obtained.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum BodyMass {
    /// This total mass (kg) spread at a uniform density over the primitives (overlaps count
    /// twice); centre of mass and inertia follow.
    Uniform(f64),
    /// Mass, centre of mass (body frame) and inertia about it (body axes), as given.
    Given(MassProps),
}

/// The dynamic body: primitives in the body frame and its mass.
#[derive(Clone, Debug, PartialEq)]
pub struct BodySpec {
    /// Its primitives (at least one).
    pub primitives: Vec<Primitive>,
    /// Its mass properties.
    pub mass: BodyMass,
}

/// Whether `m` is a proper rotation (orthonormal, det +1) within [`ROTATION_TOL`].
fn is_rotation(m: &Mat3) -> bool {
    if !m.is_finite() {
        return false;
    }
    let e = (m.transpose() * *m - Mat3::IDENTITY)
        .abs()
        .to_cols_array()
        .iter()
        .cloned()
        .fold(0.0, f64::max);
    e < ROTATION_TOL && (m.determinant() - 1.0).abs() < ROTATION_TOL
}

/// Checks a pose: finite translation and a proper rotation.
fn validate_pose(p: &Pose, what: &str) -> Result<()> {
    if !p.translation.is_finite() {
        return Err(invalid_param(format!("{what}: translation is not finite")));
    }
    if !is_rotation(&p.rotation) {
        return Err(invalid_param(format!(
            "{what}: rotation is not finite and orthonormal with determinant +1"
        )));
    }
    Ok(())
}

impl BodySpec {
    /// Checks the primitives (positive finite dimensions, proper local poses) and the mass.
    pub fn validate(&self) -> Result<()> {
        if self.primitives.is_empty() {
            return Err(invalid_param("the body needs at least one primitive"));
        }
        for (i, p) in self.primitives.iter().enumerate() {
            let what = format!("primitive {i}");
            p.shape.validate(&what)?;
            validate_pose(&p.pose, &what)?;
        }
        match &self.mass {
            BodyMass::Uniform(m) => {
                if !(m.is_finite() && *m > 0.0) {
                    return Err(invalid_param(format!(
                        "body mass must be positive and finite, got {m}"
                    )));
                }
            }
            BodyMass::Given(props) => props.validate()?,
        }
        Ok(())
    }

    /// The mass properties used in the simulation (body frame), after [`BodySpec::validate`].
    pub fn mass_properties(&self) -> Result<MassProps> {
        self.validate()?;
        let total = match self.mass {
            BodyMass::Given(props) => return Ok(props),
            BodyMass::Uniform(m) => m,
        };
        let volume: f64 = self.primitives.iter().map(|p| p.shape.volume()).sum();
        let density = total / volume;
        let com = self
            .primitives
            .iter()
            .map(|p| p.pose.translation * (density * p.shape.volume()))
            .fold(Vec3::ZERO, |a, b| a + b)
            / total;
        let outer = |u: Vec3, v: Vec3| Mat3::from_cols(u * v.x, u * v.y, u * v.z);
        let mut inertia = Mat3::ZERO;
        for p in &self.primitives {
            let m = density * p.shape.volume();
            let r = p.pose.rotation;
            inertia += r * Mat3::from_diagonal(p.shape.inertia(density)) * r.transpose();
            let d = p.pose.translation - com;
            inertia += (Mat3::from_diagonal(Vec3::splat(d.length_squared())) - outer(d, d)) * m;
        }
        // Exact symmetry for the validation (the products above round differently).
        let inertia = (inertia + inertia.transpose()) * 0.5;
        let props = MassProps {
            mass: total,
            center_of_mass: com,
            inertia,
        };
        props.validate()?;
        Ok(props)
    }
}

/// A fixed object made of convex `pieces` (object frame, metres) at `pose` (object → world),
/// as [`FixedObject::from_rigid`] builds it for sitting imagination. The pieces are re-hulled
/// and checked (each must enclose a volume); the object's mass plays no role for a fixed body.
pub fn fixed_object_from_pieces(pieces: Vec<TriMeshData>, pose: &Pose) -> Result<FixedObject> {
    if !pose.is_finite() {
        return Err(invalid_param("object pose is not finite"));
    }
    validate_pose(pose, "object pose")?;
    // A placeholder for the unused mass of a fixed body: a 1 kg, 0.1 m cube.
    let placeholder = MassProps {
        mass: 1.0,
        center_of_mass: Vec3::ZERO,
        inertia: Mat3::from_diagonal(Vec3::splat(1.0 / 600.0)),
    };
    let object = RigidObject::new(pieces, placeholder)?;
    FixedObject::from_rigid(&object, pose)
}

/// Parameters of one body drop.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct BodyDropParams {
    /// Physics step, seconds.
    pub dt: f64,
    /// Solver iterations per step (rapier's `num_solver_iterations`).
    pub substeps: usize,
    /// Simulated time, seconds: the run lasts `ceil(duration / dt)` steps.
    pub duration: f64,
    /// The body's pose is recorded at release and every `sample_every` steps (and at the end).
    pub sample_every: usize,
    /// Coulomb friction coefficient of the body, the object and the ground (rapier averages
    /// the two colliders' coefficients, so every contact has this one).
    pub friction: f64,
    /// Restitution of the body, the object and the ground, in [0, 1].
    pub restitution: f64,
    /// Linear velocity damping of the body, 1/s.
    pub linear_damping: f64,
    /// Angular velocity damping of the body, 1/s (a plush toy's rolling resistance).
    pub angular_damping: f64,
    /// A contact point counts when its signed distance is at most this, metres, in [0, 0.1];
    /// the world's prediction distance is raised to it if needed.
    pub contact_distance: f64,
}

impl Default for BodyDropParams {
    fn default() -> Self {
        BodyDropParams {
            dt: 1.0 / 60.0,
            substeps: 4,
            duration: 3.0,
            sample_every: 6,
            friction: 0.8,
            restitution: 0.0,
            linear_damping: 0.0,
            angular_damping: 0.0,
            contact_distance: 0.005,
        }
    }
}

impl BodyDropParams {
    /// Checks every range; errors name the parameter.
    pub fn validate(&self) -> Result<()> {
        check_stepping(self.dt, self.substeps)?;
        if !(self.duration > 0.0 && self.duration <= 120.0) {
            return Err(invalid_param(format!(
                "duration must be in (0, 120] s, got {}",
                self.duration
            )));
        }
        if self.sample_every == 0 {
            return Err(invalid_param("sample_every must be at least 1 step"));
        }
        if !(self.friction.is_finite() && (0.0..=10.0).contains(&self.friction)) {
            return Err(invalid_param(format!(
                "friction must be in [0, 10], got {}",
                self.friction
            )));
        }
        if !(0.0..=1.0).contains(&self.restitution) {
            return Err(invalid_param(format!(
                "restitution must be in [0, 1], got {}",
                self.restitution
            )));
        }
        for (name, v) in [
            ("linear_damping", self.linear_damping),
            ("angular_damping", self.angular_damping),
        ] {
            if !(v.is_finite() && (0.0..=100.0).contains(&v)) {
                return Err(invalid_param(format!(
                    "{name} must be in [0, 100] 1/s, got {v}"
                )));
            }
        }
        if !(0.0..=0.1).contains(&self.contact_distance) {
            return Err(invalid_param(format!(
                "contact_distance must be in [0, 0.1] m, got {}",
                self.contact_distance
            )));
        }
        Ok(())
    }

    /// Number of steps simulated.
    pub fn steps(&self) -> u32 {
        ((self.duration / self.dt) - 1e-9).ceil().max(1.0) as u32
    }
}

/// One contact point between a primitive and the object or the ground, at the end of a run.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ContactPoint {
    /// World position: the witness point on the surface of the object (or the ground), metres.
    pub position: Vec3,
    /// Unit world normal pointing out of the other surface (object or ground) into the body:
    /// the direction in which that surface pushes the body.
    pub normal: Vec3,
    /// Signed distance between the surfaces, metres (negative: penetration).
    pub distance: f64,
}

/// The contacts of one primitive at the end of a run.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct PrimitiveContacts {
    /// Contact points with the fixed object.
    pub object: Vec<ContactPoint>,
    /// Contact points with the ground plane.
    pub ground: Vec<ContactPoint>,
}

/// The result of one body drop.
#[derive(Clone, Debug, PartialEq)]
pub struct BodyOutcome {
    /// Physics steps simulated.
    pub steps: u32,
    /// Sample times, seconds: 0 (release), every `sample_every` steps, and the end.
    pub times: Vec<f64>,
    /// The body frame's world pose at each sample time.
    pub poses: Vec<Pose>,
    /// The body frame's world pose at the end.
    pub final_pose: Pose,
    /// Linear velocity of the centre of mass at the end, world, m/s.
    pub linear_velocity: Vec3,
    /// Angular velocity at the end, world, rad/s.
    pub angular_velocity: Vec3,
    /// Mass properties used (body frame).
    pub mass: MassProps,
    /// Contacts per primitive at the end, in the order of [`BodySpec::primitives`].
    pub contacts: Vec<PrimitiveContacts>,
}

impl BodyOutcome {
    /// Speed of the centre of mass at the end, m/s.
    pub fn linear_speed(&self) -> f64 {
        self.linear_velocity.length()
    }

    /// Angular speed at the end, rad/s.
    pub fn angular_speed(&self) -> f64 {
        self.angular_velocity.length()
    }
}

fn new_world(params: &BodyDropParams) -> (PhysicsWorld, ColliderHandle) {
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
    let collider = world.insert_collider(
        ColliderBuilder::new(SharedShape::halfspace(Vector::Z))
            .friction(params.friction as f32)
            .restitution(params.restitution as f32),
        Some(ground),
    );
    (world, collider)
}

/// Releases `body` at rest with its frame at `start` (body → world) above the fixed `object`
/// (or above the bare ground when `None`) and simulates `params.duration` seconds.
///
/// Input errors (bad primitives, mass, poses or parameters) are [`EngineError::InvalidParameter`];
/// a state that diverges (non-finite, or faster than 50 m/s) or a panic inside rapier is
/// [`EngineError::Simulation`]. Deterministic: one world stepped on the calling thread.
pub fn simulate_body(
    object: Option<&FixedObject>,
    body: &BodySpec,
    start: &Pose,
    params: &BodyDropParams,
) -> Result<BodyOutcome> {
    params.validate()?;
    let mass = body.mass_properties()?;
    validate_pose(start, "start pose")?;
    if let Some(o) = object {
        if !o.pose().is_finite() {
            return Err(invalid_param("object pose is not finite"));
        }
    }
    match catch_quietly(|| run(object, body, &mass, start, params)) {
        Some(r) => r,
        None => Err(EngineError::Simulation(
            "the body simulation panicked inside the physics engine".into(),
        )),
    }
}

fn run(
    object: Option<&FixedObject>,
    body: &BodySpec,
    mass: &MassProps,
    start: &Pose,
    params: &BodyDropParams,
) -> Result<BodyOutcome> {
    let (mut world, ground) = new_world(params);
    let object_collider = object.map(|o| {
        let h = o.insert(&mut world);
        let c = &mut world.colliders[h];
        c.set_friction(params.friction as f32);
        c.set_restitution(params.restitution as f32);
        h
    });
    let rb = world.insert_body(
        RigidBodyBuilder::dynamic()
            .pose(pose_to_sim(start))
            .additional_mass_properties(mass.to_sim())
            .linear_damping(params.linear_damping as f32)
            .angular_damping(params.angular_damping as f32)
            .can_sleep(false),
    );
    let colliders: Vec<ColliderHandle> = body
        .primitives
        .iter()
        .map(|p| {
            world.insert_collider(
                p.shape
                    .collider()
                    .position(pose_to_sim(&p.pose))
                    .density(0.0)
                    .friction(params.friction as f32)
                    .restitution(params.restitution as f32),
                Some(rb),
            )
        })
        .collect();

    let n_steps = params.steps();
    let mut times = vec![0.0];
    let mut poses = vec![pose_from_sim(world.bodies[rb].position())];
    for step in 1..=n_steps {
        world.step();
        let b = &world.bodies[rb];
        let pose = pose_from_sim(b.position());
        let v = from_sim(b.linvel());
        let w = from_sim(b.angvel());
        if !(pose.is_finite() && v.is_finite() && w.is_finite()) {
            return Err(EngineError::Simulation(format!(
                "the body's state became non-finite at step {step}"
            )));
        }
        if v.length() >= MAX_SPEED {
            return Err(EngineError::Simulation(format!(
                "the body diverged (speed {:.3e} m/s) at step {step}",
                v.length()
            )));
        }
        if step % params.sample_every as u32 == 0 || step == n_steps {
            times.push(step as f64 * params.dt);
            poses.push(pose);
        }
    }
    let b = &world.bodies[rb];
    let final_pose = pose_from_sim(b.position());
    let linear_velocity = from_sim(b.linvel());
    let angular_velocity = from_sim(b.angvel());
    // Contact recycling (rapier's default, kept for the dynamics as in every drop of the engine)
    // keeps a pair's manifold while it has moved less than 5 cm since its last full update: the
    // solver accounts for the drift, but the points read back are stale (a body released 1 cm
    // above a seat reports the contacts of its release pose). So the contacts are read from one
    // more step with recycling off, whose narrow phase runs on the final pose just recorded (the
    // state that step integrates to is discarded). Recycling off in the run itself is no cure:
    // the f32 capsule–polyhedron manifold then tilts its normal by ~1e-4 rad every step and a lone
    // capsule lying on a box keeps rolling (4 cm in 2 s); and switching it off for the last
    // step of the run kicks a resting body by millimetres as the fresh manifold replaces the
    // frozen one.
    world.integration_parameters.contact_recycling = false;
    world.step();
    let contacts = colliders
        .iter()
        .map(|&c| PrimitiveContacts {
            object: object_collider
                .map(|o| contact_points(&world, c, o, params.contact_distance))
                .unwrap_or_default(),
            ground: contact_points(&world, c, ground, params.contact_distance),
        })
        .collect();
    Ok(BodyOutcome {
        steps: n_steps,
        times,
        poses,
        final_pose,
        linear_velocity,
        angular_velocity,
        mass: *mass,
        contacts,
    })
}

/// Manifold points between the body's collider `mine` and the fixed collider `other` with
/// signed distance at most `max_dist`; positions on `other`'s surface, normals out of it.
fn contact_points(
    world: &PhysicsWorld,
    mine: ColliderHandle,
    other: ColliderHandle,
    max_dist: f64,
) -> Vec<ContactPoint> {
    let mut out = Vec::new();
    let Some(pair) = world.narrow_phase.contact_pair(mine, other) else {
        return out;
    };
    let (Some(c1), Some(c2)) = (
        world.colliders.get(pair.collider1),
        world.colliders.get(pair.collider2),
    ) else {
        return out;
    };
    // Everything is read on the side of `other`, which is fixed: its witness points and normal
    // do not depend on the body's pose after the read-out step.
    let other_is_first = pair.collider1 == other;
    for m in pair.manifolds() {
        let (co, sub, n_local) = if other_is_first {
            (c1, m.subshape_pos1(), m.local_n1)
        } else {
            (c2, m.subshape_pos2(), m.local_n2)
        };
        let pose = sub.map_or(*co.position(), |s| *co.position() * *s);
        // The local normal of a shape points out of it, towards the other shape: here out of
        // the object (or the ground) into the body.
        let n = from_sim(pose.rotation * n_local);
        let normal = if n.length() > 0.0 { n.normalize() } else { n };
        for pt in &m.points {
            if (pt.dist as f64) <= max_dist {
                let local = if other_is_first {
                    pt.local_p1
                } else {
                    pt.local_p2
                };
                out.push(ContactPoint {
                    position: from_sim(pose * local),
                    normal,
                    distance: pt.dist as f64,
                });
            }
        }
    }
    out
}
