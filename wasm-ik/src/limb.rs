//! The analytic 7-DoF limb solver (arm: shoulder 3 + elbow hinge 1 + forearm twist 1 + wrist 2;
//! leg: hip 3 + knee hinge 1 + ankle 3) and its inverse, the swivel angle of a given limb pose.
//!
//! Frames: every rotation here is local to its parent in the rest (T-pose) convention; the limb
//! base's parent frame is given as a world rotation. Conventions are documented in
//! `docs/swivel.md`. Nothing in this module allocates.

use crate::math::{canonical, falloff, frame_to_frame, perpendicular, twist_angle, wrap_angle};
use glam::{DQuat, DVec3};

/// Flat layout of a limb specification (`f64` each), as passed over the wasm boundary.
pub mod spec {
    pub const MID_OFFSET: usize = 0; // 3: mid joint offset in the base's rest frame
    pub const END_OFFSET: usize = 3; // 3: end joint offset in the mid's rest frame
    pub const HINGE_AXIS: usize = 6; // 3: hinge axis in the mid's rest frame
    pub const HINGE_RANGE: usize = 9; // 2: min, max flexion (rad)
    pub const BASE_TWIST: usize = 11; // 2: base twist about its bone (rad)
    pub const END_TWIST: usize = 13; // 2: twist about the end bone (rad): forearm twist / ankle twist
    pub const SWING_AXIS: usize = 15; // 3: first swing axis of the end joint (perpendicular to its bone)
    pub const SWING1: usize = 18; // 2: range about SWING_AXIS (rad)
    pub const SWING2: usize = 20; // 2: range about bone x SWING_AXIS (rad)
    pub const SWIVEL_AXIS: usize = 22; // 3: n0, swivel reference limb axis in the base's parent frame
    pub const SWIVEL_ZERO: usize = 25; // 3: t0, where swivel 0 puts the mid joint when the limb points along n0
    pub const SWIVEL_SIGN: usize = 28; // 1: +1 or -1
    pub const TWIST_AT_MID: usize = 29; // 1: 1 = the end twist is carried by the mid joint (forearm), 0 = by the end (ankle)
    pub const AIM_OFFSET: usize = 30; // 3: rest offset of the bone the end joint aims (toe), zero if none
    pub const BASE_TWIST_REFERENCE: usize = 33; // 4: base rotation (x, y, z, w) the base twist is measured from; all zero = the rest pose
    pub const LEN: usize = 37;
}

/// Flat layout of one limb's input.
pub mod input {
    pub const PARENT_ROTATION: usize = 0; // 4: world rotation of the base's parent (x, y, z, w)
    pub const BASE_POSITION: usize = 4; // 3: world position of the base joint
    pub const TARGET_POSITION: usize = 7; // 3: world end-effector target
    pub const TARGET_ROTATION: usize = 10; // 4: world rotation wanted for the end joint
    pub const SWIVEL: usize = 14; // 1: swivel angle (rad)
    pub const AIM: usize = 15; // 3: world direction to aim the end's aim bone at (zero: use TARGET_ROTATION)
    pub const LEN: usize = 18;
}

/// Flat layout of one limb's output.
pub mod output {
    pub const BASE_ROTATION: usize = 0; // 4: local rotation of the base joint
    pub const MID_ROTATION: usize = 4; // 4: local rotation of the mid joint (hinge, forearm twist)
    pub const END_ROTATION: usize = 8; // 4: local rotation of the end joint
    pub const MID_POSITION: usize = 12; // 3: world position of the mid joint
    pub const END_POSITION: usize = 15; // 3: world position of the end joint
    pub const SWIVEL: usize = 18; // 1: swivel angle of the solved pose (after limits and continuity)
    pub const FLAGS: usize = 19; // 1: flag bits, see `flags`
    pub const LEN: usize = 20;
}

/// State carried between frames by the stateful variant: the last solved mid-joint direction
/// (world, unit, perpendicular to the limb axis) and whether it is set.
pub mod state {
    pub const SIDE: usize = 0;
    pub const VALID: usize = 3;
    pub const LEN: usize = 4;
}

pub mod flags {
    /// The target was beyond the straight (or least-flexed) limb: limb points at it, fully extended.
    pub const TARGET_FAR: u32 = 1;
    /// The target was closer than maximum flexion allows: limb points at it, fully flexed.
    pub const TARGET_NEAR: u32 = 2;
    /// The base twist hit its range; the limb was rotated about its axis to stay inside.
    pub const BASE_TWIST_LIMIT: u32 = 4;
    /// The end twist (forearm pronation/supination or ankle twist) hit its range.
    pub const END_TWIST_LIMIT: u32 = 8;
    /// The end swing (wrist or ankle) hit its range.
    pub const END_SWING_LIMIT: u32 = 16;
    /// The target sat on the base joint; the limb axis fell back to the swivel reference axis.
    pub const AXIS_FALLBACK: u32 = 32;
    /// (inverse only) the pose gave no usable mid-joint direction; swivel reported as 0.
    pub const SWIVEL_UNDEFINED: u32 = 64;
    /// The stateful variant blended the swivel toward the previous frame (near-straight limb).
    pub const CONTINUITY_BLEND: u32 = 128;
}

