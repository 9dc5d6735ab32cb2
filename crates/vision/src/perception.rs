//! The per-frame measurement pipeline: an RGB frame and the IMU in, `q`, `W` and η out.
//!
//! Each frame: grey conversion and pyramid; the red square's corners → `q`; points chosen in the
//! previous frame's annulus, tracked into this one (pyramidal Lucas–Kanade, each track started
//! where the gyro's rotation and the previous `W` carry the point) → bearing pairs → `W`,
//! stamped with this frame's time. η, the deck plane's normal in body axes, is an input (the
//! flight side computes it from the attitude and the deck's normal; `Rᵀe3` for a level deck).
//! Frames: world NED, body FRD. What cannot be measured in a frame is `None`, with the reason.

use nalgebra::{Point2, UnitQuaternion, Vector3};

use crate::camera::{CameraModel, CameraMount};
use crate::centroid::{
    SquarePlane, centroid_feature, centroid_from_landmarks, deck_normal_from_square,
    height_from_square,
};
use crate::error::VisionError;
use crate::features::{AnnulusGrid, DeckRegion, SelectionParams, SelectionScratch, select_points};
use crate::flow::{BearingPair, FlowContext, FlowEstimator, FlowScratch, estimate_w};
use crate::image::{GrayImageRef, RgbImageRef, rgb_to_gray};
use crate::landmarks::{
    DetectedMarker, LandmarkConfig, LandmarkScratch, LensMap, MarkerConfig, MarkerScratch,
    detect_markers, detect_red_square_through,
};
use crate::lk::{LkParams, LkScratch, TrackStatus, track};
use crate::pyramid::Pyramid;
use crate::target::{FiducialMarker, TargetLayout};

/// Pipeline settings.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PerceptionConfig {
    /// Lucas–Kanade settings.
    pub lk: LkParams,
    /// Point selection settings.
    pub selection: SelectionParams,
    /// Red-square detection settings.
    pub landmarks: LandmarkConfig,
    /// Which estimator computes `W`.
    pub estimator: FlowEstimator,
    /// Subtract the gyro's rotation from the flow (the paper's derotation).
    pub derotate: bool,
    /// Fewest tracked points for a `W`.
    pub min_tracked_points: usize,
    /// Side of the red square (m), for the height from its apparent size.
    pub square_side_m: f64,
    /// Start each track where the gyro's rotation and the previous frame's `W` carry the point,
    /// instead of where it was: Lucas–Kanade then starts near its answer and needs fewer
    /// iterations, and a sharp turn between frames does not outrun the pyramid.
    pub predict_tracks: bool,
    /// Where η, the deck plane's normal, comes from.
    pub deck_normal: DeckNormalSource,
    /// Take the flow's points from the deck within this radius (m) of the target, once a
    /// frame has measured `q` and the height, instead of from the annulus (`None`: always the
    /// annulus, the paper's). Only with the least-squares estimator: the annulus integral
    /// needs the annulus.
    pub deck_flow_radius_m: Option<f64>,
    /// Measure `q` and the height from the target's AprilTag markers when the red square is
    /// not whole in the view (fewer than four corners): down to contact, where the square no
    /// longer fits. The markers are the paper's layout scaled to `square_side_m`.
    pub markers: bool,
    /// Marker detection settings.
    pub marker_detection: MarkerConfig,
    /// Rolling shutter: the time from the first row's exposure to the last row's (s); the
    /// frame's time is the middle row's. Every bearing the pipeline measures is moved from its
    /// row's time to the frame's on the body's rate over the readout and the last `W`
    /// ([`RowTimes`]); 0 is a global shutter.
    pub readout_s: f64,
}

/// Where η, the deck plane's normal in body axes, comes from.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum DeckNormalSource {
    /// As given in the [`FrameContext`]: the attitude turning the deck's normal in world axes
    /// into body axes (`Rᵀe3`, the paper's level platform).
    Attitude,
    /// The attitude's η fused with the normal measured from the square's four corners and from
    /// each marker's ([`deck_normal_from_square`]; the markers' keep it measured below the
    /// height where the square fits the view), each weighted by its inverse variance: the image's from
    /// its sensitivity to `corner_noise_px`, the attitude's from `deck_tilt_sigma_rad`, how far
    /// the deck is expected to tilt from level. Far away the square's foreshortening says little
    /// and the attitude wins; near the deck the image does.
    Image {
        /// Standard deviation of each corner coordinate (px).
        corner_noise_px: f64,
        /// Standard deviation of the deck's tilt from level (rad).
        deck_tilt_sigma_rad: f64,
    },
}

impl DeckNormalSource {
    /// The image option with the defaults: corners to 0.1 px (the detector's corners err by
    /// 0.04–0.06 px RMS per coordinate on rendered frames 2–6 m over a tilted deck; twice
    /// that leaves room for real optics) and a deck tilting 5° (a patrol boat's roll at sea
    /// state 4 is about 3° RMS).
    pub const IMAGE: Self = Self::Image {
        corner_noise_px: 0.1,
        deck_tilt_sigma_rad: 5.0 * std::f64::consts::PI / 180.0,
    };

    /// A short name for files and summaries.
    pub fn name(self) -> &'static str {
        match self {
            Self::Attitude => "attitude",
            Self::Image { .. } => "image",
        }
    }
}

/// A square whose recovered shape is further than this from a square (see
/// [`SquarePlane::squareness_error`]) is a bad detection, not a tilted deck: its normal is not
/// used.
const MAX_SQUARENESS_ERROR: f64 = 0.1;

/// The planes measured from several squares on the deck (the red square, the markers) as one:
/// their normals weighted by their inverse variances. Planes whose shape is too far from a
/// square are left out; the result's `squareness_error` is the worst of those kept.
fn combined_planes(planes: impl Iterator<Item = SquarePlane>) -> Option<SquarePlane> {
    let (mut sum, mut weight_sum, mut worst) = (Vector3::zeros(), 0.0, 0.0f64);
    for plane in planes.filter(|p| p.squareness_error <= MAX_SQUARENESS_ERROR) {
        let weight = 1.0 / (plane.sigma_rad_per_px * plane.sigma_rad_per_px).max(1e-12);
        sum += plane.normal_in_body * weight;
        weight_sum += weight;
        worst = worst.max(plane.squareness_error);
    }
    (weight_sum > 0.0).then_some(())?;
    Some(SquarePlane {
        normal_in_body: sum.try_normalize(1e-12)?,
        sigma_rad_per_px: 1.0 / weight_sum.sqrt(),
        squareness_error: worst,
    })
}

