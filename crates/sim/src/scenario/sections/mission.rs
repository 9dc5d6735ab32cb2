//! `[mission]`: what the flight does and what happens when the target is lost (the flight
//! stack's settings; their defaults and reasons are in `deckland-flight`).
//!
//! ```toml
//! [mission]
//! mode = "land"              # land | hover-then-land | track-sinusoid
//! detect_frames = 5          # frames with the target before the landing starts or resumes
//! sinusoid_amplitude_m = [1.0, 0.0]  # north, east (track-sinusoid)
//! sinusoid_period_s = 8.0
//! target_lost = "hold"       # hold | climb (over the target's last estimated place) | abort
//! hold_frame = "deck"        # deck: hold (and climb) moving with the deck's last estimated
//!                            # velocity; world: a fixed position, as a GPS hold
//! target_lost_after_s = 1.0
//! commit_height_m = 1.0      # below it the landing goes on without the target in view
//! climb_speed_mps = 0.5      # the climb policy: this fast,
//! climb_height_m = 2.0       # by this much (or back to the start height, if higher)
//! ```

use serde::Deserialize;

use deckland_flight::{HoldFrame, MissionMode, MissionSpec, TargetLostPolicy};

use crate::scenario::error::{ScenarioError, check, invalid};

#[derive(Debug, Clone, Copy, Deserialize, PartialEq, Eq)]
#[serde(rename_all = "kebab-case")]
enum RawMode {
    Land,
    HoverThenLand,
    TrackSinusoid,
}

#[derive(Debug, Clone, Copy, Deserialize, PartialEq, Eq)]
#[serde(rename_all = "kebab-case")]
enum RawTargetLost {
    Hold,
    Climb,
    Abort,
}

#[derive(Debug, Clone, Copy, Deserialize, PartialEq, Eq)]
#[serde(rename_all = "kebab-case")]
enum RawHoldFrame {
    Deck,
    World,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub(crate) struct RawMission {
    mode: RawMode,
    detect_frames: i64,
    sinusoid_amplitude_m: [f64; 2],
    sinusoid_period_s: f64,
    target_lost: RawTargetLost,
    hold_frame: RawHoldFrame,
    target_lost_after_s: f64,
    commit_height_m: f64,
    climb_speed_mps: f64,
    climb_height_m: f64,
}

impl Default for RawMission {
    fn default() -> Self {
        // The flight stack's defaults (their reasons are there); the sinusoid is the paper's
        // result D: 1 m north over 8 s.
        let m = MissionSpec::default();
        Self {
            mode: match m.mode {
                MissionMode::Land => RawMode::Land,
                MissionMode::HoverThenLand => RawMode::HoverThenLand,
                MissionMode::TrackSinusoid { .. } => RawMode::TrackSinusoid,
            },
            detect_frames: i64::from(m.detect_frames),
            sinusoid_amplitude_m: [1.0, 0.0],
            sinusoid_period_s: 8.0,
            target_lost: match m.target_lost {
                TargetLostPolicy::Hold => RawTargetLost::Hold,
                TargetLostPolicy::Climb => RawTargetLost::Climb,
                TargetLostPolicy::Abort => RawTargetLost::Abort,
            },
            hold_frame: match m.hold_frame {
                HoldFrame::Deck => RawHoldFrame::Deck,
                HoldFrame::World => RawHoldFrame::World,
            },
            target_lost_after_s: m.target_lost_after_ns as f64 / 1e9,
            commit_height_m: m.commit_height_m,
            climb_speed_mps: m.climb_speed_mps,
            climb_height_m: m.climb_height_m,
        }
    }
}

pub(crate) fn validate(raw: &RawMission, origin: &str) -> Result<MissionSpec, ScenarioError> {
    // The sinusoid's keys are checked whatever the mode: a value no mode uses must still be
    // valid.
    for (i, a) in raw.sinusoid_amplitude_m.iter().enumerate() {
        check(
            origin,
            &format!("mission.sinusoid_amplitude_m.{i}"),
            *a,
            -100.0,
            100.0,
            "[−100, 100] m",
        )?;
    }
    let period_s = check(
        origin,
        "mission.sinusoid_period_s",
        raw.sinusoid_period_s,
        0.5,
        1000.0,
        "[0.5, 1000] s",
    )?;
    let mode = match raw.mode {
        RawMode::Land => MissionMode::Land,
        RawMode::HoverThenLand => MissionMode::HoverThenLand,
        RawMode::TrackSinusoid => MissionMode::TrackSinusoid {
            amplitude_m: raw.sinusoid_amplitude_m,
            period_s,
        },
    };
    if !(1..=1000).contains(&raw.detect_frames) {
        return Err(invalid(
            origin,
            "mission.detect_frames",
            raw.detect_frames,
            "1 to 1000",
        ));
    }
    let after = check(
        origin,
        "mission.target_lost_after_s",
        raw.target_lost_after_s,
        0.0,
        1000.0,
        "[0, 1000] s",
    )?;
    Ok(MissionSpec {
        mode,
        detect_frames: raw.detect_frames as u32,
        target_lost: match raw.target_lost {
            RawTargetLost::Hold => TargetLostPolicy::Hold,
            RawTargetLost::Climb => TargetLostPolicy::Climb,
            RawTargetLost::Abort => TargetLostPolicy::Abort,
        },
        hold_frame: match raw.hold_frame {
            RawHoldFrame::Deck => HoldFrame::Deck,
            RawHoldFrame::World => HoldFrame::World,
        },
        target_lost_after_ns: (after * 1e9).round() as u64,
        commit_height_m: check(
            origin,
            "mission.commit_height_m",
            raw.commit_height_m,
            0.0,
            100.0,
            "[0, 100] m",
        )?,
        climb_speed_mps: check(
            origin,
            "mission.climb_speed_mps",
            raw.climb_speed_mps,
            0.01,
            10.0,
            "[0.01, 10] m/s",
        )?,
        climb_height_m: check(
            origin,
            "mission.climb_height_m",
            raw.climb_height_m,
            0.0,
            100.0,
            "[0, 100] m",
        )?,
    })
}
