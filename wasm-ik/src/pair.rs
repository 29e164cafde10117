//! Two limb solves at once, one per lane of a 2-wide f64 vector (wasm `f64x2` when the module
//! is built with simd128; two plain f64 elsewhere, so native tests run the same code). The batch
//! entry point solves each frame's arms as one pair and its legs as another.
//!
//! Only the common case runs here: a planar limb (hinge perpendicular to both segments) whose
//! pose needs no range limit on the base twist, the end twist or the end swing, no aim and no
//! axis fallback. Target clamping (out of reach, too close) is handled lane-wise. When either
//! lane needs anything else the pair returns `None` and the caller solves both lanes with
//! `Limb::solve`. Every operation mirrors `Limb::solve` in the same order, so the results are the
//! same bit for bit (a property test checks it natively, a TypeScript test in wasm).

use crate::limb::{flags, Limb, LimbInput, LimbPose, LIMIT_TOLERANCE, MIN_AIM};
use glam::{DQuat, DVec3};
use std::ops::{Add, Mul, Neg, Sub};

#[cfg(all(target_arch = "wasm32", target_feature = "simd128"))]
mod lane {
    use core::arch::wasm32::*;

    #[derive(Clone, Copy)]
    pub struct F2(pub v128);
    /// Lane-wise comparison result.
    #[derive(Clone, Copy)]
    pub struct M2(v128);

    impl F2 {
        #[inline(always)]
        pub fn new(a: f64, b: f64) -> F2 {
            F2(f64x2(a, b))
        }
        #[inline(always)]
        pub fn splat(a: f64) -> F2 {
            F2(f64x2_splat(a))
        }
        #[inline(always)]
        pub fn lanes(self) -> [f64; 2] {
            [
                f64x2_extract_lane::<0>(self.0),
                f64x2_extract_lane::<1>(self.0),
            ]
        }
        #[inline(always)]
        pub fn sqrt(self) -> F2 {
            F2(f64x2_sqrt(self.0))
        }
        #[inline(always)]
        pub fn div(self, o: F2) -> F2 {
            F2(f64x2_div(self.0, o.0))
        }
        #[inline(always)]
        pub fn lt(self, o: F2) -> M2 {
            M2(f64x2_lt(self.0, o.0))
        }
        #[inline(always)]
        pub fn gt(self, o: F2) -> M2 {
            M2(f64x2_gt(self.0, o.0))
        }
        #[inline(always)]
        pub fn ge(self, o: F2) -> M2 {
            M2(f64x2_ge(self.0, o.0))
        }
        #[inline(always)]
        pub fn le(self, o: F2) -> M2 {
            M2(f64x2_le(self.0, o.0))
        }
        #[inline(always)]
        pub fn add(self, o: F2) -> F2 {
            F2(f64x2_add(self.0, o.0))
        }
        #[inline(always)]
        pub fn sub(self, o: F2) -> F2 {
            F2(f64x2_sub(self.0, o.0))
        }
        #[inline(always)]
        pub fn mul(self, o: F2) -> F2 {
            F2(f64x2_mul(self.0, o.0))
        }
        #[inline(always)]
        pub fn neg(self) -> F2 {
            F2(f64x2_neg(self.0))
        }
        #[inline(always)]
        pub fn nearest(self) -> F2 {
            F2(f64x2_nearest(self.0))
        }
    }
    impl M2 {
        #[inline(always)]
        pub fn select(self, yes: F2, no: F2) -> F2 {
            F2(v128_bitselect(yes.0, no.0, self.0))
        }
        #[inline(always)]
        pub fn and(self, o: M2) -> M2 {
            M2(v128_and(self.0, o.0))
        }
        #[inline(always)]
        pub fn or(self, o: M2) -> M2 {
            M2(v128_or(self.0, o.0))
        }
        #[inline(always)]
        pub fn not(self) -> M2 {
            M2(v128_not(self.0))
        }
        #[inline(always)]
        pub fn any(self) -> bool {
            v128_any_true(self.0)
        }
        #[inline(always)]
        pub fn lanes(self) -> [bool; 2] {
            [
                i64x2_extract_lane::<0>(self.0) != 0,
                i64x2_extract_lane::<1>(self.0) != 0,
            ]
        }
    }
}

#[cfg(not(all(target_arch = "wasm32", target_feature = "simd128")))]
mod lane {
    #[derive(Clone, Copy)]
    pub struct F2(pub [f64; 2]);
    #[derive(Clone, Copy)]
    pub struct M2([bool; 2]);

