//! The centroid feature `q` from the red square's corners (the paper's section IV).
//!
//! Each corner pixel becomes a unit bearing `p_i` in the body frame (undistorted ray, turned
//! through the camera mount); with η = Rᵀe3 the deck normal in the body frame,
//! `q = mean_i p_i / (ηᵀ p_i)`, the centroid of the corners scaled to unit height. The points
//! `s_i = p_i / (ηᵀ p_i)` lie on a plane parallel to the deck, where the square stays a square:
//! with one corner missing it is completed as `s_k = s_{k−1} + s_{k+1} − s_{k+2}` (corner slots
//! go round the square in order).
//!
//! The same points give the height: two corners a side `s` apart on the deck are `s/d` apart on
//! that plane (`s√2/d` across a diagonal), so `d` follows from the square's known size.
//!
//! The deck's own normal follows from the four corners alone ([`deck_normal_from_square`]): the
//! corners `P_i = λ_i p_i` of a square (of any parallelogram) satisfy `P_0 + P_2 = P_1 + P_3`
//! (the diagonals bisect each other), three linear equations that fix the depths `λ_i` up to
//! one scale; the diagonals' cross product is then the plane's normal. This is the square's
//! homography reduced to what the law needs, η, without the attitude's level-deck assumption.

use nalgebra::{Matrix3, Point2, Vector2, Vector3};

use crate::camera::{CameraModel, CameraMount};

/// `q` in the body frame from corner pixels in cyclic order (`None` for a corner not seen);
/// `None` when fewer than three corners are seen or a corner's ray does not meet the deck.
pub fn centroid_feature(
    camera: &CameraModel,
    mount: &CameraMount,
    corners_px: &[Option<Point2<f64>>; 4],
    eta_in_body: &Vector3<f64>,
) -> Option<Vector3<f64>> {
    let mut scaled = scaled_corners(camera, mount, corners_px, eta_in_body)?;
    let seen = scaled.iter().filter(|s| s.is_some()).count();
    match seen {
        4 => {}
        3 => {
            let k = scaled.iter().position(Option::is_none)?;
            let at = |offset: usize| scaled[(k + offset) % 4];
            scaled[k] = Some(at(3)? + at(1)? - at(2)?);
        }
        _ => return None,
    }
    let sum = scaled.iter().flatten().fold(Vector3::zeros(), |a, s| a + s);
    Some(sum / 4.0)
}

/// Height above the deck (m) from the seen corners of a square of side `side_m`: the mean of
/// `s/|s_i − s_j|` over seen sides and `s√2/|s_i − s_j|` over seen diagonals. `None` with fewer
/// than two corners, or when a corner's ray does not meet the deck.
pub fn height_from_square(
    camera: &CameraModel,
    mount: &CameraMount,
    corners_px: &[Option<Point2<f64>>; 4],
    eta_in_body: &Vector3<f64>,
    side_m: f64,
) -> Option<f64> {
    let scaled = scaled_corners(camera, mount, corners_px, eta_in_body)?;
    let (mut sum, mut count) = (0.0, 0usize);
    for i in 0..4 {
        for j in i + 1..4 {
            let (Some(a), Some(b)) = (scaled[i], scaled[j]) else {
                continue;
            };
            let apart_m = if j - i == 2 {
                side_m * std::f64::consts::SQRT_2
            } else {
                side_m
            };
            let separation = (a - b).norm();
            if separation > 0.0 {
                sum += apart_m / separation;
                count += 1;
            }
        }
    }
    (count > 0).then(|| sum / count as f64)
}

