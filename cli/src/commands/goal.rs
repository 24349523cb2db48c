//! `robopack goal`: publishes a latched `/robopack/goal` for mppi_planner. Box pushing: the
//! current box particles (the state estimate's, or with `--sim` the simulator's ground truth)
//! moved rigidly to `--box-pose X,Y,YAW_DEG`; dense packing: `--region XMIN,YMIN,XMAX,YMAX`.

use std::time::Duration;

use clap::Args;
use futures::StreamExt;
use mppi_planner::goal::{box_goal, box_pushing_goal, centroid_xy, dense_packing_goal, long_axis_yaw};
use msgs::robopack_msgs::StateEstimate;
use msgs::sensor_msgs::PointCloud2;
use msgs::std_msgs::Header;
use msgs::tf2_msgs::TFMessage;
use msgs::topics;
use nalgebra::{Isometry3, Vector3};
use node_runtime::{RosArgs, RosNode};
use robopack_model::task::Task;

use crate::commands::topic::{cli_node, seconds};
use crate::CliError;

#[derive(Args)]
pub struct GoalArgs {
    /// box_pushing or dense_packing.
    #[arg(long, value_enum)]
    pub task: Task,
    /// Box pushing: the box's goal pose in the base frame, `X,Y,YAW_DEG` (metres, degrees; the
    /// yaw of its long side).
    #[arg(long, value_name = "X,Y,YAW_DEG", allow_hyphen_values = true)]
    pub box_pose: Option<String>,
    /// Dense packing: the free region to make, `XMIN,YMIN,XMAX,YMAX` (metres, base frame).
    #[arg(long, value_name = "XMIN,YMIN,XMAX,YMAX", allow_hyphen_values = true)]
    pub region: Option<String>,
    /// Box pushing: take the box's particles and pose from the simulator's ground truth
    /// (/sim/particles, /sim/object_poses) instead of the state estimate.
    #[arg(long)]
    pub sim: bool,
    /// How long to wait for the current particles, seconds.
    #[arg(long, default_value_t = 10.0)]
    pub wait_s: f64,
    /// Keep the latched goal up for this long, then exit (default: until stopped).
    #[arg(long)]
    pub duration_s: Option<f64>,
    /// The base frame the goal is given in.
    #[arg(long, default_value = "panda_link0")]
    pub frame_id: String,
}

/// `A,B,...` as exactly `n` finite numbers.
fn numbers(flag: &str, text: &str, n: usize) -> Result<Vec<f64>, CliError> {
    let v: Vec<f64> = text.split(',').map(|s| s.trim().parse::<f64>()).collect::<Result<_, _>>().map_err(|_| CliError::Usage(format!("--{flag} '{text}': {n} comma-separated numbers expected")))?;
    if v.len() != n || !v.iter().all(|x| x.is_finite()) {
        return Err(CliError::Usage(format!("--{flag} '{text}': {n} comma-separated finite numbers expected")));
    }
    Ok(v)
}

pub async fn run(a: GoalArgs, ros: &RosArgs) -> Result<(), CliError> {
    let wait = seconds("wait-s", a.wait_s)?;
    let duration = a.duration_s.map(|s| seconds("duration-s", s)).transpose()?;
    let mut node = cli_node(ros)?;
    let header = |node: &RosNode| Header { stamp: node.now(), frame_id: a.frame_id.clone() };
    let goal = match a.task {
        Task::BoxPushing => {
            if a.region.is_some() {
                return Err(CliError::Usage("--region is for dense packing; box pushing takes --box-pose".into()));
            }
            let pose = a.box_pose.as_deref().ok_or_else(|| CliError::Usage("box pushing needs --box-pose X,Y,YAW_DEG".into()))?;
            let v = numbers("box-pose", pose, 3)?;
            let (points, ids, yaw) = match a.sim {
                true => from_sim(&mut node, wait).await?,
                false => from_estimate(&mut node, wait).await?,
            };
            let target = box_goal(&points, yaw, v[0] as f32, v[1] as f32, (v[2] as f32).to_radians());
            let [cx, cy] = centroid_xy(&points);
            println!(
                "box at ({cx:.3}, {cy:.3}) m, yaw {:.1} deg ({}); goal ({:.3}, {:.3}) m, yaw {:.1} deg",
                yaw.unwrap_or_else(|| long_axis_yaw(&points)).to_degrees(),
                if yaw.is_some() { "the simulator's pose" } else { "its particles' long axis" },
                v[0],
                v[1],
                v[2]
            );
            box_pushing_goal(header(&node), &target, &ids).map_err(|e| CliError::Runtime(e.into()))?
        }
        Task::DensePacking => {
            if a.box_pose.is_some() || a.sim {
                return Err(CliError::Usage("--box-pose and --sim are for box pushing; dense packing takes --region".into()));
            }
            let r = a.region.as_deref().ok_or_else(|| CliError::Usage("dense packing needs --region XMIN,YMIN,XMAX,YMAX".into()))?;
            let v = numbers("region", r, 4)?;
            if !(v[0] < v[2] && v[1] < v[3]) {
                return Err(CliError::Usage(format!("--region '{r}': XMIN < XMAX and YMIN < YMAX expected")));
            }
            println!("free region x {:.3}..{:.3} m, y {:.3}..{:.3} m", v[0], v[2], v[1], v[3]);
            // The region spans the table's height range: it is a footprint.
            dense_packing_goal(header(&node), [v[0], v[1], 0.0], [v[2], v[3], 0.5])
        }
    };
    let publisher = node.publisher(&topics::GOAL)?;
    publisher.async_publish(goal).await.map_err(|e| CliError::Runtime(anyhow::anyhow!("publishing on {}: {e:?}", topics::GOAL.name)))?;
    println!("goal published on {} (latched: late subscribers get it while this runs)", topics::GOAL.name);
    match duration {
        Some(d) => tokio::time::sleep(d).await,
        None => std::future::pending::<()>().await,
    }
    Ok(())
}

