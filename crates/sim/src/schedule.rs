//! A fixed-rate schedule on the integer-nanosecond clock.
//!
//! Tick `k` of a `rate_hz` schedule is due at `⌊k · 10⁹ / rate_hz⌋` ns. Checked at every physics
//! step, it fires at the first step at or after that instant; at 150 Hz over a 1 kHz physics
//! clock the intervals alternate between 6 and 7 ms and never drift.

/// A schedule that fires at a fixed average rate.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct RateSchedule {
    rate_hz: u64,
    next_index: u64,
    next_due_ns: u64,
}

impl RateSchedule {
    /// A schedule at `rate_hz` (> 0) whose first tick is due at time 0.
    pub fn new(rate_hz: u64) -> Self {
        Self {
            rate_hz: rate_hz.max(1),
            next_index: 0,
            next_due_ns: 0,
        }
    }

    /// Whether a tick is due at `now_ns`; if so, it is consumed. At most one tick fires per call,
    /// so the caller's clock must run at least as fast as the schedule.
    pub fn poll(&mut self, now_ns: u64) -> bool {
        if now_ns < self.next_due_ns {
            return false;
        }
        self.next_index += 1;
        self.next_due_ns = due_ns(self.next_index, self.rate_hz);
        true
    }
}

fn due_ns(index: u64, rate_hz: u64) -> u64 {
    // k · 10⁹ fits in u64 for k < 1.8·10¹⁰ ticks (two days at 100 kHz); u128 beyond that.
    match index.checked_mul(1_000_000_000) {
        Some(product) => product / rate_hz,
        None => (u128::from(index) * 1_000_000_000 / u128::from(rate_hz)) as u64,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn fires_150_times_per_second_over_a_1_khz_clock_without_drift() {
        let mut schedule = RateSchedule::new(150);
        let mut fired = Vec::new();
        for step in 0..60_000u64 {
            if schedule.poll(step * 1_000_000) {
                fired.push(step);
            }
        }
        assert_eq!(fired.len(), 60 * 150);
        let intervals: Vec<u64> = fired.windows(2).map(|w| w[1] - w[0]).collect();
        assert!(intervals.iter().all(|&i| i == 6 || i == 7));
        // Tick k fires at the first millisecond at or after k/150 s.
        for (k, &step) in fired.iter().enumerate() {
            let due = due_ns(k as u64, 150);
            assert!(step * 1_000_000 >= due && step * 1_000_000 < due + 1_000_000);
        }
    }
}