/// Why a spec or an input was refused. Codes cross the wasm boundary as negative integers.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum SolveError {
    SpecNotFinite = 1,
    MidOffsetZero = 2,
    EndOffsetZero = 3,
    HingeAxisZero = 4,
    HingeDegenerate = 5,
    RangeInverted = 6,
    SwivelReferenceInvalid = 7,
    SwingAxisInvalid = 8,
    TwistReferenceInvalid = 9,
    ParentRotationInvalid = 10,
    BasePositionInvalid = 11,
    TargetPositionInvalid = 12,
    TargetRotationInvalid = 13,
    SwivelInvalid = 14,
    AimInvalid = 15,
    MidPositionInvalid = 16,
    BaseRotationInvalid = 17,
    RootPositionInvalid = 18,
    LocalRotationInvalid = 19,
    BodyInvalid = 20,
    /// Whole-body input: ROOT_FROM_HEAD not 0 or 1, REACH_ASSIST not 0, 1 or 2 (2 without ROOT_FROM_HEAD), or KNEE_SOFTNESS outside [0, MAX_KNEE_SOFTNESS].
    AssemblyInvalid = 21,
    BadArguments = 30,
}

impl SolveError {
    /// Every error, in code order.
    pub const ALL: [SolveError; 22] = [
        SolveError::SpecNotFinite,
        SolveError::MidOffsetZero,
        SolveError::EndOffsetZero,
        SolveError::HingeAxisZero,
        SolveError::HingeDegenerate,
        SolveError::RangeInverted,
        SolveError::SwivelReferenceInvalid,
        SolveError::SwingAxisInvalid,
        SolveError::TwistReferenceInvalid,
        SolveError::ParentRotationInvalid,
        SolveError::BasePositionInvalid,
        SolveError::TargetPositionInvalid,
        SolveError::TargetRotationInvalid,
        SolveError::SwivelInvalid,
        SolveError::AimInvalid,
        SolveError::MidPositionInvalid,
        SolveError::BaseRotationInvalid,
        SolveError::RootPositionInvalid,
        SolveError::LocalRotationInvalid,
        SolveError::BodyInvalid,
        SolveError::AssemblyInvalid,
        SolveError::BadArguments,
    ];

    /// What the error means, naming the input it refers to (the TypeScript wrapper's messages:
    /// src/ik/abi.ts is generated from these).
    pub fn message(self) -> &'static str {
        match self {
            SolveError::SpecNotFinite => "spec has a number that is not finite or beyond 1e6",
            SolveError::MidOffsetZero => "spec.midOffset has zero length",
            SolveError::EndOffsetZero => "spec.endOffset has zero length",
            SolveError::HingeAxisZero => "spec.hingeAxis has zero length",
            SolveError::HingeDegenerate => "spec.hingeAxis is parallel to the end segment, so the hinge cannot bend the limb",
            SolveError::RangeInverted => "spec has a range with min > max, a range outside [-pi, pi], or a hinge range that misses the flexion side",
            SolveError::SwivelReferenceInvalid => "spec swivel reference is invalid (zero n0, t0 parallel to n0, or sign not +1/-1)",
            SolveError::SwingAxisInvalid => "spec.swingAxis is zero or parallel to the end segment",
            SolveError::TwistReferenceInvalid => "spec.baseTwistReference is neither all zero (the rest pose) nor a unit quaternion",
            SolveError::ParentRotationInvalid => "input.parentRotation is not a finite unit quaternion",
            SolveError::BasePositionInvalid => "input.basePosition is not finite or beyond 1e6 m",
            SolveError::TargetPositionInvalid => "input.targetPosition is not finite or beyond 1e6 m",
            SolveError::TargetRotationInvalid => "input.targetRotation is not a finite unit quaternion",
            SolveError::SwivelInvalid => "input.swivel is not finite or beyond 1e6 rad",
            SolveError::AimInvalid => "input.aim is not finite or beyond 1e6",
            SolveError::MidPositionInvalid => "input.midPosition is not finite or beyond 1e6 m",
            SolveError::BaseRotationInvalid => "input.baseRotation is not a finite unit quaternion",
            SolveError::RootPositionInvalid => "input.rootPosition is not finite or beyond 1e6 m",
            SolveError::LocalRotationInvalid => "a local rotation is not a finite unit quaternion",
            SolveError::BodyInvalid => "body offsets are not finite or give a degenerate limb",
            SolveError::AssemblyInvalid => "body input: rootFromHead is not 0 or 1, reachAssist is not 0, 1 or 2 (2 needs rootFromHead), or kneeSoftness is outside [0, 0.2] m",
            SolveError::BadArguments => "bad arguments (unknown slot, no body set, a buffer outside the module memory, or output overlapping input)",
        }
    }

    pub fn code(self) -> i32 {
        -(self as i32)
    }
}

/// Bend (degrees past the least-flexed angle) below which the stateful variant keeps the base
/// twist of the previous frame, and above which it follows the swivel input alone.
pub const CONTINUITY_FULL_DEG: f64 = 8.0;
pub const CONTINUITY_NONE_DEG: f64 = 25.0;

