//! The whole-body solve's assembly: the root under the head target, the collars' reach assist and
//! soft knees (wasm-ik/src/skeleton.rs), and the refusal of bad assembly fields.

use glam::{DQuat, DVec3};
use wasm_ik::body::{joint, Body, JOINT_COUNT, LIMB_JOINTS};
use wasm_ik::limb::SolveError;
use wasm_ik::skeleton::{
    body_input, body_output, reach_collar, soften_reach, Rig, KNEE_LEAST_GAP, REACH_MAX_TURN,
};

fn standing(head: DVec3) -> [f64; body_input::LEN] {
    let mut inp = [0.0; body_input::LEN];
    inp[..3].copy_from_slice(&head.to_array());
    for j in 0..JOINT_COUNT {
        inp[body_input::LOCAL_ROTATIONS + 4 * j + 3] = 1.0;
    }
    for limb in 0..4 {
        inp[body_input::LIMBS + limb * body_input::LIMB_LEN + body_input::LIMB_TARGET_ROTATION + 3] = 1.0;
    }
    inp[body_input::ROOT_FROM_HEAD] = 1.0;
    inp[body_input::REACH_ASSIST] = 1.0;
    inp[body_input::KNEE_SOFTNESS] = 0.01;
    inp
}
fn set_target(inp: &mut [f64; body_input::LEN], limb: usize, p: DVec3) {
    let at = body_input::LIMBS + limb * body_input::LIMB_LEN + body_input::LIMB_TARGET_POSITION;
    inp[at..at + 3].copy_from_slice(&p.to_array());
}
fn joint_at(out: &[f64; body_output::LEN], j: usize) -> DVec3 {
    let a = body_output::WORLD_POSITIONS + 3 * j;
    DVec3::new(out[a], out[a + 1], out[a + 2])
}
fn collar_local(out: &[f64; body_output::LEN], c: usize) -> DQuat {
    let a = body_output::LOCAL_ROTATIONS + 4 * c;
    DQuat::from_xyzw(out[a], out[a + 1], out[a + 2], out[a + 3])
}

/// A standing body with the right wrist's target in reach, and where its left collar and shoulder
/// are without any reach assist.
fn standing_left_arm(rig: &Rig, head: DVec3) -> ([f64; body_input::LEN], DVec3, DVec3) {
    let mut inp = standing(head);
    set_target(&mut inp, 1, head + DVec3::new(-0.3, -0.6, 0.15));
    let mut plain = inp;
    plain[body_input::REACH_ASSIST] = 0.0;
    let mut out = [0.0; body_output::LEN];
    rig.solve(&plain, &mut out, None);
    (inp, joint_at(&out, LIMB_JOINTS[0][0]), joint_at(&out, joint::LEFT_COLLAR))
}

#[test]
fn the_root_goes_where_the_torso_puts_the_head_on_its_target() {
    let body = Body::default_adult();
    let rig = Rig::from_offsets(&body.offsets).unwrap();
    let head = DVec3::new(0.3, 1.55, -0.7);
    let mut inp = standing(head);
    // A bent torso: the head's place relative to the root changes, the head stays on its target.
    for (j, a) in [(3usize, 0.3), (6, 0.2), (9, 0.25), (12, -0.2)] {
        let q = DQuat::from_rotation_x(a);
        inp[body_input::LOCAL_ROTATIONS + 4 * j..][..4].copy_from_slice(&q.to_array());
    }
    for limb in 0..4 {
        set_target(&mut inp, limb, head + DVec3::new(if limb % 2 == 0 { 0.3 } else { -0.3 }, if limb < 2 { -0.5 } else { -1.4 }, 0.2));
    }
    let mut out = [0.0; body_output::LEN];
    Rig::validate(&inp).unwrap();
    rig.solve(&inp, &mut out, None);
    assert!((joint_at(&out, joint::HEAD) - head).length() < 1e-12);
    let root = DVec3::new(out[body_output::ROOT_POSITION], out[body_output::ROOT_POSITION + 1], out[body_output::ROOT_POSITION + 2]);
    assert!((joint_at(&out, joint::PELVIS) - root).length() < 1e-15);
    // Without ROOT_FROM_HEAD the input is the root.
    inp[body_input::ROOT_FROM_HEAD] = 0.0;
    rig.solve(&inp, &mut out, None);
    assert!((joint_at(&out, joint::PELVIS) - head).length() < 1e-15);
}