/// η from the attitude's `attitude_eta` and the image's `plane`, as `source` says; the image's
/// plane when it took part.
fn fused_deck_normal(
    source: DeckNormalSource,
    attitude_eta: &Vector3<f64>,
    plane: Option<SquarePlane>,
) -> (Vector3<f64>, Option<SquarePlane>) {
    let DeckNormalSource::Image {
        corner_noise_px,
        deck_tilt_sigma_rad,
    } = source
    else {
        return (*attitude_eta, None);
    };
    match plane {
        Some(plane) if plane.squareness_error <= MAX_SQUARENESS_ERROR => {
            let image_sigma_rad = plane.sigma_rad_per_px * corner_noise_px;
            let image_weight = 1.0 / (image_sigma_rad * image_sigma_rad).max(1e-12);
            let attitude_weight = 1.0 / (deck_tilt_sigma_rad * deck_tilt_sigma_rad).max(1e-12);
            let fused = (attitude_eta * attitude_weight + plane.normal_in_body * image_weight)
                .try_normalize(1e-12)
                .unwrap_or(*attitude_eta);
            (fused, Some(plane))
        }
        _ => (*attitude_eta, None),
    }
}

impl PerceptionConfig {
    /// This configuration with `W` from `estimator`, and the settings the estimator needs:
    /// the annulus integral has no outlier rejection, so it drops bad tracks by Lucas–Kanade's
    /// forward–backward check (0.1 px); the robust least squares rejects them itself and needs
    /// no check (which would double the tracking cost).
    pub fn with_estimator(mut self, estimator: FlowEstimator) -> Self {
        self.estimator = estimator;
        self.lk.forward_backward_px = match estimator {
            FlowEstimator::Annulus => Some(ANNULUS_FORWARD_BACKWARD_PX),
            FlowEstimator::WeightedLeastSquares => None,
        };
        self
    }
}

/// The pipeline's settings a user chooses (a scenario's `[measurement]`, a recording's
/// `[perception]`); [`PerceptionSettings::config`] makes the full configuration from them the
/// same way for the simulator and for `perceive`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PerceptionSettings {
    /// Which estimator computes `W`.
    pub estimator: FlowEstimator,
    /// Subtract the gyro's rotation from the flow.
    pub derotate: bool,
    /// Flow points per frame.
    pub points: usize,
    /// Lucas–Kanade pyramid levels (OpenCV's `maxLevel + 1`).
    pub pyramid_levels: usize,
    /// Start each track where the gyro and the last `W` carry the point.
    pub predict_tracks: bool,
    /// Side of the red square (m).
    pub square_side_m: f64,
    /// Where η comes from.
    pub deck_normal: DeckNormalSource,
    /// Flow points from the deck within this radius of the target (m), as
    /// [`PerceptionConfig::deck_flow_radius_m`].
    pub deck_flow_radius_m: Option<f64>,
    /// `q` and the height from the markers too, as [`PerceptionConfig::markers`].
    pub markers: bool,
    /// The camera's rolling-shutter readout (s), as [`PerceptionConfig::readout_s`].
    pub readout_s: f64,
}

impl Default for PerceptionSettings {
    /// The defaults of [`PerceptionConfig`].
    fn default() -> Self {
        let c = PerceptionConfig::default();
        Self {
            estimator: c.estimator,
            derotate: c.derotate,
            points: c.selection.count,
            pyramid_levels: c.lk.levels,
            predict_tracks: c.predict_tracks,
            square_side_m: c.square_side_m,
            deck_normal: c.deck_normal,
            deck_flow_radius_m: c.deck_flow_radius_m,
            markers: c.markers,
            readout_s: c.readout_s,
        }
    }
}

impl PerceptionSettings {
    /// The full configuration: the defaults, these settings, and what the estimator needs.
    pub fn config(&self) -> PerceptionConfig {
        let mut config = PerceptionConfig {
            derotate: self.derotate,
            square_side_m: self.square_side_m,
            predict_tracks: self.predict_tracks,
            deck_normal: self.deck_normal,
            deck_flow_radius_m: self.deck_flow_radius_m,
            markers: self.markers,
            readout_s: self.readout_s,
            ..PerceptionConfig::default()
        }
        .with_estimator(self.estimator);
        config.selection.count = self.points;
        config.lk.levels = self.pyramid_levels;
        config
    }
}

/// The forward–backward limit that goes with the annulus estimator (px).
const ANNULUS_FORWARD_BACKWARD_PX: f32 = 0.1;

impl Default for PerceptionConfig {
    fn default() -> Self {
        Self {
            lk: LkParams::default(),
            selection: SelectionParams::default(),
            landmarks: LandmarkConfig::default(),
            estimator: FlowEstimator::WeightedLeastSquares,
            derotate: true,
            min_tracked_points: 12,
            // The paper's target.
            square_side_m: 1.0,
            predict_tracks: true,
            deck_normal: DeckNormalSource::Attitude,
            deck_flow_radius_m: None,
            markers: false,
            marker_detection: MarkerConfig::default(),
            readout_s: 0.0,
        }
    }
}

/// What the flight side knows of one frame's time besides the image: the gyro over the
/// interval since the previous frame and the deck plane's normal.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FrameContext {
    /// Gyro rate averaged over the interval since the previous frame (body, rad/s).
    pub gyro_mean_in_body_radps: Vector3<f64>,
    /// Gyro rate averaged over this frame's readout (body, rad/s): what turns a row's bearings
    /// to the frame's time with a rolling shutter (unused with a global shutter).
    pub gyro_over_readout_in_body_radps: Vector3<f64>,
    /// η, the deck plane's normal in body axes at the frame's time, pointing toward the deck
    /// (`Rᵀe3` for a level deck and the attitude `R`).
    pub deck_normal_in_body: Vector3<f64>,
}

