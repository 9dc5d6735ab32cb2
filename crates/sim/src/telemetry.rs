//! One typed record per outer-loop tick, and its CSV form.
//!
//! Columns are SI with the unit in the name. Positions and velocities are world NED; `q_*` and
//! `w_*` are the measured features in body axes; `true_w_*` is the exact flow, for comparison
//! once the features come from images. Values are written in Rust's shortest round-trip form,
//! so the same run always gives the same bytes.

use std::io::Write;

use serde::Serialize;

/// The state of the loop at one outer-loop tick.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct TelemetryRecord {
    /// Simulation time (s).
    pub time_s: f64,
    /// Vehicle position, north (m).
    pub north_m: f64,
    /// Vehicle position, east (m).
    pub east_m: f64,
    /// Vehicle position, down (m).
    pub down_m: f64,
    /// Vehicle velocity, north (m/s).
    pub velocity_north_mps: f64,
    /// Vehicle velocity, east (m/s).
    pub velocity_east_mps: f64,
    /// Vehicle velocity, down (m/s).
    pub velocity_down_mps: f64,
    /// Roll φ (rad).
    pub roll_rad: f64,
    /// Pitch θ (rad).
    pub pitch_rad: f64,
    /// Yaw ψ (rad).
    pub yaw_rad: f64,
    /// Body roll rate p (rad/s).
    pub rate_p_radps: f64,
    /// Body pitch rate q (rad/s).
    pub rate_q_radps: f64,
    /// Body yaw rate r (rad/s).
    pub rate_r_radps: f64,
    /// Target centre, north (m).
    pub deck_north_m: f64,
    /// Target centre, east (m).
    pub deck_east_m: f64,
    /// Target centre, down (m).
    pub deck_down_m: f64,
    /// Ship heading, the deck frame's yaw (rad).
    pub deck_yaw_rad: f64,
    /// Deck velocity, north (m/s).
    pub deck_velocity_north_mps: f64,
    /// Deck velocity, east (m/s).
    pub deck_velocity_east_mps: f64,
    /// Deck velocity, down (m/s).
    pub deck_velocity_down_mps: f64,
    /// True height above the deck, `d` (m).
    pub height_m: f64,
    /// Measured centroid feature `q`, body x.
    pub q_x: f64,
    /// Measured centroid feature `q`, body y.
    pub q_y: f64,
    /// Measured centroid feature `q`, body z.
    pub q_z: f64,
    /// True centroid feature `q`, body x.
    pub true_q_x: f64,
    /// True centroid feature `q`, body y.
    pub true_q_y: f64,
    /// True centroid feature `q`, body z.
    pub true_q_z: f64,
    /// The height the source measured or carried (m; NaN when it has none).
    pub measured_height_m: f64,
    /// Measured flow `W`, body x (1/s).
    pub w_x_per_s: f64,
    /// Measured flow `W`, body y (1/s).
    pub w_y_per_s: f64,
    /// Measured flow `W`, body z (1/s).
    pub w_z_per_s: f64,
    /// True flow `W`, body x (1/s).
    pub true_w_x_per_s: f64,
    /// True flow `W`, body y (1/s).
    pub true_w_y_per_s: f64,
    /// True flow `W`, body z (1/s).
    pub true_w_z_per_s: f64,
    /// Acceleration setpoint `u_f`, north (m/s², gravity included).
    pub accel_setpoint_north_mps2: f64,
    /// Acceleration setpoint `u_f`, east (m/s²).
    pub accel_setpoint_east_mps2: f64,
    /// Acceleration setpoint `u_f`, down (m/s²).
    pub accel_setpoint_down_mps2: f64,
    /// Collective thrust setpoint (N).
    pub thrust_setpoint_n: f64,
    /// Roll reference φ_d (rad).
    pub roll_setpoint_rad: f64,
    /// Pitch reference θ_d (rad).
    pub pitch_setpoint_rad: f64,
    /// Collective thrust the rotors produce (N).
    pub thrust_n: f64,
    /// True from the tick the motors are cut.
    pub motors_cut: bool,
    /// The flight's phase: `hover`, `track`, `land` or `target-lost`.
    pub phase: &'static str,
}

/// Writes `records` as CSV with a header row.
pub fn write_trajectory_csv<W: Write>(
    records: &[TelemetryRecord],
    writer: W,
) -> Result<(), csv::Error> {
    let mut csv = csv::Writer::from_writer(writer);
    for record in records {
        csv.serialize(record)?;
    }
    csv.flush()?;
    Ok(())
}
