//! `robopack`: the project's command line, with the conventions of the `ros2` CLI.
//!
//! - `robopack topic list [-t]`: discovered topics (and types);
//! - `robopack echo TOPIC [--type T] [--count N] [--qos sensor|reliable|latched]`;
//! - `robopack pub TOPIC TYPE 'YAML' [--rate HZ] [--times N]`;
//! - `robopack interfaces list | show TYPE`: the message types it knows;
//! - `robopack launch FILE`: start a launch description's processes and stop them together;
//! - `robopack bag info | record | play`: rosbag2-compatible bags;
//! - `robopack track BAG -o OUT`: the point_tracker's core over a bag, particles added;
//! - `robopack collect`, `train-tactile`, `train`: simulated data and model training;
//! - `robopack eval-dynamics`, `eval-latents`: prediction error (paper table 1), latent probe (figure 7).
//!
//! Usage errors (a wrong type name, bad YAML, an unknown field) print one line and exit with 2.

mod bag;
mod collect;
mod dynamics_data;
mod eval_dynamics;
mod eval_latents;
mod launch;
mod mlp_probe;
mod plot;
mod sim_tools;
mod train_dynamics;
mod train_tactile;
mod topic;
mod track;
mod yaml_view;

use std::process::ExitCode;
use std::time::Duration;

use clap::{Args, Parser, Subcommand};
use msgs::qos::Qos;
use msgs::registry;
use node_runtime::{RosArgs, RosNode};

use yaml_view::YamlView;

/// What can go wrong, split by exit code: 2 for the user's input, 1 for the system.
#[derive(Debug)]
pub enum CliError {
    Usage(String),
    Runtime(anyhow::Error),
}

impl From<node_runtime::RuntimeError> for CliError {
    fn from(e: node_runtime::RuntimeError) -> Self {
        match e {
            node_runtime::RuntimeError::Name(_) | node_runtime::RuntimeError::DomainId(_) => CliError::Usage(e.to_string()),
            e => CliError::Runtime(e.into()),
        }
    }
}

impl From<msgs::MsgError> for CliError {
    fn from(e: msgs::MsgError) -> Self {
        CliError::Usage(e.to_string())
    }
}

