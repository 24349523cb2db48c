//! Fused CPU kernels for the graph network's per-edge work at inference (the planner's rollout
//! and the estimator node's step).
//!
//! Per edge and propagation step, the network adds three rows (the edge's own first-layer part
//! and its receiver's and sender's, gathered), applies the activation, multiplies by one matrix,
//! applies the activation again and averages into the receiver. As separate libtorch ops that
//! is two gathers, two additions, two activations and a scatter-add, each reading and writing an
//! `[E, H]` tensor (hundreds of MB for the planner's 400 paths): measured here with 2 threads,
//! the elementwise ops took three times as long as the matrix product in bfloat16. These kernels
//! do the gather-add-activation in one pass (one read of the edge rows, one write), a product's
//! bias and activation in one in-place pass ([`bias_relu_in_place`]), and the activation-mean in
//! one pass over rows already ordered by receiver, leaving only bias-free matrix products to
//! libtorch. Their inputs and outputs may be of different kinds (float32 node parts, bfloat16
//! edge rows: `Predictor::set_edge_products`). Each comes in AVX-512, AVX2
//! and plain builds, chosen at run time, and runs on libtorch's own OpenMP threads (see `team`).
//!
//! They run only where they compute the same function: on the CPU, for float32 or bfloat16
//! tensors, ReLU, and when nothing needs a gradient (training keeps the autograd ops). In float32
//! they add in the same order as the libtorch ops, so the results agree to rounding of the
//! first layer's inline product; in bfloat16 they add in float32 and round once, where libtorch
//! rounds after every op, so they differ from the unfused bfloat16 path at bfloat16 precision
//! (closer to float32). [`set_enabled`] turns them off, for comparisons.

use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};
use std::sync::OnceLock;

use tch::{Device, Kind, Tensor};

static ENABLED: AtomicBool = AtomicBool::new(true);

/// Turns the fused kernels on (the default) or off process-wide; off, callers fall back to the
/// libtorch ops. Returns the previous setting.
pub fn set_enabled(on: bool) -> bool {
    ENABLED.swap(on, Ordering::SeqCst)
}

pub fn enabled() -> bool {
    ENABLED.load(Ordering::SeqCst)
}

/// How the graph network's per-edge work is split at inference on the CPU (see
/// [`crate::graph_network`]): in blocks of edges that run every layer before the next block
/// (their activations stay in the core's L2 cache), or one layer at a time over all edges.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum EdgeBlocks {
    /// Blocks sized from the L2 cache the machine reports ([`block_rows_for`]); the default.
    Auto,
    /// Blocks of about this many edges (a block ends at a receiver boundary).
    Rows(usize),
    /// Each layer over all edges of the batch.
    Off,
}

/// 0: `Auto`, `usize::MAX`: `Off`, else the rows; unset (`usize::MAX - 1`) until first read,
/// when `ROBOPACK_EDGE_BLOCK_ROWS` (a number, `auto` or `off`) may set it.
static EDGE_BLOCKS: AtomicUsize = AtomicUsize::new(usize::MAX - 1);

fn encode_blocks(b: EdgeBlocks) -> usize {
    match b {
        EdgeBlocks::Auto => 0,
        EdgeBlocks::Rows(r) => r.clamp(1, usize::MAX - 2),
        EdgeBlocks::Off => usize::MAX,
    }
}

/// Sets how per-edge work is split, process-wide; returns the previous setting.
pub fn set_edge_blocks(b: EdgeBlocks) -> EdgeBlocks {
    let previous = edge_blocks();
    EDGE_BLOCKS.store(encode_blocks(b), Ordering::SeqCst);
    previous
}

/// The current setting: [`set_edge_blocks`]'s, else `ROBOPACK_EDGE_BLOCK_ROWS`'s, else `Auto`.
/// A value of the variable that is none of a number, `auto` and `off` is reported on stderr
/// once and ignored.
pub fn edge_blocks() -> EdgeBlocks {
    let mut v = EDGE_BLOCKS.load(Ordering::SeqCst);
    if v == usize::MAX - 1 {
        let from_env = match std::env::var("ROBOPACK_EDGE_BLOCK_ROWS") {
            Ok(s) => match s.trim() {
                "auto" | "" => EdgeBlocks::Auto,
                "off" => EdgeBlocks::Off,
                n => match n.parse::<usize>() {
                    Ok(r) if r > 0 => EdgeBlocks::Rows(r),
                    _ => {
                        eprintln!("ROBOPACK_EDGE_BLOCK_ROWS={s:?} is not a positive number, `auto` or `off`: using auto");
                        EdgeBlocks::Auto
                    }
                },
            },
            Err(_) => EdgeBlocks::Auto,
        };
        let _ = EDGE_BLOCKS.compare_exchange(usize::MAX - 1, encode_blocks(from_env), Ordering::SeqCst, Ordering::SeqCst);
        v = EDGE_BLOCKS.load(Ordering::SeqCst);
    }
    match v {
        0 => EdgeBlocks::Auto,
        usize::MAX => EdgeBlocks::Off,
        r => EdgeBlocks::Rows(r),
    }
}

/// The per-core L2 cache in bytes, as Linux reports it (`/sys/devices/system/cpu/cpu0/cache`);
/// 512 KiB where it reports none.
pub fn l2_cache_bytes() -> usize {
    static L2: OnceLock<usize> = OnceLock::new();
    *L2.get_or_init(|| {
        let dir = std::path::Path::new("/sys/devices/system/cpu/cpu0/cache");
        let read = |p: std::path::PathBuf| std::fs::read_to_string(p).ok().map(|s| s.trim().to_string());
        (0..8)
            .filter_map(|i| {
                let d = dir.join(format!("index{i}"));
                let (level, kind, size) = (read(d.join("level"))?, read(d.join("type"))?, read(d.join("size"))?);
                (level == "2" && kind != "Instruction").then(|| parse_cache_size(&size)).flatten()
            })
            .next()
            .unwrap_or(512 << 10)
    })
}

/// `512K`, `1M`, `2048` (bytes) as sysfs writes cache sizes.
fn parse_cache_size(s: &str) -> Option<usize> {
    let s = s.trim();
    let (digits, unit) = match s.char_indices().find(|(_, c)| !c.is_ascii_digit()) {
        Some((i, _)) => (&s[..i], s[i..].trim()),
        None => (s, ""),
    };
    let n: usize = digits.parse().ok()?;
    match unit {
        "" | "B" => Some(n),
        "K" | "KB" | "KiB" => Some(n << 10),
        "M" | "MB" | "MiB" => Some(n << 20),
        _ => None,
    }
}

/// Edges per block for the blocked propagation of width `h` with per-edge elements of
/// `elem_bytes` (4 float32, 2 bfloat16) under `blocks`, or `None` for no blocks. `Auto`: one `[rows, h]` activation fills the L2 cache of
/// the core that runs the block ([`for_each_block`]), and at least 256 edges (fewer make each
/// block's fixed cost, a dozen calls, count). On a 2-core AMD EPYC (512 KiB L2, width 150, idle):
/// the 40 x 20 rollout of the authors' scene took 5.5-5.9 s with blocks of 436 to 2048 edges
/// against 8.4 s layer by layer; the estimator step at batch 1 (3892 edges) took 8.4-8.9 ms with
/// blocks of 873 to 1400 edges, 8.9-9.4 ms with 436 (more blocks' fixed costs) and 8.7-8.9 ms
/// layer by layer. bfloat16 per-edge products (2-byte elements) stay layer by layer under `Auto`:
/// blocks have not been timed on a CPU with bfloat16 units, where those products run; a number
/// (`Rows`) blocks them too, to measure.
pub fn block_rows_for(blocks: EdgeBlocks, h: usize, elem_bytes: usize) -> Option<usize> {
    match blocks {
        EdgeBlocks::Off => None,
        EdgeBlocks::Rows(r) => Some(r),
        EdgeBlocks::Auto => (elem_bytes == 4).then(|| (l2_cache_bytes() / (h.max(1) * elem_bytes)).max(256)),
    }
}

