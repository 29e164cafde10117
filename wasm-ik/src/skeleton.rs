//! A whole body for the solver: rest offsets, the four limbs built from the body model, and one
//! call that assembles the body (the root under the head target, the reach assist: the torso's
//! bend (`bend`) and the collars' turn, soft knees) and solves all four limbs on one forward
//! kinematics.

use crate::bend::{bend_torso, torso_kinematics, ReachTargets};
use crate::body::{joint, JointKind, JOINT_COUNT, LIMB_JOINTS, PARENTS, ROM, SWIVEL_REFERENCES};
use crate::limb::{is_position, is_swivel, is_unit_quat, spec, Limb, LimbInput, SolveError};
use glam::{DQuat, DVec3};

/// Flat layout of a whole-body input.
pub mod body_input {
    pub const ROOT_POSITION: usize = 0; // 3
    pub const LOCAL_ROTATIONS: usize = 3; // 22 x 4: local rotations (limb joints are overwritten)
    pub const LIMBS: usize = 91; // 4 x LIMB_LEN, in limb order (left arm, right arm, left leg, right leg)
    pub const LIMB_TARGET_POSITION: usize = 0; // 3
    pub const LIMB_TARGET_ROTATION: usize = 3; // 4
    pub const LIMB_SWIVEL: usize = 7; // 1
    pub const LIMB_AIM: usize = 8; // 3
    pub const LIMB_LEN: usize = 11;
    /// 1: ROOT_POSITION is the head joint's target, and the root goes where the torso's forward
    /// kinematics puts the head on it; 0: ROOT_POSITION is the root's.
    pub const ROOT_FROM_HEAD: usize = 135;
    /// The reach assist for wrist targets the torso leaves out of reach: 0 none; 1 the collars
    /// turn toward them (`reach_collar`); 2 the torso bends about the head joint (`bend`), then the
    /// collars turn, toward them or, for one nearer than full elbow flexion allows, back from it
    /// (needs ROOT_FROM_HEAD).
    pub const REACH_ASSIST: usize = 136;
    /// Soft knees (`soften_reach`): the distance s (m) from full reach where the legs' targets
    /// start being drawn in; 0 turns it off.
    pub const KNEE_SOFTNESS: usize = 137;
    pub const LEN: usize = 138;
}

/// Flat layout of a whole-body output.
pub mod body_output {
    pub const LOCAL_ROTATIONS: usize = 0; // 22 x 4
    pub const WORLD_POSITIONS: usize = 88; // 22 x 3
    pub const SWIVELS: usize = 154; // 4
    pub const FLAGS: usize = 158; // 4
    pub const ROOT_POSITION: usize = 162; // 3: the root used (ROOT_FROM_HEAD places it)
    pub const LEN: usize = 165;
}

/// REACH_ASSIST values.
pub mod reach_assist {
    pub const NONE: f64 = 0.0;
    pub const COLLARS: f64 = 1.0;
    pub const TORSO: f64 = 2.0;
}

/// Largest collar turn (rad) of the reach assist.
pub const REACH_MAX_TURN: f64 = 35.0 * std::f64::consts::PI / 180.0;
/// How far inside full reach the reach assist aims (a fraction of it).
pub const REACH_MARGIN: f64 = 1e-4;
/// Soft knees never bring a target closer to full reach than this (m).
pub const KNEE_LEAST_GAP: f64 = 0.001;
/// The largest knee softness a body input may ask for (m).
pub const MAX_KNEE_SOFTNESS: f64 = 0.2;

/// The joints no limb moves (pelvis, spine, neck, head, collars): not a limb joint, and not a
/// foot (below an ankle). A table built at compile time, so the per-frame solve only reads it.
const IN_TORSO: [bool; JOINT_COUNT] = {
    let mut mask = [true; JOINT_COUNT];
    let mut l = 0;
    while l < LIMB_JOINTS.len() {
        let mut k = 0;
        while k < 3 {
            mask[LIMB_JOINTS[l][k]] = false;
            k += 1;
        }
        l += 1;
    }
    mask[joint::LEFT_FOOT] = false;
    mask[joint::RIGHT_FOOT] = false;
    mask
};

pub(crate) fn in_torso(j: usize) -> bool {
    IN_TORSO[j]
}