#[derive(Parser)]
#[command(name = "robopack", version, about = "RoboPack in Rust: topics, messages and tools (ros2 CLI conventions)")]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Topic tools (`topic list`; `topic echo` and `topic pub` are the same as `echo` and `pub`).
    Topic {
        #[command(subcommand)]
        command: TopicCommand,
    },
    /// Print the messages on a topic as YAML documents separated by `---`.
    Echo(EchoArgs),
    /// Publish a message given as YAML.
    Pub(PubArgs),
    /// Bag tools (rosbag2-compatible MCAP): info, record, play.
    Bag {
        #[command(subcommand)]
        command: BagCommand,
    },
    /// Collect interaction data in the simulated world: one bag per episode.
    Collect {
        /// box_pushing or dense_packing.
        #[arg(long, default_value = "box_pushing")]
        task: String,
        #[arg(long, default_value_t = 4)]
        episodes: usize,
        /// Seed of the first episode; episode i uses seed + i.
        #[arg(long, default_value_t = 0)]
        seed: u64,
        /// Output directory (bags go in subdirectories named after task, box and seed).
        #[arg(short, long)]
        output: std::path::PathBuf,
        /// Pushes per episode.
        #[arg(long, default_value_t = 4)]
        pushes: usize,
        /// Box configurations, cycled over the episodes (box pushing).
        #[arg(long, value_delimiter = ',', default_value = "box_1,box_2,box_3,box_4")]
        boxes: Vec<String>,
        /// Camera frame rate (the real cameras run at up to 30 Hz; 10 by default).
        #[arg(long, default_value_t = 10.0)]
        camera_rate_hz: f64,
        /// Rate of the ground-truth particles and poses (/sim/...), Hz; the camera rate by default.
        #[arg(long)]
        ground_truth_rate_hz: Option<f64>,
        /// How the box rubs on the table: distributed (under its weights) or contact (the
        /// engine's corner contacts, as before; boxes 1, 2 and 4 then move alike).
        #[arg(long, default_value = "distributed")]
        support_friction: String,
        /// The run-up of each box push at push height before the rod reaches the box (metres):
        /// how many steps of a push phase pass before the first contact (about 6 per 3 cm).
        #[arg(long, default_value_t = sim::scripted::PUSH_APPROACH_M)]
        approach_m: f32,
    },
    /// Train the tactile autoencoder on recorded bubble frames.
    TrainTactile {
        /// Bag directories, or directories holding bags.
        #[arg(long, num_args = 1.., required = true)]
        bags: Vec<std::path::PathBuf>,
        /// Checkpoint path stem: writes STEM.safetensors, STEM.json and STEM.loss.png.
        #[arg(short, long)]
        output: std::path::PathBuf,
        #[arg(long, default_value_t = 30)]
        epochs: usize,
        /// Share of the episodes held out for the reported reconstruction error (at least one).
        #[arg(long, default_value_t = 0.2)]
        held_out_fraction: f64,
        #[arg(long, default_value_t = 0)]
        seed: u64,
        /// relu (the paper) or tanh (the authors' code).
        #[arg(long, default_value = "relu")]
        activation: String,
        /// cpu, cuda, cuda:N or auto.
        #[arg(long, default_value = "cpu")]
        device: String,
    },
    /// Train the state estimator and dynamics predictor jointly on recorded episodes.
    Train {
        /// box_pushing or dense_packing.
        #[arg(long)]
        task: String,
        /// Bag directories, or directories holding bags.
        #[arg(long, num_args = 1.., required = true)]
        bags: Vec<std::path::PathBuf>,
        /// Checkpoint path stem: STEM.safetensors + STEM.json (best validation), STEM.last.* (latest),
        /// STEM.loss.png.
        #[arg(short, long)]
        output: std::path::PathBuf,
        /// Object particles from /sim/particles (the simulator's ground truth) instead of the
        /// tracker's /robopack/particles.
        #[arg(long)]
        ground_truth: bool,
        /// The "RoboPack (no tactile)" ablation: tactile codes zeroed.
        #[arg(long)]
        no_tactile: bool,
        /// A diagnostic, not the paper's method: the physics vector is the one-hot code of each
        /// episode's scenario (box_1, box_2, ... in sorted order) instead of the estimator's, to
        /// measure what a physics vector that knows the box is worth. A checkpoint trained so can
        /// be resumed without it, to train the estimator's own physics from there.
        #[arg(long)]
        oracle_physics: bool,
        /// An auxiliary objective, not in the paper: the predictor also predicts the tactile
        /// codes the bubbles read after each of its steps, and the loss adds this weight times
        /// that error (m^2 per code unit^2; 1e-5 weighs a code MSE of 1 as a position MSE of
        /// 10 mm^2). The predictor sees no touch, so it must learn how hard the box presses back
        /// from the physics vectors. 0: off (the paper's loss).
        #[arg(long, default_value_t = 0.0)]
        touch_loss_weight: f64,
        /// Not in the paper: before each window, run the estimator (without gradients) along its
        /// episode from the first step up to the window, and start the window from the physics
        /// vector and LSTM memory built there instead of xi_0 and a zero state (truncated
        /// backpropagation through time; the paper's windows start from nothing). eval-dynamics
        /// does the same for a checkpoint trained so.
        #[arg(long, conflicts_with = "oracle_physics")]
        burn_in: bool,
        /// From the authors' public code (the paper is silent on it): in each training batch,
        /// the physics vectors the estimator reached are shuffled among the windows of the same
        /// box type (scenario) before the predictor takes over, so what one episode alone shows
        /// is worth less to the estimate than what every episode of its box shares. Uses the
        /// scenario labels in training only; validation and evaluation do not shuffle.
        #[arg(long, conflicts_with = "oracle_physics")]
        shuffle_physics: bool,
        /// The held object (the rod, or the object to pack) as a third tool of 20 particles
        /// (the authors' code has the rod in its graph): seen while the estimator runs, and
        /// moved rigidly with the end effector from where it was last seen while the predictor
        /// runs. Its pose comes from the simulator's ground truth (`/sim/object_poses`,
        /// `held_object`), so only simulated bags have it. Evaluation reads it from the
        /// checkpoint.
        #[arg(long)]
        held_object_particles: bool,
        /// Standard deviation of the initial physics vector xi_0, drawn per window (and per
        /// episode in evaluation) from N(0, STD^2): 0.1 as the paper and the issue say; 0 starts
        /// every window from zeros, as the authors' public code does. Kept in the checkpoint.
        #[arg(long, default_value_t = 0.1, allow_hyphen_values = true)]
        physics_init_std: f64,
        /// Each step's physics vector is the LSTM decoder's output, xi_t = MLP(h_t), as the
        /// paper's equation has it, instead of the authors' code's increment xi_t = xi_{t-1} +
        /// MLP(h_t) (the default). Kept in the checkpoint.
        #[arg(long)]
        physics_direct: bool,
        /// Tactile autoencoder checkpoint stem (default model/checkpoints/tactile/TASK).
        #[arg(long)]
        tactile_checkpoint: Option<std::path::PathBuf>,
        #[arg(long, default_value_t = 20)]
        epochs: usize,
        /// Batches per epoch; 0 passes over every training window once.
        #[arg(long, default_value_t = 0)]
        batches_per_epoch: usize,
        /// Windows start this many steps apart.
        #[arg(long, default_value_t = 2)]
        stride: usize,
        /// Share of the episodes used for validation (every n-th episode).
        #[arg(long, default_value_t = 0.2)]
        validation_fraction: f64,
        /// Stop after the epoch that passes this many minutes (resume with --resume).
        #[arg(long)]
        max_minutes: Option<f64>,
        /// Go on from STEM.last.*.
        #[arg(long)]
        resume: bool,
        /// Train on the push phases: only the steps where the tools are within this height
        /// (metres) of their lowest point in the episode; lifts and transits are dropped.
        #[arg(long, default_value_t = 0.03)]
        push_band_m: f32,
        /// Train on every recorded step (no push-phase selection).
        #[arg(long, conflicts_with = "push_band_m")]
        all_steps: bool,
        /// Width of every MLP (the paper: 150).
        #[arg(long, default_value_t = 150)]
        hidden_dim: i64,
        /// The physics LSTM pools the object's own nodes only (the network of checkpoints
        /// written before the tool summary was added to its input).
        #[arg(long)]
        lstm_objects_only: bool,
        #[arg(long, default_value_t = 0)]
        seed: u64,
        /// libtorch intra-op threads.
        #[arg(long, default_value_t = 2)]
        threads: i32,
        /// cpu, cuda, cuda:N or auto.
        #[arg(long, default_value = "cpu")]
        device: String,
    },
    /// Long-horizon prediction error of dynamics checkpoints on held-out episodes (paper table 1).
    EvalDynamics {
        /// Checkpoint stems (each a row of the table).
        #[arg(long, num_args = 1.., required = true)]
        ckpt: Vec<std::path::PathBuf>,
        #[arg(long, num_args = 1.., required = true)]
        bags: Vec<std::path::PathBuf>,
        /// Object particles from /sim/particles instead of /robopack/particles.
        #[arg(long)]
        ground_truth: bool,
        /// Steps the estimator runs with touch before the predictor takes over.
        #[arg(long, default_value_t = 10)]
        history: usize,
        /// Score every model on the push phases within this height (metres) of the tools'
        /// lowest point (default: the steps the first checkpoint was trained on).
        #[arg(long)]
        push_band_m: Option<f32>,
        /// Score every model on every recorded step.
        #[arg(long, conflicts_with = "push_band_m")]
        all_steps: bool,
        /// Also score each model with the predictor given the initial physics vector xi_0
        /// instead of the estimated one: what the learned physics latent is worth.
        #[arg(long)]
        physics_reset: bool,
        /// Write the table as markdown here.
        #[arg(short, long)]
        output: Option<std::path::PathBuf>,
        #[arg(long, default_value_t = 2)]
        threads: i32,
    },
    /// Linear probe of the physics latents along held-out episodes (paper figure 7).
    EvalLatents {
        #[arg(long)]
        ckpt: std::path::PathBuf,
        #[arg(long, num_args = 1.., required = true)]
        bags: Vec<std::path::PathBuf>,
        #[arg(long)]
        ground_truth: bool,
        /// Output directory for the PNGs and the CSV.
        #[arg(short, long)]
        output: std::path::PathBuf,
        /// Steps to run the estimator along each episode.
        #[arg(long, default_value_t = 100)]
        steps: usize,
        /// Fit the probe at every this many steps.
        #[arg(long, default_value_t = 5)]
        every: usize,
        /// Steps at which to draw the PCA scatter plots.
        #[arg(long, value_delimiter = ',', default_value = "0,10,20,50,100")]
        scatter_at: Vec<usize>,
        #[arg(long, default_value_t = 2)]
        threads: i32,
        /// Also fit a small MLP classifier on xi_t (cross-validated, beside its own chance with
        /// shuffled labels): a diagnostic of whether the physics vector carries the box in a form
        /// the linear probe misses. Adds a few seconds per probed step.
        #[arg(long)]
        mlp_probe: bool,
        /// Also write every episode's xi_t at every step to OUTPUT/latents.csv (episode,
        /// scenario, step, stamp_ns, xi_0..).
        #[arg(long)]
        write_latents: bool,
        /// Count the history steps from the first contact: each episode starts LEAD steps
        /// before its objects first move (1 mm), leaving out the descent and run-up before it;
        /// episodes whose objects never move are dropped. By default the history starts with the
        /// push phase.
        #[arg(long, value_name = "LEAD")]
        from_first_motion: Option<usize>,
    },
    /// Run the point_tracker's core over a recorded bag: a copy of it with /robopack/particles.
    Track {
        bag: std::path::PathBuf,
        /// Output bag directory (must not exist).
        #[arg(short, long)]
        output: std::path::PathBuf,
        /// box_pushing or dense_packing.
        #[arg(long, default_value = "box_pushing")]
        task: String,
        /// Write a PNG of the tracked points over a camera's colour image.
        #[arg(long)]
        overlay: Option<std::path::PathBuf>,
        /// Camera of the overlay.
        #[arg(long, default_value_t = 0)]
        camera: usize,
        /// Tracked frame set of the overlay, from 0 (default: the last).
        #[arg(long)]
        frame: Option<usize>,
    },
    /// Simulated-world tools.
    Sim {
        #[command(subcommand)]
        command: SimCommand,
    },
    /// Start the processes of a launch description (YAML) and stop them together.
    Launch {
        /// e.g. launch_scripts/sim_demo.launch.yaml
        file: std::path::PathBuf,
    },
    /// The message types this build knows.
    Interfaces {
        #[command(subcommand)]
        command: InterfacesCommand,
    },
}