thread_local! {
    static RUNS: std::cell::Cell<usize> = const { std::cell::Cell::new(0) };
}

/// How many times a fused kernel ran for calls made on this thread (to check that a path uses
/// them).
pub fn runs_on_this_thread() -> usize {
    RUNS.with(|r| r.get())
}

fn count_run() {
    RUNS.with(|r| r.set(r.get() + 1));
}

/// Below this many output numbers the calling thread does the work alone: a parallel region costs
/// more than it saves.
const PARALLEL_MIN: usize = 1 << 16;

/// An element the kernels read and write: float32, or bfloat16 kept as its 16 bits.
trait Elem: Copy + Send + Sync + 'static {
    fn get(self) -> f32;
    fn put(v: f32) -> Self;
}

impl Elem for f32 {
    #[inline(always)]
    fn get(self) -> f32 {
        self
    }
    #[inline(always)]
    fn put(v: f32) -> f32 {
        v
    }
}

#[derive(Clone, Copy)]
#[repr(transparent)]
struct Bf16(u16);

impl Elem for Bf16 {
    #[inline(always)]
    fn get(self) -> f32 {
        f32::from_bits((self.0 as u32) << 16)
    }
    /// Round to nearest, ties to even (as libtorch converts); NaN stays a (quiet) NaN.
    /// Branch-free, so that loops over rows vectorise.
    #[inline(always)]
    fn put(v: f32) -> Bf16 {
        let bits = v.to_bits();
        let rounded = (bits.wrapping_add(0x7fff + ((bits >> 16) & 1)) >> 16) as u16;
        let quiet_nan = ((bits >> 16) | 0x0040) as u16;
        Bf16(if v.is_nan() { quiet_nan } else { rounded })
    }
}

/// ReLU that keeps NaN (as libtorch's does).
#[inline(always)]
fn relu(x: f32) -> f32 {
    if x < 0.0 {
        0.0
    } else {
        x
    }
}

/// `$body` with `$t` the element type of kind `$kind` (float32, else bfloat16: callers have
/// checked it is one of the two).
macro_rules! by_kind {
    ($kind:expr, $t:ident => $body:expr) => {
        match $kind {
            Kind::Float => {
                type $t = f32;
                $body
            }
            _ => {
                type $t = Bf16;
                $body
            }
        }
    };
}

/// The first layer's per-edge part of [`gather_add_relu`].
pub enum EdgeBase<'a> {
    /// Rows of a per-edge tensor `[E0, H]`; edge `e` reads row `rows[e]` (`[E]`, int64), or row
    /// `e` without `rows`.
    Rows { values: &'a Tensor, rows: Option<&'a Tensor> },
    /// `x w^T + bias` for a narrow per-edge input `x` `[E, K]` and `w` `[H, K]`, computed in the
    /// kernel (the edge features: K = 4).
    Linear { x: &'a Tensor, w: &'a Tensor, bias: Option<&'a Tensor> },
}

/// Whether libtorch records gradients on this thread now (the mode `tch::no_grad` turns off).
fn grad_mode() -> bool {
    // SAFETY: sets the thread's grad mode and returns the previous one; set back at once.
    unsafe {
        let previous = torch_sys::at_grad_set_enabled(1);
        torch_sys::at_grad_set_enabled(previous);
        previous != 0
    }
}

/// Whether the kernels take this tensor: they are on, it is a float32 or bfloat16 CPU tensor,
/// and no result computed from it would need a gradient.
pub fn applies(t: &Tensor) -> bool {
    enabled() && matches!(t.kind(), Kind::Float | Kind::BFloat16) && cpu_without_grad(t)
}

/// [`applies`] for float32 tensors only: where the inference path's plain-loop forms of the
/// small per-step work (which read float32 numbers) take the place of libtorch ops.
pub fn applies_f32(t: &Tensor) -> bool {
    t.kind() == Kind::Float && applies(t)
}

/// On the CPU, and no result computed from it would need a gradient.
fn cpu_without_grad(t: &Tensor) -> bool {
    t.device() == Device::Cpu && (!t.requires_grad() || !grad_mode())
}

/// A contiguous tensor's numbers as a slice (the tensor must outlive it).
///
/// # Safety
/// `t` is contiguous, on the CPU, of the element type `T` stands for, and not written while the
/// slice lives.
unsafe fn slice_of<T>(t: &Tensor) -> &[T] {
    std::slice::from_raw_parts(t.data_ptr() as *const T, t.numel())
}

/// # Safety
/// As [`slice_of`], and nothing else reads or writes `t` while the slice lives.
#[allow(clippy::mut_from_ref)]
unsafe fn slice_of_mut<T>(t: &Tensor) -> &mut [T] {
    std::slice::from_raw_parts_mut(t.data_ptr() as *mut T, t.numel())
}

/// The AVX-512 subsets the kernels' widest versions are compiled for.
#[cfg(target_arch = "x86_64")]
fn avx512() -> bool {
    std::arch::is_x86_feature_detected!("avx512f") && std::arch::is_x86_feature_detected!("avx512bw") && std::arch::is_x86_feature_detected!("avx512vl")
}

thread_local! {
    /// Set while this thread works one block of [`for_each_block`]: kernels called then run on
    /// this thread alone (the team is already busy with the other blocks).
    static IN_BLOCK: std::cell::Cell<bool> = const { std::cell::Cell::new(false) };
}

/// A value shared read-only by [`for_each_block`]'s threads. libtorch tensors are safe to read
/// (and to take views and new tensors from) on several threads at once, but `tch::Tensor` is not
/// `Sync`; wrapping the borrowed inputs of a block's work in this asserts that the work only
/// reads them, or writes disjoint rows through views.
pub struct SharedRead<T>(pub T);

impl<T> SharedRead<T> {
    /// The value (a method, so that a closure captures the wrapper, not its field).
    pub fn get(&self) -> &T {
        &self.0
    }
}

// SAFETY: see the type's documentation: the callers only read through it, or write disjoint
// rows of a tensor through views, one block each.
unsafe impl<T> Sync for SharedRead<T> {}

/// `work(i)` for every block `i` in `0..count`, on libtorch's OpenMP team (as many threads as
/// libtorch uses), each thread taking the next block not yet taken: each core runs a whole block
/// (every layer of it) in its own caches, with no barrier between layers. Inside `work`, the
/// fused kernels run on the calling thread, and so do libtorch's own ops (an OpenMP parallel
/// region is active, in which libtorch and MKL do not start nested threads); gradients are off
/// (`work` runs under `tch::no_grad`, which is per thread).
pub fn for_each_block(count: usize, work: &(dyn Fn(usize) + Sync)) {
    let next = AtomicUsize::new(0);
    let threads = (tch::get_num_threads().max(1) as usize).min(8).min(count.max(1));
    // Kernel runs on the team's threads are counted for the calling thread (see
    // [`runs_on_this_thread`]).
    let runs = AtomicUsize::new(0);
    let before = RUNS.with(|r| r.get());
    team::run(threads, &|_, _| {
        let was = IN_BLOCK.with(|b| b.replace(true));
        let start = RUNS.with(|r| r.get());
        tch::no_grad(|| loop {
            let i = next.fetch_add(1, Ordering::Relaxed);
            if i >= count {
                break;
            }
            work(i);
        });
        runs.fetch_add(RUNS.with(|r| r.replace(start)) - start, Ordering::Relaxed);
        IN_BLOCK.with(|b| b.set(was));
    });
    RUNS.with(|r| r.set(before + runs.into_inner()));
}