/// Object 1's particles (object-major clouds) and their ids.
fn object_one(cloud: &PointCloud2, topic: &str) -> Result<(Vec<[f32; 3]>, Vec<u32>), CliError> {
    let xyz = cloud.read_xyz().map_err(|e| CliError::Runtime(anyhow::anyhow!("{topic}: {e}")))?;
    let ids = cloud.read_column::<u32>("object").map_err(|e| CliError::Runtime(anyhow::anyhow!("{topic}: {e}")))?;
    let points: Vec<[f32; 3]> = xyz.iter().zip(&ids).filter(|(_, &i)| i == 1).map(|(p, _)| *p).collect();
    if points.is_empty() || points.len() != xyz.len() {
        return Err(CliError::Runtime(anyhow::anyhow!("{topic}: {} points of object 1 among {}; box pushing has one object", points.len(), xyz.len())));
    }
    Ok((points.clone(), vec![1; points.len()]))
}

async fn from_estimate(node: &mut RosNode, wait: Duration) -> Result<(Vec<[f32; 3]>, Vec<u32>, Option<f32>), CliError> {
    let sub = node.subscription(&topics::STATE_ESTIMATE)?;
    let mut stream = Box::pin(sub.async_stream());
    let e: StateEstimate = match tokio::time::timeout(wait, stream.next()).await {
        Ok(Some(Ok((e, _)))) => e,
        Ok(Some(Err(e))) => return Err(CliError::Runtime(anyhow::anyhow!("{}: undecodable: {e:?}", topics::STATE_ESTIMATE.name))),
        _ => {
            return Err(CliError::Runtime(anyhow::anyhow!(
                "no estimate on {} within {:.1} s: is state_estimator running? (--sim takes the simulator's)",
                topics::STATE_ESTIMATE.name,
                wait.as_secs_f64()
            )))
        }
    };
    let (points, ids) = object_one(&e.particles, &topics::STATE_ESTIMATE.name)?;
    Ok((points, ids, None))
}

async fn from_sim(node: &mut RosNode, wait: Duration) -> Result<(Vec<[f32; 3]>, Vec<u32>, Option<f32>), CliError> {
    let (psub, tsub) = (node.subscription(&topics::SIM_PARTICLES)?, node.subscription(&topics::SIM_OBJECT_POSES)?);
    let (mut particles, mut poses) = (Box::pin(psub.async_stream()), Box::pin(tsub.async_stream()));
    let missing = |topic: &str| CliError::Runtime(anyhow::anyhow!("nothing on {topic} within {:.1} s: is sim_world running?", wait.as_secs_f64()));
    let cloud: PointCloud2 = match tokio::time::timeout(wait, particles.next()).await {
        Ok(Some(Ok((c, _)))) => c,
        _ => return Err(missing(&topics::SIM_PARTICLES.name)),
    };
    let tf: TFMessage = match tokio::time::timeout(wait, poses.next()).await {
        Ok(Some(Ok((t, _)))) => t,
        _ => return Err(missing(&topics::SIM_OBJECT_POSES.name)),
    };
    let (points, ids) = object_one(&cloud, &topics::SIM_PARTICLES.name)?;
    let object = tf.transforms.into_iter().find(|t| t.child_frame_id == "object_1").ok_or_else(|| CliError::Runtime(anyhow::anyhow!("{}: no object_1", topics::SIM_OBJECT_POSES.name)))?;
    let pose = Isometry3::<f32>::try_from(object.transform).map_err(|e| CliError::Runtime(anyhow::anyhow!("{}: {e}", topics::SIM_OBJECT_POSES.name)))?;
    let x = pose.rotation * Vector3::x();
    Ok((points, ids, Some(x.y.atan2(x.x))))
}