/// Reach assist: where the torso leaves a wrist target beyond the arm's reach `d_max`, the
/// collar turns (about its joint, at most REACH_MAX_TURN) in the plane of collar, shoulder and
/// target until the shoulder is within reach, as a reaching person's shoulder girdle does; where
/// it leaves the target nearer the shoulder than the elbow's full flexion allows (`d_min`: a hand
/// at the mouth or the chest), the collar turns the other way, drawing the shoulder back from it
/// (`d_min` 0: never). The whole-body solve gives it `d_min` in the torso mode only (REACH_ASSIST
/// 2), where the alternative is the bend's turn about the head that swings the pelvis; in the
/// collars mode (the five-point default) it measured worse: with the arm fully folded the turn
/// back changes fast (up to 17 degrees a frame) and swings the elbow (people-test, manikin-5p: 6
/// more pop frames of 8,530, the elbow stepping 12-22 cm in a frame). Returns the turn (world
/// frame, to put in front of the collar's world rotation), or None where no turn is needed.
/// Positions in any one frame.
pub fn reach_collar(collar: DVec3, shoulder: DVec3, target: DVec3, d_min: f64, d_max: f64) -> Option<DQuat> {
    let a = shoulder - collar;
    let b = target - collar;
    let (far, near) = (d_max * (1.0 - REACH_MARGIN), d_min * (1.0 + REACH_MARGIN));
    let (r, big_l) = (a.length(), b.length());
    let n = a.cross(b);
    let sin_n = n.length();
    let dist = (target - shoulder).length();
    // Toward a target beyond full reach, away from one nearer than full flexion allows.
    let (want, toward) = if dist > far {
        (far, true)
    } else if dist < near {
        (near, false)
    } else {
        return None;
    };
    if !(sin_n > 1e-9 && r > 1e-6 && big_l > 1e-6) {
        return None;
    }
    // The angle at the collar between shoulder and target now, and where |target - shoulder| is `want`.
    let phi0 = sin_n.atan2(a.dot(b));
    let cos_phi = ((big_l * big_l + r * r - want * want) / (2.0 * r * big_l)).clamp(-1.0 + 1e-7, 1.0 - 1e-7);
    // Positive turns the shoulder toward the target, negative away from it.
    let theta = (phi0 - cos_phi.acos()).clamp(-REACH_MAX_TURN, REACH_MAX_TURN);
    let theta = if toward { theta.max(0.0) } else { theta.min(0.0) };
    (theta != 0.0).then(|| DQuat::from_axis_angle(n / sin_n, theta))
}

/// Soft knees: a target within `softness` (m) of the leg's full reach `d_max` from its hip
/// `base`, or beyond it, is drawn toward the hip along d -> d_max - s exp(-(d - (d_max - s)) / s),
/// and at most to KNEE_LEAST_GAP short of full reach. Near straight, the knee's distance from the
/// hip-ankle line changes without bound per unit of target distance, so a hard stop turns a
/// centimetre of target into a knee that snaps.
pub fn soften_reach(base: DVec3, target: DVec3, d_max: f64, softness: f64) -> DVec3 {
    let v = target - base;
    let d = v.length();
    let knee = d_max - softness;
    if !(softness > 0.0) || !(d > knee) || !(d > 1e-12) {
        return target;
    }
    let dn = (d_max - softness * (-(d - knee) / softness).exp()).min(d_max - KNEE_LEAST_GAP);
    base + v * (dn / d)
}

/// The solver spec of limb `limb` (0 left arm, 1 right arm, 2 left leg, 3 right leg) for `offsets`.
pub fn limb_spec(offsets: &[DVec3; JOINT_COUNT], limb: usize) -> [f64; spec::LEN] {
    let [base, mid, end] = LIMB_JOINTS[limb];
    let is_arm = limb < 2;
    let mut s = [0.0; spec::LEN];
    let mut put = |at: usize, v: &[f64]| s[at..at + v.len()].copy_from_slice(v);
    let deg = |r: [f64; 2]| [r[0].to_radians(), r[1].to_radians()];
    put(spec::MID_OFFSET, &offsets[mid].to_array());
    put(spec::END_OFFSET, &offsets[end].to_array());
    let mid_rom = &ROM[mid];
    debug_assert!(mid_rom.kind == JointKind::Hinge);
    put(spec::HINGE_AXIS, &mid_rom.hinge_axis);
    put(spec::HINGE_RANGE, &deg(mid_rom.hinge));
    put(spec::BASE_TWIST, &deg(ROM[base].twist));
    put(spec::BASE_TWIST_REFERENCE, &ROM[base].twist_reference);
    // The arm's forearm twist lives on the elbow; the leg's end twist on the ankle.
    let twist_owner = if is_arm { mid_rom } else { &ROM[end] };
    put(spec::END_TWIST, &deg(twist_owner.twist));
    put(spec::SWING_AXIS, &ROM[end].swing_axis);
    put(spec::SWING1, &deg(ROM[end].swing1));
    put(spec::SWING2, &deg(ROM[end].swing2));
    let r = &SWIVEL_REFERENCES[limb];
    put(spec::SWIVEL_AXIS, &r.n0);
    put(spec::SWIVEL_ZERO, &r.t0);
    put(spec::SWIVEL_SIGN, &[r.sign]);
    put(spec::TWIST_AT_MID, &[if is_arm { 1.0 } else { 0.0 }]);
    if !is_arm {
        let toe = if limb == 2 {
            joint::LEFT_FOOT
        } else {
            joint::RIGHT_FOOT
        };
        put(spec::AIM_OFFSET, &offsets[toe].to_array());
    }
    s
}

