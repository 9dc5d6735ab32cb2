//! The translational optical flow `W = (V − V_T)/d` from tracked bearings (body frame).
//!
//! A deck point seen along the unit bearing `p` moves on the sphere as
//! `ṗ = −Ω × p − cos θ π_p W`, with θ the angle between `p` and the deck normal η and
//! `π_p = I − p pᵀ`. Each tracked point gives its bearing at the previous and at this frame;
//! `ṗ ≈ (p₁ − p₀)/Δt` at the midpoint bearing. Derotation uses the gyro rate averaged over the
//! frame interval (`None` leaves the rotation in, for comparison).
//!
//! Two estimators:
//! - [`FlowEstimator::Annulus`], the paper's: the flow integrated over the annulus
//!   `θ0 ≤ θ ≤ θ1`, `φ_w = ∫ ṗ dS`, then `W = −Λ⁻¹(φ_w + ∫ Ω × p dS)` with `Λ = ∫ cos θ π_p dS`.
//!   Over the whole annulus `Λ = diag(a, a, b)` in η's frame and the rotation term is
//!   `(π/2)(cos 2θ0 − cos 2θ1) Ω × η` (DESIGN.md's corrected form, [`annulus_lambda`]). The
//!   integrals are taken over equal-area cells in `(cos θ, azimuth)`, each cell's points
//!   averaged; cells the camera does not see (or with no point) are left out of all three
//!   integrals alike, so a partial view stays unbiased.
//! - [`FlowEstimator::WeightedLeastSquares`]: each point gives `−cos θ π_p W = ṗ + Ω × p`, two
//!   independent equations; iteratively reweighted least squares with Tukey's biweight on a
//!   robust (MAD) scale, so outliers such as points on the moving sea or bad tracks carry no
//!   weight.

use nalgebra::{Matrix3, Vector3};

/// Which estimator computes `W`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum FlowEstimator {
    /// The paper's annulus integral.
    Annulus,
    /// Robust weighted least squares over the tracked points.
    WeightedLeastSquares,
}

impl FlowEstimator {
    /// The name written in outputs and accepted in configurations.
    pub fn name(self) -> &'static str {
        match self {
            Self::Annulus => "annulus",
            Self::WeightedLeastSquares => "wls",
        }
    }
}

/// One tracked point: its unit bearing (body frame) at the previous frame and at this one.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BearingPair {
    /// At the previous frame.
    pub previous: Vector3<f64>,
    /// At this frame.
    pub current: Vector3<f64>,
}

/// What the estimators need besides the points.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FlowContext {
    /// Time between the two frames (s).
    pub interval_s: f64,
    /// Deck normal in the body frame at the interval's midpoint (unit).
    pub eta_in_body: Vector3<f64>,
    /// Body rate averaged over the interval (rad/s); `None`: no derotation.
    pub gyro_in_body_radps: Option<Vector3<f64>>,
    /// Annulus half-angles (rad).
    pub inner_rad: f64,
    /// Outer half-angle (rad).
    pub outer_rad: f64,
}

/// The estimate, and how many points it rests on.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FlowEstimate {
    /// `W` in the body frame (1/s).
    pub w_in_body_per_s: Vector3<f64>,
    /// Points that carried weight (inliers, or points in covered cells).
    pub points_used: usize,
}

/// The paper's `a` and `b` of `Λ = diag(a, a, b)` for the annulus `θ0..θ1` (DESIGN.md).
pub fn annulus_lambda(inner_rad: f64, outer_rad: f64) -> (f64, f64) {
    use std::f64::consts::PI;
    let (s0, s1) = (inner_rad.sin().powi(2), outer_rad.sin().powi(2));
    let (c0, c1) = (inner_rad.cos().powi(4), outer_rad.cos().powi(4));
    let a = PI * (s1 - s0) - PI / 4.0 * (s1 * s1 - s0 * s0);
    let b = PI * (s1 - s0) - PI / 2.0 * (c0 - c1);
    (a, b)
}

/// Midpoint bearing, its rate, and `cos θ`.
fn kinematics(
    pair: &BearingPair,
    context: &FlowContext,
) -> Option<(Vector3<f64>, Vector3<f64>, f64)> {
    let mid = (pair.previous + pair.current).try_normalize(1e-12)?;
    let rate = (pair.current - pair.previous) / context.interval_s;
    Some((mid, rate, context.eta_in_body.dot(&mid)))
}

