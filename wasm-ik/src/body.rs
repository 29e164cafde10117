//! The body model: the 22 SMPL body joints, the default adult rest pose (T-pose, y up, facing
//! +z, metres) and each joint's degrees of freedom and range of motion.
//!
//! This is the Rust copy of the one table kept in each language (TypeScript `src/body/`,
//! Python `training/manikin_train/body.py`); `tests/vectors/body.json` holds the same numbers and
//! every language's tests compare against it. Provenance and citations: `docs/body-model.md`.

use glam::DVec3;

pub const JOINT_COUNT: usize = 22;

/// Joint names in SMPL order.
pub const JOINT_NAMES: [&str; JOINT_COUNT] = [
    "pelvis",
    "left_hip",
    "right_hip",
    "spine1",
    "left_knee",
    "right_knee",
    "spine2",
    "left_ankle",
    "right_ankle",
    "spine3",
    "left_foot",
    "right_foot",
    "neck",
    "left_collar",
    "right_collar",
    "head",
    "left_shoulder",
    "right_shoulder",
    "left_elbow",
    "right_elbow",
    "left_wrist",
    "right_wrist",
];

/// Parent of each joint (-1 for the root).
pub const PARENTS: [i32; JOINT_COUNT] = [
    -1, 0, 0, 0, 1, 2, 3, 4, 5, 6, 7, 8, 9, 9, 9, 12, 13, 14, 16, 17, 18, 19,
];

/// Named joint indices, so no code spells a bare joint number.
pub mod joint {
    pub const PELVIS: usize = 0;
    pub const LEFT_HIP: usize = 1;
    pub const RIGHT_HIP: usize = 2;
    pub const SPINE1: usize = 3;
    pub const LEFT_KNEE: usize = 4;
    pub const RIGHT_KNEE: usize = 5;
    pub const SPINE2: usize = 6;
    pub const LEFT_ANKLE: usize = 7;
    pub const RIGHT_ANKLE: usize = 8;
    pub const SPINE3: usize = 9;
    pub const LEFT_FOOT: usize = 10;
    pub const RIGHT_FOOT: usize = 11;
    pub const NECK: usize = 12;
    pub const LEFT_COLLAR: usize = 13;
    pub const RIGHT_COLLAR: usize = 14;
    pub const HEAD: usize = 15;
    pub const LEFT_SHOULDER: usize = 16;
    pub const RIGHT_SHOULDER: usize = 17;
    pub const LEFT_ELBOW: usize = 18;
    pub const RIGHT_ELBOW: usize = 19;
    pub const LEFT_WRIST: usize = 20;
    pub const RIGHT_WRIST: usize = 21;
}

/// The four limbs in solver order, each (base, mid, end) joint.
pub const LIMB_NAMES: [&str; 4] = ["left_arm", "right_arm", "left_leg", "right_leg"];
pub const LIMB_JOINTS: [[usize; 3]; 4] = [
    [joint::LEFT_SHOULDER, joint::LEFT_ELBOW, joint::LEFT_WRIST],
    [
        joint::RIGHT_SHOULDER,
        joint::RIGHT_ELBOW,
        joint::RIGHT_WRIST,
    ],
    [joint::LEFT_HIP, joint::LEFT_KNEE, joint::LEFT_ANKLE],
    [joint::RIGHT_HIP, joint::RIGHT_KNEE, joint::RIGHT_ANKLE],
];

/// Default adult body: rest offsets of each joint from its parent, in metres, in the parent's
/// rest frame (all rest rotations are identity, so that is the world frame of the T-pose).
/// Read off the CC0 MakeHuman "game_engine" rig (mpfb2 `rig.game_engine.json`), converted from
/// Blender's z-up frame, arms straightened into a T-pose and legs straight down.
pub const DEFAULT_OFFSETS: [[f64; 3]; JOINT_COUNT] = [
    [0.0, 0.0, 0.0],
    [0.1014, -0.0081, -0.0083],
    [-0.1014, -0.0081, -0.0083],
    [0.0, 0.0798, -0.0387],
    [0.0, -0.3944, 0.0],
    [0.0, -0.3944, 0.0],
    [0.0, 0.0663, 0.0154],
    [0.0, -0.4076, 0.0],
    [0.0, -0.4076, 0.0],
    [0.0, 0.0751, 0.0017],
    [0.0054, -0.0602, 0.1168],
    [-0.0054, -0.0602, 0.1168],
    [0.0, 0.3189, 0.0135],
    [0.0227, 0.2477, 0.0300],
    [-0.0227, 0.2477, 0.0300],
    [0.0, 0.1008, 0.0392],
    [0.1473, -0.0227, -0.0023],
    [-0.1473, -0.0227, -0.0023],
    [0.2421, 0.0, 0.0],
    [-0.2421, 0.0, 0.0],
    [0.2386, 0.0, 0.0],
    [-0.2386, 0.0, 0.0],
];
/// Sole to ankle joint, metres (same rig and mesh).
pub const DEFAULT_ANKLE_HEIGHT: f64 = 0.0682;
/// Head joint to the top of the head, metres.
pub const DEFAULT_HEAD_TOP: f64 = 0.1523;

