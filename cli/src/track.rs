//! `robopack track BAG -o OUT_BAG`: the point_tracker node's core over a recorded bag, in log
//! order, so that training data gets its particles from exactly the code that runs online. The
//! output bag holds every message of the input plus `/robopack/particles`, each written at the
//! log time of the message that completed its frame set (when the node would have published
//! it). With `/sim/particles` ground truth in the bag, the tracking error is reported (the
//! measure of `point_tracker::metric`); `--overlay` draws the tracked points on one camera image.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::time::Instant;

use msgs::qos::Qos;
use msgs::sensor_msgs::{Image, PointCloud2};
use msgs::{cdr, topics};
use point_tracker::config::PointTrackerConfig;
use point_tracker::core::{CoreConfig, Notice, ParticleFrame, TrackerCore};
use point_tracker::metric::{truth_from_cloud, EpisodeError, Truth};
use rosbag2::{Bag, BagWriter, WriterOptions};
use sim::picture::{upscale, write_rgb_png};

use crate::CliError;

/// The overlay is drawn at this multiple of the camera's resolution, so the dots stay small.
pub const OVERLAY_UPSCALE: u32 = 2;

pub struct TrackArgs {
    pub bag: PathBuf,
    pub output: PathBuf,
    pub task: String,
    pub overlay: Option<PathBuf>,
    /// Camera of the overlay.
    pub camera: usize,
    /// Index of the tracked frame set drawn (default: the last).
    pub frame: Option<usize>,
}

pub struct TrackReport {
    /// Frame sets tracked (= `/robopack/particles` messages written).
    pub frames: usize,
    /// Distinct depth stamps of the tracked cameras in the input.
    pub camera_frame_sets: usize,
    pub partial: u64,
    pub skipped: u64,
    pub bad_messages: u64,
    pub mean_track_ms: f64,
    pub error: Option<EpisodeError>,
    pub overlay: Option<PathBuf>,
}

fn progress(done: usize, total: usize, what: &str) {
    let width = 30;
    let filled = done * width / total.max(1);
    eprint!("\r[track] [{}{}] {done}/{total} {what:<24}", "#".repeat(filled), ".".repeat(width - filled));
    if done == total {
        eprintln!();
    }
}

fn runtime(e: impl std::fmt::Display) -> CliError {
    CliError::Runtime(anyhow::anyhow!("{e}"))
}