/// Why a value is missing from a frame's measurement.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Missing {
    /// No red square in the frame.
    NoTarget,
    /// Fewer than three corners of the square seen.
    TooFewCorners,
    /// The first frame of a sequence: no flow yet.
    FirstFrame,
    /// Too few points tracked.
    TooFewTracks,
    /// The tracked points do not determine `W`.
    FlowUndetermined,
}

impl Missing {
    /// A short name for summaries.
    pub fn name(self) -> &'static str {
        match self {
            Self::NoTarget => "no target",
            Self::TooFewCorners => "fewer than 3 corners",
            Self::FirstFrame => "first frame",
            Self::TooFewTracks => "too few tracked points",
            Self::FlowUndetermined => "flow undetermined",
        }
    }
}

/// One frame's measurement.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FrameMeasurement {
    /// The frame's time (s).
    pub t_s: f64,
    /// Centroid feature `q` (body frame), or why not.
    pub q_in_body: Result<Vector3<f64>, Missing>,
    /// Translational optical flow `W` (body frame, 1/s), or why not.
    pub w_in_body_per_s: Result<Vector3<f64>, Missing>,
    /// Height above the deck from the square's apparent size (m), or why not (two corners
    /// suffice).
    pub height_m: Result<f64, Missing>,
    /// η, the deck normal in the body frame this frame's features used: as given, or fused
    /// with the image's ([`DeckNormalSource::Image`]).
    pub eta_in_body: Vector3<f64>,
    /// The deck plane measured from the square, when it took part in `eta_in_body`.
    pub image_plane: Option<SquarePlane>,
    /// Points tracked from the previous frame.
    pub points_tracked: usize,
    /// Corners of the red square seen.
    pub landmarks_seen: usize,
    /// The corners (cyclic slots; `None`: not in the image).
    pub corners_px: [Option<Point2<f64>>; 4],
    /// Markers decoded (looked for only when the square is not whole in the view); when any
    /// were, `q` and the height are theirs.
    pub markers_seen: usize,
    /// The estimator that computed `W`.
    pub estimator: FlowEstimator,
}

#[derive(Default)]
struct SecondHalf {
    predicted: Vec<Point2<f32>>,
    tracked: Vec<Point2<f32>>,
    status: Vec<TrackStatus>,
    scratch: LkScratch,
    pairs: Vec<BearingPair>,
}

struct PreviousFrame {
    t_s: f64,
    /// How its rows' bearings move to its time.
    row_times: RowTimes,
    eta_in_body: Vector3<f64>,
    /// `W` measured at that frame (its body axes), if any.
    flow_w_in_body_per_s: Option<Vector3<f64>>,
    /// Where this frame takes the flow's points from.
    flow_region: FlowRegion,
}

/// Where a frame takes the flow's points from.
#[derive(Debug, Clone, Copy, PartialEq)]
enum FlowRegion {
    /// The paper's annulus around η: no deck region asked for, or no target seen yet.
    Annulus,
    /// The deck around the target, as the frame at `measured_t_s` saw it and carried since.
    Deck {
        region: DeckRegion,
        measured_t_s: f64,
    },
}

/// How long a deck region is carried on the gyro and the flow while no frame measures the
/// target (s): a view that loses the target at its edge for a few frames keeps its flow from
/// the deck, and a longer loss does not carry a region that has drifted; the points then come
/// from the annulus again. Giving no `W` instead would cost more than the sea's flow does: near
/// the deck, where the markers can drop out for seconds, the view is all deck and the
/// annulus's flow is right, while a flow carried on the IMU that long is not.
pub const DECK_REGION_HOLD_S: f64 = 1.0;

/// When each row of a rolling-shutter frame was exposed, and how its bearings move to the
/// frame's time. A deck point's bearing moves as `ṗ = −Ω × p − cos θ π_p W` (the flow module's
/// kinematics), so the bearing seen `τ` after the frame's time was `p + τ (Ω × p + cos θ π_p W)`
/// at it, to first order (`τ` is at most half the readout). `Ω` is the gyro over the readout,
/// `W` the last frame's (none: the rotation only).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RowTimes {
    /// First row to last row (s); 0: a global shutter.
    pub readout_s: f64,
    /// Rows in the image.
    pub rows: usize,
    /// The body's rate over the readout (rad/s).
    pub rate_in_body_radps: Vector3<f64>,
    /// The translational flow to move by (1/s), if known.
    pub flow_w_in_body_per_s: Option<Vector3<f64>>,
    /// The deck's normal (body axes).
    pub eta_in_body: Vector3<f64>,
}

impl RowTimes {
    /// A global shutter: every row at the frame's time.
    pub fn global() -> Self {
        Self {
            readout_s: 0.0,
            rows: 1,
            rate_in_body_radps: Vector3::zeros(),
            flow_w_in_body_per_s: None,
            eta_in_body: Vector3::z(),
        }
    }

    /// Whether every row is at the frame's time.
    pub fn is_global(&self) -> bool {
        self.readout_s <= 0.0 || self.rows < 2
    }

    /// The time of pixel row `y` (px, centres at whole numbers) after the frame's (s).
    pub fn offset_s(&self, y: f64) -> f64 {
        let last = (self.rows.max(2) - 1) as f64;
        self.readout_s * (y.clamp(0.0, last) / last - 0.5)
    }

    /// The bearing seen at row `y`, moved to the frame's time.
    pub fn to_frame_time(&self, bearing: &Vector3<f64>, y: f64) -> Vector3<f64> {
        if self.is_global() {
            return *bearing;
        }
        let mut rate = self.rate_in_body_radps.cross(bearing);
        if let Some(w) = &self.flow_w_in_body_per_s {
            rate += (w - bearing * bearing.dot(w)) * self.eta_in_body.dot(bearing);
        }
        (bearing + rate * self.offset_s(y)).normalize()
    }

    /// The pixel at which `pixel`'s bearing would be at the frame's time (`None`: it leaves
    /// the lens model).
    pub fn pixel_at_frame_time(
        &self,
        camera: &CameraModel,
        mount: &CameraMount,
        pixel: &Point2<f64>,
    ) -> Option<Point2<f64>> {
        let bearing = mount.direction_in_body(&camera.pixel_to_ray(pixel)?.into_inner());
        camera.project(&(mount.camera_from_body * self.to_frame_time(&bearing, pixel.y)))
    }
}

