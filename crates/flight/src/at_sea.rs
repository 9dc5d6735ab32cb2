//! What the law at sea adds to the flight stack: the disturbance observer, the deck-motion
//! estimator fed by the measured heights, and the descent's schedule (approach, the calm-window
//! wait at the commit height, the final descent).
//!
//! Frames: world NED. The deck's depth is measured as the vehicle's depth from the autopilot's
//! estimate (at the frame's exposure, interpolated between ticks) plus the measured height.

use std::collections::VecDeque;

use nalgebra::{UnitQuaternion, Vector3};

use deckland_core::{Nanos, seconds};
use deckland_ibvs::InertialSample;

use crate::command::VehicleEstimate;
use crate::config::SeaLaw;
use crate::deck::{DeckMotionEstimator, DeckVertical};
use crate::disturbance::DisturbanceObserver;
use crate::mission::MissionEvents;

/// Where the landing's descent stands.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Descent {
    /// Above the commit height: the gains' desired flow.
    Approach,
    /// At the commit height since `since_ns`: holding the height over the deck until the deck
    /// is predicted calm.
    Waiting {
        /// When the wait began (ns).
        since_ns: Nanos,
    },
    /// The final descent to contact, since `since_ns`.
    Final {
        /// When it began (ns).
        since_ns: Nanos,
    },
}

impl Descent {
    /// The name in telemetry: `approach`, `waiting` or `final`.
    pub fn name(&self) -> &'static str {
        match self {
            Self::Approach => "approach",
            Self::Waiting { .. } => "waiting",
            Self::Final { .. } => "final",
        }
    }
}

/// Why the final descent began.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum CommitReason {
    /// The deck was predicted calm over the horizon.
    Calm,
    /// The wait timed out.
    Timeout,
    /// The wait timed out with the deck's motion unpredicted (too little history).
    NoPrediction,
    /// The calm window is off: the final descent starts at the commit height.
    Immediate,
}

/// How long the vehicle's own depth is remembered (ns): frames arrive later than this never.
const DEPTH_HISTORY_NS: Nanos = 2_000_000_000;

/// The law at sea's state.
#[derive(Debug, Clone)]
pub(crate) struct AtSea {
    pub(crate) law: SeaLaw,
    pub(crate) observer: DisturbanceObserver,
    pub(crate) deck: DeckMotionEstimator,
    /// The vehicle's estimated depth at each tick (ns, m down).
    vehicle_depths: VecDeque<(Nanos, f64)>,
    /// Heights measured by frames, not yet turned into deck depths (exposure ns, m).
    pending_heights: VecDeque<(Nanos, f64)>,
    pub(crate) descent: Descent,
    /// The desired flow now (1/s), slewed toward the schedule's.
    w_d_per_s: Option<f64>,
}

impl AtSea {
    pub(crate) fn new(law: SeaLaw) -> Self {
        Self {
            observer: DisturbanceObserver::new(law.observer),
            deck: DeckMotionEstimator::new(law.deck),
            law,
            vehicle_depths: VecDeque::new(),
            pending_heights: VecDeque::new(),
            descent: Descent::Approach,
            w_d_per_s: None,
        }
    }

    /// A frame measured the height `height_m` at its exposure `time_ns`.
    pub(crate) fn on_height(&mut self, time_ns: Nanos, height_m: f64) {
        if height_m.is_finite() && height_m > 0.0 {
            self.pending_heights.push_back((time_ns, height_m));
        }
    }

    /// The tick's bookkeeping: the vehicle's depth, the deck depths of the frames it covers,
    /// and the observer on the IMU samples since the last tick against what was sent.
    pub(crate) fn on_tick(
        &mut self,
        now_ns: Nanos,
        estimate: &VehicleEstimate,
        samples: &[InertialSample],
        sent_in_world_mps2: Option<&Vector3<f64>>,
        attitude_at: impl Fn(Nanos) -> Option<UnitQuaternion<f64>>,
    ) {
        self.observer
            .update(samples, sent_in_world_mps2, attitude_at);
        if let Some(p) = estimate.position_in_world_m
            && self.vehicle_depths.back().is_none_or(|&(t, _)| t < now_ns)
        {
            self.vehicle_depths.push_back((now_ns, p.z));
            while self
                .vehicle_depths
                .front()
                .is_some_and(|&(t, _)| t + DEPTH_HISTORY_NS < now_ns)
            {
                self.vehicle_depths.pop_front();
            }
        }
        while let Some(&(time_ns, height_m)) = self.pending_heights.front() {
            if time_ns > now_ns {
                break;
            }
            self.pending_heights.pop_front();
            if let Some(z) = self.vehicle_depth_at(time_ns) {
                self.deck.on_depth(time_ns, z + height_m, height_m);
            }
        }
    }