fn threads_for(work: usize) -> usize {
    if work < PARALLEL_MIN || IN_BLOCK.with(|b| b.get()) {
        1
    } else {
        (tch::get_num_threads().max(1) as usize).min(8)
    }
}

/// `relu(base[e] + a[receivers[e]] + b[senders[e]])` for every edge: `[E, H]` of kind `out`.
/// `a`, `b` `[N, H]` (float32 or bfloat16, the same), the values of `EdgeBase::Rows` float32 or
/// bfloat16, `out` float32 or bfloat16 (the kinds may differ: a float32 network with bfloat16
/// per-edge products), `receivers`, `senders` `[E]` int64; sums in float32. `None` where the
/// kernel does not apply (another device or kind, or a tensor that needs a gradient): the caller
/// uses the libtorch ops.
///
/// Panics on an index out of range (the graph's indices are always in range).
pub fn gather_add_relu(base: &EdgeBase, a: &Tensor, b: &Tensor, receivers: &Tensor, senders: &Tensor, out: Kind) -> Option<Tensor> {
    if !enabled() || ![a, b, receivers, senders].into_iter().all(cpu_without_grad) {
        return None;
    }
    let (kind, out_kind) = (a.kind(), out);
    let float = |k: Kind| matches!(k, Kind::Float | Kind::BFloat16);
    if !float(kind) || !float(out_kind) || b.kind() != kind || receivers.kind() != Kind::Int64 || senders.kind() != Kind::Int64 {
        return None;
    }
    let (n, h) = match (a.size().as_slice(), b.size().as_slice()) {
        (&[n, h], &[n2, h2]) if n == n2 && h == h2 => (n as usize, h as usize),
        _ => return None,
    };
    let e = receivers.numel();
    if senders.numel() != e {
        return None;
    }
    // Everything as contiguous tensors kept alive for the slices below; the node parts may be
    // row views of a wider matrix (several parts from one product), read in place.
    let (a, b, receivers, senders) = (row_major(a, h), row_major(b, h), receivers.contiguous(), senders.contiguous());
    let prepared = match base {
        EdgeBase::Rows { values, rows } => {
            if !cpu_without_grad(values) || !float(values.kind()) || values.dim() != 2 || values.size()[1] as usize != h {
                return None;
            }
            if let Some(r) = rows {
                if !cpu_without_grad(r) || r.kind() != Kind::Int64 || r.numel() != e {
                    return None;
                }
            } else if values.size()[0] as usize != e {
                return None;
            }
            Prepared::Rows { values: values.contiguous(), rows: rows.map(|r| r.contiguous()), count: values.size()[0] as usize }
        }
        EdgeBase::Linear { x, w, bias } => {
            if ![*x, *w].into_iter().chain(*bias).all(cpu_without_grad) || x.dim() != 2 || x.size()[0] as usize != e || w.size() != [h as i64, x.size()[1]] {
                return None;
            }
            if bias.is_some_and(|b| b.numel() != h) {
                return None;
            }
            let k = x.size()[1] as usize;
            let f32s = |t: &Tensor| t.to_kind(Kind::Float).contiguous();
            // The weights transposed to [K, H], so the kernel's inner loops run along H.
            Prepared::Linear { x: f32s(x), wt: f32s(&w.tr()), bias: bias.map(f32s), k }
        }
    };
    let values_kind = match base {
        EdgeBase::Rows { values, .. } => values.kind(),
        EdgeBase::Linear { .. } => Kind::Float,
    };
    let out = Tensor::empty([e as i64, h as i64], (out_kind, Device::Cpu));
    // SAFETY: every tensor is contiguous on the CPU, of the element type read (kinds checked
    // above; the float32 copies made for the linear base), alive until the end of this function;
    // `out` is new and only written through `o`.
    unsafe {
        let (recv, send) = (slice_of::<i64>(&receivers), slice_of::<i64>(&senders));
        fn base_of<'t, T>(p: &'t Prepared) -> Base<'t, T> {
            // SAFETY (caller's): the tensors are contiguous CPU tensors of the element type T.
            unsafe {
                match p {
                    Prepared::Rows { values, rows, count } => Base::Rows { rows: rows.as_ref().map(|r| slice_of::<i64>(r)), count: *count, values: slice_of::<T>(values) },
                    Prepared::Linear { x, wt, bias, k } => Base::Linear { x: slice_of::<f32>(x), wt: slice_of::<f32>(wt), bias: bias.as_ref().map(|b| slice_of::<f32>(b)), k: *k },
                }
            }
        }
        by_kind!(values_kind, V => by_kind!(kind, N => by_kind!(out_kind, O => {
            let (a, b) = (NodeRows { data: rows_of(&a.0, n, h, a.1), pitch: a.1 }, NodeRows { data: rows_of(&b.0, n, h, b.1), pitch: b.1 });
            edge_kernel::<V, N, O>(&base_of::<V>(&prepared), a, b, recv, send, n, h, slice_of_mut(&out))
        })));
    }
    count_run();
    Some(out)
}

/// `[N, H]` node rows `pitch` elements apart (a row view of a wider matrix, or contiguous).
#[derive(Clone, Copy)]
struct NodeRows<'t, T> {
    data: &'t [T],
    pitch: usize,
}

impl<'t, T> NodeRows<'t, T> {
    #[inline(always)]
    fn row(&self, i: usize, h: usize) -> &'t [T] {
        &self.data[i * self.pitch..i * self.pitch + h]
    }
}

/// `t` (`[N, H]`) with unit column stride, as (the tensor, its row pitch): itself where its rows
/// are already laid out along memory (a narrow of a wider row-major matrix), else a contiguous
/// copy.
fn row_major(t: &Tensor, h: usize) -> (Tensor, usize) {
    match t.stride().as_slice() {
        &[pitch, 1] if pitch as usize >= h => (t.shallow_clone(), pitch as usize),
        _ => (t.contiguous(), h),
    }
}

/// The `(n - 1) * pitch + h` elements from a tensor's first one: its `n` rows of `h`.
///
/// # Safety
/// `t` is on the CPU, of the element type `T` stands for, its rows `pitch` apart in one storage
/// (as [`row_major`] returns), and not written while the slice lives.
unsafe fn rows_of<T>(t: &Tensor, n: usize, h: usize, pitch: usize) -> &[T] {
    let len = if n == 0 { 0 } else { (n - 1) * pitch + h };
    std::slice::from_raw_parts(t.data_ptr() as *const T, len)
}

/// [`EdgeBase`] as contiguous tensors kept alive while the kernel reads them.
enum Prepared {
    Rows { values: Tensor, rows: Option<Tensor>, count: usize },
    Linear { x: Tensor, wt: Tensor, bias: Option<Tensor>, k: usize },
}

/// The per-edge part as the kernel reads it.
enum Base<'t, T> {
    Rows {
        rows: Option<&'t [i64]>,
        count: usize,
        values: &'t [T],
    },
    /// `wt` is the weights transposed, `[K, H]`.
    Linear {
        x: &'t [f32],
        wt: &'t [f32],
        bias: Option<&'t [f32]>,
        k: usize,
    },
}