/// A limb spec, validated, with everything the solve needs precomputed.
#[derive(Clone, Copy, Debug)]
pub struct Limb {
    pub(crate) o1: DVec3,
    pub(crate) o2: DVec3,
    pub(crate) o1n: DVec3,
    pub(crate) o2n: DVec3,
    pub(crate) hinge: DVec3,
    pub(crate) l1: f64,
    pub(crate) l2: f64,
    // |o1 + R(hinge, theta) o2|^2 = a + r cos(theta - theta0)
    pub(crate) a: f64,
    pub(crate) r: f64,
    pub(crate) r_inv: f64,
    pub(crate) theta0: f64,
    pub(crate) half0: (f64, f64), // (cos, sin) of theta0 / 2
    pub(crate) theta_lo: f64,
    pub(crate) theta_hi: f64,
    pub(crate) k_min: f64, // cos(theta_hi - theta0)
    pub(crate) k_max: f64, // cos(theta_lo - theta0)
    pub(crate) d_min: f64,
    pub(crate) d_max: f64,
    pub(crate) base_twist: [f64; 2],
    pub(crate) base_twist_half: [(f64, f64); 2],
    // The base twist is that of `base * twist_ref_inv` about `twist_axis` (= reference * o1n):
    // the swing-twist split taken from the reference orientation instead of the rest pose.
    pub(crate) twist_ref_inv: DQuat,
    pub(crate) twist_axis: DVec3,
    pub(crate) end_twist: [f64; 2],
    pub(crate) end_twist_half: [(f64, f64); 2],
    pub(crate) swing_f: DVec3,
    pub(crate) swing_g: DVec3,
    pub(crate) swing1: [f64; 2],
    pub(crate) swing2: [f64; 2],
    // sin(bound / 2): the swing is limited through its quaternion components (see `joint_angles`)
    pub(crate) swing1_sin: [f64; 2],
    pub(crate) swing2_sin: [f64; 2],
    pub(crate) n0: DVec3,
    pub(crate) t0: DVec3,
    pub(crate) sign: f64,
    pub(crate) twist_at_mid: bool,
    pub(crate) aim: DVec3,           // unit, or zero
    pub(crate) straight_side: DVec3, // rest-frame side of the mid joint as the limb leaves its least-flexed pose
    pub(crate) planar: Option<Planar>,
    pub(crate) raw: [f64; spec::LEN],
}

/// Constants of the fast path for a hinge perpendicular to both segments (every anatomical
/// limb of the body model): the limb triangle stays in the plane normal to the hinge, so the rest
/// frame of the limb is a rotation of a fixed frame about the hinge by the base angle alpha, and
/// the base rotation is a product of quaternions with no matrix and no frame to orthonormalise.
#[derive(Clone, Copy, Debug)]
pub(crate) struct Planar {
    /// Rotation taking (x, y, z) to the swivel frame (n0, t0, n0 x t0).
    pub(crate) swivel_frame: DQuat,
    /// Inverse of the rotation taking (x, y, z) to the rest limb frame (o1, side, o1 x side) at alpha = 0.
    pub(crate) rest_frame_inv: DQuat,
}

/// The first stage of a solve (see `Limb::place`).
#[derive(Clone, Copy)]
struct Placement {
    base_q: DQuat,
    hinge_q: DQuat,
    base_world: DQuat,
    hinge_world: DQuat,
    phi: f64,
    flags: u32,
}

/// What one limb solve produces.
#[derive(Clone, Copy, Debug)]
pub struct LimbPose {
    pub base_rotation: DQuat,
    pub mid_rotation: DQuat,
    pub end_rotation: DQuat,
    pub mid_position: DVec3,
    pub end_position: DVec3,
    pub swivel: f64,
    pub flags: u32,
}

/// One limb's input.
#[derive(Clone, Copy, Debug)]
pub struct LimbInput {
    pub parent_rotation: DQuat,
    pub base_position: DVec3,
    pub target_position: DVec3,
    pub target_rotation: DQuat,
    pub swivel: f64,
    /// Aim direction for the end's aim bone (leg: toe), or zero to use `target_rotation`.
    pub aim: DVec3,
}

fn v3(s: &[f64], i: usize) -> DVec3 {
    DVec3::new(s[i], s[i + 1], s[i + 2])
}
fn half_angles(r: [f64; 2]) -> [(f64, f64); 2] {
    let (s0, c0) = (0.5 * r[0]).sin_cos();
    let (s1, c1) = (0.5 * r[1]).sin_cos();
    [(c0, s0), (c1, s1)]
}
fn ordered(r: [f64; 2]) -> bool {
    r[0] <= r[1] && r[0] >= -std::f64::consts::PI && r[1] <= std::f64::consts::PI
}

/// How far (in sine-of-half-angle units, about 2e-12 rad) a twist or swing may pass a range bound
/// before it counts as outside: a pose the solver itself clamped to a bound must solve again
/// without a limit flag, whatever the rounding.
pub(crate) const LIMIT_TOLERANCE: f64 = 1e-12;

/// `x` limited to [r[0], r[1]] (r ordered, checked when the spec was set): no panic path, unlike
/// `f64::clamp`.
#[inline]
fn clamp_to(x: f64, r: [f64; 2]) -> f64 {
    if x < r[0] {
        r[0]
    } else if x > r[1] {
        r[1]
    } else {
        x
    }
}

/// Largest magnitude accepted for a position coordinate (metres) and a swivel (radians): larger
/// input is refused as absurd, which also keeps every difference and square in range.
pub const MAX_MAGNITUDE: f64 = 1e6;
/// Aim directions shorter than this count as "no aim".
pub const MIN_AIM: f64 = 1e-9;

/// Whether three numbers are a position the solver accepts (finite, within MAX_MAGNITUDE).
#[inline]
pub fn is_position(x: f64, y: f64, z: f64) -> bool {
    // NaN fails every comparison.
    x.abs() <= MAX_MAGNITUDE && y.abs() <= MAX_MAGNITUDE && z.abs() <= MAX_MAGNITUDE
}

