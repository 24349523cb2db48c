//! The DDS shell: `/robopack/particles`, `/robopack/tactile` and `/robopack/action` in,
//! `/robopack/state_estimate` out, `~/reset` (std_srvs/Trigger), a pairing tick and a status line.

use std::collections::VecDeque;
use std::path::Path;
use std::time::{Duration, Instant};

use futures::StreamExt;
use msgs::robopack_msgs::StateEstimate;
use msgs::std_srvs::Trigger_Response;
use msgs::topics;
use node_runtime::ros2_client::dds::Publisher;
use node_runtime::RosNode;
use robopack_model::checkpoint;

use crate::config::StateEstimatorConfig;
use crate::core::{CoreConfig, Estimate, EstimatorCore, InputError, Notice, SkipReason, Topics};

/// How many latencies the status line's percentiles are taken over.
const LATENCIES_KEPT: usize = 1000;

/// The first ten, then every power of two: a stream of bad messages is logged, not flooded.
fn worth_logging(count: u64) -> bool {
    count <= 10 || count.is_power_of_two()
}

pub async fn run(mut node: RosNode, config: StateEstimatorConfig, _args: Vec<String>) -> anyhow::Result<()> {
    tch::set_num_threads(config.torch_threads);
    let device = robopack_model::device::parse_device(&config.device)?;
    let (model, meta) = checkpoint::load(Path::new(&config.checkpoint), device).map_err(|e| anyhow::anyhow!("parameter 'checkpoint' ({}): {e}", config.checkpoint))?;
    let mut core_cfg = CoreConfig::from_params(&config, meta.config.task);
    core_cfg.topics = Topics { particles: node.resolve(&topics::PARTICLES)?, tactile: node.resolve(&topics::TACTILE)?, action: node.resolve(&topics::ACTION)? };
    let topic_names = core_cfg.topics.clone();
    let estimate_name = node.resolve(&topics::STATE_ESTIMATE)?;
    let mut core = EstimatorCore::new(core_cfg.clone(), model, &meta).map_err(|e| anyhow::anyhow!("parameter 'checkpoint': {e}"))?;

    let publisher = node.publisher(&topics::STATE_ESTIMATE)?;
    let reset = node.trigger_server("~/reset")?;
    let particles_sub = node.subscription(&topics::PARTICLES)?;
    let tactile_sub = node.subscription(&topics::TACTILE)?;
    let action_sub = node.subscription(&topics::ACTION)?;
    let mut particles = Box::pin(particles_sub.async_stream());
    let mut tactile = Box::pin(tactile_sub.async_stream());
    let mut actions = Box::pin(action_sub.async_stream());
    let clock = node.clock();
    let now = || clock.now().as_nanos();
    let mut tick = tokio::time::interval(Duration::from_millis(20));
    tick.set_missed_tick_behavior(tokio::time::MissedTickBehavior::Delay);
    let mut status = tokio::time::interval(Duration::from_secs_f64(if config.status_period_s > 0.0 { config.status_period_s } else { 3600.0 }));
    status.tick().await;
    let (mut undecodable, mut publish_failures) = (0u64, 0u64);
    // Wall time from a message's arrival to its estimates being published (ms), for the status line.
    let mut latencies: VecDeque<f64> = VecDeque::new();
    let l = core.layout();
    tracing::info!(checkpoint = %config.checkpoint, task = ?meta.config.task, objects = l.objects, points = l.points, step_source = ?core_cfg.step_source,
        vision = ?core_cfg.vision, particles = %topic_names.particles, tactile = %topic_names.tactile, action = %topic_names.action, estimate = %estimate_name,
        "estimating object states; waiting for the first tracked frame");

    loop {
        // When the message that produced the estimates arrived (None for the tick's).
        let mut arrived: Option<Instant> = None;
        let result: Option<Result<Vec<Estimate>, InputError>> = tokio::select! {
            m = particles.next() => match m {
                Some(Ok((cloud, _))) => { arrived = Some(Instant::now()); Some(core.on_particles(&cloud, now())) }
                Some(Err(e)) => { undecodable += 1; tracing::warn!(topic = %topic_names.particles, undecodable, "undecodable message: {e:?}"); None }
                None => anyhow::bail!("the {} subscription ended", topic_names.particles),
            },
            m = tactile.next() => match m {
                Some(Ok((cloud, _))) => { arrived = Some(Instant::now()); Some(core.on_tactile(&cloud, now())) }
                Some(Err(e)) => { undecodable += 1; tracing::warn!(topic = %topic_names.tactile, undecodable, "undecodable message: {e:?}"); None }
                None => anyhow::bail!("the {} subscription ended", topic_names.tactile),
            },
            m = actions.next() => match m {
                Some(Ok((action, _))) => { arrived = Some(Instant::now()); Some(core.on_action(&action, now())) }
                Some(Err(e)) => { undecodable += 1; tracing::warn!(topic = %topic_names.action, undecodable, "undecodable message: {e:?}"); None }
                None => anyhow::bail!("the {} subscription ended", topic_names.action),
            },
            _ = tick.tick() => Some(Ok(core.tick(now()))),
            req = reset.async_receive_request() => {
                match req {
                    Ok((id, _)) => {
                        core.reset();
                        tracing::info!("~/reset: estimate and memory cleared; the next tracked frame starts again");
                        let resp = Trigger_Response { success: true, message: "estimate and memory cleared; waiting for the next tracked frame".into() };
                        if let Err(e) = reset.send_response(id, resp) {
                            tracing::warn!("~/reset response not sent: {e:?}");
                        }
                    }
                    Err(e) => tracing::warn!("bad ~/reset request: {e:?}"),
                }
                None
            }
            _ = status.tick() => {
                let s = &core.stats;
                let (p50, p99) = percentiles(&latencies);
                tracing::info!(running = core.is_running(), starts = s.starts, steps = s.steps, estimates = s.estimates, observations_taken = s.observations_taken,
                    observations_ignored = s.observations_ignored, skew_mean_ms = s.mean_skew_ms(), skew_max_ms = s.skew_max_ns as f64 / 1e6,
                    skipped_no_tactile = s.skipped_no_tactile, skipped_partial_tactile = s.skipped_partial_tactile, dropped_not_started = s.dropped_not_started,
                    dropped_overflow = s.dropped_overflow, action_gaps = s.action_gaps, rejected = s.rejected(), undecodable, publish_failures,
                    latency_p50_ms = p50, latency_p99_ms = p99, "status");
                None
            }
        };
        match result {
            Some(Ok(estimates)) => {
                for e in &estimates {
                    publish(&publisher, e, &estimate_name, &mut publish_failures);
                }
                if let (Some(t), false) = (arrived, estimates.is_empty()) {
                    if latencies.len() == LATENCIES_KEPT {
                        latencies.pop_front();
                    }
                    latencies.push_back(t.elapsed().as_secs_f64() * 1e3);
                }
            }
            Some(Err(e)) if worth_logging(core.stats.rejected()) => {
                tracing::warn!(topic = %e.topic, rejected = core.stats.rejected(), "message ignored: {}", e.reason);
            }
            Some(Err(_)) => {}
            None => {}
        }
        for n in core.take_notices() {
            log_notice(&n);
        }
    }
}

