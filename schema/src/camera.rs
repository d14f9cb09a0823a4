//! Camera conventions. Internally a pose is camera-to-world, row-major 4×4, with
//! the OpenCV camera axes: +X right, +Y down, +Z forward (the viewing direction).
//! `transforms.json` (nerfstudio, instant-ngp, Blender) uses the OpenGL axes
//! (+X right, +Y up, looking along −Z); readers convert once, at ingest, with
//! [`opengl_to_opencv`], and writers convert back with [`opencv_to_opengl`].

use crate::record::Pose;

/// A 4×4 matrix, rows first.
pub type Matrix4 = [[f64; 4]; 4];

/// How far a rotation may be from orthonormal (max |RᵀR − I| entry) and still be
/// accepted as a rotation that lost precision in a text file.
pub const ORTHONORMAL_TOLERANCE: f64 = 1e-3;

/// Flips the camera's Y and Z axes: OpenGL camera-to-world → OpenCV.
pub fn opengl_to_opencv(c2w: &Matrix4) -> Matrix4 {
    let mut m = *c2w;
    for row in &mut m {
        row[1] = -row[1];
        row[2] = -row[2];
    }
    m
}

/// The inverse of [`opengl_to_opencv`] (the same flip).
pub fn opencv_to_opengl(c2w: &Matrix4) -> Matrix4 {
    opengl_to_opencv(c2w)
}

/// Checks that `m` is a finite rigid transform: bottom row 0 0 0 1, rotation
/// orthonormal within [`ORTHONORMAL_TOLERANCE`], determinant +1.
pub fn check_rigid(m: &Matrix4) -> Result<(), String> {
    if m.iter().flatten().any(|v| !v.is_finite()) {
        return Err("holds NaN or infinity".into());
    }
    let bottom = m[3];
    if bottom
        .iter()
        .zip([0.0, 0.0, 0.0, 1.0])
        .any(|(a, b)| (a - b).abs() > 1e-6)
    {
        return Err(format!("bottom row is {bottom:?}, not [0, 0, 0, 1]"));
    }
    let mut worst: f64 = 0.0;
    for i in 0..3 {
        for j in 0..3 {
            let dot: f64 = (0..3).map(|k| m[k][i] * m[k][j]).sum();
            let expected = if i == j { 1.0 } else { 0.0 };
            worst = worst.max((dot - expected).abs());
        }
    }
    if worst > ORTHONORMAL_TOLERANCE {
        return Err(format!(
            "rotation is not orthonormal (|RᵀR − I| up to {worst:.2e}, tolerance {ORTHONORMAL_TOLERANCE:.0e})"
        ));
    }
    let det = m[0][0] * (m[1][1] * m[2][2] - m[1][2] * m[2][1])
        - m[0][1] * (m[1][0] * m[2][2] - m[1][2] * m[2][0])
        + m[0][2] * (m[1][0] * m[2][1] - m[1][1] * m[2][0]);
    if det < 0.0 {
        return Err("rotation is a reflection (determinant −1)".into());
    }
    Ok(())
}

/// The record form of a camera-to-world matrix.
pub fn pose_record(c2w: &Matrix4) -> Pose {
    Pose {
        camera_to_world: c2w.iter().flatten().copied().collect(),
    }
}

/// The matrix of a pose record; `None` unless it holds 16 values.
pub fn pose_matrix(pose: &Pose) -> Option<Matrix4> {
    let v = &pose.camera_to_world;
    (v.len() == 16).then(|| std::array::from_fn(|r| std::array::from_fn(|c| v[r * 4 + c])))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn turn_z(deg: f64, t: [f64; 3]) -> Matrix4 {
        let (s, c) = deg.to_radians().sin_cos();
        [
            [c, -s, 0.0, t[0]],
            [s, c, 0.0, t[1]],
            [0.0, 0.0, 1.0, t[2]],
            [0.0, 0.0, 0.0, 1.0],
        ]
    }

    #[test]
    fn conversion_is_an_involution_that_keeps_the_centre() {
        let gl = turn_z(30.0, [1.0, 2.0, 3.0]);
        let cv = opengl_to_opencv(&gl);
        assert_eq!(opencv_to_opengl(&cv), gl);
        assert_eq!([cv[0][3], cv[1][3], cv[2][3]], [1.0, 2.0, 3.0]);
        // The OpenGL camera looks along its −Z; the OpenCV one along +Z: same ray.
        assert_eq!(cv[0][2], -gl[0][2]);
        check_rigid(&cv).unwrap();
        assert_eq!(pose_matrix(&pose_record(&cv)), Some(cv));
    }

    #[test]
    fn bad_poses_are_named() {
        let mut m = turn_z(10.0, [0.0; 3]);
        m[0][0] = f64::NAN;
        assert!(check_rigid(&m).unwrap_err().contains("NaN"));
        let mut m = turn_z(10.0, [0.0; 3]);
        m[0][0] *= 1.1;
        assert!(check_rigid(&m).unwrap_err().contains("orthonormal"));
        let mut m = turn_z(0.0, [0.0; 3]);
        m[2][2] = -1.0;
        assert!(check_rigid(&m).unwrap_err().contains("reflection"));
    }
}
