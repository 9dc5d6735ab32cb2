//! End-to-end tests of the detector on rendered scenes: accuracy, border cuts, occlusions, odd
//! input and scratch reuse.

use super::test_scene::{
    Ground, Poly, RED, Rng, bar, check_corners, detect, dump, expected_slots, inside_image, render,
    scene, square,
};
use super::*;

/// All four corners within 0.1 px for many poses. `LM_CASES=n` runs n poses.
#[test]
fn full_square_corners_within_a_tenth_of_a_pixel() {
    let mut rng = Rng(2024);
    let fixed = [0.0, 45.0, 90.0, 30.0, 60.0, 15.0, 75.0, 1.0, 89.0, 44.0];
    let mut worst: f64 = 0.0;
    let cases: usize = std::env::var("LM_CASES")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(48);
    for case in 0..cases {
        let rot = fixed
            .get(case)
            .copied()
            .unwrap_or_else(|| rng.range(0.0, 90.0));
        let side = rng.range(60.0, 200.0);
        let perspective = case % 2 == 1;
        let noise = if case % 3 == 0 { 0.0 } else { 2.0 };
        let ground = if case % 4 == 2 {
            Ground::SkySea(50, 100)
        } else {
            Ground::Deck
        };
        let reach = side * 0.75 + 12.0;
        let v_lo = if matches!(ground, Ground::SkySea(..)) {
            100.0 + reach
        } else {
            reach
        };
        let centre = V2::new(
            rng.range(reach, 640.0 - reach),
            rng.range(v_lo, 480.0 - reach),
        );
        let mut quad = square(centre, side, rot);
        if perspective {
            for c in quad.iter_mut() {
                *c += V2::new(rng.range(-0.06, 0.06), rng.range(-0.06, 0.06)) * side;
            }
        }
        let sc = scene(&quad, 100 + case as u64, noise, ground);
        let px = render(&sc);
        let found = detect(&sc, &px).unwrap_or_else(|| panic!("case {case}: nothing found"));
        let (err, seen) = check_corners(&found, &quad, 2.0);
        if seen != 4 || err >= 0.1 {
            eprintln!("quad {quad:?}");
            dump(&sc, &px);
        }
        assert_eq!(
            seen, 4,
            "case {case} rot {rot:.1} side {side:.1}: {found:?}"
        );
        assert!(
            err < 0.1,
            "case {case} rot {rot:.1} side {side:.1}: error {err:.4} px"
        );
        worst = worst.max(err);
    }
    eprintln!("full square: worst corner error {worst:.4} px over {cases} poses");
}

