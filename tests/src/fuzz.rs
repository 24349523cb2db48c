//! Fuzzing of every decoder that reads bytes from outside: CDR of each registered message type,
//! the PointCloud2 and image views, the bag reader, `bag info --verify` and `bag reindex` on
//! mutated MCAP files, the YAML -> message path of `robopack pub`, and parameter files.
//!
//! Each [`Target`] starts from valid encodings (its seeds) and feeds its decoder inputs made by
//! a seeded [`Mutator`] (bit flips, interesting values written over length fields, truncation,
//! splices of other seeds, repeats, random bytes) or, for the views, by generating the message
//! structs with random sizes. A decoder may reject an input; it must not panic, and where the
//! decoder's output has a checkable property the target checks it too (a decoded message
//! re-encodes to a message that decodes to the same bytes; a reindexed bag reads back whole).
//! [`fuzz`] runs one target under `catch_unwind` and counts what happened.
//!
//! `src/bin/fuzz_decoders.rs` runs millions of inputs (release build, with a watchdog for hangs
//! and a cap on single allocations); the unit tests below run a few thousand of each target.

use std::cell::RefCell;
use std::panic::{catch_unwind, AssertUnwindSafe};
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::Once;
use std::time::{Duration, Instant};

use msgs::registry::{self, MessageVisitor};
use msgs::sensor_msgs::{Image, PointCloud2, PointField};
use msgs::{cdr, qos, RosMessage};
use node_runtime::names::Names;
use node_runtime::params::Params;
use node_runtime::{NodeConfig, RosArgs};
use rand_chacha::rand_core::{RngCore, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rosbag2::{Bag, BagWriter, WriterOptions};

/// Inputs are kept below this size: large enough for several MCAP chunks, small enough that a
/// repeat mutation cannot grow an input without bound.
const MAX_INPUT: usize = 1 << 20;

/// Makes inputs from seeds, deterministically for a seed.
pub struct Mutator {
    rng: ChaCha8Rng,
}

/// Values that break length and count fields: zero, one, sign and width boundaries, 4e9.
const INTERESTING_U32: [u32; 8] = [0, 1, 0x7f, 0x7fff_ffff, 0x8000_0000, 0xffff_ffff, 4_000_000_000, 0x0001_0000];
const INTERESTING_U64: [u64; 6] = [0, 1, u64::MAX, 1 << 63, 1 << 40, 0xffff_ffff];

impl Mutator {
    pub fn new(seed: u64) -> Mutator {
        Mutator { rng: ChaCha8Rng::seed_from_u64(seed) }
    }

    /// Uniform in `0..n` (`n` > 0).
    pub fn below(&mut self, n: usize) -> usize {
        (self.rng.next_u64() % n as u64) as usize
    }

    pub fn next_u32(&mut self) -> u32 {
        self.rng.next_u32()
    }

    fn bytes(&mut self, n: usize) -> Vec<u8> {
        let mut v = vec![0u8; n];
        self.rng.fill_bytes(&mut v);
        v
    }

    /// An input made from one of `seeds` by one to four mutations, or (1 in 32) random bytes.
    /// `tokens` are inserted whole (YAML syntax for text decoders).
    pub fn mutate(&mut self, seeds: &[Vec<u8>], tokens: &[&[u8]]) -> Vec<u8> {
        if seeds.is_empty() || self.below(32) == 0 {
            let n = self.below(512);
            return self.bytes(n);
        }
        let mut v = seeds[self.below(seeds.len())].clone();
        for _ in 0..1 + self.below(4) {
            let len = v.len();
            match self.below(10) {
                0 | 1 if len > 0 => {
                    let i = self.below(len);
                    v[i] ^= 1 << self.below(8);
                }
                2 if len > 0 => {
                    let i = self.below(len);
                    v[i] = [0u8, 0xff, 0x7f, 0x80, b'0', b'\n'][self.below(6)];
                }
                3 if len >= 4 => {
                    // Length prefixes in CDR are 4-aligned; elsewhere anything goes.
                    let mut i = self.below(len - 3);
                    if self.below(2) == 0 {
                        i &= !3;
                    }
                    let x = match self.below(3) {
                        0 => INTERESTING_U32[self.below(INTERESTING_U32.len())],
                        1 => (len as u32).wrapping_add(self.below(9) as u32).wrapping_sub(4),
                        _ => self.next_u32(),
                    };
                    v[i..i + 4].copy_from_slice(&x.to_le_bytes());
                }
                4 if len >= 8 => {
                    let i = self.below(len - 7);
                    let x = INTERESTING_U64[self.below(INTERESTING_U64.len())];
                    v[i..i + 8].copy_from_slice(&x.to_le_bytes());
                }
                5 => v.truncate(self.below(len + 1)),
                6 if len > 0 => {
                    let a = self.below(len);
                    let b = (a + 1 + self.below(64)).min(len);
                    v.drain(a..b);
                }
                7 => {
                    let at = self.below(len + 1);
                    let ins = if !tokens.is_empty() && self.below(2) == 0 {
                        tokens[self.below(tokens.len())].to_vec()
                    } else {
                        let n = 1 + self.below(16);
                        self.bytes(n)
                    };
                    v.splice(at..at, ins);
                }
                8 => {
                    // Splice: the head of this input, the tail of another seed.
                    let other = &seeds[self.below(seeds.len())];
                    let at = self.below(len + 1);
                    let from = self.below(other.len() + 1);
                    v.truncate(at);
                    v.extend_from_slice(&other[from..]);
                }
                _ if len > 0 => {
                    // Repeat a range (deep nesting, long sequences).
                    let a = self.below(len);
                    let b = (a + 1 + self.below(32)).min(len);
                    let piece = v[a..b].to_vec();
                    for _ in 0..1 + self.below(8) {
                        v.splice(b..b, piece.iter().copied());
                    }
                }
                _ => {}
            }
            v.truncate(MAX_INPUT);
        }
        v
    }
}

/// What a decoder made of an input it did not panic on.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Verdict {
    Accepted,
    Rejected,
    /// The decoder returned, but broke a property the target checks.
    Broken(String),
}

