//! The hips' twist is measured from 60 degrees of flexion (body::HIP_TWIST_REFERENCE), so that a
//! deep squat with the knees out, which swing-twist from the straight-down rest reads as 40-170
//! degrees of twist (Codman's paradox), is inside the hip's range and keeps its knees.

use glam::{DQuat, DVec3};
use wasm_ik::body::{joint, Body, HIP_TWIST_REFERENCE, JOINT_COUNT, LIMB_JOINTS, ROM};
use wasm_ik::limb::{flags, spec, Limb, LimbInput, SolveError};
use wasm_ik::skeleton::limb_spec;
use wasm_ik::twist_angle;

const LEFT_LEG: usize = 2;
const RIGHT_LEG: usize = 3;

fn leg(limb: usize) -> (Limb, [f64; spec::LEN], [DVec3; JOINT_COUNT]) {
    let offsets = Body::default_adult().offsets;
    let s = limb_spec(&offsets, limb);
    (Limb::new(&s).unwrap(), s, offsets)
}

fn deg(q: f64) -> f64 {
    q.to_degrees()
}

/// A hip rotation from flexion (thigh forward), abduction (thigh outward) and external rotation
/// (knee outward) in that order, the ISB convention's angles, for the left (+x) or right leg.
fn hip(left: bool, flexion: f64, abduction: f64, external: f64) -> DQuat {
    let side = if left { 1.0 } else { -1.0 };
    DQuat::from_rotation_x(-flexion.to_radians())
        * DQuat::from_rotation_z(side * abduction.to_radians())
        * DQuat::from_rotation_y(side * external.to_radians())
}

/// Hips flexed 110, abducted 45, turned out 20 (the ISB order): a frog-like squat.
fn frog_squat_hip(limb: usize) -> DQuat {
    hip(limb == LEFT_LEG, 110.0, 45.0, 20.0)
}

#[test]
fn the_reference_is_sixty_degrees_of_flexion_and_only_the_hips_have_one() {
    let r = DQuat::from_array(HIP_TWIST_REFERENCE);
    let thigh = r * DVec3::NEG_Y;
    assert!((thigh - DVec3::new(0.0, -0.5, 0.75f64.sqrt())).length() < 1e-12, "{thigh}");
    for (j, rom) in ROM.iter().enumerate() {
        let is_hip = j == joint::LEFT_HIP || j == joint::RIGHT_HIP;
        assert_eq!(rom.twist_reference == HIP_TWIST_REFERENCE, is_hip, "joint {j}");
        if !is_hip {
            assert_eq!(rom.twist_reference, [0.0, 0.0, 0.0, 1.0], "joint {j}");
        }
    }
    for limb in 0..4 {
        let (_, s, _) = leg(limb);
        let want = if limb >= 2 { HIP_TWIST_REFERENCE } else { [0.0, 0.0, 0.0, 1.0] };
        assert_eq!(s[spec::BASE_TWIST_REFERENCE..][..4], want, "limb {limb}");
    }
}

#[test]
fn twist_about_the_thigh_in_the_reference_pose_reads_as_itself() {
    for limb in [LEFT_LEG, RIGHT_LEG] {
        let (l, _, _) = leg(limb);
        let r = DQuat::from_array(HIP_TWIST_REFERENCE);
        for t in [-50.0f64, -10.0, 0.0, 25.0, 55.0] {
            let q = r * DQuat::from_axis_angle(l.rest_axis(), t.to_radians());
            let a = l.joint_angles(q, DQuat::IDENTITY, DQuat::IDENTITY);
            assert!((deg(a[0]) - t).abs() < 1e-9, "limb {limb}: {t} -> {}", deg(a[0]));
        }
    }
}

#[test]
fn external_rotation_is_negative_on_the_left_and_positive_on_the_right_and_reaches_sixty() {
    let (left, _, _) = leg(LEFT_LEG);
    let (right, _, _) = leg(RIGHT_LEG);
    let range = |l: &Limb| l.ranges()[0].map(deg);
    assert!((range(&left)[0] + 60.0).abs() < 1e-9 && (range(&left)[1] - 45.0).abs() < 1e-9);
    assert!((range(&right)[0] + 45.0).abs() < 1e-9 && (range(&right)[1] - 60.0).abs() < 1e-9);
    // Standing, knee turned out 30 degrees: about -30 on the left, +30 on the right (the rest
    // thigh is not exactly -y, so not to the degree).
    let tl = deg(left.joint_angles(hip(true, 0.0, 0.0, 30.0), DQuat::IDENTITY, DQuat::IDENTITY)[0]);
    let tr = deg(right.joint_angles(hip(false, 0.0, 0.0, 30.0), DQuat::IDENTITY, DQuat::IDENTITY)[0]);
    assert!((tl + 30.0).abs() < 3.0 && (tr - 30.0).abs() < 3.0, "{tl} {tr}");
}

