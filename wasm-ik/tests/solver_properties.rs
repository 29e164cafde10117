//! Property tests of the limb solver over random bodies, poses and targets.

use glam::{DQuat, DVec3};
use proptest::prelude::*;
use wasm_ik::body::{Body, SegmentOverrides};
use wasm_ik::ffi;
use wasm_ik::limb::{flags, input, output, spec, Limb, LimbInput};
use wasm_ik::pair;
use wasm_ik::skeleton::limb_spec;

fn unit3() -> impl Strategy<Value = DVec3> {
    (-1.0f64..1.0, -1.0f64..1.0, -1.0f64..1.0).prop_filter_map("non-zero", |(x, y, z)| {
        let v = DVec3::new(x, y, z);
        (v.length() > 0.1).then(|| v.normalize())
    })
}
fn rotation() -> impl Strategy<Value = DQuat> {
    (-1.0f64..1.0, -1.0f64..1.0, -1.0f64..1.0, -1.0f64..1.0).prop_filter_map(
        "non-zero",
        |(x, y, z, w)| {
            let q = DQuat::from_xyzw(x, y, z, w);
            (q.length() > 0.1).then(|| q.normalize())
        },
    )
}
/// A random person: height plus independent segment lengths, optionally a hinge axis tilted off
/// the anatomical one (a carrying angle), for one of the four limbs.
fn limb() -> impl Strategy<Value = (Limb, usize)> {
    (
        1.2f64..2.1,
        0.15f64..0.5,
        0.15f64..0.5,
        0.2f64..0.6,
        0.2f64..0.6,
        0usize..4,
        prop::option::of((unit3(), 0.0f64..0.17)),
    )
        .prop_map(|(h, ua, fa, th, sh, which, tilt)| {
            let o = SegmentOverrides {
                upper_arm: Some(ua),
                forearm: Some(fa),
                thigh: Some(th),
                shank: Some(sh),
                torso: None,
            };
            let body = Body::from_height(h, o).unwrap();
            let mut s = limb_spec(&body.offsets, which);
            if let Some((dir, angle)) = tilt {
                let a = DVec3::new(
                    s[spec::HINGE_AXIS],
                    s[spec::HINGE_AXIS + 1],
                    s[spec::HINGE_AXIS + 2],
                );
                let axis = dir.cross(a);
                if axis.length() > 1e-3 {
                    let t = DQuat::from_axis_angle(axis.normalize(), angle) * a;
                    s[spec::HINGE_AXIS..spec::HINGE_AXIS + 3].copy_from_slice(&t.to_array());
                }
            }
            (Limb::new(&s).unwrap(), which)
        })
}

fn within(a: [f64; 5], r: [[f64; 2]; 5], tol: f64) -> Result<(), String> {
    for i in 0..5 {
        if a[i] < r[i][0] - tol || a[i] > r[i][1] + tol {
            return Err(format!(
                "dof {i} = {} outside [{}, {}]",
                a[i], r[i][0], r[i][1]
            ));
        }
    }
    Ok(())
}

