//! The paper's figures for one run, as PNG and SVG, drawn from telemetry records only.
//!
//! Figures (file stems in `plots/`):
//! - `position`: ξ(t) and the target's ξ_T(t) — north, east and height above the sea datum.
//! - `centroid_q`: the centroid feature q = C/d, body axes.
//! - `velocity`: V(t) and V_T(t), world axes.
//! - `flow_w`: the translational optical flow W, body axes, with the desired w_d.
//! - `vertical`: −W_z, the height d(t) and the vehicle's and deck's altitude (the paper's
//!   stochastic-deck figures).
//! - `deck_motion`: the pad's heave (height above the sea datum), the deck's roll and pitch.
//! - `wind`: the air's velocity at the vehicle (mean wind, ship air wake and gusts), world
//!   axes, and the vehicle's airspeed.
//! - `trajectory_3d`: the path relative to the deck, with the landmarks.

use std::path::Path;

use anyhow::{Context, anyhow};
use plotters::coord::{CoordTranslate, Shift};
use plotters::prelude::*;

use deckland_sim::{Scenario, TelemetryRecord};

const FONT: &str = "sans-serif";
const WIDTH: u32 = 1200;
const PANEL_HEIGHT: u32 = 300;
const TARGET: RGBColor = RGBColor(214, 39, 40);
const VEHICLE: RGBColor = RGBColor(31, 119, 180);
const AXIS_COLORS: [RGBColor; 3] = [
    RGBColor(31, 119, 180),
    RGBColor(255, 127, 14),
    RGBColor(44, 160, 44),
];

/// One curve.
struct Series {
    label: String,
    points: Vec<(f64, f64)>,
    color: RGBColor,
    dashed: bool,
}

/// One chart in a figure's column of charts.
struct Panel {
    y_label: String,
    series: Vec<Series>,
}

/// One column of the telemetry.
type Column = fn(&TelemetryRecord) -> f64;

/// A figure: a title and panels sharing the time axis.
struct Figure {
    file_stem: &'static str,
    title: String,
    panels: Vec<Panel>,
}

fn series(
    label: &str,
    records: &[TelemetryRecord],
    color: RGBColor,
    dashed: bool,
    y: impl Fn(&TelemetryRecord) -> f64,
) -> Series {
    Series {
        label: label.to_string(),
        // Undefined values (no measurement yet, or after contact) leave a gap, not a line to NaN.
        points: records
            .iter()
            .map(|r| (r.time_s, y(r)))
            .filter(|p| p.1.is_finite())
            .collect(),
        color,
        dashed,
    }
}

fn constant(label: &str, records: &[TelemetryRecord], value: f64, color: RGBColor) -> Series {
    series(label, records, color, true, |_| value)
}