/// The pipeline with its buffers: one per camera stream.
pub struct Perception {
    camera: CameraModel,
    mount: CameraMount,
    config: PerceptionConfig,
    grid: AnnulusGrid,
    pyramids: [Pyramid; 2],
    /// Index of the current frame's pyramid.
    current: usize,
    previous: Option<PreviousFrame>,
    gray: Vec<u8>,
    points: Vec<Point2<f32>>,
    tracked: Vec<Point2<f32>>,
    status: Vec<TrackStatus>,
    /// Where each point of the first half is predicted in this frame (the tracks' starts; the
    /// second half's are in `second_half`).
    predicted: Vec<Point2<f32>>,
    /// Buffers for the second half of the points, tracked on another thread.
    second_half: SecondHalf,
    pairs: Vec<BearingPair>,
    lk_scratch: LkScratch,
    selection_scratch: SelectionScratch,
    flow_scratch: FlowScratch,
    landmark_scratch: LandmarkScratch,
    /// The target's markers (the paper's layout at the configured square size).
    markers: Vec<FiducialMarker>,
    marker_scratch: MarkerScratch,
    markers_found: Vec<DetectedMarker>,
    landmarks: Vec<(Point2<f64>, nalgebra::Vector2<f64>)>,
}

impl Perception {
    /// A pipeline for `camera` mounted by `mount`.
    pub fn new(camera: CameraModel, mount: CameraMount, config: PerceptionConfig) -> Self {
        let grid = AnnulusGrid::new(&camera, &mount, 8, config.selection.border_px);
        Self {
            camera,
            mount,
            config,
            grid,
            pyramids: [Pyramid::default(), Pyramid::default()],
            current: 0,
            previous: None,
            gray: Vec::new(),
            points: Vec::new(),
            tracked: Vec::new(),
            status: Vec::new(),
            predicted: Vec::new(),
            second_half: SecondHalf::default(),
            pairs: Vec::new(),
            lk_scratch: LkScratch::default(),
            selection_scratch: SelectionScratch::default(),
            flow_scratch: FlowScratch::default(),
            landmark_scratch: LandmarkScratch::default(),
            markers: TargetLayout::paper_with_square_side(config.square_side_m)
                .map(|layout| layout.markers)
                .unwrap_or_default(),
            marker_scratch: MarkerScratch::default(),
            markers_found: Vec::new(),
            landmarks: Vec::new(),
        }
    }

    /// The configuration.
    pub fn config(&self) -> &PerceptionConfig {
        &self.config
    }

    /// Forgets the previous frame (after a gap or a corrupt frame): the next frame has no flow.
    pub fn reset(&mut self) {
        self.previous = None;
    }