/// Whether a swivel angle is accepted (finite, within MAX_MAGNITUDE).
#[inline]
pub fn is_swivel(phi: f64) -> bool {
    phi.abs() <= MAX_MAGNITUDE
}

/// Whether four numbers are a finite quaternion of unit length (within 1e-3).
#[inline]
pub fn is_unit_quat(x: f64, y: f64, z: f64, w: f64) -> bool {
    let n2 = x * x + y * y + z * z + w * w;
    // n2.is_finite() also rejects any NaN or infinite component.
    n2.is_finite() && n2 >= 0.999 * 0.999 && n2 <= 1.001 * 1.001
}

/// A checked quaternion (see `is_unit_quat`) scaled to unit length.
#[inline]
pub fn normalized_quat(x: f64, y: f64, z: f64, w: f64) -> DQuat {
    let q = DQuat::from_xyzw(x, y, z, w);
    let n2 = q.length_squared();
    if (n2 - 1.0).abs() > 1e-15 {
        q * n2.sqrt().recip()
    } else {
        q
    }
}

/// A unit quaternion from input, or None when it is not finite or not of unit length.
pub fn unit_quat(x: f64, y: f64, z: f64, w: f64) -> Option<DQuat> {
    is_unit_quat(x, y, z, w).then(|| normalized_quat(x, y, z, w))
}

/// Twist of `q` (canonical, w >= 0) about `axis` lies in the range whose half-angle cos/sin are
/// `h`; tested without trigonometry (twist/2 = atan2(y, w) is monotonic for w >= 0).
#[inline]
fn twist_in_range(q: DQuat, axis: DVec3, h: &[(f64, f64); 2]) -> bool {
    let q = canonical(q);
    let y = q.x * axis.x + q.y * axis.y + q.z * axis.z;
    let w = q.w;
    y * h[0].0 - w * h[0].1 >= -LIMIT_TOLERANCE && y * h[1].0 - w * h[1].1 <= LIMIT_TOLERANCE
}

/// Rotation about the unit `n` (pre-multiplied) that gives `q` the twist whose half-angle cos and
/// sin are `h` about `axis`, as (cos, sin) of half its angle with cos >= 0. Closed form:
/// twist/2 = atan2(Y, X) with X, Y linear in (cos, sin) of the rotation's half angle.
fn rotation_for_twist(q: DQuat, n: DVec3, axis: DVec3, h: (f64, f64)) -> Option<(f64, f64)> {
    let qv = DVec3::new(q.x, q.y, q.z);
    let y0 = qv.dot(axis);
    let y1 = q.w * n.dot(axis) + n.cross(qv).dot(axis);
    let x0 = q.w;
    let x1 = -n.dot(qv);
    let (ch, sh) = h;
    let alpha = sh * x0 - ch * y0;
    let beta = sh * x1 - ch * y1;
    let len = alpha.hypot(beta);
    if len < 1e-14 {
        return None;
    }
    // c * alpha + s * beta = 0
    let (c, s) = (beta / len, -alpha / len);
    Some(if c < 0.0 { (-c, -s) } else { (c, s) })
}