fn qclose(a: DQuat, b: DQuat, tol: f64) -> bool {
    a.dot(b).abs() > 1.0 - tol
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 3000, ..ProptestConfig::default() })]

    #[test]
    fn every_reachable_target_is_hit((limb, _) in limb(), parent in rotation(), base in unit3(), dir in unit3(), t in 0.0f64..=1.0,
                                     phi in -10.0f64..10.0, target_rot in rotation(), aim in prop::option::of(unit3())) {
        let (d0, d1) = limb.reach();
        let target = base + dir * (d0 + t * (d1 - d0));
        let inp = LimbInput { parent_rotation: parent, base_position: base, target_position: target, target_rotation: target_rot, swivel: phi, aim: aim.unwrap_or(DVec3::ZERO) };
        let pose = limb.solve(&inp, None);
        let err = (pose.end_position - target).length();
        prop_assert!(err < 1e-9, "end error {err}");
        prop_assert!(pose.flags & (flags::TARGET_FAR | flags::TARGET_NEAR) == 0 || t == 0.0 || t == 1.0);
    }

    #[test]
    fn pose_to_swivel_to_pose_is_identity((limb, _) in limb(), parent in rotation(), base in unit3(), dir in unit3(),
                                          swing_angle in 0.0f64..2.6, u in prop::array::uniform5(0.0f64..1.0)) {
        let r = limb.ranges();
        let pick = |i: usize| { let (lo, hi) = (r[i][0], r[i][1]); let m = 1e-6 * (hi - lo); lo + m + u[i] * (hi - lo - 2.0 * m) };
        let raw = limb.raw();
        let o1 = DVec3::new(raw[0], raw[1], raw[2]);
        let o2 = DVec3::new(raw[3], raw[4], raw[5]);
        let axis = dir.cross(o1.normalize());
        prop_assume!(axis.length() > 1e-3);
        let swing = DQuat::from_axis_angle(axis.normalize(), swing_angle);
        let angles = [pick(0), pick(1), pick(2), pick(3), pick(4)];
        let (base_q, mid_q, end_q) = limb.rotations_from_angles(swing, angles);
        let back = limb.joint_angles(base_q, mid_q, end_q);
        for k in 0..5 {
            prop_assert!((back[k] - angles[k]).abs() < 1e-9, "dof {k}: {} vs {}", back[k], angles[k]);
        }
        let mid = base + parent * (base_q * o1);
        let end = mid + parent * (base_q * (mid_q * o2));
        let end_world = parent * base_q * mid_q * end_q;
        let (phi, fl) = limb.swivel_from_pose(parent, base, mid, end, Some(parent * base_q));
        prop_assert_eq!(fl, 0);
        let pose = limb.solve(&LimbInput { parent_rotation: parent, base_position: base, target_position: end, target_rotation: end_world, swivel: phi, aim: DVec3::ZERO }, None);
        prop_assert!(qclose(pose.base_rotation, base_q, 1e-9), "base {:?} vs {:?}", pose.base_rotation, base_q);
        prop_assert!(qclose(pose.mid_rotation, mid_q, 1e-9), "mid {:?} vs {:?}", pose.mid_rotation, mid_q);
        prop_assert!(qclose(pose.end_rotation, end_q, 1e-9), "end {:?} vs {:?}", pose.end_rotation, end_q);
        prop_assert!((pose.mid_position - mid).length() < 1e-9, "mid {:?} vs {:?}, phi {}, flags {}, u {:?} swing {}", pose.mid_position, mid, phi, pose.flags, u, swing_angle);
        prop_assert!(pose.flags & !(flags::TARGET_FAR | flags::TARGET_NEAR) == 0, "flags {}", pose.flags);
    }

    #[test]
    fn outputs_stay_inside_the_ranges((limb, _) in limb(), parent in rotation(), base in unit3(), dir in unit3(), d in 0.0f64..1.5,
                                      phi in -10.0f64..10.0, target_rot in rotation(), aim in prop::option::of(unit3()), steps in 1usize..4) {
        let mut state = [0.0; 4];
        for s in 0..steps {
            let inp = LimbInput { parent_rotation: parent, base_position: base, target_position: base + dir * (d * (1.0 + 0.01 * s as f64)),
                                  target_rotation: target_rot, swivel: phi + s as f64, aim: aim.unwrap_or(DVec3::ZERO) };
            let pose = limb.solve(&inp, Some(&mut state));
            let a = limb.joint_angles(pose.base_rotation, pose.mid_rotation, pose.end_rotation);
            within(a, limb.ranges(), 1e-9).map_err(TestCaseError::fail)?;
        }
    }

    /// Every input the solver accepts (finite, positions and swivel within 1e6) gives finite
    /// output, including extremes: targets on the base or 2e6 m away, tiny and huge aims, the
    /// stateful variant, and limbs that fold onto themselves.
    #[test]
    fn accepted_input_gives_finite_output((limb, _) in limb(), parent in rotation(), base_scale in prop::sample::select(vec![0.0, 1.0, 1e6]),
                                          base_dir in unit3(), scale in prop::sample::select(vec![0.0, 1e-12, 1e-3, 1.0, 1e3, 1e6]),
                                          dir in unit3(), phi in prop::sample::select(vec![0.0, -1e6, 1e6, 3.14159]), target_rot in rotation(),
                                          aim_dir in unit3(), aim_scale in prop::sample::select(vec![0.0, 1e-300, 1e-12, 1.0, 1e5]), stateful in any::<bool>()) {
        let base = base_dir * base_scale;
        let target = (base - dir * scale).clamp(DVec3::splat(-1e6), DVec3::splat(1e6));
        let inp = LimbInput { parent_rotation: parent, base_position: base, target_position: target, target_rotation: target_rot, swivel: phi, aim: aim_dir * aim_scale };
        let mut state = [0.0; 4];
        for _ in 0..if stateful { 2 } else { 1 } {
            let pose = limb.solve(&inp, if stateful { Some(&mut state) } else { None });
            prop_assert!(pose.base_rotation.is_finite() && pose.mid_rotation.is_finite() && pose.end_rotation.is_finite());
            prop_assert!(pose.mid_position.is_finite() && pose.end_position.is_finite() && pose.swivel.is_finite());
            prop_assert!((pose.base_rotation.length() - 1.0).abs() < 1e-9 && (pose.end_rotation.length() - 1.0).abs() < 1e-9);
        }
    }

}