fn figures(scenario: &Scenario, records: &[TelemetryRecord]) -> Vec<Figure> {
    let w_d = scenario.gains.w_d_per_s;
    let vehicle_vs_target =
        |name: &str,
         unit: &str,
         vehicle: fn(&TelemetryRecord) -> f64,
         target: fn(&TelemetryRecord) -> f64| Panel {
            y_label: format!("{name} ({unit})"),
            series: vec![
                series("vehicle", records, VEHICLE, false, vehicle),
                series("target", records, TARGET, true, target),
            ],
        };
    let three = |label: &str,
                 fx: fn(&TelemetryRecord) -> f64,
                 fy: fn(&TelemetryRecord) -> f64,
                 fz: fn(&TelemetryRecord) -> f64| {
        vec![
            series(&format!("{label}_x"), records, AXIS_COLORS[0], false, fx),
            series(&format!("{label}_y"), records, AXIS_COLORS[1], false, fy),
            series(&format!("{label}_z"), records, AXIS_COLORS[2], false, fz),
        ]
    };
    let mut flow = three("W", |r| r.w_x_per_s, |r| r.w_y_per_s, |r| r.w_z_per_s);
    flow.push(constant("w_d", records, w_d, BLACK));
    // Measured features: each axis against the truth (the paper's figures for results C–E).
    let measured_vs_true = |name: &str, unit: &str, axes: [(Column, Column); 3]| {
        ["x", "y", "z"]
            .iter()
            .zip(axes)
            .zip(AXIS_COLORS)
            .map(|((axis, (measured, truth)), color)| Panel {
                y_label: format!("{name}_{axis}{unit}"),
                series: vec![
                    series("measured", records, color, false, measured),
                    series("true", records, BLACK, true, truth),
                ],
            })
            .collect::<Vec<_>>()
    };
    let measured = !matches!(
        scenario.measurement,
        deckland_sim::MeasurementSpec::Ideal { .. }
    );
    let centroid_panels = if measured {
        measured_vs_true(
            "q",
            "",
            [
                (|r| r.q_x, |r| r.true_q_x),
                (|r| r.q_y, |r| r.true_q_y),
                (|r| r.q_z, |r| r.true_q_z),
            ],
        )
    } else {
        vec![Panel {
            y_label: "q (-)".into(),
            series: three("q", |r| r.q_x, |r| r.q_y, |r| r.q_z),
        }]
    };
    let flow_panels = if measured {
        measured_vs_true(
            "W",
            " (1/s)",
            [
                (|r| r.w_x_per_s, |r| r.true_w_x_per_s),
                (|r| r.w_y_per_s, |r| r.true_w_y_per_s),
                (|r| r.w_z_per_s, |r| r.true_w_z_per_s),
            ],
        )
    } else {
        vec![Panel {
            y_label: "W (1/s)".into(),
            series: flow,
        }]
    };
    let mut height_series = vec![series("height d", records, VEHICLE, false, |r| r.height_m)];
    if scenario.touchdown.contact.is_none() {
        height_series.push(constant("d_cut", records, scenario.d_cut_m, BLACK));
    }
    if measured {
        height_series.push(series("measured d", records, TARGET, true, |r| {
            r.measured_height_m
        }));
    }
    vec![
        Figure {
            file_stem: "position",
            title: format!("{}: position ξ(t) and target ξ_T(t)", scenario.name),
            panels: vec![
                vehicle_vs_target("north", "m", |r| r.north_m, |r| r.deck_north_m),
                vehicle_vs_target("east", "m", |r| r.east_m, |r| r.deck_east_m),
                vehicle_vs_target("height above datum", "m", |r| -r.down_m, |r| -r.deck_down_m),
            ],
        },
        Figure {
            file_stem: "centroid_q",
            title: format!("{}: centroid feature q(t) = C/d (body axes)", scenario.name),
            panels: centroid_panels,
        },
        Figure {
            file_stem: "velocity",
            title: format!(
                "{}: velocity V(t) and target V_T(t) (world NED)",
                scenario.name
            ),
            panels: vec![
                vehicle_vs_target(
                    "north",
                    "m/s",
                    |r| r.velocity_north_mps,
                    |r| r.deck_velocity_north_mps,
                ),
                vehicle_vs_target(
                    "east",
                    "m/s",
                    |r| r.velocity_east_mps,
                    |r| r.deck_velocity_east_mps,
                ),
                vehicle_vs_target(
                    "down",
                    "m/s",
                    |r| r.velocity_down_mps,
                    |r| r.deck_velocity_down_mps,
                ),
            ],
        },
        Figure {
            file_stem: "flow_w",
            title: format!(
                "{}: translational optical flow W(t) = (V − V_T)/d (body axes)",
                scenario.name
            ),
            panels: flow_panels,
        },
        Figure {
            file_stem: "vertical",
            title: format!("{}: vertical flow, height and altitude", scenario.name),
            panels: vec![
                Panel {
                    y_label: "−W_z (1/s)".into(),
                    series: vec![
                        series("−W_z", records, AXIS_COLORS[2], false, |r| -r.w_z_per_s),
                        constant("−w_d", records, -w_d, BLACK),
                    ],
                },
                Panel {
                    y_label: "d (m)".into(),
                    series: height_series,
                },
                vehicle_vs_target(
                    "altitude above datum",
                    "m",
                    |r| -r.down_m,
                    |r| -r.deck_down_m,
                ),
            ],
        },
        Figure {
            file_stem: "deck_motion",
            title: format!(
                "{}: the pad's heave, the deck's roll and pitch",
                scenario.name
            ),
            panels: vec![
                Panel {
                    y_label: "pad heave (m)".into(),
                    series: vec![series("heave", records, TARGET, false, |r| -r.deck_down_m)],
                },
                Panel {
                    y_label: "roll (°)".into(),
                    series: vec![series("roll", records, AXIS_COLORS[0], false, |r| {
                        r.deck_roll_rad.to_degrees()
                    })],
                },
                Panel {
                    y_label: "pitch (°)".into(),
                    series: vec![series("pitch", records, AXIS_COLORS[1], false, |r| {
                        r.deck_pitch_rad.to_degrees()
                    })],
                },
            ],
        },
        Figure {
            file_stem: "wind",
            title: format!(
                "{}: the air at the vehicle (mean, wake and gusts; world NED)",
                scenario.name
            ),
            panels: vec![
                Panel {
                    y_label: "wind (m/s)".into(),
                    series: vec![
                        series("north", records, AXIS_COLORS[0], false, |r| {
                            r.wind_north_mps
                        }),
                        series("east", records, AXIS_COLORS[1], false, |r| r.wind_east_mps),
                        series("down", records, AXIS_COLORS[2], false, |r| r.wind_down_mps),
                    ],
                },
                Panel {
                    y_label: "airspeed (m/s)".into(),
                    series: vec![series("|v − wind|", records, VEHICLE, false, |r| {
                        (r.airspeed_north_mps.powi(2)
                            + r.airspeed_east_mps.powi(2)
                            + r.airspeed_down_mps.powi(2))
                        .sqrt()
                    })],
                },
            ],
        },
    ]
}