#[derive(Subcommand)]
enum TopicCommand {
    /// List the topics seen on the network.
    List {
        /// Show each topic's type.
        #[arg(short = 't', long = "show-types")]
        show_types: bool,
        /// How long to listen for discovery, seconds.
        #[arg(long, default_value_t = 2.0)]
        wait_s: f64,
    },
    Echo(EchoArgs),
    Pub(PubArgs),
}

#[derive(Subcommand)]
enum BagCommand {
    /// Topics, types, message counts and duration of a bag (directory or .mcap file).
    Info { bag: std::path::PathBuf },
    /// Record topics into a new bag directory.
    Record {
        /// Output bag directory (must not exist).
        #[arg(short, long)]
        output: std::path::PathBuf,
        /// Topics to record.
        topics: Vec<String>,
        /// Record every topic discovered.
        #[arg(short, long)]
        all: bool,
        /// Stop after this many seconds (default: until Ctrl-C).
        #[arg(long)]
        duration_s: Option<f64>,
        /// Write uncompressed chunks.
        #[arg(long)]
        no_compression: bool,
    },
    /// Play a bag back at its recorded timing.
    Play {
        bag: std::path::PathBuf,
        /// Playback speed factor.
        #[arg(short, long, default_value_t = 1.0)]
        rate: f64,
        /// Start again at the end.
        #[arg(short, long = "loop")]
        looped: bool,
        /// Play only these topics.
        #[arg(long, num_args = 1..)]
        topics: Vec<String>,
        /// Publish the bag time on /clock at this rate, Hz (40 when given without a value).
        #[arg(long, num_args = 0..=1, default_missing_value = "40")]
        clock: Option<f64>,
        /// Wait this long after start-up before the first message, seconds (lets subscribers match).
        #[arg(long, default_value_t = 1.0)]
        delay_s: f64,
    },
}