/// The median and 99th percentile of `values` (0 when empty).
pub fn percentiles(values: &VecDeque<f64>) -> (f64, f64) {
    if values.is_empty() {
        return (0.0, 0.0);
    }
    let mut v: Vec<f64> = values.iter().copied().collect();
    v.sort_by(f64::total_cmp);
    let at = |q: f64| v[((v.len() - 1) as f64 * q).round() as usize];
    (at(0.5), at(0.99))
}

fn publish(publisher: &Publisher<StateEstimate>, e: &Estimate, topic: &str, failures: &mut u64) {
    match e.to_msg() {
        Ok(msg) => {
            if let Err(err) = publisher.publish(msg) {
                *failures += 1;
                tracing::warn!(topic, failures = *failures, "publish failed: {err:?}");
            }
            tracing::debug!(step = e.step, kind = ?e.kind, "estimate published");
        }
        Err(err) => {
            *failures += 1;
            tracing::error!(topic, failures = *failures, "estimate not built: {err}");
        }
    }
}

fn log_notice(n: &Notice) {
    match n {
        Notice::Started { stamp_ns, step } => tracing::info!(stamp_s = *stamp_ns as f64 / 1e9, step, "started from a tracked frame"),
        Notice::Skipped { what, stamp_ns, reason } => {
            let why = match reason {
                SkipReason::NoTactile { skew_ns: Some(s) } if *s > 1_000_000_000 => {
                    format!("the nearest tactile frame is {:.1} s away: do the nodes share a clock? (in the simulated world every node needs use_sim_time:=true)", *s as f64 / 1e9)
                }
                SkipReason::NoTactile { skew_ns: Some(s) } => format!("the nearest tactile frame is {:.1} ms away", *s as f64 / 1e6),
                SkipReason::NoTactile { skew_ns: None } => "no tactile frame".to_string(),
                SkipReason::PartialTactile => "the nearest tactile frame has one bubble only".to_string(),
            };
            tracing::warn!(stamp_s = *stamp_ns as f64 / 1e9, "{what} skipped: {why}")
        }
        Notice::NotStarted { step } => tracing::warn!(step, "action step {step} dropped: no tracked frame has started the estimate yet"),
        Notice::Gap { after, to } => tracing::warn!(after, to, "action steps {}..{} never arrived", after + 1, to - 1),
        Notice::Overflow => tracing::warn!("too many steps waiting for tactile frames: the oldest was dropped"),
    }
}