/// `W` by the chosen estimator; `None` when the points do not determine it.
pub fn estimate_w(
    estimator: FlowEstimator,
    pairs: &[BearingPair],
    context: &FlowContext,
    scratch: &mut FlowScratch,
) -> Option<FlowEstimate> {
    if context.interval_s.is_nan() || context.interval_s <= 0.0 {
        return None;
    }
    match estimator {
        FlowEstimator::Annulus => annulus(pairs, context, scratch),
        FlowEstimator::WeightedLeastSquares => least_squares(pairs, context, scratch),
    }
}

/// Reusable buffers.
#[derive(Debug, Clone, Default)]
pub struct FlowScratch {
    residuals: Vec<f64>,
    sorted: Vec<f64>,
    counts: Vec<usize>,
}

/// Rings (equal steps of cos θ) and sectors of the annulus integral.
const RINGS: usize = 6;
const SECTORS: usize = 24;

fn annulus(
    pairs: &[BearingPair],
    context: &FlowContext,
    scratch: &mut FlowScratch,
) -> Option<FlowEstimate> {
    let eta = context.eta_in_body;
    let (cos_inner, cos_outer) = (context.inner_rad.cos(), context.outer_rad.cos());
    // Axes of η's frame, for the azimuth.
    let (e1, e2) = crate::centroid::plane_axes(&eta);
    // Each point stands for its cell's area shared among the cell's points; the three
    // integrals use the same weights point by point, so uneven coverage inside a cell does not
    // bias one against the others.
    let cell_of = |mid: &Vector3<f64>, cos_theta: f64| -> Option<usize> {
        if cos_theta > cos_inner || cos_theta < cos_outer {
            return None;
        }
        let ring = (((cos_inner - cos_theta) / (cos_inner - cos_outer)) * RINGS as f64) as usize;
        let azimuth = mid.dot(&e2).atan2(mid.dot(&e1)) + std::f64::consts::PI;
        let sector = ((azimuth / std::f64::consts::TAU) * SECTORS as f64) as usize;
        Some(ring.min(RINGS - 1) * SECTORS + sector.min(SECTORS - 1))
    };
    scratch.counts.clear();
    scratch.counts.resize(RINGS * SECTORS, 0);
    for pair in pairs {
        if let Some((mid, _, cos_theta)) = kinematics(pair, context)
            && let Some(cell) = cell_of(&mid, cos_theta)
        {
            scratch.counts[cell] += 1;
        }
    }
    let area = std::f64::consts::TAU * (cos_inner - cos_outer) / (RINGS * SECTORS) as f64;
    let (mut phi, mut lambda, mut rotation) =
        (Vector3::zeros(), Matrix3::zeros(), Vector3::zeros());
    let mut used = 0;
    let omega = context.gyro_in_body_radps.unwrap_or_else(Vector3::zeros);
    for pair in pairs {
        let Some((p, rate, cos_theta)) = kinematics(pair, context) else {
            continue;
        };
        let Some(cell) = cell_of(&p, cos_theta) else {
            continue;
        };
        let weight = area / scratch.counts[cell] as f64;
        phi += rate * weight;
        lambda += (Matrix3::identity() - p * p.transpose()) * (cos_theta * weight);
        rotation += omega.cross(&p) * weight;
        used += 1;
    }
    let w = -lambda.try_inverse()? * (phi + rotation);
    w.iter().all(|c| c.is_finite()).then_some(FlowEstimate {
        w_in_body_per_s: w,
        points_used: used,
    })
}

/// Tukey's biweight cut-off in robust standard deviations.
const TUKEY_C: f64 = 4.685;