#[derive(Subcommand)]
enum SimCommand {
    /// Pictures (PNG) of the cameras and bubbles in the middle of a scripted push.
    Snapshot {
        /// box_pushing or dense_packing.
        #[arg(long, default_value = "box_pushing")]
        task: String,
        /// box_pushing: box_1..box_4; dense_packing: rows_2x3.
        #[arg(long, default_value = "box_1")]
        scenario: String,
        #[arg(long, default_value_t = 3)]
        seed: u64,
        /// Output directory.
        #[arg(short, long)]
        output: std::path::PathBuf,
    },
    /// How each box moves under the same push (the first push of a collect episode): whether
    /// the box configurations differ in their dynamics, and (with 5 or more seeds; 24 or more
    /// make it steadier) how well a perfect touch sensor tells them apart from one push.
    PushResponse {
        #[arg(long, value_delimiter = ',', default_value = "box_1,box_2,box_3,box_4")]
        boxes: Vec<String>,
        #[arg(long, default_value_t = 7000)]
        seed: u64,
        /// Episodes (consecutive seeds) per box.
        #[arg(long, default_value_t = 8)]
        seeds: usize,
        /// distributed or contact (see `collect --support-friction`).
        #[arg(long, default_value = "distributed")]
        support_friction: String,
        /// The grip's (the bubbles') linear stiffness, N/m (the simulator's default: 500).
        #[arg(long)]
        grip_stiffness_n_m: Option<f32>,
        /// The grip's angular stiffness, N m/rad (the simulator's default: 0.8).
        #[arg(long)]
        grip_angular_stiffness_nm_rad: Option<f32>,
    },
}

#[derive(Subcommand)]
enum InterfacesCommand {
    /// All known message types.
    List,
    /// A type's definition with its nested types.
    Show { type_name: String },
}

#[derive(Args)]
struct EchoArgs {
    /// Topic name, e.g. /robopack/particles.
    topic: String,
    /// Message type (pkg/msg/Type); looked up by discovery when left out.
    #[arg(long = "type")]
    type_name: Option<String>,
    /// Stop after this many messages.
    #[arg(long)]
    count: Option<usize>,
    /// QoS profile: sensor (best effort), reliable, latched (transient local).
    #[arg(long, default_value = "reliable")]
    qos: String,
    /// Cut arrays and strings longer than this (0 = never).
    #[arg(long, default_value_t = 128)]
    truncate_length: usize,
    /// Do not print arrays.
    #[arg(long)]
    no_arr: bool,
    /// Do not print strings.
    #[arg(long)]
    no_str: bool,
    /// How long to wait for the topic to be discovered when --type is not given, seconds.
    #[arg(long, default_value_t = 5.0)]
    wait_s: f64,
}

