//! The landing target, shared by the renderer (which paints it) and perception (which looks
//! for it): a red square whose four corners are the paper's landmarks, AprilTag 36h11 fiducial
//! markers at known places on it, and the extent of the deck around it.
//!
//! Deck frame: origin at the target centre, on the deck plane, x toward the ship's bow, y to
//! starboard, z down (the world's north, east and down when the heading is 0). A marker is drawn
//! with its own x axis (to the right in the tag image) along deck +y and its y axis (down in the
//! tag image) along deck −x, so it reads upright to the default camera of a vehicle facing the
//! bow.

mod tag36h11_codes;

use nalgebra::{Vector2, Vector3};

use crate::error::VisionError;
pub use tag36h11_codes::TAG36H11_CODES;

/// The AprilTag 36h11 family: 10 × 10 cells, a white outer ring, a black ring, 6 × 6 data cells.
pub mod tag36h11 {
    use super::TAG36H11_CODES;

    /// Cells across the whole tag, white ring included.
    pub const TOTAL_CELLS: usize = 10;
    /// Cells across the black-bordered square (the tag's nominal size).
    pub const BORDER_CELLS: usize = 8;
    /// Data cells (x, y) of bits 0..35, inside the black-bordered square (1-based within it).
    const BIT_X: [u8; 36] = [
        1, 2, 3, 4, 5, 2, 3, 4, 3, 6, 6, 6, 6, 6, 5, 5, 5, 4, 6, 5, 4, 3, 2, 5, 4, 3, 4, 1, 1, 1,
        1, 1, 2, 2, 2, 3,
    ];
    const BIT_Y: [u8; 36] = [
        1, 1, 1, 1, 1, 2, 2, 2, 3, 1, 2, 3, 4, 5, 2, 3, 4, 3, 6, 6, 6, 6, 6, 5, 5, 5, 4, 6, 5, 4,
        3, 2, 5, 4, 3, 4,
    ];

    /// Number of tags in the family.
    pub fn count() -> usize {
        TAG36H11_CODES.len()
    }

    /// The 36-bit code read from a tag's cells: `white(row, column)` of the 10 × 10 grid (white
    /// ring included, row-major as in [`pattern`]) for each data cell.
    pub fn code_from_cells(white: impl Fn(usize, usize) -> bool) -> u64 {
        (0..36).fold(0u64, |code, bit| {
            let on = white(usize::from(BIT_Y[bit]) + 1, usize::from(BIT_X[bit]) + 1);
            code | (u64::from(on) << (35 - bit))
        })
    }

    /// The 10 × 10 pattern of tag `id`, row-major (`[y][x]`, x right, y down), `true` = white;
    /// `None` for an id outside the family.
    pub fn pattern(id: usize) -> Option<[[bool; TOTAL_CELLS]; TOTAL_CELLS]> {
        let code = *TAG36H11_CODES.get(id)?;
        let mut cells = [[false; TOTAL_CELLS]; TOTAL_CELLS];
        for (i, row) in cells.iter_mut().enumerate() {
            for (j, cell) in row.iter_mut().enumerate() {
                // The outer ring is white, the next one black.
                *cell = i == 0 || j == 0 || i == TOTAL_CELLS - 1 || j == TOTAL_CELLS - 1;
            }
        }
        for bit in 0..36 {
            if code & (1u64 << (35 - bit)) != 0 {
                cells[usize::from(BIT_Y[bit]) + 1][usize::from(BIT_X[bit]) + 1] = true;
            }
        }
        Some(cells)
    }
}

/// What the target has painted at a point of the deck.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Paint {
    /// Bare deck (the renderer textures it).
    Deck,
    /// The red square.
    Red,
    /// A marker's black cell.
    Black,
    /// A marker's white cell.
    White,
    /// Beyond the deck's edge: the sea.
    OffDeck,
}

/// An AprilTag 36h11 marker on the deck.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FiducialMarker {
    /// Tag id in the 36h11 family.
    pub id: usize,
    /// Centre in the deck frame (m, x toward the bow, y to starboard).
    pub center_in_deck_m: Vector2<f64>,
    /// Side of the black-bordered square (m), AprilTag's "tag size".
    pub side_m: f64,
}

impl FiducialMarker {
    /// Corners of the black-bordered square in the deck frame (z = 0), in the tag image's
    /// order: top-left, top-right, bottom-right, bottom-left (tag x right, y down).
    pub fn corners_in_deck_m(&self) -> [Vector3<f64>; 4] {
        let h = 0.5 * self.side_m;
        let c = self.center_in_deck_m;
        // Tag x is deck +y (starboard), tag y (down in the image) is deck −x (astern).
        let at = |tag_x: f64, tag_y: f64| Vector3::new(c.x - tag_y, c.y + tag_x, 0.0);
        [at(-h, -h), at(h, -h), at(h, h), at(-h, h)]
    }