    macro_rules! zip {
        ($a:expr, $b:expr, $f:expr) => {
            [$f($a[0], $b[0]), $f($a[1], $b[1])]
        };
    }
    impl F2 {
        #[inline(always)]
        pub fn new(a: f64, b: f64) -> F2 {
            F2([a, b])
        }
        #[inline(always)]
        pub fn splat(a: f64) -> F2 {
            F2([a, a])
        }
        #[inline(always)]
        pub fn lanes(self) -> [f64; 2] {
            self.0
        }
        #[inline(always)]
        pub fn sqrt(self) -> F2 {
            F2([self.0[0].sqrt(), self.0[1].sqrt()])
        }
        #[inline(always)]
        pub fn div(self, o: F2) -> F2 {
            F2(zip!(self.0, o.0, |a: f64, b: f64| a / b))
        }
        #[inline(always)]
        pub fn lt(self, o: F2) -> M2 {
            M2(zip!(self.0, o.0, |a: f64, b: f64| a < b))
        }
        #[inline(always)]
        pub fn gt(self, o: F2) -> M2 {
            M2(zip!(self.0, o.0, |a: f64, b: f64| a > b))
        }
        #[inline(always)]
        pub fn ge(self, o: F2) -> M2 {
            M2(zip!(self.0, o.0, |a: f64, b: f64| a >= b))
        }
        #[inline(always)]
        pub fn le(self, o: F2) -> M2 {
            M2(zip!(self.0, o.0, |a: f64, b: f64| a <= b))
        }
        #[inline(always)]
        pub fn add(self, o: F2) -> F2 {
            F2(zip!(self.0, o.0, |a: f64, b: f64| a + b))
        }
        #[inline(always)]
        pub fn sub(self, o: F2) -> F2 {
            F2(zip!(self.0, o.0, |a: f64, b: f64| a - b))
        }
        #[inline(always)]
        pub fn mul(self, o: F2) -> F2 {
            F2(zip!(self.0, o.0, |a: f64, b: f64| a * b))
        }
        #[inline(always)]
        pub fn neg(self) -> F2 {
            F2([-self.0[0], -self.0[1]])
        }
        #[inline(always)]
        pub fn nearest(self) -> F2 {
            F2([self.0[0].round_ties_even(), self.0[1].round_ties_even()])
        }
    }
    impl M2 {
        #[inline(always)]
        pub fn select(self, yes: F2, no: F2) -> F2 {
            F2([
                if self.0[0] { yes.0[0] } else { no.0[0] },
                if self.0[1] { yes.0[1] } else { no.0[1] },
            ])
        }
        #[inline(always)]
        pub fn and(self, o: M2) -> M2 {
            M2(zip!(self.0, o.0, |a: bool, b: bool| a && b))
        }
        #[inline(always)]
        pub fn or(self, o: M2) -> M2 {
            M2(zip!(self.0, o.0, |a: bool, b: bool| a || b))
        }
        #[inline(always)]
        pub fn not(self) -> M2 {
            M2([!self.0[0], !self.0[1]])
        }
        #[inline(always)]
        pub fn any(self) -> bool {
            self.0[0] || self.0[1]
        }
        #[inline(always)]
        pub fn lanes(self) -> [bool; 2] {
            self.0
        }
    }
}

use lane::{F2, M2};

impl Add for F2 {
    type Output = F2;
    #[inline(always)]
    fn add(self, o: F2) -> F2 {
        F2::add(self, o)
    }
}
impl Sub for F2 {
    type Output = F2;
    #[inline(always)]
    fn sub(self, o: F2) -> F2 {
        F2::sub(self, o)
    }
}
impl Mul for F2 {
    type Output = F2;
    #[inline(always)]
    fn mul(self, o: F2) -> F2 {
        F2::mul(self, o)
    }
}
impl Neg for F2 {
    type Output = F2;
    #[inline(always)]
    fn neg(self) -> F2 {
        F2::neg(self)
    }
}

#[derive(Clone, Copy)]
struct V3 {
    x: F2,
    y: F2,
    z: F2,
}
#[derive(Clone, Copy)]
struct Q {
    x: F2,
    y: F2,
    z: F2,
    w: F2,
}