/// Squares cut by the image border. Every reported corner must be a true, in-image corner
/// (within 0.2 px, in its slot); every corner at least 6 px inside must be found.
#[test]
fn square_cut_by_the_border() {
    // (centre, side, rotation°, perspective jitter) — one corner out, two out, only a corner in,
    // and cuts through an image corner.
    let configs: [((f64, f64), f64, f64, f64); 8] = [
        ((70.0, 240.0), 150.0, 20.0, 0.0),
        ((590.0, 250.0), 140.0, 35.0, 0.0),
        ((320.0, 30.0), 150.0, 10.0, 0.0),
        ((300.0, 455.0), 160.0, -12.0, 6.0),
        ((20.0, 240.0), 130.0, 3.0, 0.0),
        ((-40.0, -30.0), 200.0, 30.0, 0.0),
        ((660.0, 500.0), 190.0, 52.0, 0.0),
        ((15.3, 12.8), 120.0, 25.0, 0.0),
    ];
    let mut rng = Rng(99);
    let mut worst: f64 = 0.0;
    let (mut found_total, mut expected_total) = (0, 0);
    for (i, &((cu, cv), side, rot, jitter)) in configs.iter().enumerate() {
        let mut quad = square(V2::new(cu, cv), side, rot);
        for c in quad.iter_mut() {
            *c += V2::new(rng.range(-jitter, jitter), rng.range(-jitter, jitter));
        }
        let sc = scene(&quad, 500 + i as u64, 2.0, Ground::Deck);
        let px = render(&sc);
        let found = detect(&sc, &px).unwrap();
        let (expected, tie) = expected_slots(&quad, 12.0);
        for (j, c) in found.corners_px.iter().enumerate() {
            let Some(c) = c else { continue };
            let c = V2::new(c.x, c.y);
            assert!(
                inside_image(c, sc.w, sc.h, 1.5),
                "config {i}: corner {c:?} outside the image"
            );
            let (k, err) = (0..4)
                .map(|k| (k, (quad[k] - c).norm()))
                .min_by(|a, b| a.1.total_cmp(&b.1))
                .unwrap();
            assert!(
                err < 0.2,
                "config {i}: false corner {c:?} (nearest true {err:.3} px)"
            );
            assert!(
                inside_image(quad[k], sc.w, sc.h, 0.0),
                "config {i}: matched an outside corner"
            );
            if !tie {
                assert!(
                    (expected[j] - c).norm() < 0.2,
                    "config {i}: corner in wrong slot {j}"
                );
            }
            worst = worst.max(err);
        }
        let must = quad
            .iter()
            .filter(|&&q| inside_image(q, sc.w, sc.h, 6.0))
            .count();
        if found.corners_seen() != must {
            dump(&sc, &px);
        }
        assert_eq!(found.corners_seen(), must, "config {i}: {found:?}");
        found_total += found.corners_seen();
        expected_total += must;
    }
    // Random cuts: safety only (no false corner), recall reported.
    let (mut rfound, mut rmust) = (0, 0);
    for i in 0..40 {
        let side = rng.range(60.0, 200.0);
        let centre = V2::new(
            rng.range(-side * 0.4, 640.0 + side * 0.4),
            rng.range(-side * 0.4, 480.0 + side * 0.4),
        );
        let quad = square(centre, side, rng.range(0.0, 90.0));
        let sc = scene(&quad, 900 + i, 2.0, Ground::Deck);
        let px = render(&sc);
        let Some(found) = detect(&sc, &px) else {
            continue;
        };
        for c in found.corners_px.iter().flatten() {
            let c = V2::new(c.x, c.y);
            let (k, err) = (0..4)
                .map(|k| (k, (quad[k] - c).norm()))
                .min_by(|a, b| a.1.total_cmp(&b.1))
                .unwrap();
            assert!(
                err < 0.2 && inside_image(quad[k], sc.w, sc.h, 0.0),
                "random cut {i}: false corner {c:?}"
            );
            worst = worst.max(err);
        }
        rfound += found.corners_seen();
        rmust += quad
            .iter()
            .filter(|&&q| inside_image(q, sc.w, sc.h, 6.0))
            .count();
    }
    eprintln!(
        "border cuts: worst corner error {worst:.4} px; fixed configs found {found_total}/{expected_total}; \
         random cuts found {rfound} (corners >= 6 px inside: {rmust})"
    );
}

