//! The same seed gives the same episode: every message of every topic, byte for byte; another
//! seed gives another episode.

use msgs::builtin_interfaces::Time;
use msgs::topics::Topic;
use msgs::{cdr, RosMessage};
use sim::episode::{Episode, EpisodeConfig, Sink};
use sim::scene::BoxConfig;
use sim::scripted::{run_waypoints, Push, PUSH_APPROACH_M};

#[derive(Default)]
struct Encoded(Vec<(String, i64, Vec<u8>)>);

impl Sink for Encoded {
    fn emit<M: RosMessage>(&mut self, topic: &Topic<M>, stamp: Time, msg: M) {
        self.0.push((topic.name.to_string(), stamp.as_nanos(), cdr::encode(&msg).unwrap()));
    }
}

fn episode(cfg: BoxConfig, seed: u64) -> Encoded {
    let mut ep = Episode::new(EpisodeConfig::box_pushing(cfg, seed));
    let mut out = Encoded::default();
    let yaw = ep.world().box_pose().rotation.euler_angles().2;
    let wps = Push { angle_rad: yaw + 0.3, contact_offset_m: -0.02, length_m: 0.04, approach_m: PUSH_APPROACH_M }.waypoints(&ep.world().box_pose());
    run_waypoints(&mut ep, &wps, 900, &mut out);
    out
}

#[test]
fn same_seed_same_bytes() {
    // Box 4's loose contents make the most chaotic physics of the four.
    let (a, b) = (episode(BoxConfig::Box4, 5), episode(BoxConfig::Box4, 5));
    assert!(a.0.len() > 500, "only {} messages", a.0.len());
    assert_eq!(a.0.len(), b.0.len());
    for (x, y) in a.0.iter().zip(&b.0) {
        assert!(x == y, "{} at {} differs between two runs of seed 5", x.0, x.1);
    }
    let c = episode(BoxConfig::Box4, 6);
    let differing = a.0.iter().zip(&c.0).filter(|(x, y)| x.2 != y.2).count();
    assert!(differing > a.0.len() / 4, "seed 6 should give another episode ({differing} differing messages)");
}
