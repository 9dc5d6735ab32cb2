//! Step 5 of the method: sub-pixel sides. Area-sampled edge points across each polygon edge
//! that can be a side, robust line fits through them, and their straightness (in ideal pixels,
//! with a lens). Each edge's fit depends on no other's: a frame's edges are fitted on rayon's
//! threads (a square close to the camera has long sides, and their fits are most of its cost)
//! and gathered in the polygon's order, so the result does not depend on the threads.

use nalgebra::Point2;
use rayon::prelude::*;

use super::contour::cpt;
use super::{LensMap, MAX_OUTSIDE_PX, MAX_SIDE_RMS_PX, MIN_CONTRAST, MIN_SIDE_PX, V2};

/// A line through `p` with unit outward normal `n` and unit direction `d = (n.v, −n.u)`, which
/// runs along the counter-clockwise (on screen) traversal of the region.
#[derive(Debug, Clone, Copy)]
pub(super) struct Line {
    pub(super) p: V2,
    pub(super) d: V2,
    pub(super) n: V2,
}

impl Line {
    fn from_normal(p: V2, n: V2) -> Self {
        Self {
            p,
            n,
            d: V2::new(n.y, -n.x),
        }
    }
    /// Signed distance, positive outside the red region.
    pub(super) fn dist(&self, q: V2) -> f64 {
        (q - self.p).dot(&self.n)
    }
}

/// One polygon edge accepted as (a piece of) a side of the square.
#[derive(Debug, Clone, Copy)]
pub(super) struct Edge {
    /// Contour index range `ia..=ib` (`ib` may exceed the contour length: it wraps).
    pub(super) ia: usize,
    pub(super) ib: usize,
    /// Polygon vertex where the traversal enters the edge.
    pub(super) start: V2,
    /// Polygon vertex where the traversal leaves the edge.
    pub(super) end: V2,
    /// Distance between `start` and `end`, pixels.
    pub(super) len: f64,
    pub(super) line: Line,
    /// The line fitted in ideal pixels, with a lens: pieces of one side the lens bows are
    /// collinear there, not in the image.
    pub(super) ideal_line: Option<Line>,
    /// The same points in ideal pixels, with a lens, in `edge_ideal_pts[ideal_lo..ideal_hi]`.
    pub(super) ideal_lo: usize,
    pub(super) ideal_hi: usize,
    /// Inlier edge points in `edge_pts[pts_lo..pts_hi]`.
    pub(super) pts_lo: usize,
    pub(super) pts_hi: usize,
    /// Which side of the square (see [`Sides`](super::sides::Sides)), if any.
    pub(super) class: Option<usize>,
}

/// Per-column (or per-row) measurement across a side.
#[derive(Debug, Clone, Copy)]
pub(super) struct Sample {
    /// Column u (or row v) of the window.
    a: f64,
    /// First pixel of the window along the other axis.
    w0: isize,
    /// Sum of redness over the window.
    sum: f64,
    /// Mean redness of the two pixels at the red end, and at the outside end.
    inner: f64,
    outer: f64,
    /// Largest difference within either end pair (non-uniform surroundings).
    spread: f64,
}

pub(super) struct Img<'a> {
    pub(super) w: usize,
    pub(super) h: usize,
    pub(super) px: &'a [u8],
}

impl Img<'_> {
    /// Whether pixel `(u, v)` lies on the image's outermost rows or columns.
    fn on_border(&self, (u, v): (isize, isize)) -> bool {
        u == 0 || v == 0 || u == self.w as isize - 1 || v == self.h as isize - 1
    }

    /// `R − G`: linear in the pixel colour, so linear in anti-aliasing coverage; high on the red
    /// paint and within a few tens of levels of zero on every non-red surface (neutral deck, blue
    /// sea and sky), so a change of background right at an edge biases the edge little.
    fn redness(&self, u: usize, v: usize) -> f64 {
        let i = 3 * (v * self.w + u);
        f64::from(i32::from(self.px[i]) - i32::from(self.px[i + 1]))
    }
}

pub(super) struct FitBufs<'a> {
    pub(super) samples: &'a mut Vec<Sample>,
    pub(super) values: &'a mut Vec<f64>,
    pub(super) pts: &'a mut Vec<V2>,
}

struct EdgeFit {
    line: Line,
    rms: f64,
    inliers: usize,
    valid: usize,
}

fn median(values: &mut [f64]) -> f64 {
    if values.is_empty() {
        return f64::NAN;
    }
    let mid = values.len() / 2;
    let (_, m, _) = values.select_nth_unstable_by(mid, |a, b| a.total_cmp(b));
    *m
}