/// A body ready to solve: rest offsets and its four limbs.
#[derive(Clone, Copy, Debug)]
pub struct Rig {
    pub offsets: [DVec3; JOINT_COUNT],
    pub limbs: [Limb; 4],
}

impl Rig {
    pub fn from_offsets(offsets: &[DVec3; JOINT_COUNT]) -> Result<Rig, SolveError> {
        if offsets.iter().any(|o| !is_position(o.x, o.y, o.z)) {
            return Err(SolveError::BodyInvalid);
        }
        let limb = |i| Limb::new(&limb_spec(offsets, i)).map_err(|_| SolveError::BodyInvalid);
        Ok(Rig {
            offsets: *offsets,
            limbs: [limb(0)?, limb(1)?, limb(2)?, limb(3)?],
        })
    }

    /// Check a flat whole-body input without solving. On failure, the error and the index it
    /// concerns: the joint for a local rotation, the limb for a target, 0 for the root.
    pub fn validate(input: &[f64; body_input::LEN]) -> Result<(), (SolveError, usize)> {
        use body_input::*;
        if !is_position(input[0], input[1], input[2]) {
            return Err((SolveError::RootPositionInvalid, 0));
        }
        for j in 0..JOINT_COUNT {
            let q = &input[LOCAL_ROTATIONS + 4 * j..LOCAL_ROTATIONS + 4 * j + 4];
            if !is_unit_quat(q[0], q[1], q[2], q[3]) {
                return Err((SolveError::LocalRotationInvalid, j));
            }
        }
        for limb in 0..4 {
            let b = LIMBS + limb * LIMB_LEN;
            let l = &input[b..b + LIMB_LEN];
            let t = LIMB_TARGET_POSITION;
            if !is_position(l[t], l[t + 1], l[t + 2]) {
                return Err((SolveError::TargetPositionInvalid, limb));
            }
            let q = &l[LIMB_TARGET_ROTATION..LIMB_TARGET_ROTATION + 4];
            if !is_unit_quat(q[0], q[1], q[2], q[3]) {
                return Err((SolveError::TargetRotationInvalid, limb));
            }
            if !is_swivel(l[LIMB_SWIVEL]) {
                return Err((SolveError::SwivelInvalid, limb));
            }
            let a = LIMB_AIM;
            if !is_position(l[a], l[a + 1], l[a + 2]) {
                return Err((SolveError::AimInvalid, limb));
            }
        }
        let flag = |v: f64| v == 0.0 || v == 1.0;
        if !flag(input[ROOT_FROM_HEAD]) {
            return Err((SolveError::AssemblyInvalid, ROOT_FROM_HEAD));
        }
        let reach = input[REACH_ASSIST];
        let torso_needs_head = reach == reach_assist::TORSO && input[ROOT_FROM_HEAD] != 1.0;
        if !(flag(reach) || reach == reach_assist::TORSO) || torso_needs_head {
            return Err((SolveError::AssemblyInvalid, REACH_ASSIST));
        }
        let s = input[KNEE_SOFTNESS];
        if !(0.0..=MAX_KNEE_SOFTNESS).contains(&s) {
            return Err((SolveError::AssemblyInvalid, KNEE_SOFTNESS));
        }
        Ok(())
    }

