//! One typed record per outer-loop tick, and its CSV form.
//!
//! Columns are SI with the unit in the name. Positions and velocities are world NED; the deck's
//! attitude is ZYX Euler angles of `world_from_deck` and its angular velocity is in world axes;
//! `q_*` and `w_*` are the measured features in body axes; `true_w_*` is the exact flow, for
//! comparison once the features come from images; `wind_*` is the air's velocity at the vehicle
//! and `airspeed_*` the vehicle's velocity through it (world NED). Values are written in Rust's shortest
//! round-trip form, so the same run always gives the same bytes.

use std::io::Write;

use nalgebra::Vector3;
use serde::Serialize;

use deckland_ibvs::VisualMeasurement;
use deckland_vehicle::{AttitudeThrustSetpoint, BodyWrench, zyx_euler};

use crate::truth::TruthSnapshot;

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
    /// Deck roll φ (rad), ZYX Euler angles of `world_from_deck`.
    pub deck_roll_rad: f64,
    /// Deck pitch θ (rad).
    pub deck_pitch_rad: f64,
    /// Deck yaw ψ (rad): the ship's heading.
    pub deck_yaw_rad: f64,
    /// Deck velocity, north (m/s).
    pub deck_velocity_north_mps: f64,
    /// Deck velocity, east (m/s).
    pub deck_velocity_east_mps: f64,
    /// Deck velocity, down (m/s).
    pub deck_velocity_down_mps: f64,
    /// Deck angular velocity about north (rad/s).
    pub deck_rate_north_radps: f64,
    /// Deck angular velocity about east (rad/s).
    pub deck_rate_east_radps: f64,
    /// Deck angular velocity about down (rad/s).
    pub deck_rate_down_radps: f64,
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
    /// The air's velocity at the vehicle, north (m/s): mean wind, ship air wake and gusts.
    pub wind_north_mps: f64,
    /// The air's velocity at the vehicle, east (m/s).
    pub wind_east_mps: f64,
    /// The air's velocity at the vehicle, down (m/s).
    pub wind_down_mps: f64,
    /// The vehicle's velocity through the air, north (m/s).
    pub airspeed_north_mps: f64,
    /// The vehicle's velocity through the air, east (m/s).
    pub airspeed_east_mps: f64,
    /// The vehicle's velocity through the air, down (m/s).
    pub airspeed_down_mps: f64,
    /// True from the tick the motors are cut.
    pub motors_cut: bool,
    /// The flight's phase: `hover`, `track`, `land`, `target-lost` or `aborted`.
    pub phase: &'static str,
}

