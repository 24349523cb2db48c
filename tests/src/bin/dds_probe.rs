//! A test peer: publishes the fixture PointCloud2 and StateEstimate over DDS, or receives them and
//! checks every value against the fixture. Exit status 0 only when everything matched.
//!
//! `dds_probe publish [--times N] [--rate HZ]` and `dds_probe receive [--timeout-s S]`;
//! the domain comes from ROS_DOMAIN_ID as for any node.

use std::time::Duration;

use anyhow::{bail, Context};
use clap::{Parser, Subcommand};
use msgs::topics;
use node_runtime::{RosArgs, RosNode};
use robopack_tests::Fixture;

#[derive(Parser)]
struct Cli {
    #[command(subcommand)]
    mode: Mode,
}

#[derive(Subcommand)]
enum Mode {
    Publish {
        #[arg(long, default_value_t = 40)]
        times: usize,
        #[arg(long, default_value_t = 10.0)]
        rate: f64,
    },
    Receive {
        #[arg(long, default_value_t = 30.0)]
        timeout_s: f64,
    },
}

async fn publish(times: usize, rate: f64) -> anyhow::Result<()> {
    let mut node = RosNode::new("dds_probe_publisher", &RosArgs::default())?;
    let f = Fixture::standard();
    let particles = node.publisher(&topics::PARTICLES)?;
    let estimates = node.publisher(&topics::STATE_ESTIMATE)?;
    let mut tick = tokio::time::interval(Duration::from_secs_f64(1.0 / rate));
    for _ in 0..times {
        tick.tick().await;
        particles.async_publish(f.particles()).await.map_err(|e| anyhow::anyhow!("{e:?}"))?;
        estimates.async_publish(f.estimate()).await.map_err(|e| anyhow::anyhow!("{e:?}"))?;
    }
    tokio::time::sleep(Duration::from_millis(500)).await;
    Ok(())
}

async fn receive(timeout: Duration) -> anyhow::Result<()> {
    let mut node = RosNode::new("dds_probe_receiver", &RosArgs::default())?;
    let f = Fixture::standard();
    let particles = node.subscription(&topics::PARTICLES)?;
    let estimates = node.subscription(&topics::STATE_ESTIMATE)?;
    let both = async {
        let (cloud, _) = particles.async_take().await.map_err(|e| anyhow::anyhow!("particles: {e:?}"))?;
        let (est, _) = estimates.async_take().await.map_err(|e| anyhow::anyhow!("estimate: {e:?}"))?;
        anyhow::Ok((cloud, est))
    };
    let (cloud, est) = tokio::time::timeout(timeout, both).await.context("nothing received before the timeout")??;
    if let Err(e) = f.check_particles(&cloud) {
        bail!("/robopack/particles differs from the fixture: {e}");
    }
    if let Err(e) = f.check_estimate(&est) {
        bail!("/robopack/state_estimate differs from the fixture: {e}");
    }
    println!("received particles: {} points, fields {:?}", cloud.len(), cloud.field_names());
    println!("received state estimate: step {}, {} physics values", est.step, est.physics.len());
    Ok(())
}

#[tokio::main(flavor = "multi_thread", worker_threads = 2)]
async fn main() -> anyhow::Result<()> {
    node_runtime::logging::init(Some("warn"));
    match Cli::parse().mode {
        Mode::Publish { times, rate } => publish(times, rate).await,
        Mode::Receive { timeout_s } => receive(Duration::from_secs_f64(timeout_s)).await,
    }
}
