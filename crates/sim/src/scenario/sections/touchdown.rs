//! `[touchdown]`: when the motors are cut, and the limits of a soft, centred landing.
//!
//! ```toml
//! [touchdown]
//! cut = "contact"              # or "height": the paper's cut at d_cut_m
//! d_cut_m = 0.4                # cut = "height" only
//! contact_arm_height_m = 1.0   # cut = "contact": the land detector (deckland-flight)
//! contact_residual_mps2 = 0.35
//! contact_window_s = 0.1
//! contact_jolt_mps2 = 3.0
//! hard_contact_mps = 2.5       # a first contact faster than this along the deck's normal is hard
//! spool_down_s = 0.0           # at the cut, the autopilot levels the vehicle while its thrust
//!                              # ramps to zero over this long (0: the motors stop at once)
//! ```
//!
//! `cut = "contact"` is the default: the law flies on down until the landing gear meets the
//! deck and the IMU feels it, then the motors stop, as a real multirotor's land detector does.
//! The paper's scenarios cut at 0.4 m instead and drop the rest.

use serde::Deserialize;

use deckland_flight::ContactDetection;

use crate::scenario::error::{ScenarioError, check, invalid};

#[derive(Debug, Clone, Copy, Deserialize, PartialEq, Eq)]
#[serde(rename_all = "kebab-case")]
enum RawCut {
    Height,
    Contact,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub(crate) struct RawTouchdown {
    cut: RawCut,
    d_cut_m: Option<f64>,
    contact_arm_height_m: Option<f64>,
    contact_residual_mps2: Option<f64>,
    contact_window_s: Option<f64>,
    contact_jolt_mps2: Option<f64>,
    hard_contact_mps: f64,
    spool_down_s: f64,
    max_vertical_speed_mps: f64,
    max_horizontal_speed_mps: f64,
    max_lateral_error_m: f64,
}

impl Default for RawTouchdown {
    fn default() -> Self {
        // The paper's cut height (in `deckland-ibvs`); the limits are the acceptance bounds of a
        // soft, centred landing (a 0.1 m/s touch is gentler than a step off a kerb).
        Self {
            cut: RawCut::Contact,
            d_cut_m: None,
            contact_arm_height_m: None,
            contact_residual_mps2: None,
            contact_window_s: None,
            contact_jolt_mps2: None,
            // A 1.5 kg multirotor's legs take a drop from about 0.3 m (2.4 m/s).
            hard_contact_mps: 2.5,
            // The paper's cut: the motors stop at once.
            spool_down_s: 0.0,
            max_vertical_speed_mps: 0.1,
            max_horizontal_speed_mps: 0.1,
            max_lateral_error_m: 0.05,
        }
    }
}

/// Bounds a landing must meet to count as soft and centred.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct TouchdownLimits {
    /// Relative vertical speed at the cut (m/s).
    pub max_vertical_speed_mps: f64,
    /// Relative horizontal speed at the cut (m/s).
    pub max_horizontal_speed_mps: f64,
    /// Horizontal distance from the target centre at the cut (m).
    pub max_lateral_error_m: f64,
}

/// When the motors are cut.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TouchdownSpec {
    /// The cut on contact (`None`: at `d_cut_m`, the paper's).
    pub contact: Option<ContactDetection>,
    /// A first contact faster than this along the deck normal is a hard contact (m/s).
    pub hard_contact_mps: f64,
    /// After the cut, the autopilot holds the vehicle level while the thrust ramps down to zero
    /// over this long (s), as ArduPilot's spool-down to ground idle does (`MOT_SPOOL_TIME`,
    /// 0.5 s by default); 0: the motors stop at once (the rotors spin down with their lag).
    /// A vehicle that touched down leaning into a strong wind then settles onto its feet
    /// instead of falling back off its windward ones.
    pub spool_down_s: f64,
}

/// The cut height (m), below the start height `initial_height_m`, the cut policy and the
/// limits.
pub(crate) fn validate(
    t: &RawTouchdown,
    initial_height_m: f64,
    origin: &str,
) -> Result<(f64, TouchdownSpec, TouchdownLimits), ScenarioError> {
    let contact_keys = [
        ("touchdown.contact_arm_height_m", t.contact_arm_height_m),
        ("touchdown.contact_residual_mps2", t.contact_residual_mps2),
        ("touchdown.contact_window_s", t.contact_window_s),
        ("touchdown.contact_jolt_mps2", t.contact_jolt_mps2),
    ];
    let contact = match t.cut {
        RawCut::Height => {
            if let Some((key, _)) = contact_keys.iter().find(|(_, v)| v.is_some()) {
                return Err(invalid(
                    origin,
                    key,
                    "(set)",
                    "left out unless touchdown.cut = \"contact\"",
                ));
            }
            None
        }
        RawCut::Contact => {
            if t.d_cut_m.is_some() {
                return Err(invalid(
                    origin,
                    "touchdown.d_cut_m",
                    "(set)",
                    "left out unless touchdown.cut = \"height\" (the default cut is on contact)",
                ));
            }
            let d = ContactDetection::default();
            let detection = ContactDetection {
                arm_height_m: t.contact_arm_height_m.unwrap_or(d.arm_height_m),
                residual_mps2: t.contact_residual_mps2.unwrap_or(d.residual_mps2),
                window_s: t.contact_window_s.unwrap_or(d.window_s),
                jolt_mps2: t.contact_jolt_mps2.unwrap_or(d.jolt_mps2),
            };
            detection
                .validate()
                .map_err(|e| crate::scenario::error::out_of_range(origin, e))?;
            Some(detection)
        }
    };
    let d_cut_m = check(
        origin,
        "touchdown.d_cut_m",
        t.d_cut_m.unwrap_or(deckland_ibvs::PAPER_CUT_HEIGHT_M),
        1e-3,
        1e4,
        "positive",
    )?;
    let hard_contact_mps = check(
        origin,
        "touchdown.hard_contact_mps",
        t.hard_contact_mps,
        0.01,
        100.0,
        "[0.01, 100] m/s",
    )?;
    let spool_down_s = check(
        origin,
        "touchdown.spool_down_s",
        t.spool_down_s,
        0.0,
        10.0,
        "[0, 10] s",
    )?;
    if d_cut_m >= initial_height_m {
        return Err(invalid(
            origin,
            "touchdown.d_cut_m",
            d_cut_m,
            format!(
                "must be below the starting height initial.height_m = {}",
                initial_height_m
            ),
        ));
    }
    let limits = TouchdownLimits {
        max_vertical_speed_mps: check(
            origin,
            "touchdown.max_vertical_speed_mps",
            t.max_vertical_speed_mps,
            0.0,
            100.0,
            "[0, 100] m/s",
        )?,
        max_horizontal_speed_mps: check(
            origin,
            "touchdown.max_horizontal_speed_mps",
            t.max_horizontal_speed_mps,
            0.0,
            100.0,
            "[0, 100] m/s",
        )?,
        max_lateral_error_m: check(
            origin,
            "touchdown.max_lateral_error_m",
            t.max_lateral_error_m,
            0.0,
            100.0,
            "[0, 100] m",
        )?,
    };
    Ok((
        d_cut_m,
        TouchdownSpec {
            contact,
            hard_contact_mps,
            spool_down_s,
        },
        limits,
    ))
}