/// How a joint moves. Angles in degrees, T-pose relative. Twist is about `twist_axis` (the bone);
/// swing is a rotation vector perpendicular to it, split into components about `swing_axis`
/// and `twist_axis x swing_axis`, each limited to its range; a hinge rotates about `hinge_axis`.
/// A joint with a `twist_reference` other than the identity (the hips) measures its twist from
/// that orientation instead of the rest pose: the twist of `rotation * reference^-1` about
/// `reference * twist_axis` (docs/body-model.md, "The hip's twist").
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum JointKind {
    /// The root: unconstrained.
    Free,
    /// 3 DoF: twist plus 2-DoF swing.
    Ball,
    /// 1-DoF hinge (plus the forearm's twist for the elbow).
    Hinge,
    /// 2-DoF swing (the wrist).
    Swing,
}

#[derive(Clone, Copy, Debug)]
pub struct JointRom {
    pub kind: JointKind,
    pub twist_axis: [f64; 3],
    pub twist: [f64; 2],
    pub swing_axis: [f64; 3],
    pub swing1: [f64; 2],
    pub swing2: [f64; 2],
    pub hinge_axis: [f64; 3],
    pub hinge: [f64; 2],
    /// Whether the solver enforces this range (documented per joint in docs/body-model.md).
    pub enforced: bool,
    /// The orientation (x, y, z, w) the twist is measured from; the identity for all but the hips.
    pub twist_reference: [f64; 4],
}

const Z3: [f64; 3] = [0.0, 0.0, 0.0];
const Z2: [f64; 2] = [0.0, 0.0];
const IDENTITY: [f64; 4] = [0.0, 0.0, 0.0, 1.0];
/// The hips' twist reference: 60 degrees of flexion (about -x in the pelvis frame, the thigh
/// forward and down), the middle of where people's thighs go in squats, sitting and steps, so
/// that large flexion with abduction is not read as twist (Codman's paradox, measured in
/// docs/body-model.md). Its swing-twist singularity, the thigh pointing backward and 30 degrees
/// up, is outside the hip's range.
pub const HIP_TWIST_REFERENCE: [f64; 4] = [-0.5, 0.0, 0.0, 0.866_025_403_784_438_6];
const X: [f64; 3] = [1.0, 0.0, 0.0];
const NX: [f64; 3] = [-1.0, 0.0, 0.0];
const Y: [f64; 3] = [0.0, 1.0, 0.0];
const NY: [f64; 3] = [0.0, -1.0, 0.0];
const Z: [f64; 3] = [0.0, 0.0, 1.0];
const NZ: [f64; 3] = [0.0, 0.0, -1.0];

const fn ball(
    twist_axis: [f64; 3],
    twist: [f64; 2],
    swing_axis: [f64; 3],
    swing1: [f64; 2],
    swing2: [f64; 2],
    enforced: bool,
) -> JointRom {
    JointRom {
        kind: JointKind::Ball,
        twist_axis,
        twist,
        swing_axis,
        swing1,
        swing2,
        hinge_axis: Z3,
        hinge: Z2,
        enforced,
        twist_reference: IDENTITY,
    }
}
const fn hip(rom: JointRom) -> JointRom {
    JointRom {
        twist_reference: HIP_TWIST_REFERENCE,
        ..rom
    }
}
const fn hinge(
    twist_axis: [f64; 3],
    twist: [f64; 2],
    hinge_axis: [f64; 3],
    range: [f64; 2],
    enforced: bool,
) -> JointRom {
    JointRom {
        kind: JointKind::Hinge,
        twist_axis,
        twist,
        swing_axis: Z3,
        swing1: Z2,
        swing2: Z2,
        hinge_axis,
        hinge: range,
        enforced,
        twist_reference: IDENTITY,
    }
}
const fn swing(
    twist_axis: [f64; 3],
    swing_axis: [f64; 3],
    swing1: [f64; 2],
    swing2: [f64; 2],
) -> JointRom {
    JointRom {
        kind: JointKind::Swing,
        twist_axis,
        twist: Z2,
        swing_axis,
        swing1,
        swing2,
        hinge_axis: Z3,
        hinge: Z2,
        enforced: true,
        twist_reference: IDENTITY,
    }
}

