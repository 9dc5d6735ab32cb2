//! Seeded value noise for the procedural textures: a lattice of hashed random values,
//! interpolated smoothly, summed over octaves. Optionally periodic, so a tile repeats without a
//! seam.

/// A well-mixed 64-bit hash (SplitMix64's finaliser).
#[inline(always)]
fn mix(mut z: u64) -> u64 {
    z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
    z ^ (z >> 31)
}

/// The lattice value at `(x, y)` for `seed`, uniform in [0, 1).
#[inline(always)]
fn lattice(x: i64, y: i64, seed: u64) -> f64 {
    let h = mix(seed
        ^ mix((x as u64).wrapping_mul(0x9e37_79b9_7f4a_7c15)
            ^ (y as u64).wrapping_add(0x632b_e59b_d9b4_e019)));
    (h >> 11) as f64 / (1u64 << 53) as f64
}

/// Smootherstep: C² across cells, so gradients (what optical flow tracks) have no creases.
#[inline(always)]
fn fade(t: f64) -> f64 {
    t * t * t * (t * (t * 6.0 - 15.0) + 10.0)
}

// `value_noise` and `fractal_noise` are the definition, point by point; the textures are baked
// with `NoiseRow`, which the tests hold to them bit for bit.

/// Value noise at `(x, y)` (lattice units), in [0, 1]. With `period` the lattice repeats every
/// `period` cells in both directions.
#[cfg(test)]
pub fn value_noise(x: f64, y: f64, seed: u64, period: Option<i64>) -> f64 {
    let (x0, y0) = (x.floor(), y.floor());
    let (fx, fy) = (x - x0, y - y0);
    let (sx, sy) = (fade(fx), fade(fy));
    let (xi, yi) = (x0 as i64, y0 as i64);
    let at = |dx: i64, dy: i64| {
        let (mut cx, mut cy) = (xi + dx, yi + dy);
        if let Some(p) = period {
            cx = cx.rem_euclid(p);
            cy = cy.rem_euclid(p);
        }
        lattice(cx, cy, seed)
    };
    let top = at(0, 0) + sx * (at(1, 0) - at(0, 0));
    let bottom = at(0, 1) + sx * (at(1, 1) - at(0, 1));
    top + sy * (bottom - top)
}

/// Sum of `octaves` of value noise, the first with cells of `cell_m`, each next one twice as
/// fine and `persistence` times as strong (0.5: the classic pink spectrum; higher keeps more
/// fine detail); normalised to [0, 1]. With `period_m` the result tiles with that period
/// (which must be a whole number of the coarsest cells).
#[cfg(test)]
pub fn fractal_noise(
    x_m: f64,
    y_m: f64,
    cell_m: f64,
    octaves: u32,
    persistence: f64,
    seed: u64,
    period_m: Option<f64>,
) -> f64 {
    let (mut sum, mut norm, mut amplitude, mut frequency) = (0.0, 0.0, 1.0, 1.0 / cell_m);
    for octave in 0..octaves {
        let period = period_m.map(|p| (p * frequency).round() as i64);
        sum += amplitude
            * value_noise(
                x_m * frequency,
                y_m * frequency,
                mix(seed.wrapping_add(u64::from(octave))),
                period,
            );
        norm += amplitude;
        amplitude *= persistence;
        frequency *= 2.0;
    }
    sum / norm
}

/// `fractal_noise` over a grid of points, a row of constant `x` at a time along the fixed
/// columns `ys`, bit for bit, for baking textures. What depends on `y` alone (each octave's
/// cell row and blend along y) is worked out once for all rows; each octave keeps its lattice
/// values down the two cell columns `xi` and `xi + 1` while the rows stay between them, and a
/// row in the next cell column reuses the right one as its left: the finest octave hashes once
/// per texel, the coarser ones a fraction of that. Rows in order are cheapest; any order gives
/// the same values.
#[derive(Debug, Clone)]
pub struct NoiseGrid {
    octaves: Vec<OctaveGrid>,
    norm: f64,
}