/// A dark bar hiding one corner: that corner must not be reported, and nothing reported may
/// be a false corner.
#[test]
fn occluding_bar_gives_no_false_corner() {
    let mut worst: f64 = 0.0;
    let mut seen_total = 0;
    let mut rng = Rng(5);
    for (i, tilt) in [0.0, 20.0, -20.0, 40.0, -40.0, 10.0, -30.0, 45.0]
        .iter()
        .enumerate()
    {
        let side = rng.range(80.0, 180.0);
        let rot = rng.range(0.0, 90.0);
        let quad = square(
            V2::new(rng.range(200.0, 440.0), rng.range(180.0, 300.0)),
            side,
            rot,
        );
        let hidden = i % 4;
        let centre = quad.iter().sum::<V2>() / 4.0;
        let inward = (centre - quad[hidden]).normalize();
        let half_width = 0.12 * side;
        let bar_centre = quad[hidden] + inward * (0.2 * side - half_width);
        let across = inward.y.atan2(inward.x).to_degrees() + 90.0 + tilt;
        let mut sc = scene(&quad, 700 + i as u64, 2.0, Ground::Deck);
        sc.polys
            .push(bar(bar_centre, across, 0.5 * side, half_width));
        let px = render(&sc);
        let found = detect(&sc, &px).unwrap();
        for c in found.corners_px.iter().flatten() {
            let c = V2::new(c.x, c.y);
            let (k, err) = (0..4)
                .map(|k| (k, (quad[k] - c).norm()))
                .min_by(|a, b| a.1.total_cmp(&b.1))
                .unwrap();
            assert!(
                err < 0.3,
                "tilt {tilt}: false corner {c:?} ({err:.2} px from a true one)"
            );
            assert_ne!(k, hidden, "tilt {tilt}: reported the hidden corner");
            worst = worst.max(err);
        }
        let need = if tilt.abs() <= 20.0 { 3 } else { 2 };
        if found.corners_seen() < need {
            dump(&sc, &px);
        }
        assert!(
            found.corners_seen() >= need,
            "tilt {tilt}: only {} corners",
            found.corners_seen()
        );
        seen_total += found.corners_seen();
    }
    // A bar across the middle of a side (a notch) must not create corners either.
    let quad = square(V2::new(320.0, 240.0), 150.0, 17.0);
    let mid = (quad[0] + quad[1]) / 2.0;
    let inward = ((quad[2] + quad[3]) / 2.0 - mid).normalize();
    let mut sc = scene(&quad, 777, 2.0, Ground::Deck);
    sc.polys
        .push(bar(mid, inward.y.atan2(inward.x).to_degrees(), 25.0, 8.0));
    let px = render(&sc);
    let found = detect(&sc, &px).unwrap();
    for c in found.corners_px.iter().flatten() {
        let err = quad
            .iter()
            .map(|q| (q - V2::new(c.x, c.y)).norm())
            .fold(f64::INFINITY, f64::min);
        assert!(err < 0.3, "notch: false corner {c:?}");
        worst = worst.max(err);
    }
    eprintln!(
        "occlusion: worst corner error {worst:.4} px; corners seen {seen_total} over 8 bars; notch case {}",
        found.corners_seen()
    );
}

#[test]
fn no_red_tiny_speck_and_disk() {
    let mut sc = scene(
        &square(V2::new(0.0, 0.0), 1.0, 0.0),
        11,
        2.0,
        Ground::SkySea(60, 140),
    );
    sc.polys.clear();
    let px = render(&sc);
    assert_eq!(detect(&sc, &px), None, "no red");

    let speck = [
        (300.0, 200.0),
        (304.0, 200.0),
        (304.0, 204.0),
        (300.0, 204.0),
    ]
    .map(|(x, y)| V2::new(x, y));
    sc.polys = vec![Poly::new(&speck, RED)];
    let px = render(&sc);
    assert_eq!(detect(&sc, &px), None, "5x5 speck is below min_area_px");

    // Documented behaviour: a disk is a red region (Some) but yields no corner.
    let disk: Vec<V2> = (0..96)
        .map(|k| {
            let a = k as f64 / 96.0 * std::f64::consts::TAU;
            V2::new(320.4 + 70.0 * a.cos(), 250.6 + 70.0 * a.sin())
        })
        .collect();
    sc.polys = vec![Poly::new(&disk, RED)];
    let px = render(&sc);
    let found = detect(&sc, &px).unwrap();
    assert!(found.area_px > 14_000, "{found:?}");
    assert_eq!(found.corners_seen(), 0, "disk: {found:?}");
}

