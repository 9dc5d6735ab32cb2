//! The synthetic deck camera: what the vehicle's camera sees, and the exact ground truth of
//! every frame.
//!
//! The scene is the deck plane (the target painted on a procedural texture), the sea around it
//! (its own texture, drifting with the waves: in the deck's plane for the paper's heaving
//! platform, or at sea level with a ship's deck a freeboard above it), and sky above the
//! horizon. Rendering casts one
//! ray per pixel: the rays are worked out once per camera (lens distortion included, so a frame
//! matches its calibration), rotated into the world for each frame and intersected with the
//! deck plane. Textures are mip-mapped and sampled trilinearly with a level of detail from each
//! pixel's footprint on the plane, so distant texture is filtered, not aliased.
//!
//! Frames: world NED, body FRD, camera OpenCV; the deck frame is the target's (origin at its
//! centre, x toward the bow, turned by the ship's heading). Views carry the vehicle's pose and the
//! deck's position and heading.

mod effects;
mod frames;
mod noise;
mod render;
mod texture;
mod truth;

pub use effects::{
    AutoExposure, CameraEffects, SunGlint, ViewTrack, interpolate_views, mean_level,
};
pub use frames::{record_track, scenario_effects, scenario_renderer, view_at};
pub use render::{CameraView, RenderSettings, Renderer, SeaSurface};
pub use texture::{Addressing, MipTexture};
pub use truth::{
    FrameTruth, ViewRates, deck_point_at_pixel, frame_truth, pixel_velocity, project_deck_point,
};
