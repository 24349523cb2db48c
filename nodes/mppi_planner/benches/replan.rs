//! One replan per task, the planner core's `plan` (the time the node spends before publishing),
//! with the committed checkpoints:
//! - box pushing at the paper's settings (400 samples, horizon 20, 2 iterations, gamma 100),
//!   from the estimate at the end of `bags/box_pushing/box_pushing_box_1_seed0` to a goal 4 cm
//!   away; the authors' replan is two iterations of their 400 x 20 rollout, 329 s each on an
//!   Intel CPU with AVX-512 and AMX: about 11 minutes;
//! - dense packing with `config/mppi_planner_dense_packing.yaml` (150 samples, 1 iteration,
//!   horizon 30 of 5 mm), from the start of `bags/dense_packing/dense_packing_rows_2x3_seed1`,
//!   the goal points over the tray; the authors' packing replan took about 26 minutes.
//! Prints the CPU, each run, the median and the ratio against the authors'.
//!
//! `cargo bench -p mppi_planner --bench replan [-- --task box_pushing|dense_packing --runs N
//! --samples B --threads T --chunk C --picture PNG]`; `--picture` (box pushing) draws the last plan from
//! above: the box now, the goal, the predicted box after the push and the push's path.

use std::path::Path;
use std::time::Instant;

use episodes::{load_episode, EpisodeSource, ParticleSource};
use mppi_planner::config::MppiPlannerConfig;
use mppi_planner::core::{PlannerCore, Topics};
use mppi_planner::goal::{box_goal, box_pushing_goal, centroid_xy, dense_packing_goal, long_axis_yaw};
use msgs::builtin_interfaces::Time;
use msgs::geometry_msgs::PoseStamped;
use msgs::pointcloud::CloudBuilder;
use msgs::robopack_msgs::StateEstimate;
use msgs::sensor_msgs::PointCloud2;
use msgs::std_msgs::Header;
use robopack_model::checkpoint;
use robopack_model::estimator::{sample_physics0, EstimatorRun};
use rosbag2::Bag;
use tch::Device;

/// The authors' box-pushing replan: two iterations of a 400 x 20 rollout at 329 s each.
const AUTHORS_BOX_REPLAN_S: f64 = 2.0 * 329.0;
/// The authors' packing replan, about 26 minutes.
const AUTHORS_PACKING_REPLAN_S: f64 = 26.0 * 60.0;

fn cloud(stamp_ns: i64, points: &[[f32; 3]], id: &str, ids: Vec<u32>) -> PointCloud2 {
    let col = |k: usize| points.iter().map(|p| p[k]).collect::<Vec<f32>>();
    let (x, y, z) = (col(0), col(1), col(2));
    let header = Header { stamp: Time::from_nanos(stamp_ns), frame_id: "panda_link0".into() };
    CloudBuilder::new(points.len()).column("x", &x).unwrap().column("y", &y).unwrap().column("z", &z).unwrap().column(id, &ids).unwrap().build(header)
}

fn cpu_name() -> String {
    let info = std::fs::read_to_string("/proc/cpuinfo").unwrap_or_default();
    let name = info.lines().find(|l| l.starts_with("model name")).and_then(|l| l.split(':').nth(1)).map_or("unknown CPU", str::trim).to_string();
    let flags: Vec<&str> = info.lines().find(|l| l.starts_with("flags")).map_or(Vec::new(), |l| l.split_whitespace().collect());
    let units: Vec<&str> = ["avx2", "avx512_bf16", "amx_bf16"].into_iter().filter(|u| flags.contains(u)).collect();
    format!("{name} ({}), {} cores", units.join(", "), std::thread::available_parallelism().map_or(1, |n| n.get()))
}

fn text_arg(name: &str) -> Option<String> {
    let args: Vec<String> = std::env::args().collect();
    args.iter().position(|a| a == name).and_then(|i| args.get(i + 1)).cloned()
}

fn arg(name: &str, default: usize) -> usize {
    let args: Vec<String> = std::env::args().collect();
    args.iter().position(|a| a == name).and_then(|i| args.get(i + 1)).and_then(|v| v.parse().ok()).unwrap_or(default)
}