/// `q` and the height (m) from landmarks at known places on the deck: each a pixel and its
/// position in the deck frame (m, x toward the bow, y to starboard, relative to the target
/// centre); at least two apart.
///
/// The landmarks' scaled bearings `s_i = p_i / (ηᵀ p_i)` lie on the plane `ηᵀs = 1`, where the
/// deck appears turned and shrunk by `1/d`: `s_i = q + R(φ) c_i / d` in a basis of that plane,
/// with `q` the image of the target centre. A least-squares similarity (Procrustes: the
/// centroids, then the rotation and the scale) gives `q` and `d` together. With the square's
/// four corners, whose deck positions sum to zero, `q` is exactly the paper's centroid of the
/// scaled corners ([`centroid_feature`]); with any other set it is the same quantity, the target
/// centre over the height, so the law's `q` stays continuous when the set changes.
/// `None` when a ray misses the deck or the landmarks do not fix a scale.
pub fn centroid_from_landmarks(
    camera: &CameraModel,
    mount: &CameraMount,
    landmarks: &[(Point2<f64>, Vector2<f64>)],
    eta_in_body: &Vector3<f64>,
) -> Option<(Vector3<f64>, f64)> {
    let eta = eta_in_body.try_normalize(1e-12)?;
    // Right-handed as the deck's (x, y, z down) is: no reflection between them.
    let (e1, e2) = plane_axes(&eta);
    let mut on_plane = Vec::with_capacity(landmarks.len());
    for (pixel, _) in landmarks {
        let bearing = mount.direction_in_body(&camera.pixel_to_ray(pixel)?.into_inner());
        let height = eta.dot(&bearing);
        if height <= 1e-9 {
            return None;
        }
        let scaled = bearing / height;
        on_plane.push(Vector2::new(e1.dot(&scaled), e2.dot(&scaled)));
    }
    let n = landmarks.len() as f64;
    let mean_image = on_plane.iter().sum::<Vector2<f64>>() / n;
    let mean_deck = landmarks.iter().map(|(_, c)| c).sum::<Vector2<f64>>() / n;
    let (mut dot, mut cross, mut spread) = (0.0, 0.0, 0.0);
    for (x, (_, c)) in on_plane.iter().zip(landmarks) {
        let (x, c) = (x - mean_image, c - mean_deck);
        dot += c.dot(&x);
        cross += c.perp(&x);
        spread += c.norm_squared();
    }
    if spread <= 1e-12 {
        return None;
    }
    let scale = dot.hypot(cross) / spread;
    if scale.is_nan() || scale <= 1e-9 {
        return None;
    }
    let (sin, cos) = cross.atan2(dot).sin_cos();
    let turned = Vector2::new(
        cos * mean_deck.x - sin * mean_deck.y,
        sin * mean_deck.x + cos * mean_deck.y,
    );
    let centre = mean_image - turned * scale;
    Some((e1 * centre.x + e2 * centre.y + eta, 1.0 / scale))
}

/// Two unit axes `(e1, e2)` across the unit vector `axis`, with `(e1, e2, axis)` right-handed.
pub(crate) fn plane_axes(axis: &Vector3<f64>) -> (Vector3<f64>, Vector3<f64>) {
    let helper = if axis.x.abs() < 0.9 {
        Vector3::x()
    } else {
        Vector3::y()
    };
    let e1 = (helper - axis * axis.dot(&helper)).normalize();
    (e1, axis.cross(&e1))
}

/// The deck plane's normal measured from the square's corners: η in body axes, pointing from
/// the camera toward the deck, and how well the corners determine it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SquarePlane {
    /// The plane's unit normal in the body frame, toward the deck.
    pub normal_in_body: Vector3<f64>,
    /// The normal's standard deviation (rad) per pixel of independent noise on each corner
    /// coordinate: first-order, from central differences of the solution.
    pub sigma_rad_per_px: f64,
    /// How far the recovered shape is from a square: the larger of `|cos|` of the angle between
    /// its diagonals and the relative difference of their lengths (0 for a square).
    pub squareness_error: f64,
}

