//! Small rotation helpers on top of glam that the limb solver needs and glam does not offer:
//! swing-twist decomposition, angle wrapping, frame-to-frame rotations.

use glam::{DMat3, DQuat, DVec3};

/// Quaternion with a non-negative scalar part (q and -q are the same rotation).
#[inline]
pub fn canonical(q: DQuat) -> DQuat {
    if q.w < 0.0 {
        -q
    } else {
        q
    }
}

/// Twist angle of `q` about the unit `axis`, in (-pi, pi]: the rotation about `axis` left after
/// removing the swing that moves `axis` (q = twist * swing = swing' * twist, same angle).
#[inline]
pub fn twist_angle(q: DQuat, axis: DVec3) -> f64 {
    let q = canonical(q);
    let y = q.x * axis.x + q.y * axis.y + q.z * axis.z;
    if y.abs() < 1e-300 && q.w.abs() < 1e-300 {
        return 0.0;
    }
    wrap_angle(2.0 * y.atan2(q.w))
}

/// Wrap an angle into (-pi, pi] (no fmod: it is slow in wasm).
#[inline]
pub fn wrap_angle(a: f64) -> f64 {
    use std::f64::consts::{PI, TAU};
    if a > -PI && a <= PI {
        return a;
    }
    let r = a - TAU * (a / TAU).round_ties_even();
    if r <= -PI {
        r + TAU
    } else if r > PI {
        r - TAU
    } else {
        r
    }
}

/// Rotation that maps the orthonormal frame (a, b, a x b) onto (c, d, c x d).
/// `a`, `b` and `c`, `d` must each be unit and perpendicular.
#[inline]
pub fn frame_to_frame(a: DVec3, b: DVec3, c: DVec3, d: DVec3) -> DQuat {
    let from = DMat3::from_cols(a, b, a.cross(b));
    let to = DMat3::from_cols(c, d, c.cross(d));
    DQuat::from_mat3(&(to * from.transpose())).normalize()
}

/// `v` without its component along the unit `n`.
#[inline]
pub fn perpendicular(v: DVec3, n: DVec3) -> DVec3 {
    v - n * v.dot(n)
}

/// Hermite smoothstep from 1 at `edge0` down to 0 at `edge1` (edge0 < edge1).
#[inline]
pub fn falloff(x: f64, edge0: f64, edge1: f64) -> f64 {
    if x <= edge0 {
        1.0
    } else if x >= edge1 {
        0.0
    } else {
        let t = (x - edge0) / (edge1 - edge0);
        1.0 - t * t * (3.0 - 2.0 * t)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn wrap_angle_keeps_the_angle_mod_tau() {
        for &a in &[0.0, 3.0, -3.0, std::f64::consts::PI, 7.0, -7.0, 1e6, -1e6] {
            let w = wrap_angle(a);
            assert!(w > -std::f64::consts::PI && w <= std::f64::consts::PI);
            assert!(
                ((a - w) / std::f64::consts::TAU - ((a - w) / std::f64::consts::TAU).round()).abs()
                    < 1e-9
            );
        }
    }

    #[test]
    fn twist_of_pure_twist_is_its_angle() {
        let axis = DVec3::new(1.0, 2.0, -0.5).normalize();
        for &a in &[-3.0, -1.0, 0.0, 0.4, 2.9] {
            let q = DQuat::from_axis_angle(axis, a);
            assert!((twist_angle(q, axis) - a).abs() < 1e-12);
        }
    }
}
