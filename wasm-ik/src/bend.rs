//! Torso bend for reach: where the torso given to the whole-body solve leaves a wrist target out
//! of the arm's reach even with the collar turned (`skeleton::reach_collar`), or nearer the
//! shoulder than the elbow's full flexion allows even with the collar turned back, the upper
//! body turns about the head joint, which stays on its target, and the neck turns, until each
//! shoulder is within reach.
//!
//! - The upper body's turn `B` (world frame, at most BEND_MAX) and the neck's are found by damped
//!   Gauss-Newton steps on the shoulders' excess distance beyond reach (or short of the nearest
//!   reach), each step from the forward kinematics of the torso the last one gave, the collars'
//!   turn included.
//! - The spine's three joints take shares of `B` (BEND_SHARES), each kept within its range
//!   (`body::ROM`, the swing-twist parametrization of the data pipeline's torso clamp); the pelvis
//!   takes the rest, so spine3 turns by exactly `B`. The neck stays within its range. The head
//!   joint turns back within its range, so the head keeps its orientation where the range allows.
//! - Stateless: the bend is a continuous function of the frame's input (none where the arms
//!   reach), so a target that moves smoothly bends the torso smoothly.

use crate::body::{joint, JointRom, JOINT_COUNT, LIMB_JOINTS, PARENTS, ROM};
use crate::math::canonical;
use crate::skeleton::{in_torso, reach_collar, REACH_MARGIN};
use glam::{DQuat, DVec3};

/// Largest torso bend (rad, 135 degrees).
pub const BEND_MAX: f64 = 3.0 * std::f64::consts::FRAC_PI_4;
/// The spine joints' shares of the bend; the pelvis takes the rest (and whatever a range stops).
pub const BEND_SHARES: [(usize, f64); 3] = [(joint::SPINE1, 0.25), (joint::SPINE2, 0.2), (joint::SPINE3, 0.15)];
/// Gauss-Newton steps at most.
const BEND_STEPS: usize = 32;
/// Largest turn of one step (rad).
const STEP_MAX: f64 = 0.35;
/// Each step aims the shoulder this far inside the collar assist's aim (m), so it lands inside.
const AIM_INSIDE: f64 = 1e-5;
/// Weight of the neck's turn against the upper body's in the steps (below 1: the neck turns less).
const NECK_WEIGHT: f64 = 0.5;
/// Damping of the steps (m): large enough that an unreachable target, where the excess cannot
/// reach zero, is approached smoothly (measured: 0.01-0.03 m let the bend jump near the edge).
const DAMPING: f64 = 0.06;
/// A shoulder this far (m) beyond the collar assist's aim counts as out of reach.
const OUT_OF_REACH: f64 = 1e-9;

/// Swing-twist parts of a 3-DoF joint's local rotation: (twist angle, the swing quaternion's
/// components along the swing axis and `twist_axis x swing_axis`).
fn swing_twist(q: DQuat, rom: &JointRom) -> (f64, f64, f64) {
    let t = DVec3::from_array(rom.twist_axis);
    let s1 = DVec3::from_array(rom.swing_axis);
    let s2 = t.cross(s1);
    let q = canonical(q);
    let tw = 2.0 * q.xyz().dot(t).atan2(q.w);
    let sw = canonical(q * DQuat::from_axis_angle(t, -tw));
    (tw, sw.xyz().dot(s1), sw.xyz().dot(s2))
}

fn half_sines(r: [f64; 2]) -> [f64; 2] {
    [(r[0].to_radians() / 2.0).sin(), (r[1].to_radians() / 2.0).sin()]
}

/// Whether a ball joint's local rotation is within its range (the data pipeline's
/// `correction.ball_joint_out_of_range`, same tolerance).
pub fn ball_in_range(q: DQuat, rom: &JointRom) -> bool {
    let (tw, a, b) = swing_twist(q, rom);
    let inside = |x: f64, r: [f64; 2]| x >= r[0] - 1e-9 && x <= r[1] + 1e-9;
    let tr = [rom.twist[0].to_radians(), rom.twist[1].to_radians()];
    inside(tw, tr) && inside(a, half_sines(rom.swing1)) && inside(b, half_sines(rom.swing2))
}

/// A ball joint's local rotation projected into its range (`correction.clamp_ball_joint`).
pub fn clamp_ball(q: DQuat, rom: &JointRom) -> DQuat {
    let t = DVec3::from_array(rom.twist_axis);
    let s1 = DVec3::from_array(rom.swing_axis);
    let s2 = t.cross(s1);
    let (tw, a, b) = swing_twist(q, rom);
    let tw = tw.clamp(rom.twist[0].to_radians(), rom.twist[1].to_radians());
    let [a0, a1] = half_sines(rom.swing1);
    let [b0, b1] = half_sines(rom.swing2);
    let (a, b) = (a.clamp(a0, a1), b.clamp(b0, b1));
    let w = (1.0 - a * a - b * b).max(0.0).sqrt();
    let v = s1 * a + s2 * b;
    let swing = DQuat::from_xyzw(v.x, v.y, v.z, w);
    canonical((swing * DQuat::from_axis_angle(t, tw)).normalize())
}