    /// The points chosen in the previous frame and where they were tracked to in the last
    /// processed frame, with their status.
    pub fn tracks(&self) -> impl Iterator<Item = (Point2<f32>, Point2<f32>, TrackStatus)> + '_ {
        self.points
            .iter()
            .zip(&self.tracked)
            .zip(&self.status)
            .map(|((a, b), s)| (*a, *b, *s))
    }

    /// Measures one frame taken at `t_s` (seconds, increasing), with the gyro and the deck
    /// normal at its time.
    pub fn process(
        &mut self,
        frame: &RgbImageRef,
        t_s: f64,
        imu: &FrameContext,
    ) -> Result<FrameMeasurement, VisionError> {
        let k = self.camera.intrinsics();
        let (width, height) = (k.width_px as usize, k.height_px as usize);
        if frame.width != width || frame.height != height {
            return Err(VisionError::FrameSize {
                expected: (width, height),
                actual: (frame.width, frame.height),
            });
        }
        if frame.pixels.len() != 3 * width * height {
            return Err(VisionError::FrameBuffer {
                expected: 3 * width * height,
                actual: frame.pixels.len(),
            });
        }
        let attitude_eta = imu.deck_normal_in_body;
        let Self {
            camera,
            mount,
            config,
            grid,
            pyramids,
            current,
            previous,
            gray,
            points,
            tracked,
            status,
            predicted,
            second_half,
            pairs,
            lk_scratch,
            selection_scratch,
            flow_scratch,
            landmark_scratch,
            markers,
            marker_scratch,
            markers_found,
            landmarks,
        } = self;
        let (camera, mount, config, grid) = (&*camera, &*mount, &*config, &*grid);
        let [first_pyramid, second_pyramid] = pyramids;
        let (before, after) = if *current == 0 {
            (&*first_pyramid, second_pyramid)
        } else {
            (&*second_pyramid, first_pyramid)
        };
        let previous = previous.take();
        let previous_region = previous.as_ref().map(|p| p.flow_region);
        let previous_flow = previous.as_ref().and_then(|p| p.flow_w_in_body_per_s);
        let previous_t_s = previous.as_ref().map(|p| p.t_s);
        let row_times = RowTimes {
            readout_s: config.readout_s,
            rows: height,
            rate_in_body_radps: imu.gyro_over_readout_in_body_radps,
            flow_w_in_body_per_s: previous_flow.filter(|_| config.derotate),
            eta_in_body: attitude_eta,
        };

        // The lens the detectors see through, when the camera has distortion.
        let lens_camera = (!camera.distortion().is_none()).then_some(camera);
        // Stage 1, two tasks: the red square → q and the height; this frame's grey pyramid and
        // the points chosen in the previous frame's.
        // Tags as big as the last frame's are found at half resolution: near the deck they
        // fill the view, and a quarter of the pixels is most of the markers' cost.
        let smallest_side_px = markers_found
            .iter()
            .flat_map(|m| (0..4).map(|k| (m.corners_px[(k + 1) % 4] - m.corners_px[k]).norm()))
            .reduce(f64::min);
        let marker_detection = MarkerConfig {
            quad_decimation: if smallest_side_px.is_some_and(|side| {
                side >= HALF_RESOLUTION_MARKER_SIDES * config.marker_detection.min_side_px
            }) {
                2
            } else {
                config.marker_detection.quad_decimation
            },
            ..config.marker_detection
        };
        // Near the deck, where the last frame's markers say the square does not fit the view,
        // the markers come first and the square is looked for only if they find none: its
        // partial corners would give neither q nor the plane there.
        let markers_first = config.markers
            && !markers_found.is_empty()
            && !square_expected_whole(markers_found, markers, config.square_side_m, width, height);
        let (square, ()) = rayon::join(
            || {
                let lens = lens_camera.map(|c| c as &dyn LensMap);
                let mut find_markers = |found: &mut Vec<DetectedMarker>| {
                    detect_markers(
                        frame,
                        markers,
                        &marker_detection,
                        lens,
                        marker_scratch,
                        found,
                    );
                    !found.is_empty()
                };
                if markers_first && find_markers(markers_found) {
                    return Ok(None);
                }
                let square =
                    detect_red_square_through(frame, &config.landmarks, landmark_scratch, lens);
                // Otherwise the markers where the square's four corners are not all seen, on
                // this side of the fork (the other, the grey image and its pyramid, takes longer).
                if !markers_first {
                    markers_found.clear();
                    let corners_seen = match &square {
                        Ok(Some(square)) => square.corners_px.iter().flatten().count(),
                        _ => 0,
                    };
                    if config.markers && corners_seen < 4 {
                        find_markers(markers_found);
                    }
                }
                square
            },
            || {
                // Two more tasks: the choice of points needs only the previous frame, and
                // whichever thread is free first takes it (the square's when the markers are
                // not looked for, this one's when they are).
                rayon::join(
                    || {
                        rgb_to_gray(frame, gray);
                        after.build(
                            &GrayImageRef {
                                width,
                                height,
                                pixels: gray,
                            },
                            config.lk.levels.max(2),
                        );
                    },
                    || match &previous {
                        Some(previous) => select_points(
                            &config.selection,
                            grid,
                            &previous.eta_in_body,
                            match &previous.flow_region {
                                FlowRegion::Annulus => None,
                                FlowRegion::Deck { region, .. } => Some(region),
                            },
                            before,
                            points,
                            selection_scratch,
                        ),
                        None => points.clear(),
                    },
                );
            },
        );
        let square = square.map_err(|e| VisionError::FrameBuffer {
            expected: 3 * width * height,
            actual: match e {
                crate::landmarks::LandmarkError::BufferSize { actual, .. } => actual,
            },
        })?;
        let corners_px = square.map_or([None; 4], |s| s.corners_px);
        let landmarks_seen = corners_px.iter().filter(|c| c.is_some()).count();
        // The corners where they were at the frame's time (a rolling shutter saw each at its
        // row's).
        let at_frame_time = |pixel: &Point2<f64>| {
            if row_times.is_global() {
                Some(*pixel)
            } else {
                row_times.pixel_at_frame_time(camera, mount, pixel)
            }
        };
        let square_px = corners_px.map(|c| c.and_then(|c| at_frame_time(&c)));
        // The image's plane from the square and from every marker (each a square too), fused.
        let image_plane = match config.deck_normal {
            DeckNormalSource::Attitude => None,
            DeckNormalSource::Image { .. } => {
                let from_markers = markers_found.iter().filter_map(|found| {
                    let corners = found.corners_px.map(|c| at_frame_time(&c));
                    deck_normal_from_square(camera, mount, &corners)
                });
                combined_planes(
                    deck_normal_from_square(camera, mount, &square_px)
                        .into_iter()
                        .chain(from_markers),
                )
            }
        };
        let (eta, image_plane) = fused_deck_normal(config.deck_normal, &attitude_eta, image_plane);
        landmarks.clear();
        for found in markers_found.iter() {
            let in_deck = markers[found.index].corners_in_deck_m();
            landmarks.extend(
                found
                    .corners_px
                    .iter()
                    .zip(&in_deck)
                    .filter_map(|(pixel, corner)| Some((at_frame_time(pixel)?, corner.xy()))),
            );
        }
        let from_markers = (!landmarks.is_empty())
            .then(|| centroid_from_landmarks(camera, mount, landmarks, &eta))
            .flatten();
        let (q, height_m) = match (from_markers, square) {
            (Some((q, height_m)), _) => (Ok(q), Ok(height_m)),
            (None, None) => (Err(Missing::NoTarget), Err(Missing::NoTarget)),
            (None, Some(_)) => (
                centroid_feature(camera, mount, &square_px, &eta).ok_or(Missing::TooFewCorners),
                height_from_square(camera, mount, &square_px, &eta, config.square_side_m)
                    .ok_or(Missing::TooFewCorners),
            ),
        };
        let markers_seen = markers_found.len();

        // Stage 2: W from the flow between the previous frame and this one, the points tracked
        // in two halves at once (each point's track depends on no other).
        let after = &*after;
        let mut points_tracked = 0;
        let w = match previous {
            None => {
                tracked.clear();
                status.clear();
                Err(Missing::FirstFrame)
            }
            Some(previous) => {
                let interval_s = t_s - previous.t_s;
                // A W measured without derotation holds the rotation too, which the gyro term
                // already predicts.
                let previous_flow = previous
                    .flow_w_in_body_per_s
                    .as_ref()
                    .filter(|_| config.derotate);
                // One half of the points: each track started where it is predicted, tracked,
                // and its bearings in the two frames paired.
                let track_half = |points: &[Point2<f32>],
                                  predicted: &mut Vec<Point2<f32>>,
                                  tracked: &mut Vec<Point2<f32>>,
                                  status: &mut Vec<TrackStatus>,
                                  scratch: &mut LkScratch,
                                  pairs: &mut Vec<BearingPair>| {
                    predicted.clear();
                    if config.predict_tracks {
                        predicted.extend(points.iter().map(|a| {
                            predict_track(
                                camera,
                                mount,
                                grid,
                                a,
                                &imu.gyro_mean_in_body_radps,
                                previous_flow,
                                &eta,
                                interval_s,
                            )
                        }));
                    }
                    let starts = (!predicted.is_empty()).then_some(&predicted[..]);
                    track(
                        &config.lk, before, after, points, starts, tracked, status, scratch,
                    );
                    pairs.clear();
                    for ((a, b), s) in points.iter().zip(tracked.iter()).zip(status.iter()) {
                        if *s != TrackStatus::Tracked {
                            continue;
                        }
                        let earlier = bearing_in_body(camera, mount, Some(grid), a);
                        let current = bearing_in_body(camera, mount, None, b);
                        if let (Some(earlier), Some(current)) = (earlier, current) {
                            pairs.push(BearingPair {
                                previous: previous
                                    .row_times
                                    .to_frame_time(&earlier, f64::from(a.y)),
                                current: row_times.to_frame_time(&current, f64::from(b.y)),
                            });
                        }
                    }
                };
                let (first, second) = points.split_at(points.len() / 2);
                let SecondHalf {
                    predicted: predicted_second,
                    tracked: tracked_second,
                    status: status_second,
                    scratch: scratch_second,
                    pairs: pairs_second,
                } = second_half;
                rayon::join(
                    || track_half(first, predicted, tracked, status, lk_scratch, pairs),
                    || {
                        track_half(
                            second,
                            predicted_second,
                            tracked_second,
                            status_second,
                            scratch_second,
                            pairs_second,
                        )
                    },
                );
                tracked.extend_from_slice(tracked_second);
                status.extend_from_slice(status_second);
                pairs.extend_from_slice(pairs_second);
                points_tracked = pairs.len();
                let context = FlowContext {
                    interval_s,
                    eta_in_body: (previous.eta_in_body + eta).normalize(),
                    gyro_in_body_radps: config.derotate.then_some(imu.gyro_mean_in_body_radps),
                    inner_rad: config.selection.inner_rad,
                    outer_rad: config.selection.outer_rad,
                };
                if points_tracked < config.min_tracked_points {
                    Err(Missing::TooFewTracks)
                } else if context.interval_s.is_nan() || context.interval_s <= 0.0 {
                    // Frames at the same time (or out of order) give no rate.
                    Err(Missing::FlowUndetermined)
                } else {
                    estimate_w(config.estimator, pairs, &context, flow_scratch)
                        .map(|e| e.w_in_body_per_s)
                        .ok_or(Missing::FlowUndetermined)
                }
            }
        };
        self.current = 1 - self.current;
        let least_squares = self.config.estimator == FlowEstimator::WeightedLeastSquares;
        let flow_region = match (self.config.deck_flow_radius_m, q, height_m) {
            (Some(radius_m), Ok(q), Ok(height_m)) if least_squares => FlowRegion::Deck {
                region: DeckRegion {
                    centre_in_body_m: q * height_m,
                    normal_in_body: eta,
                    height_m,
                    radius_m,
                },
                measured_t_s: t_s,
            },
            (Some(_), _, _) if least_squares => match previous_region {
                // The target not measured this frame: the region moves on with the body's
                // turn and the flow (this frame's, or the last one measured), for a while.
                Some(FlowRegion::Deck {
                    region,
                    measured_t_s,
                }) if t_s - measured_t_s <= DECK_REGION_HOLD_S => FlowRegion::Deck {
                    region: region.carried(
                        &imu.gyro_mean_in_body_radps,
                        w.as_ref().ok().or(previous_flow.as_ref()),
                        &eta,
                        previous_t_s.map_or(0.0, |p| t_s - p),
                    ),
                    measured_t_s,
                },
                _ => FlowRegion::Annulus,
            },
            _ => FlowRegion::Annulus,
        };
        self.previous = Some(PreviousFrame {
            t_s,
            // Its rows move with the flow it measured.
            row_times: RowTimes {
                flow_w_in_body_per_s: w.ok().filter(|_| self.config.derotate),
                ..row_times
            },
            eta_in_body: eta,
            flow_w_in_body_per_s: w.ok(),
            flow_region,
        });
        Ok(FrameMeasurement {
            t_s,
            q_in_body: q,
            w_in_body_per_s: w,
            height_m,
            eta_in_body: eta,
            image_plane,
            points_tracked,
            landmarks_seen,
            corners_px,
            markers_seen,
            estimator: self.config.estimator,
        })
    }
}

