//! Real-time factor of the simulated world with every sensor rendered and every message encoded
//! as the node would (CDR), and the bytes produced per minute of interaction (the bag size).
//!
//! `cargo bench -p sim --bench realtime` (release). Prints the median of 3 runs of 20 s of
//! simulated pushing per box configuration.

use std::time::Instant;

use msgs::builtin_interfaces::Time;
use msgs::topics::Topic;
use msgs::{cdr, RosMessage};
use sim::episode::{Episode, EpisodeConfig, Scenario, Sink};
use sim::rng::Rng;
use sim::scene::BoxConfig;
use sim::scripted::{run_waypoints, PackingPush, Push, PUSH_APPROACH_M};

#[derive(Default)]
struct Bytes(u64);

impl Sink for Bytes {
    fn emit<M: RosMessage>(&mut self, _topic: &Topic<M>, _stamp: Time, msg: M) {
        self.0 += cdr::encode(&msg).map(|b| b.len() as u64).unwrap_or(0);
    }
}

/// Random pushes until `sim_seconds` of simulated time have passed; returns (wall s, sim s, bytes).
fn run(scenario: Scenario, seed: u64, sim_seconds: f64) -> (f64, f64, u64) {
    let mut ep = Episode::new(EpisodeConfig::new(scenario, seed));
    let mut rng = Rng::new(seed + 100);
    let mut sink = Bytes::default();
    let t0 = ep.time_ns();
    let start = Instant::now();
    while ((ep.time_ns() - t0) as f64) * 1e-9 < sim_seconds {
        let waypoints = match scenario {
            Scenario::BoxPushing(_) => {
                let b = ep.world().box_pose();
                Push { angle_rad: b.rotation.euler_angles().2 + rng.range(-0.8, 0.8), contact_offset_m: rng.range(-0.04, 0.04), length_m: rng.range(0.02, 0.06), approach_m: PUSH_APPROACH_M }.waypoints(&b)
            }
            Scenario::DensePacking => {
                let c = ep.world().object_pose((rng.next_u64() % 3) as usize).translation;
                PackingPush { object_centre: [c.x, c.y], object_half_x: 0.037, lateral_offset_m: rng.range(-0.02, 0.02), length_m: rng.range(0.01, 0.04) }.waypoints()
            }
        };
        run_waypoints(&mut ep, &waypoints, 1200, &mut sink);
    }
    (start.elapsed().as_secs_f64(), ((ep.time_ns() - t0) as f64) * 1e-9, sink.0)
}

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(|a, b| a.total_cmp(b));
    v[v.len() / 2]
}

fn main() {
    println!("all sensors (4 x 320x240 RGB-D + masks at 10 Hz, 2 bubbles at 30 Hz), CDR-encoded:");
    for cfg in [Scenario::BoxPushing(BoxConfig::Box1), Scenario::BoxPushing(BoxConfig::Box4), Scenario::DensePacking] {
        let runs: Vec<(f64, f64, u64)> = (0..3).map(|i| run(cfg, 40 + i, 20.0)).collect();
        let rtf = median(runs.iter().map(|r| r.1 / r.0).collect());
        let mb_per_min = median(runs.iter().map(|r| r.2 as f64 / r.1 * 60.0 / 1e6).collect());
        println!("  {cfg:?}: real-time factor median {rtf:.2} (sim s per wall s, {} runs of 20 s), {mb_per_min:.0} MB of messages per minute (uncompressed)", runs.len());
    }
}