#[derive(Debug, Clone)]
struct OctaveGrid {
    amplitude: f64,
    frequency: f64,
    seed: u64,
    period: Option<i64>,
    /// The first cell row the columns reach, and each column's cell row counted from it.
    first_cell: i64,
    cell_of: Vec<usize>,
    /// Each column's smootherstep blend along y within its cell.
    sy: Vec<f64>,
    /// The cell column whose lattice values `left` (at `xi`) and `right` (at `xi + 1`) hold,
    /// one per cell row from `first_cell`.
    xi: Option<i64>,
    left: Vec<f64>,
    right: Vec<f64>,
    /// The lattice blended along x for the current row, per cell row.
    edge: Vec<f64>,
}

impl OctaveGrid {
    /// The lattice values of cell column `cx` at the cell rows from `first_cell` on.
    #[inline(always)]
    fn lattice_column(&self, cx: i64, column: &mut [f64]) {
        match self.period {
            Some(p) => {
                // Wrapped: the rows count up through the period (one division per column, not
                // two per value).
                let cx = cx.rem_euclid(p);
                let mut cy = self.first_cell.rem_euclid(p);
                for value in column.iter_mut() {
                    *value = lattice(cx, cy, self.seed);
                    cy += 1;
                    if cy == p {
                        cy = 0;
                    }
                }
            }
            None => {
                for (k, value) in column.iter_mut().enumerate() {
                    *value = lattice(cx, self.first_cell + k as i64, self.seed);
                }
            }
        }
    }
}

impl NoiseGrid {
    /// `fractal_noise(·, ys[j], cell_m, octaves, persistence, seed, period_m)` for every
    /// column `ys[j]` (finite values).
    pub fn new(
        ys: &[f64],
        cell_m: f64,
        octaves: u32,
        persistence: f64,
        seed: u64,
        period_m: Option<f64>,
    ) -> Self {
        let (mut norm, mut amplitude, mut frequency) = (0.0, 1.0, 1.0 / cell_m);
        let mut grids = Vec::with_capacity(octaves as usize);
        for octave in 0..octaves {
            let cells: Vec<i64> = ys
                .iter()
                .map(|y_m| (y_m * frequency).floor() as i64)
                .collect();
            let first_cell = cells.iter().copied().min().unwrap_or(0);
            let last_cell = cells.iter().copied().max().unwrap_or(0);
            // Each cell reads its own row of the lattice and the next.
            let rows = (last_cell - first_cell + 2) as usize;
            grids.push(OctaveGrid {
                amplitude,
                frequency,
                seed: mix(seed.wrapping_add(u64::from(octave))),
                period: period_m.map(|p| (p * frequency).round() as i64),
                first_cell,
                cell_of: cells.iter().map(|&c| (c - first_cell) as usize).collect(),
                sy: ys
                    .iter()
                    .zip(&cells)
                    .map(|(y_m, &cell)| fade(y_m * frequency - cell as f64))
                    .collect(),
                xi: None,
                left: vec![0.0; rows],
                right: vec![0.0; rows],
                edge: vec![0.0; rows],
            });
            norm += amplitude;
            amplitude *= persistence;
            frequency *= 2.0;
        }
        Self {
            octaves: grids,
            norm,
        }
    }

