//! A test peer built like every node (`run_node`, parameters, remapping, `/rosout`):
//!
//! - `dds_probe publish --ros-args -p times:=N -p rate_hz:=HZ`: publishes the fixture PointCloud2
//!   and StateEstimate;
//! - `dds_probe receive --ros-args -p timeout_s:=S`: receives both, checks every value against the
//!   fixture, logs what it got (stderr and `/rosout`) and prints it; exit status 0 only on a match;
//! - `dds_probe clock --ros-args -p use_sim_time:=true`: waits for `/clock` and prints the node's time.

use std::process::ExitCode;
use std::time::Duration;

use anyhow::{anyhow, bail, Context};
use msgs::topics;
use node_runtime::{run_node, NodeConfig, RosNode};
use robopack_tests::Fixture;
use serde::Deserialize;

#[derive(Debug, Deserialize)]
#[serde(default, deny_unknown_fields)]
struct ProbeConfig {
    times: usize,
    rate_hz: f64,
    timeout_s: f64,
}

impl Default for ProbeConfig {
    fn default() -> Self {
        ProbeConfig { times: 40, rate_hz: 10.0, timeout_s: 30.0 }
    }
}

impl NodeConfig for ProbeConfig {
    fn validate(&self) -> Result<(), String> {
        if !(self.rate_hz.is_finite() && self.rate_hz > 0.0) {
            return Err(format!("rate_hz must be a positive number, got {}", self.rate_hz));
        }
        if !(self.timeout_s.is_finite() && self.timeout_s > 0.0) {
            return Err(format!("timeout_s must be a positive number, got {}", self.timeout_s));
        }
        Ok(())
    }
}

async fn publish(mut node: RosNode, c: ProbeConfig) -> anyhow::Result<()> {
    let f = Fixture::standard();
    let particles = node.publisher(&topics::PARTICLES)?;
    let estimates = node.publisher(&topics::STATE_ESTIMATE)?;
    let mut tick = tokio::time::interval(Duration::from_secs_f64(1.0 / c.rate_hz));
    for _ in 0..c.times {
        tick.tick().await;
        particles.async_publish(f.particles()).await.map_err(|e| anyhow!("{e:?}"))?;
        estimates.async_publish(f.estimate()).await.map_err(|e| anyhow!("{e:?}"))?;
    }
    tokio::time::sleep(Duration::from_millis(500)).await;
    Ok(())
}

async fn receive(mut node: RosNode, c: ProbeConfig) -> anyhow::Result<()> {
    let f = Fixture::standard();
    let particles = node.subscription(&topics::PARTICLES)?;
    let estimates = node.subscription(&topics::STATE_ESTIMATE)?;
    let both = async {
        let (cloud, _) = particles.async_take().await.map_err(|e| anyhow!("particles: {e:?}"))?;
        let (est, _) = estimates.async_take().await.map_err(|e| anyhow!("estimate: {e:?}"))?;
        anyhow::Ok((cloud, est))
    };
    let (cloud, est) = tokio::time::timeout(Duration::from_secs_f64(c.timeout_s), both)
        .await
        .context("nothing received before the timeout")??;
    if let Err(e) = f.check_particles(&cloud) {
        bail!("/robopack/particles differs from the fixture: {e}");
    }
    if let Err(e) = f.check_estimate(&est) {
        bail!("/robopack/state_estimate differs from the fixture: {e}");
    }
    let summary = format!(
        "received particles: {} points, fields {:?}; received state estimate: step {}, {} physics values",
        cloud.len(),
        cloud.field_names(),
        est.step,
        est.physics.len()
    );
    tracing::info!("{summary}");
    println!("{summary}");
    // Keep the node up a moment so that /rosout readers get the record.
    tokio::time::sleep(Duration::from_millis(1500)).await;
    Ok(())
}

async fn clock(node: RosNode, c: ProbeConfig) -> anyhow::Result<()> {
    let deadline = tokio::time::Instant::now() + Duration::from_secs_f64(c.timeout_s);
    while node.now().as_nanos() == 0 {
        if tokio::time::Instant::now() > deadline {
            bail!("no /clock message within {} s", c.timeout_s);
        }
        tokio::time::sleep(Duration::from_millis(20)).await;
    }
    let t = node.now();
    println!("sim time: {}.{:09}", t.sec, t.nanosec);
    Ok(())
}

fn main() -> ExitCode {
    run_node("dds_probe", |node, config: ProbeConfig, args| async move {
        match args.first().map(String::as_str) {
            Some("publish") => publish(node, config).await,
            Some("receive") => receive(node, config).await,
            Some("clock") => clock(node, config).await,
            other => Err(anyhow!("mode must be publish, receive or clock, got {other:?}")),
        }
    })
}