fn least_squares(
    pairs: &[BearingPair],
    context: &FlowContext,
    scratch: &mut FlowScratch,
) -> Option<FlowEstimate> {
    let omega = context.gyro_in_body_radps.unwrap_or_else(Vector3::zeros);
    let solve = |weights: &dyn Fn(usize) -> f64| -> Option<Vector3<f64>> {
        let (mut normal, mut rhs) = (Matrix3::zeros(), Vector3::zeros());
        for (i, pair) in pairs.iter().enumerate() {
            let w = weights(i);
            if w <= 0.0 {
                continue;
            }
            let Some((p, rate, cos_theta)) = kinematics(pair, context) else {
                continue;
            };
            // A = −cos θ π_p; AᵀA = cos²θ π_p, Aᵀb = −cos θ π_p b.
            let projector = Matrix3::identity() - p * p.transpose();
            let b = rate + omega.cross(&p);
            normal += projector * (w * cos_theta * cos_theta);
            rhs -= projector * b * (w * cos_theta);
        }
        normal.try_inverse().map(|inverse| inverse * rhs)
    };
    let residual = |i: usize, w: &Vector3<f64>| -> f64 {
        kinematics(&pairs[i], context).map_or(f64::INFINITY, |(p, rate, cos_theta)| {
            let projector = Matrix3::identity() - p * p.transpose();
            (projector * w * (-cos_theta) - (rate + omega.cross(&p))).norm()
        })
    };
    let mut w = solve(&|_| 1.0)?;
    let mut used = pairs.len();
    for _ in 0..8 {
        scratch.residuals.clear();
        scratch
            .residuals
            .extend((0..pairs.len()).map(|i| residual(i, &w)));
        scratch.sorted.clear();
        scratch
            .sorted
            .extend(scratch.residuals.iter().copied().filter(|r| r.is_finite()));
        if scratch.sorted.len() < 3 {
            return None;
        }
        let middle = scratch.sorted.len() / 2;
        let median = *scratch
            .sorted
            .select_nth_unstable_by(middle, f64::total_cmp)
            .1;
        // A floor on the scale: noise-free synthetic tracks must not make every point an outlier.
        let scale = (1.4826 * median).max(1e-6);
        let residuals = &scratch.residuals;
        let weight = |i: usize| {
            let u = residuals[i] / (TUKEY_C * scale);
            if u < 1.0 { (1.0 - u * u).powi(2) } else { 0.0 }
        };
        used = (0..pairs.len()).filter(|&i| weight(i) > 0.0).count();
        let next = solve(&weight)?;
        let change = (next - w).norm();
        w = next;
        if change < 1e-9 * (1.0 + w.norm()) {
            break;
        }
    }
    w.iter().all(|c| c.is_finite()).then_some(FlowEstimate {
        w_in_body_per_s: w,
        points_used: used,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::f64::consts::PI;

    #[test]
    #[allow(
        clippy::approx_constant,
        reason = "1.1781 and 0.7854 are DESIGN.md's published figures, checked as printed"
    )]
    fn lambda_matches_numerical_integration_over_the_annulus() {
        let (t0, t1) = (PI / 6.0, PI / 3.0);
        let (a, b) = annulus_lambda(t0, t1);
        assert!(
            (a - 1.1781).abs() < 1e-4 && (b - 0.7854).abs() < 1e-4,
            "{a} {b}"
        );
        // Midpoint rule for ∫ cos θ π_p sin θ dθ dα, η = z.
        let (n_theta, n_alpha) = (400, 400);
        let mut lambda = Matrix3::zeros();
        let mut rotation_integral = Vector3::zeros();
        for i in 0..n_theta {
            let theta = t0 + (i as f64 + 0.5) * (t1 - t0) / n_theta as f64;
            for j in 0..n_alpha {
                let alpha = (j as f64 + 0.5) * 2.0 * PI / n_alpha as f64;
                let p = Vector3::new(
                    theta.sin() * alpha.cos(),
                    theta.sin() * alpha.sin(),
                    theta.cos(),
                );
                let d_area = theta.sin() * (t1 - t0) / n_theta as f64 * 2.0 * PI / n_alpha as f64;
                lambda += (Matrix3::identity() - p * p.transpose()) * (theta.cos() * d_area);
                rotation_integral += p * d_area;
            }
        }
        assert!((lambda[(0, 0)] - a).abs() < 1e-4 && (lambda[(1, 1)] - a).abs() < 1e-4);
        assert!((lambda[(2, 2)] - b).abs() < 1e-4);
        assert!(lambda[(0, 1)].abs() < 1e-9 && lambda[(0, 2)].abs() < 1e-9);
        // ∫ p dS = (π/2)(cos 2θ0 − cos 2θ1) η: the rotation term's factor.
        let factor = PI / 2.0 * ((2.0 * t0).cos() - (2.0 * t1).cos());
        assert!(
            (rotation_integral.z - factor).abs() < 1e-4 && rotation_integral.xy().norm() < 1e-9
        );
    }

    /// Bearing pairs of deck points under a known motion: camera at height `d` above a level
    /// plane, body velocity relative to the deck `v` and rate `omega` (body frame, η = z).
    fn synthetic_pairs(
        w: Vector3<f64>,
        omega: Vector3<f64>,
        dt: f64,
        count: usize,
    ) -> Vec<BearingPair> {
        let eta = Vector3::z();
        let mut state = 3u64;
        let mut uniform = || {
            state = state
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            (state >> 11) as f64 / (1u64 << 53) as f64
        };
        (0..count)
            .map(|_| {
                let theta = (0.2 + 1.0 * uniform()).min(1.3);
                let alpha = 2.0 * PI * uniform();
                let p = Vector3::new(
                    theta.sin() * alpha.cos(),
                    theta.sin() * alpha.sin(),
                    theta.cos(),
                );
                let rate =
                    -omega.cross(&p) - (Matrix3::identity() - p * p.transpose()) * w * eta.dot(&p);
                // Second-order accurate endpoints around the midpoint.
                let (a, b) = (
                    (p - rate * dt / 2.0).normalize(),
                    (p + rate * dt / 2.0).normalize(),
                );
                BearingPair {
                    previous: a,
                    current: b,
                }
            })
            .collect()
    }

    fn context(gyro: Option<Vector3<f64>>) -> FlowContext {
        FlowContext {
            interval_s: 1.0 / 30.0,
            eta_in_body: Vector3::z(),
            gyro_in_body_radps: gyro,
            inner_rad: 15f64.to_radians(),
            outer_rad: 75f64.to_radians(),
        }
    }

    #[test]
    fn both_estimators_recover_w_and_need_derotation() {
        let (w, omega) = (Vector3::new(0.3, -0.2, 0.1), Vector3::new(0.6, -0.8, 0.3));
        let pairs = synthetic_pairs(w, omega, 1.0 / 30.0, 2000);
        let mut scratch = FlowScratch::default();
        for estimator in [FlowEstimator::Annulus, FlowEstimator::WeightedLeastSquares] {
            let with = estimate_w(estimator, &pairs, &context(Some(omega)), &mut scratch).unwrap();
            let error = (with.w_in_body_per_s - w).norm();
            let without = estimate_w(estimator, &pairs, &context(None), &mut scratch).unwrap();
            let error_without = (without.w_in_body_per_s - w).norm();
            let tolerance = if estimator == FlowEstimator::Annulus {
                0.03
            } else {
                1e-3
            };
            assert!(error < tolerance * w.norm(), "{estimator:?}: error {error}");
            assert!(
                error_without > 10.0 * error,
                "{estimator:?}: {error_without} vs {error}"
            );
        }
    }

    #[test]
    fn least_squares_ignores_outliers_the_plain_mean_would_follow() {
        let (w, omega) = (Vector3::new(0.3, -0.2, 0.1), Vector3::new(0.2, 0.1, -0.3));
        let mut pairs = synthetic_pairs(w, omega, 1.0 / 30.0, 600);
        // A quarter of the points move with the sea: a different, large flow.
        let sea = synthetic_pairs(Vector3::new(-1.5, 1.0, 0.0), omega, 1.0 / 30.0, 200);
        pairs.extend(sea);
        let mut scratch = FlowScratch::default();
        let robust = estimate_w(
            FlowEstimator::WeightedLeastSquares,
            &pairs,
            &context(Some(omega)),
            &mut scratch,
        )
        .unwrap();
        assert!(
            (robust.w_in_body_per_s - w).norm() < 0.01 * w.norm(),
            "{:?}",
            robust.w_in_body_per_s
        );
        assert!(
            robust.points_used <= 620 && robust.points_used >= 580,
            "{}",
            robust.points_used
        );
        let annulus = estimate_w(
            FlowEstimator::Annulus,
            &pairs,
            &context(Some(omega)),
            &mut scratch,
        )
        .unwrap();
        assert!(
            (annulus.w_in_body_per_s - w).norm() > 0.2,
            "the integral has no outlier rejection"
        );
    }

    #[test]
    fn too_few_points_or_no_interval_give_none() {
        let mut scratch = FlowScratch::default();
        let pairs = synthetic_pairs(Vector3::new(0.1, 0.0, 0.0), Vector3::zeros(), 0.03, 1);
        assert!(
            estimate_w(
                FlowEstimator::WeightedLeastSquares,
                &pairs,
                &context(None),
                &mut scratch
            )
            .is_none()
        );
        assert!(estimate_w(FlowEstimator::Annulus, &[], &context(None), &mut scratch).is_none());
        let mut c = context(None);
        c.interval_s = 0.0;
        let pairs = synthetic_pairs(Vector3::new(0.1, 0.0, 0.0), Vector3::zeros(), 0.03, 100);
        assert!(
            estimate_w(
                FlowEstimator::WeightedLeastSquares,
                &pairs,
                &c,
                &mut scratch
            )
            .is_none()
        );
    }
}