    /// The noise at every `(x_m, ys[j])` into `out[j]` (as many as the shorter of the two).
    /// Inlined, so that a caller compiled for a wide vector unit vectorises it.
    #[inline(always)]
    pub fn fill_row(&mut self, x_m: f64, out: &mut [f64]) {
        out.fill(0.0);
        for o in &mut self.octaves {
            let x = x_m * o.frequency;
            let x0 = x.floor();
            let (xi, sx) = (x0 as i64, fade(x - x0));
            if o.xi != Some(xi) {
                let mut left = std::mem::take(&mut o.left);
                let mut right = std::mem::take(&mut o.right);
                if o.xi == Some(xi - 1) {
                    // The next cell column: its left edge is the last one's right.
                    std::mem::swap(&mut left, &mut right);
                } else {
                    o.lattice_column(xi, &mut left);
                }
                o.lattice_column(xi + 1, &mut right);
                (o.left, o.right, o.xi) = (left, right, Some(xi));
            }
            for ((edge, &left), &right) in o.edge.iter_mut().zip(&o.left).zip(&o.right) {
                *edge = left + sx * (right - left);
            }
            let (edge, amplitude) = (&o.edge, o.amplitude);
            for ((sum, &cell), &sy) in out.iter_mut().zip(&o.cell_of).zip(&o.sy) {
                // `cell + 1` is inside `edge` by construction (rows = span + 2); `get` keeps
                // that unproven fact from becoming a panic branch.
                let (top, bottom) = (
                    edge.get(cell).copied().unwrap_or(0.0),
                    edge.get(cell + 1).copied().unwrap_or(0.0),
                );
                *sum += amplitude * (top + sy * (bottom - top));
            }
        }
        for sum in out.iter_mut() {
            *sum /= self.norm;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn noise_grid_rows_equal_the_fractal_noise_bit_for_bit() {
        for (period, cell) in [(None, 0.64), (Some(20.48), 0.32)] {
            let ys: Vec<f64> = (0..2000)
                .map(|column| -5.0 + column as f64 * 0.005)
                .collect();
            let mut grid = NoiseGrid::new(&ys, cell, 8, 0.8, 5, period);
            // Rows in order (the lattice columns carried from row to row), then some out of
            // order and repeated (the columns worked afresh).
            let in_order = (0..40).map(|row| -3.0 + row as f64 * 0.0137);
            let scattered = [0.7, -2.9, 0.7, 11.3, -3.0, -3.0 + 0.0137];
            for x in in_order.chain(scattered) {
                let mut filled = vec![0.0; ys.len()];
                grid.fill_row(x, &mut filled);
                for (column, (&y, filled)) in ys.iter().zip(&filled).enumerate() {
                    let exact = fractal_noise(x, y, cell, 8, 0.8, 5, period).to_bits();
                    assert_eq!(filled.to_bits(), exact, "row {x}, column {column}");
                }
            }
        }
    }

    #[test]
    fn noise_is_bounded_deterministic_and_seed_dependent() {
        let mut distinct = 0;
        for k in 0..1000 {
            let (x, y) = (k as f64 * 0.37, k as f64 * 0.91);
            let a = fractal_noise(x, y, 1.0, 5, 0.5, 3, None);
            assert!((0.0..=1.0).contains(&a));
            assert_eq!(
                a.to_bits(),
                fractal_noise(x, y, 1.0, 5, 0.5, 3, None).to_bits()
            );
            if (a - fractal_noise(x, y, 1.0, 5, 0.5, 4, None)).abs() > 1e-3 {
                distinct += 1;
            }
        }
        assert!(distinct > 900);
    }

    #[test]
    fn periodic_noise_tiles_without_a_seam() {
        for k in 0..50 {
            let (x, y) = (k as f64 * 0.13, k as f64 * 0.29);
            let a = fractal_noise(x, y, 0.5, 4, 0.6, 9, Some(8.0));
            let b = fractal_noise(x + 8.0, y - 16.0, 0.5, 4, 0.6, 9, Some(8.0));
            assert!((a - b).abs() < 1e-12);
        }
    }

    #[test]
    fn noise_is_continuous() {
        let a = fractal_noise(3.0, 4.0, 1.0, 6, 0.5, 1, None);
        let b = fractal_noise(3.0 + 1e-7, 4.0, 1.0, 6, 0.5, 1, None);
        assert!((a - b).abs() < 1e-4);
    }
}
