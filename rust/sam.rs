//! The sitting affordance model (SAM): scores of one settled sitting drop
//! ([`crate::sitting::SittingOutcome`]) and the correct-sitting rule.
//!
//! Five criteria (the paper's definitions):
//! 1. joint score J ([`joint_score`]): weighted L1 distance of the final joint angles to the key
//!    sitting configuration C_key, a joint's weight multiplied by
//!    [`SamParams::band_penalty`] when it is outside its band around C_key;
//! 2. link score L ([`link_score`]): weighted `|a·b − 1|` between link axes and their targets;
//! 3. contact score C ([`contact_score`]): contact points of the upper body, pelvis and thighs;
//! 4. symmetry S ([`symmetry`]): left/right differences of shoulder, hip and knee angles;
//! 5. sitting heights H_t, H_p ([`heights`]): mean world height of the thigh and pelvis contacts.
//!
//! and the sitting score SS = H_t / (J·L·H_agent) ([`sitting_score`]).
//!
//! Every threshold is a field of [`SamParams`]. The weights, bands and key configuration are the
//! authors' (`shared/data/README.md`, section `agent/`); the thresholds J_max, L_max and S_max
//! are calibrated for this engine by `benches/calibrate_sitting.py` (the paper's values, tuned
//! on PyBullet, are in each field's documentation).

use std::f64::consts::PI;

use crate::agent::{AgentSpec, Configuration, LinkName, N_JOINTS};
use crate::math::Vec3;
use crate::pose::Pose;
use crate::sitting::SittingOutcome;

/// Thresholds, weights and bands of the SAM. `Default`: the authors' weights and bands, the
/// thresholds calibrated for this engine (`benches/calibrate_sitting.py`).
#[derive(Clone, Debug, PartialEq)]
pub struct SamParams {
    /// The key sitting configuration C_key the joint score measures against.
    pub key: Configuration,
    /// Weight of each joint in J, [`crate::agent::JOINT_NAMES`] order. Authors: chest_rotx 0.5,
    /// chest_roty 0.5, chest_rotz 1.0, hip_rotx 0.5, hip_rotz 0.8, knee 0.5, all others 0.
    pub joint_weights: [f64; N_JOINTS],
    /// Band `(lo, hi)` of each joint's deviation `q − q_key`, radians; outside it the weight is
    /// multiplied by `band_penalty`. Authors: chest_rotz ±π/6, chest_rotx ±π/4, hip_rotx ±π/6,
    /// hip_rotz −π/4…+π/3, knee −π/6…+π/3. Joints without a band (chest_roty and the zero-weight
    /// joints) have (−∞, +∞).
    pub joint_bands: [(f64, f64); N_JOINTS],
    /// Factor on a joint's (or link term's) weight outside its band (authors: 3).
    pub band_penalty: f64,
    /// Weights of the link terms (pelvis, chest, left thigh, right thigh); authors (1, 1, .5, .5).
    pub link_weights: [f64; 4],
    /// A link term `|a·b − 1|` above this has its weight multiplied by `band_penalty`
    /// (authors: 1 − cos(π/4)).
    pub link_band: f64,
    /// Recline of the chest target from vertical, radians, towards the agent's back (authors: the
    /// chest axis against (−0.5, 0, 0.866), i.e. π/6).
    pub chest_recline: f64,
    /// J must be below this (paper: 2.0; calibrated: 4.0. The same rolled-back pelvis bends the
    /// chest forward against its C_key recline and the hips less than C_key's 75°).
    pub j_max: f64,
    /// L must be below this (paper: 0.5; calibrated: 1.6. The agent here often sits with its
    /// pelvis rolled back and its chest bent forward over it, an upright sitting whose pelvis
    /// term alone passes 0.5).
    pub l_max: f64,
    /// C must be above this (paper: 4).
    pub c_min: f64,
    /// When S is below `s_strict`, C need only be above this loosened threshold (the paper's
    /// loosening; its value is not given: placeholder 3, to be calibrated).
    pub c_min_loose: f64,
    /// The stricter symmetry threshold that loosens the contact threshold, radians (not given by
    /// the paper: placeholder 0.5, to be calibrated).
    pub s_strict: f64,
    /// S must be below this, radians (paper and calibrated: 2.0).
    pub s_max: f64,
    /// SS must be above this (not given by the paper; 0 disables it until calibrated).
    pub ss_min: f64,
    /// Lower end of the H_t and H_p bands as a fraction of H_agent (paper: 0.15; calibrated:
    /// 0.24, about a person's knee height). Why higher: an object tipped onto its back lets the
    /// agent lie in it with its thighs on the backrest, about 0.22·H_agent above the floor,
    /// sittings that otherwise out-count the upright pose of a reference chair. Why not 0.25:
    /// a child-size armchair's reconstruction seats the agent's pelvis at 0.248·H_agent (its
    /// agent 3% taller than the true mesh's, from a noisier bounding box).
    pub height_min_frac: f64,
    /// Upper end of the H_t and H_p bands as a fraction of H_agent (not given by the paper; the
    /// authors' older rule capped thigh height at 1.3 m for a ~1.4 m agent: placeholder 1.0).
    pub height_max_frac: f64,
    /// |H_p − H_t| must be below this fraction of H_agent (paper: 0.15).
    pub delta_h_frac: f64,
    /// Whether an unsettled drop is rejected. Off by default: the drop is judged at its time
    /// cap, as the authors judged theirs after a fixed number of steps (see
    /// [`crate::sitting::SittingDropParams`]).
    pub require_settled: bool,
    /// Lower bound of the product J·L in SS, so that SS stays finite at J = 0 or L = 0.
    pub jl_floor: f64,
}