impl Limb {
    /// Validate and prepare a flat spec.
    pub fn new(raw: &[f64; spec::LEN]) -> Result<Limb, SolveError> {
        if raw.iter().any(|x| !(x.abs() <= MAX_MAGNITUDE)) {
            return Err(SolveError::SpecNotFinite);
        }
        let o1 = v3(raw, spec::MID_OFFSET);
        let o2 = v3(raw, spec::END_OFFSET);
        let hinge = v3(raw, spec::HINGE_AXIS);
        let (l1, l2) = (o1.length(), o2.length());
        if l1 < 1e-6 {
            return Err(SolveError::MidOffsetZero);
        }
        if l2 < 1e-6 {
            return Err(SolveError::EndOffsetZero);
        }
        if hinge.length() < 1e-9 {
            return Err(SolveError::HingeAxisZero);
        }
        let hinge = hinge.normalize();
        let range = |i: usize| [raw[i], raw[i + 1]];
        let (hinge_range, base_twist, end_twist, swing1, swing2) = (
            range(spec::HINGE_RANGE),
            range(spec::BASE_TWIST),
            range(spec::END_TWIST),
            range(spec::SWING1),
            range(spec::SWING2),
        );
        if !(hinge_range[0] <= hinge_range[1])
            || ![base_twist, end_twist, swing1, swing2]
                .iter()
                .all(|r| ordered(*r))
        {
            return Err(SolveError::RangeInverted);
        }
        let p = hinge * o2.dot(hinge);
        let q = o2 - p;
        let w0 = o1 + p;
        let a = w0.length_squared() + q.length_squared();
        let b = 2.0 * w0.dot(q);
        let c = 2.0 * w0.dot(hinge.cross(q));
        let r = b.hypot(c);
        if r < 1e-6 * l1 * l2 {
            return Err(SolveError::HingeDegenerate);
        }
        let theta0 = c.atan2(b);
        let theta_lo = hinge_range[0].max(theta0);
        let theta_hi = hinge_range[1].min(theta0 + std::f64::consts::PI);
        if theta_lo > theta_hi {
            return Err(SolveError::RangeInverted);
        }
        let k_max = (theta_lo - theta0).cos();
        let k_min = (theta_hi - theta0).cos();
        let d_max = (a + r * k_max).max(0.0).sqrt();
        let d_min = (a + r * k_min).max(0.0).sqrt();
        let o2n = o2 / l2;
        let swing_axis = v3(raw, spec::SWING_AXIS);
        let swing_f = perpendicular(swing_axis, o2n);
        if swing_f.length() < 1e-6 {
            return Err(SolveError::SwingAxisInvalid);
        }
        let swing_f = swing_f.normalize();
        let swing_g = o2n.cross(swing_f);
        let n0 = v3(raw, spec::SWIVEL_AXIS);
        let t0 = v3(raw, spec::SWIVEL_ZERO);
        let sign = raw[spec::SWIVEL_SIGN];
        if n0.length() < 1e-9 || (sign != 1.0 && sign != -1.0) {
            return Err(SolveError::SwivelReferenceInvalid);
        }
        let n0 = n0.normalize();
        let t0 = perpendicular(t0, n0);
        if t0.length() < 1e-6 {
            return Err(SolveError::SwivelReferenceInvalid);
        }
        let tr = &raw[spec::BASE_TWIST_REFERENCE..spec::BASE_TWIST_REFERENCE + 4];
        let twist_ref = if tr.iter().all(|x| *x == 0.0) {
            DQuat::IDENTITY
        } else {
            unit_quat(tr[0], tr[1], tr[2], tr[3]).ok_or(SolveError::TwistReferenceInvalid)?
        };
        let aim = v3(raw, spec::AIM_OFFSET);
        let aim = if aim.length() > 1e-9 {
            aim.normalize()
        } else {
            DVec3::ZERO
        };
        let (s0, c0) = (0.5 * theta0).sin_cos();
        let bent = o1 + DQuat::from_axis_angle(hinge, theta_lo + 1e-4) * o2;
        let straight_side = perpendicular(o1, bent.normalize());
        if straight_side.length() < 1e-12 * l1 {
            return Err(SolveError::HingeDegenerate);
        }
        let straight_side = straight_side.normalize();
        let o1n = o1 / l1;
        let planar = if hinge.dot(o1n).abs() < 1e-12 && hinge.dot(o2n).abs() < 1e-12 {
            // The sense of the rotation about the hinge that takes the upper segment toward the
            // limb axis as the limb flexes.
            let sign = if o1n.cross(bent).dot(hinge) >= 0.0 {
                1.0
            } else {
                -1.0
            };
            let side0 = -sign * hinge.cross(o1n);
            let t0u = t0.normalize();
            Some(Planar {
                swivel_frame: frame_to_frame(DVec3::X, DVec3::Y, n0, t0u),
                rest_frame_inv: frame_to_frame(DVec3::X, DVec3::Y, o1n, side0).conjugate(),
            })
        } else {
            None
        };
        Ok(Limb {
            o1,
            o2,
            o1n,
            o2n,
            hinge,
            l1,
            l2,
            a,
            r,
            r_inv: 1.0 / r,
            theta0,
            half0: (c0, s0),
            theta_lo,
            theta_hi,
            k_min,
            k_max,
            d_min,
            d_max,
            base_twist,
            base_twist_half: half_angles(base_twist),
            twist_ref_inv: twist_ref.conjugate(),
            twist_axis: (twist_ref * o1n).normalize(),
            end_twist,
            end_twist_half: half_angles(end_twist),
            swing_f,
            swing_g,
            swing1,
            swing2,
            swing1_sin: [(0.5 * swing1[0]).sin(), (0.5 * swing1[1]).sin()],
            swing2_sin: [(0.5 * swing2[0]).sin(), (0.5 * swing2[1]).sin()],
            n0,
            t0: t0.normalize(),
            sign,
            twist_at_mid: raw[spec::TWIST_AT_MID] != 0.0,
            aim,
            straight_side,
            planar,
            raw: *raw,
        })
    }

    pub fn raw(&self) -> &[f64; spec::LEN] {
        &self.raw
    }
    /// The base segment's rest direction (unit, in the base's rest frame).
    pub fn rest_axis(&self) -> DVec3 {
        self.o1n
    }
    /// Reachable distances from base to end within the hinge range: [min, max].
    pub fn reach(&self) -> (f64, f64) {
        (self.d_min, self.d_max)
    }
    pub fn hinge_range(&self) -> (f64, f64) {
        (self.theta_lo, self.theta_hi)
    }

    /// Swivel reference frame (u, v) for the unit limb axis `n`, all in the base's parent frame:
    /// (n0, t0) carried to `n` by the shortest rotation (continuous except at n = -n0).
    #[inline]
    fn reference(&self, n: DVec3) -> (DVec3, DVec3) {
        let c = self.n0.cross(n);
        let dot = self.n0.dot(n);
        let u = if dot > -1.0 + 1e-9 {
            let ct = c.cross(self.t0);
            self.t0 + ct + c.cross(ct) / (1.0 + dot)
        } else {
            -self.t0
        };
        let u = perpendicular(u, n).normalize();
        (u, n.cross(u) * self.sign)
    }

    /// Hinge flexion for cos(theta - theta0) = k (k already clamped), as a quaternion, plus theta.
    #[inline]
    fn hinge_rotation(&self, k: f64) -> DQuat {
        // k is clamped to [k_min, k_max], inside [-1, 1].
        let cx = (0.5 * (1.0 + k)).sqrt();
        let sx = (0.5 * (1.0 - k)).sqrt();
        let (c0, s0) = self.half0;
        let c = c0 * cx - s0 * sx;
        let s = s0 * cx + c0 * sx;
        DQuat::from_xyzw(self.hinge.x * s, self.hinge.y * s, self.hinge.z * s, c)
    }