/// Total-least-squares line through `pts`, normal oriented like `n_ref`.
pub(super) fn fit_line(pts: &[V2], n_ref: V2) -> Option<Line> {
    if pts.len() < 2 {
        return None;
    }
    let k = pts.len() as f64;
    let c = pts.iter().sum::<V2>() / k;
    let (mut sxx, mut syy, mut sxy) = (0.0, 0.0, 0.0);
    for p in pts {
        let q = p - c;
        sxx += q.x * q.x;
        syy += q.y * q.y;
        sxy += q.x * q.y;
    }
    let theta = 0.5 * (2.0 * sxy).atan2(sxx - syy);
    let mut n = V2::new(-theta.sin(), theta.cos());
    if n.dot(&n_ref) < 0.0 {
        n = -n;
    }
    (c.x.is_finite() && c.y.is_finite() && n.x.is_finite()).then(|| Line::from_normal(c, n))
}

/// Robust line fit: TLS, then twice reject points beyond max(3σ, 0.15 px) (σ from the median
/// absolute residual) and refit. Keeps the inliers in `pts`.
fn robust_fit(pts: &mut Vec<V2>, values: &mut Vec<f64>, n_ref: V2) -> Option<(Line, f64)> {
    let mut line = fit_line(pts, n_ref)?;
    for _ in 0..2 {
        values.clear();
        values.extend(pts.iter().map(|&p| line.dist(p).abs()));
        let thr = (3.0 * 1.4826 * median(values)).max(0.15);
        pts.retain(|&p| line.dist(p).abs() <= thr);
        line = fit_line(pts, n_ref)?;
    }
    let ss: f64 = pts.iter().map(|&p| line.dist(p).powi(2)).sum();
    Some((line, (ss / pts.len() as f64).sqrt()))
}

/// Extent of a sampling window across an edge, in pixels from the predicted edge pixel: `red`
/// into the square, `outside` onto the deck (the window has `red + outside + 1` pixels).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
struct Window {
    red: isize,
    outside: isize,
}

impl Window {
    const fn symmetric(half: isize) -> Self {
        Self {
            red: half,
            outside: half,
        }
    }
}

/// The windows tried in turn for a side's first pass. Symmetric ones first (the frames they fit
/// are unchanged by the last); then one short on the red side and long on the deck side, for a
/// distant target whose red band between the edge and the tags' white borders is ~3 px wide,
/// where ±3 and ±4 reach the tags and ±2 ends on the edge's own blur.
const FIRST_PASS_WINDOWS: [Window; 4] = [
    Window::symmetric(4),
    Window::symmetric(3),
    Window::symmetric(2),
    Window { red: 2, outside: 4 },
];

/// One area-sampling pass along `guide` for the arc-length range `[t0, t1]`, with windows of
/// `window` across the edge. Leaves the inlier edge points in `bufs.pts`.
fn refine_pass(
    img: &Img,
    guide: &Line,
    (t0, t1): (f64, f64),
    window: Window,
    bufs: &mut FitBufs,
) -> Option<EdgeFit> {
    // Sample along u (columns) for sides closer to horizontal, along v (rows) otherwise, so the
    // window crosses the edge at ≥ 45° and |slope| ≤ 1 inside it.
    let along_u = guide.n.y.abs() >= guide.n.x.abs();
    let (pa, pb, da, db, nb, len_a, len_b) = if along_u {
        (
            guide.p.x, guide.p.y, guide.d.x, guide.d.y, guide.n.y, img.w, img.h,
        )
    } else {
        (
            guide.p.y, guide.p.x, guide.d.y, guide.d.x, guide.n.x, img.h, img.w,
        )
    };
    let (a0, a1) = (pa + t0 * da, pa + t1 * da);
    let lo = a0.min(a1).ceil().max(0.0);
    let hi = a0.max(a1).floor().min(len_a as f64 - 1.0);
    if lo.is_nan() || hi.is_nan() || lo > hi {
        return None;
    }
    let (lo, hi) = (lo as isize, hi as isize);
    // Outward normal pointing to +b means the red side is at lower b.
    let red_low = nb > 0.0;
    let n = window.red + window.outside + 1;
    // Pixels from the window's first pixel (lowest b) to the predicted edge pixel.
    let before = if red_low { window.red } else { window.outside };
    let at = |a: isize, b: isize| {
        if along_u {
            img.redness(a as usize, b as usize)
        } else {
            img.redness(b as usize, a as usize)
        }
    };
    bufs.samples.clear();
    for a in lo..=hi {
        let b_pred = pb + (a as f64 - pa) / da * db;
        if !b_pred.is_finite() {
            continue;
        }
        let w0 = b_pred.round() as isize - before;
        let w1 = w0 + n - 1;
        if w0 < 0 || w1 >= len_b as isize {
            continue;
        }
        let sum: f64 = (w0..=w1).map(|b| at(a, b)).sum();
        let (lo0, lo1, hi0, hi1) = (at(a, w0), at(a, w0 + 1), at(a, w1), at(a, w1 - 1));
        let (i0, i1, o0, o1) = if red_low {
            (lo0, lo1, hi0, hi1)
        } else {
            (hi0, hi1, lo0, lo1)
        };
        bufs.samples.push(Sample {
            a: a as f64,
            w0,
            sum,
            inner: 0.5 * (i0 + i1),
            outer: 0.5 * (o0 + o1),
            spread: (i0 - i1).abs().max((o0 - o1).abs()),
        });
    }
    if bufs.samples.len() < 6 {
        return None;
    }
    // Red paint is uniform: one inside level per side; the deck varies: outside level per column.
    bufs.values.clear();
    bufs.values.extend(bufs.samples.iter().map(|s| s.inner));
    let in_level = median(bufs.values);
    bufs.values.clear();
    bufs.values.extend(bufs.samples.iter().map(|s| s.outer));
    let contrast = in_level - median(bufs.values);
    if contrast.is_nan() || contrast <= MIN_CONTRAST {
        return None;
    }
    let nf = n as f64;
    bufs.pts.clear();
    for s in bufs.samples.iter() {
        let local = in_level - s.outer;
        // Skip columns crossing a tag, an occluder, the horizon or another edge.
        if (s.inner - in_level).abs() > 0.15 * contrast
            || s.spread > 0.15 * contrast
            || local < 0.6 * contrast
        {
            continue;
        }
        // Red fraction of the window, in pixels: the edge's offset from the window's red end.
        let red_px = (s.sum - nf * s.outer) / local;
        if !(1.0..=nf - 1.0).contains(&red_px) {
            continue;
        }
        let e = if red_low {
            s.w0 as f64 - 0.5 + red_px
        } else {
            (s.w0 + n - 1) as f64 + 0.5 - red_px
        };
        bufs.pts.push(if along_u {
            V2::new(s.a, e)
        } else {
            V2::new(e, s.a)
        });
    }
    let valid = bufs.pts.len();
    if valid < 6 {
        return None;
    }
    let (line, rms) = robust_fit(bufs.pts, bufs.values, guide.n)?;
    Some(EdgeFit {
        line,
        rms,
        inliers: bufs.pts.len(),
        valid,
    })
}

