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
        loop {
            let s = next_byte(mask_row, u, true);
            if s == w {
                break;
            }
            let e = next_byte(mask_row, s, false);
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

/// The first index from `from` on where `row`'s byte is non-zero (`set`) or zero (`!set`);
/// `row.len()` if there is none. Eight bytes at a time: a red run spans hundreds of pixels,
/// and a byte-by-byte search spends a compare and a branch on each.
fn next_byte(row: &[u8], from: usize, set: bool) -> usize {
    const ONES: u64 = 0x0101_0101_0101_0101;
    const HIGHS: u64 = 0x8080_8080_8080_8080;
    let rest = row.get(from..).unwrap_or_default();
    let (words, tail) = rest.as_chunks::<8>();
    let mut at = from;
    for &word in words {
        let x = u64::from_le_bytes(word);
        // Little-endian: the lowest flagged byte is the first in memory. For zeros, the lowest
        // byte the borrow trick flags is always a zero byte (only bytes above one may be
        // flagged falsely).
        let flags = if set {
            x
        } else {
            x.wrapping_sub(ONES) & !x & HIGHS
        };
        if flags != 0 {
            return at + (flags.trailing_zeros() / 8) as usize;
        }
        at += 8;
    }
    tail.iter()
        .position(|&m| (m != 0) == set)
        .map_or(row.len(), |k| at + k)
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

#[cfg(test)]
mod tests {
    use super::next_byte;

    /// The byte-by-byte search `next_byte` must agree with.
    fn scan(row: &[u8], from: usize, set: bool) -> usize {
        (from..row.len())
            .find(|&i| (row[i] != 0) == set)
            .unwrap_or(row.len())
    }

    #[test]
    fn word_search_finds_the_bytes_a_byte_search_finds() {
        // Runs of zeros and of values whose borrow patterns matter to the zero search (0x01
        // next to a zero, 0x80, 0xff), of lengths either side of a word, from every start.
        let values = [0u8, 1, 0x7f, 0x80, 0xff, 2];
        let mut state = 0x2545_f491_4f6c_dd1d_u64;
        let mut random = |n: u64| {
            state = state
                .wrapping_mul(6_364_136_223_846_793_005)
                .wrapping_add(1_442_695_040_888_963_407);
            (state >> 33) % n
        };
        for length in [0, 1, 7, 8, 9, 15, 16, 17, 63, 640] {
            for _ in 0..40 {
                let mut row = Vec::with_capacity(length);
                while row.len() < length {
                    let value = values[random(values.len() as u64) as usize];
                    let run = 1 + random(12) as usize;
                    row.extend(std::iter::repeat_n(value, run.min(length - row.len())));
                }
                for from in 0..=length {
                    for set in [true, false] {
                        assert_eq!(
                            next_byte(&row, from, set),
                            scan(&row, from, set),
                            "row {row:?}, from {from}, set {set}"
                        );
                    }
                }
            }
        }
    }
}
