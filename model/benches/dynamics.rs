//! Benchmark of the learned dynamics (a bench binary; `cargo bench -p robopack_model --bench dynamics`).
//!
//! One estimator step (batch 1) and one predictor rollout of 400 action sequences x 20 steps, on
//! this machine's CPU with 2 libtorch threads, with the paper's network (width 150, 3 layers, 3
//! propagation steps, radius 0.15 m), for two scenes:
//! - "ours": box pushing as this project simulates it: 1 box x 20 points + 2 bubbles x 20 = 60 nodes;
//! - "authors' scale": 2 objects + 2 tools x 20 = 80 nodes with 3892 edges (about the 3750 of the
//!   authors' box-pushing scene the issue quotes: 329 s rollout, 31.7 ms estimator step).
//!
//! Weights are random (seeded), the heads' drawn in +-0.01 ([`HEAD_SCALE`]): the objects then
//! move about 12 mm in 20 steps, as a push does, and the graph keeps its edges (with +-0.05,
//! before, they flew 170-430 mm apart and the edge count depended on the draws). Speed does not
//! depend on the weights' values, but it does on the edge count, which is printed.
//! Options: `--quick` (40 x 20, one run), `--runs N` (default 3), `--scene ours|authors`,
//! `--checkpoint STEM` (trained weights and their task's scene instead), `--whole`
//! (also one unchunked rollout), `--chunk N` (paths per rollout chunk, default 50),
//! `--lstm-objects-only` (random-weight networks without the tools' summary in the physics LSTM:
//! the network, and the random draws, of the benchmarks before it), `--system-malloc` (glibc's
//! default mmap/trim thresholds instead of [`robopack_model::alloc::keep_freed_memory`]),
//! `--estimator-only` (the estimator steps, no rollouts),
//! `--unfused` (libtorch ops only, without [`robopack_model::fused`]'s kernels: the form before
//! them; by default a 40-path float32 rollout and the estimator step are also run unfused, to
//! measure what the kernels change),
//! `--edge-blocks LIST` (the float32 rollout's and estimator step's per-edge splits, timed side
//! by side, run after run: `off` layer by layer over all edges, `auto` blocks sized from the L2
//! cache, or a number of edges per block; default `off,auto`; the first is the reference the
//! others' outputs are compared with),
//! `--bfloat16` (also the bfloat16 forms; by default only on CPUs with bfloat16 units).
//! It prints the CPU model, its L2 cache, and libtorch's float32 matrix product rate at width
//! 150 for several row counts, the limit the per-edge products' rate is read against.
//! This machine's speed drifts by up to 2x over minutes (a shared virtual machine), so ratios of
//! timings taken side by side (the estimator steps are interleaved) say more than absolute ones.
//! Interleaved, each variant's weights are evicted from the caches by the others'; the estimator
//! steps are also timed 100 in a row per variant, as a loop of one estimator runs them.
//! The rollout's edge count (mean over its paths and steps) is printed beside the times: with
//! random weights the objects move far, so it depends on the draws, and times of different
//! networks compare per edge.

use std::time::Instant;

use robopack_model::config::{DynamicsConfig, SceneLayout};
use robopack_model::estimator::{sample_physics0, Estimator, TouchStep};
use robopack_model::fused::EdgeBlocks;
use robopack_model::graph::radius_graph;
use robopack_model::predictor::Predictor;
use tch::{nn, Device, Kind, Tensor};

/// Points of `groups` clusters, each 20 points on a `size_m` square at the given centres.
fn cluster(centres: &[(f32, f32)], size_m: f32) -> Vec<f32> {
    centres.iter().flat_map(|&(cx, cy)| (0..20).flat_map(move |i| [cx + size_m * ((i % 5) as f32 / 4.0 - 0.5), cy + size_m * ((i / 5) as f32 / 3.0 - 0.5), 0.03 + 0.002 * (i % 3) as f32])).collect()
}