/// A limb input with its base at the origin, identity rotations and no aim.
fn from_origin(target: DVec3, swivel: f64) -> LimbInput {
    LimbInput {
        parent_rotation: DQuat::IDENTITY,
        base_position: DVec3::ZERO,
        target_position: target,
        target_rotation: DQuat::IDENTITY,
        swivel,
        aim: DVec3::ZERO,
    }
}

/// Put the default left arm in `slot` and return its spec and a valid input (identity rotations,
/// target 0.3 m out).
fn arm_in_slot(slot: u32) -> ([f64; spec::LEN], [f64; input::LEN]) {
    let s = limb_spec(&Body::default_adult().offsets, 0);
    assert_eq!(unsafe { ffi::ik_set_limb(slot, s.as_ptr()) }, 0);
    let mut good = [0.0; input::LEN];
    good[input::PARENT_ROTATION + 3] = 1.0;
    good[input::TARGET_POSITION] = 0.3;
    good[input::TARGET_ROTATION + 3] = 1.0;
    (s, good)
}

#[test]
fn non_finite_input_is_an_error_and_leaves_output_untouched() {
    let (s, good) = arm_in_slot(5);
    let expect = [
        (0, -10),
        (4, -11),
        (7, -12),
        (10, -13),
        (14, -14),
        (15, -15),
    ];
    for bad in [f64::NAN, f64::INFINITY, f64::NEG_INFINITY] {
        for (at, code) in expect {
            let mut inp = good;
            inp[at] = bad;
            let mut out = [7.0; output::LEN];
            let r = unsafe {
                ffi::ik_solve_limb(5, inp.as_ptr(), out.as_mut_ptr(), std::ptr::null_mut())
            };
            assert_eq!(r, code, "field {at} = {bad}");
            assert!(out.iter().all(|&x| x == 7.0));
        }
    }
    let mut out = [7.0; output::LEN];
    assert!(
        unsafe { ffi::ik_solve_limb(5, good.as_ptr(), out.as_mut_ptr(), std::ptr::null_mut()) }
            >= 0
    );
    let mut bad_spec = s;
    bad_spec[spec::HINGE_AXIS..spec::HINGE_AXIS + 3].copy_from_slice(&[0.0; 3]);
    assert_eq!(unsafe { ffi::ik_set_limb(6, bad_spec.as_ptr()) }, -4);
    bad_spec = s;
    bad_spec[spec::MID_OFFSET] = f64::NAN;
    assert_eq!(unsafe { ffi::ik_set_limb(6, bad_spec.as_ptr()) }, -1);
}

