//! The flight stack's settings: the landing law and touchdown cut, the mission (phases and the
//! target-loss policy), and how features reach the stack and are carried to the control time.
//! Each default is stated here, with its reason.

use nalgebra::Vector3;

use deckland_core::{Nanos, OutOfRange, check_range};
use deckland_ibvs::{FlowGate, LandingGains};

/// What the flight does.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum MissionMode {
    /// The landing law from the first tick (the paper's results A–C).
    Land,
    /// Hold the start position until the target has been seen in
    /// [`MissionSpec::detect_frames`] frames in a row, then land (result E).
    HoverThenLand,
    /// Fly a horizontal sinusoid about the start position at constant height (result D): no
    /// landing.
    TrackSinusoid {
        /// Amplitude north and east (m).
        amplitude_m: [f64; 2],
        /// Period (s).
        period_s: f64,
    },
}

/// What happens when the landing loses the target.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum TargetLostPolicy {
    /// Hold the position where it was lost, and land again once it is back in view.
    Hold,
    /// Climb by `climb_height_m` (or back to the start height, if higher) holding the horizontal
    /// position, so that the view widens, and land again once the target is back in view.
    Climb,
    /// Give the landing up: the stack commands [`crate::Command::Abort`] from then on.
    Abort,
}

impl TargetLostPolicy {
    /// The name in scenario files and summaries.
    pub fn name(self) -> &'static str {
        match self {
            Self::Hold => "hold",
            Self::Climb => "climb",
            Self::Abort => "abort",
        }
    }
}

/// What the hold and the climb of a lost target keep still relative to.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum HoldFrame {
    /// The deck as last estimated: the horizontal deck velocity `V − R W d` (the autopilot's
    /// velocity less the measured flow times the height) at the loss, flown on from the
    /// target's last estimated place.
    Deck,
    /// The world: a fixed position over the target's last estimated place, as a GPS hold.
    World,
}

/// The flight's phases and its target-loss policy.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MissionSpec {
    /// What the flight does.
    pub mode: MissionMode,
    /// Frames in a row with the target before a landing starts or resumes.
    pub detect_frames: u32,
    /// On losing the target during the landing.
    pub target_lost: TargetLostPolicy,
    /// What the hold and the climb keep still relative to.
    pub hold_frame: HoldFrame,
    /// The target is lost when no frame has measured `q` for this long (ns).
    pub target_lost_after_ns: Nanos,
    /// Below this estimated height the target may leave the view (m).
    pub commit_height_m: f64,
    /// Climb rate of the `climb` policy (m/s).
    pub climb_speed_mps: f64,
    /// Height the `climb` policy gains at least (m).
    pub climb_height_m: f64,
}

impl Default for MissionSpec {
    fn default() -> Self {
        Self {
            mode: MissionMode::Land,
            // Five frames (1/6 s at 30 fps): a target seen once by chance does not start a
            // landing, and the first flow has been measured by then.
            detect_frames: 5,
            target_lost: TargetLostPolicy::Hold,
            // Over a ship under way a world hold falls behind at the ship's speed.
            hold_frame: HoldFrame::Deck,
            // A second: 30 frames without the target is not a passing glitch.
            target_lost_after_ns: 1_000_000_000,
            // A 1 m target fills a 90° camera's view at about 0.7 m: below 1 m the last metre is
            // flown on the carried features.
            commit_height_m: 1.0,
            // Half a metre a second: a gentle climb the autopilot follows closely.
            climb_speed_mps: 0.5,
            // Two metres more height doubles the view's width from 2 m up.
            climb_height_m: 2.0,
        }
    }
}

/// Latency compensation: how the newest measurement is carried to the control time.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Compensation {
    /// The newest measurement is used as it was at its exposure.
    None,
    /// Carried with the gyro: `q` and the height move with the flow, the flow is held in world
    /// axes (see `deckland_ibvs::TrackedFeatures::propagated`).
    Gyro,
    /// As `Gyro`, with the accelerometer integrated into the flow too (and into the dead
    /// reckoning between frames): the full strapdown propagation. It neglects the deck's own
    /// acceleration.
    Imu,
}

