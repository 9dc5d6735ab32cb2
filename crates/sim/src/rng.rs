//! Seeded random streams: one independent ChaCha8 stream per source of randomness, derived from
//! the scenario seed, so adding a noise source never changes another source's draws.

use rand::SeedableRng;
use rand::rngs::ChaCha8Rng;

/// The sources of randomness in a run.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum RngStream {
    /// Wave phases and frequencies of an irregular sea.
    Sea = 1,
    /// Bounded noise on ideal measurements.
    MeasurementNoise = 2,
    /// The IMU's noise and bias walk.
    Imu = 3,
    /// The camera pipeline's random processing latency.
    CameraLatency = 4,
    /// GPS-like position and velocity noise.
    Gps = 5,
    /// The rangefinder's noise.
    Range = 6,
    /// Dryden turbulence.
    Turbulence = 7,
    /// Which camera frames are lost.
    FrameDrops = 8,
}

/// The generator for `stream` under `seed`: the ChaCha key is the seed and the stream id.
pub fn stream_rng(seed: u64, stream: RngStream) -> ChaCha8Rng {
    let mut key = [0u8; 32];
    key[..8].copy_from_slice(&seed.to_le_bytes());
    key[8..16].copy_from_slice(&(stream as u64).to_le_bytes());
    ChaCha8Rng::from_seed(key)
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::RngExt;

    #[test]
    fn streams_are_reproducible_and_independent() {
        let draw = |seed, stream| stream_rng(seed, stream).random::<u64>();
        assert_eq!(draw(5, RngStream::Sea), draw(5, RngStream::Sea));
        assert_ne!(
            draw(5, RngStream::Sea),
            draw(5, RngStream::MeasurementNoise)
        );
        assert_ne!(draw(5, RngStream::Sea), draw(6, RngStream::Sea));
    }
}
