//! Camera frames of a simulated run: the renderer a scenario describes, and the views along its
//! trajectory (interpolated between telemetry records, spread over the exposure for motion
//! blur).

use nalgebra::{Vector2, Vector3};

use deckland_core::GRAVITY_MPS2;

use deckland_vehicle::EulerZyx;

use super::effects::{CameraEffects, SunGlint, ViewTrack, interpolate_views};
use super::render::{CameraView, RenderSettings, Renderer, SeaSurface};
use crate::records::TelemetryRecord;
use crate::scenario::{DeckSpec, Scenario};

/// The camera effects a scenario asks for.
pub fn scenario_effects(scenario: &Scenario) -> CameraEffects {
    CameraEffects {
        exposure_s: scenario.render.exposure_s,
        readout_s: scenario.camera.readout_s,
        // The sea's slopes grow with the wind (Cox–Munk's wind is at 12.5 m; ours at 20 ft,
        // near enough for the glint's spread).
        glint: scenario.render.glint.map(|g| {
            let wind_mps = scenario
                .wind
                .as_ref()
                .map_or(0.0, |w| w.mean.speed_at_20_ft_mps);
            SunGlint::new(g.sun_elevation_deg, g.sun_azimuth_deg, wind_mps, g.strength)
        }),
    }
}

/// The renderer for a scenario's camera, target and render settings.
pub fn scenario_renderer(scenario: &Scenario) -> Renderer {
    let mut settings = RenderSettings {
        deck_texel_m: scenario.render.deck_texel_m,
        seed: scenario.seed,
        brightness_gain: scenario.render.brightness_gain,
        noise_std: scenario.render.noise_std,
        effects: scenario_effects(scenario),
        ..RenderSettings::default()
    };
    if let DeckSpec::Ship(ship) = &scenario.deck {
        // The water at the ship's mean waterline; its texture runs with the dominant waves at
        // their deep-water phase speed g/ω_p, toward where they go.
        let speed_mps = GRAVITY_MPS2 / ship.spectrum.peak_frequency_radps();
        let toward_rad = ship.waves_from_rad + std::f64::consts::PI;
        settings.sea = SeaSurface::Level {
            down_m: ship.position_in_world_m.z,
        };
        settings.sea_drift_mps = Vector2::new(toward_rad.cos(), toward_rad.sin()) * speed_mps;
    }
    Renderer::new(
        scenario.camera.model,
        scenario.camera.mount,
        &scenario.target,
        settings,
    )
}

fn record_view(r: &TelemetryRecord) -> CameraView {
    CameraView {
        world_from_body: EulerZyx {
            roll_rad: r.roll_rad,
            pitch_rad: r.pitch_rad,
            yaw_rad: r.yaw_rad,
        }
        .world_from_body(),
        body_position_in_world_m: Vector3::new(r.north_m, r.east_m, r.down_m),
        deck_position_in_world_m: Vector3::new(r.deck_north_m, r.deck_east_m, r.deck_down_m),
        world_from_deck: EulerZyx {
            roll_rad: r.deck_roll_rad,
            pitch_rad: r.deck_pitch_rad,
            yaw_rad: r.deck_yaw_rad,
        }
        .world_from_body(),
        time_s: r.time_s,
    }
}

/// The view at `time_s`, interpolated between the records around it (positions linearly,
/// attitudes by slerp); `None` outside the records' time span.
pub fn view_at(records: &[TelemetryRecord], time_s: f64) -> Option<CameraView> {
    let first = records.first()?;
    let last = records.last()?;
    if time_s < first.time_s - 1e-9 || time_s > last.time_s + 1e-9 {
        return None;
    }
    let after = records
        .partition_point(|r| r.time_s < time_s)
        .min(records.len() - 1);
    let before = after.saturating_sub(1);
    let (a, b) = (record_view(&records[before]), record_view(&records[after]));
    let span = b.time_s - a.time_s;
    if span <= 0.0 {
        return Some(b);
    }
    let s = ((time_s - a.time_s) / span).clamp(0.0, 1.0);
    Some(interpolate_views(&a, &b, s, time_s))
}

/// The views of the records from `from_s` to `to_s` (and one either side), as a track for a
/// frame whose rows or exposure span that time (the first or last record beyond the records'
/// span); `None` without records.
pub fn record_track(records: &[TelemetryRecord], from_s: f64, to_s: f64) -> Option<ViewTrack> {
    let first = records
        .partition_point(|r| r.time_s < from_s)
        .saturating_sub(1);
    let last = records.partition_point(|r| r.time_s <= to_s);
    let views: Vec<CameraView> = records[first..(last + 1).min(records.len())]
        .iter()
        .map(record_view)
        .collect();
    (!views.is_empty()).then(|| ViewTrack::new(views))
}