/// How measured frames (or fixes) become the law's input.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Tracking {
    /// Latency compensation.
    pub compensation: Compensation,
    /// The innovation gate on each measured `W`, if any.
    pub flow_gate: Option<FlowGate>,
}

impl Default for Tracking {
    fn default() -> Self {
        // The full strapdown propagation carries a 30 ms latency with the smallest error, and
        // the gate keeps a view of the sea from throwing the flow away (issue 5's measurements).
        Self {
            compensation: Compensation::Imu,
            flow_gate: Some(FlowGate::default()),
        }
    }
}

/// How features reach the stack.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum FeatureInput {
    /// Complete features `{q, W, η, d}` at each control tick, used as they are
    /// ([`crate::FlightStack::on_features`]): the simulator's ideal source, or a motion-capture
    /// rig.
    Direct,
    /// Frames ([`crate::FlightStack::on_frame`]) or fixes ([`crate::FlightStack::on_fix`]) that
    /// arrive late and partial, carried by the feature tracker.
    Tracked(Tracking),
}

/// Which landing law flies, with what the flight stack estimates for it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Law {
    /// The paper's law as it stands: proportional on `q` and `W`, nothing fed forward, the
    /// desired flow constant, holds at a world altitude.
    Paper,
    /// The law at sea ([`SeaLaw`]).
    Sea(SeaLaw),
}

impl Law {
    /// The name in scenario files and summaries.
    pub fn name(&self) -> &'static str {
        match self {
            Self::Paper => "paper",
            Self::Sea(_) => "sea",
        }
    }
}

/// The law at sea: the paper's law with the disturbance observer's estimate and the deck's
/// estimated acceleration fed forward (see `deckland_ibvs::LandingController::command`), the
/// deck's acceleration in the latency compensation, holds relative to the estimated deck, and
/// the final descent committed in a calm window.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SeaLaw {
    /// The disturbance observer.
    pub observer: crate::DisturbanceObserverConfig,
    /// The deck-motion estimator.
    pub deck: crate::DeckEstimatorConfig,
    /// Whether the deck's estimated acceleration is fed forward in the law and in the latency
    /// compensation.
    pub deck_feedforward: bool,
    /// The commit and the final descent.
    pub commit: Commit,
    /// The most the vertical loop's velocity gain `k3/d` may reach (1/s): below the height
    /// `k3 / max_vertical_gain_per_s` the law's `k3` is scaled down with the measured height.
    /// The flow is the velocity over the height, so a fixed `k3` stiffens the vertical loop as
    /// `1/d`; with the camera's latency it goes unstable near the deck (measured on
    /// `sea-state-4`: an oscillation growing below 0.37 m at `k3/d` = 80/s, none at 64/s).
    pub max_vertical_gain_per_s: f64,
}

impl SeaLaw {
    /// Checks the vertical gain's cap, named by its scenario key.
    pub fn validate_gain_cap(&self) -> Result<(), OutOfRange> {
        check_range(
            "controller.max_vertical_gain_per_s",
            self.max_vertical_gain_per_s,
            0.1,
            1e6,
            "[0.1, 10⁶] 1/s",
        )?;
        Ok(())
    }

    /// The vertical gain `k3` (m/s) at the measured height `height_m` (m): `k3` capped so that
    /// `k3/d` stays within [`SeaLaw::max_vertical_gain_per_s`]; `k3` without a height.
    pub fn vertical_gain_mps(&self, k3_mps: f64, height_m: Option<f64>) -> f64 {
        match height_m {
            Some(d) if d.is_finite() && d > 0.0 => k3_mps.min(self.max_vertical_gain_per_s * d),
            _ => k3_mps,
        }
    }
}

#[cfg(test)]
mod sea_law_tests {
    use super::*;