    /// The marker's paint at a deck point, or `None` outside its 10-cell square (white ring
    /// included).
    fn paint_at(
        &self,
        point_in_deck_m: &Vector2<f64>,
        pattern: &[[bool; 10]; 10],
    ) -> Option<Paint> {
        let cell = self.side_m / tag36h11::BORDER_CELLS as f64;
        let half_total = 0.5 * cell * tag36h11::TOTAL_CELLS as f64;
        let tag_x = point_in_deck_m.y - self.center_in_deck_m.y;
        let tag_y = self.center_in_deck_m.x - point_in_deck_m.x;
        if tag_x.abs() >= half_total || tag_y.abs() >= half_total {
            return None;
        }
        let column = (((tag_x + half_total) / cell) as usize).min(tag36h11::TOTAL_CELLS - 1);
        let row = (((tag_y + half_total) / cell) as usize).min(tag36h11::TOTAL_CELLS - 1);
        Some(if pattern[row][column] {
            Paint::White
        } else {
            Paint::Black
        })
    }
}

/// The landing target and the deck around it.
#[derive(Debug, Clone, PartialEq)]
pub struct TargetLayout {
    /// Side of the red square (m); its corners are the landmarks.
    pub square_side_m: f64,
    /// Markers, drawn over the red square.
    pub markers: Vec<FiducialMarker>,
    /// Deck length along x (bow–stern) and width along y (beam), centred on the target (m).
    pub deck_size_m: Vector2<f64>,
    patterns: Vec<[[bool; 10]; 10]>,
}

impl TargetLayout {
    /// A layout, checked: ids in the family and distinct, markers inside the red square, the
    /// square on the deck.
    pub fn new(
        square_side_m: f64,
        markers: Vec<FiducialMarker>,
        deck_size_m: Vector2<f64>,
    ) -> Result<Self, VisionError> {
        let out_of_range = |name, value: f64, allowed| {
            VisionError::OutOfRange(deckland_core::OutOfRange::new(name, value, allowed))
        };
        deckland_core::check_range(
            "target.square_side_m",
            square_side_m,
            0.01,
            100.0,
            "[0.01, 100] m",
        )?;
        for (i, &extent) in deck_size_m.iter().enumerate() {
            let name = if i == 0 {
                "target.deck_length_m"
            } else {
                "target.deck_width_m"
            };
            deckland_core::check_range(
                name,
                extent,
                square_side_m,
                1e4,
                "at least target.square_side_m, at most 10 km",
            )?;
        }
        let mut patterns = Vec::with_capacity(markers.len());
        for (i, marker) in markers.iter().enumerate() {
            let pattern = tag36h11::pattern(marker.id).ok_or_else(|| {
                out_of_range(
                    "target.marker.id",
                    marker.id as f64,
                    "a tag36h11 id, 0..=586",
                )
            })?;
            if markers[..i].iter().any(|m| m.id == marker.id) {
                return Err(out_of_range(
                    "target.marker.id",
                    marker.id as f64,
                    "distinct for every marker",
                ));
            }
            let half_total = 0.5 * marker.side_m * 10.0 / 8.0;
            let reach = marker.center_in_deck_m.abs().max() + half_total;
            if !(marker.side_m.is_finite() && marker.side_m > 0.0) || reach > 0.5 * square_side_m {
                return Err(out_of_range(
                    "target.marker.side_m",
                    marker.side_m,
                    "positive, and the marker with its white ring must lie inside the red square",
                ));
            }
            let overlaps = markers[..i].iter().any(|other| {
                let reach = 0.5 * (marker.side_m + other.side_m) * 10.0 / 8.0;
                let gap = (marker.center_in_deck_m - other.center_in_deck_m).abs();
                gap.x < reach && gap.y < reach
            });
            if overlaps {
                return Err(out_of_range(
                    "target.marker.center_m",
                    marker.id as f64,
                    "markers (with their white rings) must not overlap",
                ));
            }
            patterns.push(pattern);
        }
        Ok(Self {
            square_side_m,
            markers,
            deck_size_m,
            patterns,
        })
    }

    /// The paper's target scaled to a red square of `square_side_m`: tags and their places
    /// scale with the square, the deck stays 10 m × 6 m (or grows to hold the square).
    pub fn paper_with_square_side(square_side_m: f64) -> Result<Self, VisionError> {
        let base = Self::paper_default();
        let scale = square_side_m / base.square_side_m;
        let markers = base
            .markers
            .iter()
            .map(|m| FiducialMarker {
                id: m.id,
                center_in_deck_m: m.center_in_deck_m * scale,
                side_m: m.side_m * scale,
            })
            .collect();
        let deck = base.deck_size_m.map(|extent| extent.max(square_side_m));
        Self::new(square_side_m, markers, deck)
    }