    /// The vehicle's depth at `time_ns`, interpolated between the ticks around it.
    fn vehicle_depth_at(&self, time_ns: Nanos) -> Option<f64> {
        let after = self.vehicle_depths.partition_point(|&(t, _)| t <= time_ns);
        let (t0, z0) = *self.vehicle_depths.get(after.checked_sub(1)?)?;
        match self.vehicle_depths.get(after) {
            Some(&(t1, z1)) => {
                let f = (time_ns - t0) as f64 / (t1 - t0) as f64;
                Some(z0 + (z1 - z0) * f)
            }
            None if time_ns == t0 => Some(z0),
            None => None,
        }
    }

    /// The deck's vertical motion now, if estimated.
    pub(crate) fn deck_now(&self, now_ns: Nanos) -> Option<DeckVertical> {
        self.deck.vertical_at(now_ns)
    }

    /// The deck's estimated acceleration (world NED; zero without an estimate or with the
    /// feedforward off).
    pub(crate) fn deck_acceleration_in_world(&self, now_ns: Nanos) -> Vector3<f64> {
        match (self.law.deck_feedforward, self.deck_now(now_ns)) {
            (true, Some(deck)) => Vector3::z() * deck.acceleration_down_mps2,
            _ => Vector3::zeros(),
        }
    }

    /// `μ̂_w/m − α̂_T` (world NED, m/s²): what the law subtracts.
    pub(crate) fn estimated_mu_in_world(&self, now_ns: Nanos) -> Vector3<f64> {
        self.observer.estimate_in_world_mps2() - self.deck_acceleration_in_world(now_ns)
    }

    /// The commit height (m): the mission's, or more over a heaving deck.
    pub(crate) fn commit_height_m(&self, mission_commit_height_m: f64) -> f64 {
        let heave = self.deck.heave_amplitude_m().unwrap_or(0.0);
        mission_commit_height_m.max(self.law.commit.heave_factor * heave)
    }