#[test]
fn a_deep_squat_with_the_knees_out_is_inside_the_range_that_rest_swing_twist_puts_it_outside() {
    for limb in [LEFT_LEG, RIGHT_LEG] {
        let (l, _, _) = leg(limb);
        let q = frog_squat_hip(limb);
        let from_rest = deg(twist_angle(q, l.rest_axis()));
        let measured = deg(l.joint_angles(q, DQuat::IDENTITY, DQuat::IDENTITY)[0]);
        assert!(from_rest.abs() > 40.0, "limb {limb}: rest swing-twist {from_rest}");
        let [lo, hi] = l.ranges()[0].map(deg);
        assert!(measured > lo && measured < hi, "limb {limb}: {measured} outside [{lo}, {hi}]");
        // Most of what is left is still Codman's term (20 of it is the external rotation).
        assert!(measured.abs() < from_rest.abs() - 30.0, "limb {limb}: {measured} against {from_rest} from rest");
    }
}

/// The world pose of a leg from its hip rotation and knee flexion, the pelvis at the origin with
/// the identity rotation.
fn leg_pose(offsets: &[DVec3; JOINT_COUNT], limb: usize, hip_q: DQuat, knee: f64) -> (DVec3, DVec3, DVec3) {
    let [h, k, a] = LIMB_JOINTS[limb];
    let base = offsets[h];
    let mid = base + hip_q * offsets[k];
    let end = mid + hip_q * DQuat::from_rotation_x(knee.to_radians()) * offsets[a];
    (base, mid, end)
}

#[test]
fn the_solver_keeps_the_knees_of_a_deep_squat_where_the_old_rest_measure_moved_them() {
    for limb in [LEFT_LEG, RIGHT_LEG] {
        let (l, s, offsets) = leg(limb);
        let q = frog_squat_hip(limb);
        let (base, mid, end) = leg_pose(&offsets, limb, q, 120.0);
        let (swivel, _) = l.swivel_from_pose(DQuat::IDENTITY, base, mid, end, Some(q));
        let inp = LimbInput {
            parent_rotation: DQuat::IDENTITY,
            base_position: base,
            target_position: end,
            target_rotation: q * DQuat::from_rotation_x(120f64.to_radians()),
            swivel,
            aim: DVec3::ZERO,
        };
        let now = l.solve(&inp, None);
        assert_eq!(now.flags & flags::BASE_TWIST_LIMIT, 0, "limb {limb}");
        assert!((now.mid_position - mid).length() < 1e-9, "limb {limb}: knee {} off", (now.mid_position - mid).length());
        assert!((now.end_position - end).length() < 1e-9);
        // The same limb with the twist measured from rest and the former +-40 degrees.
        let mut old = s;
        old[spec::BASE_TWIST_REFERENCE..][..4].copy_from_slice(&[0.0; 4]);
        old[spec::BASE_TWIST] = (-40f64).to_radians();
        old[spec::BASE_TWIST + 1] = 40f64.to_radians();
        let before = Limb::new(&old).unwrap().solve(&inp, None);
        assert_ne!(before.flags & flags::BASE_TWIST_LIMIT, 0, "limb {limb}");
        let moved = (before.mid_position - mid).length();
        assert!(moved > 0.05, "limb {limb}: the knee moved only {moved} m under the old limit");
        assert!((before.end_position - end).length() < 1e-9);
    }
}

#[test]
fn a_twist_reference_that_is_not_a_unit_quaternion_is_refused() {
    let (_, s, _) = leg(LEFT_LEG);
    let mut bad = s;
    bad[spec::BASE_TWIST_REFERENCE..][..4].copy_from_slice(&[0.5, 0.0, 0.0, 0.5]);
    assert_eq!(Limb::new(&bad).err(), Some(SolveError::TwistReferenceInvalid));
    bad[spec::BASE_TWIST_REFERENCE..][..4].copy_from_slice(&[f64::NAN, 0.0, 0.0, 1.0]);
    assert!(Limb::new(&bad).is_err());
    // All zero: the rest pose, as for a spec written before the field existed.
    let mut zero = s;
    zero[spec::BASE_TWIST_REFERENCE..][..4].copy_from_slice(&[0.0; 4]);
    let l = Limb::new(&zero).unwrap();
    let q = DQuat::from_rotation_y(0.3);
    assert!((l.joint_angles(q, DQuat::IDENTITY, DQuat::IDENTITY)[0] - twist_angle(q, l.rest_axis())).abs() < 1e-12);
}
