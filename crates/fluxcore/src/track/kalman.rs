//! Constant-velocity Kalman filter of an object's centroid (Alg. 4 lines 1, 3 and 6).
//!
//! State `X = (x, y, vx, vy)` in pixels and pixels per frame, measurement `z = (x, y)`.
//! The process noise is the discrete white-noise-acceleration model: an acceleration of
//! standard deviation `q` pixels per frame squared, constant over a frame.

use nalgebra::{Matrix2, Matrix2x4, Matrix4, Matrix4x2, Vector2, Vector4};

/// A constant-velocity Kalman filter in the image plane.
#[derive(Debug, Clone, PartialEq)]
pub struct Kalman {
    /// State estimate `(x, y, vx, vy)`.
    state: Vector4<f64>,
    /// State covariance.
    cov: Matrix4<f64>,
    /// Process noise covariance per frame.
    q: Matrix4<f64>,
}

const F: Matrix4<f64> = Matrix4::new(
    1.0, 0.0, 1.0, 0.0, //
    0.0, 1.0, 0.0, 1.0, //
    0.0, 0.0, 1.0, 0.0, //
    0.0, 0.0, 0.0, 1.0,
);
const H: Matrix2x4<f64> = Matrix2x4::new(
    1.0, 0.0, 0.0, 0.0, //
    0.0, 1.0, 0.0, 0.0,
);

impl Kalman {
    /// A filter at `(x, y)` with velocity `(vx, vy)`. `position_sigma` and `velocity_sigma`
    /// are the standard deviations of the initial estimate, `accel_sigma` the process noise
    /// `q` (pixels per frame squared).
    pub fn new(
        position: (f64, f64),
        velocity: (f64, f64),
        position_sigma: f64,
        velocity_sigma: f64,
        accel_sigma: f64,
    ) -> Self {
        let (p, v) = (
            position_sigma * position_sigma,
            velocity_sigma * velocity_sigma,
        );
        let a = accel_sigma * accel_sigma;
        // G = (1/2, 1/2, 1, 1) per axis; Q = G G^T a.
        let q = Matrix4::new(
            a / 4.0,
            0.0,
            a / 2.0,
            0.0,
            0.0,
            a / 4.0,
            0.0,
            a / 2.0,
            a / 2.0,
            0.0,
            a,
            0.0,
            0.0,
            a / 2.0,
            0.0,
            a,
        );
        Kalman {
            state: Vector4::new(position.0, position.1, velocity.0, velocity.1),
            cov: Matrix4::from_diagonal(&Vector4::new(p, p, v, v)),
            q,
        }
    }

    /// Advances one frame: `X <- F X`, `P <- F P F^T + Q`.
    pub fn predict(&mut self) {
        self.state = F * self.state;
        self.cov = F * self.cov * F.transpose() + self.q;
    }

    /// Corrects with a measured position of standard deviation `sigma` pixels.
    pub fn update(&mut self, z: (f64, f64), sigma: f64) {
        let r = Matrix2::from_diagonal(&Vector2::new(sigma * sigma, sigma * sigma));
        let innovation = Vector2::new(z.0, z.1) - H * self.state;
        let s = H * self.cov * H.transpose() + r;
        // S is symmetric positive definite (R > 0); a failed inverse only happens for a
        // degenerate sigma of 0 with a singular P, and then the measurement is taken as is.
        let Some(s_inv) = s.try_inverse() else {
            self.state[0] = z.0;
            self.state[1] = z.1;
            return;
        };
        let k: Matrix4x2<f64> = self.cov * H.transpose() * s_inv;
        self.state += k * innovation;
        // Joseph form keeps P symmetric and positive semi-definite.
        let i_kh = Matrix4::identity() - k * H;
        self.cov = i_kh * self.cov * i_kh.transpose() + k * r * k.transpose();
    }

    /// Estimated position `(x, y)`.
    pub fn position(&self) -> (f64, f64) {
        (self.state[0], self.state[1])
    }

    /// Estimated velocity `(vx, vy)` in pixels per frame.
    pub fn velocity(&self) -> (f64, f64) {
        (self.state[2], self.state[3])
    }

    /// Standard deviation of the position estimate (the larger axis), pixels.
    pub fn position_sigma(&self) -> f64 {
        self.cov[(0, 0)].max(self.cov[(1, 1)]).max(0.0).sqrt()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn tracks_a_constant_velocity_target_and_coasts_on_it() {
        let mut k = Kalman::new((10.0, 20.0), (0.0, 0.0), 2.0, 5.0, 0.05);
        let (vx, vy) = (1.5, -0.5);
        for t in 1..=30 {
            k.predict();
            k.update((10.0 + vx * t as f64, 20.0 + vy * t as f64), 0.5);
        }
        let (ex, ey) = k.velocity();
        assert!(
            (ex - vx).abs() < 0.05 && (ey - vy).abs() < 0.05,
            "{ex} {ey}"
        );
        // Ten frames without measurements: the prediction follows the motion and the
        // uncertainty grows.
        let sigma0 = k.position_sigma();
        for _ in 0..10 {
            k.predict();
        }
        let (x, y) = k.position();
        assert!((x - (10.0 + vx * 40.0)).abs() < 1.0, "{x}");
        assert!((y - (20.0 + vy * 40.0)).abs() < 1.0, "{y}");
        assert!(k.position_sigma() > 2.0 * sigma0);
    }

    #[test]
    fn a_precise_measurement_dominates_a_vague_prior() {
        let mut k = Kalman::new((0.0, 0.0), (0.0, 0.0), 100.0, 1.0, 0.1);
        k.update((50.0, -30.0), 0.1);
        let (x, y) = k.position();
        assert!((x - 50.0).abs() < 0.01 && (y + 30.0).abs() < 0.01);
        // And a vague measurement barely moves a precise estimate.
        let mut k = Kalman::new((0.0, 0.0), (0.0, 0.0), 0.1, 1.0, 0.1);
        k.update((50.0, -30.0), 100.0);
        assert!(k.position().0.abs() < 0.1);
    }
}