fn padded_range(values: impl Iterator<Item = f64>) -> (f64, f64) {
    let (lo, hi) = values
        .filter(|v| v.is_finite())
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), v| {
            (lo.min(v), hi.max(v))
        });
    if !lo.is_finite() {
        return (-1.0, 1.0);
    }
    let span = (hi - lo).max(1e-3 * (1.0 + lo.abs().max(hi.abs())));
    (lo - 0.08 * span, hi + 0.08 * span)
}

type DrawResult<DB> = Result<(), DrawingAreaErrorKind<<DB as DrawingBackend>::ErrorType>>;

fn draw_figure<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    figure: &Figure,
) -> DrawResult<DB> {
    root.fill(&WHITE)?;
    let root = root.titled(&figure.title, (FONT, 24))?;
    let areas = root.split_evenly((figure.panels.len(), 1));
    for (area, panel) in areas.iter().zip(&figure.panels) {
        let points = || panel.series.iter().flat_map(|s| s.points.iter());
        let (x0, x1) = padded_range(points().map(|p| p.0));
        let (y0, y1) = padded_range(points().map(|p| p.1));
        let mut chart = ChartBuilder::on(area)
            .margin(8)
            .margin_right(20)
            .x_label_area_size(40)
            .y_label_area_size(70)
            .build_cartesian_2d(x0.max(0.0)..x1, y0..y1)?;
        chart
            .configure_mesh()
            .x_desc("time (s)")
            .y_desc(panel.y_label.as_str())
            .label_style((FONT, 15))
            .axis_desc_style((FONT, 16))
            .light_line_style(RGBColor(238, 238, 238))
            .max_light_lines(4)
            .draw()?;
        for s in &panel.series {
            let style = ShapeStyle::from(&s.color).stroke_width(2);
            let color = s.color;
            let legend = move |(x, y): (i32, i32)| {
                PathElement::new(vec![(x, y), (x + 24, y)], color.stroke_width(2))
            };
            if s.dashed {
                chart
                    .draw_series(DashedLineSeries::new(s.points.iter().copied(), 8, 6, style))?
                    .label(s.label.as_str())
                    .legend(legend);
            } else {
                chart
                    .draw_series(LineSeries::new(s.points.iter().copied(), style))?
                    .label(s.label.as_str())
                    .legend(legend);
            }
        }
        draw_legend(&mut chart)?;
    }
    root.present()
}

