//! The reach assist's torso bend (wasm-ik/src/bend.rs, REACH_ASSIST 2): wrists on targets a body
//! with these proportions and ranges can reach with its head where it is, the spine within its
//! ranges, nothing changed where the arms reach, continuity, and a bounded bend where nothing
//! can reach.

use glam::{DQuat, DVec3};
use wasm_ik::bend::{ball_in_range, clamp_ball, BEND_MAX, BEND_SHARES};
use wasm_ik::body::{joint, Body, JOINT_COUNT, LIMB_JOINTS, PARENTS, ROM};
use wasm_ik::limb::SolveError;
use wasm_ik::skeleton::{body_input, body_output, reach_assist, Rig};

/// A small deterministic generator (xorshift64*), so the cases are the same on every run.
struct Rng(u64);
impl Rng {
    fn next(&mut self) -> f64 {
        self.0 ^= self.0 >> 12;
        self.0 ^= self.0 << 25;
        self.0 ^= self.0 >> 27;
        (self.0.wrapping_mul(0x2545_F491_4F6C_DD1D) >> 11) as f64 / (1u64 << 53) as f64
    }
    fn sym(&mut self, a: f64) -> f64 {
        (2.0 * self.next() - 1.0) * a
    }
    fn rotation(&mut self, max: f64) -> DQuat {
        let v = DVec3::new(self.sym(1.0), self.sym(1.0), self.sym(1.0));
        DQuat::from_scaled_axis(v.normalize_or_zero() * self.next() * max)
    }
}

fn fk(offsets: &[DVec3; JOINT_COUNT], root: DVec3, local: &[DQuat; JOINT_COUNT]) -> ([DVec3; JOINT_COUNT], [DQuat; JOINT_COUNT]) {
    let mut p = [DVec3::ZERO; JOINT_COUNT];
    let mut r = [DQuat::IDENTITY; JOINT_COUNT];
    p[0] = root;
    r[0] = local[0];
    for j in 1..JOINT_COUNT {
        let pa = PARENTS[j] as usize;
        p[j] = p[pa] + r[pa] * offsets[j];
        r[j] = r[pa] * local[j];
    }
    (p, r)
}

fn input(local: &[DQuat; JOINT_COUNT], head: DVec3, wrists: [DVec3; 2], reach: f64) -> [f64; body_input::LEN] {
    let ankles = [head + DVec3::new(0.1, -1.4, 0.0), head + DVec3::new(-0.1, -1.4, 0.0)];
    input_with_ankles(local, head, wrists, ankles, reach)
}

fn input_with_ankles(local: &[DQuat; JOINT_COUNT], head: DVec3, wrists: [DVec3; 2], ankles: [DVec3; 2], reach: f64) -> [f64; body_input::LEN] {
    let mut inp = [0.0; body_input::LEN];
    inp[..3].copy_from_slice(&head.to_array());
    for (j, q) in local.iter().enumerate() {
        inp[body_input::LOCAL_ROTATIONS + 4 * j..][..4].copy_from_slice(&q.to_array());
    }
    for limb in 0..4 {
        let at = body_input::LIMBS + limb * body_input::LIMB_LEN;
        inp[at + body_input::LIMB_TARGET_ROTATION + 3] = 1.0;
        let t = if limb < 2 { wrists[limb] } else { ankles[limb - 2] };
        inp[at..at + 3].copy_from_slice(&t.to_array());
    }
    inp[body_input::ROOT_FROM_HEAD] = 1.0;
    inp[body_input::REACH_ASSIST] = reach;
    inp[body_input::KNEE_SOFTNESS] = 0.01;
    inp
}

fn at(out: &[f64; body_output::LEN], j: usize) -> DVec3 {
    let a = body_output::WORLD_POSITIONS + 3 * j;
    DVec3::new(out[a], out[a + 1], out[a + 2])
}
fn local_of(out: &[f64; body_output::LEN], j: usize) -> DQuat {
    let a = body_output::LOCAL_ROTATIONS + 4 * j;
    DQuat::from_xyzw(out[a], out[a + 1], out[a + 2], out[a + 3])
}

/// The joints the bend moves within their ranges (the pelvis is free).
const SPINE: [usize; 5] = [joint::SPINE1, joint::SPINE2, joint::SPINE3, joint::NECK, joint::HEAD];

