//! The tactile autoencoder's training rows: each bubble's 20 particles' signals
//! `<q_x, q_y, Q_x, Q_y, |Q|>` (paper eq. 4) per frame, with the particle pixels fixed at the
//! episode's first frame, as the tactile_encoder node fixes them.

use std::path::Path;

use msgs::sensor_msgs::{CameraInfo, Image};
use msgs::{cdr, topics};
use rosbag2::Bag;
use tactile::image::{DepthView, FlowView};
use tactile::membrane::{membrane_points, Intrinsics, ParticlePixels};
use tactile::signal::point_signals;

use crate::{bag_error, EpisodeError};

/// Signals of one episode: both bubbles, every flow frame paired with the depth frame of the same
/// stamp (or the nearest within 20 ms).
pub fn tactile_signals(bag: &Path) -> Result<Vec<[f32; 5]>, EpisodeError> {
    let err = bag_error(bag);
    let msgs = Bag::open(bag).and_then(|b| b.messages()).map_err(|e| err(e.to_string()))?;
    let mut rows = Vec::new();
    for b in topics::BUBBLES {
        let (dt, ft, it) = (topics::bubble_depth(b).name.to_string(), topics::bubble_flow(b).name.to_string(), topics::bubble_depth_info(b).name.to_string());
        let depth: Vec<(i64, Image)> =
            msgs.iter().filter(|m| m.topic == dt).map(|m| cdr::decode::<Image>(&m.data).map(|i| (i.header.stamp.as_nanos(), i))).collect::<Result<_, _>>().map_err(|e| err(e.to_string()))?;
        let Some(info) = msgs.iter().find(|m| m.topic == it) else { continue };
        let info: CameraInfo = cdr::decode(&info.data).map_err(|e| err(e.to_string()))?;
        if depth.is_empty() {
            continue;
        }
        let k = Intrinsics::from_camera_info(&info).map_err(|e| err(e.to_string()))?;
        let d0 = DepthView::new(&depth[0].1, &dt).map_err(|e| err(e.to_string()))?;
        let pixels = ParticlePixels::choose(&membrane_points(&d0, &k), 20, d0.width(), d0.height()).map_err(|e| err(e.to_string()))?;
        for m in msgs.iter().filter(|m| m.topic == ft) {
            let flow: Image = cdr::decode(&m.data).map_err(|e| err(e.to_string()))?;
            let t = flow.header.stamp.as_nanos();
            let paired = depth.iter().min_by_key(|(s, _)| (s - t).abs()).is_some_and(|(s, _)| (s - t).abs() <= 20_000_000);
            if !paired {
                continue;
            }
            let f = FlowView::new(&flow, &ft).map_err(|e| err(e.to_string()))?;
            rows.extend(point_signals(&f, &pixels));
        }
    }
    Ok(rows)
}