type Run = Box<dyn Fn(&[u8]) -> Verdict>;
type Generate = Box<dyn Fn(&mut Mutator) -> Vec<u8>>;

/// One decoder with its seeds.
pub struct Target {
    pub name: String,
    pub seeds: Vec<Vec<u8>>,
    tokens: &'static [&'static [u8]],
    /// Makes half of the inputs when set (the views: random sizes are more telling than bytes).
    generate: Option<Generate>,
    run: Run,
}

/// What [`fuzz`] found.
#[derive(Debug, Clone)]
pub struct Outcome {
    pub target: String,
    pub inputs: u64,
    pub accepted: u64,
    pub rejected: u64,
    pub panics: u64,
    pub broken: u64,
    /// The first panic or broken property: its message and input.
    pub first_finding: Option<(String, Vec<u8>)>,
    pub elapsed: Duration,
    pub slowest: Duration,
}

impl Outcome {
    pub fn line(&self) -> String {
        format!(
            "{:<44} {:>9} inputs {:>9} accepted {:>9} rejected {:>3} panics {:>3} broken  {:>7.1} s  slowest {:>7.2} ms",
            self.target,
            self.inputs,
            self.accepted,
            self.rejected,
            self.panics,
            self.broken,
            self.elapsed.as_secs_f64(),
            self.slowest.as_secs_f64() * 1e3
        )
    }
}

thread_local! {
    /// The message of the last panic on this thread while fuzzing; `None` when not fuzzing.
    static PANIC: RefCell<Option<String>> = const { RefCell::new(None) };
}

/// A panic hook that keeps the message of panics caught by [`fuzz`] (instead of printing each)
/// and passes every other panic to the hook that was there before.
fn install_panic_hook() {
    static ONCE: Once = Once::new();
    ONCE.call_once(|| {
        let previous = std::panic::take_hook();
        std::panic::set_hook(Box::new(move |info| {
            let fuzzing = PANIC.with(|p| p.borrow().is_some());
            if fuzzing {
                let location = info.location().map(|l| format!(" at {}:{}", l.file(), l.line())).unwrap_or_default();
                let payload = info.payload();
                let msg = payload.downcast_ref::<&str>().map(|s| s.to_string()).or_else(|| payload.downcast_ref::<String>().cloned()).unwrap_or_default();
                PANIC.with(|p| *p.borrow_mut() = Some(format!("{msg}{location}")));
            } else {
                previous(info);
            }
        }));
    });
}

