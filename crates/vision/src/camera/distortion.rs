//! Brown–Conrady lens distortion with OpenCV's five coefficients (`plumb_bob` in ROS):
//!
//! `r² = x² + y²`, `k = 1 + k1 r² + k2 r⁴ + k3 r⁶`,
//! `x_d = x k + 2 p1 x y + p2 (r² + 2x²)`, `y_d = y k + p1 (r² + 2y²) + 2 p2 x y`.
//!
//! Distortion is a closed form; undistortion is Newton's method on it with the analytic
//! Jacobian, converged to machine precision. Strong barrel distortion folds back on itself far
//! from the axis; [`BrownConrady::max_radius`] is where the radial map stops increasing, and
//! points beyond it are outside the model.

use nalgebra::{Matrix2, Vector2};

/// The five plumb-bob coefficients.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct BrownConrady {
    /// Radial, r².
    pub k1: f64,
    /// Radial, r⁴.
    pub k2: f64,
    /// Tangential.
    pub p1: f64,
    /// Tangential.
    pub p2: f64,
    /// Radial, r⁶.
    pub k3: f64,
}

/// Newton iterations before undistortion gives up (it converges in under ten in practice).
const MAX_NEWTON_STEPS: usize = 50;

impl BrownConrady {
    /// No distortion.
    pub fn none() -> Self {
        Self::default()
    }

    /// Whether every coefficient is zero.
    pub fn is_none(&self) -> bool {
        *self == Self::default()
    }

    /// Distorts a point of the normalised image plane.
    pub fn distort(&self, xy: &Vector2<f64>) -> Vector2<f64> {
        let (x, y) = (xy.x, xy.y);
        let r2 = x * x + y * y;
        let radial = 1.0 + r2 * (self.k1 + r2 * (self.k2 + r2 * self.k3));
        Vector2::new(
            x * radial + 2.0 * self.p1 * x * y + self.p2 * (r2 + 2.0 * x * x),
            y * radial + self.p1 * (r2 + 2.0 * y * y) + 2.0 * self.p2 * x * y,
        )
    }

    /// Jacobian of [`BrownConrady::distort`] at `xy`.
    pub fn jacobian(&self, xy: &Vector2<f64>) -> Matrix2<f64> {
        let (x, y) = (xy.x, xy.y);
        let r2 = x * x + y * y;
        let radial = 1.0 + r2 * (self.k1 + r2 * (self.k2 + r2 * self.k3));
        // d(radial)/d(r²).
        let slope = self.k1 + r2 * (2.0 * self.k2 + 3.0 * r2 * self.k3);
        let cross = 2.0 * x * y * slope + 2.0 * self.p1 * x + 2.0 * self.p2 * y;
        Matrix2::new(
            radial + 2.0 * x * x * slope + 2.0 * self.p1 * y + 6.0 * self.p2 * x,
            cross,
            cross,
            radial + 2.0 * y * y * slope + 6.0 * self.p1 * y + 2.0 * self.p2 * x,
        )
    }

    /// The normalised point that distorts to `distorted`, or `None` if Newton's method does not
    /// converge. Beyond the fold ([`BrownConrady::max_radius`]) a second, spurious preimage
    /// exists; callers that care check the result's radius against it.
    pub fn undistort(&self, distorted: &Vector2<f64>) -> Option<Vector2<f64>> {
        if self.is_none() {
            return Some(*distorted);
        }
        let tolerance = 1e-13 * (1.0 + distorted.norm());
        // Start from the radial factor at the distorted radius: within O(k1²r⁵) of the answer,
        // a step or two nearer than the distorted point itself.
        let r2 = distorted.norm_squared();
        let radial = 1.0 + r2 * (self.k1 + r2 * (self.k2 + r2 * self.k3));
        let mut xy = if radial > 0.5 {
            distorted / radial
        } else {
            *distorted
        };
        for _ in 0..MAX_NEWTON_STEPS {
            let residual = self.distort(&xy) - distorted;
            // The Jacobian is symmetric, [a b; b d]: solved in closed form.
            let j = self.jacobian(&xy);
            let (a, b, d) = (j[(0, 0)], j[(0, 1)], j[(1, 1)]);
            let det = a * d - b * b;
            if det.abs() < 1e-12 {
                return None;
            }
            let step = Vector2::new(
                d * residual.x - b * residual.y,
                a * residual.y - b * residual.x,
            ) / det;
            xy -= step;
            // Newton converges quadratically: after a step under 1e-8 the error is at the
            // rounding level, and a further step would change nothing.
            if step.norm() <= 1e-8 * (1.0 + xy.norm()) {
                break;
            }
        }
        ((self.distort(&xy) - distorted).norm() <= tolerance).then_some(xy)
    }