    /// The mid joint's side of the limb axis in the base's rest frame, for limb direction `wn`.
    #[inline]
    fn rest_side(&self, wn: DVec3) -> DVec3 {
        // A straight limb has no side; the tiny bias toward the side it takes when it starts to
        // bend keeps the direction defined there and changes nothing measurable elsewhere.
        perpendicular(self.o1 + self.straight_side * (1e-9 * self.l1), wn).normalize()
    }

    /// Base rotation mapping the rest limb frame (limb direction, mid-joint side) onto the world one
    /// (n, u cos(phi) + v sin(phi)): any hinge axis.
    fn base_rotation_general(&self, n: DVec3, hinge_q: DQuat, phi: f64) -> DQuat {
        let w = self.o1 + hinge_q * self.o2;
        // A limb folded onto itself (equal segments, full flexion) has no direction: any one
        // perpendicular to the upper segment will do.
        let wn = if w.length_squared() > 1e-24 * self.l1 * self.l1 {
            w.normalize()
        } else {
            self.o1n.any_orthonormal_vector()
        };
        let side = self.rest_side(wn);
        let (u, v) = self.reference(n);
        let (sp, cp) = libm::sincos(phi);
        frame_to_frame(wn, side, n, u * cp + v * sp)
    }

    /// The same for a planar limb, as a product of quaternions: the swivel frame carried to n
    /// (shortest arc from n0), turned by the swivel about n, times the inverse rest frame turned by
    /// the base angle alpha about the hinge. Same result as the general path to rounding.
    #[inline]
    fn base_rotation_planar(&self, p: &Planar, n: DVec3, d: f64, phi: f64) -> DQuat {
        let cos_alpha = ((self.l1 * self.l1 - self.l2 * self.l2 + d * d) / (2.0 * self.l1 * d))
            .clamp(-1.0, 1.0);
        let cz = (0.5 * (1.0 + cos_alpha)).sqrt();
        let sz = (0.5 * (1.0 - cos_alpha)).sqrt();
        // Shortest arc n0 -> n: (n0 x n, 1 + n0.n) has length sqrt(2 (1 + n0.n)).
        let c = self.n0.cross(n);
        let w = 1.0 + self.n0.dot(n);
        let arc = DQuat::from_xyzw(c.x, c.y, c.z, w) * (0.5 / w).sqrt();
        let (sx, cx) = libm::sincos(0.5 * self.sign * phi);
        // spin about x by the swivel, then about z by alpha (the rest frame's hinge axis is -sign z).
        let spin_turn = DQuat::from_xyzw(sx * cz, -sx * sz, cx * sz, cx * cz);
        arc * (p.swivel_frame * spin_turn) * p.rest_frame_inv
    }

    /// Solve the limb. `state` (stateful variant) keeps the twist of a near-straight limb
    /// continuous with the previous frame and is updated with this frame's result.
    pub fn solve(&self, inp: &LimbInput, mut state: Option<&mut [f64; state::LEN]>) -> LimbPose {
        let g = self.place(inp, state.as_deref_mut());
        self.finish(&g, inp, state)
    }

    /// Two independent stateless solves, interleaved stage by stage so that the processor can
    /// overlap their long chains of dependent operations (square roots, divisions). Same results
    /// as two `solve` calls, bit for bit.
    #[inline]
    pub fn solve_pair(a: (&Limb, &LimbInput), b: (&Limb, &LimbInput)) -> (LimbPose, LimbPose) {
        let ga = a.0.place(a.1, None);
        let gb = b.0.place(b.1, None);
        (a.0.finish(&ga, a.1, None), b.0.finish(&gb, b.1, None))
    }

    /// First stage: the limb's placement (hinge flexion and base rotation, all limits on them).
    #[inline(always)]
    fn place(&self, inp: &LimbInput, state: Option<&mut [f64; state::LEN]>) -> Placement {
        let rp = inp.parent_rotation;
        let rp_inv = rp.conjugate();
        let local = rp_inv * (inp.target_position - inp.base_position);
        let dist2 = local.length_squared();
        let dist = dist2.sqrt();
        let mut flags = 0u32;
        let n = if dist > 1e-9 * self.l1 {
            local * dist.recip()
        } else {
            flags |= flags::AXIS_FALLBACK;
            self.n0
        };
        let mut k = (dist2 - self.a) * self.r_inv;
        let mut d = dist;
        if k > self.k_max {
            k = self.k_max;
            d = self.d_max;
            flags |= flags::TARGET_FAR;
        } else if k < self.k_min {
            k = self.k_min;
            d = self.d_min;
            flags |= flags::TARGET_NEAR;
        }
        let hinge_q = self.hinge_rotation(k);

        let mut phi = inp.swivel;
        if let Some(st) = state {
            if st[state::VALID] != 0.0 {
                let prev = perpendicular(rp_inv * v3(st, state::SIDE), n);
                if prev.length_squared() > 1e-12 {
                    let bend = k.clamp(-1.0, 1.0).acos() + self.theta0 - self.theta_lo;
                    let wgt = falloff(bend.to_degrees(), CONTINUITY_FULL_DEG, CONTINUITY_NONE_DEG);
                    if wgt > 0.0 {
                        let (u, v) = self.reference(n);
                        let phi_prev = prev.dot(v).atan2(prev.dot(u));
                        phi += wgt * wrap_angle(phi_prev - phi);
                        flags |= flags::CONTINUITY_BLEND;
                    }
                }
            }
        }
        let mut base_q = match self.planar {
            Some(p) if d > 1e-9 * self.l1 && 1.0 + self.n0.dot(n) > 1e-6 => {
                self.base_rotation_planar(&p, n, d, phi)
            }
            _ => self.base_rotation_general(n, hinge_q, phi),
        };

        let twisted = base_q * self.twist_ref_inv;
        if !twist_in_range(twisted, self.twist_axis, &self.base_twist_half) {
            // A rotation about the limb axis (pre-multiplied) turns `twisted` as it turns `base_q`.
            let lo = rotation_for_twist(twisted, n, self.twist_axis, self.base_twist_half[0]);
            let hi = rotation_for_twist(twisted, n, self.twist_axis, self.base_twist_half[1]);
            // The smaller rotation has the larger cos(half angle).
            let r = match (lo, hi) {
                (Some(a), Some(b)) => Some(if a.0 >= b.0 { a } else { b }),
                (a, b) => a.or(b),
            };
            // No rotation about the limb axis changes the twist (a degenerate pose): the twist
            // stays, flagged, since moving it would move the end off the target.
            if let Some((c, s)) = r {
                base_q = (DQuat::from_xyzw(n.x * s, n.y * s, n.z * s, c) * base_q).normalize();
                phi += self.sign * 2.0 * s.atan2(c);
            }
            flags |= flags::BASE_TWIST_LIMIT;
        }

        let base_world = rp * base_q;
        Placement {
            base_q,
            hinge_q,
            base_world,
            hinge_world: base_world * hinge_q,
            phi,
            flags,
        }
    }