/// Runs `inputs` inputs of `target` from `seed`. `progress` counts inputs done (a watchdog
/// reads it); `current` receives each input before it runs (so a hang can be reported).
pub fn fuzz(target: &Target, inputs: u64, seed: u64, progress: Option<&AtomicU64>, current: Option<&std::sync::Mutex<Vec<u8>>>) -> Outcome {
    install_panic_hook();
    let mut m = Mutator::new(seed);
    let mut out = Outcome { target: target.name.clone(), inputs, accepted: 0, rejected: 0, panics: 0, broken: 0, first_finding: None, elapsed: Duration::ZERO, slowest: Duration::ZERO };
    let start = Instant::now();
    for i in 0..inputs {
        let input = match &target.generate {
            Some(g) if i % 2 == 0 => g(&mut m),
            _ => m.mutate(&target.seeds, target.tokens),
        };
        if let Some(c) = current {
            *c.lock().unwrap_or_else(|e| e.into_inner()) = input.clone();
        }
        PANIC.with(|p| *p.borrow_mut() = Some(String::new()));
        let t = Instant::now();
        let verdict = catch_unwind(AssertUnwindSafe(|| (target.run)(&input)));
        out.slowest = out.slowest.max(t.elapsed());
        let message = PANIC.with(|p| p.borrow_mut().take()).unwrap_or_default();
        match verdict {
            Ok(Verdict::Accepted) => out.accepted += 1,
            Ok(Verdict::Rejected) => out.rejected += 1,
            Ok(Verdict::Broken(why)) => {
                out.broken += 1;
                out.first_finding.get_or_insert((why, input));
            }
            Err(_) => {
                out.panics += 1;
                out.first_finding.get_or_insert((format!("panic: {message}"), input));
            }
        }
        if let Some(p) = progress {
            p.fetch_add(1, Ordering::Relaxed);
        }
    }
    out.elapsed = start.elapsed();
    out
}

fn verdict<T, E>(r: &Result<T, E>) -> Verdict {
    if r.is_ok() {
        Verdict::Accepted
    } else {
        Verdict::Rejected
    }
}

/// Decodes as the visited type; on success, re-encodes and checks that the encoding decodes to
/// the same encoding again (the wire form is stable).
struct DecodeReencode<'a>(&'a [u8]);
impl MessageVisitor for DecodeReencode<'_> {
    type Output = Verdict;
    fn visit<M: RosMessage>(self) -> Verdict {
        let Ok(m) = cdr::decode::<M>(self.0) else {
            return Verdict::Rejected;
        };
        let once = match cdr::encode(&m) {
            Ok(b) => b,
            Err(e) => return Verdict::Broken(format!("decoded but cannot re-encode: {e}")),
        };
        match cdr::decode::<M>(&once).map(|again| cdr::encode(&again)) {
            Ok(Ok(twice)) if twice == once => Verdict::Accepted,
            _ => Verdict::Broken("a re-encoded message does not decode to itself".into()),
        }
    }
}

/// The encodings of the sample messages of `type_name` (tests' shared samples) and of its
/// default value.
fn cdr_seeds(type_name: &str) -> Vec<Vec<u8>> {
    let mut seeds = vec![registry::yaml_to_cdr(type_name, "{}").expect("every registered type has a default")];
    for (_, t, yaml) in crate::sample_messages_yaml() {
        if t == type_name {
            seeds.push(registry::yaml_to_cdr(t, yaml).expect("samples encode"));
        }
    }
    seeds
}

fn cdr_target(type_name: &'static str) -> Target {
    Target {
        name: format!("cdr {type_name}"),
        seeds: cdr_seeds(type_name),
        tokens: &[],
        generate: None,
        run: Box::new(move |input| {
            // The CLI's echo path (CDR -> YAML) and the typed decode with its re-encoding.
            let _ = registry::cdr_to_yaml(type_name, input);
            registry::visit(type_name, DecodeReencode(input)).unwrap_or(Verdict::Rejected)
        }),
    }
}

