//! The IMU history the flight computer keeps: gyro and accelerometer samples, and the
//! autopilot's attitude estimate, over the last few seconds.
//!
//! A sample is the mean rate and specific force over the interval that ends at its time (what
//! an IMU with an anti-aliasing filter reports); its interval starts at the previous sample. The
//! attitude estimate is a separate stream of knots (on a vehicle it comes in its own messages),
//! interpolated by slerp between knots. Both answer questions about intervals that the camera
//! pipeline and the feature tracker ask, the same way in the loop and on a recording.
//!
//! Frames: body FRD; attitudes are world NED from body FRD. Times are integer nanoseconds on the
//! IMU's clock.

use std::collections::VecDeque;

use nalgebra::{UnitQuaternion, Vector3};

use deckland_core::Nanos;
use deckland_ibvs::InertialSample;

/// The IMU samples and attitude knots of the last `keep_ns`.
#[derive(Debug, Clone)]
pub struct ImuBuffer {
    samples: VecDeque<InertialSample>,
    attitudes: VecDeque<(Nanos, UnitQuaternion<f64>)>,
    keep_ns: Nanos,
}

impl ImuBuffer {
    /// An empty buffer that keeps what is at most `keep_ns` older than its newest entry.
    pub fn new(keep_ns: Nanos) -> Self {
        Self {
            samples: VecDeque::new(),
            attitudes: VecDeque::new(),
            keep_ns,
        }
    }

    /// An empty buffer that keeps everything (a whole recording).
    pub fn unbounded() -> Self {
        Self::new(Nanos::MAX)
    }

    /// Adds a sample; returns false (and ignores it) unless it is newer than the newest.
    pub fn push_sample(&mut self, sample: InertialSample) -> bool {
        if self
            .samples
            .back()
            .is_some_and(|s| s.time_ns >= sample.time_ns)
        {
            return false;
        }
        while self
            .samples
            .front()
            .is_some_and(|s| s.time_ns.saturating_add(self.keep_ns) < sample.time_ns)
        {
            self.samples.pop_front();
        }
        self.samples.push_back(sample);
        true
    }

    /// Adds an attitude estimate at `time_ns`; returns false (and ignores it) unless it is newer
    /// than the newest.
    pub fn push_attitude(&mut self, time_ns: Nanos, world_from_body: UnitQuaternion<f64>) -> bool {
        if self.attitudes.back().is_some_and(|&(t, _)| t >= time_ns) {
            return false;
        }
        while self
            .attitudes
            .front()
            .is_some_and(|&(t, _)| t.saturating_add(self.keep_ns) < time_ns)
        {
            self.attitudes.pop_front();
        }
        self.attitudes.push_back((time_ns, world_from_body));
        true
    }

    /// The samples, oldest first.
    pub fn samples(&mut self) -> &[InertialSample] {
        self.samples.make_contiguous()
    }

    /// The samples, oldest first, as the last [`ImuBuffer::samples`] left them contiguous
    /// (samples pushed since then are not included).
    pub fn contiguous_samples(&self) -> &[InertialSample] {
        self.samples.as_slices().0
    }

    /// Time of the newest sample, if any.
    pub fn newest_sample_ns(&self) -> Option<Nanos> {
        self.samples.back().map(|s| s.time_ns)
    }

    /// The attitude estimate at `time_ns`: the knot there if there is one, else the slerp
    /// between the knots around it, else the nearest knot (before the first or after the last).
    /// `None` before any knot has arrived.
    pub fn attitude_at(&self, time_ns: Nanos) -> Option<UnitQuaternion<f64>> {
        let after = self.attitudes.partition_point(|&(t, _)| t <= time_ns);
        let Some(&(before_ns, before)) = after.checked_sub(1).and_then(|i| self.attitudes.get(i))
        else {
            return self.attitudes.front().map(|&(_, q)| q);
        };
        if before_ns == time_ns {
            return Some(before);
        }
        let Some(&(next_ns, next)) = self.attitudes.get(after) else {
            return Some(before);
        };
        let fraction = (time_ns - before_ns) as f64 / (next_ns - before_ns) as f64;
        Some(before.try_slerp(&next, fraction, 1e-12).unwrap_or(next))
    }

    /// The mean gyro rate over `(from_ns, to_ns]`: each sample weighted by how much of its
    /// interval lies inside (samples wholly inside count equally, so at a steady rate this is
    /// their plain mean). An interval no sample reaches into gives the rate of the sample whose
    /// interval holds `to_ns`, else the newest; an empty buffer gives zero.
    pub fn mean_gyro(&self, from_ns: Nanos, to_ns: Nanos) -> Vector3<f64> {
        let first = self.samples.partition_point(|s| s.time_ns <= from_ns);
        let mut sum = Vector3::zeros();
        let mut weight_sum = 0.0;
        // The weights are overlaps relative to the first overlapping sample's interval, so a
        // sample wholly inside weighs exactly 1 at a steady rate.
        let mut unit_ns: Option<f64> = None;
        for index in first..self.samples.len() {
            let sample = &self.samples[index];
            let start_ns = self.interval_start_ns(index);
            if start_ns >= to_ns {
                break;
            }
            let overlap_ns = sample
                .time_ns
                .min(to_ns)
                .saturating_sub(start_ns.max(from_ns));
            if overlap_ns == 0 {
                continue;
            }
            let unit = *unit_ns.get_or_insert((sample.time_ns - start_ns).max(1) as f64);
            let weight = overlap_ns as f64 / unit;
            sum += sample.gyro_in_body_radps * weight;
            weight_sum += weight;
        }
        if weight_sum > 0.0 {
            return sum / weight_sum;
        }
        let holding = self.samples.partition_point(|s| s.time_ns < to_ns);
        self.samples
            .get(holding)
            .or(self.samples.back())
            .map_or_else(Vector3::zeros, |s| s.gyro_in_body_radps)
    }