    /// Second stage: the end joint and the positions.
    #[inline(always)]
    fn finish(
        &self,
        g: &Placement,
        inp: &LimbInput,
        state: Option<&mut [f64; state::LEN]>,
    ) -> LimbPose {
        let Placement {
            base_q,
            hinge_q,
            base_world,
            hinge_world,
            phi,
            mut flags,
        } = *g;
        // The end joint: wanted rotation relative to the hinge frame, split into the twist about
        // the end bone and the swing (perpendicular to it).
        let q_rel = if self.aim != DVec3::ZERO && inp.aim.length_squared() > MIN_AIM * MIN_AIM {
            DQuat::from_rotation_arc(self.aim, (hinge_world.conjugate() * inp.aim).normalize())
        } else {
            hinge_world.conjugate() * inp.target_rotation
        };
        let q_rel = canonical(q_rel);
        let ty = q_rel.x * self.o2n.x + q_rel.y * self.o2n.y + q_rel.z * self.o2n.z;
        let twist_q = if ty.abs() < 1e-300 && q_rel.w.abs() < 1e-300 {
            DQuat::IDENTITY
        } else {
            DQuat::from_xyzw(self.o2n.x * ty, self.o2n.y * ty, self.o2n.z * ty, q_rel.w).normalize()
        };
        let swing_q = twist_q.conjugate() * q_rel;
        let twist_q = if twist_in_range(twist_q, self.o2n, &self.end_twist_half) {
            twist_q
        } else {
            // Out of range: the bound nearer along the circle.
            let t = twist_angle(twist_q, self.o2n);
            let near_lo =
                wrap_angle(t - self.end_twist[0]).abs() < wrap_angle(t - self.end_twist[1]).abs();
            let (c, s) = self.end_twist_half[if near_lo { 0 } else { 1 }];
            flags |= flags::END_TWIST_LIMIT;
            DQuat::from_xyzw(self.o2n.x * s, self.o2n.y * s, self.o2n.z * s, c)
        };
        // Swing limits act on the swing quaternion's components along the two swing axes.
        let sv = DVec3::new(swing_q.x, swing_q.y, swing_q.z);
        let (sf, sg) = (sv.dot(self.swing_f), sv.dot(self.swing_g));
        let inside =
            |x: f64, r: [f64; 2]| x >= r[0] - LIMIT_TOLERANCE && x <= r[1] + LIMIT_TOLERANCE;
        let swing_q = if !(inside(sf, self.swing1_sin) && inside(sg, self.swing2_sin)) {
            let (cf, cg) = (clamp_to(sf, self.swing1_sin), clamp_to(sg, self.swing2_sin));
            flags |= flags::END_SWING_LIMIT;
            let v = self.swing_f * cf + self.swing_g * cg;
            let w2 = 1.0 - cf * cf - cg * cg;
            DQuat::from_xyzw(v.x, v.y, v.z, if w2 > 0.0 { w2.sqrt() } else { 0.0 })
        } else {
            swing_q
        };
        let (mid_q, end_q) = if self.twist_at_mid {
            (hinge_q * twist_q, swing_q)
        } else {
            (hinge_q, twist_q * swing_q)
        };

        let mid_position = inp.base_position + base_world * self.o1;
        let end_position = mid_position + hinge_world * self.o2;
        if let Some(st) = state {
            let s = base_world * self.rest_side((self.o1 + hinge_q * self.o2).normalize());
            st[0] = s.x;
            st[1] = s.y;
            st[2] = s.z;
            st[state::VALID] = 1.0;
        }
        LimbPose {
            base_rotation: canonical(base_q),
            mid_rotation: canonical(mid_q),
            end_rotation: canonical(end_q),
            mid_position,
            end_position,
            swivel: wrap_angle(phi),
            flags,
        }
    }

