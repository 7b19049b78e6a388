//! Small fixed-size 3-D linear algebra: vectors, rotation matrices, unit quaternions — the one set
//! of 3-vector helpers of the workspace (`sim`, `demonstrators` and `recordings` use these too).
//!
//! Vectors are taken and returned by value (`[f64; 3]` is `Copy`). Rotation matrices are
//! row-major `[[f64; 3]; 3]`; their columns are the rotated frame's axes. Quaternions are
//! (w, x, y, z), as in [`crate::frame`] and MuJoCo.

/// A 3-vector (unit given by the field or name that holds it: sensor mm, sim m, ...).
pub type Vec3 = [f64; 3];
/// A unit quaternion (w, x, y, z).
pub type Quat = [f64; 4];

/// A rotation matrix, row-major; column k is the image of basis vector k.
pub type Mat3 = [[f64; 3]; 3];

/// The identity rotation.
pub const IDENTITY: Mat3 = [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]];

/// a + b.
pub fn add(a: Vec3, b: Vec3) -> Vec3 {
    [a[0] + b[0], a[1] + b[1], a[2] + b[2]]
}

/// a − b.
pub fn sub(a: Vec3, b: Vec3) -> Vec3 {
    [a[0] - b[0], a[1] - b[1], a[2] - b[2]]
}

/// s · a.
pub fn scale(a: Vec3, s: f64) -> Vec3 {
    [a[0] * s, a[1] * s, a[2] * s]
}

/// a · b.
pub fn dot(a: Vec3, b: Vec3) -> f64 {
    a[0] * b[0] + a[1] * b[1] + a[2] * b[2]
}

/// a × b.
pub fn cross(a: Vec3, b: Vec3) -> Vec3 {
    [a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]]
}

/// |a| = √(a₀² + a₁² + a₂²), summed in that order.
pub fn norm(a: Vec3) -> f64 {
    dot(a, a).sqrt()
}

/// |a − b|: [`norm`] of [`sub`], the same figure bit for bit (`x.powi(2)` and `x * x` round
/// alike).
pub fn dist(a: Vec3, b: Vec3) -> f64 {
    norm(sub(a, b))
}

/// a / |a|, or `None` when |a| ≤ `eps` (or not finite).
pub fn normalize(a: Vec3, eps: f64) -> Option<Vec3> {
    let n = norm(a);
    (n.is_finite() && n > eps).then(|| scale(a, 1.0 / n))
}

/// Column `k` of `m`.
pub fn col(m: &Mat3, k: usize) -> Vec3 {
    [m[0][k], m[1][k], m[2][k]]
}

/// The matrix with columns x, y, z.
pub fn from_cols(x: Vec3, y: Vec3, z: Vec3) -> Mat3 {
    [[x[0], y[0], z[0]], [x[1], y[1], z[1]], [x[2], y[2], z[2]]]
}

/// a · b.
pub fn mul(a: &Mat3, b: &Mat3) -> Mat3 {
    let mut m = [[0.0; 3]; 3];
    for (i, row) in m.iter_mut().enumerate() {
        for (j, v) in row.iter_mut().enumerate() {
            *v = a[i][0] * b[0][j] + a[i][1] * b[1][j] + a[i][2] * b[2][j];
        }
    }
    m
}

/// m · v.
pub fn mul_vec(m: &Mat3, v: Vec3) -> Vec3 {
    [
        m[0][0] * v[0] + m[0][1] * v[1] + m[0][2] * v[2],
        m[1][0] * v[0] + m[1][1] * v[1] + m[1][2] * v[2],
        m[2][0] * v[0] + m[2][1] * v[1] + m[2][2] * v[2],
    ]
}

/// mᵀ · v (the inverse rotation applied to v).
pub fn tmul_vec(m: &Mat3, v: Vec3) -> Vec3 {
    [
        m[0][0] * v[0] + m[1][0] * v[1] + m[2][0] * v[2],
        m[0][1] * v[0] + m[1][1] * v[1] + m[2][1] * v[2],
        m[0][2] * v[0] + m[1][2] * v[1] + m[2][2] * v[2],
    ]
}

