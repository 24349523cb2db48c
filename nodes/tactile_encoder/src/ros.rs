//! The DDS shell: every bubble topic, /tf_static and the end-effector pose in, `/robopack/tactile`
//! out, and `~/reset_reference` (std_srvs/Trigger) to take the next frames as the new reference.

use std::path::Path;
use std::pin::Pin;
use std::time::Duration;

use futures::stream::{select_all, Stream, StreamExt};
use msgs::geometry_msgs::PoseStamped;
use msgs::sensor_msgs::{CameraInfo, Image};
use msgs::std_msgs::Float32MultiArray;
use msgs::std_srvs::Trigger_Response;
use msgs::tf2_msgs::TFMessage;
use msgs::topics;
use node_runtime::RosNode;
use robopack_model::tactile_ae::TactileEncoder;

use crate::config::TactileEncoderConfig;
use crate::core::{BubbleTopics, CoreConfig, EncoderCore, Notice, TactileFrame};

enum Event {
    Depth(u8, Image),
    Info(u8, Box<CameraInfo>),
    Flow(u8, Image),
    Force(u8, Float32MultiArray),
    TfStatic(TFMessage),
    Pose(PoseStamped),
    /// A message that did not decode: topic, reason.
    Undecodable(String, String),
}

type Events<'a> = Pin<Box<dyn Stream<Item = Event> + Send + 'a>>;

fn events<'a, M>(
    sub: &'a node_runtime::ros2_client::dds::Subscription<M>,
    topic: String,
    wrap: impl Fn(M) -> Event + Send + 'a,
) -> Events<'a>
where
    M: serde::de::DeserializeOwned + Send + Sync + 'static,
{
    Box::pin(sub.async_stream().map(move |r| match r {
        Ok((m, _)) => wrap(m),
        Err(e) => Event::Undecodable(topic.clone(), format!("{e:?}")),
    }))
}