impl TelemetryRecord {
    /// The record of one tick: the truth, the features the stack used and their true values,
    /// the autopilot's references and the rotors' output.
    #[allow(
        clippy::too_many_arguments,
        reason = "one record gathers the whole loop's state"
    )]
    pub(crate) fn new(
        truth: &TruthSnapshot,
        measured: &VisualMeasurement,
        true_features: &VisualMeasurement,
        setpoint: &AttitudeThrustSetpoint,
        accel_setpoint: &Vector3<f64>,
        wrench: BodyWrench,
        motors_cut: bool,
        phase: &'static str,
    ) -> Self {
        let body = &truth.body;
        let euler = zyx_euler(&body.world_from_body);
        let deck_euler = zyx_euler(&truth.deck.world_from_deck);
        let deck_rate = &truth.deck.angular_velocity_in_world_radps;
        let height = truth.height_m();
        let air_relative = body.velocity_in_world_mps - truth.wind_in_world_mps;
        let true_w = if height > 0.0 {
            body.world_from_body
                .inverse_transform_vector(&truth.relative_velocity_in_world_mps())
                / height
        } else {
            Vector3::repeat(f64::NAN)
        };
        Self {
            time_s: truth.time_ns as f64 / 1e9,
            north_m: body.position_in_world_m.x,
            east_m: body.position_in_world_m.y,
            down_m: body.position_in_world_m.z,
            velocity_north_mps: body.velocity_in_world_mps.x,
            velocity_east_mps: body.velocity_in_world_mps.y,
            velocity_down_mps: body.velocity_in_world_mps.z,
            roll_rad: euler.roll_rad,
            pitch_rad: euler.pitch_rad,
            yaw_rad: euler.yaw_rad,
            rate_p_radps: body.angular_velocity_in_body_radps.x,
            rate_q_radps: body.angular_velocity_in_body_radps.y,
            rate_r_radps: body.angular_velocity_in_body_radps.z,
            deck_north_m: truth.deck.position_in_world_m.x,
            deck_east_m: truth.deck.position_in_world_m.y,
            deck_down_m: truth.deck.position_in_world_m.z,
            deck_roll_rad: deck_euler.roll_rad,
            deck_pitch_rad: deck_euler.pitch_rad,
            deck_yaw_rad: deck_euler.yaw_rad,
            deck_velocity_north_mps: truth.deck.velocity_in_world_mps.x,
            deck_velocity_east_mps: truth.deck.velocity_in_world_mps.y,
            deck_velocity_down_mps: truth.deck.velocity_in_world_mps.z,
            deck_rate_north_radps: deck_rate.x,
            deck_rate_east_radps: deck_rate.y,
            deck_rate_down_radps: deck_rate.z,
            height_m: height,
            q_x: measured.centroid_q.x,
            q_y: measured.centroid_q.y,
            q_z: measured.centroid_q.z,
            true_q_x: true_features.centroid_q.x,
            true_q_y: true_features.centroid_q.y,
            true_q_z: true_features.centroid_q.z,
            measured_height_m: measured.height_m.unwrap_or(f64::NAN),
            w_x_per_s: measured.flow_w_per_s.x,
            w_y_per_s: measured.flow_w_per_s.y,
            w_z_per_s: measured.flow_w_per_s.z,
            true_w_x_per_s: true_w.x,
            true_w_y_per_s: true_w.y,
            true_w_z_per_s: true_w.z,
            accel_setpoint_north_mps2: accel_setpoint.x,
            accel_setpoint_east_mps2: accel_setpoint.y,
            accel_setpoint_down_mps2: accel_setpoint.z,
            thrust_setpoint_n: setpoint.thrust_n,
            roll_setpoint_rad: setpoint.attitude.angles().roll_rad,
            pitch_setpoint_rad: setpoint.attitude.angles().pitch_rad,
            thrust_n: wrench.thrust_n,
            wind_north_mps: truth.wind_in_world_mps.x,
            wind_east_mps: truth.wind_in_world_mps.y,
            wind_down_mps: truth.wind_in_world_mps.z,
            airspeed_north_mps: air_relative.x,
            airspeed_east_mps: air_relative.y,
            airspeed_down_mps: air_relative.z,
            motors_cut,
            phase,
        }
    }
}

/// Writes `records` as CSV with a header row.
pub fn write_trajectory_csv<W: Write>(
    records: &[TelemetryRecord],
    writer: W,
) -> Result<(), csv::Error> {
    write_csv(records, writer)
}

/// Any one-row-per-record table as CSV with a header row.
fn write_csv<R: Serialize, W: Write>(records: &[R], writer: W) -> Result<(), csv::Error> {
    let mut csv = csv::Writer::from_writer(writer);
    for record in records {
        csv.serialize(record)?;
    }
    csv.flush()?;
    Ok(())
}

/// What the law at sea's estimators said at one tick, beside the truth they estimate: written
/// as `estimates.csv` for runs that fly it. Frames: world NED, down positive.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct EstimateRecord {
    /// Simulation time (s).
    pub time_s: f64,
    /// Where the descent stands: `approach`, `waiting` or `final`.
    pub descent: &'static str,
    /// The observer's disturbance per unit mass, north (m/s²).
    pub disturbance_north_mps2: f64,
    /// East (m/s²).
    pub disturbance_east_mps2: f64,
    /// Down (m/s²).
    pub disturbance_down_mps2: f64,
    /// The true external acceleration over the last tick (drag, wind, the disturbance force:
    /// the acceleration less the rotors' thrust and gravity), north (m/s²).
    pub true_disturbance_north_mps2: f64,
    /// East (m/s²).
    pub true_disturbance_east_mps2: f64,
    /// Down (m/s²).
    pub true_disturbance_down_mps2: f64,
    /// The deck's estimated depth (m; NaN without an estimate).
    pub deck_down_m: f64,
    /// Its estimated vertical velocity (m/s).
    pub deck_velocity_down_mps: f64,
    /// Its estimated vertical acceleration (m/s²).
    pub deck_acceleration_down_mps2: f64,
    /// The true deck's vertical acceleration (m/s²).
    pub true_deck_acceleration_down_mps2: f64,
    /// The deck's depth one second ahead as predicted now (m; NaN while the model cannot).
    pub deck_predicted_1s_down_m: f64,
    /// The estimated significant heave amplitude (m; NaN until estimated).
    pub heave_amplitude_m: f64,
}

/// Writes `records` as CSV with a header row.
pub fn write_estimates_csv<W: Write>(
    records: &[EstimateRecord],
    writer: W,
) -> Result<(), csv::Error> {
    write_csv(records, writer)
}