#[derive(Args)]
struct PubArgs {
    /// Topic name.
    topic: String,
    /// Message type, e.g. geometry_msgs/msg/PoseStamped.
    type_name: String,
    /// The message as YAML; fields left out take their defaults; `stamp: now` is the current time.
    #[arg(default_value = "{}")]
    values: String,
    /// Publishing rate, Hz.
    #[arg(short, long, default_value_t = 1.0)]
    rate: f64,
    /// Publish this many times, then exit (default: until stopped).
    #[arg(short, long)]
    times: Option<usize>,
    /// Publish once and exit (same as --times 1).
    #[arg(short = '1', long)]
    once: bool,
    /// QoS profile: sensor, reliable, latched.
    #[arg(long, default_value = "reliable")]
    qos: String,
    /// With --times: how long to wait for a subscriber before publishing, seconds.
    #[arg(long, default_value_t = 5.0)]
    wait_s: f64,
    /// Do not print a line per message.
    #[arg(short, long)]
    quiet: bool,
}

fn qos(name: &str) -> Result<Qos, CliError> {
    Qos::from_name(name).ok_or_else(|| CliError::Usage(format!("unknown QoS profile '{name}' (sensor, reliable, latched, clock)")))
}

fn seconds(name: &str, s: f64) -> Result<Duration, CliError> {
    Duration::try_from_secs_f64(s).map_err(|_| CliError::Usage(format!("--{name} must be a non-negative number of seconds")))
}

fn cli_node_name() -> String {
    format!("robopack_cli_{}", std::process::id())
}

fn cli_node(ros: &RosArgs) -> Result<RosNode, CliError> {
    Ok(RosNode::new(&cli_node_name(), ros)?)
}

/// The topic's full name after namespace and remapping; checked before any DDS set-up.
fn resolve_topic(topic: &str, ros: &RosArgs) -> Result<String, CliError> {
    let names = node_runtime::names::Names::new(&cli_node_name(), ros).map_err(|e| CliError::Usage(e.to_string()))?;
    names.resolve(topic).map_err(|e| CliError::Usage(e.to_string()))
}

async fn echo(a: EchoArgs, ros: &RosArgs) -> Result<(), CliError> {
    let qos = qos(&a.qos)?;
    if let Some(t) = &a.type_name {
        registry::dds_type_name(t)?;
    }
    let wait = seconds("wait-s", a.wait_s)?;
    let topic = resolve_topic(&a.topic, ros)?;
    let node = cli_node(ros)?;
    let type_name = match a.type_name {
        Some(t) => t,
        None => topic::discover_type(&node, &topic, wait).await?,
    };
    let view = YamlView {
        truncate_length: (a.truncate_length > 0).then_some(a.truncate_length),
        no_arr: a.no_arr,
        no_str: a.no_str,
    };
    registry::visit(&type_name, topic::Echo { node, topic, qos, count: a.count, view })?.await
}

async fn publish(a: PubArgs, ros: &RosArgs) -> Result<(), CliError> {
    let qos = qos(&a.qos)?;
    if !(a.rate.is_finite() && a.rate > 0.0) {
        return Err(CliError::Usage(format!("--rate must be a positive number of Hz, got {}", a.rate)));
    }
    let yaml = topic::parse_pub_yaml(&a.type_name, &a.values)?;
    let wait = seconds("wait-s", a.wait_s)?;
    let topic = resolve_topic(&a.topic, ros)?;
    let node = cli_node(ros)?;
    let times = if a.once { Some(1) } else { a.times };
    let p = topic::Pub { node, topic, qos, yaml, rate_hz: a.rate, times, wait_for_subscribers: wait, quiet: a.quiet };
    registry::visit(&a.type_name, p)?.await
}

async fn record(
    output: std::path::PathBuf,
    topics: Vec<String>,
    all: bool,
    duration_s: Option<f64>,
    no_compression: bool,
    ros: &RosArgs,
    stop: impl std::future::Future<Output = ()>,
) -> Result<(), CliError> {
    if topics.is_empty() && !all {
        return Err(CliError::Usage("name the topics to record, or pass --all".into()));
    }
    let duration = duration_s.map(|d| seconds("duration-s", d)).transpose()?;
    for t in &topics {
        resolve_topic(t, ros)?;
    }
    let args = bag::RecordArgs { output, topics, all, duration, compress: !no_compression };
    bag::record(cli_node(ros)?, args, stop).await
}