impl V3 {
    #[inline(always)]
    fn of(a: DVec3, b: DVec3) -> V3 {
        V3 {
            x: F2::new(a.x, b.x),
            y: F2::new(a.y, b.y),
            z: F2::new(a.z, b.z),
        }
    }
    #[inline(always)]
    fn add(self, o: V3) -> V3 {
        V3 {
            x: self.x + o.x,
            y: self.y + o.y,
            z: self.z + o.z,
        }
    }
    #[inline(always)]
    fn sub(self, o: V3) -> V3 {
        V3 {
            x: self.x - o.x,
            y: self.y - o.y,
            z: self.z - o.z,
        }
    }
    #[inline(always)]
    fn scale(self, s: F2) -> V3 {
        V3 {
            x: self.x * s,
            y: self.y * s,
            z: self.z * s,
        }
    }
    #[inline(always)]
    fn dot(self, o: V3) -> F2 {
        self.x * o.x + self.y * o.y + self.z * o.z
    }
    #[inline(always)]
    fn cross(self, o: V3) -> V3 {
        V3 {
            x: self.y * o.z - self.z * o.y,
            y: self.z * o.x - self.x * o.z,
            z: self.x * o.y - self.y * o.x,
        }
    }
    #[inline(always)]
    fn lane(self, i: usize) -> DVec3 {
        DVec3::new(self.x.lanes()[i], self.y.lanes()[i], self.z.lanes()[i])
    }
}

impl Q {
    #[inline(always)]
    fn of(a: DQuat, b: DQuat) -> Q {
        Q {
            x: F2::new(a.x, b.x),
            y: F2::new(a.y, b.y),
            z: F2::new(a.z, b.z),
            w: F2::new(a.w, b.w),
        }
    }
    #[inline(always)]
    fn conj(self) -> Q {
        Q {
            x: -self.x,
            y: -self.y,
            z: -self.z,
            w: self.w,
        }
    }
    #[inline(always)]
    fn v(self) -> V3 {
        V3 {
            x: self.x,
            y: self.y,
            z: self.z,
        }
    }
    #[inline(always)]
    fn scale(self, s: F2) -> Q {
        Q {
            x: self.x * s,
            y: self.y * s,
            z: self.z * s,
            w: self.w * s,
        }
    }
    /// Same expression as glam's `DQuat::mul_quat`.
    #[inline(always)]
    fn mul(self, r: Q) -> Q {
        let (x0, y0, z0, w0) = (self.x, self.y, self.z, self.w);
        let (x1, y1, z1, w1) = (r.x, r.y, r.z, r.w);
        Q {
            x: w0 * x1 + x0 * w1 + y0 * z1 - z0 * y1,
            y: w0 * y1 - x0 * z1 + y0 * w1 + z0 * x1,
            z: w0 * z1 + x0 * y1 - y0 * x1 + z0 * w1,
            w: w0 * w1 - x0 * x1 - y0 * y1 - z0 * z1,
        }
    }
    /// Same expression as glam's `DQuat::mul_vec3`.
    #[inline(always)]
    fn rotate(self, v: V3) -> V3 {
        let b = self.v();
        let b2 = b.dot(b);
        let two = F2::splat(2.0);
        v.scale(self.w * self.w - b2)
            .add(b.scale(v.dot(b) * two))
            .add(b.cross(v).scale(self.w * two))
    }
    /// The quaternion with w >= 0 (lane-wise), and the sign used.
    #[inline(always)]
    fn canonical(self) -> Q {
        let s = self
            .w
            .lt(F2::splat(0.0))
            .select(F2::splat(-1.0), F2::splat(1.0));
        self.scale(s)
    }
    #[inline(always)]
    fn lane(self, i: usize) -> DQuat {
        DQuat::from_xyzw(
            self.x.lanes()[i],
            self.y.lanes()[i],
            self.z.lanes()[i],
            self.w.lanes()[i],
        )
    }
}

/// Two limbs prepared for solving side by side: their constants, lane 0 from `a`, lane 1 from `b`.
pub struct Pair {
    twist_at_mid: bool,
    aims: [bool; 2],
    tiny: F2,
    l1sq_minus_l2sq: F2,
    two_l1: F2,
    a: F2,
    r_inv: F2,
    k_max: F2,
    k_min: F2,
    d_max: F2,
    d_min: F2,
    c0: F2,
    s0: F2,
    hinge: V3,
    n0: V3,
    half_sign: F2,
    swivel_frame: Q,
    rest_frame_inv: Q,
    o1: V3,
    o2: V3,
    o2n: V3,
    base_twist: [F2; 4],
    twist_ref_inv: Q,
    twist_axis: V3,
    end_twist: [F2; 4],
    swing_f: V3,
    swing_g: V3,
    swing_box: [F2; 4],
}

/// Twist about `axis` of canonical `q` inside the range with half-angle cos/sin `h`
/// (cos lo, sin lo, cos hi, sin hi).
#[inline(always)]
fn twist_inside(q: Q, axis: V3, h: &[F2; 4]) -> M2 {
    let y = q.v().dot(axis);
    let tol = F2::splat(LIMIT_TOLERANCE);
    (y * h[0] - q.w * h[1])
        .ge(-tol)
        .and((y * h[2] - q.w * h[3]).le(tol))
}