impl Default for SamParams {
    fn default() -> Self {
        let mut w = [0.0; N_JOINTS];
        let mut bands = [(f64::NEG_INFINITY, f64::INFINITY); N_JOINTS];
        let mut set = |name: &str, weight: f64, band: Option<(f64, f64)>| {
            let i = AgentSpec::joint_index(name).expect("known joint");
            w[i] = weight;
            if let Some(b) = band {
                bands[i] = b;
            }
        };
        set("chest_rotx", 0.5, Some((-PI / 4.0, PI / 4.0)));
        set("chest_roty", 0.5, None);
        set("chest_rotz", 1.0, Some((-PI / 6.0, PI / 6.0)));
        for side in ["left", "right"] {
            set(
                &format!("{side}_hip_rotx"),
                0.5,
                Some((-PI / 6.0, PI / 6.0)),
            );
            set(
                &format!("{side}_hip_rotz"),
                0.8,
                Some((-PI / 4.0, PI / 3.0)),
            );
            set(&format!("{side}_knee"), 0.5, Some((-PI / 6.0, PI / 3.0)));
        }
        SamParams {
            key: Configuration::key_sitting(),
            joint_weights: w,
            joint_bands: bands,
            band_penalty: 3.0,
            link_weights: [1.0, 1.0, 0.5, 0.5],
            link_band: 1.0 - (PI / 4.0).cos(),
            chest_recline: PI / 6.0,
            j_max: 4.0,
            l_max: 1.6,
            c_min: 4.0,
            c_min_loose: 3.0,
            s_strict: 0.5,
            s_max: 2.0,
            ss_min: 0.0,
            height_min_frac: 0.24,
            height_max_frac: 1.0,
            delta_h_frac: 0.15,
            require_settled: false,
            jl_floor: 1e-6,
        }
    }
}

