//! Image buffers: borrowed 8-bit frames as they come from a camera or a file, and the owned
//! `f32` planes the trackers work on.
//!
//! Row-major and tightly packed (no row padding). Pixel `(u, v)` is column `u`, row `v`, with its
//! centre at integer coordinates (OpenCV's convention).

/// A borrowed grey frame: `pixels.len() == width · height`.
#[derive(Debug, Clone, Copy)]
pub struct GrayImageRef<'a> {
    /// Columns.
    pub width: usize,
    /// Rows.
    pub height: usize,
    /// Intensities, row-major.
    pub pixels: &'a [u8],
}

/// A borrowed RGB frame: `pixels.len() == 3 · width · height`, R, G, B per pixel.
#[derive(Debug, Clone, Copy)]
pub struct RgbImageRef<'a> {
    /// Columns.
    pub width: usize,
    /// Rows.
    pub height: usize,
    /// Interleaved R, G, B bytes, row-major.
    pub pixels: &'a [u8],
}

/// An owned single-channel `f32` image.
#[derive(Debug, Clone, Default)]
pub struct Plane {
    width: usize,
    height: usize,
    /// At least `width × height` samples: the buffer keeps its largest size, so a plane
    /// resized back and forth (a pyramid's scratch, level after level) is not re-zeroed.
    data: Vec<f32>,
}

impl PartialEq for Plane {
    fn eq(&self, other: &Self) -> bool {
        self.width == other.width && self.height == other.height && self.data() == other.data()
    }
}

impl Plane {
    /// Columns.
    pub fn width(&self) -> usize {
        self.width
    }

    /// Rows.
    pub fn height(&self) -> usize {
        self.height
    }

    /// The samples, row-major.
    pub fn data(&self) -> &[f32] {
        &self.data[..self.width * self.height]
    }

    /// Row `v`.
    pub fn row(&self, v: usize) -> &[f32] {
        &self.data[v * self.width..(v + 1) * self.width]
    }

    /// Resizes to `width × height`, reusing the allocation; contents are unspecified.
    pub fn resize(&mut self, width: usize, height: usize) {
        self.width = width;
        self.height = height;
        if self.data.len() < width * height {
            self.data.resize(width * height, 0.0);
        }
    }

    /// Mutable samples, row-major.
    pub fn data_mut(&mut self) -> &mut [f32] {
        &mut self.data[..self.width * self.height]
    }

    /// The sample at `(u, v)` with coordinates clamped to the image (replicated border).
    #[inline]
    pub fn at_clamped(&self, u: isize, v: isize) -> f32 {
        let u = u.clamp(0, self.width as isize - 1) as usize;
        let v = v.clamp(0, self.height as isize - 1) as usize;
        self.data[v * self.width + u]
    }

    /// Bilinear sample at `(u, v)`, the border replicated beyond the edge.
    pub fn bilinear(&self, u: f32, v: f32) -> f32 {
        let (u0, v0) = (u.floor(), v.floor());
        let (fu, fv) = (u - u0, v - v0);
        let (iu, iv) = (u0 as isize, v0 as isize);
        let top = self.at_clamped(iu, iv) * (1.0 - fu) + self.at_clamped(iu + 1, iv) * fu;
        let bottom =
            self.at_clamped(iu, iv + 1) * (1.0 - fu) + self.at_clamped(iu + 1, iv + 1) * fu;
        top * (1.0 - fv) + bottom * fv
    }
}

/// Rec. 601 luma of an RGB frame into `out` (resized): (77 R + 150 G + 29 B + 128) / 256, the
/// weights the simulator's grey frames use.
pub fn rgb_to_gray(rgb: &RgbImageRef, out: &mut Vec<u8>) {
    let count = rgb.pixels.len() / 3;
    out.resize(count, 0);
    let pixels = &rgb.pixels[..3 * count];
    crate::simd::with_wide_vectors(
        #[inline(always)]
        || {
            // 16-bit arithmetic: the largest sum, 255 · 256 + 128, fits.
            for (o, p) in out.iter_mut().zip(pixels.chunks_exact(3)) {
                let (r, g, b) = (u16::from(p[0]), u16::from(p[1]), u16::from(p[2]));
                *o = ((77 * r + 150 * g + 29 * b + 128) >> 8) as u8;
            }
        },
    );
}