    /// The swivel angle of a limb pose (the inverse of `solve`): from world base, mid and end
    /// positions and, when given, the base joint's world rotation (used near a straight limb,
    /// where the positions alone do not define the swivel). Returns (swivel, flags).
    pub fn swivel_from_pose(
        &self,
        parent_rotation: DQuat,
        base: DVec3,
        mid: DVec3,
        end: DVec3,
        base_rotation: Option<DQuat>,
    ) -> (f64, u32) {
        let rp_inv = parent_rotation.conjugate();
        let local = rp_inv * (end - base);
        let dist = local.length();
        let mut flags = 0;
        let n = if dist > 1e-9 * self.l1 {
            local / dist
        } else {
            flags |= flags::AXIS_FALLBACK;
            self.n0
        };
        let (u, v) = self.reference(n);
        let upper = mid - base;
        let lower = end - mid;
        let kp = perpendicular(rp_inv * upper, n);
        let kdir = match base_rotation {
            Some(qb) => {
                let k = ((dist * dist - self.a) / self.r).clamp(self.k_min, self.k_max);
                let wn = (self.o1 + self.hinge_rotation(k) * self.o2).normalize();
                let kr = perpendicular((rp_inv * qb) * self.rest_side(wn), n);
                let (l1, l2) = (upper.length(), lower.length());
                let bend = if l1 > 0.0 && l2 > 0.0 {
                    (upper.dot(lower) / (l1 * l2)).clamp(-1.0, 1.0).acos()
                } else {
                    0.0
                };
                let wgt = falloff(bend.to_degrees(), CONTINUITY_FULL_DEG, CONTINUITY_NONE_DEG);
                let kp_n = if kp.length_squared() > 1e-24 {
                    kp.normalize()
                } else {
                    DVec3::ZERO
                };
                let kr_n = if kr.length_squared() > 1e-24 {
                    kr.normalize()
                } else {
                    DVec3::ZERO
                };
                kp_n * (1.0 - wgt) + kr_n * wgt
            }
            None => kp,
        };
        if kdir.length_squared() < 1e-24 {
            return (0.0, flags | flags::SWIVEL_UNDEFINED);
        }
        (kdir.dot(v).atan2(kdir.dot(u)), flags)
    }

    /// Local rotations (base, mid, end) from degrees of freedom [base twist, hinge flexion, end
    /// twist, swing1, swing2] (radians, as `joint_angles` returns them) and the base joint's swing
    /// (a rotation about an axis perpendicular to the upper segment, which moves the limb about).
    /// The inverse of `joint_angles` for angles inside the ranges. With a twist reference (the
    /// hips) the base is `base_swing` turned about its bone until its twist from the reference is
    /// the given one.
    pub fn rotations_from_angles(
        &self,
        base_swing: DQuat,
        angles: [f64; 5],
    ) -> (DQuat, DQuat, DQuat) {
        let [base_twist, flex, end_twist, swing1, swing2] = angles;
        // Post-multiplying by a twist about the bone adds to the twist from the reference.
        let had = twist_angle(base_swing * self.twist_ref_inv, self.twist_axis);
        let base = base_swing * DQuat::from_axis_angle(self.o1n, base_twist - had);
        let hinge = DQuat::from_axis_angle(self.hinge, flex);
        let twist = DQuat::from_axis_angle(self.o2n, end_twist);
        let v = self.swing_f * (0.5 * swing1).sin() + self.swing_g * (0.5 * swing2).sin();
        let swing = DQuat::from_xyzw(v.x, v.y, v.z, (1.0 - v.length_squared()).max(0.0).sqrt());
        if self.twist_at_mid {
            (base, hinge * twist, swing)
        } else {
            (base, hinge, twist * swing)
        }
    }

    /// Decompose local rotations into the limb's degrees of freedom (radians):
    /// [base twist, hinge flexion, end twist, swing1, swing2]. Twists are swing-twist angles about
    /// the bones; swing1 and swing2 are 2 asin of the swing quaternion's components along the two
    /// swing axes (the exact angle for a swing about one axis). Used by tests and the converter.
    pub fn joint_angles(&self, base: DQuat, mid: DQuat, end: DQuat) -> [f64; 5] {
        let base_twist = twist_angle(base * self.twist_ref_inv, self.twist_axis);
        // mid = hinge(theta) * twist(tau): the hinge alone moves the end bone, so theta is the angle
        // about the hinge axis from the rest end bone to the rotated one; tau is what remains.
        let p0 = perpendicular(self.o2n, self.hinge);
        let p1 = perpendicular(mid * self.o2n, self.hinge);
        let flex = self.hinge.dot(p0.cross(p1)).atan2(p0.dot(p1));
        let rest = DQuat::from_axis_angle(self.hinge, -flex) * mid;
        let (end_twist, swing) = if self.twist_at_mid {
            (twist_angle(rest, self.o2n), end)
        } else {
            let t = twist_angle(end, self.o2n);
            (t, DQuat::from_axis_angle(self.o2n, -t) * end)
        };
        let sv = {
            let q = canonical(swing);
            DVec3::new(q.x, q.y, q.z)
        };
        let swing_angle = |axis: DVec3| 2.0 * sv.dot(axis).clamp(-1.0, 1.0).asin();
        [
            base_twist,
            flex,
            end_twist,
            swing_angle(self.swing_f),
            swing_angle(self.swing_g),
        ]
    }

    /// Ranges matching `joint_angles`: [base twist, hinge, end twist, swing1, swing2].
    pub fn ranges(&self) -> [[f64; 2]; 5] {
        [
            self.base_twist,
            [self.theta_lo, self.theta_hi],
            self.end_twist,
            self.swing1,
            self.swing2,
        ]
    }
}