async fn run(command: Command, ros: RosArgs) -> Result<(), CliError> {
    match command {
        Command::Echo(a) | Command::Topic { command: TopicCommand::Echo(a) } => echo(a, &ros).await,
        Command::Pub(a) | Command::Topic { command: TopicCommand::Pub(a) } => publish(a, &ros).await,
        Command::Topic { command: TopicCommand::List { show_types, wait_s } } => {
            let node = cli_node(&ros)?;
            for t in topic::list(&node, seconds("wait-s", wait_s)?).await {
                if show_types {
                    println!("{} [{}]", t.name, t.type_name);
                } else {
                    println!("{}", t.name);
                }
            }
            Ok(())
        }
        // These two stop cleanly on a signal themselves (main does not cancel them).
        Command::Launch { file } => launch::run(launch::LaunchFile::load(&file)?, node_runtime::shutdown_signal()).await,
        Command::Bag { command: BagCommand::Info { bag } } => bag::info(&bag),
        Command::Collect { task, episodes, seed, output, pushes, boxes, camera_rate_hz, ground_truth_rate_hz, support_friction, approach_m } => {
            let support_friction = collect::parse_support_friction(&support_friction)?;
            let approach_m = collect::check_approach(approach_m)?;
            let boxes = boxes
                .iter()
                .map(|b| sim::scene::BoxConfig::from_name(b).ok_or_else(|| CliError::Usage(format!("--boxes: unknown box '{b}' (box_1..box_4)"))))
                .collect::<Result<Vec<_>, _>>()?;
            let args = collect::CollectArgs { task, episodes, seed, output, pushes, boxes, camera_rate_hz, ground_truth_rate_hz, support_friction, approach_m };
            for dir in collect::collect(&args)? {
                println!("{}", dir.display());
            }
            Ok(())
        }
        Command::TrainTactile { bags, output, epochs, held_out_fraction, seed, activation, device } => {
            let activation = match activation.as_str() {
                "relu" => robopack_model::mlp::Activation::Relu,
                "tanh" => robopack_model::mlp::Activation::Tanh,
                other => return Err(CliError::Usage(format!("--activation {other}: expected relu or tanh"))),
            };
            let config = robopack_model::tactile_ae::TactileAeConfig { activation, ..Default::default() };
            let r = train_tactile::train(&train_tactile::TrainArgs { bags, output: output.clone(), epochs, held_out_fraction, seed, config, device })?;
            println!(
                "trained on {} signals, held out {}; reconstruction MSE (normalised units): train {:.3e}, held-out {:.3e}; {:.1} s; checkpoint {}; loss curve {}",
                r.train_rows, r.held_out_rows, r.train_mse, r.held_out_mse, r.seconds, output.display(), r.curve.display()
            );
            Ok(())
        }
        Command::Train {
            task,
            bags,
            output,
            ground_truth,
            no_tactile,
            oracle_physics,
            touch_loss_weight,
            burn_in,
            shuffle_physics,
            held_object_particles,
            physics_init_std,
            physics_direct,
            tactile_checkpoint,
            epochs,
            batches_per_epoch,
            stride,
            validation_fraction,
            max_minutes,
            resume,
            push_band_m,
            all_steps,
            hidden_dim,
            lstm_objects_only,
            seed,
            threads,
            device,
        } => {
            let source = if ground_truth { dynamics_data::ParticleSource::GroundTruth } else { dynamics_data::ParticleSource::Tracked };
            let push_band_m = if all_steps { None } else { Some(dynamics_data::check_push_band(push_band_m)?) };
            let non_negative = |flag: &str, v: f64| match v.is_finite() && v >= 0.0 {
                true => Ok(()),
                false => Err(CliError::Usage(format!("{flag} must be a finite number >= 0, got {v}"))),
            };
            non_negative("--touch-loss-weight", touch_loss_weight)?;
            non_negative("--physics-init-std", physics_init_std)?;
            let train = robopack_model::training::TrainConfig { no_tactile, seed, stride, push_band_m, touch_loss_weight, burn_in, shuffle_physics_by_box: shuffle_physics, ..Default::default() };
            let args = train_dynamics::TrainArgs {
                task,
                bags,
                output: output.clone(),
                tactile_checkpoint,
                source,
                held_object_particles,
                physics_init_std,
                physics_direct,
                epochs,
                batches_per_epoch,
                validation_fraction,
                max_minutes,
                resume,
                device,
                train,
                oracle_physics,
                hidden_dim,
                lstm_tool_input: !lstm_objects_only,
                threads,
            };
            let r = train_dynamics::train(&args)?;
            println!(
                "trained {} epochs on {} windows ({} validation); best validation MSE {:.3} mm^2; {:.0} s in all; checkpoint {}; loss curve {}",
                r.epochs, r.train_windows, r.validation_windows, r.best_validation, r.seconds, output.display(), r.curve.display()
            );
            Ok(())
        }
        Command::EvalDynamics { ckpt, bags, ground_truth, history, push_band_m, all_steps, physics_reset, output, threads } => {
            let source = if ground_truth { dynamics_data::ParticleSource::GroundTruth } else { dynamics_data::ParticleSource::Tracked };
            let selection = if all_steps { Some(None) } else { push_band_m.map(dynamics_data::check_push_band).transpose()?.map(Some) };
            let table = eval_dynamics::evaluate(&eval_dynamics::EvalArgs { checkpoints: ckpt, bags, source, history, output: output.clone(), threads, selection, physics_reset })?;
            print!("{table}");
            if let Some(p) = output {
                println!("wrote {}", p.display());
            }
            Ok(())
        }
        Command::EvalLatents { ckpt, bags, ground_truth, output, steps, every, scatter_at, threads, mlp_probe, write_latents, from_first_motion } => {
            let source = if ground_truth { dynamics_data::ParticleSource::GroundTruth } else { dynamics_data::ParticleSource::Tracked };
            let r = eval_latents::evaluate(&eval_latents::LatentArgs { checkpoint: ckpt, bags, source, output, steps, every, scatter_at, threads, mlp: mlp_probe, write_latents, from_first_motion })?;
            println!(
                "linear probe of the physics latents over {} episodes, classes {:?}, {}-fold cross-validation (largest class {:.2}):",
                r.episodes, r.classes, r.folds, r.majority
            );
            let mlp_header = if mlp_probe { "  MLP(xi) / shuffled p95" } else { "" };
            println!("  step  accuracy(xi)  accuracy(xi-xi0)  accuracy(LSTM h)  accuracy(touch stats)  accuracy(per bubble)  accuracy(bubble force)  accuracy(motion stats)  shuffled mean/p95  |xi-xi0|  |xi|{mlp_header}");
            for p in &r.rows {
                let mlp = if mlp_probe { format!("  {:>12.2} / {:.2}", p.accuracy_mlp, p.mlp_shuffled_p95) } else { String::new() };
                println!(
                    "  {:>4}  {:>12.2}  {:>16.2}  {:>15.2}  {:>19.2}  {:>20.2}  {:>22.2}  {:>22.2}  {:>10.2} / {:.2}  {:>8.4}  {:.4}{mlp}",
                    p.step, p.accuracy, p.accuracy_change, p.accuracy_memory, p.accuracy_touch, p.accuracy_touch_per_tool, p.accuracy_force, p.accuracy_motion, p.shuffled_mean, p.shuffled_p95, p.change_norm, p.norm
                );
            }
            match (r.first_motion.first(), r.first_motion.get(r.first_motion.len() / 2), r.first_motion.last()) {
                (Some(lo), Some(median), Some(hi)) => println!(
                    "the objects first move ({} mm from their start) at history step {median} (median; {lo}-{hi} over {} of {} episodes): the steps before it touch nothing",
                    eval_latents::FIRST_MOTION_M * 1e3,
                    r.first_motion.len(),
                    r.episodes
                ),
                _ => println!("the objects do not move within the probed steps in any episode"),
            }
            if let (Some(lead), Some((moved, dropped))) = (from_first_motion, &r.aligned) {
                let median = moved.get(moved.len() / 2).map_or("none".to_string(), |m| m.to_string());
                println!(
                    "--from-first-motion {lead}: history step 0 is {lead} steps before each episode's objects first moved, which was at push-phase step {median} (median over {} episodes); {dropped} episodes that never moved them were dropped",
                    moved.len()
                );
            }
            for f in &r.files {
                println!("wrote {}", f.display());
            }
            Ok(())
        }
        Command::Track { bag, output, task, overlay, camera, frame } => {
            let r = track::track(&track::TrackArgs { bag, output: output.clone(), task, overlay, camera, frame })?;
            println!("tracked {} frame sets of {} in the bag ({} partial, {} skipped, {} bad messages); {:.1} ms per frame set", r.frames, r.camera_frame_sets, r.partial, r.skipped, r.bad_messages, r.mean_track_ms);
            match r.error.as_ref().and_then(|e| Some((e.mean_mm()?, e.p95_mm()?, e.errors.len(), e.max_motion_m))) {
                Some((mean, p95, n, motion)) => println!("tracking error vs /sim/particles over {n} frames: mean {mean:.2} mm, p95 {p95:.2} mm (largest true motion {:.1} mm)", 1000.0 * motion),
                None => println!("no /sim/particles ground truth: tracking error not measured"),
            }
            println!("wrote {}", output.display());
            if let Some(p) = r.overlay {
                println!("overlay {}", p.display());
            }
            Ok(())
        }
        Command::Sim { command: SimCommand::PushResponse { boxes, seed, seeds, support_friction, grip_stiffness_n_m, grip_angular_stiffness_nm_rad } } => {
            let mut world = collect::PushWorld { support_friction: collect::parse_support_friction(&support_friction)?, ..Default::default() };
            for (flag, value, field) in [
                ("--grip-stiffness-n-m", grip_stiffness_n_m, &mut world.grip.linear_stiffness_n_m),
                ("--grip-angular-stiffness-nm-rad", grip_angular_stiffness_nm_rad, &mut world.grip.angular_stiffness_nm_rad),
            ] {
                if let Some(v) = value {
                    if !(v.is_finite() && v > 0.0) {
                        return Err(CliError::Usage(format!("{flag} must be positive, got {v}")));
                    }
                    *field = v;
                }
            }
            let boxes = boxes
                .iter()
                .map(|b| sim::scene::BoxConfig::from_name(b).ok_or_else(|| CliError::Usage(format!("--boxes: unknown box '{b}' (box_1..box_4)"))))
                .collect::<Result<Vec<_>, _>>()?;
            print!("{}", collect::push_response_table(&boxes, seed, seeds, world)?);
            Ok(())
        }
        Command::Sim { command: SimCommand::Snapshot { task, scenario, seed, output } } => {
            let scenario = if task == "dense_packing" && scenario == "box_1" { "rows_2x3".to_string() } else { scenario };
            for f in sim_tools::snapshot(&task, &scenario, seed, &output)? {
                println!("{f}");
            }
            Ok(())
        }
        Command::Bag { command: BagCommand::Record { output, topics, all, duration_s, no_compression } } => {
            record(output, topics, all, duration_s, no_compression, &ros, node_runtime::shutdown_signal()).await
        }
        Command::Bag { command: BagCommand::Play { bag, rate, looped, topics, clock, delay_s } } => {
            if !(rate.is_finite() && rate > 0.0) {
                return Err(CliError::Usage(format!("--rate must be positive, got {rate}")));
            }
            if let Some(hz) = clock {
                if !(hz.is_finite() && hz > 0.0) {
                    return Err(CliError::Usage(format!("--clock must be a positive rate in Hz, got {hz}")));
                }
            }
            let delay = seconds("delay-s", delay_s)?;
            let args = bag::PlayArgs { bag, rate, looped, topics, clock_hz: clock, delay };
            bag::play(cli_node(&ros)?, args).await
        }
        Command::Interfaces { command: InterfacesCommand::List } => {
            registry::type_names().iter().for_each(|t| println!("{t}"));
            Ok(())
        }
        Command::Interfaces { command: InterfacesCommand::Show { type_name } } => {
            print!("{}", registry::full_definition(&type_name)?);
            Ok(())
        }
    }
}