/// The body-frame bearing seen at `pixel`: the grid's own ray when it is a node (no
/// undistortion needed), otherwise through the lens and the mount.
fn bearing_in_body(
    camera: &CameraModel,
    mount: &CameraMount,
    grid: Option<&AnnulusGrid>,
    pixel: &Point2<f32>,
) -> Option<Vector3<f64>> {
    grid.and_then(|g| g.node_ray(pixel)).or_else(|| {
        camera
            .pixel_to_ray(&Point2::new(f64::from(pixel.x), f64::from(pixel.y)))
            .map(|ray| mount.direction_in_body(&ray))
    })
}

/// The most a track start moves for the previous `W` (rad on the sphere, 16 px at 320 px focal
/// length): 15 times a 0.1 1/s flow over 1/30 s, and a fraction of the 3-level
/// pyramid's reach.
const MAX_FLOW_STEP_RAD: f64 = 0.05;

/// Where the deck point seen at `pixel` in the previous frame should be in this one: its bearing
/// turned by the body's rotation over the interval (`ḃ = −Ω × b`) and moved by the previous
/// frame's flow (`−cos θ π_b W`, the translational part of the same kinematics), that move at
/// most [`MAX_FLOW_STEP_RAD`]. `pixel` itself when the prediction leaves the image or moves
/// implausibly far (more than 200 px).
#[allow(
    clippy::too_many_arguments,
    reason = "one point's kinematics and the camera"
)]
fn predict_track(
    camera: &CameraModel,
    mount: &CameraMount,
    grid: &AnnulusGrid,
    pixel: &Point2<f32>,
    gyro_in_body_radps: &Vector3<f64>,
    flow_w_in_body_per_s: Option<&Vector3<f64>>,
    eta_in_body: &Vector3<f64>,
    interval_s: f64,
) -> Point2<f32> {
    if !(interval_s > 0.0 && interval_s < 1.0) {
        return *pixel;
    }
    let Some(bearing) = bearing_in_body(camera, mount, Some(grid), pixel) else {
        return *pixel;
    };
    let mut moved = UnitQuaternion::from_scaled_axis(-gyro_in_body_radps * interval_s) * bearing;
    if let Some(w) = flow_w_in_body_per_s {
        let projected = w - moved * moved.dot(w);
        let step = projected * (eta_in_body.dot(&moved) * interval_s);
        // A bad W (tracks lost, a view off the deck) must not throw the start beyond the
        // pyramid's reach: the next frame would lose its points too.
        let length = step.norm();
        moved -= if length > MAX_FLOW_STEP_RAD {
            step * (MAX_FLOW_STEP_RAD / length)
        } else {
            step
        };
    }
    let direction_in_camera = mount.camera_from_body * moved;
    match camera.project(&direction_in_camera) {
        Some(p)
            if camera.contains(&p)
                && (p.x - f64::from(pixel.x)).hypot(p.y - f64::from(pixel.y)) < 200.0 =>
        {
            Point2::new(p.x as f32, p.y as f32)
        }
        _ => *pixel,
    }
}