    /// Advances the descent at `now_ns` with the measured height, records the wait's and the
    /// final descent's start in `events`, and returns the desired flow for this tick.
    pub(crate) fn desired_flow(
        &mut self,
        now_ns: Nanos,
        height_m: Option<f64>,
        commit_height_m: f64,
        approach_w_d_per_s: f64,
        control_hz: u64,
        events: &mut MissionEvents,
    ) -> f64 {
        let commit = self.law.commit;
        let mut reason = None;
        match self.descent {
            Descent::Approach if height_m.is_some_and(|d| d <= commit_height_m) => {
                events.commit_height_m = Some(commit_height_m);
                if commit.calm_window {
                    self.descent = Descent::Waiting { since_ns: now_ns };
                    events.commit_wait_started_s = Some(seconds(now_ns));
                } else {
                    self.descent = Descent::Final { since_ns: now_ns };
                    reason = Some(CommitReason::Immediate);
                }
            }
            Descent::Waiting { since_ns } => {
                let waited_s = seconds(now_ns - since_ns);
                // Without a prediction (too little history yet, or the height unmeasured for
                // a while) the wait goes on to its timeout.
                reason = match self.deck.max_predicted_speed_mps(now_ns, commit.horizon_s) {
                    None if waited_s >= commit.timeout_s => Some(CommitReason::NoPrediction),
                    _ if waited_s >= commit.timeout_s => Some(CommitReason::Timeout),
                    None => None,
                    Some(v) if v <= commit.calm_deck_speed_mps => Some(CommitReason::Calm),
                    Some(_) => None,
                };
                if reason.is_some() {
                    self.descent = Descent::Final { since_ns: now_ns };
                }
            }
            _ => {}
        }
        let target = match self.descent {
            Descent::Approach => approach_w_d_per_s,
            Descent::Waiting { .. } => 0.0,
            Descent::Final { .. } => commit.final_w_d_per_s,
        };
        let current = self.w_d_per_s.get_or_insert(approach_w_d_per_s);
        let max_step = if commit.ramp_s > 0.0 {
            commit.final_w_d_per_s / (commit.ramp_s * control_hz as f64)
        } else {
            f64::INFINITY
        };
        *current += (target - *current).clamp(-max_step, max_step);
        if let Some(reason) = reason {
            events.final_descent_s = Some(seconds(now_ns));
            events.commit_reason = Some(reason);
        }
        *current
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::config::Commit;

    fn estimate(down_m: f64) -> VehicleEstimate {
        VehicleEstimate {
            world_from_body: UnitQuaternion::identity(),
            position_in_world_m: Some(Vector3::new(0.0, 0.0, down_m)),
            velocity_in_world_mps: Some(Vector3::zeros()),
        }
    }

    #[test]
    fn frame_heights_become_deck_depths_at_their_exposure() {
        let mut sea = AtSea::new(SeaLaw::default());
        // The vehicle climbs at 1 m/s (NED: depth falls); a frame 25 ms before the tick
        // measured 3 m: the deck was at the vehicle's depth then plus 3 m.
        let depth = |t_ns: Nanos| -5.0 - seconds(t_ns);
        for tick in 0..10u64 {
            let now = tick * 10_000_000;
            if tick == 5 {
                sea.on_height(now - 25_000_000, 3.0);
            }
            sea.on_tick(now, &estimate(depth(now)), &[], None, |_| None);
        }
        let deck = sea.deck_now(25_000_000).unwrap();
        assert!(
            (deck.down_m - (depth(25_000_000) + 3.0)).abs() < 1e-9,
            "{deck:?}"
        );
    }

    #[test]
    fn the_descent_waits_for_calm_and_ramps_the_desired_flow() {
        let law = SeaLaw {
            commit: Commit {
                timeout_s: 2.0,
                ..Commit::default()
            },
            ..SeaLaw::default()
        };
        let mut sea = AtSea::new(law);
        let hz = 100;
        // Above the commit height: the approach's flow.
        let mut events = MissionEvents::default();
        let w = sea.desired_flow(0, Some(3.0), 1.5, 0.1, hz, &mut events);
        assert_eq!((w, events.commit_reason), (0.1, None));
        // At it: waiting, the flow slews to zero (0.6/s per second at most).
        let w = sea.desired_flow(10_000_000, Some(1.4), 1.5, 0.1, hz, &mut events);
        assert!(matches!(sea.descent, Descent::Waiting { .. }));
        assert_eq!(events.commit_wait_started_s, Some(0.01));
        assert_eq!(events.commit_height_m, Some(1.5));
        assert!((w - (0.1 - 0.006)).abs() < 1e-12, "{w}");
        // No deck model: nothing predicts, so it waits out its 2 s timeout, then commits
        // with that reason.
        sea.desired_flow(1_000_000_000, Some(1.4), 1.5, 0.1, hz, &mut events);
        assert_eq!(events.commit_reason, None);
        sea.desired_flow(2_010_000_000, Some(1.4), 1.5, 0.1, hz, &mut events);
        assert_eq!(events.commit_reason, Some(CommitReason::NoPrediction));
        assert_eq!(events.final_descent_s, Some(2.01));
        assert!(matches!(sea.descent, Descent::Final { .. }));
        let mut w = 0.0;
        for k in 202..400u64 {
            w = sea.desired_flow(k * 10_000_000, Some(1.0), 1.5, 0.1, hz, &mut events);
        }
        assert!((w - 0.6).abs() < 1e-12, "{w}");
    }

    #[test]
    fn the_commit_height_grows_with_the_heave() {
        let mut sea = AtSea::new(SeaLaw::default());
        assert_eq!(sea.commit_height_m(1.0), 1.0);
        // A deck heaving ±1 m (significant amplitude 2σ = √2 m) at 0.8 rad/s for a minute.
        for k in 0..1800u64 {
            let t = k as f64 / 30.0;
            let now = (t * 1e9) as Nanos;
            sea.on_tick(now, &estimate(-5.0), &[], None, |_| None);
            sea.on_height(now, 5.0 + (0.8 * t).sin());
        }
        let commit = sea.commit_height_m(1.0);
        assert!((commit - 2.0 * 2.0f64.sqrt()).abs() < 0.3, "{commit}");
    }
}