/// A size that is sometimes small, sometimes at a boundary, sometimes huge.
fn size(m: &mut Mutator) -> u32 {
    match m.below(6) {
        0 => INTERESTING_U32[m.below(INTERESTING_U32.len())],
        1 => m.next_u32(),
        _ => m.below(40) as u32,
    }
}

fn random_cloud(m: &mut Mutator) -> Vec<u8> {
    let names = ["x", "y", "z", "object", "q_w", ""];
    let fields = (0..m.below(6)).map(|_| PointField { name: names[m.below(names.len())].into(), offset: size(m), datatype: m.below(10) as u8, count: size(m) }).collect();
    let data_len = m.below(2048);
    let cloud = PointCloud2 { height: size(m), width: size(m), fields, is_bigendian: m.below(8) == 0, point_step: size(m), row_step: size(m), data: m.bytes(data_len), ..Default::default() };
    cdr::encode(&cloud).expect("clouds encode")
}

/// The cloud views: layout check, columns of each scalar type, x/y/z.
fn run_cloud(input: &[u8]) -> Verdict {
    let Ok(c) = cdr::decode::<PointCloud2>(input) else {
        return Verdict::Rejected;
    };
    let _ = c.len();
    let _ = c.check_layout();
    let _ = c.read_column::<u32>("object");
    let _ = c.read_column::<f64>("x");
    let _ = c.read_column::<u8>("z");
    let xyz = c.read_xyz();
    if let Ok(p) = &xyz {
        if p.len() != c.len() {
            return Verdict::Broken(format!("read_xyz gave {} points for a {} x {} cloud", p.len(), c.width, c.height));
        }
    }
    verdict(&xyz)
}

fn random_image(m: &mut Mutator) -> Vec<u8> {
    let encodings = ["16UC1", "32FC2", "mono8", "rgb8", "bgr8", ""];
    let data_len = m.below(4096);
    let img = Image {
        height: size(m),
        width: size(m),
        encoding: encodings[m.below(encodings.len())].into(),
        is_bigendian: (m.below(8) == 0) as u8,
        step: size(m),
        data: m.bytes(data_len),
        ..Default::default()
    };
    cdr::encode(&img).expect("images encode")
}

fn image_seeds() -> Vec<Vec<u8>> {
    let image =
        |encoding: &str, w: u32, h: u32, bpp: u32| Image { width: w, height: h, encoding: encoding.into(), step: w * bpp, data: (0..w * h * bpp).map(|i| i as u8).collect(), ..Default::default() };
    [image("16UC1", 4, 3, 2), image("32FC2", 3, 2, 8), image("mono8", 5, 2, 1), image("rgb8", 2, 2, 3)].iter().map(|i| cdr::encode(i).expect("images encode")).collect()
}

/// Every view of an image: the layout check, the tracker's decoders (with intrinsics of the
/// image's own size, so that only the layout decides), the tactile views read at every pixel.
fn run_image(input: &[u8]) -> Verdict {
    let Ok(img) = cdr::decode::<Image>(input) else {
        return Verdict::Rejected;
    };
    let _ = img.pixel_count();
    for bpp in [1, 2, 3, 8] {
        let _ = img.check_layout(bpp);
    }
    let pixels = img.width as usize * img.height as usize;
    let mut any = false;
    // The tracker takes the size from the camera_info, which it checks (no empty images).
    let info = msgs::sensor_msgs::CameraInfo { width: img.width, height: img.height, k: [1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0], ..Default::default() };
    let checks: Vec<(Result<usize, tracker::TrackerError>, usize)> = match tracker::Intrinsics::from_camera_info(&info, "/fuzz") {
        Ok(k) => vec![
            (tracker::image::depth_metres(&img, "/fuzz", &k).map(|v| v.len()), pixels),
            (tracker::image::labels(&img, "/fuzz", &k).map(|v| v.len()), pixels),
            (tracker::image::rgb_unit(&img, "/fuzz", &k).map(|v| v.len()), pixels.saturating_mul(3)),
        ],
        Err(_) => Vec::new(),
    };
    for (got, want) in checks {
        match got {
            Ok(n) if n != want => return Verdict::Broken(format!("{n} values from a {} x {} image", img.width, img.height)),
            Ok(_) => any = true,
            Err(_) => {}
        }
    }
    if let Ok(d) = tactile::image::DepthView::new(&img, "/fuzz") {
        any = true;
        for v in 0..d.height() {
            for u in 0..d.width() {
                let _ = d.metres(u, v);
            }
        }
    }
    if let Ok(f) = tactile::image::FlowView::new(&img, "/fuzz") {
        any = true;
        for v in 0..f.height() {
            for u in 0..f.width() {
                let _ = f.at(u, v);
            }
        }
    }
    if any {
        Verdict::Accepted
    } else {
        Verdict::Rejected
    }
}