    /// The whole body on one forward kinematics: the torso (root at the origin), bent where an
    /// arm cannot reach (REACH_ASSIST 2), the root placed (ROOT_FROM_HEAD), the collars turned
    /// (REACH_ASSIST 1 or 2), then each limb solved from its base,
    /// a leg to its softened target (KNEE_SOFTNESS). `input` must have passed `validate`.
    pub fn solve(
        &self,
        input: &[f64; body_input::LEN],
        out: &mut [f64; body_output::LEN],
        mut states: Option<&mut [f64; 4 * crate::limb::state::LEN]>,
    ) {
        use body_input::*;
        let mut local = [DQuat::IDENTITY; JOINT_COUNT];
        for (j, q) in local.iter_mut().enumerate() {
            let s = &input[LOCAL_ROTATIONS + 4 * j..];
            *q = DQuat::from_xyzw(s[0], s[1], s[2], s[3]).normalize();
        }
        let limb_input = |limb: usize| &input[LIMBS + limb * LIMB_LEN..LIMBS + (limb + 1) * LIMB_LEN];
        let target_of = |limb: usize| {
            let l = limb_input(limb);
            DVec3::new(l[0], l[1], l[2])
        };
        // The torso with the root at the origin.
        let mut world_rot = [DQuat::IDENTITY; JOINT_COUNT];
        let mut world_pos = [DVec3::ZERO; JOINT_COUNT];
        torso_kinematics(&self.offsets, &local, &mut world_rot, &mut world_pos);
        let given = DVec3::new(input[ROOT_POSITION], input[ROOT_POSITION + 1], input[ROOT_POSITION + 2]);
        if input[REACH_ASSIST] == reach_assist::TORSO {
            // Head-relative targets: the head joint stays on `given` (ROOT_FROM_HEAD, checked).
            let reach = |l: usize| self.limbs[l].reach();
            let targets = ReachTargets {
                target: std::array::from_fn(|l| target_of(l) - given),
                d_min: std::array::from_fn(|l| reach(l).0),
                d_max: std::array::from_fn(|l| reach(l).1),
            };
            bend_torso(&self.offsets, &mut local, &mut world_rot, &mut world_pos, &targets);
        }
        let root = if input[ROOT_FROM_HEAD] != 0.0 {
            given - world_pos[joint::HEAD]
        } else {
            given
        };
        if input[REACH_ASSIST] != reach_assist::NONE {
            for arm in 0..2 {
                let c = joint::LEFT_COLLAR + arm;
                let shoulder = world_pos[c] + world_rot[c] * self.offsets[LIMB_JOINTS[arm][0]];
                // The collar's turn back from a too-near wrist belongs to the torso mode only
                // (`reach_collar`): a d_min of 0 leaves the collars mode its far rule alone.
                let (d_min, d_max) = self.limbs[arm].reach();
                let d_min = if input[REACH_ASSIST] == reach_assist::TORSO { d_min } else { 0.0 };
                if let Some(turn) = reach_collar(world_pos[c], shoulder, target_of(arm) - root, d_min, d_max) {
                    let p = PARENTS[c] as usize;
                    let q = (world_rot[p].conjugate() * (turn * world_rot[c])).normalize();
                    local[c] = if q.w < 0.0 { -q } else { q };
                    world_rot[c] = world_rot[p] * local[c];
                }
            }
        }
        for j in (0..JOINT_COUNT).filter(|&j| in_torso(j)) {
            world_pos[j] += root;
        }
        let softness = input[KNEE_SOFTNESS];
        for j in 1..JOINT_COUNT {
            if in_torso(j) {
                continue;
            }
            let p = PARENTS[j] as usize;
            world_pos[j] = world_pos[p] + world_rot[p] * self.offsets[j];
            if let Some(limb) = LIMB_JOINTS.iter().position(|l| l[0] == j) {
                let l = limb_input(limb);
                let mut target = target_of(limb);
                if limb >= 2 && softness > 0.0 {
                    target = soften_reach(world_pos[j], target, self.limbs[limb].reach().1, softness);
                }
                let li = LimbInput {
                    parent_rotation: world_rot[p],
                    base_position: world_pos[j],
                    target_position: target,
                    target_rotation: DQuat::from_xyzw(l[3], l[4], l[5], l[6]).normalize(),
                    swivel: l[LIMB_SWIVEL],
                    aim: DVec3::new(l[8], l[9], l[10]),
                };
                let st = states.as_deref_mut().map(|s| {
                    let l = crate::limb::state::LEN;
                    <&mut [f64; crate::limb::state::LEN]>::try_from(
                        &mut s[limb * l..(limb + 1) * l],
                    )
                    .expect("state::LEN slice")
                });
                let pose = self.limbs[limb].solve(&li, st);
                let [base, mid, end] = LIMB_JOINTS[limb];
                local[base] = pose.base_rotation;
                local[mid] = pose.mid_rotation;
                local[end] = pose.end_rotation;
                out[body_output::SWIVELS + limb] = pose.swivel;
                out[body_output::FLAGS + limb] = pose.flags as f64;
            }
            world_rot[j] = world_rot[p] * local[j];
        }
        for j in 0..JOINT_COUNT {
            out[body_output::LOCAL_ROTATIONS + 4 * j..][..4].copy_from_slice(&local[j].to_array());
            out[body_output::WORLD_POSITIONS + 3 * j..][..3]
                .copy_from_slice(&world_pos[j].to_array());
        }
        out[body_output::ROOT_POSITION..][..3].copy_from_slice(&root.to_array());
    }
}
