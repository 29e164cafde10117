//! Small rotation helpers on top of glam that the limb solver needs and glam does not offer:
//! swing-twist decomposition, rotation vectors restricted to a plane, and a circular clamp.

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

/// Wrap an angle into (-pi, pi].
#[inline]
pub fn wrap_angle(a: f64) -> f64 {
    let two_pi = std::f64::consts::TAU;
    let mut r = a % two_pi;
    if r > std::f64::consts::PI {
        r -= two_pi;
    } else if r <= -std::f64::consts::PI {
        r += two_pi;
    }
    r
}

/// Clamp an angle to [lo, hi] on the circle: an angle outside goes to the bound nearer along
/// the circle. Returns the clamped angle and whether it moved.
#[inline]
pub fn clamp_circular(a: f64, lo: f64, hi: f64) -> (f64, bool) {
    if a >= lo && a <= hi {
        return (a, false);
    }
    let dlo = wrap_angle(a - lo).abs();
    let dhi = wrap_angle(a - hi).abs();
    (if dlo < dhi { lo } else { hi }, true)
}

/// Rotation vector (axis * angle, angle in [0, pi]) of a unit quaternion.
#[inline]
pub fn rotation_vector(q: DQuat) -> DVec3 {
    let q = canonical(q);
    let v = DVec3::new(q.x, q.y, q.z);
    let s = v.length();
    if s < 1e-300 {
        return DVec3::ZERO;
    }
    let angle = 2.0 * s.atan2(q.w);
    v * (angle / s)
}

/// Unit quaternion from a rotation vector.
#[inline]
pub fn from_rotation_vector(r: DVec3) -> DQuat {
    let angle = r.length();
    if angle < 1e-300 {
        return DQuat::IDENTITY;
    }
    DQuat::from_axis_angle(r / angle, angle)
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
    fn twist_of_pure_twist_is_its_angle() {
        let axis = DVec3::new(1.0, 2.0, -0.5).normalize();
        for &a in &[-3.0, -1.0, 0.0, 0.4, 2.9] {
            let q = DQuat::from_axis_angle(axis, a);
            assert!((twist_angle(q, axis) - a).abs() < 1e-12);
        }
    }

    #[test]
    fn circular_clamp_goes_to_nearer_bound_across_pi() {
        let (a, moved) = clamp_circular(3.1, -3.0, 0.0);
        assert!(moved);
        assert_eq!(a, -3.0);
        let (b, _) = clamp_circular(0.5, -3.0, 0.0);
        assert_eq!(b, 0.0);
    }

    #[test]
    fn rotation_vector_round_trip() {
        let r = DVec3::new(0.3, -1.2, 0.7);
        assert!((rotation_vector(from_rotation_vector(r)) - r).length() < 1e-12);
    }
}