/// A scratch directory on tmpfs where there is one (a million small files).
fn scratch(name: &str) -> PathBuf {
    let shm = Path::new("/dev/shm");
    let base = if shm.is_dir() { shm.to_path_buf() } else { std::env::temp_dir() };
    base.join(format!("robopack_fuzz_{name}_{}", std::process::id()))
}

/// Small bags: two topics over three chunks (zstd), the same uncompressed, one cut in its last
/// chunk as a killed recorder leaves it, and the rosbag2 bags in ../shared when present.
fn bag_seeds() -> Vec<Vec<u8>> {
    let dir = scratch("seed");
    let mut seeds = Vec::new();
    for compress in [true, false] {
        let _ = std::fs::remove_dir_all(&dir);
        let mut w = BagWriter::create(&dir, WriterOptions { compress, ..Default::default() }).expect("scratch bag");
        for i in 0..12u32 {
            w.write("/chatter", &qos::RELIABLE, 1_000 + i as u64, &msgs::std_msgs::String { data: format!("message {i}") }).expect("write");
            w.write("/robopack/action", &qos::RELIABLE, 1_000 + i as u64, &msgs::robopack_msgs::ExecutedAction { step: i, ..Default::default() }).expect("write");
            if i % 4 == 3 {
                w.flush().expect("flush");
            }
        }
        w.finish().expect("finish");
        let file = std::fs::read(dir.join(format!("{}_0.mcap", dir.file_name().unwrap().to_string_lossy()))).expect("seed bag");
        if compress {
            seeds.push(file[..file.len() * 3 / 4].to_vec());
        }
        seeds.push(file);
    }
    let _ = std::fs::remove_dir_all(&dir);
    let shared = crate::workspace_root().join("../shared/data/rosbag2");
    for f in ["talker/talker.mcap", "cdr_test/cdr_test_0.mcap"] {
        if let Ok(b) = std::fs::read(shared.join(f)) {
            seeds.push(b);
        }
    }
    seeds
}

/// The bag reader (info, messages), `verify`, and `reindex`, whose result must read back whole.
fn bag_target() -> Target {
    let dir = scratch("bag");
    Target {
        name: "bag reader, verify, reindex (MCAP)".into(),
        seeds: bag_seeds(),
        tokens: &[],
        generate: None,
        run: Box::new(move |input| {
            let verdict = read_and_reindex(&dir, input);
            let _ = std::fs::remove_dir_all(&dir);
            verdict
        }),
    }
}

/// The bag target's run on one input, in the scratch directory `dir`.
fn read_and_reindex(dir: &Path, input: &[u8]) -> Verdict {
    let _ = std::fs::remove_dir_all(dir);
    std::fs::create_dir_all(dir).expect("scratch directory");
    let file = dir.join("fuzz_0.mcap");
    std::fs::write(&file, input).expect("scratch file");
    let read = Bag::open(&file).and_then(|b| Ok((b.info()?, b.messages()?)));
    let checks = Bag::open(&file).and_then(|b| b.verify());
    let Ok(report) = rosbag2::reindex(dir) else {
        return verdict(&read);
    };
    let readable = report.files.iter().map(|f| f.check.messages).sum::<u64>();
    match Bag::open(dir).and_then(|b| Ok((b.info()?, b.messages()?.len()))) {
        Ok((info, n)) if info.message_count == readable && n as u64 == readable => {}
        Ok((info, n)) => return Verdict::Broken(format!("reindex kept {readable} readable messages; the bag reads {} ({n})", info.message_count)),
        Err(e) => return Verdict::Broken(format!("the reindexed bag does not read: {e}")),
    }
    if let Ok(c) = checks {
        if c.iter().map(|f| f.messages).sum::<u64>() != readable {
            return Verdict::Broken("verify and reindex disagree".into());
        }
    }
    Verdict::Accepted
}