/// The legend every figure uses: upper right, on a translucent white box.
fn draw_legend<'a, DB: DrawingBackend + 'a, CT: CoordTranslate>(
    chart: &mut ChartContext<'a, DB, CT>,
) -> DrawResult<DB> {
    chart
        .configure_series_labels()
        .position(SeriesLabelPosition::UpperRight)
        .background_style(WHITE.mix(0.85))
        .border_style(RGBColor(160, 160, 160))
        .label_font((FONT, 15))
        .draw()
}

/// Path relative to the target centre, in (east, height, north) for plotters' y-up 3-D axes.
fn draw_trajectory_3d<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    scenario: &Scenario,
    records: &[TelemetryRecord],
) -> DrawResult<DB> {
    root.fill(&WHITE)?;
    let path: Vec<(f64, f64, f64)> = records
        .iter()
        .map(|r| {
            // Into the deck frame: x toward the bow, y to starboard.
            let (north, east) = (r.north_m - r.deck_north_m, r.east_m - r.deck_east_m);
            let (sin, cos) = r.deck_yaw_rad.sin_cos();
            (
                -sin * north + cos * east,
                r.height_m,
                cos * north + sin * east,
            )
        })
        .collect();
    let landmarks: Vec<(f64, f64, f64)> = scenario
        .target
        .landmarks_in_deck_m()
        .iter()
        .map(|l| (l.y, 0.0, l.x))
        .collect();
    let all = || path.iter().chain(landmarks.iter());
    let (e0, e1) = padded_range(all().map(|p| p.0));
    let (h0, h1) = padded_range(all().map(|p| p.1));
    let (n0, n1) = padded_range(all().map(|p| p.2));
    let mut chart = ChartBuilder::on(root)
        .caption(
            format!(
                "{}: trajectory relative to the deck (x starboard, y height d, z bow; m)",
                scenario.name
            ),
            (FONT, 22),
        )
        .margin(20)
        .build_cartesian_3d(e0..e1, h0.min(0.0)..h1, n0..n1)?;
    chart.with_projection(|mut p| {
        p.pitch = 0.45;
        p.yaw = 0.7;
        p.scale = 0.85;
        p.into_matrix()
    });
    chart
        .configure_axes()
        .label_style((FONT, 14))
        .light_grid_style(RGBColor(230, 230, 230))
        .max_light_lines(3)
        .draw()?;
    chart
        .draw_series(LineSeries::new(
            path.iter().copied(),
            VEHICLE.stroke_width(2),
        ))?
        .label("vehicle")
        .legend(|(x, y)| PathElement::new(vec![(x, y), (x + 24, y)], VEHICLE.stroke_width(2)));
    chart
        .draw_series(
            landmarks
                .iter()
                .map(|&p| Cross::new(p, 7, TARGET.stroke_width(2))),
        )?
        .label("landmarks")
        .legend(|(x, y)| Cross::new((x + 12, y), 6, TARGET.stroke_width(2)));
    chart
        .draw_series(std::iter::once(TriangleMarker::new(
            (0.0, 0.0, 0.0),
            8,
            TARGET.filled(),
        )))?
        .label("target centre")
        .legend(|(x, y)| TriangleMarker::new((x + 12, y), 6, TARGET.filled()));
    if let Some(start) = path.first() {
        chart.draw_series(std::iter::once(Circle::new(*start, 5, VEHICLE.filled())))?;
    }
    draw_legend(&mut chart)?;
    root.present()
}