#[allow(clippy::too_many_arguments)]
fn edge_kernel<V: Elem, N: Elem, O: Elem>(base: &Base<V>, a: NodeRows<N>, b: NodeRows<N>, recv: &[i64], send: &[i64], n: usize, h: usize, out: &mut [O]) {
    let e = recv.len();
    let run = |first: usize, out: &mut [O]| {
        #[cfg(target_arch = "x86_64")]
        if avx512() {
            // SAFETY: the CPU has these AVX-512 subsets (checked by `avx512`).
            return unsafe { edge_rows_avx512(base, a, b, recv, send, n, h, first, out) };
        } else if std::arch::is_x86_feature_detected!("avx2") {
            // SAFETY: the CPU has AVX2 (checked just above).
            return unsafe { edge_rows_avx2(base, a, b, recv, send, n, h, first, out) };
        }
        edge_rows(base, a, b, recv, send, n, h, first, out)
    };
    split_rows(out, h, threads_for(e * h), &|t, parts| even_split(e, t, parts), &run);
}

/// [`edge_rows`] compiled for AVX2 (8 float32 lanes instead of SSE2's 4; no FMA contraction, so
/// the same numbers).
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
#[allow(clippy::too_many_arguments)]
unsafe fn edge_rows_avx2<V: Elem, N: Elem, O: Elem>(base: &Base<V>, a: NodeRows<N>, b: NodeRows<N>, recv: &[i64], send: &[i64], n: usize, h: usize, first: usize, out: &mut [O]) {
    edge_rows(base, a, b, recv, send, n, h, first, out)
}

/// [`edge_rows`] compiled for AVX-512 (16 lanes, and one instruction for bfloat16's narrowing).
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx512f,avx512bw,avx512vl")]
#[allow(clippy::too_many_arguments)]
unsafe fn edge_rows_avx512<V: Elem, N: Elem, O: Elem>(base: &Base<V>, a: NodeRows<N>, b: NodeRows<N>, recv: &[i64], send: &[i64], n: usize, h: usize, first: usize, out: &mut [O]) {
    edge_rows(base, a, b, recv, send, n, h, first, out)
}

/// Edges `first..` into `out` (whole rows of `h`).
#[inline(always)]
#[allow(clippy::too_many_arguments)]
fn edge_rows<V: Elem, N: Elem, O: Elem>(base: &Base<V>, a: NodeRows<N>, b: NodeRows<N>, recv: &[i64], send: &[i64], n: usize, h: usize, first: usize, out: &mut [O]) {
    let mut lin = vec![0.0f32; h];
    for (i, o) in out.chunks_exact_mut(h).enumerate() {
        let edge = first + i;
        let (r, s) = (recv[edge] as usize, send[edge] as usize);
        assert!(r < n && s < n, "edge {edge}: node index out of range ({r}, {s} of {n})");
        let (ar, bs) = (a.row(r, h), b.row(s, h));
        match base {
            Base::Rows { rows, count, values } => {
                let src = rows.map_or(edge, |rows| rows[edge] as usize);
                assert!(src < *count, "edge {edge}: row {src} out of range ({count})");
                let v = &values[src * h..(src + 1) * h];
                for (((o, v), a), b) in o.iter_mut().zip(v).zip(ar).zip(bs) {
                    *o = O::put(relu(v.get() + a.get() + b.get()));
                }
            }
            Base::Linear { x, wt, bias: Some(bias), k: 4 } => {
                // The edge features' K = 4 in one pass, summed in the order of the general
                // form below (bias, then x_0 w_0 .. x_3 w_3, then a and b): the same numbers.
                let xe = &x[edge * 4..edge * 4 + 4];
                let (w0, w1, w2, w3) = (&wt[..h], &wt[h..2 * h], &wt[2 * h..3 * h], &wt[3 * h..4 * h]);
                let (x0, x1, x2, x3) = (xe[0], xe[1], xe[2], xe[3]);
                let weights = w0.iter().zip(w1).zip(w2).zip(w3).map(|(((a, b), c), d)| (*a, *b, *c, *d));
                for ((((o, bias), (w0, w1, w2, w3)), a), b) in o.iter_mut().zip(&bias[..h]).zip(weights).zip(ar).zip(bs) {
                    let l = bias + x0 * w0 + x1 * w1 + x2 * w2 + x3 * w3;
                    *o = O::put(relu(l + a.get() + b.get()));
                }
            }
            Base::Linear { x, wt, bias, k } => {
                let xe = &x[edge * k..(edge + 1) * k];
                match bias {
                    Some(bias) => lin.copy_from_slice(bias),
                    None => lin.iter_mut().for_each(|l| *l = 0.0),
                }
                for (kk, &xv) in xe.iter().enumerate() {
                    for (l, w) in lin.iter_mut().zip(&wt[kk * h..(kk + 1) * h]) {
                        *l += xv * w;
                    }
                }
                for (((o, l), a), b) in o.iter_mut().zip(&lin).zip(ar).zip(bs) {
                    *o = O::put(relu(l + a.get() + b.get()));
                }
            }
        }
    }
}

/// `x <- relu(x + bias)` in place (`x` `[R, H]`, `bias` `[H]`), split over threads: libtorch
/// adds a bias to a bfloat16 matrix product in a separate pass, and its in-place bfloat16 ReLU
/// converts through float32: each took about half as long as the product itself here.
/// Returns false (and leaves `x` alone) where it does not apply (see [`applies`]; `x` must be
/// contiguous and 2-D, the bias of `x`'s kind or float32), and always while gradients are
/// recorded.
pub fn bias_relu_in_place(x: &mut Tensor, bias: Option<&Tensor>) -> bool {
    // Only without gradient recording: a write through the raw buffer bypasses libtorch's
    // version counter, which would otherwise catch a buffer saved for a backward pass.
    if grad_mode() || !applies(x) || !x.is_contiguous() || x.dim() != 2 || bias.is_some_and(|b| !applies(b) || b.numel() as i64 != x.size()[1]) {
        return false;
    }
    let h = x.size()[1] as usize;
    let bias: Option<Vec<f32>> = bias.map(|b| Vec::<f32>::try_from(b.to_kind(Kind::Float).reshape([-1])).unwrap_or_default());
    if bias.as_ref().is_some_and(|b| b.len() != h) {
        return false;
    }
    // SAFETY: a contiguous CPU tensor of the checked kind, written only through this slice here.
    unsafe {
        match x.kind() {
            Kind::Float => bias_relu_rows(slice_of_mut::<f32>(x), bias.as_deref(), h),
            _ => bias_relu_rows(slice_of_mut::<Bf16>(x), bias.as_deref(), h),
        }
    }
    count_run();
    true
}

fn bias_relu_rows<T: Elem>(values: &mut [T], bias: Option<&[f32]>, h: usize) {
    let run = |part: &mut [T]| {
        #[cfg(target_arch = "x86_64")]
        if avx512() {
            // SAFETY: the CPU has these AVX-512 subsets (checked by `avx512`).
            return unsafe { bias_relu_avx512(part, bias, h) };
        } else if std::arch::is_x86_feature_detected!("avx2") {
            // SAFETY: the CPU has AVX2 (checked just above).
            return unsafe { bias_relu_avx2(part, bias, h) };
        }
        bias_relu_part(part, bias, h)
    };
    let rows = values.len() / h;
    split_rows(values, h, threads_for(rows * h), &|t, parts| even_split(rows, t, parts), &|_, part: &mut [T]| run(part));
}