pub fn track(args: &TrackArgs) -> Result<TrackReport, CliError> {
    let config = PointTrackerConfig { task: args.task.clone(), ..Default::default() };
    node_runtime::NodeConfig::validate(&config).map_err(|e| CliError::Usage(format!("--task: {e}")))?;
    if !config.cameras.contains(&args.camera) {
        return Err(CliError::Usage(format!("--camera {}: expected one of {:?}", args.camera, config.cameras)));
    }
    let bag = Bag::open(&args.bag).map_err(|e| CliError::Usage(e.to_string()))?;
    let info = bag.info().map_err(|e| CliError::Usage(e.to_string()))?;
    let particles = topics::PARTICLES;
    let particles_topic: &str = &particles.name;
    if info.topic(particles_topic).is_some() {
        return Err(CliError::Usage(format!("{}: already has {particles_topic}; track the bag it was made from", args.bag.display())));
    }
    let messages = bag.messages().map_err(|e| CliError::Usage(e.to_string()))?;
    let mut writer = BagWriter::create(&args.output, WriterOptions::default()).map_err(|e| CliError::Usage(e.to_string()))?;
    for t in &info.topics {
        let q = Qos::from_rosbag2_yaml(&t.offered_qos_profiles).unwrap_or_else(|| topics::qos_for(&t.name));
        writer.add_topic(&t.name, &t.type_name, &q).map_err(runtime)?;
    }
    writer.add_topic(particles_topic, topics::PARTICLES.type_name(), &topics::PARTICLES.qos).map_err(runtime)?;

    let core_cfg = CoreConfig::from_params(&config);
    let depth_topics: Vec<String> = core_cfg.cameras.iter().map(|(_, t)| t.depth.clone()).collect();
    let overlay_topic = core_cfg.cameras.iter().find(|(i, _)| *i == args.camera).map(|(_, t)| t.color.clone()).unwrap_or_default();
    let mut core = TrackerCore::new(core_cfg);
    let mut frames: Vec<ParticleFrame> = Vec::new();
    let mut truth: BTreeMap<i64, Truth> = BTreeMap::new();
    let mut overlay_images: BTreeMap<i64, Vec<u8>> = BTreeMap::new();
    let mut depth_stamps = std::collections::BTreeSet::new();
    let (mut bad_messages, mut track_ms) = (0u64, 0.0f64);
    let write_frames = |writer: &mut BagWriter, new: Vec<ParticleFrame>, log_ns: u64, frames: &mut Vec<ParticleFrame>| -> Result<(), CliError> {
        for f in new {
            let cloud = f.to_cloud().map_err(runtime)?;
            writer.write(particles_topic, &topics::PARTICLES.qos, log_ns.max(f.stamp.as_nanos().max(0) as u64), &cloud).map_err(runtime)?;
            frames.push(f);
        }
        Ok(())
    };
    let total = messages.len();
    for (n, m) in messages.iter().enumerate() {
        writer.write_raw(&m.topic, m.log_time_ns, &m.data).map_err(runtime)?;
        if m.topic == topics::SIM_PARTICLES.name.as_ref() {
            match cdr::decode::<PointCloud2>(&m.data).map_err(|e| e.to_string()).and_then(|c| truth_from_cloud(&c).map(|t| (c.header.stamp.as_nanos(), t)).map_err(|e| e.to_string())) {
                Ok((stamp, t)) => {
                    truth.insert(stamp, t);
                }
                Err(e) => eprintln!("\n[track] {}: ground truth ignored: {e}", m.topic),
            }
            continue;
        }
        if depth_topics.contains(&m.topic) {
            if let Ok(img) = cdr::decode::<Image>(&m.data) {
                depth_stamps.insert(img.header.stamp.as_nanos());
            }
        }
        if args.overlay.is_some() && m.topic == overlay_topic {
            if let Ok(img) = cdr::decode::<Image>(&m.data) {
                overlay_images.insert(img.header.stamp.as_nanos(), m.data.clone());
            }
        }
        let started = Instant::now();
        match core.on_cdr(&m.topic, &m.data) {
            Ok(new) => {
                if !new.is_empty() {
                    track_ms += started.elapsed().as_secs_f64() * 1e3;
                    write_frames(&mut writer, new, m.log_time_ns, &mut frames)?;
                }
            }
            Err(e) => {
                bad_messages += 1;
                eprintln!("\n[track] message ignored: {e}");
            }
        }
        report_notices(&mut core);
        if n % 64 == 0 {
            progress(n, total, &format!("{} frame sets", frames.len()));
        }
    }
    let started = Instant::now();
    let rest = core.finish();
    if !rest.is_empty() {
        track_ms += started.elapsed().as_secs_f64() * 1e3;
    }
    write_frames(&mut writer, rest, info.end_ns, &mut frames)?;
    report_notices(&mut core);
    progress(total, total, &format!("{} frame sets", frames.len()));
    writer.finish().map_err(runtime)?;

    let error = (!truth.is_empty()).then(|| {
        let mut e = EpisodeError::default();
        for f in &frames {
            if let Some(t) = truth.get(&f.stamp.as_nanos()) {
                e.add(f, t);
            }
        }
        e
    });
    let overlay = match &args.overlay {
        Some(path) => {
            draw_overlay(path, &core, &frames, args, &overlay_images)?;
            Some(path.clone())
        }
        None => None,
    };
    Ok(TrackReport {
        frames: frames.len(),
        camera_frame_sets: depth_stamps.len(),
        partial: core.stats.partial,
        skipped: core.stats.skipped,
        bad_messages,
        mean_track_ms: track_ms / frames.len().max(1) as f64,
        error,
        overlay,
    })
}