/// Whether the red square (side `square_side_m`, centred on the target) lies whole inside the
/// `width` × `height` frame, by [`SQUARE_WHOLE_MARGIN_PX`], where an affine map from the deck
/// plane to the pixels fitted to the `found` markers' corners puts it. Perspective and the lens
/// bend the map over the square's extent; a wrong answer costs time only (the other detector
/// runs second), never a measurement. `true` when the fit cannot be made.
fn square_expected_whole(
    found: &[DetectedMarker],
    markers: &[FiducialMarker],
    square_side_m: f64,
    width: usize,
    height: usize,
) -> bool {
    // Normal equations of pixel = A·xy + b, both pixel axes at once.
    let mut normal = nalgebra::Matrix3::<f64>::zeros();
    let mut right = nalgebra::Matrix3x2::<f64>::zeros();
    for marker in found {
        let Some(layout) = markers.get(marker.index) else {
            continue;
        };
        for (pixel, corner) in marker.corners_px.iter().zip(layout.corners_in_deck_m()) {
            let x = Vector3::new(corner.x, corner.y, 1.0);
            normal += x * x.transpose();
            right += x * nalgebra::RowVector2::new(pixel.x, pixel.y);
        }
    }
    let Some(inverse) = normal.try_inverse() else {
        return true;
    };
    let map = inverse * right;
    let h = 0.5 * square_side_m;
    let (u_max, v_max) = (
        width as f64 - 1.0 - SQUARE_WHOLE_MARGIN_PX,
        height as f64 - 1.0 - SQUARE_WHOLE_MARGIN_PX,
    );
    [(h, h), (-h, h), (-h, -h), (h, -h)].iter().all(|&(x, y)| {
        let pixel = nalgebra::RowVector3::new(x, y, 1.0) * map;
        (SQUARE_WHOLE_MARGIN_PX..=u_max).contains(&pixel[0])
            && (SQUARE_WHOLE_MARGIN_PX..=v_max).contains(&pixel[1])
    })
}

/// How far inside the frame's edge the square's predicted corners must be for it to be
/// looked for first (px): the side fits need a few pixels beyond each corner.
const SQUARE_WHOLE_MARGIN_PX: f64 = 4.0;

/// Markers whose sides were at least this many times `min_side_px` in the last frame are
/// searched at half resolution in this one (still at least twice the smallest side there).
const HALF_RESOLUTION_MARKER_SIDES: f64 = 4.0;

/// The camera's lens for the red-square detector: ideal pixels are the pinhole projection of
/// the undistorted ray with the same intrinsics.
impl LensMap for CameraModel {
    fn ideal_from_image(&self, pixel: Point2<f64>) -> Option<Point2<f64>> {
        let ray = self.pixel_to_ray(&pixel)?;
        let k = self.intrinsics();
        (ray.z > 1e-9).then(|| {
            Point2::new(
                k.fx_px * ray.x / ray.z + k.cx_px,
                k.fy_px * ray.y / ray.z + k.cy_px,
            )
        })
    }