#[test]
fn a_collar_turns_at_most_its_limit_toward_a_wrist_out_of_reach_and_not_at_all_within_it() {
    let body = Body::default_adult();
    let rig = Rig::from_offsets(&body.offsets).unwrap();
    let head = DVec3::new(0.0, 1.6, 0.0);
    let reach = rig.limbs[0].reach().1;
    let mut out = [0.0; body_output::LEN];
    for extra in [-0.02, 0.03, 0.08, 0.5] {
        let (mut inp, shoulder, _) = standing_left_arm(&rig, head);
        // Straight up and forward from the shoulder, `extra` beyond full reach.
        let dir = DVec3::new(0.2, 1.0, 0.4).normalize();
        let target = shoulder + dir * (reach + extra);
        set_target(&mut inp, 0, target);
        rig.solve(&inp, &mut out, None);
        let turn = collar_local(&out, joint::LEFT_COLLAR).angle_between(DQuat::IDENTITY);
        let wrist = joint_at(&out, LIMB_JOINTS[0][2]);
        if extra < 0.0 {
            assert!(turn < 1e-9, "no turn within reach, got {turn}");
        } else {
            assert!(turn > 1e-3 && turn <= REACH_MAX_TURN + 1e-9, "turn {turn} for {extra} m beyond reach");
        }
        if extra <= 0.08 {
            assert!((wrist - target).length() < 1e-6, "the wrist reaches a target {extra} m out: {}", (wrist - target).length());
        }
        // The right arm (target within reach) is untouched.
        assert!(collar_local(&out, joint::RIGHT_COLLAR).angle_between(DQuat::IDENTITY) < 1e-12);
    }
    // The rule itself: nothing where the shoulder reaches, a turn capped at the limit.
    let c = DVec3::ZERO;
    let s = DVec3::new(0.15, 0.0, 0.0);
    assert!(reach_collar(c, s, DVec3::new(0.5, 0.1, 0.0), 0.15, 0.55).is_none());
    let far = reach_collar(c, s, DVec3::new(0.0, 5.0, 0.0), 0.15, 0.55).unwrap();
    assert!((far.angle_between(DQuat::IDENTITY) - REACH_MAX_TURN).abs() < 1e-9);
}