    /// The normalised radius up to which the radial map `r (1 + k1 r² + k2 r⁴ + k3 r⁶)` keeps
    /// increasing (infinite when it always does). Beyond it the model folds and is not used.
    pub fn max_radius(&self) -> f64 {
        // d/dr of the radial map: 1 + 3 k1 r² + 5 k2 r⁴ + 7 k3 r⁶, a cubic in s = r².
        let slope = |s: f64| 1.0 + s * (3.0 * self.k1 + s * (5.0 * self.k2 + s * 7.0 * self.k3));
        // Scan s up to 100 (r = 10, 84° off axis: beyond any lens this model describes).
        let (mut lo, steps) = (0.0, 10_000);
        let ds = 100.0 / steps as f64;
        for i in 1..=steps {
            let s = i as f64 * ds;
            if slope(s) <= 0.0 {
                let mut hi = s;
                for _ in 0..100 {
                    let mid = 0.5 * (lo + hi);
                    if slope(mid) > 0.0 {
                        lo = mid;
                    } else {
                        hi = mid;
                    }
                }
                return lo.sqrt();
            }
            lo = s;
        }
        f64::INFINITY
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use approx::assert_relative_eq;

    fn lens() -> BrownConrady {
        BrownConrady {
            k1: -0.28,
            k2: 0.093,
            p1: 0.0012,
            p2: -0.0007,
            k3: -0.014,
        }
    }

    #[test]
    fn jacobian_matches_finite_differences() {
        let d = lens();
        let h = 1e-7;
        for &(x, y) in &[(0.1, -0.2), (-0.4, 0.3), (0.0, 0.0), (0.5, 0.45)] {
            let p = Vector2::new(x, y);
            let j = d.jacobian(&p);
            let dx = (d.distort(&(p + Vector2::new(h, 0.0)))
                - d.distort(&(p - Vector2::new(h, 0.0))))
                / (2.0 * h);
            let dy = (d.distort(&(p + Vector2::new(0.0, h)))
                - d.distort(&(p - Vector2::new(0.0, h))))
                / (2.0 * h);
            assert_relative_eq!(j.column(0).into_owned(), dx, epsilon = 1e-7);
            assert_relative_eq!(j.column(1).into_owned(), dy, epsilon = 1e-7);
        }
    }

    #[test]
    fn undistort_inverts_distort_inside_the_fold() {
        let d = lens();
        let limit = d.max_radius();
        assert!(limit.is_finite() && limit > 0.8, "fold radius {limit}");
        for i in -10..=10 {
            for j in -10..=10 {
                let p = Vector2::new(i as f64 * 0.06, j as f64 * 0.05);
                if p.norm() > 0.95 * limit {
                    continue;
                }
                let back = d.undistort(&d.distort(&p)).unwrap();
                assert!((back - p).norm() < 1e-14, "{p:?} -> {back:?}");
            }
        }
    }

    #[test]
    fn fold_radius_is_where_the_radial_map_turns() {
        let d = BrownConrady {
            k1: -0.3,
            ..BrownConrady::none()
        };
        // r (1 − 0.3 r²) peaks at r² = 1/0.9.
        assert_relative_eq!(d.max_radius(), (1.0f64 / 0.9).sqrt(), epsilon = 1e-12);
        assert!(
            BrownConrady {
                k1: 0.1,
                ..BrownConrady::none()
            }
            .max_radius()
            .is_infinite()
        );
        assert!(BrownConrady::none().max_radius().is_infinite());
    }
}
