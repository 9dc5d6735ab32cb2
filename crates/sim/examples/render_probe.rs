#![allow(missing_docs, clippy::unwrap_used, clippy::print_stdout)]
use deckland_sim::camera::*;
use deckland_vision::camera::*;
use deckland_vision::target::TargetLayout;
use nalgebra::*;
fn main() {
    let k = PinholeIntrinsics::from_horizontal_fov(640, 480, 90f64.to_radians());
    let model = CameraModel::new(
        k,
        BrownConrady {
            k1: -0.05,
            ..BrownConrady::none()
        },
    )
    .unwrap();
    let texel = std::env::var("TEXEL")
        .map(|v| v.parse().unwrap())
        .unwrap_or(0.005);
    let r = Renderer::new(
        model,
        CameraMount::default(),
        &TargetLayout::paper_default(),
        RenderSettings {
            deck_texel_m: texel,
            ..RenderSettings::default()
        },
    );
    let args: Vec<f64> = std::env::args()
        .skip(1)
        .map(|a| a.parse().unwrap())
        .collect();
    let (h, pitch, north) = (args[0], args[1], args[2]);
    let view = CameraView {
        world_from_body: UnitQuaternion::from_euler_angles(0.0, pitch.to_radians(), 0.3),
        body_position_in_world_m: Vector3::new(north, 0.5, -h),
        deck_position_in_world_m: Vector3::zeros(),
        time_s: 0.0,
    };
    let mut img = image::RgbImage::new(640, 480);
    let t0 = std::time::Instant::now();
    for i in 0..100 {
        r.render_rgb(&[view], i, &mut img);
    }
    println!("render {:?} per frame", t0.elapsed() / 100);
    img.save("/tmp/frame.png").unwrap();
}