impl Pair {
    /// None unless both limbs are planar and of the same kind (both arms or both legs).
    pub fn new(a: &Limb, b: &Limb) -> Option<Pair> {
        let (pa, pb) = (a.planar?, b.planar?);
        if a.twist_at_mid != b.twist_at_mid {
            return None;
        }
        let f = |g: &dyn Fn(&Limb) -> f64| F2::new(g(a), g(b));
        let v = |g: &dyn Fn(&Limb) -> DVec3| V3::of(g(a), g(b));
        let half = |g: &dyn Fn(&Limb) -> [(f64, f64); 2]| {
            [
                F2::new(g(a)[0].0, g(b)[0].0),
                F2::new(g(a)[0].1, g(b)[0].1),
                F2::new(g(a)[1].0, g(b)[1].0),
                F2::new(g(a)[1].1, g(b)[1].1),
            ]
        };
        Some(Pair {
            twist_at_mid: a.twist_at_mid,
            aims: [a.aim != DVec3::ZERO, b.aim != DVec3::ZERO],
            tiny: f(&|l| 1e-9 * l.l1),
            l1sq_minus_l2sq: f(&|l| l.l1 * l.l1 - l.l2 * l.l2),
            two_l1: f(&|l| 2.0 * l.l1),
            a: f(&|l| l.a),
            r_inv: f(&|l| l.r_inv),
            k_max: f(&|l| l.k_max),
            k_min: f(&|l| l.k_min),
            d_max: f(&|l| l.d_max),
            d_min: f(&|l| l.d_min),
            c0: f(&|l| l.half0.0),
            s0: f(&|l| l.half0.1),
            hinge: v(&|l| l.hinge),
            n0: v(&|l| l.n0),
            half_sign: f(&|l| 0.5 * l.sign),
            swivel_frame: Q::of(pa.swivel_frame, pb.swivel_frame),
            rest_frame_inv: Q::of(pa.rest_frame_inv, pb.rest_frame_inv),
            o1: v(&|l| l.o1),
            o2: v(&|l| l.o2),
            o2n: v(&|l| l.o2n),
            base_twist: half(&|l| l.base_twist_half),
            twist_ref_inv: Q::of(a.twist_ref_inv, b.twist_ref_inv),
            twist_axis: v(&|l| l.twist_axis),
            end_twist: half(&|l| l.end_twist_half),
            swing_f: v(&|l| l.swing_f),
            swing_g: v(&|l| l.swing_g),
            swing_box: [
                f(&|l| l.swing1_sin[0]),
                f(&|l| l.swing1_sin[1]),
                f(&|l| l.swing2_sin[0]),
                f(&|l| l.swing2_sin[1]),
            ],
        })
    }