    #[test]
    fn the_vertical_gain_is_capped_near_the_deck_only() {
        let law = SeaLaw::default();
        let cap = law.max_vertical_gain_per_s;
        // k3 = 30 m/s: the cap binds below 30 / 50 = 0.6 m.
        assert_eq!(law.vertical_gain_mps(30.0, Some(2.0)), 30.0);
        assert_eq!(law.vertical_gain_mps(30.0, Some(0.6)), 30.0);
        assert!((law.vertical_gain_mps(30.0, Some(0.2)) - cap * 0.2).abs() < 1e-12);
        assert_eq!(law.vertical_gain_mps(30.0, None), 30.0);
        assert_eq!(law.vertical_gain_mps(30.0, Some(f64::NAN)), 30.0);
        let bad = SeaLaw {
            max_vertical_gain_per_s: 0.0,
            ..SeaLaw::default()
        };
        assert!(
            bad.validate_gain_cap()
                .unwrap_err()
                .to_string()
                .contains("controller.max_vertical_gain_per_s")
        );
    }
}

impl Default for SeaLaw {
    fn default() -> Self {
        Self {
            observer: Default::default(),
            deck: Default::default(),
            deck_feedforward: true,
            commit: Commit::default(),
            // Below the 80/s that oscillated, with room for a longer latency.
            max_vertical_gain_per_s: 50.0,
        }
    }
}

/// The commit: below the commit height the descent stops (the law holds its height over the
/// deck, `w_d = 0`) until the deck's predicted motion is calm, then the final descent flies a
/// faster desired flow to contact.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Commit {
    /// Wait for a calm window (otherwise the final descent starts at the commit height).
    pub calm_window: bool,
    /// The commit height is the larger of the mission's `commit_height_m` and this many times
    /// the estimated significant heave amplitude.
    pub heave_factor: f64,
    /// Calm: the deck's predicted vertical speed stays below this over the horizon (m/s).
    pub calm_deck_speed_mps: f64,
    /// How far ahead the deck must be calm (s): about the final descent's duration.
    pub horizon_s: f64,
    /// The longest wait (s); then the final descent starts anyway.
    pub timeout_s: f64,
    /// The final descent's desired flow (1/s).
    pub final_w_d_per_s: f64,
    /// The desired flow changes at most by `final_w_d_per_s` in this time (s), so that `k3`
    /// never sees a step.
    pub ramp_s: f64,
}

impl Default for Commit {
    fn default() -> Self {
        Self {
            calm_window: true,
            // Twice the significant amplitude: the heave stays below the commit height in all
            // but one wave in a few thousand (Rayleigh amplitudes).
            heave_factor: 2.0,
            // A third of sea state 4's significant heave speed (about 0.9 m/s).
            calm_deck_speed_mps: 0.3,
            horizon_s: 4.0,
            // Two wave groups of a sea-state-4 swell.
            timeout_s: 30.0,
            // From 2 m to the gear's 0.2 m in ln(10)/0.6 ≈ 4 s, touching at about 0.12 m/s.
            final_w_d_per_s: 0.6,
            ramp_s: 1.0,
        }
    }
}

impl Commit {
    /// Checks the settings, named by their scenario keys.
    pub fn validate(&self) -> Result<(), OutOfRange> {
        check_range(
            "controller.commit_heave_factor",
            self.heave_factor,
            0.0,
            10.0,
            "[0, 10]",
        )?;
        check_range(
            "controller.calm_deck_speed_mps",
            self.calm_deck_speed_mps,
            0.0,
            10.0,
            "[0, 10] m/s",
        )?;
        check_range(
            "controller.calm_horizon_s",
            self.horizon_s,
            0.0,
            30.0,
            "[0, 30] s",
        )?;
        check_range(
            "controller.calm_timeout_s",
            self.timeout_s,
            0.0,
            600.0,
            "[0, 600] s",
        )?;
        check_range(
            "controller.final_w_d_per_s",
            self.final_w_d_per_s,
            1e-3,
            10.0,
            "(0, 10] 1/s",
        )?;
        check_range("controller.w_d_ramp_s", self.ramp_s, 0.0, 60.0, "[0, 60] s")?;
        Ok(())
    }
}