/// Range of motion of every joint, SMPL order (degrees; sources in docs/body-model.md).
pub const ROM: [JointRom; JOINT_COUNT] = [
    JointRom {
        kind: JointKind::Free,
        twist_axis: Y,
        twist: Z2,
        swing_axis: Z3,
        swing1: Z2,
        swing2: Z2,
        hinge_axis: Z3,
        hinge: Z2,
        enforced: false,
        twist_reference: IDENTITY,
    },
    // Hips: the twist from HIP_TWIST_REFERENCE, internal rotation to 45 degrees and external to
    // 60 (about -y, external is negative on the left, positive on the right).
    hip(ball(NY, [-60.0, 45.0], X, [-120.0, 30.0], [-30.0, 50.0], false)),
    hip(ball(NY, [-45.0, 60.0], X, [-120.0, 30.0], [-50.0, 30.0], false)),
    ball(Y, [-20.0, 20.0], X, [-40.0, 60.0], [-20.0, 20.0], false),
    hinge(NY, Z2, X, [0.0, 150.0], true),
    hinge(NY, Z2, X, [0.0, 150.0], true),
    ball(Y, [-35.0, 35.0], X, [-30.0, 50.0], [-30.0, 30.0], false),
    ball(NY, [-45.0, 45.0], X, [-45.0, 40.0], [-20.0, 20.0], true),
    ball(NY, [-45.0, 45.0], X, [-45.0, 40.0], [-20.0, 20.0], true),
    ball(Y, [-20.0, 20.0], X, [-30.0, 30.0], [-20.0, 20.0], false),
    hinge(Z, Z2, X, [-30.0, 30.0], false),
    hinge(Z, Z2, X, [-30.0, 30.0], false),
    ball(Y, [-50.0, 50.0], X, [-35.0, 50.0], [-30.0, 30.0], false),
    ball(X, [-35.0, 35.0], Z, [-10.0, 45.0], [-30.0, 30.0], false),
    ball(NX, [-35.0, 35.0], Z, [-45.0, 10.0], [-30.0, 30.0], false),
    ball(Y, [-40.0, 40.0], X, [-35.0, 25.0], [-20.0, 20.0], false),
    ball(X, [-90.0, 90.0], Z, [-180.0, 180.0], [-180.0, 180.0], true),
    ball(NX, [-90.0, 90.0], Z, [-180.0, 180.0], [-180.0, 180.0], true),
    hinge(X, [-80.0, 80.0], NY, [0.0, 150.0], true),
    hinge(NX, [-80.0, 80.0], Y, [0.0, 150.0], true),
    swing(X, NZ, [-70.0, 70.0], [-25.0, 35.0]),
    swing(NX, Z, [-70.0, 70.0], [-35.0, 25.0]),
];

/// Body-fixed swivel reference of each limb, in the frame of the limb base's parent (collar for
/// arms, pelvis for legs): the axis `n0` the limb points along at the centre of its range, the
/// direction `t0` (perpendicular to it) where swivel 0 puts the elbow or knee there, and the sign
/// that makes a positive swivel move the elbow or knee away from the body on both sides.
/// See docs/swivel.md.
pub struct SwivelReference {
    pub n0: [f64; 3],
    pub t0: [f64; 3],
    pub sign: f64,
}

pub const SWIVEL_REFERENCES: [SwivelReference; 4] = [
    SwivelReference {
        n0: [0.5, 0.0, 0.85],
        t0: [0.0, -1.0, 0.0],
        sign: 1.0,
    },
    SwivelReference {
        n0: [-0.5, 0.0, 0.85],
        t0: [0.0, -1.0, 0.0],
        sign: -1.0,
    },
    SwivelReference {
        n0: [0.0, -1.0, 0.0],
        t0: [0.0, 0.0, 1.0],
        sign: -1.0,
    },
    SwivelReference {
        n0: [0.0, -1.0, 0.0],
        t0: [0.0, 0.0, 1.0],
        sign: 1.0,
    },
];

/// Segment lengths a caller may override when building a body.
#[derive(Clone, Copy, Debug, Default)]
pub struct SegmentOverrides {
    pub upper_arm: Option<f64>,
    pub forearm: Option<f64>,
    pub thigh: Option<f64>,
    pub shank: Option<f64>,
    /// Pelvis to neck along the spine chain (spine1 + spine2 + spine3 + neck offsets).
    pub torso: Option<f64>,
}

#[derive(Clone, Copy, Debug, PartialEq)]
pub enum BodyError {
    Height,
    UpperArm,
    Forearm,
    Thigh,
    Shank,
    Torso,
}