/// YAML syntax to insert: structure, anchors and aliases (exponential expansion), tags,
/// numbers at and past their types' ends.
const YAML_TOKENS: &[&[u8]] = &[
    b"[",
    b"]",
    b"{",
    b"}",
    b": ",
    b"- ",
    b", ",
    b"\n",
    b"  ",
    b"'",
    b"\"",
    b"&a ",
    b"*a",
    b"<<: *a",
    b"!!binary ",
    b"!!str ",
    b"~",
    b".nan",
    b"-.inf",
    b"1e309",
    b"-9223372036854775809",
    b"18446744073709551616",
    b"4294967296",
    b"-1",
    b"0x7fffffff",
    b"? ",
    b"|\n",
    b"---\n",
    b"ros__parameters",
    b"/**",
    b"\t",
    b"\xff",
];

/// The texts `robopack pub` is given: a byte naming the type (its index in the registry), then
/// the YAML; each sample, plus alias bombs and deep nesting.
fn yaml_seeds() -> Vec<Vec<u8>> {
    let index = |t: &str| registry::type_names().iter().position(|n| *n == t).expect("a registered type") as u8;
    let seed = |t: &str, yaml: &str| [vec![index(t)], yaml.as_bytes().to_vec()].concat();
    let mut seeds: Vec<Vec<u8>> = crate::sample_messages_yaml().iter().map(|(_, t, y)| seed(t, y)).collect();
    seeds.push(seed("std_msgs/msg/String", "{data: &a [*a, *a]}"));
    seeds.push(seed("std_msgs/msg/Float32MultiArray", "a: &a [0,0,0,0,0,0,0,0]\nb: &b [*a,*a,*a,*a,*a,*a,*a,*a]\nc: &c [*b,*b,*b,*b,*b,*b,*b,*b]\ndata: [*c,*c,*c,*c,*c,*c,*c,*c]"));
    seeds.push(seed("geometry_msgs/msg/Pose", &format!("{}{}", "[".repeat(200), "]".repeat(200))));
    seeds
}

/// YAML -> CDR of the type the first byte names, as `robopack pub TOPIC TYPE YAML` does; what
/// it encodes must decode.
fn yaml_target() -> Target {
    let types = registry::type_names();
    Target {
        name: "yaml -> cdr (robopack pub)".into(),
        seeds: yaml_seeds(),
        tokens: YAML_TOKENS,
        generate: None,
        run: Box::new(move |input| {
            let Some((&which, text)) = input.split_first() else {
                return Verdict::Rejected;
            };
            let type_name = types[which as usize % types.len()];
            match registry::yaml_to_cdr(type_name, &String::from_utf8_lossy(text)) {
                Ok(bytes) => match registry::cdr_to_yaml(type_name, &bytes) {
                    Ok(_) => Verdict::Accepted,
                    Err(e) => Verdict::Broken(format!("pub encodes what echo cannot decode: {e}")),
                },
                Err(_) => Verdict::Rejected,
            }
        }),
    }
}

/// A config with the field kinds the nodes use.
#[derive(Debug, Default, serde::Deserialize)]
#[serde(default, deny_unknown_fields)]
struct FuzzConfig {
    rate_hz: f64,
    samples: u32,
    frame_id: String,
    extrinsics: std::collections::BTreeMap<String, Vec<f64>>,
    planner: FuzzPlanner,
    use_tactile: bool,
}

#[derive(Debug, Default, serde::Deserialize)]
#[serde(default, deny_unknown_fields)]
struct FuzzPlanner {
    horizon: u32,
    gamma: f64,
}