#[test]
fn bad_input_is_rejected_without_panic() {
    let cfg = LandmarkConfig::default();
    let mut scratch = LandmarkScratch::default();
    let px = vec![0u8; 3 * 10 * 10 - 1];
    let img = RgbImageRef {
        width: 10,
        height: 10,
        pixels: &px,
    };
    assert_eq!(
        detect_red_square(&img, &cfg, &mut scratch),
        Err(LandmarkError::BufferSize {
            expected: 300,
            actual: 299
        })
    );
    let huge = RgbImageRef {
        width: usize::MAX,
        height: 3,
        pixels: &px,
    };
    assert!(matches!(
        detect_red_square(&huge, &cfg, &mut scratch),
        Err(LandmarkError::BufferSize {
            expected: usize::MAX,
            ..
        })
    ));
    for (w, h) in [(0, 0), (0, 5), (5, 0)] {
        let img = RgbImageRef {
            width: w,
            height: h,
            pixels: &[],
        };
        assert_eq!(detect_red_square(&img, &cfg, &mut scratch), Ok(None));
    }
    let img = RgbImageRef {
        width: 0,
        height: 5,
        pixels: &px[..3],
    };
    assert!(detect_red_square(&img, &cfg, &mut scratch).is_err());
    // Degenerate all-red frames of odd shapes must not panic; with no sides seen they have no corners.
    let any = LandmarkConfig {
        min_area_px: 0,
        ..cfg
    };
    for (w, h) in [(1, 1), (2, 1), (1, 7), (3, 3), (64, 48)] {
        let red: Vec<u8> = (0..w * h).flat_map(|_| [200u8, 28, 23]).collect();
        let img = RgbImageRef {
            width: w,
            height: h,
            pixels: &red,
        };
        let found = detect_red_square(&img, &any, &mut scratch)
            .unwrap()
            .unwrap();
        assert_eq!((found.area_px, found.corners_seen()), (w * h, 0));
    }
    let e = LandmarkError::BufferSize {
        expected: 3,
        actual: 2,
    };
    assert!(e.to_string().contains('3') && e.to_string().contains('2'));
}

#[test]
fn scratch_reuse_gives_identical_results() {
    let a = scene(
        &square(V2::new(300.2, 220.9), 140.0, 33.0),
        1,
        2.0,
        Ground::Deck,
    );
    let quad_b = square(V2::new(120.0, 60.0), 150.0, 71.0); // cut by the border
    let b = scene(&quad_b, 2, 2.0, Ground::SkySea(0, 0));
    let (pa, pb) = (render(&a), render(&b));
    let small: Vec<u8> = pb[..3 * 640 * 200].to_vec(); // a different frame size too
    let frames = [
        (640, 480, &pa[..]),
        (640, 480, &pb[..]),
        (640, 200, &small[..]),
        (640, 480, &pa[..]),
    ];
    let cfg = LandmarkConfig::default();
    let mut shared = LandmarkScratch::default();
    for (w, h, px) in frames {
        let img = RgbImageRef {
            width: w,
            height: h,
            pixels: px,
        };
        let reused = detect_red_square(&img, &cfg, &mut shared).unwrap();
        let fresh = detect_red_square(&img, &cfg, &mut LandmarkScratch::default()).unwrap();
        assert_eq!(reused, fresh);
        assert!(reused.is_some());
    }
}

/// The sides are fitted on rayon's threads: on one thread or several, through a lens or not,
/// the corners are the same to the bit (a large square, whose long sides are split across the
/// threads, and one cut by the border).
#[test]
fn sides_fitted_on_any_number_of_threads_give_identical_corners() {
    /// A lens that scales about the image centre: straight lines stay straight.
    struct Scaling;
    impl LensMap for Scaling {
        fn ideal_from_image(&self, p: Point2<f64>) -> Option<Point2<f64>> {
            Some(Point2::new(
                320.0 + 1.01 * (p.x - 320.0),
                240.0 + 1.01 * (p.y - 240.0),
            ))
        }
        fn image_from_ideal(&self, p: Point2<f64>) -> Option<Point2<f64>> {
            Some(Point2::new(
                320.0 + (p.x - 320.0) / 1.01,
                240.0 + (p.y - 240.0) / 1.01,
            ))
        }
    }
    let scenes = [
        scene(
            &square(V2::new(321.3, 238.6), 380.0, 12.0),
            7,
            2.0,
            Ground::Deck,
        ),
        scene(
            &square(V2::new(90.0, 400.0), 260.0, 28.0),
            8,
            2.0,
            Ground::Deck,
        ),
    ];
    let cfg = LandmarkConfig::default();
    let pool = |threads| {
        rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .unwrap()
    };
    let (one, three) = (pool(1), pool(3));
    for sc in &scenes {
        let px = render(sc);
        let img = RgbImageRef {
            width: 640,
            height: 480,
            pixels: &px,
        };
        for lens in [None, Some(&Scaling as &dyn LensMap)] {
            let detect_on = |pool: &rayon::ThreadPool| {
                pool.install(|| {
                    detect_red_square_through(&img, &cfg, &mut LandmarkScratch::default(), lens)
                })
                .unwrap()
            };
            let serial = detect_on(&one);
            let parallel = detect_on(&three);
            assert_eq!(serial, parallel);
            let corners = serial.map_or(0, |s| s.corners_px.iter().flatten().count());
            assert!(corners >= 2, "too few corners to compare: {serial:?}");
        }
    }
}

