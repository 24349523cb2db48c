//! Latency of the state_estimator from an ExecutedAction's arrival to its estimate being ready to
//! publish (the core's step at batch 1, the estimate's cloud and its CDR encoding), with the
//! step's tactile frame already in: the closed loop's case, where the bubbles publish at 30 Hz
//! and a step lasts about 0.1 s. Steps replay a committed bag's episode (the simulator's
//! particles, the tactile encoder's codes) through the committed box-pushing checkpoint.
//!
//! `cargo bench -p state_estimator --bench latency` (release); prints the CPU, the median and
//! the 99th percentile over every step.

use std::path::Path;
use std::time::Instant;

use episodes::{load_episode, EpisodeSource, ParticleSource};
use msgs::builtin_interfaces::Time;
use msgs::geometry_msgs::Vector3;
use msgs::pointcloud::CloudBuilder;
use msgs::robopack_msgs::{ActionStep, ExecutedAction};
use msgs::sensor_msgs::PointCloud2;
use msgs::std_msgs::Header;
use robopack_model::checkpoint;
use state_estimator::config::{StateEstimatorConfig, StepSource, Vision};
use state_estimator::core::{CoreConfig, EstimatorCore};

fn cloud(stamp_ns: i64, points: &[[f32; 3]], ids: (&str, Vec<u32>), codes: Option<&[[f32; 5]]>) -> PointCloud2 {
    let col = |k: usize| points.iter().map(|p| p[k]).collect::<Vec<f32>>();
    let (x, y, z) = (col(0), col(1), col(2));
    let code_cols: Vec<Vec<f32>> = (0..5).map(|k| codes.map_or(Vec::new(), |c| c.iter().map(|v| v[k]).collect())).collect();
    let names: Vec<String> = (0..5).map(|k| format!("z{k}")).collect();
    let mut b = CloudBuilder::new(points.len()).column("x", &x).unwrap().column("y", &y).unwrap().column("z", &z).unwrap().column(ids.0, &ids.1).unwrap();
    if codes.is_some() {
        for (n, c) in names.iter().zip(&code_cols) {
            b = b.column(n, c).unwrap();
        }
    }
    b.build(Header { stamp: Time::from_nanos(stamp_ns), frame_id: "panda_link0".into() })
}

/// The CPU's model name and which of its vector units matter here (AVX2, AVX-512 bf16, AMX).
fn cpu_name() -> String {
    let info = std::fs::read_to_string("/proc/cpuinfo").unwrap_or_default();
    let name = info.lines().find(|l| l.starts_with("model name")).and_then(|l| l.split(':').nth(1)).map_or("unknown CPU", str::trim).to_string();
    let flags: Vec<&str> = info.lines().find(|l| l.starts_with("flags")).map_or(Vec::new(), |l| l.split_whitespace().collect());
    let units: Vec<&str> = ["avx2", "avx512_bf16", "amx_bf16"].into_iter().filter(|u| flags.contains(u)).collect();
    format!("{name} ({})", units.join(", "))
}

fn main() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("../..");
    std::env::set_current_dir(&root).expect("the workspace root");
    tch::set_num_threads(1);
    let stem = Path::new("model/checkpoints/dynamics/box_pushing");
    let (model, meta) = checkpoint::load(stem, tch::Device::Cpu).expect("the committed checkpoint");
    let source = EpisodeSource { tactile_checkpoint: Path::new(&meta.tactile_checkpoint), particles: ParticleSource::of(true), held: None };
    let episode = load_episode(Path::new("bags/box_pushing/box_pushing_box_1_seed0"), &source).expect("the committed bag");
    let params = StateEstimatorConfig { step_source: StepSource::Actions, vision: Vision::StartOnly, ..Default::default() };
    let mut core = EstimatorCore::new(CoreConfig::from_params(&params, meta.config.task), model, &meta).expect("a two-bubble checkpoint");
    let sensors: Vec<u32> = (0..40).map(|i| 1 + (i / 20) as u32).collect();
    let objects: Vec<u32> = vec![1; 20];
    let mut latencies = Vec::new();
    let rounds = 20;
    for round in 0..rounds {
        core.reset();
        let offset = round as i64 * 100_000_000_000;
        let first = &episode.steps[0];
        let t0 = first.stamp_ns + offset;
        core.on_tactile(&cloud(t0, &first.tools, ("sensor", sensors.clone()), Some(&first.codes)), 0).expect("tactile");
        core.on_particles(&cloud(t0, &first.objects, ("object", objects.clone()), None), 0).expect("particles");
        for (k, s) in episode.steps.iter().enumerate().skip(1) {
            let t = s.stamp_ns + offset;
            core.on_tactile(&cloud(t, &s.tools, ("sensor", sensors.clone()), Some(&s.codes)), 0).expect("tactile");
            let step = (round * episode.steps.len() + k) as u32;
            let zero = ActionStep { displacement_m: Vector3 { x: 0.0, y: 0.0, z: 0.0 }, yaw_change_rad: 0.0 };
            let action = ExecutedAction { header: Header { stamp: Time::from_nanos(t), frame_id: "panda_link0".into() }, step, executed: zero, commanded: zero };
            let started = Instant::now();
            let estimates = core.on_action(&action, 0).expect("action");
            let bytes: usize = estimates.iter().map(|e| msgs::cdr::encode(&e.to_msg().expect("estimate")).expect("CDR").len()).sum();
            latencies.push(started.elapsed().as_secs_f64() * 1e3);
            assert!(bytes > 0 && estimates.len() == 1, "one estimate per action");
        }
    }
    latencies.sort_by(f64::total_cmp);
    let at = |q: f64| latencies[((latencies.len() - 1) as f64 * q).round() as usize];
    println!("state_estimator latency, ExecutedAction -> encoded StateEstimate, batch 1, 1 thread, {} steps on {}", latencies.len(), cpu_name());
    println!("  median {:.3} ms   p99 {:.3} ms   max {:.3} ms", at(0.5), at(0.99), at(1.0));
}