/// A rotation within a ball joint's range: a random one, projected in.
fn in_range(rng: &mut Rng, j: usize, max: f64) -> DQuat {
    clamp_ball(rng.rotation(max), &ROM[j])
}

/// A body the ranges allow, bent at random (spine, neck, collars), its pelvis tilted up to `tilt`,
/// arms anywhere the shoulder can point, elbows bent `least_elbow_deg` to 140 degrees.
fn random_body(rng: &mut Rng, tilt: f64, least_elbow_deg: f64) -> [DQuat; JOINT_COUNT] {
    let mut local = [DQuat::IDENTITY; JOINT_COUNT];
    local[0] = DQuat::from_rotation_y(rng.sym(3.0)) * rng.rotation(tilt);
    for j in [joint::SPINE1, joint::SPINE2, joint::SPINE3, joint::NECK, joint::HEAD, joint::LEFT_COLLAR, joint::RIGHT_COLLAR] {
        local[j] = in_range(rng, j, 1.0);
    }
    for arm in 0..2 {
        let [s, e, _] = LIMB_JOINTS[arm];
        local[s] = rng.rotation(2.5);
        let hinge = DVec3::from_array(ROM[e].hinge_axis);
        local[e] = DQuat::from_axis_angle(hinge, (least_elbow_deg + rng.next() * (140.0 - least_elbow_deg)).to_radians());
    }
    local
}

#[test]
fn a_torso_that_leaves_the_wrists_out_of_reach_bends_until_they_are_on_target() {
    let body = Body::default_adult();
    let rig = Rig::from_offsets(&body.offsets).unwrap();
    let mut rng = Rng(0x9E37_79B9_7F4A_7C15);
    let mut out = [0.0; body_output::LEN];
    let (mut cases, mut missed_before, mut missed, mut worst, mut worst_foot) = (0, 0, 0, 0.0f64, 0.0f64);
    for _ in 0..3000 {
        // The truth: a body the ranges allow. Given: an upright torso with the same heading.
        let truth = random_body(&mut rng, 0.5, 0.0);
        let (p, _) = fk(&body.offsets, DVec3::new(0.0, 1.0, 0.0), &truth);
        let wrists = [p[LIMB_JOINTS[0][2]], p[LIMB_JOINTS[1][2]]];
        // The feet where the true body has them (five-point ankle trackers, planted feet).
        let ankles = [p[LIMB_JOINTS[2][2]], p[LIMB_JOINTS[3][2]]];
        let mut given = [DQuat::IDENTITY; JOINT_COUNT];
        given[0] = DQuat::from_rotation_y(truth[0].to_euler(glam::EulerRot::YXZ).0);
        let before = input_with_ankles(&given, p[joint::HEAD], wrists, ankles, reach_assist::COLLARS);
        rig.solve(&before, &mut out, None);
        let miss_before = (0..2).map(|a| (at(&out, LIMB_JOINTS[a][2]) - wrists[a]).length()).fold(0.0, f64::max);
        let feet_before: [f64; 2] = std::array::from_fn(|k| (at(&out, LIMB_JOINTS[2 + k][2]) - ankles[k]).length());
        let inp = input_with_ankles(&given, p[joint::HEAD], wrists, ankles, reach_assist::TORSO);
        Rig::validate(&inp).unwrap();
        rig.solve(&inp, &mut out, None);
        let miss = (0..2).map(|a| (at(&out, LIMB_JOINTS[a][2]) - wrists[a]).length()).fold(0.0, f64::max);
        // The bend moves the hips (the head stays): how much farther a foot ends from its target.
        for k in 0..2 {
            let foot = (at(&out, LIMB_JOINTS[2 + k][2]) - ankles[k]).length();
            worst_foot = worst_foot.max(foot - feet_before[k]);
        }
        cases += 1;
        missed_before += (miss_before > 1e-3) as usize;
        missed += (miss > 1e-3) as usize;
        worst = worst.max(miss);
        // The head stays on its target; spine, neck and head stay within their ranges.
        assert!((at(&out, joint::HEAD) - p[joint::HEAD]).length() < 1e-9);
        for j in SPINE {
            assert!(ball_in_range(local_of(&out, j), &ROM[j]), "joint {j} out of its range");
        }
    }
    eprintln!("torso bend: {missed_before} of {cases} missed without it, {missed} with it (worst {worst:.4} m); a foot at most {worst_foot:.3} m farther");
    // An upright torso misses a third of them; the bend reaches at least 99.9 %.
    assert!(missed_before > cases / 5, "{missed_before} of {cases} missed without the bend");
    assert!(missed * 1000 <= cases, "{missed} of {cases} missed by more than 1 mm (worst {worst} m)");
}