    /// The paper's target: a 1 m red square with four 0.2 m tags (ids 0–3) in its quadrants and
    /// a 0.24 m tag (id 4) at the centre, on a 10 m × 6 m deck (a patrol boat's landing area).
    pub fn paper_default() -> Self {
        let tag = |id, x, y, side_m| FiducialMarker {
            id,
            center_in_deck_m: Vector2::new(x, y),
            side_m,
        };
        let markers = vec![
            tag(0, 0.28, -0.28, 0.2),
            tag(1, 0.28, 0.28, 0.2),
            tag(2, -0.28, 0.28, 0.2),
            tag(3, -0.28, -0.28, 0.2),
            tag(4, 0.0, 0.0, 0.24),
        ];
        Self::new(1.0, markers, Vector2::new(10.0, 6.0))
            .unwrap_or_else(|_| unreachable!("the default layout is valid"))
    }

    /// The four landmarks, the red square's corners, in the deck frame (z = 0): forward-starboard,
    /// aft-starboard, aft-port, forward-port. Their centroid is the target centre.
    pub fn landmarks_in_deck_m(&self) -> [Vector3<f64>; 4] {
        let h = 0.5 * self.square_side_m;
        [
            Vector3::new(h, h, 0.0),
            Vector3::new(-h, h, 0.0),
            Vector3::new(-h, -h, 0.0),
            Vector3::new(h, -h, 0.0),
        ]
    }

    /// Half the sides (m, along deck x and y) of a box centred on the target that holds all of
    /// its paint, the red square and every marker with its white ring: [`paint_at`]
    /// (Self::paint_at) gives `Deck` or `OffDeck` at every point outside it. Widened by a
    /// hair, so that the promise holds through the rounding of the markers' own tests.
    pub fn painted_half_extent_m(&self) -> Vector2<f64> {
        let square = Vector2::repeat(0.5 * self.square_side_m);
        let extent = self.markers.iter().fold(square, |extent, marker| {
            let cell = marker.side_m / tag36h11::BORDER_CELLS as f64;
            let half_total = 0.5 * cell * tag36h11::TOTAL_CELLS as f64;
            extent.sup(&(marker.center_in_deck_m.abs() + Vector2::repeat(half_total)))
        });
        extent.map(|e| e * (1.0 + 1e-9) + 1e-9)
    }