/// One polygon edge that may be a side, with the buffers its fit works in: each edge's fit
/// depends on no other's, so the edges of a frame are fitted on rayon's threads.
#[derive(Debug, Default)]
pub(super) struct SideScratch {
    /// Contour index range `ia..=ib` of the edge, its end vertices and their distance.
    ia: usize,
    ib: usize,
    start: V2,
    end: V2,
    len: f64,
    samples: Vec<Sample>,
    values: Vec<f64>,
    /// The fit's inlier edge points, and the same in ideal pixels (with a lens).
    pts: Vec<V2>,
    ideal: Vec<V2>,
    /// The side's line, and its line in ideal pixels (with a lens); `None` if it is no side.
    fit: Option<(Line, Option<Line>)>,
}

/// Measures every polygon edge that can be a side of the square; accepted ones go to `edges`
/// with their inlier points appended to `edge_pts`, in the polygon's order.
pub(super) fn measure_sides(
    img: &Img,
    contour: &[(isize, isize)],
    vertices: &[usize],
    scratch: &mut Vec<SideScratch>,
    edges: &mut Vec<Edge>,
    (edge_pts, edge_ideal_pts): (&mut Vec<V2>, &mut Vec<V2>),
    lens: Option<&dyn LensMap>,
) {
    edges.clear();
    edge_pts.clear();
    edge_ideal_pts.clear();
    let n = contour.len();
    let m = vertices.len();
    // The polygon edges long enough to be sides and not mostly on the image border.
    let mut candidates = 0;
    for k in 0..m {
        let ia = vertices[k];
        let ib = if k + 1 < m {
            vertices[k + 1]
        } else {
            vertices[0] + n
        };
        let (start, end) = (cpt(contour, ia), cpt(contour, ib));
        let len = (end - start).norm();
        if len < MIN_SIDE_PX {
            continue;
        }
        // Runs along the image border are where the frame cuts the region, not sides.
        let on_border = (ia..=ib).filter(|&i| img.on_border(contour[i % n])).count();
        if 2 * on_border > ib - ia + 1 {
            continue;
        }
        if scratch.len() == candidates {
            scratch.push(SideScratch::default());
        }
        let side = &mut scratch[candidates];
        (side.ia, side.ib, side.start, side.end, side.len) = (ia, ib, start, end, len);
        candidates += 1;
    }
    let fit = |side: &mut SideScratch| fit_side(img, contour, lens, side);
    let sides = &mut scratch[..candidates];
    if sides.len() > 1 {
        sides.par_iter_mut().for_each(fit);
    } else {
        sides.iter_mut().for_each(fit);
    }
    for side in sides.iter() {
        let Some((line, ideal_line)) = side.fit else {
            continue;
        };
        let pts_lo = edge_pts.len();
        edge_pts.extend_from_slice(&side.pts);
        let ideal_lo = edge_ideal_pts.len();
        if lens.is_some() {
            edge_ideal_pts.extend_from_slice(&side.ideal);
        }
        edges.push(Edge {
            ia: side.ia,
            ib: side.ib,
            start: side.start,
            end: side.end,
            len: side.len,
            line,
            ideal_line,
            pts_lo,
            pts_hi: edge_pts.len(),
            ideal_lo,
            ideal_hi: edge_ideal_pts.len(),
            class: None,
        });
    }
}