fn main() -> ExitCode {
    let (ros, rest) = match RosArgs::from_env() {
        Ok(a) => a,
        Err(e) => {
            eprintln!("robopack: error: {e}");
            return ExitCode::from(2);
        }
    };
    let cli = Cli::parse_from(std::iter::once("robopack".to_string()).chain(rest));
    // The CLI's stdout is data; only warnings and errors go to stderr unless asked.
    node_runtime::logging::init(Some(ros.log_level.as_deref().unwrap_or("warn")));
    let rt = match tokio::runtime::Builder::new_multi_thread().worker_threads(2).enable_all().build() {
        Ok(rt) => rt,
        Err(e) => {
            eprintln!("robopack: error: cannot start the async runtime: {e}");
            return ExitCode::FAILURE;
        }
    };
    // The model commands allocate and free tensor buffers of a few MiB per layer and step: keep
    // them on malloc's heap instead of a fresh mmap each time (2x faster rollouts measured).
    if matches!(cli.command, Command::TrainTactile { .. } | Command::Train { .. } | Command::EvalDynamics { .. } | Command::EvalLatents { .. }) {
        robopack_model::alloc::keep_freed_memory();
    }
    let result = rt.block_on(async {
        match cli.command {
            // The launcher stops its children and the recorder finishes its bag on a signal:
            // cancelling them would leave processes running or a bag without its summary.
            command @ (Command::Launch { .. } | Command::Bag { command: BagCommand::Record { .. } }) => run(command, ros).await,
            // Offline work runs synchronously on this thread: a signal handler could never
            // interrupt it, so none is installed and Ctrl-C / SIGTERM stop it the default way
            // (training keeps what its last finished epoch saved).
            command @ (Command::Collect { .. }
            | Command::TrainTactile { .. }
            | Command::Train { .. }
            | Command::EvalDynamics { .. }
            | Command::EvalLatents { .. }
            | Command::Track { .. }
            | Command::Sim { .. }) => run(command, ros).await,
            command => tokio::select! {
                r = run(command, ros) => r,
                _ = node_runtime::shutdown_signal() => Ok(()),
            },
        }
    });
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(CliError::Usage(m)) => {
            eprintln!("robopack: error: {}", m.replace('\n', " "));
            ExitCode::from(2)
        }
        Err(CliError::Runtime(e)) => {
            eprintln!("robopack: error: {}", format!("{e:#}").replace('\n', " "));
            ExitCode::FAILURE
        }
    }
}