    /// What is painted at a deck point.
    pub fn paint_at(&self, point_in_deck_m: &Vector2<f64>) -> Paint {
        for (marker, pattern) in self.markers.iter().zip(&self.patterns) {
            if let Some(paint) = marker.paint_at(point_in_deck_m, pattern) {
                return paint;
            }
        }
        let h = 0.5 * self.square_side_m;
        if point_in_deck_m.x.abs() < h && point_in_deck_m.y.abs() < h {
            Paint::Red
        } else if point_in_deck_m.x.abs() <= 0.5 * self.deck_size_m.x
            && point_in_deck_m.y.abs() <= 0.5 * self.deck_size_m.y
        {
            Paint::Deck
        } else {
            Paint::OffDeck
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn no_paint_lies_outside_the_painted_extent() {
        let cornered = TargetLayout::new(
            1.0,
            vec![FiducialMarker {
                id: 7,
                center_in_deck_m: Vector2::new(0.37, -0.37),
                side_m: 0.2,
            }],
            Vector2::new(10.0, 6.0),
        )
        .unwrap();
        let layouts = [
            TargetLayout::paper_default(),
            TargetLayout::paper_with_square_side(2.4).unwrap(),
            cornered,
        ];
        for layout in layouts {
            let extent = layout.painted_half_extent_m();
            // The paint that reaches furthest along each axis.
            let mut reach = Vector2::zeros();
            // A 2 mm grid over a box 20 % larger than the extent.
            let half = 1.2 * extent;
            let n = (2.0 * half.max() / 0.002) as i64;
            for i in 0..=n {
                for j in 0..=n {
                    let p = Vector2::new(
                        -half.x + 2.0 * half.x * i as f64 / n as f64,
                        -half.y + 2.0 * half.y * j as f64 / n as f64,
                    );
                    let plain = matches!(layout.paint_at(&p), Paint::Deck | Paint::OffDeck);
                    let outside = p.x.abs() >= extent.x || p.y.abs() >= extent.y;
                    assert!(plain || !outside, "paint at {p:?}, outside {extent:?}");
                    if !plain {
                        reach = reach.sup(&p.abs());
                    }
                }
            }
            // And the box is no larger than the paint (within the grid's step).
            assert!(
                (extent - reach).max() < 0.004,
                "{extent:?} against {reach:?}"
            );
        }
    }

    #[test]
    fn the_family_has_the_known_first_and_last_codes_and_hamming_distance() {
        assert_eq!(tag36h11::count(), 587);
        assert_eq!(TAG36H11_CODES[0], 0xd7e00984b);
        assert_eq!(TAG36H11_CODES[586], 0xe8b772fe0);
        // "h11": every pair of codes differs in at least 11 bits (checked on a sample of pairs).
        for i in (0..587).step_by(7) {
            for j in (i + 1..587).step_by(13) {
                let distance = (TAG36H11_CODES[i] ^ TAG36H11_CODES[j]).count_ones();
                assert!(distance >= 11, "tags {i} and {j} differ in {distance} bits");
            }
        }
    }

    #[test]
    fn patterns_have_the_white_and_black_rings_and_the_code_inside() {
        let p = tag36h11::pattern(0).unwrap();
        let ring = |k: usize| {
            [
                p[k][k..10 - k].to_vec(),
                p[9 - k][k..10 - k].to_vec(),
                (k..10 - k).map(|i| p[i][k]).collect(),
                (k..10 - k).map(|i| p[i][9 - k]).collect(),
            ]
            .concat()
        };
        assert!(ring(0).iter().all(|&white| white), "outer ring is white");
        assert!(ring(1).iter().all(|&white| !white), "second ring is black");
        // Bit 0 (most significant) of 0xd7e00984b is 1: data cell (1, 1), i.e. pattern [2][2].
        assert!(p[2][2]);
        let white_data = (2..8)
            .flat_map(|y| (2..8).map(move |x| (x, y)))
            .filter(|&(x, y)| p[y][x])
            .count();
        assert_eq!(white_data as u32, TAG36H11_CODES[0].count_ones());
        assert!(tag36h11::pattern(587).is_none());
        // Reading the pattern's cells gives the code back.
        for id in [0, 1, 4, 300, 586] {
            let p = tag36h11::pattern(id).unwrap();
            assert_eq!(
                tag36h11::code_from_cells(|row, column| p[row][column]),
                TAG36H11_CODES[id]
            );
        }
    }

    #[test]
    fn the_default_layout_paints_the_square_markers_deck_and_sea() {
        let layout = TargetLayout::paper_default();
        let paint = |x, y| layout.paint_at(&Vector2::new(x, y));
        assert_eq!(paint(0.45, 0.0), Paint::Red);
        assert_eq!(paint(0.6, 0.0), Paint::Deck);
        assert_eq!(paint(5.2, 0.0), Paint::OffDeck);
        assert_eq!(paint(0.0, 3.1), Paint::OffDeck);
        // The centre tag's outer ring is white, its black ring black.
        let cell = 0.24 / 8.0;
        assert_eq!(paint(0.0, -4.5 * cell), Paint::White);
        assert_eq!(paint(0.0, -3.5 * cell), Paint::Black);
        let corners = layout.landmarks_in_deck_m();
        let centroid = corners.iter().sum::<Vector3<f64>>() / 4.0;
        assert!(centroid.norm() < 1e-15);
    }

    #[test]
    fn marker_corners_follow_the_tag_image_order() {
        let marker = FiducialMarker {
            id: 3,
            center_in_deck_m: Vector2::new(1.0, 2.0),
            side_m: 0.2,
        };
        let [top_left, top_right, bottom_right, bottom_left] = marker.corners_in_deck_m();
        // Top of the tag image is toward the bow, its right to starboard.
        assert!(top_left.x > bottom_left.x && top_right.y > top_left.y);
        assert!(((bottom_right - top_left).norm() - 0.2 * 2f64.sqrt()).abs() < 1e-12);
    }

    #[test]
    fn bad_layouts_name_the_key() {
        let tag = |id, side_m| FiducialMarker {
            id,
            center_in_deck_m: Vector2::zeros(),
            side_m,
        };
        let deck = Vector2::new(10.0, 6.0);
        for (markers, side, key) in [
            (vec![tag(600, 0.2)], 1.0, "target.marker.id"),
            (vec![tag(1, 0.2), tag(1, 0.1)], 1.0, "target.marker.id"),
            (vec![tag(1, 0.9)], 1.0, "target.marker.side_m"),
            (
                vec![tag(1, 0.2), tag(2, 0.2)],
                1.0,
                "target.marker.center_m",
            ),
            (vec![], -1.0, "target.square_side_m"),
        ] {
            let err = TargetLayout::new(side, markers, deck).unwrap_err();
            assert!(err.to_string().contains(key), "{err}");
        }
        let err = TargetLayout::new(1.0, vec![], Vector2::new(0.5, 6.0)).unwrap_err();
        assert!(err.to_string().contains("target.deck_length_m"), "{err}");
    }
}