/// Random occluders and border cuts together: a reported corner must always be a true corner
/// that is in the image and not under the occluder (0.3 px). `LM_STRESS=n` runs n scenes.
#[test]
fn random_occlusions_and_cuts_never_give_false_corners() {
    let n: u64 = std::env::var("LM_STRESS")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(40);
    let mut rng = Rng(4242);
    let (mut seen, mut worst, mut ambiguous) = (0usize, 0.0f64, 0usize);
    for i in 0..n {
        let side = rng.range(60.0, 200.0);
        let cut = i % 3 == 0;
        let spread = if cut { side * 0.5 } else { -side * 0.8 };
        let centre = V2::new(
            rng.range(-spread, 640.0 + spread),
            rng.range(-spread, 480.0 + spread),
        );
        let mut quad = square(centre, side, rng.range(0.0, 90.0));
        if i % 2 == 0 {
            for c in quad.iter_mut() {
                *c += V2::new(rng.range(-0.06, 0.06), rng.range(-0.06, 0.06)) * side;
            }
        }
        let ground = if i % 5 == 0 {
            Ground::SkySea(40, 90)
        } else {
            Ground::Deck
        };
        let mut sc = scene(&quad, 5000 + i, 2.0, ground);
        let anchor = quad[(rng.next_u64() % 4) as usize];
        let inward = (quad.iter().sum::<V2>() / 4.0 - anchor) * rng.range(0.0, 0.7);
        let occluder = bar(
            anchor + inward,
            rng.range(0.0, 180.0),
            rng.range(10.0, 120.0),
            rng.range(2.0, 18.0),
        );
        // Hidden corner: more than 2 px under the bar (one barely covered may be reported,
        // its position comes from the visible sides).
        let covers: Vec<bool> = quad.iter().map(|&q| occluder.min_dist(q) > 2.0).collect();
        // Side k (quad[k] → quad[k+1]) with less than MIN_SIDE_PX visible (inside the frame,
        // not under the bar) cannot be measured; an occluder edge roughly parallel to it then
        // bounds the red like a side, which no geometric test can tell apart. Wrong corners
        // next to such a side are counted and reported, not asserted.
        let hidden_side: Vec<bool> = (0..4)
            .map(|k| {
                let (a, b) = (quad[k], quad[(k + 1) % 4]);
                let steps = ((b - a).norm() * 4.0) as usize;
                let visible = (0..steps)
                    .map(|i| a + (b - a) * ((i as f64 + 0.5) / steps as f64))
                    .filter(|&q| inside_image(q, sc.w, sc.h, 0.0) && occluder.min_dist(q) <= 0.0)
                    .count();
                (visible as f64 / 4.0) < MIN_SIDE_PX
            })
            .collect();
        sc.polys.push(occluder);
        let px = render(&sc);
        let Some(found) = detect(&sc, &px) else {
            continue;
        };
        for c in found.corners_px.iter().flatten() {
            let c = V2::new(c.x, c.y);
            let (k, err) = (0..4)
                .map(|k| (k, (quad[k] - c).norm()))
                .min_by(|a, b| a.1.total_cmp(&b.1))
                .unwrap();
            let ok = err < 0.3 && !covers[k] && inside_image(quad[k], sc.w, sc.h, 0.0);
            if !ok && (hidden_side[k] || hidden_side[(k + 3) % 4]) {
                ambiguous += 1;
                continue;
            }
            if !ok {
                eprintln!("scene {i}: quad {quad:?}");
                dump(&sc, &px);
            }
            assert!(
                ok,
                "scene {i}: false corner {c:?} ({err:.3} px from true corner {k})"
            );
            worst = worst.max(err);
        }
        seen += found.corners_seen();
    }
    eprintln!(
        "stress: {n} scenes, {seen} corners reported, worst error {worst:.4} px; \
         {ambiguous} wrong corner(s) next to a side hidden end to end"
    );
}