/// mᵀ.
pub fn transpose(m: &Mat3) -> Mat3 {
    [[m[0][0], m[1][0], m[2][0]], [m[0][1], m[1][1], m[2][1]], [m[0][2], m[1][2], m[2][2]]]
}

/// Rotation by `angle` (rad) about the unit `axis` (Rodrigues).
pub fn axis_angle(axis: Vec3, angle: f64) -> Mat3 {
    let (s, c) = angle.sin_cos();
    let t = 1.0 - c;
    let [x, y, z] = axis;
    [
        [t * x * x + c, t * x * y - s * z, t * x * z + s * y],
        [t * x * y + s * z, t * y * y + c, t * y * z - s * x],
        [t * x * z - s * y, t * y * z + s * x, t * z * z + c],
    ]
}

/// Rotation about x.
pub fn rot_x(a: f64) -> Mat3 {
    let (s, c) = a.sin_cos();
    [[1.0, 0.0, 0.0], [0.0, c, -s], [0.0, s, c]]
}

/// Rotation about y.
pub fn rot_y(a: f64) -> Mat3 {
    let (s, c) = a.sin_cos();
    [[c, 0.0, s], [0.0, 1.0, 0.0], [-s, 0.0, c]]
}

/// Rotation about z.
pub fn rot_z(a: f64) -> Mat3 {
    let (s, c) = a.sin_cos();
    [[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]]
}

/// The rotation matrix of a unit quaternion (w, x, y, z); the quaternion is normalised first.
pub fn quat_to_mat(q: Quat) -> Mat3 {
    let n = (q[0] * q[0] + q[1] * q[1] + q[2] * q[2] + q[3] * q[3]).sqrt();
    let [w, x, y, z] = if n > 0.0 { [q[0] / n, q[1] / n, q[2] / n, q[3] / n] } else { [1.0, 0.0, 0.0, 0.0] };
    [
        [1.0 - 2.0 * (y * y + z * z), 2.0 * (x * y - w * z), 2.0 * (x * z + w * y)],
        [2.0 * (x * y + w * z), 1.0 - 2.0 * (x * x + z * z), 2.0 * (y * z - w * x)],
        [2.0 * (x * z - w * y), 2.0 * (y * z + w * x), 1.0 - 2.0 * (x * x + y * y)],
    ]
}

/// The unit quaternion (w ≥ 0) of a rotation matrix (Shepperd's method).
pub fn mat_to_quat(m: &Mat3) -> Quat {
    let tr = m[0][0] + m[1][1] + m[2][2];
    let q = if tr > 0.0 {
        let s = (tr + 1.0).sqrt() * 2.0;
        [0.25 * s, (m[2][1] - m[1][2]) / s, (m[0][2] - m[2][0]) / s, (m[1][0] - m[0][1]) / s]
    } else if m[0][0] > m[1][1] && m[0][0] > m[2][2] {
        let s = (1.0 + m[0][0] - m[1][1] - m[2][2]).sqrt() * 2.0;
        [(m[2][1] - m[1][2]) / s, 0.25 * s, (m[0][1] + m[1][0]) / s, (m[0][2] + m[2][0]) / s]
    } else if m[1][1] > m[2][2] {
        let s = (1.0 + m[1][1] - m[0][0] - m[2][2]).sqrt() * 2.0;
        [(m[0][2] - m[2][0]) / s, (m[0][1] + m[1][0]) / s, 0.25 * s, (m[1][2] + m[2][1]) / s]
    } else {
        let s = (1.0 + m[2][2] - m[0][0] - m[1][1]).sqrt() * 2.0;
        [(m[1][0] - m[0][1]) / s, (m[0][2] + m[2][0]) / s, (m[1][2] + m[2][1]) / s, 0.25 * s]
    };
    let n = (q[0] * q[0] + q[1] * q[1] + q[2] * q[2] + q[3] * q[3]).sqrt();
    let sign = if q[0] < 0.0 { -1.0 } else { 1.0 };
    [sign * q[0] / n, sign * q[1] / n, sign * q[2] / n, sign * q[3] / n]
}