    fn image_from_ideal(&self, pixel: Point2<f64>) -> Option<Point2<f64>> {
        let k = self.intrinsics();
        self.project(&Vector3::new(
            (pixel.x - k.cx_px) / k.fx_px,
            (pixel.y - k.cy_px) / k.fy_px,
            1.0,
        ))
    }
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used, reason = "tests fail loudly on purpose")]

    use super::*;
    use crate::camera::{BrownConrady, PinholeIntrinsics};

    /// The deck point a grid node sees, after a known rotation and translation: the predicted
    /// pixel lands within a fraction of a pixel of where the point really goes, while the node
    /// itself (the unpredicted start) is pixels off.
    #[test]
    fn row_times_move_a_bearing_back_to_the_frames_time() {
        // Level 4 m above a level deck, turning and moving relative to it; a row read 12 ms
        // after the frame's time saw each deck point where the body had carried it by then.
        let (height_m, readout_s, rows) = (4.0, 0.024, 481);
        let eta = Vector3::z();
        let omega = Vector3::new(1.2, -0.8, 0.5);
        let velocity = Vector3::new(3.0, -1.0, 0.4);
        let times = RowTimes {
            readout_s,
            rows,
            rate_in_body_radps: omega,
            flow_w_in_body_per_s: Some(velocity / height_m),
            eta_in_body: eta,
        };
        assert_eq!(times.offset_s(0.0), -0.012);
        assert_eq!(times.offset_s(240.0), 0.0);
        assert_eq!(times.offset_s(480.0), 0.012);
        assert_eq!(
            times.offset_s(600.0),
            0.012,
            "rows past the last are the last's"
        );
        for point_m in [
            Vector3::new(0.0, 0.0, height_m),
            Vector3::new(2.0, -1.5, height_m),
            Vector3::new(-3.0, 2.5, height_m),
        ] {
            let at_frame = point_m.normalize();
            let tau = times.offset_s(480.0);
            let turn = UnitQuaternion::from_scaled_axis(omega * tau);
            let seen = turn
                .inverse_transform_vector(&(point_m - velocity * tau))
                .normalize();
            let moved = times.to_frame_time(&seen, 480.0);
            let error = (moved - at_frame).norm();
            let uncorrected = (seen - at_frame).norm();
            // First order in τ: the error is second order (Ω τ ≈ 0.017 rad here).
            assert!(error < 5e-4, "{point_m:?}: {error} rad off");
            assert!(uncorrected > 10.0 * error, "{uncorrected} vs {error}");
        }
        // A global shutter leaves every bearing alone.
        let bearing = Vector3::new(0.3, -0.2, 1.0).normalize();
        assert_eq!(RowTimes::global().to_frame_time(&bearing, 480.0), bearing);
    }

    #[test]
    fn a_predicted_track_start_follows_the_rotation_and_the_flow() {
        let camera = CameraModel::new(
            PinholeIntrinsics::from_horizontal_fov(640, 480, 90f64.to_radians()),
            BrownConrady {
                k1: -0.05,
                ..BrownConrady::none()
            },
        )
        .unwrap();
        let mount = CameraMount::default();
        let grid = AnnulusGrid::new(&camera, &mount, 8, 2.0);
        // Level above a level deck 4 m down; body rate and velocity relative to the deck.
        let (height_m, dt) = (4.0, 1.0 / 30.0);
        let eta = Vector3::z();
        let omega = Vector3::new(0.4, -0.3, 0.5);
        let velocity = Vector3::new(0.8, -0.5, 0.3);
        let w = velocity / height_m;
        let turn = UnitQuaternion::from_scaled_axis(omega * dt);
        let mut checked = 0;
        for pixel in [
            Point2::new(324.0f32, 244.0),
            Point2::new(124.0, 84.0),
            Point2::new(500.0, 380.0),
            Point2::new(84.0, 412.0),
        ] {
            let bearing = grid.node_ray(&pixel).unwrap();
            let point_m = bearing * (height_m / eta.dot(&bearing));
            // The body moves by V dt and turns by Ω dt (about the mean rate).
            let later = turn.inverse_transform_vector(&(point_m - velocity * dt));
            let truth = camera.project(&mount.point_in_camera(&later)).unwrap();
            let predicted =
                predict_track(&camera, &mount, &grid, &pixel, &omega, Some(&w), &eta, dt);
            let miss = (f64::from(predicted.x) - truth.x).hypot(f64::from(predicted.y) - truth.y);
            let unpredicted = (f64::from(pixel.x) - truth.x).hypot(f64::from(pixel.y) - truth.y);
            assert!(miss < 0.3, "{pixel:?}: predicted {miss} px off");
            assert!(
                unpredicted > 3.0,
                "{pixel:?}: the motion moved it only {unpredicted} px"
            );
            checked += 1;
        }
        assert_eq!(checked, 4);
        // Without a previous W only the rotation is predicted; a prediction off the image or a
        // zero interval keeps the start where it was; a wild W moves it at most 0.05 rad.
        let pixel = Point2::new(324.0f32, 244.0);
        let rotation_only = predict_track(&camera, &mount, &grid, &pixel, &omega, None, &eta, dt);
        assert_ne!(rotation_only, pixel);
        let edge = Point2::new(20.0f32, 244.0);
        let spin = Vector3::new(0.0, 0.0, 30.0);
        assert_eq!(
            predict_track(&camera, &mount, &grid, &edge, &spin, None, &eta, dt),
            edge
        );
        let wild = Vector3::new(40.0, 0.0, 0.0);
        let capped = predict_track(
            &camera,
            &mount,
            &grid,
            &pixel,
            &Vector3::zeros(),
            Some(&wild),
            &eta,
            dt,
        );
        let moved_px = f64::from((capped - pixel).norm());
        assert!((15.0..17.0).contains(&moved_px), "moved {moved_px} px");
        assert_eq!(
            predict_track(&camera, &mount, &grid, &pixel, &omega, Some(&w), &eta, 0.0),
            pixel
        );
    }

    /// The affine map from the markers' corners predicts the square whole exactly where its
    /// corners fall inside the frame, for a camera looking straight down through a pinhole (where
    /// the deck-to-pixel map is affine), over heights from 0.3 to 2 m and offsets of the target.
    #[test]
    fn the_markers_predict_whether_the_square_is_whole() {
        let layout = TargetLayout::paper_default();
        let (width, height, focal_px) = (640usize, 480usize, 320.0);
        let (mut predicted_whole, mut predicted_cut) = (0, 0);
        for height_step in 0..18 {
            let d = 0.3 + 0.1 * f64::from(height_step);
            for (north_m, east_m) in [(0.0, 0.0), (0.3, -0.2), (-0.1, 0.6)] {
                // Deck x (the bow) is image up, deck y (starboard) image right.
                let pixel = |p: &Vector3<f64>| {
                    Point2::new(
                        319.5 + focal_px * (p.y - east_m) / d,
                        239.5 - focal_px * (p.x - north_m) / d,
                    )
                };
                let inside = |p: &Point2<f64>| {
                    (0.0..width as f64).contains(&p.x) && (0.0..height as f64).contains(&p.y)
                };
                let found: Vec<DetectedMarker> = layout
                    .markers
                    .iter()
                    .enumerate()
                    .filter_map(|(index, marker)| {
                        let corners_px = marker.corners_in_deck_m().map(|c| pixel(&c));
                        corners_px.iter().all(inside).then_some(DetectedMarker {
                            index,
                            id: marker.id,
                            corners_px,
                            bit_errors: 0,
                        })
                    })
                    .collect();
                if found.is_empty() {
                    continue;
                }
                let square = layout.landmarks_in_deck_m().map(|c| pixel(&c));
                let margin = |p: &Point2<f64>| {
                    p.x.min(p.y)
                        .min(width as f64 - 1.0 - p.x)
                        .min(height as f64 - 1.0 - p.y)
                };
                let least = square.iter().map(margin).fold(f64::INFINITY, f64::min);
                let predicted = square_expected_whole(
                    &found,
                    &layout.markers,
                    layout.square_side_m,
                    width,
                    height,
                );
                assert_eq!(
                    predicted,
                    least >= SQUARE_WHOLE_MARGIN_PX,
                    "at {d:.1} m, offset ({north_m}, {east_m}): least margin {least:.2} px"
                );
                if predicted {
                    predicted_whole += 1;
                } else {
                    predicted_cut += 1;
                }
            }
        }
        // Both answers occur over the range.
        assert!(predicted_whole > 5 && predicted_cut > 5);
        // No markers, no fit: the square is looked for first.
        assert!(square_expected_whole(
            &[],
            &layout.markers,
            1.0,
            width,
            height
        ));
    }
}