/// [`bias_relu_part`] compiled for AVX-512.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx512f,avx512bw,avx512vl")]
unsafe fn bias_relu_avx512<T: Elem>(part: &mut [T], bias: Option<&[f32]>, h: usize) {
    bias_relu_part(part, bias, h)
}

/// [`bias_relu_part`] compiled for AVX2.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
unsafe fn bias_relu_avx2<T: Elem>(part: &mut [T], bias: Option<&[f32]>, h: usize) {
    bias_relu_part(part, bias, h)
}

#[inline(always)]
fn bias_relu_part<T: Elem>(part: &mut [T], bias: Option<&[f32]>, h: usize) {
    match bias {
        Some(bias) => {
            for row in part.chunks_exact_mut(h) {
                for (v, b) in row.iter_mut().zip(bias) {
                    *v = T::put(relu(v.get() + b));
                }
            }
        }
        None => part.iter_mut().for_each(|v| *v = T::put(relu(v.get()))),
    }
}

/// `scale[n] * sum over edges e with receivers[e] == n of relu(y[e] + bias)`, `[num_nodes, H]`
/// of kind `out` (float32 or bfloat16, as `y`; they may differ); a node without edges gets 0. `y` `[E, H]` (float32 or bfloat16), `receivers`
/// `[E]` int64 in ascending order (as [`crate::graph::radius_graph`] makes them), `scale` `[N]`
/// or `[N, 1]`. Sums in float32. `None` where it does not apply (see [`gather_add_relu`]) or the
/// receivers are not sorted.
pub fn relu_mean_into_receivers(y: &Tensor, bias: Option<&Tensor>, receivers: &Tensor, scale: &Tensor, num_nodes: i64, out: Kind) -> Option<Tensor> {
    if !enabled() || ![y, receivers, scale].into_iter().chain(bias).all(cpu_without_grad) {
        return None;
    }
    let (kind, out_kind) = (y.kind(), out);
    if !matches!(kind, Kind::Float | Kind::BFloat16) || !matches!(out_kind, Kind::Float | Kind::BFloat16) || receivers.kind() != Kind::Int64 || y.dim() != 2 || scale.numel() as i64 != num_nodes {
        return None;
    }
    let (e, h, n) = (y.size()[0] as usize, y.size()[1] as usize, num_nodes as usize);
    if receivers.numel() != e {
        return None;
    }
    if bias.is_some_and(|b| b.numel() != h) {
        return None;
    }
    let (y, receivers, scale) = (y.contiguous(), receivers.contiguous(), scale.to_kind(Kind::Float).contiguous());
    let bias: Option<Vec<f32>> = bias.map(|b| Vec::<f32>::try_from(b.to_kind(Kind::Float).reshape([-1])).unwrap_or_default());
    // SAFETY: contiguous CPU tensors of the checked kinds, alive to the end of the function.
    let recv = unsafe { slice_of::<i64>(&receivers) };
    if recv.windows(2).any(|w| w[0] > w[1]) || recv.first().is_some_and(|&r| r < 0) || recv.last().is_some_and(|&r| r as usize >= n) {
        return None;
    }
    let out = Tensor::empty([num_nodes, h as i64], (out_kind, Device::Cpu));
    unsafe {
        let scale = slice_of::<f32>(&scale);
        by_kind!(kind, Y => by_kind!(out_kind, O => mean_kernel::<Y, O>(slice_of(&y), bias.as_deref(), recv, scale, h, 0, slice_of_mut(&out))));
    }
    count_run();
    Some(out)
}

/// [`relu_mean_into_receivers`] for a block of edges whose receivers all lie in the node range
/// `first_node..first_node + R`, written into that range's rows `out` (`[R, H]`, a contiguous
/// row range of the whole output, of kind float32 or bfloat16): the blocked propagation's mean
/// ([`crate::graph_network`]), where each block of edges ends at a node boundary, so each node's
/// edges are summed in one block, in the same order as the whole-graph kernel. `scale` holds
/// every node's (`[N]` or `[N, 1]`). Returns false (and writes nothing) where it does not apply
/// (see [`relu_mean_into_receivers`]) or a receiver lies outside the range.
pub fn relu_mean_into_rows(y: &Tensor, bias: Option<&Tensor>, receivers: &Tensor, scale: &Tensor, first_node: i64, out: &Tensor) -> bool {
    if grad_mode() || !enabled() || ![y, receivers, scale, out].into_iter().chain(bias).all(cpu_without_grad) || !out.is_contiguous() || out.dim() != 2 {
        return false;
    }
    let (kind, out_kind) = (y.kind(), out.kind());
    if !matches!(kind, Kind::Float | Kind::BFloat16)
        || !matches!(out_kind, Kind::Float | Kind::BFloat16)
        || receivers.kind() != Kind::Int64
        || y.dim() != 2
        || scale.kind() != Kind::Float
        || !scale.is_contiguous()
    {
        return false;
    }
    let (e, h, rows) = (y.size()[0] as usize, y.size()[1] as usize, out.size()[0] as usize);
    if receivers.numel() != e || out.size()[1] as usize != h || bias.is_some_and(|b| b.numel() != h) || first_node < 0 || first_node as usize + rows > scale.numel() {
        return false;
    }
    let (y, receivers) = (y.contiguous(), receivers.contiguous());
    let bias: Option<Vec<f32>> = bias.map(|b| Vec::<f32>::try_from(b.to_kind(Kind::Float).reshape([-1])).unwrap_or_default());
    let first = first_node as usize;
    // SAFETY: contiguous CPU tensors of the checked kinds, alive to the end of the function;
    // `out` is written only through this slice here.
    unsafe {
        let recv = slice_of::<i64>(&receivers);
        if recv.windows(2).any(|w| w[0] > w[1]) || recv.first().is_some_and(|&r| (r as usize) < first) || recv.last().is_some_and(|&r| r as usize >= first + rows) {
            return false;
        }
        let scale = slice_of::<f32>(scale);
        by_kind!(kind, Y => by_kind!(out_kind, O => mean_kernel::<Y, O>(slice_of(&y), bias.as_deref(), recv, scale, h, first, slice_of_mut(out))));
    }
    count_run();
    true
}

/// The mean kernel over the nodes `first_node..first_node + out.len() / h`, whose edges are
/// `recv` (sorted, all in that range) and `y`'s rows; `scale` indexed by node.
fn mean_kernel<Y: Elem, O: Elem>(y: &[Y], bias: Option<&[f32]>, recv: &[i64], scale: &[f32], h: usize, first_node: usize, out: &mut [O]) {
    let n = out.len() / h.max(1);
    let run = |first: usize, out: &mut [O]| {
        let first = first_node + first;
        #[cfg(target_arch = "x86_64")]
        if avx512() {
            // SAFETY: the CPU has these AVX-512 subsets (checked by `avx512`).
            return unsafe { mean_rows_avx512(y, bias, recv, scale, h, first, out) };
        } else if std::arch::is_x86_feature_detected!("avx2") {
            // SAFETY: the CPU has AVX2 (checked just above).
            return unsafe { mean_rows_avx2(y, bias, recv, scale, h, first, out) };
        }
        mean_rows(y, bias, recv, scale, h, first, out)
    };
    // Split the nodes so that each part gets about the same number of edges: part t starts at
    // the receiver of edge E t / parts (non-decreasing in t, as the receivers are sorted).
    let start = |t: usize, parts: usize| {
        if t == 0 {
            0
        } else if t >= parts {
            n
        } else {
            (recv[recv.len() * t / parts] as usize - first_node).min(n)
        }
    };
    split_rows(out, h, threads_for(recv.len() * h), &|t, parts| (start(t, parts), start(t + 1, parts)), &run);
}