/// Fits one polygon edge as a side: sets `side.fit` (`None` if it is no side), with its inlier
/// points in `side.pts` (and `side.ideal`, with a lens).
fn fit_side(
    img: &Img,
    contour: &[(isize, isize)],
    lens: Option<&dyn LensMap>,
    side: &mut SideScratch,
) {
    side.fit = None;
    let SideScratch {
        ia,
        ib,
        start,
        end,
        len,
        samples,
        values,
        pts,
        ideal,
        fit: _,
    } = side;
    let (ia, ib, start, end, len) = (*ia, *ib, *start, *end, *len);
    let n = contour.len();
    let mut bufs = FitBufs {
        samples,
        values,
        pts,
    };
    // Initial line from the central boundary pixels, moved out by ~0.3 px because boundary
    // pixels lie on the red side of the edge.
    let skip = (ib - ia) / 10;
    bufs.pts.clear();
    bufs.pts
        .extend((ia + skip..=ib - skip).map(|i| cpt(contour, i)));
    let dir = (end - start) / len;
    let Some(mut guide) = fit_line(bufs.pts, V2::new(-dir.y, dir.x)) else {
        return;
    };
    guide.p += guide.n * 0.3;
    // Stay clear of the neighbouring side or an occluder near both ends; where the side runs
    // into the image border there is nothing to avoid (windows are kept inside the image).
    let margin = (0.08 * len).max(6.0);
    let end_margin = |i: usize| {
        if img.on_border(contour[i % n]) {
            1.0
        } else {
            margin
        }
    };
    let t0 = (start - guide.p).dot(&guide.d) + end_margin(ia);
    let t1 = (end - guide.p).dot(&guide.d) - end_margin(ib);
    if (t1 - t0).is_nan() || t1 - t0 < 6.0 {
        return;
    }
    // Wide windows first; narrower or lopsided ones where the red band inside the edge is
    // thinner than that (a distant target: the tags come within 4 px of the edge).
    let Some((first, window)) = FIRST_PASS_WINDOWS.into_iter().find_map(|window| {
        refine_pass(img, &guide, (t0, t1), window, &mut bufs).map(|f| (f, window))
    }) else {
        return;
    };
    let refine_window = Window {
        red: window.red.min(3),
        outside: window.outside.min(3),
    };
    let Some(fit) = refine_pass(img, &first.line, (t0, t1), refine_window, &mut bufs) else {
        return;
    };
    // Straightness is judged where the side is straight: in ideal pixels, with a lens
    // (only needed when the side looks bowed in the image: the lens bends long sides).
    let ideal = lens.map(|lens| {
        to_ideal(bufs.pts, lens, ideal);
        &ideal[..]
    });
    let ideal_line = ideal.and_then(|pts| fit_line(pts, fit.line.n));
    let rms = match (ideal, ideal_line) {
        (Some(pts), Some(line)) if fit.rms > MAX_SIDE_RMS_PX => rms_about(pts, &line),
        _ => fit.rms,
    };
    if fit.inliers < 6 || (fit.inliers as f64) < 0.6 * fit.valid as f64 || rms > MAX_SIDE_RMS_PX {
        return;
    }
    // A side of a convex square must have the whole region on its inner side.
    let sticks_out = contour
        .iter()
        .any(|&(u, v)| fit.line.dist(V2::new(u as f64, v as f64)) > MAX_OUTSIDE_PX);
    if sticks_out {
        return;
    }
    side.fit = Some((fit.line, ideal_line));
}

/// Edge points in ideal pixels into `ideal` (points the lens cannot map are left out).
fn to_ideal(pts: &[V2], lens: &dyn LensMap, ideal: &mut Vec<V2>) {
    ideal.clear();
    ideal.extend(
        pts.iter()
            .filter_map(|p| lens.ideal_from_image(Point2::new(p.x, p.y)))
            .map(|p| p.coords),
    );
}

/// RMS distance of `pts` from `line`.
fn rms_about(pts: &[V2], line: &Line) -> f64 {
    (pts.iter().map(|p| line.dist(*p).powi(2)).sum::<f64>() / pts.len() as f64).sqrt()
}
