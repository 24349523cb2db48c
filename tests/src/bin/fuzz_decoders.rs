//! Runs the decoder fuzz targets (`robopack_tests::fuzz`) for many inputs:
//!
//! ```text
//! cargo run --release -p robopack_tests --bin fuzz_decoders -- --inputs 1000000 --seed 1 [--only NAME] [--findings DIR]
//! ```
//!
//! Prints one line per target (inputs, accepted, rejected, panics, broken properties, time,
//! slowest input), the largest single allocation and the peak heap, and writes the first
//! finding of each target to `--findings` (default `target/fuzz_findings`). A watchdog aborts
//! with the current input saved when one input runs for more than 10 s (a hang), and an
//! allocation above 1 GiB aborts the same way (memory must stay bounded by the input).
//! Exits with 1 when anything was found.

use std::alloc::{GlobalAlloc, Layout, System};
use std::path::PathBuf;
use std::sync::atomic::{AtomicU64, AtomicUsize, Ordering};
use std::sync::{Arc, Mutex};
use std::time::Duration;

use robopack_tests::fuzz::{fuzz, targets};

/// The largest allocation any input may make.
const ALLOCATION_LIMIT: usize = 1 << 30;

/// The system allocator, with the largest single allocation and the live and peak bytes kept.
struct Counting;

static LARGEST: AtomicUsize = AtomicUsize::new(0);
static LIVE: AtomicUsize = AtomicUsize::new(0);
static PEAK: AtomicUsize = AtomicUsize::new(0);
/// The findings directory and the input being run, where an abort saves it.
type AbortReport = Option<(PathBuf, Arc<Mutex<Vec<u8>>>)>;
static FINDINGS: Mutex<AbortReport> = Mutex::new(None);

fn note(size: usize) {
    LARGEST.fetch_max(size, Ordering::Relaxed);
    let live = LIVE.fetch_add(size, Ordering::Relaxed) + size;
    PEAK.fetch_max(live, Ordering::Relaxed);
}

unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        if layout.size() > ALLOCATION_LIMIT {
            abort_with_input(&format!("an allocation of {} bytes", layout.size()));
        }
        note(layout.size());
        // SAFETY: the caller's layout is passed on unchanged.
        unsafe { System.alloc(layout) }
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        LIVE.fetch_sub(layout.size(), Ordering::Relaxed);
        // SAFETY: `ptr` came from `System` with this layout.
        unsafe { System.dealloc(ptr, layout) }
    }
    unsafe fn alloc_zeroed(&self, layout: Layout) -> *mut u8 {
        if layout.size() > ALLOCATION_LIMIT {
            abort_with_input(&format!("an allocation of {} bytes", layout.size()));
        }
        note(layout.size());
        // SAFETY: as `alloc`.
        unsafe { System.alloc_zeroed(layout) }
    }
    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        if new_size > ALLOCATION_LIMIT {
            abort_with_input(&format!("a reallocation to {new_size} bytes"));
        }
        LIVE.fetch_sub(layout.size(), Ordering::Relaxed);
        note(new_size);
        // SAFETY: as `dealloc` and `alloc`.
        unsafe { System.realloc(ptr, layout, new_size) }
    }
}

#[global_allocator]
static ALLOCATOR: Counting = Counting;

/// Saves the input being run and aborts (from the allocator or the watchdog, where unwinding
/// is not possible). Writes with plain file calls; the input copy is the one allocation.
fn abort_with_input(why: &str) -> ! {
    if let Ok(guard) = FINDINGS.try_lock() {
        if let Some((dir, current)) = guard.as_ref() {
            if let Ok(input) = current.try_lock() {
                let path = dir.join("abort.bin");
                let _ = std::fs::write(&path, &*input);
                eprintln!("fuzz_decoders: {why}; input saved to {}", path.display());
            }
        }
    }
    eprintln!("fuzz_decoders: aborting: {why}\n{}", std::backtrace::Backtrace::force_capture());
    std::process::abort();
}

struct Args {
    inputs: u64,
    seed: u64,
    only: Option<String>,
    findings: PathBuf,
}

fn parse_args() -> Result<Args, String> {
    let mut a = Args { inputs: 1_000_000, seed: 1, only: None, findings: PathBuf::from("target/fuzz_findings") };
    let mut it = std::env::args().skip(1);
    while let Some(flag) = it.next() {
        let mut value = || it.next().ok_or(format!("{flag} needs a value"));
        match flag.as_str() {
            "--inputs" => a.inputs = value()?.parse().map_err(|e| format!("--inputs: {e}"))?,
            "--seed" => a.seed = value()?.parse().map_err(|e| format!("--seed: {e}"))?,
            "--only" => a.only = Some(value()?),
            "--findings" => a.findings = PathBuf::from(value()?),
            "--bench" => {} // passed by `cargo bench`-style runners; nothing to do
            other => return Err(format!("unknown argument {other} (--inputs N --seed S --only NAME --findings DIR)")),
        }
    }
    Ok(a)
}

fn main() {
    let args = match parse_args() {
        Ok(a) => a,
        Err(e) => {
            eprintln!("fuzz_decoders: {e}");
            std::process::exit(2);
        }
    };
    std::fs::create_dir_all(&args.findings).expect("creating the findings directory");
    let current = Arc::new(Mutex::new(Vec::new()));
    *FINDINGS.lock().expect("not poisoned") = Some((args.findings.clone(), current.clone()));
    let progress = Arc::new(AtomicU64::new(0));
    {
        // A hang: no input finished for 10 s.
        let progress = progress.clone();
        std::thread::spawn(move || {
            let mut last = progress.load(Ordering::Relaxed);
            loop {
                std::thread::sleep(Duration::from_secs(10));
                let now = progress.load(Ordering::Relaxed);
                if now == last {
                    abort_with_input("one input ran for more than 10 s");
                }
                last = now;
            }
        });
    }
    let mut found = 0;
    let (mut total, mut seconds) = (0u64, 0.0);
    for (i, t) in targets().iter().enumerate() {
        if args.only.as_ref().is_some_and(|o| !t.name.contains(o.as_str())) {
            continue;
        }
        let o = fuzz(t, args.inputs, args.seed.wrapping_add(i as u64), Some(&progress), Some(&current));
        println!("{}", o.line());
        total += o.inputs;
        seconds += o.elapsed.as_secs_f64();
        if let Some((why, input)) = &o.first_finding {
            found += 1;
            let name: String = t.name.chars().map(|c| if c.is_ascii_alphanumeric() { c } else { '_' }).collect();
            let path = args.findings.join(format!("{name}.bin"));
            std::fs::write(&path, input).expect("writing a finding");
            println!("    first finding: {why}\n    input ({} bytes) saved to {}", input.len(), path.display());
        }
    }
    println!(
        "{total} inputs in {seconds:.1} s; largest single allocation {:.1} MiB, peak heap {:.1} MiB",
        LARGEST.load(Ordering::Relaxed) as f64 / (1 << 20) as f64,
        PEAK.load(Ordering::Relaxed) as f64 / (1 << 20) as f64
    );
    if found > 0 {
        std::process::exit(1);
    }
}
