//! A whole body for the solver: rest offsets, the four limbs built from the body model, torso
//! forward kinematics and one call that solves all four limbs on top of it.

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
    pub const LEN: usize = 135;
}

/// Flat layout of a whole-body output.
pub mod body_output {
    pub const LOCAL_ROTATIONS: usize = 0; // 22 x 4
    pub const WORLD_POSITIONS: usize = 88; // 22 x 3
    pub const SWIVELS: usize = 154; // 4
    pub const FLAGS: usize = 158; // 4
    pub const LEN: usize = 162;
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
        Ok(())
    }

    /// Torso forward kinematics plus the four limb solves. `input` must have passed `validate`.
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
        let mut world_rot = [DQuat::IDENTITY; JOINT_COUNT];
        let mut world_pos = [DVec3::ZERO; JOINT_COUNT];
        world_pos[0] = DVec3::new(input[0], input[1], input[2]);
        world_rot[0] = local[0];
        for j in 1..JOINT_COUNT {
            let p = PARENTS[j] as usize;
            world_pos[j] = world_pos[p] + world_rot[p] * self.offsets[j];
            if let Some(limb) = LIMB_JOINTS.iter().position(|l| l[0] == j) {
                let b = LIMBS + limb * LIMB_LEN;
                let l = &input[b..b + LIMB_LEN];
                let li = LimbInput {
                    parent_rotation: world_rot[p],
                    base_position: world_pos[j],
                    target_position: DVec3::new(l[0], l[1], l[2]),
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
    }
}