/// [`mean_rows`] compiled for AVX2.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
unsafe fn mean_rows_avx2<Y: Elem, O: Elem>(y: &[Y], bias: Option<&[f32]>, recv: &[i64], scale: &[f32], h: usize, first: usize, out: &mut [O]) {
    mean_rows(y, bias, recv, scale, h, first, out)
}

/// [`mean_rows`] compiled for AVX-512.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx512f,avx512bw,avx512vl")]
unsafe fn mean_rows_avx512<Y: Elem, O: Elem>(y: &[Y], bias: Option<&[f32]>, recv: &[i64], scale: &[f32], h: usize, first: usize, out: &mut [O]) {
    mean_rows(y, bias, recv, scale, h, first, out)
}

/// Nodes `first..` (whole rows of `h` in `out`) with their edges, which are contiguous: the
/// receivers are sorted.
#[inline(always)]
fn mean_rows<Y: Elem, O: Elem>(y: &[Y], bias: Option<&[f32]>, recv: &[i64], scale: &[f32], h: usize, first: usize, out: &mut [O]) {
    let rows = out.len() / h;
    let mut edge = recv.partition_point(|&r| (r as usize) < first);
    let mut acc = vec![0.0f32; h];
    for (i, o) in out.chunks_exact_mut(h).enumerate() {
        let node = first + i;
        acc.iter_mut().for_each(|a| *a = 0.0);
        while edge < recv.len() && recv[edge] as usize == node {
            let row = &y[edge * h..(edge + 1) * h];
            match bias {
                Some(bias) => {
                    for ((a, v), b) in acc.iter_mut().zip(row).zip(bias) {
                        *a += relu(v.get() + b);
                    }
                }
                None => {
                    for (a, v) in acc.iter_mut().zip(row) {
                        *a += relu(v.get());
                    }
                }
            }
            edge += 1;
        }
        let s = scale[node];
        for (o, a) in o.iter_mut().zip(&acc) {
            *o = O::put(a * s);
        }
    }
    debug_assert!(rows == 0 || edge == recv.partition_point(|&r| (r as usize) < first + rows));
}

/// Rows `[lo, hi)` of part `t` of `parts` equal parts of `rows` rows.
fn even_split(rows: usize, t: usize, parts: usize) -> (usize, usize) {
    let per = rows.div_ceil(parts.max(1));
    ((t * per).min(rows), ((t + 1) * per).min(rows))
}

/// `work(first_row, rows)` over disjoint row ranges of `out` (rows of `h`) on `threads`
/// threads; `bounds(t, parts)` gives part `t`'s rows and must partition `0..rows` in order for
/// any `parts` (the team may be smaller than asked).
fn split_rows<T: Send>(out: &mut [T], h: usize, threads: usize, bounds: &(dyn Fn(usize, usize) -> (usize, usize) + Sync), work: &(dyn Fn(usize, &mut [T]) + Sync)) {
    let rows = out.len() / h.max(1);
    struct Rows<T>(*mut T);
    // SAFETY: the pointer is only used to make disjoint slices, one per part (below).
    unsafe impl<T: Send> Sync for Rows<T> {}
    impl<T> Rows<T> {
        fn get(&self) -> *mut T {
            self.0
        }
    }
    let base = Rows(out.as_mut_ptr());
    team::run(threads, &|t, parts| {
        let (lo, hi) = bounds(t, parts);
        assert!(lo <= hi && hi <= rows, "part {t} of {parts}: rows {lo}..{hi} of {rows}");
        // SAFETY: the parts' ranges are disjoint and inside `out` (bounds partition 0..rows,
        // checked above), and `out` is borrowed mutably for the whole call.
        let part = unsafe { std::slice::from_raw_parts_mut(base.get().add(lo * h), (hi - lo) * h) };
        work(lo, part);
    });
}

/// Running work on libtorch's own OpenMP team when there is one: its threads keep spinning for
/// a while after each of libtorch's parallel ops, so threads of our own, started right after a
/// matrix product, would share the cores with them (measured here: a kernel on 2 threads of its
/// own took longer than on 1). `GOMP_parallel` is libgomp's entry point for a parallel region,
/// looked up in the process (libtorch_cpu loads libgomp); without it, scoped threads.
mod team {
    use std::any::Any;
    use std::ffi::{c_int, c_uint, c_void, CStr};
    use std::sync::{Mutex, OnceLock};

    type Parallel = unsafe extern "C" fn(unsafe extern "C" fn(*mut c_void), *mut c_void, c_uint, c_uint);
    type Query = unsafe extern "C" fn() -> c_int;

    struct Omp {
        parallel: Parallel,
        thread_num: Query,
        num_threads: Query,
    }

    /// Whether the kernels found libgomp's team (else they run on scoped threads).
    #[cfg(test)]
    pub fn uses_openmp() -> bool {
        omp().is_some()
    }