fn report_notices(core: &mut TrackerCore) {
    for n in core.take_notices() {
        match n {
            Notice::Stopped { camera, silent_s } => eprintln!("\n[track] camera {camera} silent for {silent_s:.2} s; going on without it"),
            Notice::Resumed { camera } => eprintln!("\n[track] camera {camera} is back"),
            Notice::Waiting { camera, reason } => eprintln!("\n[track] camera {camera}: {reason}"),
            Notice::Rejected(e) => eprintln!("\n[track] view rejected: {e}"),
            Notice::Partial { stamp, missing } => eprintln!("\n[track] frame set at {} ns tracked without cameras {missing:?}", stamp.as_nanos()),
            Notice::Skipped { stamp, reason } => eprintln!("\n[track] frame set at {} ns not tracked: {reason}", stamp.as_nanos()),
            Notice::Initialised { .. } => {}
        }
    }
}

/// A colour per object label, distinct on the simulator's grey table and coloured objects.
fn palette(label: u8) -> [u8; 3] {
    const COLOURS: [[u8; 3]; 8] = [[255, 0, 255], [0, 255, 255], [255, 255, 0], [255, 64, 0], [0, 128, 255], [0, 255, 64], [255, 255, 255], [128, 0, 255]];
    COLOURS[label as usize % COLOURS.len()]
}

/// Camera `args.camera`'s colour image at the chosen frame set, upscaled, with each tracked point
/// as a dot in its object's colour (ringed in black so it shows on any background).
fn draw_overlay(path: &Path, core: &TrackerCore, frames: &[ParticleFrame], args: &TrackArgs, images: &BTreeMap<i64, Vec<u8>>) -> Result<(), CliError> {
    let k = args.frame.unwrap_or(frames.len().saturating_sub(1));
    let frame = frames.get(k).ok_or_else(|| CliError::Usage(format!("--frame {k}: only {} frame sets were tracked", frames.len())))?;
    let payload = images
        .get(&frame.stamp.as_nanos())
        .ok_or_else(|| CliError::Usage(format!("--camera {}: no colour image at the stamp of frame set {k}", args.camera)))?;
    let img: Image = cdr::decode(payload).map_err(runtime)?;
    let info = core.camera_info(args.camera).ok_or_else(|| CliError::Usage(format!("--camera {}: no camera_info in the bag", args.camera)))?;
    let intrinsics = tracker::Intrinsics::from_camera_info(info, "camera_info").map_err(runtime)?;
    let extrinsic = core
        .extrinsic(&img.header.frame_id)
        .ok_or_else(|| CliError::Usage(format!("--camera {}: no extrinsic for '{}'", args.camera, img.header.frame_id)))?;
    let (w, h) = (img.width, img.height);
    if img.encoding != "rgb8" || img.step < 3 * w || img.data.len() < (img.step * h) as usize {
        return Err(CliError::Usage(format!("--camera {}: colour image is not a packed rgb8 {w}x{h} image", args.camera)));
    }
    let rgb: Vec<u8> = (0..h as usize).flat_map(|v| img.data[v * img.step as usize..][..3 * w as usize].to_vec()).collect();
    let s = OVERLAY_UPSCALE;
    let mut big = upscale(&rgb, w, h, s);
    let (bw, bh) = (w * s, h * s);
    let points: Vec<_> = frame.particles.iter().map(|(_, p)| *p).collect();
    for ((label, _), uv) in frame.particles.iter().zip(tracker::project_points(&intrinsics, &extrinsic, &points)) {
        let Some([u, v]) = uv else { continue };
        // Pixel centre (u, v) of the original image is the centre of an s x s block.
        let (cu, cv) = ((u + 0.5) * s as f32, (v + 0.5) * s as f32);
        for (radius, colour) in [(3.5f32, [0, 0, 0]), (2.5, palette(*label))] {
            let r = radius.ceil() as i64;
            for dv in -r..=r {
                for du in -r..=r {
                    let (x, y) = ((cu - 0.5).round() as i64 + du, (cv - 0.5).round() as i64 + dv);
                    if (du * du + dv * dv) as f32 > radius * radius || x < 0 || y < 0 || x >= bw as i64 || y >= bh as i64 {
                        continue;
                    }
                    let i = 3 * (y as usize * bw as usize + x as usize);
                    big[i..i + 3].copy_from_slice(&colour);
                }
            }
        }
    }
    write_rgb_png(path, bw, bh, &big).map_err(|e| CliError::Runtime(anyhow::anyhow!("{}: {e}", path.display())))
}