#[test]
fn in_the_torso_mode_a_collar_turns_the_shoulder_back_from_a_wrist_nearer_than_full_flexion_allows() {
    let body = Body::default_adult();
    let rig = Rig::from_offsets(&body.offsets).unwrap();
    let head = DVec3::new(0.0, 1.6, 0.0);
    let d_min = rig.limbs[0].reach().0;
    let mut out = [0.0; body_output::LEN];
    for short in [-0.01, 0.02, 0.06] {
        let (mut inp, shoulder, collar) = standing_left_arm(&rig, head);
        // In front of the shoulder and toward the body's middle (a hand at the chest), `short`
        // nearer than the elbow's full flexion allows.
        let dir = (DVec3::new(0.0, 0.0, 1.0) + (collar - shoulder).normalize() * 0.5).normalize();
        let target = shoulder + dir * (d_min - short);
        set_target(&mut inp, 0, target);
        // The collars mode keeps its far rule alone: no turn, the wrist stops at full flexion.
        rig.solve(&inp, &mut out, None);
        let turn = collar_local(&out, joint::LEFT_COLLAR).angle_between(DQuat::IDENTITY);
        assert!(turn < 1e-12, "no turn back in the collars mode, got {turn}");
        // The torso mode: the collar turns back (the bend is not needed within 35 degrees of it).
        inp[body_input::REACH_ASSIST] = 2.0;
        rig.solve(&inp, &mut out, None);
        let turn = collar_local(&out, joint::LEFT_COLLAR).angle_between(DQuat::IDENTITY);
        let wrist = joint_at(&out, LIMB_JOINTS[0][2]);
        let turned_shoulder = joint_at(&out, LIMB_JOINTS[0][0]);
        if short < 0.0 {
            assert!(turn < 1e-9, "no turn within reach, got {turn}");
        } else {
            assert!(turn > 1e-3 && turn <= REACH_MAX_TURN + 1e-9, "turn {turn} for {short} m too near");
            assert!((turned_shoulder - target).length() > (shoulder - target).length(), "the shoulder moves away from the target");
            // The collar alone reaches it: the torso did not bend, the pelvis is where it was.
            let mut plain = inp;
            plain[body_input::REACH_ASSIST] = 0.0;
            let mut unbent = [0.0; body_output::LEN];
            rig.solve(&plain, &mut unbent, None);
            assert!((joint_at(&out, joint::PELVIS) - joint_at(&unbent, joint::PELVIS)).length() < 1e-12, "the torso bent");
        }
        assert!((wrist - target).length() < 1e-6, "the wrist reaches a target {short} m too near: {}", (wrist - target).length());
        assert!(collar_local(&out, joint::RIGHT_COLLAR).angle_between(DQuat::IDENTITY) < 1e-12);
    }
    // The rule itself: a target on the shoulder turns the collar as far as it may; d_min 0 never.
    let (c, s) = (DVec3::ZERO, DVec3::new(0.15, 0.0, 0.0));
    let near = reach_collar(c, s, DVec3::new(0.16, 0.01, 0.0), 0.15, 0.55).unwrap();
    assert!((near.angle_between(DQuat::IDENTITY) - REACH_MAX_TURN).abs() < 1e-9);
    assert!(reach_collar(c, s, DVec3::new(0.16, 0.01, 0.0), 0.0, 0.55).is_none());
    assert!(reach_collar(c, s, DVec3::new(0.35, 0.1, 0.0), 0.15, 0.55).is_none());
}

#[test]
fn soft_knees_draw_a_leg_target_in_smoothly_and_never_to_full_reach() {
    let base = DVec3::new(0.1, 0.9, 0.0);
    let d_max = 0.8;
    let s = 0.01;
    let at = |d: f64| (soften_reach(base, base + DVec3::new(0.0, -d, 0.0), d_max, s) - base).length();
    assert_eq!(at(0.5), 0.5);
    assert_eq!(at(d_max - s), d_max - s);
    let mut last = 0.0;
    for k in 0..200 {
        let d = d_max - s + k as f64 * 0.001;
        let got = at(d);
        assert!(got >= last && got <= d_max - KNEE_LEAST_GAP + 1e-15 && got <= d + 1e-15);
        last = got;
    }
    // Continuous where it starts: the slope there is 1.
    let e = 1e-7;
    assert!(((at(d_max - s + e) - at(d_max - s)) / e - 1.0).abs() < 1e-4);
    // Off with no softness.
    assert_eq!((soften_reach(base, base + DVec3::new(0.0, -2.0, 0.0), d_max, 0.0) - base).length(), 2.0);
}

#[test]
fn bad_assembly_fields_are_refused_with_their_index() {
    let head = DVec3::new(0.0, 1.6, 0.0);
    for (field, value) in [
        (body_input::ROOT_FROM_HEAD, 0.5),
        (body_input::REACH_ASSIST, f64::NAN),
        (body_input::KNEE_SOFTNESS, -0.01),
        (body_input::KNEE_SOFTNESS, 0.5),
        (body_input::KNEE_SOFTNESS, f64::INFINITY),
    ] {
        let mut inp = standing(head);
        inp[field] = value;
        assert_eq!(Rig::validate(&inp), Err((SolveError::AssemblyInvalid, field)));
    }
}
