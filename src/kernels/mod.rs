//! Fixed-point hot loops, each in two versions: [`scalar`], the oracle (safe, plain, one
//! output at a time, written straight from the definition), and [`lanes`], the same
//! arithmetic laid out for LLVM's loop vectorizer (whole rows, fixed strides, u16 lanes with
//! u32 widening accumulators), which becomes NEON on `thumbv7neon` and SSE2 on x86_64.
//! Both are integer-exact, so they agree bit for bit; `tests` checks that, on every target.
//!
//! There is no per-ISA file: stable Rust has no 32-bit ARM NEON intrinsics
//! (rust-lang/rust#111800), so the vector path is portable code whose code generation is
//! checked in the disassembly (`qemu/neon-check`). The pipeline calls the `lanes` versions,
//! re-exported here.

pub mod lanes;
pub mod scalar;

pub use lanes::{box5, brief_bits, hamming_many, harris, pyr_down, resample};

/// Taps of the pyramid's smoothing filter, the binomial [1 3 3 1] / 8 in each direction.
///
/// An even-length kernel centred between two source pixels, so level `k + 1` pixel `x`
/// sits at level `k` coordinate `2x + 0.5`: the pixel-centre convention of DESIGN.md
/// (`x' = (x + 0.5) * 2 - 0.5`), the same as a resize by one half.
pub const PYR_TAPS: [u16; 4] = [1, 3, 3, 1];
/// Bits to drop after the 2-D pyramid filter: the taps sum to 8 in each direction, 64 in all.
pub const PYR_SHIFT: u32 = 6;
/// Rounding bias for [`PYR_SHIFT`] (round half up).
pub const PYR_BIAS: u32 = 1 << (PYR_SHIFT - 1);
// Bit budget: a horizontal sum is at most 255 * 8 = 2040 (11 bits) and the vertical sum of
// those at most 2040 * 8 = 16320 (14 bits): u16 lanes hold both with 2 bits to spare.
const _: () = assert!(255 * 8 * 8 + PYR_BIAS < u16::MAX as u32);

/// Size of the next pyramid level: half, rounded up (an odd last pixel still gets a parent).
pub fn pyr_down_size(width: usize, height: usize) -> (usize, usize) {
    (width.div_ceil(2), height.div_ceil(2))
}

/// Resampling weights are Q14: each output's weights sum to exactly `1 << WEIGHT_BITS`.
pub const WEIGHT_BITS: u32 = 14;
/// Fraction bits the horizontal pass keeps: its u16 output is the value in Q8.
/// 255 << 8 = 65280 fits u16.
pub const MID_BITS: u32 = 8;
/// Shift after the horizontal pass: Q(8 + 14) -> Q8.
pub const H_SHIFT: u32 = WEIGHT_BITS - MID_BITS;
/// Shift after the vertical pass: Q(8 + 14) -> integer.
pub const V_SHIFT: u32 = WEIGHT_BITS + MID_BITS;
// Bit budget of the vertical pass: 65280 * 2^14 < 2^30, so a u32 accumulator has 2 bits of
// headroom (weights are non-negative and sum to 2^14, so partial sums never exceed the total).
const _: () = assert!((255u64 << (MID_BITS + WEIGHT_BITS)) + (1 << (V_SHIFT - 1)) < u32::MAX as u64);

/// Resampling weights along one axis: output `i` reads source samples
/// `starts[i] .. starts[i] + n` with Q14 weights `weights[i * n ..][.. n]`.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Taps {
    starts: Vec<u32>,
    weights: Vec<u16>,
    n: usize,
    src_len: usize,
}

impl Taps {
    /// Checks and wraps a table.
    ///
    /// # Panics
    /// When a window leaves `0..src_len`, the lengths disagree, or some output's weights do
    /// not sum to `1 << WEIGHT_BITS` (a bug in the table builder, not bad input).
    pub fn new(starts: Vec<u32>, weights: Vec<u16>, n: usize, src_len: usize) -> Self {
        assert!(n >= 1 && weights.len() == starts.len() * n, "tap table shape");
        for (i, &s) in starts.iter().enumerate() {
            assert!(s as usize + n <= src_len, "taps of output {i} leave the source");
            let sum: u32 = weights[i * n..(i + 1) * n].iter().map(|&w| w as u32).sum();
            assert_eq!(sum, 1 << WEIGHT_BITS, "weights of output {i}");
        }
        Taps { starts, weights, n, src_len }
    }

    /// Number of outputs.
    pub fn len(&self) -> usize {
        self.starts.len()
    }

    /// True when there are no outputs.
    pub fn is_empty(&self) -> bool {
        self.starts.is_empty()
    }

    /// Taps per output.
    pub fn taps(&self) -> usize {
        self.n
    }

    /// Number of source samples the table reads from.
    pub fn src_len(&self) -> usize {
        self.src_len
    }

    /// First source index and weights of output `i`.
    pub fn get(&self, i: usize) -> (usize, &[u16]) {
        (self.starts[i] as usize, &self.weights[i * self.n..(i + 1) * self.n])
    }
}

/// Half-width of the box of [`box5`] (5x5). Sums are at most 25 * 255 = 6375: u16.
pub const BOX5_RADIUS: usize = 2;
const _: () = assert!(((2 * BOX5_RADIUS + 1) * (2 * BOX5_RADIUS + 1) * 255) < u16::MAX as usize);

/// Half-width of the Harris window: the structure tensor sums a 5x5 neighbourhood.
pub const HARRIS_RADIUS: usize = 2;
/// Harris `k` as a shift: `k = 1/16 = 0.0625`, inside the usual 0.04-0.06..0.1 range, and a
/// shift instead of a multiply.
pub const HARRIS_K_SHIFT: u32 = 4;
/// Bits dropped from the i64 response so it fits the i32 output.
pub const HARRIS_OUT_SHIFT: u32 = 12;
// Bit budget: central differences are within +-255 (9 bits signed), their products within
// 65025 (17 bits), a 5x5 sum within 25 * 65025 = 1_625_625 (21 bits: i32). In i64, the
// determinant is within [0, 1_625_625^2 = 2.64e12] (Cauchy-Schwarz) and tr^2 / 16 within
// [0, 6.6e11], so the response is within [-6.6e11, 2.64e12] and after the shift of 12 within
// [-1.7e8, 6.5e8]: an i32 with room to spare, no saturation needed.
const HARRIS_SUM_MAX: i64 = 25 * 255 * 255;
const _: () = assert!(((HARRIS_SUM_MAX * HARRIS_SUM_MAX) >> HARRIS_OUT_SHIFT) < i32::MAX as i64);
const _: () = assert!((((2 * HARRIS_SUM_MAX) * (2 * HARRIS_SUM_MAX)) >> (HARRIS_K_SHIFT + HARRIS_OUT_SHIFT)) < i32::MAX as i64);

/// Bits of a binary descriptor (BRIEF-256).
pub const BRIEF_BITS: usize = 256;
/// 64-bit words of a descriptor.
pub const BRIEF_WORDS: usize = BRIEF_BITS / 64;
/// A binary descriptor: bit `i` is bit `i % 64` of word `i / 64`.
pub type Descriptor = [u64; BRIEF_WORDS];

#[cfg(test)]
mod tests;
