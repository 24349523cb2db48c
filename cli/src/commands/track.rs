//! `robopack track`: the point_tracker's core over a recorded bag.

use clap::Args;
use robopack_model::task::Task;

use crate::{track, CliError};

/// Run the point_tracker's core over a recorded bag: a copy of it with the tracked particles added.
#[derive(Args)]
pub struct TrackCommand {
    pub bag: std::path::PathBuf,
    /// Output bag directory (must not exist).
    #[arg(short, long)]
    pub output: std::path::PathBuf,
    #[arg(long, value_enum, default_value_t = Task::BoxPushing)]
    pub task: Task,
    /// Write a PNG of the tracked points over a camera's colour image.
    #[arg(long)]
    pub overlay: Option<std::path::PathBuf>,
    /// Camera of the overlay.
    #[arg(long, default_value_t = 0)]
    pub camera: usize,
    /// Tracked frame set of the overlay, from 0 (default: the last).
    #[arg(long)]
    pub frame: Option<usize>,
}

pub fn run(a: TrackCommand) -> Result<(), CliError> {
    let TrackCommand { bag, output, task, overlay, camera, frame } = a;
    let r = track::track(&track::TrackArgs { bag, output: output.clone(), task: task.name().to_string(), overlay, camera, frame })?;
    println!(
        "tracked {} frame sets of {} in the bag ({} partial, {} skipped, {} bad messages); {:.1} ms per frame set",
        r.frames, r.camera_frame_sets, r.partial, r.skipped, r.bad_messages, r.mean_track_ms
    );
    match r.error.as_ref().and_then(|e| Some((e.mean_mm()?, e.p95_mm()?, e.errors.len(), e.max_motion_m))) {
        Some((mean, p95, n, motion)) => {
            println!("tracking error vs {} over {n} frames: mean {mean:.2} mm, p95 {p95:.2} mm (largest true motion {:.1} mm)", msgs::topics::SIM_PARTICLES.name, 1000.0 * motion)
        }
        None => println!("no /sim/particles ground truth: tracking error not measured"),
    }
    println!("wrote {}", output.display());
    if let Some(p) = r.overlay {
        println!("overlay {}", p.display());
    }
    Ok(())
}