/// Intrinsic x-y-z Euler angles (a, b, c) with m = Rx(a)·Ry(b)·Rz(c) (MuJoCo's order for joints
/// listed x, y, z in one body).
pub fn euler_xyz(m: &Mat3) -> [f64; 3] {
    let b = m[0][2].clamp(-1.0, 1.0).asin();
    let a = (-m[1][2]).atan2(m[2][2]);
    let c = (-m[0][1]).atan2(m[0][0]);
    [a, b, c]
}

/// Rx(a)·Ry(b)·Rz(c).
pub fn from_euler_xyz(e: [f64; 3]) -> Mat3 {
    mul(&mul(&rot_x(e[0]), &rot_y(e[1])), &rot_z(e[2]))
}

/// Signed angle (rad) of the rotation about the unit `axis` that takes `from` toward `to`, both
/// taken in the plane normal to `axis`.
pub fn signed_angle(from: Vec3, to: Vec3, axis: Vec3) -> f64 {
    dot(cross(from, to), axis).atan2(dot(from, to))
}

/// A right-handed orthonormal frame whose z is `z` and whose y is as close as possible to
/// `y_hint`; `None` when the two are (nearly) parallel or degenerate.
pub fn frame_from_zy(z: Vec3, y_hint: Vec3) -> Option<Mat3> {
    let z = normalize(z, 1e-12)?;
    let y = normalize(sub(y_hint, scale(z, dot(y_hint, z))), 1e-6)?;
    let x = cross(y, z);
    Some(from_cols(x, y, z))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn close(a: &Mat3, b: &Mat3, tol: f64) -> bool {
        (0..3).all(|i| (0..3).all(|j| (a[i][j] - b[i][j]).abs() <= tol))
    }

    #[test]
    fn quaternion_and_matrix_round_trip() {
        let m = from_euler_xyz([0.3, -0.7, 2.9]);
        let q = mat_to_quat(&m);
        assert!(close(&quat_to_mat(q), &m, 1e-12));
        // 90° about z.
        let q = mat_to_quat(&rot_z(std::f64::consts::FRAC_PI_2));
        let h = std::f64::consts::FRAC_1_SQRT_2;
        assert!((q[0] - h).abs() < 1e-12 && (q[3] - h).abs() < 1e-12);
    }

    #[test]
    fn euler_angles_invert_their_matrix() {
        for e in [[0.1, 0.2, 0.3], [-0.75, 0.75, -0.5], [0.0, -1.2, 3.0]] {
            let back = euler_xyz(&from_euler_xyz(e));
            for k in 0..3 {
                assert!((back[k] - e[k]).abs() < 1e-12, "{e:?} -> {back:?}");
            }
        }
    }

    #[test]
    fn axis_angle_matches_the_elementary_rotations() {
        assert!(close(&axis_angle([1.0, 0.0, 0.0], 0.4), &rot_x(0.4), 1e-15));
        assert!(close(&axis_angle([0.0, 1.0, 0.0], -1.1), &rot_y(-1.1), 1e-15));
        assert!(close(&axis_angle([0.0, 0.0, 1.0], 2.0), &rot_z(2.0), 1e-15));
        // Flexion about +x takes the finger axis z toward −y.
        let d = mul_vec(&rot_x(0.5), [0.0, 0.0, 1.0]);
        assert!(d[1] < 0.0 && (signed_angle([0.0, 0.0, 1.0], d, [1.0, 0.0, 0.0]) - 0.5).abs() < 1e-15);
    }
}