impl BodyError {
    pub fn field(self) -> &'static str {
        match self {
            BodyError::Height => "height",
            BodyError::UpperArm => "upperArm",
            BodyError::Forearm => "forearm",
            BodyError::Thigh => "thigh",
            BodyError::Shank => "shank",
            BodyError::Torso => "torso",
        }
    }
}

/// A person's body: rest offsets plus the two lengths that place it on the floor and under
/// its height.
#[derive(Clone, Copy, Debug)]
pub struct Body {
    pub offsets: [DVec3; JOINT_COUNT],
    pub ankle_height: f64,
    pub head_top: f64,
}

const TORSO_CHAIN: [usize; 4] = [joint::SPINE1, joint::SPINE2, joint::SPINE3, joint::NECK];
/// Joints whose offsets follow the torso length (the collars hang off spine3 at its top).
const TORSO_SCALED: [usize; 6] = [
    joint::SPINE1,
    joint::SPINE2,
    joint::SPINE3,
    joint::NECK,
    joint::LEFT_COLLAR,
    joint::RIGHT_COLLAR,
];

fn valid_length(v: f64) -> bool {
    v.is_finite() && v > 0.0
}

impl Body {
    pub fn default_adult() -> Body {
        let mut offsets = [DVec3::ZERO; JOINT_COUNT];
        for (o, d) in offsets.iter_mut().zip(DEFAULT_OFFSETS.iter()) {
            *o = DVec3::from_array(*d);
        }
        Body {
            offsets,
            ankle_height: DEFAULT_ANKLE_HEIGHT,
            head_top: DEFAULT_HEAD_TOP,
        }
    }

    /// Standing height: sole to the top of the head in the rest pose.
    pub fn height(&self) -> f64 {
        let mut y = self.head_top;
        let mut j = joint::HEAD as i32;
        while j > 0 {
            y += self.offsets[j as usize].y;
            j = PARENTS[j as usize];
        }
        let mut foot = -self.ankle_height;
        let mut k = joint::LEFT_ANKLE as i32;
        while k > 0 {
            foot += self.offsets[k as usize].y;
            k = PARENTS[k as usize];
        }
        y - foot
    }

    pub fn torso_length(&self) -> f64 {
        TORSO_CHAIN.iter().map(|&j| self.offsets[j].length()).sum()
    }

    /// The default body scaled uniformly to `height`, then with any segment overridden.
    /// The resulting standing height follows from the overrides (see `height()`).
    pub fn from_height(height: f64, o: SegmentOverrides) -> Result<Body, BodyError> {
        if !valid_length(height) {
            return Err(BodyError::Height);
        }
        let checks = [
            (o.upper_arm, BodyError::UpperArm),
            (o.forearm, BodyError::Forearm),
            (o.thigh, BodyError::Thigh),
            (o.shank, BodyError::Shank),
            (o.torso, BodyError::Torso),
        ];
        for (v, e) in checks {
            if let Some(x) = v {
                if !valid_length(x) {
                    return Err(e);
                }
            }
        }
        let mut body = Body::default_adult();
        let s = height / body.height();
        for off in body.offsets.iter_mut() {
            *off *= s;
        }
        body.ankle_height *= s;
        body.head_top *= s;
        let mut set_length = |joints: [usize; 2], len: Option<f64>| {
            if let Some(l) = len {
                for j in joints {
                    body.offsets[j] = body.offsets[j].normalize() * l;
                }
            }
        };
        set_length([joint::LEFT_ELBOW, joint::RIGHT_ELBOW], o.upper_arm);
        set_length([joint::LEFT_WRIST, joint::RIGHT_WRIST], o.forearm);
        set_length([joint::LEFT_KNEE, joint::RIGHT_KNEE], o.thigh);
        set_length([joint::LEFT_ANKLE, joint::RIGHT_ANKLE], o.shank);
        if let Some(t) = o.torso {
            let k = t / body.torso_length();
            for j in TORSO_SCALED {
                body.offsets[j] *= k;
            }
        }
        Ok(body)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn parents_come_before_children() {
        for (j, &p) in PARENTS.iter().enumerate().skip(1) {
            assert!(p >= 0 && (p as usize) < j);
        }
    }

    #[test]
    fn default_height_matches_the_rig() {
        assert!((Body::default_adult().height() - 1.6715).abs() < 1e-9);
    }

    #[test]
    fn bad_lengths_are_rejected_by_name() {
        assert_eq!(
            Body::from_height(f64::NAN, SegmentOverrides::default()).unwrap_err(),
            BodyError::Height
        );
        let o = SegmentOverrides {
            forearm: Some(0.0),
            ..Default::default()
        };
        assert_eq!(Body::from_height(1.7, o).unwrap_err(), BodyError::Forearm);
    }
}