    /// Solve lane 0 on `ia` and lane 1 on `ib` without state. `None` when a lane needs a case
    /// this path leaves to `Limb::solve`.
    #[inline]
    pub fn solve(&self, ia: &LimbInput, ib: &LimbInput) -> Option<(LimbPose, LimbPose)> {
        let aimed = |i: &LimbInput| i.aim.length_squared() > MIN_AIM * MIN_AIM;
        if (self.aims[0] && aimed(ia)) || (self.aims[1] && aimed(ib)) {
            return None;
        }
        let one = F2::splat(1.0);
        let half = F2::splat(0.5);
        let rp = Q::of(ia.parent_rotation, ib.parent_rotation);
        let local = rp.conj().rotate(
            V3::of(ia.target_position, ib.target_position)
                .sub(V3::of(ia.base_position, ib.base_position)),
        );
        let dist2 = local.dot(local);
        let dist = dist2.sqrt();
        let mut rare = dist.gt(self.tiny).not();
        let n = local.scale(one.div(dist));

        // Hinge flexion from the distance, clamped to the reach (lane-wise).
        let k = (dist2 - self.a) * self.r_inv;
        let far = k.gt(self.k_max);
        let near = k.lt(self.k_min);
        let k = far.select(self.k_max, near.select(self.k_min, k));
        let d = far.select(self.d_max, near.select(self.d_min, dist));
        let cx = (half * (one + k)).sqrt();
        let sx = (half * (one - k)).sqrt();
        let hc = self.c0 * cx - self.s0 * sx;
        let hs = self.s0 * cx + self.c0 * sx;
        let h = self.hinge;
        let hinge_q = Q {
            x: h.x * hs,
            y: h.y * hs,
            z: h.z * hs,
            w: hc,
        };

        // Base rotation (the planar path of Limb::place).
        let cos_alpha = (self.l1sq_minus_l2sq + d * d).div(self.two_l1 * d);
        let cos_alpha = cos_alpha
            .gt(one)
            .select(one, cos_alpha.lt(-one).select(-one, cos_alpha));
        let cz = (half * (one + cos_alpha)).sqrt();
        let sz = (half * (one - cos_alpha)).sqrt();
        let c = self.n0.cross(n);
        let w = one + self.n0.dot(n);
        rare = rare
            .or(d.gt(self.tiny).not())
            .or(w.gt(F2::splat(1e-6)).not());
        if rare.any() {
            return None;
        }
        let arc = Q {
            x: c.x,
            y: c.y,
            z: c.z,
            w,
        }
        .scale((half.div(w)).sqrt());
        let phi = F2::new(ia.swivel, ib.swivel);
        let [ha, hb] = (self.half_sign * phi).lanes();
        let ((sa, ca), (sb, cb)) = (libm::sincos(ha), libm::sincos(hb));
        let (sxs, cxs) = (F2::new(sa, sb), F2::new(ca, cb));
        let spin_turn = Q {
            x: sxs * cz,
            y: -(sxs * sz),
            z: cxs * sz,
            w: cxs * cz,
        };
        let base_q = arc
            .mul(self.swivel_frame.mul(spin_turn))
            .mul(self.rest_frame_inv);
        if twist_inside(base_q.mul(self.twist_ref_inv).canonical(), self.twist_axis, &self.base_twist)
            .not()
            .any()
        {
            return None;
        }

        // The end joint.
        let base_world = rp.mul(base_q);
        let hinge_world = base_world.mul(hinge_q);
        let q_rel = hinge_world
            .conj()
            .mul(Q::of(ia.target_rotation, ib.target_rotation))
            .canonical();
        let o2n = self.o2n;
        let ty = q_rel.v().dot(o2n);
        // As glam's normalize of (o2n * ty, w), for the same rounding as Limb::solve.
        let t = Q {
            x: o2n.x * ty,
            y: o2n.y * ty,
            z: o2n.z * ty,
            w: q_rel.w,
        };
        let tn2 = t.x * t.x + t.y * t.y + t.z * t.z + t.w * t.w;
        if tn2.gt(F2::splat(1e-200)).not().any() {
            return None;
        }
        let twist_q = t.scale(one.div(tn2.sqrt()));
        let swing_q = twist_q.conj().mul(q_rel);
        let twist_ok = twist_inside(twist_q.canonical(), o2n, &self.end_twist);
        let sv = swing_q.v();
        let sf = sv.dot(self.swing_f);
        let sg = sv.dot(self.swing_g);
        let b = &self.swing_box;
        let tol = F2::splat(LIMIT_TOLERANCE);
        let box_ok = sf
            .ge(b[0] - tol)
            .and(sf.le(b[1] + tol))
            .and(sg.ge(b[2] - tol))
            .and(sg.le(b[3] + tol));
        if twist_ok.and(box_ok).not().any() {
            return None;
        }
        let (mid_q, end_q) = if self.twist_at_mid {
            (hinge_q.mul(twist_q), swing_q)
        } else {
            (hinge_q, twist_q.mul(swing_q))
        };
        let mid = V3::of(ia.base_position, ib.base_position).add(base_world.rotate(self.o1));
        let end = mid.add(hinge_world.rotate(self.o2));

        // Swivel into (-pi, pi] (no limit moved it here).
        let tau = F2::splat(std::f64::consts::TAU);
        let pi = F2::splat(std::f64::consts::PI);
        let wrapped = phi - tau * (phi.div(tau)).nearest();
        let wrapped = wrapped
            .le(-pi)
            .select(wrapped + tau, wrapped.gt(pi).select(wrapped - tau, wrapped));
        let swivel = phi.gt(-pi).and(phi.le(pi)).select(phi, wrapped).lanes();
        let (far, near) = (far.lanes(), near.lanes());
        let lane_flags = |i: usize| {
            (if far[i] { flags::TARGET_FAR } else { 0 })
                | (if near[i] { flags::TARGET_NEAR } else { 0 })
        };
        let (bq, mq, eq) = (base_q.canonical(), mid_q.canonical(), end_q.canonical());
        let pose = |i: usize| LimbPose {
            base_rotation: bq.lane(i),
            mid_rotation: mq.lane(i),
            end_rotation: eq.lane(i),
            mid_position: mid.lane(i),
            end_position: end.lane(i),
            swivel: swivel[i],
            flags: lane_flags(i),
        };
        Some((pose(0), pose(1)))
    }
}