/// Joint score J: Σ_i w_i·|q_i − k_i|, w_i multiplied by `band_penalty` when `q_i − k_i` is
/// outside the joint's band.
pub fn joint_score(q: &Configuration, params: &SamParams) -> f64 {
    (0..N_JOINTS)
        .map(|i| {
            let d = q.angles[i] - params.key.angles[i];
            let (lo, hi) = params.joint_bands[i];
            let w = if d < lo || d > hi {
                params.joint_weights[i] * params.band_penalty
            } else {
                params.joint_weights[i]
            };
            w * d.abs()
        })
        .sum()
}

/// The agent's horizontal facing direction: the pelvis frame's x axis projected on the ground
/// plane (world x if the pelvis x axis is vertical).
fn heading(pelvis: &Pose) -> Vec3 {
    let x = pelvis.rotation.col(0);
    let h = Vec3::new(x.x, x.y, 0.0);
    if h.length() > 1e-6 {
        h.normalize()
    } else {
        Vec3::X
    }
}

/// Link score L from the final link poses.
///
/// The authors' terms, in their y-up URDF link frames, and ours (link frame = URDF frame rotated
/// by R_x(+90°), so URDF y ↦ our z and URDF x ↦ our x; both worlds are z-up with the agent
/// facing +x at zero yaw):
/// - pelvis: URDF y axis vs world z → our pelvis z axis vs world z;
/// - chest: URDF y axis vs (−0.5, 0, 0.866) → our chest z axis vs the axis reclined by
///   `chest_recline` towards the agent's back, `−sin(r)·h + cos(r)·z`, with `h` the agent's
///   heading (pelvis x axis projected on the ground; equal to world x for the authors' agent,
///   which always faced +x while the object was rotated);
/// - each thigh: URDF x axis vs world z → our thigh x axis vs world z.
///
/// Each term is `|a·b − 1|`, weighted by `link_weights` (pelvis, chest, left thigh, right
/// thigh), the weight multiplied by `band_penalty` when the term exceeds `link_band`.
/// Returns +∞ when a link pose is missing (failed drop).
pub fn link_score(link_poses: &[(LinkName, Pose)], params: &SamParams) -> f64 {
    let get = |n: LinkName| link_poses.iter().find(|(m, _)| *m == n).map(|(_, p)| *p);
    let (Some(pelvis), Some(chest), Some(lt), Some(rt)) = (
        get(LinkName::Pelvis),
        get(LinkName::Chest),
        get(LinkName::LeftThigh),
        get(LinkName::RightThigh),
    ) else {
        return f64::INFINITY;
    };
    let h = heading(&pelvis);
    let chest_target = -params.chest_recline.sin() * h + params.chest_recline.cos() * Vec3::Z;
    let terms = [
        pelvis.rotation.col(2).dot(Vec3::Z),
        chest.rotation.col(2).dot(chest_target),
        lt.rotation.col(0).dot(Vec3::Z),
        rt.rotation.col(0).dot(Vec3::Z),
    ];
    terms
        .iter()
        .zip(params.link_weights)
        .map(|(c, w)| {
            let t = (c - 1.0).abs();
            if t > params.link_band {
                w * params.band_penalty * t
            } else {
                w * t
            }
        })
        .sum()
}

/// Contact counts of the criteria, as f64.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ContactScore {
    /// P_upper = P_head + P_chest if that is > 0, else (P_lshoulder + P_rshoulder)/2 (upper arms).
    pub upper: f64,
    /// P_pelvis.
    pub pelvis: f64,
    /// P_lthigh.
    pub left_thigh: f64,
    /// P_rthigh.
    pub right_thigh: f64,
    /// C = P_upper + P_pelvis + P_lthigh + P_rthigh.
    pub total: f64,
}