/// The deck's normal from all four corner pixels of the square in cyclic order; `None` unless
/// all four are seen, their rays are independent and the recovered corners lie in front of the
/// camera.
pub fn deck_normal_from_square(
    camera: &CameraModel,
    mount: &CameraMount,
    corners_px: &[Option<Point2<f64>>; 4],
) -> Option<SquarePlane> {
    let pixels = [
        corners_px[0]?,
        corners_px[1]?,
        corners_px[2]?,
        corners_px[3]?,
    ];
    let (normal, squareness_error) = plane_through(camera, mount, &pixels)?;
    // First-order uncertainty: each coordinate moved ±half a pixel.
    const STEP_PX: f64 = 0.5;
    let mut variance = 0.0;
    for corner in 0..4 {
        for axis in 0..2 {
            let moved = |sign: f64| {
                let mut p = pixels;
                p[corner][axis] += sign * STEP_PX;
                plane_through(camera, mount, &p).map(|(n, _)| n)
            };
            let (Some(plus), Some(minus)) = (moved(1.0), moved(-1.0)) else {
                return None;
            };
            variance += (plus.angle(&minus) / (2.0 * STEP_PX)).powi(2);
        }
    }
    Some(SquarePlane {
        normal_in_body: normal,
        sigma_rad_per_px: variance.sqrt(),
        squareness_error,
    })
}

/// The plane through the four corners seen at `pixels` (parallelogram constraint) and the
/// recovered shape's distance from a square.
fn plane_through(
    camera: &CameraModel,
    mount: &CameraMount,
    pixels: &[Point2<f64>; 4],
) -> Option<(Vector3<f64>, f64)> {
    let mut bearings = [Vector3::zeros(); 4];
    for (bearing, pixel) in bearings.iter_mut().zip(pixels) {
        *bearing = mount.direction_in_body(&camera.pixel_to_ray(pixel)?.into_inner());
    }
    let [b0, b1, b2, b3] = bearings;
    // λ1 b1 − λ2 b2 + λ3 b3 = b0 with λ0 = 1.
    let system = Matrix3::from_columns(&[b1, -b2, b3]);
    let depths = system.lu().solve(&b0)?;
    if !depths.iter().all(|&l| l > 0.0) {
        return None;
    }
    let corners = [b0, b1 * depths.x, b2 * depths.y, b3 * depths.z];
    let diagonal_a = corners[2] - corners[0];
    let diagonal_b = corners[3] - corners[1];
    let mut normal = diagonal_a.cross(&diagonal_b).try_normalize(1e-12)?;
    if normal.dot(&corners[0]) < 0.0 {
        normal = -normal;
    }
    let (la, lb) = (diagonal_a.norm(), diagonal_b.norm());
    let squareness_error =
        (diagonal_a.dot(&diagonal_b).abs() / (la * lb)).max((la - lb).abs() / (0.5 * (la + lb)));
    Some((normal, squareness_error))
}