/// The range of the random heads' weights.
const HEAD_SCALE: f64 = 0.01;

/// The CPU's model name and whether it has bfloat16 units (AVX512-BF16 or AMX-BF16), from
/// `/proc/cpuinfo`.
fn cpu() -> (String, bool) {
    let info = std::fs::read_to_string("/proc/cpuinfo").unwrap_or_default();
    let field = |name: &str| info.lines().find(|l| l.starts_with(name)).and_then(|l| l.split_once(':')).map(|(_, v)| v.trim().to_string());
    let flags = field("flags").unwrap_or_default();
    let bf16 = flags.split_whitespace().any(|f| f == "avx512_bf16" || f == "amx_bf16");
    (field("model name").unwrap_or_else(|| "unknown CPU".into()), bf16)
}

/// libtorch's float32 `[rows, 150] x [150, 150]` product rate (GFLOP/s, best of 5 after a
/// warm-up), on the bench's threads.
fn gemm_rate(rows: i64) -> f64 {
    let a = Tensor::randn([rows, 150], (Kind::Float, Device::Cpu));
    let w = Tensor::randn([150, 150], (Kind::Float, Device::Cpu));
    let reps = (2_000_000 / rows).clamp(3, 200);
    let _ = a.linear(&w, None::<&Tensor>);
    let mut best = f64::INFINITY;
    for _ in 0..5 {
        let t = Instant::now();
        for _ in 0..reps {
            let _ = a.linear(&w, None::<&Tensor>);
        }
        best = best.min(t.elapsed().as_secs_f64() / reps as f64);
    }
    2.0 * 150.0 * 150.0 * rows as f64 / best / 1e9
}

