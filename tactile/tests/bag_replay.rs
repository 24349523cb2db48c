//! Replays a committed simulated bag through the tactile core: particles chosen at the first
//! frame stay put while the membrane is at rest, and the signal shows the push.

use std::path::Path;

use msgs::cdr;
use msgs::sensor_msgs::{CameraInfo, Image};
use nalgebra::Isometry3;
use rosbag2::Bag;
use tactile::image::{DepthView, FlowView};
use tactile::membrane::{membrane_points, Intrinsics, ParticlePixels};
use tactile::signal::point_signals;

#[test]
fn particles_hold_still_at_rest_and_the_signal_rises_in_contact() {
    let bag = Path::new(env!("CARGO_MANIFEST_DIR")).join("../bags/box_pushing/box_pushing_box_1_seed0");
    let msgs = Bag::open(&bag).unwrap().messages().unwrap();
    let of = |topic: &str| msgs.iter().filter(|m| m.topic == topic).collect::<Vec<_>>();
    let depth: Vec<Image> = of("/bubble_1/depth/image_rect_raw").iter().map(|m| cdr::decode(&m.data).unwrap()).collect();
    let flow: Vec<Image> = of("/bubble_1/flow").iter().map(|m| cdr::decode(&m.data).unwrap()).collect();
    let info: CameraInfo = cdr::decode(&of("/bubble_1/depth/camera_info")[0].data).unwrap();
    assert!(depth.len() > 100 && depth.len() == flow.len());

    let k = Intrinsics::from_camera_info(&info).unwrap();
    let d0 = DepthView::new(&depth[0], "/bubble_1/depth/image_rect_raw").unwrap();
    let pixels = ParticlePixels::choose(&membrane_points(&d0, &k), 20, d0.width(), d0.height()).unwrap();
    let p0 = pixels.particles(&d0, &k, &Isometry3::identity(), 0.045);
    let p1 = pixels.particles(&DepthView::new(&depth[1], "d").unwrap(), &k, &Isometry3::identity(), 0.045);
    // The first frames come before any push: the membrane, and so every particle, is unchanged.
    assert_eq!(p0, p1);

    let q_norm: Vec<f32> = flow.iter().map(|f| point_signals(&FlowView::new(f, "/bubble_1/flow").unwrap(), &pixels)[0][4]).collect();
    let peak = q_norm.iter().cloned().fold(0.0, f32::max);
    // At rest there is no shear; the push shears the membrane by pixels.
    assert!(q_norm[0] < 1e-3, "{}", q_norm[0]);
    assert!(peak > 1.0, "peak |Q| {peak} px");
    println!("bubble 1: |Q| at rest {:.4} px, peak {peak:.2} px over {} frames", q_norm[0], q_norm.len());
}