/// `new` where it is within the joint's range, else projected into it; `old` where `old` was
/// already outside (the bend does not move a joint it did not put there).
fn within_range(old: DQuat, new: DQuat, j: usize) -> DQuat {
    let rom = &ROM[j];
    if !ball_in_range(old, rom) {
        old
    } else if ball_in_range(new, rom) {
        canonical(new)
    } else {
        clamp_ball(new, rom)
    }
}

/// What the bend needs of the frame: the wrist targets relative to the head target and each
/// arm's reach (nearest, full).
pub struct ReachTargets {
    pub target: [DVec3; 2],
    pub d_min: [f64; 2],
    pub d_max: [f64; 2],
}

/// The torso's world rotations and positions (root at the origin) from local rotations, the
/// limb joints left as they are (`skeleton::Rig::solve`'s torso pass).
pub fn torso_kinematics(offsets: &[DVec3; JOINT_COUNT], local: &[DQuat; JOINT_COUNT], world_rot: &mut [DQuat; JOINT_COUNT], world_pos: &mut [DVec3; JOINT_COUNT]) {
    world_rot[0] = local[0];
    world_pos[0] = DVec3::ZERO;
    for j in (1..JOINT_COUNT).filter(|&j| in_torso(j)) {
        let p = PARENTS[j] as usize;
        world_pos[j] = world_pos[p] + world_rot[p] * offsets[j];
        world_rot[j] = world_rot[p] * local[j];
    }
}

/// Each arm's shoulder relative to the head joint once its collar has turned, and how far its
/// target is beyond the collar assist's aim (positive: too far) and nearer than the nearest
/// reach (positive: too near).
fn shoulders(offsets: &[DVec3; JOINT_COUNT], wr: &[DQuat; JOINT_COUNT], wp: &[DVec3; JOINT_COUNT], t: &ReachTargets) -> [(DVec3, f64, f64); 2] {
    let h = wp[joint::HEAD];
    std::array::from_fn(|arm| {
        let c = joint::LEFT_COLLAR + arm;
        let collar = wp[c] - h;
        let s = wp[c] + wr[c] * offsets[LIMB_JOINTS[arm][0]] - h;
        let s = match reach_collar(collar, s, t.target[arm], t.d_min[arm], t.d_max[arm]) {
            Some(turn) => collar + turn * (s - collar),
            None => s,
        };
        let dist = (t.target[arm] - s).length();
        (s, dist - t.d_max[arm] * (1.0 - REACH_MARGIN), t.d_min[arm] * (1.0 + REACH_MARGIN) - dist)
    })
}

/// The torso `local0` (world rotations `wr0`) bent by `b` (a world turn of the upper body about
/// the head joint) after its neck turned by `nu` (a world rotation vector at the neck joint, in
/// the unbent torso's frame), into `local`: the spine joints take their shares of `b` within
/// their ranges and the pelvis the rest (spine3 turns by exactly `b`); the neck turns within its
/// range; the head joint turns back within its range so the head keeps its world rotation.
fn compose(local0: &[DQuat; JOINT_COUNT], wr0: &[DQuat; JOINT_COUNT], b: DQuat, nu: DVec3, local: &mut [DQuat; JOINT_COUNT]) {
    *local = *local0;
    let omega = b.to_scaled_axis();
    let mut chain = DQuat::IDENTITY;
    for (j, share) in BEND_SHARES {
        let parent = wr0[PARENTS[j] as usize];
        let turn = parent.conjugate() * DQuat::from_scaled_axis(omega * share) * parent;
        local[j] = within_range(local0[j], (turn * local0[j]).normalize(), j);
        chain *= local[j];
    }
    local[joint::PELVIS] = canonical((b * wr0[joint::SPINE3] * chain.conjugate()).normalize());
    // The neck: a world turn at its joint, as a local one (spine3's frame), within its range.
    let s3 = wr0[joint::SPINE3];
    let neck_turn = s3.conjugate() * DQuat::from_scaled_axis(nu) * s3;
    local[joint::NECK] = within_range(local0[joint::NECK], (neck_turn * local0[joint::NECK]).normalize(), joint::NECK);
    // The head keeps its world rotation: head local' = (b spine3 neck')^-1 head.
    let head = ((b * s3 * local[joint::NECK]).conjugate() * wr0[joint::HEAD]).normalize();
    local[joint::HEAD] = within_range(local0[joint::HEAD], head, joint::HEAD);
}