impl NodeConfig for FuzzConfig {}

/// The nodes' parameter files in the checkout, and one with every field kind.
fn params_seeds() -> Vec<Vec<u8>> {
    let mut seeds = vec![b"rate_hz:=20.0\n/**:\n  ros__parameters:\n    samples: 400\n    planner.horizon: 20\nfuzz_node:\n  ros__parameters:\n    frame_id: base\n    extrinsics: {cam_0: [1, 0, 0, 0]}\n    planner: {gamma: 0.5}\n    use_tactile: true\n".to_vec()];
    if let Ok(dirs) = std::fs::read_dir(crate::workspace_root().join("nodes")) {
        let mut files: Vec<PathBuf> = dirs.flatten().flat_map(|d| std::fs::read_dir(d.path().join("config")).into_iter().flatten().flatten().map(|f| f.path())).collect();
        files.sort();
        for f in files {
            if let Ok(text) = std::fs::read_to_string(&f) {
                seeds.push(format!("samples:=1\n{text}").into_bytes());
            }
        }
    }
    seeds
}

/// A parameters file and a `-p` override (`first line\nfile`) merged and read into a config.
fn params_target() -> Target {
    Target {
        name: "params file + -p override".into(),
        seeds: params_seeds(),
        tokens: YAML_TOKENS,
        generate: None,
        run: Box::new(|input| {
            let text = String::from_utf8_lossy(input);
            let (assignment, file) = text.split_once('\n').unwrap_or(("", &text));
            let Ok((args, _)) = RosArgs::parse(["--ros-args", "-p", assignment, "-r", "__node:=fuzz_node"]) else {
                return Verdict::Rejected;
            };
            let Ok(names) = Names::new("fuzz_node", &args) else {
                return Verdict::Rejected;
            };
            let Ok(mut params) = Params::collect(&names, &args) else {
                return Verdict::Rejected;
            };
            if params.merge_text(file, &names).is_err() {
                return Verdict::Rejected;
            }
            verdict(&params.to_config::<FuzzConfig>())
        }),
    }
}

/// Every target: one per registered message type's CDR, then the views, bags, YAML and params.
pub fn targets() -> Vec<Target> {
    let mut all: Vec<Target> = registry::type_names().into_iter().map(cdr_target).collect();
    let mut clouds: Vec<Vec<u8>> = vec![cdr::encode(&crate::Fixture::standard().particles()).expect("fixture cloud")];
    clouds.extend(cdr_seeds(PointCloud2::TYPE_NAME));
    all.push(Target { name: "PointCloud2 views".into(), seeds: clouds, tokens: &[], generate: Some(Box::new(random_cloud)), run: Box::new(run_cloud) });
    all.push(Target { name: "Image views (tracker, tactile)".into(), seeds: image_seeds(), tokens: &[], generate: Some(Box::new(random_image)), run: Box::new(run_image) });
    all.push(bag_target());
    all.push(yaml_target());
    all.push(params_target());
    all
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A short run of each target (the full runs are `fuzz_decoders`' job): no panic, no
    /// broken property. 2000 inputs each, 300 for the bag target (it writes files).
    #[test]
    fn every_decoder_survives_a_short_fuzz_run() {
        let mut failures = Vec::new();
        for t in targets() {
            let n = if t.name.starts_with("bag") { 300 } else { 2000 };
            let o = fuzz(&t, n, 7, None, None);
            if let Some((why, input)) = &o.first_finding {
                failures.push(format!("{}\n  {why}\n  input ({} bytes): {:02x?}", o.line(), input.len(), &input[..input.len().min(256)]));
            }
        }
        assert!(failures.is_empty(), "{}", failures.join("\n"));
    }

    #[test]
    fn the_mutator_is_deterministic_for_a_seed() {
        let seeds = vec![b"hello world".to_vec(), vec![0u8; 32]];
        let run = |s| {
            let mut m = Mutator::new(s);
            (0..50).map(|_| m.mutate(&seeds, YAML_TOKENS)).collect::<Vec<_>>()
        };
        assert_eq!(run(3), run(3));
        assert_ne!(run(3), run(4));
    }
}