fn register_font() -> anyhow::Result<()> {
    static FONT_BYTES: &[u8] = include_bytes!("../assets/DejaVuSans.ttf");
    plotters::style::register_font(FONT, FontStyle::Normal, FONT_BYTES)
        .map_err(|_| anyhow!("the bundled font is not a valid TTF"))
}

/// Renders with `draw` to `<dir>/<stem>.png` and `<dir>/<stem>.svg`.
fn write_both(
    dir: &Path,
    stem: &str,
    size: (u32, u32),
    draw_png: impl Fn(&DrawingArea<BitMapBackend<'_>, Shift>) -> anyhow::Result<()> + Sync,
    draw_svg: impl Fn(&DrawingArea<SVGBackend<'_>, Shift>) -> anyhow::Result<()> + Sync,
) -> anyhow::Result<()> {
    // The two files are drawn on rayon's threads side by side.
    let (png, svg) = rayon::join(
        || write_png(dir, stem, size, &draw_png),
        || write_svg(dir, stem, size, &draw_svg),
    );
    png.and(svg)
}

fn write_png(
    dir: &Path,
    stem: &str,
    size: (u32, u32),
    draw_png: impl Fn(&DrawingArea<BitMapBackend<'_>, Shift>) -> anyhow::Result<()>,
) -> anyhow::Result<()> {
    let png_path = dir.join(format!("{stem}.png"));
    let mut pixels = vec![0u8; (size.0 * size.1 * 3) as usize];
    {
        let root = BitMapBackend::with_buffer(&mut pixels, size).into_drawing_area();
        draw_png(&root).with_context(|| format!("drawing {}", png_path.display()))?;
    }
    image::save_buffer(
        &png_path,
        &pixels,
        size.0,
        size.1,
        image::ExtendedColorType::Rgb8,
    )
    .with_context(|| format!("cannot write {}", png_path.display()))
}

fn write_svg(
    dir: &Path,
    stem: &str,
    size: (u32, u32),
    draw_svg: impl Fn(&DrawingArea<SVGBackend<'_>, Shift>) -> anyhow::Result<()>,
) -> anyhow::Result<()> {
    let svg_path = dir.join(format!("{stem}.svg"));
    let mut svg = String::new();
    {
        let root = SVGBackend::with_string(&mut svg, size).into_drawing_area();
        draw_svg(&root).with_context(|| format!("drawing {}", svg_path.display()))?;
    }
    std::fs::write(&svg_path, svg).with_context(|| format!("cannot write {}", svg_path.display()))
}

fn plot_error(e: impl std::fmt::Display) -> anyhow::Error {
    anyhow!("{e}")
}

/// Writes every figure for a run into `plot_dir`.
pub fn write_all(
    plot_dir: &Path,
    scenario: &Scenario,
    records: &[TelemetryRecord],
) -> anyhow::Result<()> {
    use rayon::prelude::*;
    register_font()?;
    // Each figure is its own files: they are drawn on rayon's threads, in any order.
    let figures = figures(scenario, records);
    let (panels, trajectory) = rayon::join(
        || {
            figures.par_iter().try_for_each(|figure| {
                let size = (WIDTH, 60 + PANEL_HEIGHT * figure.panels.len() as u32);
                write_both(
                    plot_dir,
                    figure.file_stem,
                    size,
                    |root| draw_figure(root, figure).map_err(plot_error),
                    |root| draw_figure(root, figure).map_err(plot_error),
                )
            })
        },
        || {
            write_both(
                plot_dir,
                "trajectory_3d",
                (1000, 900),
                |root| draw_trajectory_3d(root, scenario, records).map_err(plot_error),
                |root| draw_trajectory_3d(root, scenario, records).map_err(plot_error),
            )
        },
    );
    panels.and(trajectory)
}