    #[cfg(not(unix))]
    fn omp() -> Option<&'static Omp> {
        None
    }

    #[cfg(unix)]
    fn omp() -> Option<&'static Omp> {
        static OMP: OnceLock<Option<Omp>> = OnceLock::new();
        OMP.get_or_init(|| {
            let find = |name: &CStr| {
                // SAFETY: dlsym with RTLD_DEFAULT and a NUL-terminated name only looks a symbol up.
                let p = unsafe { libc::dlsym(libc::RTLD_DEFAULT, name.as_ptr()) };
                (!p.is_null()).then_some(p)
            };
            let (parallel, thread_num, num_threads) = (find(c"GOMP_parallel")?, find(c"omp_get_thread_num")?, find(c"omp_get_num_threads")?);
            // SAFETY: libgomp's ABI: `void GOMP_parallel(void (*)(void *), void *, unsigned,
            // unsigned)` and `int omp_get_thread_num(void)`, `int omp_get_num_threads(void)`.
            unsafe {
                Some(Omp {
                    parallel: std::mem::transmute::<*mut c_void, Parallel>(parallel),
                    thread_num: std::mem::transmute::<*mut c_void, Query>(thread_num),
                    num_threads: std::mem::transmute::<*mut c_void, Query>(num_threads),
                })
            }
        })
        .as_ref()
    }

    struct Job<'a, F> {
        f: &'a F,
        omp: &'a Omp,
        panic: Mutex<Option<Box<dyn Any + Send>>>,
    }

    unsafe extern "C" fn trampoline<F: Fn(usize, usize) + Sync>(data: *mut c_void) {
        // SAFETY: `data` is the `Job` that `run` passed, alive until GOMP_parallel returns.
        let job = unsafe { &*(data as *const Job<F>) };
        // SAFETY: called inside the parallel region libgomp runs this function in.
        let (t, parts) = unsafe { ((job.omp.thread_num)().max(0) as usize, (job.omp.num_threads)().max(1) as usize) };
        // A panic must not unwind through libgomp's frames: kept, and raised again in `run`.
        if let Err(p) = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| (job.f)(t, parts))) {
            *job.panic.lock().unwrap_or_else(|e| e.into_inner()) = Some(p);
        }
    }

    /// `f(t, parts)` for `t` in `0..parts`, each on its own thread; `parts <= threads` (1 runs
    /// on the caller alone).
    pub fn run<F: Fn(usize, usize) + Sync>(threads: usize, f: &F) {
        if threads <= 1 {
            return f(0, 1);
        }
        match omp() {
            Some(omp) => {
                let job = Job { f, omp, panic: Mutex::new(None) };
                // SAFETY: the trampoline matches the job's type; the job outlives the region.
                unsafe { (omp.parallel)(trampoline::<F>, &job as *const Job<F> as *mut c_void, threads as c_uint, 0) };
                if let Some(p) = job.panic.into_inner().unwrap_or_else(|e| e.into_inner()) {
                    std::panic::resume_unwind(p);
                }
            }
            None => std::thread::scope(|scope| {
                for t in 1..threads {
                    scope.spawn(move || f(t, threads));
                }
                f(0, threads);
            }),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn ops_first(base: &Tensor, a: &Tensor, b: &Tensor, recv: &Tensor, send: &Tensor) -> Tensor {
        (base + a.index_select(0, recv) + b.index_select(0, send)).relu()
    }

    /// Edges of 3 scenes of 7 nodes, every pair: receivers ascending.
    fn edges() -> (Tensor, Tensor) {
        let (mut r, mut s) = (Vec::new(), Vec::new());
        for scene in 0..3i64 {
            for i in 0..7 {
                for j in 0..7 {
                    if i != j && (i + j + scene) % 3 != 0 {
                        r.push(scene * 7 + i);
                        s.push(scene * 7 + j);
                    }
                }
            }
        }
        (Tensor::from_slice(&r), Tensor::from_slice(&s))
    }

    #[test]
    fn the_fused_first_layer_equals_the_libtorch_ops() {
        let _rng = crate::seeded_torch(41);
        let (recv, send) = edges();
        let e = recv.size()[0];
        let opts = (Kind::Float, Device::Cpu);
        let (a, b) = (Tensor::randn([21, 9], opts), Tensor::randn([21, 9], opts));
        let values = Tensor::randn([e, 9], opts);
        let got = gather_add_relu(&EdgeBase::Rows { values: &values, rows: None }, &a, &b, &recv, &send, Kind::Float).unwrap();
        // The same order of additions in float32: identical numbers.
        assert_eq!(got, ops_first(&values, &a, &b, &recv, &send));
        assert!(got.eq(0.0).any().int64_value(&[]) == 1 && got.gt(0.0).any().int64_value(&[]) == 1, "the ReLU clips some");
        // Node parts that are column ranges of one wider product (read in place, rows 27 apart),
        // and a transposed view (not row-major: copied).
        let wide = Tensor::cat(&[&a, &b, &Tensor::randn([21, 9], opts)], 1);
        let (a_view, b_view) = (wide.narrow(1, 0, 9), wide.narrow(1, 9, 9));
        assert_eq!(a_view.stride(), [27, 1]);
        assert_eq!(gather_add_relu(&EdgeBase::Rows { values: &values, rows: None }, &a_view, &b_view, &recv, &send, Kind::Float).unwrap(), got);
        let a_t = a.tr().contiguous().tr();
        assert_eq!(gather_add_relu(&EdgeBase::Rows { values: &values, rows: None }, &a_t, &b, &recv, &send, Kind::Float).unwrap(), got);
        // Selected rows (the pruned last propagation step).
        let keep = Tensor::from_slice(&[3i64, 0, 7, 7, 20]);
        let (r, s) = (recv.index_select(0, &keep), send.index_select(0, &keep));
        let got = gather_add_relu(&EdgeBase::Rows { values: &values, rows: Some(&keep) }, &a, &b, &r, &s, Kind::Float).unwrap();
        assert_eq!(got, ops_first(&values.index_select(0, &keep), &a, &b, &r, &s));
        // The inline linear part (edge features, K = 4).
        let (x, w, bias) = (Tensor::randn([e, 4], opts), Tensor::randn([9, 4], opts), Tensor::randn([9], opts));
        let got = gather_add_relu(&EdgeBase::Linear { x: &x, w: &w, bias: Some(&bias) }, &a, &b, &recv, &send, Kind::Float).unwrap();
        let want = ops_first(&x.linear(&w, Some(&bias)), &a, &b, &recv, &send);
        assert!(got.allclose(&want, 1e-6, 1e-6, false), "{}", (got - want).abs().max());
        // bfloat16: added in float32 and rounded once, so within one bfloat16 rounding of the
        // float32 result (relative 2^-8).
        let bf = |t: &Tensor| t.to_kind(Kind::BFloat16);
        let got = gather_add_relu(&EdgeBase::Rows { values: &bf(&values), rows: None }, &bf(&a), &bf(&b), &recv, &send, Kind::BFloat16).unwrap();
        assert_eq!(got.kind(), Kind::BFloat16);
        let want = ops_first(&bf(&values).to_kind(Kind::Float), &bf(&a).to_kind(Kind::Float), &bf(&b).to_kind(Kind::Float), &recv, &send);
        let err = (got.to_kind(Kind::Float) - &want).abs() - want.abs() * (1.0 / 256.0);
        assert!(err.max().double_value(&[]) <= 1e-7, "bfloat16 rounding off by {}", err.max());
        // Mixed: bfloat16 edge rows, float32 node parts, bfloat16 out (a float32 network with
        // bfloat16 per-edge products): one rounding of the float32 sum.
        let got = gather_add_relu(&EdgeBase::Rows { values: &bf(&values), rows: None }, &a, &b, &recv, &send, Kind::BFloat16).unwrap();
        let want = ops_first(&bf(&values).to_kind(Kind::Float), &a, &b, &recv, &send);
        let err = (got.to_kind(Kind::Float) - &want).abs() - want.abs() * (1.0 / 256.0);
        assert!(err.max().double_value(&[]) <= 1e-7, "mixed: off by {}", err.max());
    }

    #[test]
    fn the_fused_mean_equals_index_add_over_the_degree() {
        let _rng = crate::seeded_torch(42);
        let (recv, _) = edges();
        let e = recv.size()[0];
        // 24 nodes: the last 3 receive nothing and must come out 0.
        let n = 24;
        let y = Tensor::randn([e, 11], (Kind::Float, Device::Cpu));
        let degree = Tensor::zeros([n, 1], (Kind::Float, Device::Cpu)).index_add(0, &recv, &Tensor::ones([e, 1], (Kind::Float, Device::Cpu)));
        let inv = degree.clamp_min(1.0).reciprocal();
        let got = relu_mean_into_receivers(&y, None, &recv, &inv, n, Kind::Float).unwrap();
        let want = Tensor::zeros([n, 11], (Kind::Float, Device::Cpu)).index_add(0, &recv, &y.relu()) * &inv;
        assert!(got.allclose(&want, 1e-6, 1e-7, false), "{}", (&got - &want).abs().max());
        assert_eq!(got.narrow(0, 21, 3).abs().max().double_value(&[]), 0.0);
        // With a bias added before the ReLU.
        let bias = Tensor::randn([11], (Kind::Float, Device::Cpu));
        let got = relu_mean_into_receivers(&y, Some(&bias), &recv, &inv, n, Kind::Float).unwrap();
        let want = Tensor::zeros([n, 11], (Kind::Float, Device::Cpu)).index_add(0, &recv, &(&y + &bias).relu()) * &inv;
        assert!(got.allclose(&want, 1e-6, 1e-7, false), "{}", (&got - &want).abs().max());
        // Unsorted receivers: not this kernel's case.
        assert!(relu_mean_into_receivers(&y, None, &recv.flip([0]), &inv, n, Kind::Float).is_none());
        // bfloat16 in, float32 sums: within one rounding of the float32 mean of the same inputs.
        let y16 = y.to_kind(Kind::BFloat16);
        let got = relu_mean_into_receivers(&y16, None, &recv, &inv, n, Kind::BFloat16).unwrap().to_kind(Kind::Float);
        let want = Tensor::zeros([n, 11], (Kind::Float, Device::Cpu)).index_add(0, &recv, &y16.to_kind(Kind::Float).relu()) * &inv;
        let err = (&got - &want).abs() - want.abs() * (1.0 / 256.0);
        assert!(err.max().double_value(&[]) <= 1e-6, "{}", err.max());
        // bfloat16 in, float32 out: the float32 mean itself, to float32 rounding.
        let got = relu_mean_into_receivers(&y16, None, &recv, &inv, n, Kind::Float).unwrap();
        assert_eq!(got.kind(), Kind::Float);
        assert!(got.allclose(&want, 1e-6, 1e-7, false), "{}", (&got - &want).abs().max());
    }

    #[test]
    fn many_edges_split_over_threads_give_the_one_thread_result() {
        let _rng = crate::seeded_torch(43);
        // 200 scenes of 40 nodes, all pairs: 312000 edges x 16, above the parallel threshold.
        let (b, n) = (200i64, 40i64);
        let pairs = Tensor::ones([n, n], (Kind::Bool, Device::Cpu)).logical_and(&Tensor::eye(n, (Kind::Bool, Device::Cpu)).logical_not()).nonzero();
        let offsets = (Tensor::arange(b, (Kind::Int64, Device::Cpu)) * n).view([b, 1]);
        let recv = (pairs.select(1, 0).view([1, -1]) + &offsets).view([-1]);
        let send = (pairs.select(1, 1).view([1, -1]) + &offsets).view([-1]);
        let e = recv.size()[0];
        let h = 16;
        let opts = (Kind::Float, Device::Cpu);
        let (a, bb, values) = (Tensor::randn([b * n, h], opts), Tensor::randn([b * n, h], opts), Tensor::randn([e, h], opts));
        assert!((e * h) as usize >= PARALLEL_MIN, "{} numbers", e * h);
        let threads = tch::get_num_threads();
        tch::set_num_threads(2);
        let many = gather_add_relu(&EdgeBase::Rows { values: &values, rows: None }, &a, &bb, &recv, &send, Kind::Float).unwrap();
        let inv = Tensor::full([b * n, 1], 1.0 / (n - 1) as f64, opts);
        let mean = relu_mean_into_receivers(&values, None, &recv, &inv, b * n, Kind::Float).unwrap();
        tch::set_num_threads(threads);
        assert_eq!(many, ops_first(&values, &a, &bb, &recv, &send));
        let want = Tensor::zeros([b * n, h], opts).index_add(0, &recv, &values.relu()) * &inv;
        assert!(mean.allclose(&want, 1e-6, 1e-7, false));
    }

    #[test]
    #[cfg(target_os = "linux")]
    fn the_kernels_find_libtorch_s_openmp_team() {
        // libtorch_cpu of the PyPI wheel links libgomp: the lookup must find it, or the kernels
        // would share the cores with its spinning threads (see `team`).
        let _ = Tensor::ones([2, 2], (Kind::Float, Device::Cpu)).matmul(&Tensor::ones([2, 2], (Kind::Float, Device::Cpu)));
        assert!(team::uses_openmp());
        // A panic inside a part reaches the caller (not unwinding through libgomp).
        let second = std::sync::atomic::AtomicBool::new(false);
        let caught = std::panic::catch_unwind(|| {
            team::run(2, &|t, parts| {
                if t == 1 {
                    second.store(true, Ordering::SeqCst);
                    panic!("part 1 of {parts} fails on purpose");
                }
            })
        });
        assert!(second.load(Ordering::SeqCst), "a team of 2");
        assert!(caught.is_err());
    }

    #[test]
    fn tensors_that_need_a_gradient_take_the_libtorch_ops() {
        let (recv, send) = edges();
        let e = recv.size()[0];
        let a = Tensor::zeros([21, 3], (Kind::Float, Device::Cpu)).set_requires_grad(true);
        let b = Tensor::zeros([21, 3], (Kind::Float, Device::Cpu));
        let values = Tensor::zeros([e, 3], (Kind::Float, Device::Cpu));
        assert!(gather_add_relu(&EdgeBase::Rows { values: &values, rows: None }, &a, &b, &recv, &send, Kind::Float).is_none());
        assert!(tch::no_grad(|| gather_add_relu(&EdgeBase::Rows { values: &values, rows: None }, &a.detach(), &b, &recv, &send, Kind::Float)).is_some());
        // A float64 input is not a kind the kernels take.
        assert!(gather_add_relu(&EdgeBase::Rows { values: &values, rows: None }, &b.to_kind(Kind::Double), &b.to_kind(Kind::Double), &recv, &send, Kind::Float).is_none());
    }

    #[test]
    fn the_bias_relu_in_place_equals_libtorch_s() {
        let xs = [1.5f32, -2.0, 0.0, -0.0, f32::NAN, -f32::NAN, f32::INFINITY, f32::NEG_INFINITY, 1e-40, -1e-40, 3.0e38, -7.25];
        for kind in [Kind::Float, Kind::BFloat16] {
            let x = Tensor::from_slice(&xs).to_kind(kind).view([3, 4]);
            let bias = Tensor::from_slice(&[0.0f32, 0.5, -1.0, 2.0]);
            for b in [None, Some(&bias)] {
                let mut ours = x.copy();
                assert!(!bias_relu_in_place(&mut ours, b), "not while gradients are recorded");
                assert!(tch::no_grad(|| bias_relu_in_place(&mut ours, b)));
                let theirs = b.map_or_else(|| x.relu(), |b| (x.to_kind(Kind::Float) + b).to_kind(kind).relu());
                let (o, t): (Vec<f32>, Vec<f32>) = (Vec::try_from(ours.to_kind(Kind::Float).reshape([-1])).unwrap(), Vec::try_from(theirs.to_kind(Kind::Float).reshape([-1])).unwrap());
                for (i, (o, t)) in o.iter().zip(&t).enumerate() {
                    assert!(o == t || (o.is_nan() && t.is_nan()), "{kind:?}, bias {}: element {i}: ours {o}, libtorch {t}", b.is_some());
                }
                assert!(o[4].is_nan() && o[5].is_nan() && o[1] == 0.0 && o[0] == 1.5);
            }
        }
        // A wrong bias length is refused, the tensor left alone.
        let mut x = Tensor::from_slice(&xs).view([3, 4]);
        assert!(!tch::no_grad(|| bias_relu_in_place(&mut x, Some(&Tensor::zeros([3], (Kind::Float, Device::Cpu))))));
        assert_eq!(x.double_value(&[0, 1]), -2.0);
    }

    #[test]
    fn bfloat16_rounds_to_nearest_even_like_libtorch() {
        // Halfway cases between bfloat16 neighbours (1 + 2^-8 and 1 + 3 x 2^-8 round to even).
        let xs = [1.0f32, 1.0 + 1.0 / 256.0, 1.0 + 2.0 / 256.0, 1.0 + 3.0 / 256.0, -3.3, 65504.0, 3.0e38, 1e-40, f32::INFINITY];
        let ours: Vec<u16> = xs.iter().map(|&x| Bf16::put(x).0).collect();
        let torch = Tensor::from_slice(&xs).to_kind(Kind::BFloat16);
        let theirs: Vec<f32> = Vec::try_from(torch.to_kind(Kind::Float)).unwrap();
        for ((x, o), t) in xs.iter().zip(&ours).zip(&theirs) {
            assert_eq!(Bf16(*o).get(), *t, "{x}");
        }
        assert!(Bf16::put(f32::NAN).get().is_nan());
    }
}
