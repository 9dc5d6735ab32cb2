//! The flight's phases, each carrying its own data, and what happened in them.

use nalgebra::Vector3;

use deckland_core::Nanos;

/// The flight's phase.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Phase {
    /// Holding the start position until the target is seen.
    Hover,
    /// Flying the reference sinusoid.
    Track,
    /// The landing law.
    Land,
    /// The target was lost: holding over where it was last seen (the vehicle's place where no
    /// height was measured), moved on at the deck's estimated horizontal velocity (zero for a
    /// world hold), and climbing from there toward the ceiling at the climb rate.
    TargetLost(LostTarget),
    /// The landing was given up.
    Aborted,
}

/// The hold of a lost target.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LostTarget {
    /// When the target was found lost (ns).
    pub since_ns: Nanos,
    /// Where the hold started (m, world NED): horizontally over the target's last estimated
    /// place, at the vehicle's height, if the autopilot has a position.
    pub hold_position_in_world_m: Option<Vector3<f64>>,
    /// The velocity the hold moves with (m/s, world NED; zero for a world hold).
    pub deck_velocity_in_world_mps: Vector3<f64>,
    /// How high the climb goes (NED down, m), if known.
    pub ceiling_down_m: Option<f64>,
    /// With the law at sea and a deck estimate: the height over the deck where it was lost,
    /// and how high over the deck the climb goes (m). The hold then follows the deck's heave.
    pub above_deck_m: Option<(f64, f64)>,
}

impl Phase {
    /// The name in telemetry: `hover`, `track`, `land`, `target-lost` or `aborted`.
    pub fn name(&self) -> &'static str {
        match self {
            Phase::Hover => "hover",
            Phase::Track => "track",
            Phase::Land => "land",
            Phase::TargetLost(_) => "target-lost",
            Phase::Aborted => "aborted",
        }
    }

    /// Whether the landing is under way (landing or holding a lost target).
    pub fn is_landing(&self) -> bool {
        matches!(self, Phase::Land | Phase::TargetLost(_))
    }
}

/// What happened in the flight's phases.
#[derive(Debug, Clone, Copy, Default, PartialEq, serde::Serialize)]
pub struct MissionEvents {
    /// When the landing law took over from the hover (s), in hover-then-land missions.
    pub landing_started_s: Option<f64>,
    /// Times the target was lost during the landing.
    pub target_lost_count: u32,
    /// Times it was found again and the landing resumed.
    pub reacquired_count: u32,
    /// Time spent in the target-lost phase (s): ticks there over the control rate.
    pub target_lost_s: f64,
    /// Measured flows rejected by the tracker's gate.
    pub flow_rejected_count: u32,
    /// The deck velocity the last hold moved with (world NED, m/s), for `hold_frame = "deck"`.
    pub held_deck_velocity_mps: Option<[f64; 3]>,
    /// The law at sea: the commit height in use when the descent reached it (m).
    pub commit_height_m: Option<f64>,
    /// When the descent reached the commit height and began its calm-window wait (s).
    pub commit_wait_started_s: Option<f64>,
    /// When the final descent began (s), and why.
    pub final_descent_s: Option<f64>,
    /// Why the final descent began.
    pub commit_reason: Option<crate::at_sea::CommitReason>,
}