/// The outer loop's rate (Hz): the paper's 150 Hz, several times the 30 fps camera and well
/// below the 1 kHz attitude loop.
pub const PAPER_CONTROL_HZ: u64 = 150;

/// Everything the flight stack needs to know before it flies.
#[derive(Debug, Clone, PartialEq)]
pub struct FlightConfig {
    /// The landing law's gains.
    pub gains: LandingGains,
    /// Which law, with its estimators.
    pub law: Law,
    /// The motors are cut at this measured height (m), unless `contact_touchdown` is set.
    pub d_cut_m: f64,
    /// Cut on touchdown felt by the IMU instead of at `d_cut_m`.
    pub contact_touchdown: Option<crate::ContactDetection>,
    /// Phases and target loss.
    pub mission: MissionSpec,
    /// How features arrive.
    pub features: FeatureInput,
    /// The rate `tick` is called at (Hz): the time counted in the target-lost phase.
    pub control_hz: u64,
    /// How much IMU history to keep (ns): at least the latency, its jitter, the camera–IMU clock
    /// offset and two frame intervals, so a frame can be carried from the previous one to the
    /// control time.
    pub imu_history_ns: Nanos,
    /// Whether a downward rangefinder ([`crate::FlightStack::on_range`]) gives the cut its
    /// height instead of the measured features.
    pub range_sensor: bool,
    /// The landmarks (the red square's corners) in the deck frame (m): fixes become features
    /// with them.
    pub landmarks_in_deck_m: Vec<Vector3<f64>>,
    /// The deck plane's normal in world axes (NED down for a level deck): `η` for the camera
    /// front end is the attitude turning it into body axes.
    pub deck_normal_in_world: Vector3<f64>,
}

impl FlightConfig {
    /// The default stack for `landmarks_in_deck_m`: the law's default gains, the paper's 0.4 m
    /// cut, the default mission and tracking, ticks at the paper's 150 Hz.
    pub fn new(landmarks_in_deck_m: Vec<Vector3<f64>>) -> Self {
        Self {
            gains: LandingGains::default(),
            law: Law::Paper,
            d_cut_m: deckland_ibvs::PAPER_CUT_HEIGHT_M,
            contact_touchdown: None,
            mission: MissionSpec::default(),
            features: FeatureInput::Tracked(Tracking::default()),
            control_hz: PAPER_CONTROL_HZ,
            // Two seconds: a 30 ms latency and 30 fps frames need a tenth of that.
            imu_history_ns: 2_000_000_000,
            range_sensor: false,
            landmarks_in_deck_m,
            deck_normal_in_world: deckland_core::LEVEL_DECK_NORMAL_IN_WORLD,
        }
    }

    /// Checks what the stack itself relies on (scenario files check ranges with their keys
    /// first).
    pub fn validate(&self) -> Result<(), OutOfRange> {
        self.gains
            .validate()
            .map_err(|deckland_ibvs::IbvsError::OutOfRange(e)| e)?;
        deckland_core::check_positive("touchdown.d_cut_m", self.d_cut_m)?;
        if let Law::Sea(sea) = &self.law {
            sea.observer.validate()?;
            sea.deck.validate()?;
            sea.commit.validate()?;
            sea.validate_gain_cap()?;
        }
        if let Some(contact) = &self.contact_touchdown {
            contact.validate()?;
        }
        check_range(
            "rates.control_hz",
            self.control_hz as f64,
            1.0,
            1e6,
            "[1, 10⁶] Hz",
        )?;
        check_range(
            "mission.detect_frames",
            f64::from(self.mission.detect_frames),
            1.0,
            1000.0,
            "1 to 1000",
        )?;
        if self.landmarks_in_deck_m.is_empty() {
            return Err(OutOfRange::new(
                "target.landmarks",
                0.0,
                "at least one landmark",
            ));
        }
        let normal = self.deck_normal_in_world.norm();
        check_range(
            "deck_normal_in_world",
            normal,
            1.0 - 1e-9,
            1.0 + 1e-9,
            "a unit vector",
        )?;
        Ok(())
    }
}
