//! `robopack sim snapshot`: pictures of what the simulated sensors see in the middle of a push.

use std::path::Path;

use sim::episode::{Episode, EpisodeConfig, Scenario, Sink};
use sim::picture::{depth_to_rgb, flow_to_rgb, upscale, write_rgb_png};
use sim::scripted::{run_waypoints, PackingPush, Push};

use crate::CliError;

/// Discards messages: the snapshot renders on demand; `sim push-response` only reads the world.
pub(crate) struct Discard;
impl Sink for Discard {
    fn emit<M: msgs::RosMessage>(&mut self, _: &msgs::topics::Topic<M>, _: msgs::builtin_interfaces::Time, _: M) {}
}

/// Runs a push in `task`/`scenario` with `seed` (box pushing: into the box's short face;
/// dense packing: into the middle object of the front row), stops 60% into it, and writes
/// `cam_<i>_color.png`, `cam_0_depth.png`, `cam_0_masks.png`, `bubble_<j>_flow.png` and
/// `bubble_<j>_depth.png` into `out`. Returns the files written.
pub fn snapshot(task: &str, scenario: &str, seed: u64, out: &Path) -> Result<Vec<String>, CliError> {
    let scenario = Scenario::parse(task, scenario).map_err(CliError::Usage)?;
    std::fs::create_dir_all(out).map_err(|e| CliError::Usage(format!("{}: {e}", out.display())))?;
    let mut ep = Episode::new(EpisodeConfig::new(scenario, seed));
    let wps = match scenario {
        Scenario::BoxPushing(_) => {
            let b = ep.world().box_pose();
            Push { angle_rad: b.rotation.euler_angles().2, contact_offset_m: 0.03, length_m: 0.10, approach_m: sim::scripted::PUSH_APPROACH_M }.waypoints(&b)
        }
        Scenario::DensePacking => {
            let c = ep.world().object_pose(1).translation;
            PackingPush { object_centre: [c.x, c.y], object_half_x: 0.037, lateral_offset_m: 0.0, length_m: 0.03 }.waypoints()
        }
    };
    run_waypoints(&mut ep, &wps[..2], 2400, &mut Discard);
    ep.command(wps[2]);
    let travel = (wps[2].position - wps[1].position).norm();
    while (ep.world().ee_pose().translation.vector - wps[1].position).norm() < 0.6 * travel {
        ep.step(&mut Discard);
    }
    let mut written = Vec::new();
    let mut save = |name: String, w: u32, h: u32, rgb: &[u8]| -> Result<(), CliError> {
        let p = out.join(&name);
        write_rgb_png(&p, w, h, rgb).map_err(|e| CliError::Runtime(anyhow::anyhow!("{}: {e}", p.display())))?;
        written.push(p.display().to_string());
        Ok(())
    };
    let scene = ep.scene();
    for (i, cam) in ep.config().cameras.iter().enumerate() {
        let f = cam.render(&scene);
        let (w, h) = (cam.pinhole.width, cam.pinhole.height);
        save(format!("cam_{i}_color.png"), w, h, &f.rgb)?;
        if i == 0 {
            save("cam_0_depth.png".into(), w, h, &depth_to_rgb(&f.depth_mm, 500, 1200))?;
            let masks: Vec<u8> = f.labels.iter().flat_map(|&l| if l == 0 { [0, 0, 0] } else { [255, 200, 0] }).collect();
            save("cam_0_masks.png".into(), w, h, &masks)?;
        }
    }
    let m = ep.config().bubble.pinhole;
    for (j, r) in ep.bubble_readings().iter().enumerate() {
        let (_, max) = r.flow_stats();
        let k = 4;
        save(format!("bubble_{}_flow.png", j + 1), m.width * k, m.height * k, &upscale(&flow_to_rgb(&r.flow_px, max.max(1.0)), m.width, m.height, k))?;
        let near = r.depth_mm.iter().copied().min().unwrap_or(0);
        save(format!("bubble_{}_depth.png", j + 1), m.width * k, m.height * k, &upscale(&depth_to_rgb(&r.depth_mm, near, near + 12), m.width, m.height, k))?;
        eprintln!("bubble {}: peak flow {max:.2} px, force {:?}", j + 1, &r.force);
    }
    Ok(written)
}