/// Bend the torso (`local`, with its forward kinematics `wr`/`wp`, root at the origin) until both
/// wrist targets are within reach, or as near as BEND_MAX and the ranges allow; `local`, `wr` and
/// `wp` are updated. Returns whether it bent (false: the arms reach, nothing changed). The bend
/// moves the hips (the head stays): the legs are solved after it, to their targets where they
/// reach them (three-point: the network's ankle targets). Tried and dropped: keeping each leg as
/// near its target as the given torso left it, as further rows weighted below the arms' (0.1 and
/// 0.3): about 1 case in 1,000 of wasm-ik/tests/torso_bend.rs then missed a wrist by 1-4 mm,
/// since a turn about the head cannot change the head-to-hip distance the feet would need.
///
/// Damped Gauss-Newton on the shoulders' excess distances over six unknowns: the upper body's turn
/// about the head joint (3) and the neck's turn (3, weighted NECK_WEIGHT), each step from the
/// forward kinematics of the torso it gives, the collars' turn included.
pub fn bend_torso(offsets: &[DVec3; JOINT_COUNT], local: &mut [DQuat; JOINT_COUNT], wr: &mut [DQuat; JOINT_COUNT], wp: &mut [DVec3; JOINT_COUNT], targets: &ReachTargets) -> bool {
    let mut bases = shoulders(offsets, wr, wp, targets);
    if !bases.iter().any(|&(_, far, near)| far > OUT_OF_REACH || near > OUT_OF_REACH) {
        return false;
    }
    let (local0, wr0) = (*local, *wr);
    let mut b = DQuat::IDENTITY;
    let mut nu = DVec3::ZERO;
    let l2 = DAMPING * DAMPING;
    for _ in 0..BEND_STEPS {
        // Rows: the arms out of reach; columns: the turn about the head (3), the neck's (3).
        let mut rows = 0;
        let mut jac = [[DVec3::ZERO; 2]; 2];
        let mut res = [0.0; 2];
        let neck_to_head = wp[joint::HEAD] - wp[joint::NECK];
        for arm in 0..2 {
            let (s, far, near) = bases[arm];
            let e = targets.target[arm] - s;
            let dist = e.length();
            if dist > 1e-9 && (far > OUT_OF_REACH || near > OUT_OF_REACH) {
                let u = e / dist;
                // d|t - s| for the upper body turned about the head (s -> s + w x s), and for the
                // neck turned with the head held (everything below moves by -w x (head - neck)).
                let (g_bend, g_neck) = (-s.cross(u), neck_to_head.cross(u) * NECK_WEIGHT);
                let sign = if far > 0.0 { 1.0 } else { -1.0 };
                jac[rows] = [g_bend * sign, g_neck * sign];
                res[rows] = if far > 0.0 { far } else { near } + AIM_INSIDE;
                rows += 1;
            }
        }
        if rows == 0 {
            break;
        }
        // Minimum-norm damped step: -J^T (J J^T + damping^2 I)^-1 r (one or two rows).
        let dot = |a: &[DVec3; 2], c: &[DVec3; 2]| a[0].dot(c[0]) + a[1].dot(c[1]);
        let y = if rows == 1 {
            [res[0] / (dot(&jac[0], &jac[0]) + l2), 0.0]
        } else {
            let (a11, a12, a22) = (dot(&jac[0], &jac[0]) + l2, dot(&jac[0], &jac[1]), dot(&jac[1], &jac[1]) + l2);
            let det = a11 * a22 - a12 * a12;
            [(a22 * res[0] - a12 * res[1]) / det, (a11 * res[1] - a12 * res[0]) / det]
        };
        let mut d_bend = -(jac[0][0] * y[0] + jac[1][0] * y[1]);
        let mut d_neck = -(jac[0][1] * y[0] + jac[1][1] * y[1]) * NECK_WEIGHT;
        let size = (d_bend.length_squared() + d_neck.length_squared()).sqrt();
        if !(size > 1e-12) {
            break;
        }
        if size > STEP_MAX {
            d_bend *= STEP_MAX / size;
            d_neck *= STEP_MAX / size;
        }
        b = canonical((DQuat::from_scaled_axis(d_bend) * b).normalize());
        let total = b.to_scaled_axis();
        if total.length() > BEND_MAX {
            b = DQuat::from_scaled_axis(total * (BEND_MAX / total.length()));
        }
        // The neck's step is in the bent frame; `nu` is in the unbent torso's.
        nu += b.conjugate() * d_neck;
        compose(&local0, &wr0, b, nu, local);
        torso_kinematics(offsets, local, wr, wp);
        bases = shoulders(offsets, wr, wp, targets);
    }
    true
}