#[test]
fn within_reach_the_torso_is_not_touched() {
    let body = Body::default_adult();
    let rig = Rig::from_offsets(&body.offsets).unwrap();
    let mut rng = Rng(7);
    let (mut a, mut b) = ([0.0; body_output::LEN], [0.0; body_output::LEN]);
    for _ in 0..500 {
        let truth = random_body(&mut rng, 0.3, 5.0);
        let (p, _) = fk(&body.offsets, DVec3::new(0.0, 1.0, 0.0), &truth);
        let wrists = [p[LIMB_JOINTS[0][2]], p[LIMB_JOINTS[1][2]]];
        // The true torso reaches its own wrists (elbows bent: not at the edge of reach): the bend
        // changes nothing, bit for bit.
        rig.solve(&input(&truth, p[joint::HEAD], wrists, reach_assist::COLLARS), &mut a, None);
        rig.solve(&input(&truth, p[joint::HEAD], wrists, reach_assist::TORSO), &mut b, None);
        assert_eq!(a, b);
    }
}

#[test]
fn reaching_low_from_an_upright_torso_keeps_the_head_looking_where_it_looked() {
    let body = Body::default_adult();
    let rig = Rig::from_offsets(&body.offsets).unwrap();
    // The truth: spine and neck flexed forward, arms hanging: hands low in front.
    let mut truth = [DQuat::IDENTITY; JOINT_COUNT];
    for (j, deg) in [(joint::SPINE1, 40.0), (joint::SPINE2, 35.0), (joint::SPINE3, 25.0), (joint::NECK, 30.0)] {
        truth[j] = DQuat::from_rotation_x(f64::to_radians(deg));
    }
    truth[joint::LEFT_SHOULDER] = DQuat::from_rotation_z(-1.2);
    truth[joint::RIGHT_SHOULDER] = DQuat::from_rotation_z(1.2);
    let (p, _) = fk(&body.offsets, DVec3::new(0.0, 0.9, 0.0), &truth);
    let wrists = [p[LIMB_JOINTS[0][2]], p[LIMB_JOINTS[1][2]]];
    let given = [DQuat::IDENTITY; JOINT_COUNT];
    let mut out = [0.0; body_output::LEN];
    rig.solve(&input(&given, p[joint::HEAD], wrists, reach_assist::COLLARS), &mut out, None);
    assert!((at(&out, LIMB_JOINTS[0][2]) - wrists[0]).length() > 0.05, "out of reach of the upright torso");
    rig.solve(&input(&given, p[joint::HEAD], wrists, reach_assist::TORSO), &mut out, None);
    for a in 0..2 {
        assert!((at(&out, LIMB_JOINTS[a][2]) - wrists[a]).length() < 1e-6);
    }
    // The head joint's world rotation turns less than the chest's (turned back within its range).
    let (_, r) = fk(&body.offsets, DVec3::ZERO, &std::array::from_fn(|j| local_of(&out, j)));
    let head_turn = r[joint::HEAD].angle_between(DQuat::IDENTITY);
    let chest_turn = r[joint::SPINE3].angle_between(DQuat::IDENTITY);
    assert!(chest_turn > 0.2 && head_turn < chest_turn - 0.2, "head {head_turn} rad, chest {chest_turn} rad");
}