/// `s_i = p_i / (ηᵀ p_i)` for each seen corner; `None` if a seen corner's ray misses the deck.
fn scaled_corners(
    camera: &CameraModel,
    mount: &CameraMount,
    corners_px: &[Option<Point2<f64>>; 4],
    eta_in_body: &Vector3<f64>,
) -> Option<[Option<Vector3<f64>>; 4]> {
    let mut scaled: [Option<Vector3<f64>>; 4] = [None; 4];
    for (slot, corner) in scaled.iter_mut().zip(corners_px) {
        let Some(pixel) = corner else { continue };
        let ray = camera.pixel_to_ray(pixel)?;
        let bearing = mount.direction_in_body(&ray);
        let height = eta_in_body.dot(&bearing);
        if height <= 1e-9 {
            return None;
        }
        *slot = Some(bearing / height);
    }
    Some(scaled)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::camera::{BrownConrady, PinholeIntrinsics};
    use nalgebra::UnitQuaternion;

    /// A camera with a little barrel distortion on a body 3 m above the deck, tilted; the
    /// square's centre 0.4 m ahead of it and 0.2 m to its right.
    struct View {
        camera: CameraModel,
        mount: CameraMount,
        world_from_body: UnitQuaternion<f64>,
        body: Vector3<f64>,
        centre: Vector3<f64>,
    }

    impl View {
        /// Where a world point appears.
        fn pixel(&self, point_in_world: &Vector3<f64>) -> Option<Point2<f64>> {
            let in_body = self
                .world_from_body
                .inverse_transform_vector(&(point_in_world - self.body));
            self.camera.project(&self.mount.point_in_camera(&in_body))
        }
    }

    fn view() -> View {
        let k = PinholeIntrinsics::from_horizontal_fov(640, 480, 90f64.to_radians());
        let lens = BrownConrady {
            k1: -0.05,
            ..BrownConrady::none()
        };
        View {
            camera: CameraModel::new(k, lens).unwrap(),
            mount: CameraMount::default(),
            world_from_body: UnitQuaternion::from_euler_angles(0.1, -0.15, 0.6),
            body: Vector3::new(-0.4, 0.1, -3.0),
            centre: Vector3::new(0.0, 0.3, 0.0),
        }
    }

    #[test]
    fn q_is_the_relative_centroid_over_height_with_four_or_three_corners() {
        let v = view();
        let corners_world = [(-0.4, -0.4), (0.4, -0.4), (0.4, 0.4), (-0.4, 0.4)]
            .map(|(x, y)| v.centre + Vector3::new(x, y, 0.0));
        let pixels = corners_world.map(|c| v.pixel(&c));
        let View {
            camera,
            mount,
            world_from_body,
            body,
            centre,
        } = v;
        let eta = world_from_body.inverse_transform_vector(&Vector3::z());
        let truth = world_from_body.inverse_transform_vector(&(centre - body)) / (centre - body).z;
        let q = centroid_feature(&camera, &mount, &pixels, &eta).unwrap();
        assert!(
            (q - truth).norm() < 1e-9 * truth.norm(),
            "{q:?} vs {truth:?}"
        );
        for missing in 0..4 {
            let mut three = pixels;
            three[missing] = None;
            let q = centroid_feature(&camera, &mount, &three, &eta).unwrap();
            assert!(
                (q - truth).norm() < 1e-9 * truth.norm(),
                "missing {missing}"
            );
        }
        let mut two = pixels;
        two[0] = None;
        two[2] = None;
        assert!(centroid_feature(&camera, &mount, &two, &eta).is_none());

        // The height from the square's size: with all corners, a side pair or a diagonal pair.
        let d = (centre - body).z;
        let from_all = height_from_square(&camera, &mount, &pixels, &eta, 0.8).unwrap();
        assert!((from_all - d).abs() < 1e-9, "{from_all} vs {d}");
        let from_diagonal = height_from_square(&camera, &mount, &two, &eta, 0.8).unwrap();
        assert!((from_diagonal - d).abs() < 1e-9, "{from_diagonal} vs {d}");
        let mut side = [None; 4];
        side[1] = pixels[1];
        side[2] = pixels[2];
        let from_side = height_from_square(&camera, &mount, &side, &eta, 0.8).unwrap();
        assert!((from_side - d).abs() < 1e-9, "{from_side} vs {d}");
        side[1] = None;
        assert!(height_from_square(&camera, &mount, &side, &eta, 0.8).is_none());
    }

    #[test]
    fn landmarks_anywhere_on_the_deck_give_the_squares_q_and_height() {
        let v = view();
        let pixel_of = |x: f64, y: f64| v.pixel(&(v.centre + Vector3::new(x, y, 0.0))).unwrap();
        let (camera, mount) = (&v.camera, &v.mount);
        let eta = v.world_from_body.inverse_transform_vector(&Vector3::z());
        let d = (v.centre - v.body).z;
        let truth = v
            .world_from_body
            .inverse_transform_vector(&(v.centre - v.body))
            / d;
        // The square's corners: the paper's centroid.
        let corners = [(-0.4, -0.4), (0.4, -0.4), (0.4, 0.4), (-0.4, 0.4)];
        let square: Vec<_> = corners
            .iter()
            .map(|&(x, y)| (pixel_of(x, y), Vector2::new(x, y)))
            .collect();
        let (q, height) = centroid_from_landmarks(camera, mount, &square, &eta).unwrap();
        let square_pixels = [0, 1, 2, 3].map(|i| Some(square[i].0));
        let paper = centroid_feature(camera, mount, &square_pixels, &eta).unwrap();
        assert!((q - paper).norm() < 1e-12, "{q:?} vs {paper:?}");
        assert!((height - d).abs() < 1e-9);
        // One small marker off centre, and two points: the same q and height.
        for set in [
            vec![(0.18, -0.38), (0.18, -0.18), (0.38, -0.18), (0.38, -0.38)],
            vec![(-0.3, 0.1), (0.2, 0.25)],
        ] {
            let landmarks: Vec<_> = set
                .iter()
                .map(|&(x, y)| (pixel_of(x, y), Vector2::new(x, y)))
                .collect();
            let (q, height) = centroid_from_landmarks(camera, mount, &landmarks, &eta).unwrap();
            assert!(
                (q - truth).norm() < 1e-9 * truth.norm(),
                "{q:?} vs {truth:?}"
            );
            assert!((height - d).abs() < 1e-9, "{height} vs {d}");
        }
        // One point, or points at one place, fix no scale.
        let one = [(pixel_of(0.1, 0.1), Vector2::new(0.1, 0.1))];
        assert!(centroid_from_landmarks(camera, mount, &one, &eta).is_none());
        let twice = [one[0], one[0]];
        assert!(centroid_from_landmarks(camera, mount, &twice, &eta).is_none());
    }

    #[test]
    fn the_square_gives_the_tilted_decks_normal_and_its_uncertainty() {
        let View {
            camera,
            mount,
            world_from_body,
            body,
            centre,
        } = view();
        let pixels_of = |world_from_deck: UnitQuaternion<f64>, side_m: f64| {
            let h = 0.5 * side_m;
            [(-h, -h), (h, -h), (h, h), (-h, h)].map(|(x, y)| {
                let corner = centre + world_from_deck * Vector3::new(x, y, 0.0);
                let in_body = world_from_body.inverse_transform_vector(&(corner - body));
                camera.project(&mount.point_in_camera(&in_body))
            })
        };
        for (roll, pitch) in [(0.0, 0.0), (10.0, 0.0), (0.0, -10.0), (8.0, 12.0)] {
            let world_from_deck = UnitQuaternion::from_euler_angles(
                f64::to_radians(roll),
                f64::to_radians(pitch),
                0.4,
            );
            let truth = world_from_body.inverse_transform_vector(&(world_from_deck * Vector3::z()));
            let plane =
                deck_normal_from_square(&camera, &mount, &pixels_of(world_from_deck, 0.8)).unwrap();
            assert!(
                plane.normal_in_body.angle(&truth) < 1e-9,
                "roll {roll}, pitch {pitch}: {:?} vs {truth:?}",
                plane.normal_in_body
            );
            assert!(plane.squareness_error < 1e-9);
            // About 85 px across at 3 m: foreshortening is a weak cue, and a pixel of noise on
            // every corner coordinate tilts the normal by several degrees; a square half the
            // size, by more.
            assert!(
                (0.03..0.3).contains(&plane.sigma_rad_per_px),
                "σ {}",
                plane.sigma_rad_per_px
            );
            let small =
                deck_normal_from_square(&camera, &mount, &pixels_of(world_from_deck, 0.4)).unwrap();
            assert!(small.sigma_rad_per_px > 1.5 * plane.sigma_rad_per_px);
        }
        // A rectangle is no square; three corners give no plane.
        let level = UnitQuaternion::identity();
        let mut stretched = pixels_of(level, 0.8);
        let wide = pixels_of(level, 1.2);
        stretched[1] = wide[1];
        stretched[2] = wide[2];
        let kite = deck_normal_from_square(&camera, &mount, &stretched);
        assert!(kite.is_none_or(|p| p.squareness_error > 0.05), "{kite:?}");
        let mut three = pixels_of(level, 0.8);
        three[3] = None;
        assert!(deck_normal_from_square(&camera, &mount, &three).is_none());
    }
}
