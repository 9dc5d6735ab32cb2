//! `[initial]`: where the vehicle starts, relative to the target's centre at t = 0.

use nalgebra::Vector3;
use serde::Deserialize;

use crate::scenario::error::{ScenarioError, check, check_vector};

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub(crate) struct RawInitial {
    north_m: f64,
    east_m: f64,
    height_m: f64,
    velocity_mps: [f64; 3],
    yaw_deg: f64,
    trim: bool,
}

impl Default for RawInitial {
    fn default() -> Self {
        // The paper's results A: 3 m north, 3 m east, 5 m above the target, at rest.
        Self {
            north_m: 3.0,
            east_m: 3.0,
            height_m: 5.0,
            velocity_mps: [0.0; 3],
            yaw_deg: 0.0,
            trim: true,
        }
    }
}

/// Where the vehicle starts, relative to the target's centre at t = 0.
#[derive(Debug, Clone, PartialEq)]
pub struct InitialCondition {
    /// North offset from the target centre (m).
    pub north_m: f64,
    /// East offset from the target centre (m).
    pub east_m: f64,
    /// Height above the deck (m, positive up).
    pub height_m: f64,
    /// Initial velocity in the world frame (NED, m/s).
    pub velocity_in_world_mps: Vector3<f64>,
    /// Initial (and held) heading (rad).
    pub yaw_rad: f64,
    /// The vehicle starts in steady flight: leaning into the relative wind and the scenario's
    /// disturbance force, its thrust balancing them with gravity (`false`: level, at hover
    /// thrust, whatever pushes it).
    pub trim: bool,
}

pub(crate) fn validate(raw: &RawInitial, origin: &str) -> Result<InitialCondition, ScenarioError> {
    let i = raw;
    Ok(InitialCondition {
        north_m: check(
            origin,
            "initial.north_m",
            i.north_m,
            -1e4,
            1e4,
            "within ±10 km",
        )?,
        east_m: check(
            origin,
            "initial.east_m",
            i.east_m,
            -1e4,
            1e4,
            "within ±10 km",
        )?,
        height_m: check(
            origin,
            "initial.height_m",
            i.height_m,
            1e-3,
            1e4,
            "positive, at most 10 km",
        )?,
        velocity_in_world_mps: check_vector(origin, "initial.velocity_mps", i.velocity_mps, 100.0)?,
        yaw_rad: check(
            origin,
            "initial.yaw_deg",
            i.yaw_deg,
            -360.0,
            360.0,
            "[-360, 360] degrees",
        )?
        .to_radians(),
        trim: i.trim,
    })
}