    /// Where sample `index`'s interval starts: the previous sample's time; for the oldest, one
    /// interval of the next sample's length before its time.
    fn interval_start_ns(&self, index: usize) -> Nanos {
        match index.checked_sub(1).and_then(|i| self.samples.get(i)) {
            Some(previous) => previous.time_ns,
            None => {
                let time = self.samples[index].time_ns;
                let length = self
                    .samples
                    .get(index + 1)
                    .map_or(0, |next| next.time_ns - time);
                time.saturating_sub(length)
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use approx::assert_relative_eq;

    fn sample(time_ms: u64, rate: f64) -> InertialSample {
        InertialSample {
            time_ns: time_ms * 1_000_000,
            gyro_in_body_radps: Vector3::new(rate, -rate, 0.5 * rate),
            specific_force_in_body_mps2: Vector3::new(0.0, 0.0, -9.8),
        }
    }

    #[test]
    fn mean_gyro_over_whole_samples_is_their_plain_mean_bit_for_bit() {
        let mut imu = ImuBuffer::new(10_000_000_000);
        let rates = [0.1, 0.37, -0.2, 0.05, 0.61, 0.3];
        for (k, &r) in rates.iter().enumerate() {
            assert!(imu.push_sample(sample(k as u64 + 1, r)));
        }
        // (1 ms, 5 ms] holds the samples at 2, 3, 4 and 5 ms.
        let mean = imu.mean_gyro(1_000_000, 5_000_000);
        let mut plain = Vector3::zeros();
        for &r in &rates[1..5] {
            plain += sample(0, r).gyro_in_body_radps;
        }
        assert_eq!(mean, plain / 4.0);
    }

    #[test]
    fn mean_gyro_weighs_partial_samples_by_their_overlap() {
        // Samples every 4 ms: 1 rad/s over (0, 4], 3 rad/s over (4, 8].
        let mut imu = ImuBuffer::new(10_000_000_000);
        imu.push_sample(sample(4, 1.0));
        imu.push_sample(sample(8, 3.0));
        // (3, 6] ms: 1 ms at 1 rad/s, 2 ms at 3 rad/s.
        let mean = imu.mean_gyro(3_000_000, 6_000_000);
        assert_relative_eq!(mean.x, (1.0 + 2.0 * 3.0) / 3.0, epsilon = 1e-12);
        // An empty interval: the rate of the sample holding its end.
        assert_eq!(imu.mean_gyro(6_000_000, 6_000_000).x, 3.0);
        assert_eq!(imu.mean_gyro(2_000_000, 2_000_000).x, 1.0);
        // Beyond the newest sample: the newest.
        assert_eq!(imu.mean_gyro(9_000_000, 9_500_000).x, 3.0);
        assert_eq!(ImuBuffer::new(1).mean_gyro(0, 5), Vector3::zeros());
    }

    #[test]
    fn attitude_is_exact_at_knots_and_slerped_between() {
        let mut imu = ImuBuffer::new(10_000_000_000);
        assert!(imu.attitude_at(0).is_none());
        let a = UnitQuaternion::from_euler_angles(0.1, -0.2, 0.3);
        let b = a * UnitQuaternion::from_axis_angle(&Vector3::z_axis(), 0.2);
        imu.push_attitude(1_000, a);
        imu.push_attitude(3_000, b);
        assert!(!imu.push_attitude(2_000, b), "an older knot is ignored");
        assert_eq!(imu.attitude_at(1_000), Some(a));
        assert_eq!(imu.attitude_at(3_000), Some(b));
        assert_eq!(imu.attitude_at(0), Some(a));
        assert_eq!(imu.attitude_at(9_000), Some(b));
        let mid = imu.attitude_at(2_000).unwrap();
        assert_relative_eq!(mid.angle_to(&a), 0.1, epsilon = 1e-12);
        assert_relative_eq!(mid.angle_to(&b), 0.1, epsilon = 1e-12);
    }

    #[test]
    fn old_entries_are_dropped_and_out_of_order_samples_ignored() {
        let mut imu = ImuBuffer::new(5_000_000);
        for k in 1..=20 {
            imu.push_sample(sample(k, k as f64));
        }
        assert!(!imu.push_sample(sample(20, 0.0)));
        let samples = imu.samples();
        assert_eq!(samples.first().map(|s| s.time_ns), Some(15_000_000));
        assert_eq!(samples.len(), 6);
    }
}
