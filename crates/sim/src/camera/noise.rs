//! Seeded value noise for the procedural textures: a lattice of hashed random values,
//! interpolated smoothly, summed over octaves. Optionally periodic, so a tile repeats without a
//! seam.

/// A well-mixed 64-bit hash (SplitMix64's finaliser).
fn mix(mut z: u64) -> u64 {
    z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
    z ^ (z >> 31)
}

/// The lattice value at `(x, y)` for `seed`, uniform in [0, 1).
fn lattice(x: i64, y: i64, seed: u64) -> f64 {
    let h = mix(seed
        ^ mix((x as u64).wrapping_mul(0x9e37_79b9_7f4a_7c15)
            ^ (y as u64).wrapping_add(0x632b_e59b_d9b4_e019)));
    (h >> 11) as f64 / (1u64 << 53) as f64
}

// `value_noise` and `fractal_noise` are the definition, point by point; the textures are baked
// with `NoiseRow`, which the tests hold to them bit for bit.

/// Value noise at `(x, y)` (lattice units), in [0, 1]. With `period` the lattice repeats every
/// `period` cells in both directions.
#[cfg(test)]
pub fn value_noise(x: f64, y: f64, seed: u64, period: Option<i64>) -> f64 {
    let (x0, y0) = (x.floor(), y.floor());
    let (fx, fy) = (x - x0, y - y0);
    // Smootherstep: C² across cells, so gradients (what optical flow tracks) have no creases.
    let fade = |t: f64| t * t * t * (t * (t * 6.0 - 15.0) + 10.0);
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

/// `fractal_noise` along a row of constant `x`, bit for bit, for baking textures a row at a
/// time: each octave keeps the lattice values of the cell it is in (the interpolation along x,
/// fixed for the row) until `y` leaves that cell, so coarse octaves hash once per cell rather than
/// once per texel.
#[derive(Debug, Clone)]
pub struct NoiseRow {
    octaves: Vec<OctaveRow>,
    norm: f64,
}

#[derive(Debug, Clone)]
struct OctaveRow {
    amplitude: f64,
    frequency: f64,
    seed: u64,
    period: Option<i64>,
    xi: i64,
    sx: f64,
    /// The cell row `yi` the cached `top`/`bottom` belong to.
    cell: Option<i64>,
    top: f64,
    bottom: f64,
}

impl NoiseRow {
    /// The row `x = x_m` of `fractal_noise(x_m, ·, cell_m, octaves, persistence, seed, period_m)`.
    pub fn new(
        x_m: f64,
        cell_m: f64,
        octaves: u32,
        persistence: f64,
        seed: u64,
        period_m: Option<f64>,
    ) -> Self {
        let fade = |t: f64| t * t * t * (t * (t * 6.0 - 15.0) + 10.0);
        let (mut norm, mut amplitude, mut frequency) = (0.0, 1.0, 1.0 / cell_m);
        let mut rows = Vec::with_capacity(octaves as usize);
        for octave in 0..octaves {
            let x = x_m * frequency;
            let x0 = x.floor();
            rows.push(OctaveRow {
                amplitude,
                frequency,
                seed: mix(seed.wrapping_add(u64::from(octave))),
                period: period_m.map(|p| (p * frequency).round() as i64),
                xi: x0 as i64,
                sx: fade(x - x0),
                cell: None,
                top: 0.0,
                bottom: 0.0,
            });
            norm += amplitude;
            amplitude *= persistence;
            frequency *= 2.0;
        }
        Self {
            octaves: rows,
            norm,
        }
    }

    /// The noise at every `(x_m, ys[j])` into `out[j]`, the same bits as `fractal_noise` point by
    /// point. Octave by octave over the whole row: the texels' sums do not wait on each other.
    pub fn fill(&mut self, ys: &[f64], out: &mut [f64]) {
        let fade = |t: f64| t * t * t * (t * (t * 6.0 - 15.0) + 10.0);
        out.fill(0.0);
        for o in &mut self.octaves {
            for (y_m, sum) in ys.iter().zip(out.iter_mut()) {
                let y = y_m * o.frequency;
                let truncated = y as i64;
                let yi = truncated - i64::from((truncated as f64) > y);
                let y0 = yi as f64;
                if o.cell != Some(yi) {
                    let at = |dx: i64, dy: i64| {
                        let (mut cx, mut cy) = (o.xi + dx, yi + dy);
                        if let Some(p) = o.period {
                            cx = cx.rem_euclid(p);
                            cy = cy.rem_euclid(p);
                        }
                        lattice(cx, cy, o.seed)
                    };
                    // Stepping into the next cell along the row, its top edge is the last
                    // cell's bottom: half the lattice values.
                    o.top = if o.cell == Some(yi - 1) {
                        o.bottom
                    } else {
                        at(0, 0) + o.sx * (at(1, 0) - at(0, 0))
                    };
                    o.bottom = at(0, 1) + o.sx * (at(1, 1) - at(0, 1));
                    o.cell = Some(yi);
                }
                let sy = fade(y - y0);
                *sum += o.amplitude * (o.top + sy * (o.bottom - o.top));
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
    fn noise_rows_equal_the_fractal_noise_bit_for_bit() {
        for (period, cell) in [(None, 0.64), (Some(20.48), 0.32)] {
            for row in 0..20 {
                let x = -3.0 + row as f64 * 0.137;
                let ys: Vec<f64> = (0..2000)
                    .map(|column| -5.0 + column as f64 * 0.005)
                    .collect();
                let mut filled = vec![0.0; ys.len()];
                NoiseRow::new(x, cell, 8, 0.8, 5, period).fill(&ys, &mut filled);
                for (column, (&y, filled)) in ys.iter().zip(&filled).enumerate() {
                    let exact = fractal_noise(x, y, cell, 8, 0.8, 5, period).to_bits();
                    assert_eq!(filled.to_bits(), exact, "row {row}, column {column}");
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