/// The largest joint step between consecutive frames while the left target sweeps from within
/// reach down past where a body can reach, in steps of `step` m.
fn largest_joint_step(rig: &Rig, step: f64) -> f64 {
    let head = DVec3::new(0.0, 1.5, 0.0);
    let given = [DQuat::IDENTITY; JOINT_COUNT];
    let mut out = [0.0; body_output::LEN];
    let mut last: Option<[DVec3; JOINT_COUNT]> = None;
    let mut largest = 0.0f64;
    let n = (0.6 / step).round() as usize;
    for k in 0..=n {
        let wrists = [DVec3::new(0.3, 1.0 - step * k as f64, 0.3), DVec3::new(-0.3, 0.9, 0.1)];
        rig.solve(&input(&given, head, wrists, reach_assist::TORSO), &mut out, None);
        let now: [DVec3; JOINT_COUNT] = std::array::from_fn(|j| at(&out, j));
        if let Some(prev) = last {
            largest = (0..JOINT_COUNT).map(|j| (now[j] - prev[j]).length()).fold(largest, f64::max);
        }
        last = Some(now);
    }
    largest
}

#[test]
fn the_bend_is_continuous_in_the_target() {
    // A jump would stay as large at a finer step; a continuous bend's steps shrink with it. (Near
    // the edge of what a body can reach the bend changes fast, as a knee does near straight: a
    // 1 mm target step moves the pelvis up to about a centimetre there.)
    let rig = Rig::from_offsets(&Body::default_adult().offsets).unwrap();
    let coarse = largest_joint_step(&rig, 1e-3);
    let fine = largest_joint_step(&rig, 1e-4);
    assert!(coarse < 0.02, "{coarse} m for a 1 mm step");
    assert!(fine < 0.5 * coarse, "{fine} m for 0.1 mm against {coarse} m for 1 mm");
}

#[test]
fn a_target_nothing_can_reach_bends_at_most_bend_max_within_the_ranges() {
    let body = Body::default_adult();
    let rig = Rig::from_offsets(&body.offsets).unwrap();
    let head = DVec3::new(0.0, 1.6, 0.0);
    let given = [DQuat::IDENTITY; JOINT_COUNT];
    let mut out = [0.0; body_output::LEN];
    for far in [DVec3::new(3.0, 1.0, 0.0), DVec3::new(0.0, -2.0, 0.5), DVec3::new(0.0, 1.6, -4.0), DVec3::new(0.0, 1.6 - 0.26, 0.0)] {
        rig.solve(&input(&given, head, [far, DVec3::new(-0.3, 1.0, 0.1)], reach_assist::TORSO), &mut out, None);
        assert!(out.iter().all(|v| v.is_finite()));
        let (_, r) = fk(&body.offsets, DVec3::ZERO, &std::array::from_fn(|j| local_of(&out, j)));
        assert!(r[joint::SPINE3].angle_between(DQuat::IDENTITY) <= BEND_MAX + 1e-9);
        for j in BEND_SHARES.map(|(j, _)| j).into_iter().chain([joint::NECK, joint::HEAD]) {
            assert!(ball_in_range(local_of(&out, j), &ROM[j]));
        }
        assert!((at(&out, joint::HEAD) - head).length() < 1e-9);
    }
}

#[test]
fn the_torso_bend_needs_the_root_from_the_head_and_only_0_1_2_are_modes() {
    let given = [DQuat::IDENTITY; JOINT_COUNT];
    let mut inp = input(&given, DVec3::new(0.0, 1.6, 0.0), [DVec3::ZERO, DVec3::ZERO], reach_assist::TORSO);
    assert!(Rig::validate(&inp).is_ok());
    inp[body_input::ROOT_FROM_HEAD] = 0.0;
    assert_eq!(Rig::validate(&inp), Err((SolveError::AssemblyInvalid, body_input::REACH_ASSIST)));
    inp[body_input::ROOT_FROM_HEAD] = 1.0;
    for bad in [3.0, 1.5, -1.0] {
        inp[body_input::REACH_ASSIST] = bad;
        assert_eq!(Rig::validate(&inp), Err((SolveError::AssemblyInvalid, body_input::REACH_ASSIST)));
    }
}

#[test]
fn the_range_projection_is_the_identity_inside_and_lands_inside() {
    let mut rng = Rng(11);
    for _ in 0..2000 {
        for j in [joint::SPINE1, joint::SPINE2, joint::SPINE3, joint::NECK, joint::HEAD] {
            let q = rng.rotation(2.0);
            let c = clamp_ball(q, &ROM[j]);
            assert!(ball_in_range(c, &ROM[j]));
            if ball_in_range(q, &ROM[j]) {
                assert!((c - q).length() < 1e-12 || (c + q).length() < 1e-12);
            }
        }
    }
}