fn blocks_name(b: EdgeBlocks) -> String {
    match b {
        EdgeBlocks::Off => "layer by layer".into(),
        EdgeBlocks::Auto => format!("blocks of {} edges (auto)", robopack_model::fused::block_rows_for(EdgeBlocks::Auto, 150, 4).unwrap_or(0)),
        EdgeBlocks::Rows(r) => format!("blocks of {r} edges"),
    }
}

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let system_malloc = args.iter().any(|a| a == "--system-malloc");
    if !system_malloc {
        robopack_model::alloc::keep_freed_memory();
    }
    println!("allocator: {}", if system_malloc { "glibc defaults (--system-malloc)" } else { "freed memory kept (robopack_model::alloc::keep_freed_memory)" });
    tch::set_num_threads(2);
    tch::manual_seed(0);
    let unfused = args.iter().any(|a| a == "--unfused");
    robopack_model::fused::set_enabled(!unfused);
    println!("per-edge kernels: {}", if unfused { "libtorch ops (--unfused)" } else { "fused (robopack_model::fused)" });
    let (cpu_name, bf16_units) = cpu();
    println!("CPU: {cpu_name}; L2 {} KiB per core; bfloat16 units: {}", robopack_model::fused::l2_cache_bytes() >> 10, if bf16_units { "yes" } else { "no" });
    let bfloat16 = bf16_units || args.iter().any(|a| a == "--bfloat16");
    let blocks: Vec<EdgeBlocks> = args
        .iter()
        .position(|a| a == "--edge-blocks")
        .and_then(|i| args.get(i + 1))
        .map_or("off,auto", |s| s.as_str())
        .split(',')
        .map(|v| match v {
            "off" => EdgeBlocks::Off,
            "auto" => EdgeBlocks::Auto,
            n => EdgeBlocks::Rows(n.parse().unwrap_or_else(|_| panic!("--edge-blocks: {n:?} is not off, auto or a number"))),
        })
        .collect();
    // The setting the other forms run with (`ROBOPACK_EDGE_BLOCK_ROWS`, else auto), restored after
    // each side-by-side comparison.
    let initial_blocks = robopack_model::fused::edge_blocks();
    let rates: Vec<(i64, f64)> = [1024i64, 4096, 16384, 65536, 194_600].iter().map(|&r| (r, gemm_rate(r))).collect();
    let best_gemm = rates.iter().map(|r| r.1).fold(0.0, f64::max);
    println!(
        "float32 matrix product [rows, 150] x [150, 150], 2 threads: {}; best {best_gemm:.0} GFLOP/s",
        rates.iter().map(|(r, g)| format!("{r} rows {g:.0} GFLOP/s")).collect::<Vec<_>>().join(", ")
    );
    let quick = args.iter().any(|a| a == "--quick");
    let whole = args.iter().any(|a| a == "--whole");
    // `--estimator-only`: the estimator steps without the rollouts (seconds instead of minutes).
    let estimator_only = args.iter().any(|a| a == "--estimator-only");
    // `--lstm-objects-only`: the random-weight networks without the tools' summary in the LSTM.
    let objects_only = args.iter().any(|a| a == "--lstm-objects-only");
    let runs: usize = args.iter().position(|a| a == "--runs").and_then(|i| args.get(i + 1)).and_then(|v| v.parse().ok()).unwrap_or(3);
    let only: Option<String> = args.iter().position(|a| a == "--scene").and_then(|i| args.get(i + 1)).cloned();
    // `--checkpoint STEM`: trained weights and their scene instead of the two random-weight scenes,
    // to measure the bfloat16 difference where it matters (the planner runs trained weights).
    // `cargo bench` runs in model/: a relative stem that is not found there is taken from the
    // workspace root, where the README's commands are run.
    let checkpoint: Option<std::path::PathBuf> = args.iter().position(|a| a == "--checkpoint").and_then(|i| args.get(i + 1)).map(|a| {
        let stem = std::path::PathBuf::from(a);
        let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("..").join(&stem);
        let json = |p: &std::path::Path| std::path::PathBuf::from(format!("{}.json", p.display())).is_file();
        if stem.is_relative() && !json(&stem) && json(&root) {
            root
        } else {
            stem
        }
    });
    let mut scenes = vec![
        ("ours (box pushing: 1 box + 2 bubbles)".to_string(), SceneLayout { objects: 1, tools: 2, points: 20 }, vec![(0.45f32, 0.0f32)], 0.12f32),
        ("authors' scale (2 objects + 2 tools)".to_string(), SceneLayout { objects: 2, tools: 2, points: 20 }, vec![(0.45, 0.0), (0.72, 0.03)], 0.12),
    ];
    let mut trained = checkpoint.as_ref().map(|stem| robopack_model::checkpoint::load(stem, Device::Cpu).unwrap_or_else(|e| panic!("--checkpoint {}: {e}", stem.display())));
    if let (Some(stem), Some((_, meta))) = (&checkpoint, &trained) {
        // The objects in a row 10 cm apart in front of the bubbles (one box, or the tray's six).
        let centres = (0..meta.layout.objects).map(|o| (0.50f32, 0.10 * (o as f32 - (meta.layout.objects - 1) as f32 / 2.0))).collect();
        scenes = vec![(format!("trained {} ({} objects + {} tools)", stem.display(), meta.layout.objects, meta.layout.tools), meta.layout, centres, 0.08)];
    }
    let weights = if trained.is_some() { "trained weights" } else { "random weights" };
    for (name, layout, centres, size) in scenes {
        if only.as_deref().is_some_and(|o| !name.starts_with(o)) {
            continue;
        }
        // The trained model is the only scene when given: it is taken, not copied.
        let (vs, cfg, est, mut pred) = match trained.take() {
            Some((model, meta)) => (model.vs, meta.config.model, model.estimator, model.predictor),
            None => {
                let vs = nn::VarStore::new(Device::Cpu);
                let cfg = DynamicsConfig { lstm_tool_input: !objects_only, ..DynamicsConfig::default() };
                let est = Estimator::new(&(vs.root() / "estimator"), &cfg, layout).unwrap();
                let pred = Predictor::new(&(vs.root() / "predictor"), &cfg, layout).unwrap();
                // Untrained heads start at zero (no motion); give them weights so the rollouts
                // move and the bfloat16 comparison means something.
                // In name order: `variables()` is a hash map, whose order changes from run to
                // run, and so would the draws (and the rollout's paths and edge counts).
                tch::no_grad(|| {
                    let mut heads: Vec<(String, Tensor)> = vs.variables().into_iter().filter(|(name, _)| name.contains("head")).collect();
                    heads.sort_by(|a, b| a.0.cmp(&b.0));
                    for (_, mut v) in heads {
                        let _ = v.uniform_(-HEAD_SCALE, HEAD_SCALE);
                    }
                });
                (vs, cfg, est, pred)
            }
        };
        let objects = Tensor::from_slice(&cluster(&centres, size)).view([1, layout.object_nodes(), 3]);
        let tools = Tensor::from_slice(&cluster(&[(0.40, 0.02), (0.40, -0.02)], 0.04)).view([1, layout.tool_nodes(), 3]);
        let edges = radius_graph(&Tensor::cat(&[&objects, &tools], 1), cfg.radius_m).num_edges();
        println!("{name}: {} nodes, {edges} edges per scene", layout.nodes());

        let physics0 = sample_physics0(1, layout.objects, cfg.physics_dim, 0.1, 0, Device::Cpu);
        let state = est.initial_state(&objects, &physics0);
        let codes = Tensor::zeros([1, layout.tool_nodes(), 5], (Kind::Float, Device::Cpu));
        let tools_now = &tools + 0.004;
        // Timed steps of estimators from the same state (ms), after 10 untimed ones (the first
        // calls create libtorch's and oneDNN's kernels for these shapes); `fused: false` runs the
        // step on libtorch ops only. Interleaved (`in_a_row` false): one step of each in turn, 110
        // rounds, so that this machine's drift over minutes (up to 2x) falls on all alike. In a
        // row: each variant's 60 steps in turn, twice, so that its weights stay in the caches, as
        // in a loop of one estimator (and drift shows between the two passes).
        let time_steps = |variants: &[(&Estimator, bool, EdgeBlocks)], in_a_row: bool| -> Vec<Vec<f64>> {
            let schedule: Vec<(usize, usize)> = match in_a_row {
                true => (0..2).flat_map(|_| (0..variants.len()).flat_map(|k| (0..60).map(move |round| (k, round)))).collect(),
                false => (0..110).flat_map(|round| (0..variants.len()).map(move |k| (k, round))).collect(),
            };
            let mut ms = vec![Vec::new(); variants.len()];
            for (k, round) in schedule {
                let (e, fused, bl) = variants[k];
                robopack_model::fused::set_enabled(fused && !unfused);
                robopack_model::fused::set_edge_blocks(bl);
                let t = Instant::now();
                let s = tch::no_grad(|| e.step(&state, &TouchStep { tools_prev: &tools, tools_now: &tools_now, codes_prev: &codes, codes_now: &codes }));
                let _ = s.objects.double_value(&[0, 0, 0]);
                if round >= 10 {
                    ms[k].push(t.elapsed().as_secs_f64() * 1e3);
                }
            }
            robopack_model::fused::set_enabled(!unfused);
            robopack_model::fused::set_edge_blocks(initial_blocks);
            ms
        };

        if !estimator_only {
            let (b, h) = if quick { (40, 20) } else { (400, 20) };
            // B paths of H steps: the tools move 4 mm per step in a direction per path.
            let dirs = Tensor::rand([b, 1, 1, 3], (Kind::Float, Device::Cpu)) - 0.5;
            let steps = Tensor::arange(h + 1, (Kind::Float, Device::Cpu)).view([1, h + 1, 1, 1]) * 0.004;
            let paths = tools.unsqueeze(1) + dirs * steps;
            let chunk: i64 = args.iter().position(|a| a == "--chunk").and_then(|i| args.get(i + 1)).and_then(|v| v.parse().ok()).unwrap_or(50);
            let run_count = if quick { 1 } else { runs };
            // One timed chunked rollout of a predictor (s) and its output.
            let time_rollout = |p: &Predictor| -> (f64, Tensor) {
                let t = Instant::now();
                let out = tch::no_grad(|| p.rollout_in_chunks(&objects, &physics0, &paths, chunk));
                let _ = out.sum(Kind::Float).double_value(&[]);
                (t.elapsed().as_secs_f64(), out)
            };
            // Timed rollouts (s) and the last one's output, with the per-edge split as set now.
            let time_rollouts = |p: &Predictor| -> (Vec<f64>, Tensor) {
                let (seconds, outs): (Vec<f64>, Vec<Tensor>) = (0..run_count).map(|_| time_rollout(p)).unzip();
                (seconds, outs.into_iter().last().expect("at least one run"))
            };
            // The float32 rollout with each per-edge split, in turn within each run.
            let mut split_s: Vec<Vec<f64>> = vec![Vec::new(); blocks.len()];
            let mut split_out: Vec<Option<Tensor>> = (0..blocks.len()).map(|_| None).collect();
            for _ in 0..run_count {
                for (k, &bl) in blocks.iter().enumerate() {
                    robopack_model::fused::set_edge_blocks(bl);
                    let (sec, out) = time_rollout(&pred);
                    split_s[k].push(sec);
                    split_out[k] = Some(out);
                }
            }
            robopack_model::fused::set_edge_blocks(initial_blocks);
            // The first split's float32 output is the reference the other forms are compared with.
            let reference = split_out[0].take().expect("a rollout");
            let roll_s = split_s[0].clone();
            // Edges along the rollout: step s's graph is built from the objects after step s - 1
            // and the tools at s; the last propagation step computes those ending at objects only.
            let (mut edge_steps, mut to_objects) = (0i64, 0i64);
            for s in 0..h {
                let objs = if s == 0 { objects.expand([b, layout.object_nodes(), 3], false) } else { reference.select(1, s - 1) };
                let g = radius_graph(&Tensor::cat(&[objs, paths.select(1, s)], 1), cfg.radius_m);
                edge_steps += g.num_edges();
                to_objects += g.receivers.remainder(layout.nodes()).lt(layout.object_nodes()).sum(Kind::Int64).int64_value(&[]);
            }
            let mean_edges = edge_steps as f64 / (b * h) as f64;
            // The per-edge products' work: the edge encoder's two (one folded), one per full
            // propagation step and the pruned last step's, each [150] x [150, 150].
            let (props, hd) = (cfg.propagation_steps as i64, cfg.hidden_dim);
            let edge_flops = 2.0 * (hd * hd) as f64 * ((2 + props - 1) * edge_steps + to_objects) as f64;
            for (k, &bl) in blocks.iter().enumerate() {
                let med = median(split_s[k].clone());
                let diff = match k {
                    0 => String::new(),
                    _ => {
                        let d = (split_out[k].as_ref().expect("a rollout") - &reference).abs();
                        format!("; {:.1}x the first; positions differ from it by max {:.2e} mm", median(split_s[0].clone()) / med, d.max().double_value(&[]) * 1e3)
                    }
                };
                println!(
                "  predictor rollout {b} x {h} (float32, chunks of {chunk}, {}): median {med:.2} s over {} runs; {mean_edges:.0} edges per scene and step ({:.2} us per scene-step edge); per-edge products at {:.0} GFLOP/s over the whole time ({:.0}% of the best product rate){diff}",
                blocks_name(bl),
                split_s[k].len(),
                med / edge_steps as f64 * 1e6,
                edge_flops / med / 1e9,
                edge_flops / med / 1e9 / best_gemm * 100.0,
            );
            }
            if !unfused {
                // The same rollout on libtorch ops, for the first 40 paths: what the kernels change.
                let n = b.min(40);
                robopack_model::fused::set_enabled(false);
                let t = Instant::now();
                let plain = tch::no_grad(|| pred.rollout_in_chunks(&objects, &physics0, &paths.narrow(0, 0, n), chunk));
                let plain_s = t.elapsed().as_secs_f64();
                robopack_model::fused::set_enabled(true);
                let d = (&plain - reference.narrow(0, 0, n)).abs();
                println!(
                    "  the first {n} paths on libtorch ops (float32): {plain_s:.2} s ({:.1}x the fused time per path); positions differ by max {:.2e} mm, mean {:.2e} mm",
                    plain_s / (median(roll_s.clone()) * n as f64 / b as f64),
                    d.max().double_value(&[]) * 1e3,
                    d.mean(Kind::Float).double_value(&[]) * 1e3
                );
            }

            // The same weights in bfloat16 (AVX512-BF16 / AMX matrix products); positions stay f32.
            let mut vs16 = nn::VarStore::new(Device::Cpu);
            let pred16 = Predictor::new(&(vs16.root() / "predictor"), &cfg, layout).unwrap();
            vs16.copy(&vs).unwrap();
            vs16.bfloat16();
            if whole {
                // One unchunked run, to show what chunking buys.
                let t = Instant::now();
                let all = tch::no_grad(|| pred.rollout(&objects, &physics0, &paths));
                let whole_s = t.elapsed().as_secs_f64();
                assert!(all.allclose(&reference, 1e-4, 1e-6, false), "chunked and whole rollouts differ");
                println!("  predictor rollout {b} x {h} (float32, one batch of {b}): {whole_s:.2} s");
            }
            // A faster form's timings and output against float32's.
            let report = |form: &str, (seconds, out): (Vec<f64>, Tensor)| {
                let diff = (out - &reference).abs();
                println!(
                "  predictor rollout {b} x {h} ({form}, chunks of {chunk}): median {:.2} s ({:.1}x); per-edge products at {:.0} GFLOP/s over the whole time; position difference to float32 over {h} steps: max {:.3} mm, mean {:.4} mm ({weights})",
                median(seconds.clone()),
                median(roll_s.clone()) / median(seconds.clone()),
                edge_flops / median(seconds) / 1e9,
                diff.max().double_value(&[]) * 1e3,
                diff.mean(Kind::Float).double_value(&[]) * 1e3,
            );
            };
            if bfloat16 {
                report("bfloat16", time_rollouts(&pred16));
                // The float32 network with bfloat16 per-edge products only.
                pred.set_edge_products(Some(Kind::BFloat16));
                report("float32, bfloat16 per-edge products", time_rollouts(&pred));
                pred.set_edge_products(None);
            } else {
                println!("  bfloat16 forms: skipped (no bfloat16 units; --bfloat16 runs them)");
            }
            // The motion the rollout predicts, for scale.
            let moved = (&reference.select(1, h - 1) - &objects).norm_scalaropt_dim(2, [-1], false);
            println!("  predicted motion after {h} steps (float32): mean {:.2} mm, max {:.2} mm", moved.mean(Kind::Float).double_value(&[]) * 1e3, moved.max().double_value(&[]) * 1e3);
        }

        // Last, so that its random draws leave the rollout's paths as before: the same estimator
        // step with its graph network in bfloat16; the LSTM and the physics head,
        // which carry the memory from step to step, stay float32 (the network pools its node
        // states in float32 before the LSTM). Compared with float32 along 20 steps of moving
        // tools and non-zero tactile codes.
        let mut vs_e16 = nn::VarStore::new(Device::Cpu);
        let est16 = Estimator::new(&(vs_e16.root() / "estimator"), &cfg, layout).unwrap();
        vs_e16.copy(&vs).unwrap();
        (vs_e16.root() / "estimator" / "net").bfloat16();
        // And a float32 estimator whose per-edge products alone are bfloat16.
        let mut vs_mixed = nn::VarStore::new(Device::Cpu);
        let mut est_mixed = Estimator::new(&(vs_mixed.root() / "estimator"), &cfg, layout).unwrap();
        vs_mixed.copy(&vs).unwrap();
        est_mixed.set_edge_products(Some(Kind::BFloat16));
        // The float32 step with each per-edge split, on libtorch ops, and (with bfloat16 units
        // or --bfloat16) the two bfloat16 forms.
        let mut variants: Vec<(&Estimator, bool, EdgeBlocks)> = blocks.iter().map(|&bl| (&est, true, bl)).collect();
        variants.push((&est, false, EdgeBlocks::Off));
        if bfloat16 {
            variants.extend([(&est16, true, EdgeBlocks::Auto), (&est_mixed, true, EdgeBlocks::Auto)]);
        }
        let names: Vec<String> = blocks
            .iter()
            .map(|&bl| format!("float32, {}", blocks_name(bl)))
            .chain(["float32 on libtorch ops".to_string(), "bfloat16 network".into(), "float32 with bfloat16 per-edge products".into()])
            .collect();
        let steps_ms: Vec<f64> = time_steps(&variants, false).into_iter().map(median).collect();
        let row_ms: Vec<f64> = time_steps(&variants, true).into_iter().map(median).collect();
        let step_ms = steps_ms[0];
        for (k, name) in names.iter().take(variants.len()).enumerate() {
            println!("  estimator step, batch 1 ({name}): median {:.2} ms interleaved ({:.2}x the first), {:.2} ms 100 in a row", steps_ms[k], steps_ms[0] / steps_ms[k], row_ms[k]);
        }
        if !bfloat16 {
            continue;
        }
        let (step16_ms, mixed_ms) = (steps_ms[variants.len() - 2], steps_ms[variants.len() - 1]);
        let touch_codes: Vec<Tensor> = (0..=20).map(|s| (Tensor::rand([1, layout.tool_nodes(), 5], (Kind::Float, Device::Cpu)) - 0.5) * (0.02 * s as f64)).collect();
        let (mut a, mut b16, mut m) = (state.shallow_clone(), state.shallow_clone(), state.shallow_clone());
        tch::no_grad(|| {
            for s in 0..20 {
                let (tp, tn) = (&tools + 0.002 * s as f64, &tools + 0.002 * (s + 1) as f64);
                let touch = TouchStep { tools_prev: &tp, tools_now: &tn, codes_prev: &touch_codes[s], codes_now: &touch_codes[s + 1] };
                a = est.step(&a, &touch);
                b16 = est16.step(&b16, &touch);
                m = est_mixed.step(&m, &touch);
            }
        });
        let dm = (&a.objects - &m.objects).abs();
        let dmxi = (&a.physics - &m.physics).abs().max().double_value(&[]);
        let dp = (&a.objects - &b16.objects).abs();
        let dxi = (&a.physics - &b16.physics).abs().max().double_value(&[]);
        let xi_moved = (&a.physics - &physics0).abs().max().double_value(&[]);
        println!(
            "  estimator step, batch 1, graph network in bfloat16: median {step16_ms:.2} ms ({:.1}x, interleaved with float32); after 20 steps: particles differ by max {:.3} mm, mean {:.4} mm; physics by max {dxi:.4} (its float32 change: max {xi_moved:.4})",
            step_ms / step16_ms,
            dp.max().double_value(&[]) * 1e3,
            dp.mean(Kind::Float).double_value(&[]) * 1e3,
        );
        println!(
            "  estimator step, batch 1, float32 with bfloat16 per-edge products: median {mixed_ms:.2} ms ({:.1}x, interleaved); after 20 steps: particles differ by max {:.3} mm, mean {:.4} mm; physics by max {dmxi:.4}",
            step_ms / mixed_ms,
            dm.max().double_value(&[]) * 1e3,
            dm.mean(Kind::Float).double_value(&[]) * 1e3,
        );
    }
}