/// The contact score from the outcome's per-link contacts with the object.
pub fn contact_score(outcome: &SittingOutcome) -> ContactScore {
    let p = |n: LinkName| outcome.contacts.get(n).count as f64;
    let head_chest = p(LinkName::Head) + p(LinkName::Chest);
    let upper = if head_chest > 0.0 {
        head_chest
    } else {
        (p(LinkName::LeftUpperArm) + p(LinkName::RightUpperArm)) / 2.0
    };
    let (pelvis, left_thigh, right_thigh) = (
        p(LinkName::Pelvis),
        p(LinkName::LeftThigh),
        p(LinkName::RightThigh),
    );
    ContactScore {
        upper,
        pelvis,
        left_thigh,
        right_thigh,
        total: upper + pelvis + left_thigh + right_thigh,
    }
}

/// Symmetry S = |j_ls − j_rs| + |j_lt − j_rt| + |j_lk − j_rk|, with j_s the shoulder flexion
/// (`*_shoulder_rotz`), j_t the hip flexion (`*_hip_rotz`) and j_k the knee (`*_knee`); each pair
/// has the same axis and sign convention on both sides, so a symmetric pose gives S = 0.
pub fn symmetry(q: &Configuration) -> f64 {
    let g = |n: &str| q.get(n).expect("known joint");
    (g("left_shoulder_rotz") - g("right_shoulder_rotz")).abs()
        + (g("left_hip_rotz") - g("right_hip_rotz")).abs()
        + (g("left_knee") - g("right_knee")).abs()
}

/// Sitting heights (H_t, H_p), metres above the ground plane: H_t is the mean world height of
/// all thigh contact points (both thighs pooled), 0 when there are none; H_p the mean height of
/// the pelvis contact points or, when the pelvis touches nothing, the height of the pelvis
/// sphere's lowest point ([`SittingOutcome::pelvis_bottom`]).
///
/// Why the fallback: in the agent's geometry the thigh capsules reach 0.22·s below the hip axis
/// and the pelvis sphere only 0.08·s, so an agent sitting on its thighs on a flat seat holds its
/// pelvis about 0.14·s (3 cm for a child-size agent) above the seat, beyond any contact margin
/// that does not also count near misses elsewhere. Measured on the calibration chairs, the
/// correct sittings had P_pelvis = 0 in most drops. The lowest point is where a pelvis contact
/// would be, so the criterion keeps its meaning (pelvis and thighs at one height, above the
/// floor).
pub fn heights(outcome: &SittingOutcome) -> (f64, f64) {
    let c = &outcome.contacts;
    let (l, r, p) = (
        c.get(LinkName::LeftThigh),
        c.get(LinkName::RightThigh),
        c.get(LinkName::Pelvis),
    );
    let n = l.count + r.count;
    let h_t = if n > 0 {
        (l.mean_height * l.count as f64 + r.mean_height * r.count as f64) / n as f64
    } else {
        0.0
    };
    let h_p = if p.count > 0 {
        p.mean_height
    } else {
        outcome.pelvis_bottom
    };
    (h_t, h_p)
}

/// Sitting score SS = H_t / (J·L·H_agent), with J·L floored at `params.jl_floor`.
pub fn sitting_score(h_t: f64, j: f64, l: f64, agent_height: f64, params: &SamParams) -> f64 {
    h_t / ((j * l).max(params.jl_floor) * agent_height)
}

/// The SAM's scores and verdict on one drop.
#[derive(Clone, Debug, PartialEq)]
pub struct SamResult {
    /// Joint score J.
    pub j: f64,
    /// Link score L.
    pub l: f64,
    /// The contact counts and the contact score C (`contacts.total`).
    pub contacts: ContactScore,
    /// Symmetry S, radians.
    pub s: f64,
    /// Mean thigh contact height, metres.
    pub h_t: f64,
    /// Mean pelvis contact height, metres.
    pub h_p: f64,
    /// Sitting score SS.
    pub ss: f64,
    /// Whether the drop came to rest before its time cap.
    pub settled: bool,
    /// Whether the drop ended with the torso on the floor.
    pub fell: bool,
    /// Whether the simulation failed (panic or non-finite state).
    pub failed: bool,
    /// Whether every criterion of the correct-sitting rule holds.
    pub correct: bool,
    /// The criteria that failed (empty when `correct`).
    pub reasons: Vec<&'static str>,
}