fn main() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("../..");
    std::env::set_current_dir(&root).expect("the workspace root");
    let packing = text_arg("--task").as_deref() == Some("dense_packing");
    let (runs, threads) = (arg("--runs", 3), arg("--threads", 2));
    tch::set_num_threads(threads as i32);
    let (name, bag, config) = match packing {
        false => ("box_pushing", "bags/box_pushing/box_pushing_box_1_seed0", None),
        true => ("dense_packing", "bags/dense_packing/dense_packing_rows_2x3_seed1", Some("nodes/mppi_planner/config/mppi_planner_dense_packing.yaml")),
    };
    let mut params = match config {
        None => MppiPlannerConfig::default(),
        Some(path) => {
            let yaml: serde_yaml::Value = serde_yaml::from_str(&std::fs::read_to_string(path).expect("the packing config")).expect("YAML");
            serde_yaml::from_value(yaml["mppi_planner"]["ros__parameters"].clone()).expect("the packing parameters")
        }
    };
    params.samples = arg("--samples", params.samples);
    params.threads = threads as i32;
    params.rollout_chunk = arg("--chunk", params.rollout_chunk);
    let stem = Path::new("model/checkpoints/dynamics").join(name);
    let (model, meta) = checkpoint::load(&stem, Device::Cpu).expect("the committed checkpoint");
    let (estimator, _) = checkpoint::load(&stem, Device::Cpu).expect("the committed checkpoint");
    let source = EpisodeSource { tactile_checkpoint: Path::new(&meta.tactile_checkpoint), particles: ParticleSource::of(true), held: None };
    let episode = load_episode(Path::new(bag), &source).expect("the committed bag");
    let poses: Vec<PoseStamped> = Bag::open(Path::new(bag))
        .and_then(|b| b.messages())
        .expect("the committed bag")
        .iter()
        .filter(|m| m.topic == msgs::topics::CURRENT_POSE.name.as_ref())
        .filter_map(|m| msgs::cdr::decode::<PoseStamped>(&m.data).ok())
        .collect();
    let l = meta.layout;
    let physics0 = sample_physics0(1, l.objects, 16, meta.config.model.physics_init_std, 9_000_000, Device::Cpu);
    let first = &episode.steps[0];
    let mut run = EstimatorRun::start(&estimator.estimator, &first.objects, &first.tools, &first.codes, &physics0, false);
    // Box pushing plans from the end of its episode, packing from the tray as packed.
    let at = match packing {
        false => {
            for s in &episode.steps[1..] {
                run.step(&estimator.estimator, &s.tools, &s.codes);
            }
            episode.steps.last().expect("steps")
        }
        true => first,
    };
    let mut core = PlannerCore::new(&params, model, &meta, Topics::default()).expect("the task's checkpoint");
    let nearest = poses.iter().min_by_key(|p| (p.header.stamp.as_nanos() - at.stamp_ns).abs()).expect("poses");
    core.on_pose(nearest).expect("pose");
    core.on_tactile(&cloud(nearest.header.stamp.as_nanos(), &at.tools, "sensor", (0..40).map(|i| 1 + i / 20).collect())).expect("tactile");
    let objects = run.objects();
    let ids: Vec<u32> = (0..objects.len()).map(|i| 1 + (i / 20) as u32).collect();
    let header = Header { stamp: Time::from_nanos(at.stamp_ns), frame_id: "panda_link0".into() };
    let estimate = StateEstimate { header: header.clone(), step: 0, particles: cloud(at.stamp_ns, &objects, "object", ids.clone()), num_objects: l.objects as u32, physics_dim: 16, physics: run.physics() };
    let (goal, target) = match packing {
        false => {
            let [cx, cy] = centroid_xy(&objects);
            let target = box_goal(&objects, None, cx + 0.04, cy, long_axis_yaw(&objects));
            (box_pushing_goal(header, &target, &ids).expect("goal"), target)
        }
        true => {
            let tray = sim::packing::tray_region();
            (dense_packing_goal(header, tray.min.map(f64::from), tray.max.map(f64::from)), Vec::new())
        }
    };
    println!(
        "{name} replan: {} samples x horizon {} x {} iterations, chunks of {}, {threads} libtorch threads, on {}",
        params.samples,
        params.horizon,
        params.iterations,
        params.rollout_chunk,
        cpu_name()
    );
    let mut times = Vec::new();
    let mut last_plan = None;
    for r in 0..runs {
        core.on_estimate(&estimate, 0).expect("estimate");
        core.on_goal(&goal).expect("goal");
        assert!(core.due(0), "a plan is due");
        let started = Instant::now();
        let outcome = core.plan(0, params.steps_to_execute);
        let s = started.elapsed().as_secs_f64();
        match &outcome {
            Ok(out) => println!("  run {r}: {s:.2} s; cost {:.4} (not moving {:.4}); {}", out.plan.cost(), out.plan.do_nothing_cost(), out.plan.summary()),
            Err(e) => println!("  run {r}: {s:.2} s; no plan: {e:?}"),
        }
        times.push(s);
        last_plan = outcome.ok().and_then(|o| o.plan.box_pushing().cloned());
    }
    if let (Some(path), Some(plan)) = (text_arg("--picture"), &last_plan) {
        let xy = |p: &[f32]| [p[0] as f64, p[1] as f64];
        let n = objects.len();
        let predicted_last = &plan.predicted[(plan.steps.len() - 1) * n * 3..];
        let mut pose = plan.start;
        let mut path_points = vec![pose.position];
        for st in &plan.steps {
            pose = pose.after(st);
            path_points.push(pose.position);
        }
        let points: Vec<([f64; 2], usize)> = objects
            .iter()
            .map(|p| (xy(p), 0))
            .chain(target.iter().map(|p| (xy(p), 1)))
            .chain(predicted_last.chunks_exact(3).map(|p| (xy(p), 2)))
            .chain(path_points.iter().map(|p| (xy(p), 3)))
            .collect();
        let classes = ["box now", "goal", "predicted after the push", "push (end effector)"].map(String::from);
        let title = format!("planned push: {:.1} cm -> {:.1} cm predicted from the goal", 100.0 * plan.current_distance, 100.0 * plan.final_distance);
        analysis::plot::scatter_png(Path::new(&path), &title, ["x (m)", "y (m)"], &points, &classes, &[[150, 150, 150], [44, 160, 44], [31, 119, 180], [214, 39, 40]], 640, 560).expect("writing the picture");
        println!("  picture: {path}");
    }
    times.sort_by(f64::total_cmp);
    let median = times[times.len() / 2];
    let authors = if packing { AUTHORS_PACKING_REPLAN_S } else { AUTHORS_BOX_REPLAN_S };
    println!("  median {median:.2} s over {runs} runs; the authors' replan ~{authors:.0} s: {:.0}x", authors / median);
}