pub async fn run(mut node: RosNode, config: TactileEncoderConfig, _args: Vec<String>) -> anyhow::Result<()> {
    tch::set_num_threads(config.torch_threads);
    let device = robopack_model::device::parse_device(&config.device)?;
    let encoder = TactileEncoder::load(Path::new(&config.checkpoint), device).map_err(|e| anyhow::anyhow!("parameter 'checkpoint': {e}"))?;
    let mut core_cfg = CoreConfig::from_params(&config);
    for (b, t) in &mut core_cfg.bubbles {
        *t = BubbleTopics {
            depth: node.resolve(&topics::bubble_depth(*b))?,
            info: node.resolve(&topics::bubble_depth_info(*b))?,
            flow: node.resolve(&topics::bubble_flow(*b))?,
            force: node.resolve(&topics::bubble_force(*b))?,
        };
    }
    let pose_topic = node.resolve(&topics::CURRENT_POSE)?;
    let tf_topic = node.resolve(&topics::TF_STATIC)?;
    let mut core = EncoderCore::new(core_cfg.clone(), encoder);

    let publisher = node.publisher(&topics::TACTILE)?;
    let reset = node.trigger_server("~/reset_reference")?;
    let tf_sub = node.subscription(&topics::TF_STATIC)?;
    let pose_sub = node.subscription(&topics::CURRENT_POSE)?;
    let mut per_bubble = Vec::new();
    for (b, t) in &core_cfg.bubbles {
        per_bubble.push((
            *b,
            t.clone(),
            node.subscription(&topics::bubble_depth(*b))?,
            node.subscription(&topics::bubble_depth_info(*b))?,
            node.subscription(&topics::bubble_flow(*b))?,
            node.subscription(&topics::bubble_force(*b))?,
        ));
    }
    let mut streams: Vec<Events> = vec![events(&tf_sub, tf_topic.clone(), Event::TfStatic), events(&pose_sub, pose_topic.clone(), Event::Pose)];
    for (b, t, depth, info, flow, force) in &per_bubble {
        let b = *b;
        streams.push(events(depth, t.depth.clone(), move |m| Event::Depth(b, m)));
        streams.push(events(info, t.info.clone(), move |m| Event::Info(b, Box::new(m))));
        streams.push(events(flow, t.flow.clone(), move |m| Event::Flow(b, m)));
        streams.push(events(force, t.force.clone(), move |m| Event::Force(b, m)));
    }
    let mut incoming = select_all(streams);
    let mut status = tokio::time::interval(Duration::from_secs_f64(if config.status_period_s > 0.0 { config.status_period_s } else { 3600.0 }));
    status.tick().await;
    let mut bad_messages = 0u64;
    let mut publish_failures = 0u64;
    tracing::info!(checkpoint = %config.checkpoint, bubbles = ?config.bubbles, frame_id = %config.frame_id, "encoding tactile frames");

    loop {
        tokio::select! {
            ev = incoming.next() => {
                let Some(ev) = ev else { anyhow::bail!("every subscription ended") };
                let result = match ev {
                    Event::Depth(b, m) => core.on_depth(b, m),
                    Event::Flow(b, m) => core.on_flow(b, m),
                    Event::Info(b, m) => core.on_camera_info(b, &m).map(|_| Vec::new()),
                    Event::Force(b, m) => core.on_force(b, &m).map(|_| Vec::new()),
                    Event::TfStatic(m) => core.on_tf_static(&m).map(|_| Vec::new()),
                    Event::Pose(m) => core.on_pose(&m, &pose_topic),
                    Event::Undecodable(topic, reason) => Err(crate::core::InputError { topic, reason: format!("undecodable message: {reason}") }),
                };
                match result {
                    Ok(frames) => {
                        for f in frames {
                            publish(&publisher, &f, &mut publish_failures);
                        }
                    }
                    Err(e) => {
                        bad_messages += 1;
                        tracing::warn!(topic = %e.topic, bad_messages, "message ignored: {}", e.reason);
                    }
                }
                for n in core.take_notices() {
                    log_notice(&n);
                }
            }
            req = reset.async_receive_request() => {
                match req {
                    Ok((id, _)) => {
                        core.reset_reference();
                        tracing::info!("reference reset requested: the next frame of each bubble becomes the no-shear reference");
                        let resp = Trigger_Response { success: true, message: "the next frame of each bubble becomes the reference".into() };
                        if let Err(e) = reset.send_response(id, resp) {
                            tracing::warn!("reset_reference response not sent: {e:?}");
                        }
                    }
                    Err(e) => tracing::warn!("bad reset_reference request: {e:?}"),
                }
            }
            _ = status.tick() => {
                let s = &core.stats;
                tracing::info!(published = s.published, partial = s.partial, unpaired = s.unpaired, dropped = s.dropped, rejected = s.rejected, bad_messages,
                    frames = ?s.bubble_frames, shear_n = ?s.latest_shear, "status");
            }
        }
    }
}

fn publish(publisher: &node_runtime::ros2_client::dds::Publisher<msgs::sensor_msgs::PointCloud2>, frame: &TactileFrame, failures: &mut u64) {
    match frame.to_cloud() {
        Ok(cloud) => {
            if let Err(e) = publisher.publish(cloud) {
                *failures += 1;
                tracing::warn!(topic = %topics::TACTILE.name, failures = *failures, "publish failed: {e:?}");
            }
        }
        Err(e) => {
            *failures += 1;
            tracing::error!(topic = %topics::TACTILE.name, failures = *failures, "cloud not built: {e}");
        }
    }
}

fn log_notice(n: &Notice) {
    match n {
        Notice::Stopped { bubble, silent_s } => tracing::warn!(bubble, silent_s, "bubble {bubble} stopped publishing; going on without it"),
        Notice::Resumed { bubble } => tracing::info!(bubble, "bubble {bubble} is publishing again"),
        Notice::Reference { bubble, stamp, reset } => {
            tracing::info!(bubble, stamp_s = stamp.as_nanos() as f64 / 1e9, reset, "bubble {bubble}: particle pixels chosen at this frame")
        }
        Notice::Waiting { bubble, reason } => tracing::warn!(bubble, "bubble {bubble}: frames dropped: {reason}"),
        Notice::Rejected(e) => tracing::warn!(topic = %e.topic, "frame rejected: {}", e.reason),
    }
}
