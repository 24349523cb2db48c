//! The seeded generator of the learned side (not libtorch's global one): window order, history
//! lengths, physics-vector draws, the tactile autoencoder's shuffles, the probes' label shuffles.
//! A seed gives the same numbers in any thread. The simulator keeps its own SplitMix64
//! (`sim::rng`): its streams define every recorded episode, so it is not replaced by this one.

/// SplitMix64's finaliser, for seeds that callers number consecutively (one per window or
/// episode): nearby seeds become unrelated states, where an xorshift stream started from them
/// directly gives related first outputs. Never 0 (an xorshift state must not be).
pub fn mix_seed(seed: u64) -> u64 {
    let mut z = seed.wrapping_add(0x9e37_79b9_7f4a_7c15);
    z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
    (z ^ (z >> 31)) | 1
}

/// A small seeded generator for shuffles and k draws (not libtorch's global one).
pub struct Rng(u64);

impl Rng {
    pub fn new(seed: u64) -> Rng {
        Rng(seed ^ 0x2545_f491_4f6c_dd1d | 1)
    }

    /// A generator whose xorshift state is `state` as it is (not 0: the stream would stay 0);
    /// for callers that mix their seed themselves ([`mix_seed`]).
    pub fn from_state(state: u64) -> Rng {
        Rng(state)
    }

    pub fn next_u64(&mut self) -> u64 {
        self.0 ^= self.0 << 13;
        self.0 ^= self.0 >> 7;
        self.0 ^= self.0 << 17;
        self.0
    }

    /// Uniform in (0, 1): the top 53 bits, centred in their interval (never 0, for `ln`).
    pub fn open_unit(&mut self) -> f64 {
        ((self.next_u64() >> 11) as f64 + 0.5) / (1u64 << 53) as f64
    }

    pub fn below(&mut self, n: usize) -> usize {
        (self.next_u64() % n.max(1) as u64) as usize
    }

    pub fn shuffle<T>(&mut self, v: &mut [T]) {
        for i in (1..v.len()).rev() {
            v.swap(i, self.below(i + 1));
        }
    }
}
