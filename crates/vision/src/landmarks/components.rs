//! Step 2 of the method: the red runs joined into 8-connected components (union–find over
//! runs), the largest component, and membership of a pixel in it.

use super::mask::Run;

pub(super) fn find_root(parent: &mut [usize], mut i: usize) -> usize {
    while parent[i] != i {
        let up = parent[parent[i]];
        parent[i] = up;
        i = up;
    }
    i
}

/// Run-length encodes the mask that `fill_row` makes of each row of a `width × height` image
/// (given the row's index: the red test on the frame, the markers' dark test on a value plane)
/// and unions 8-connected runs of adjacent rows. The lower index always becomes the root, so a
/// component's root is its first run in raster order.
pub(super) fn label_runs(
    (width, height): (usize, usize),
    fill_row: impl Fn(usize, &mut [u8]),
    mask_row: &mut Vec<u8>,
    runs: &mut Vec<Run>,
    row_first: &mut Vec<usize>,
    parent: &mut Vec<usize>,
) {
    let w = width;
    mask_row.clear();
    mask_row.resize(w, 0);
    runs.clear();
    row_first.clear();
    parent.clear();
    let mut prev_first = 0;
    for v in 0..height {
        // The mask's 16-bit min/max need SSE4.1 at least: on the wide vector unit.
        crate::simd::with_wide_vectors(
            #[inline(always)]
            || fill_row(v, mask_row),
        );
        let first = runs.len();
        row_first.push(first);
        // Most rows hold no red; an OR-reduction (vectorised) is cheaper than scanning for runs.
        let any = mask_row.iter().fold(0u8, |acc, &m| acc | m) != 0;
        let mut u = if any { 0 } else { w };
        while let Some(off) = mask_row[u..].iter().position(|&m| m != 0) {
            let s = u + off;
            let e = mask_row[s..]
                .iter()
                .position(|&m| m == 0)
                .map_or(w, |k| s + k);
            parent.push(runs.len());
            runs.push(Run {
                v,
                start: s,
                end: e,
            });
            u = e;
        }
        if v > 0 {
            // Runs [s1, e1) and [s2, e2) of adjacent rows touch (8-connectivity) iff s1 ≤ e2 and s2 ≤ e1.
            let (mut i, mut j) = (prev_first, first);
            while i < first && j < runs.len() {
                let (a, b) = (runs[i], runs[j]);
                if a.start <= b.end && b.start <= a.end {
                    let ra = find_root(parent, i);
                    let rb = find_root(parent, j);
                    if ra != rb {
                        parent[ra.max(rb)] = ra.min(rb);
                    }
                }
                if a.end < b.end {
                    i += 1;
                } else {
                    j += 1;
                }
            }
        }
        prev_first = first;
    }
    row_first.push(runs.len());
}

/// Flattens the union–find (parent becomes the root of every run) and returns the root and pixel
/// count of the largest component (first in raster order on ties).
pub(super) fn largest_component(
    runs: &[Run],
    parent: &mut [usize],
    area: &mut Vec<usize>,
) -> Option<(usize, usize)> {
    area.clear();
    area.resize(runs.len(), 0);
    let mut best: Option<(usize, usize)> = None;
    for (i, run) in runs.iter().enumerate() {
        let r = find_root(parent, i);
        parent[i] = r;
        area[r] += run.end - run.start;
    }
    for (i, &a) in area.iter().enumerate() {
        if a > 0 && best.is_none_or(|(_, b)| a > b) {
            best = Some((i, a));
        }
    }
    best
}

/// Membership test for the kept component.
pub(super) struct Component<'a> {
    pub(super) runs: &'a [Run],
    pub(super) row_first: &'a [usize],
    pub(super) root: &'a [usize],
    /// Pixel count per root run index.
    pub(super) sizes: &'a [usize],
    pub(super) best: usize,
    pub(super) width: isize,
    pub(super) height: isize,
}

impl Component<'_> {
    pub(super) fn contains(&self, u: isize, v: isize) -> bool {
        if u < 0 || v < 0 || u >= self.width || v >= self.height {
            return false;
        }
        let (u, v) = (u as usize, v as usize);
        let (lo, hi) = (self.row_first[v], self.row_first[v + 1]);
        let row = &self.runs[lo..hi];
        let k = row.partition_point(|r| r.start <= u);
        k > 0 && u < row[k - 1].end && self.root[lo + k - 1] == self.best
    }
}