#[test]
fn a_limb_folded_onto_itself_stays_finite() {
    // Equal segments and a hinge that closes fully: the target on the base folds the limb flat.
    let body = Body::default_adult();
    let mut s = limb_spec(&body.offsets, 0);
    let upper = [s[0], s[1], s[2]];
    s[spec::END_OFFSET..spec::END_OFFSET + 3].copy_from_slice(&upper);
    s[spec::HINGE_RANGE + 1] = std::f64::consts::PI;
    let limb = Limb::new(&s).unwrap();
    assert!(limb.reach().0 < 1e-9);
    for target in [DVec3::ZERO, DVec3::new(1e-13, 0.0, 0.0)] {
        let pose = limb.solve(&from_origin(target, 0.3), None);
        assert!(
            pose.base_rotation.is_finite() && pose.end_position.is_finite(),
            "{pose:?}"
        );
        assert!(pose.end_position.length() < 1e-9);
    }
}

#[test]
fn absurd_positions_are_refused() {
    let (_, inp) = arm_in_slot(4);
    let mut out = [0.0; output::LEN];
    for (at, code) in [
        (input::BASE_POSITION, -11),
        (input::TARGET_POSITION, -12),
        (input::SWIVEL, -14),
        (input::AIM, -15),
    ] {
        let mut bad = inp;
        bad[at] = 2e6;
        assert_eq!(
            unsafe { ffi::ik_solve_limb(4, bad.as_ptr(), out.as_mut_ptr(), std::ptr::null_mut()) },
            code
        );
    }
    // Output over its own input is refused, not undefined behaviour.
    let mut both = [0.0; input::LEN + output::LEN];
    both[..input::LEN].copy_from_slice(&inp);
    let p = both.as_mut_ptr();
    assert_eq!(
        unsafe { ffi::ik_solve_limb(4, p, p.add(4), std::ptr::null_mut()) },
        -30
    );
}

#[test]
fn out_of_reach_points_at_target_fully_extended() {
    let body = Body::default_adult();
    let limb = Limb::new(&limb_spec(&body.offsets, 0)).unwrap();
    let target = DVec3::new(0.3, 2.0, 1.0);
    let pose = limb.solve(&from_origin(target, 0.0), None);
    assert!(pose.flags & flags::TARGET_FAR != 0);
    assert!((pose.end_position.normalize() - target.normalize()).length() < 1e-12);
    assert!((pose.end_position.length() - limb.reach().1).abs() < 1e-12);
    let near = limb.solve(
        &LimbInput {
            parent_rotation: DQuat::IDENTITY,
            base_position: DVec3::ZERO,
            target_position: DVec3::new(0.0, 0.0, 0.01),
            target_rotation: DQuat::IDENTITY,
            swivel: 0.0,
            aim: DVec3::ZERO,
        },
        None,
    );
    assert!(near.flags & flags::TARGET_NEAR != 0);
    assert!((near.end_position.normalize() - DVec3::Z).length() < 1e-12);
}