impl SamResult {
    /// The correct-sitting rule on these scores for an agent `agent_height` metres tall: the
    /// names of the criteria that fail (empty for a correct sitting). See [`evaluate`].
    // `!(x < max)` on purpose: a NaN score fails every criterion.
    #[allow(clippy::neg_cmp_op_on_partial_ord)]
    pub fn failed_criteria(&self, agent_height: f64, params: &SamParams) -> Vec<&'static str> {
        let mut reasons = Vec::new();
        if self.failed {
            reasons.push("simulation failed");
        }
        if self.fell {
            reasons.push("fell to the floor");
        }
        if params.require_settled && !self.settled {
            reasons.push("not settled");
        }
        if !(self.j < params.j_max) {
            reasons.push("joint score J too high");
        }
        if !(self.l < params.l_max) {
            reasons.push("link score L too high");
        }
        let c_min = if self.s < params.s_strict {
            params.c_min_loose
        } else {
            params.c_min
        };
        if !(self.contacts.total > c_min) {
            reasons.push("too few contact points C");
        }
        if !(self.s < params.s_max) {
            reasons.push("asymmetric S");
        }
        if !(self.ss > params.ss_min) {
            reasons.push("sitting score SS too low");
        }
        if !(self.contacts.upper > 0.0) {
            reasons.push("no upper-body contact");
        }
        if !(self.contacts.left_thigh > 0.0) {
            reasons.push("no left-thigh contact");
        }
        if !(self.contacts.right_thigh > 0.0) {
            reasons.push("no right-thigh contact");
        }
        let (lo, hi) = (
            params.height_min_frac * agent_height,
            params.height_max_frac * agent_height,
        );
        if !(self.h_t >= lo && self.h_t <= hi) {
            reasons.push("thigh height H_t out of band");
        }
        if !(self.h_p >= lo && self.h_p <= hi) {
            reasons.push("pelvis height H_p out of band");
        }
        if !((self.h_p - self.h_t).abs() < params.delta_h_frac * agent_height) {
            reasons.push("pelvis and thigh heights differ too much");
        }
        reasons
    }

    /// Applies the rule again with other thresholds (the scores do not depend on them, except
    /// J, L and SS on the weights, bands and key configuration, which stay as computed).
    pub fn rejudge(&mut self, agent_height: f64, params: &SamParams) {
        self.reasons = self.failed_criteria(agent_height, params);
        self.correct = self.reasons.is_empty();
    }
}

/// Scores `outcome` for an agent `agent_height` metres tall and applies the correct-sitting rule:
/// J < j_max, L < l_max, C > c_min (C > c_min_loose when S < s_strict), S < s_max, SS > ss_min,
/// P_upper > 0, P_lthigh > 0, P_rthigh > 0, H_t and H_p in
/// [height_min_frac·H, height_max_frac·H], |H_p − H_t| < delta_h_frac·H; and, with
/// `require_settled`, the drop settled. A failed drop is never correct.
pub fn evaluate(outcome: &SittingOutcome, agent_height: f64, params: &SamParams) -> SamResult {
    let j = joint_score(&outcome.joint_angles, params);
    let l = link_score(&outcome.link_poses, params);
    let contacts = contact_score(outcome);
    let s = symmetry(&outcome.joint_angles);
    let (h_t, h_p) = heights(outcome);
    let ss = sitting_score(h_t, j, l, agent_height, params);
    let mut r = SamResult {
        j,
        l,
        contacts,
        s,
        h_t,
        h_p,
        ss,
        settled: outcome.settled,
        fell: outcome.fell,
        failed: outcome.failed,
        correct: false,
        reasons: Vec::new(),
    };
    r.rejudge(agent_height, params);
    r
}