#[test]
fn near_straight_twist_stays_continuous_with_state() {
    // A straight arm whose swivel input is pure noise: with state, the upper-arm twist follows
    // the previous frame instead of jumping with the noise.
    let body = Body::default_adult();
    let limb = Limb::new(&limb_spec(&body.offsets, 0)).unwrap();
    let (_, reach) = limb.reach();
    let mut state = [0.0; 4];
    let mut prev: Option<DQuat> = None;
    let mut worst: f64 = 0.0;
    for i in 0..200 {
        let a = i as f64 * 0.01;
        let dir = DVec3::new(a.cos(), -0.3, a.sin()).normalize();
        let noise = ((i * 7919) % 13) as f64 - 6.0;
        let inp = LimbInput {
            parent_rotation: DQuat::IDENTITY,
            base_position: DVec3::ZERO,
            target_position: dir * reach * 0.9995,
            target_rotation: DQuat::IDENTITY,
            swivel: noise,
            aim: DVec3::ZERO,
        };
        let pose = limb.solve(&inp, Some(&mut state));
        if let Some(p) = prev {
            worst = worst.max(p.angle_between(pose.base_rotation));
        }
        prev = Some(pose.base_rotation);
    }
    assert!(
        worst < 0.05,
        "largest frame-to-frame base rotation {worst} rad"
    );
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 3000, ..ProptestConfig::default() })]

    /// The two-lane batch path gives exactly what `Limb::solve` gives, lane by lane, whenever it
    /// takes the case (and it must take in-range poses of the default bodies).
    #[test]
    fn pair_path_equals_solve(h in 1.3f64..2.0, arms in any::<bool>(), parents in (rotation(), rotation()), bases in (unit3(), unit3()),
                              dirs in (unit3(), unit3()), ts in (0.0f64..=1.0, 0.0f64..=1.0), phis in (-7.0f64..7.0, -7.0f64..7.0),
                              rots in (rotation(), rotation()), settle in any::<bool>()) {
        let body = Body::from_height(h, SegmentOverrides::default()).unwrap();
        let first = if arms { 0 } else { 2 };
        let la = Limb::new(&limb_spec(&body.offsets, first)).unwrap();
        let lb = Limb::new(&limb_spec(&body.offsets, first + 1)).unwrap();
        let mk = |l: &Limb, p: DQuat, b: DVec3, d: DVec3, t: f64, phi: f64, r: DQuat| {
            let (d0, d1) = l.reach();
            let mut i = LimbInput { parent_rotation: p, base_position: b, target_position: b + d * (0.9 * d0 + t * (1.1 * d1 - 0.9 * d0)), target_rotation: r, swivel: phi, aim: DVec3::ZERO };
            if settle {
                let s = l.solve(&i, None);
                i.target_rotation = p * s.base_rotation * s.mid_rotation * s.end_rotation;
            }
            i
        };
        let ia = mk(&la, parents.0, bases.0, dirs.0, ts.0, phis.0, rots.0);
        let ib = mk(&lb, parents.1, bases.1, dirs.1, ts.1, phis.1, rots.1);
        let (sa, sb) = (la.solve(&ia, None), lb.solve(&ib, None));
        match pair::Pair::new(&la, &lb).unwrap().solve(&ia, &ib) {
            Some((pa, pb)) => {
                for (p, s) in [(pa, sa), (pb, sb)] {
                    prop_assert_eq!(p.base_rotation.to_array(), s.base_rotation.to_array());
                    prop_assert_eq!(p.mid_rotation.to_array(), s.mid_rotation.to_array());
                    prop_assert_eq!(p.end_rotation.to_array(), s.end_rotation.to_array());
                    prop_assert_eq!(p.mid_position.to_array(), s.mid_position.to_array());
                    prop_assert_eq!(p.end_position.to_array(), s.end_position.to_array());
                    prop_assert_eq!(p.swivel, s.swivel);
                    prop_assert_eq!(p.flags, s.flags);
                }
            }
            None => {
                let limits = flags::BASE_TWIST_LIMIT | flags::END_TWIST_LIMIT | flags::END_SWING_LIMIT | flags::AXIS_FALLBACK;
                prop_assert!((sa.flags | sb.flags) & limits != 0 || !settle, "pair path declined an in-range pair: {} {}", sa.flags, sb.flags);
            }
        }
    }
}
