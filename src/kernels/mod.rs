//! Fixed-point hot loops, each in two versions: [`scalar`], the oracle (safe, plain, one
//! output at a time, written straight from the definition), and [`lanes`], the same
//! arithmetic laid out for LLVM's loop vectorizer (whole rows, fixed strides, u16 lanes with
//! u32 widening accumulators), which becomes NEON on `thumbv7neon` and SSE2 on x86_64.
//! Both are integer-exact, so they agree bit for bit; `tests` checks that, on every target.
//!
//! There is no per-ISA file: stable Rust has no 32-bit ARM NEON intrinsics
//! (rust-lang/rust#111800), so the vector path is portable code whose code generation is
//! checked in the disassembly (`qemu/neon-check`); its one per-target choice is
//! [`WIDEN_LANE`]. The pipeline calls the `lanes` versions, re-exported here.

pub mod lanes;
pub mod scalar;

pub use lanes::{bilinear_shift, box5, brief_bits, composite, correlate, dot_u8, dots, hamming_many, harris, pyr_down, resample, resample_rows, warp_accumulate};

/// Bytes a lane takes in a `lanes` loop that widens bytes to u16 as it loads them. On 32-bit
/// ARM, LLVM vectorizes such a loop eight bytes at a time and lowers each eight-byte load
/// through core registers and the stack (`ldr`, `strd`, then `vld1.8 {dN}, [rM :64]` from
/// `sp`, which `qemu/neon-check` rejects); taken as byte pairs, the load is sixteen bytes into
/// a q register (`vld1.8`) whose halves widen (`vmovl.u8`). On x86 the pairs become byte
/// gathers (`pinsrb`), and single bytes vectorize.
#[cfg(target_arch = "arm")]
pub const WIDEN_LANE: usize = 2;
/// Bytes a lane takes in a `lanes` loop that widens bytes as it loads them (see the ARM
/// definition): single bytes off ARM.
#[cfg(not(target_arch = "arm"))]
pub const WIDEN_LANE: usize = 1;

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
/// Fraction bits the horizontal pass keeps: its i32 output is the value in Q8.
pub const MID_BITS: u32 = 8;
/// Shift after the horizontal pass: Q(8 + 14) -> Q8.
pub const H_SHIFT: u32 = WEIGHT_BITS - MID_BITS;
/// Shift after the vertical pass: Q(8 + 14) -> integer.
pub const V_SHIFT: u32 = WEIGHT_BITS + MID_BITS;
/// Largest sum of a window's absolute weights, in Q14: 1.25, the worst case of Catmull-Rom
/// (-1/16, 9/16, 9/16, -1/16 halfway between samples); non-negative filters have exactly 1.
pub const ABS_WEIGHT_SUM_MAX: i64 = 5 << (WEIGHT_BITS - 2);
// Bit budget of both passes, in i32, with negative lobes: a horizontal sum lies within
// +-255 * 1.25 * 2^14 (23 bits), its Q8 result within +-255 * 1.25 * 2^8 = +-81600 (18 bits),
// and the vertical sum of those within +-81600 * 1.25 * 2^14 = +-1.67e9 < 2^31. Shifts are
// arithmetic (floor); the result is clamped to 0..=255 (overshoot at edges saturates).
const MID_MAX: i64 = (255 * ABS_WEIGHT_SUM_MAX + (1 << (H_SHIFT - 1))) >> H_SHIFT;
const _: () = assert!(MID_MAX * ABS_WEIGHT_SUM_MAX + (1 << (V_SHIFT - 1)) < i32::MAX as i64);

/// Resampling weights along one axis: output `i` reads source samples
/// `starts[i] .. starts[i] + n` with signed Q14 weights `weights[i * n ..][.. n]`.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Taps {
    starts: Vec<u32>,
    weights: Vec<i16>,
    n: usize,
    src_len: usize,
}

impl Taps {
    /// Checks and wraps a table.
    ///
    /// # Panics
    /// When a window leaves `0..src_len`, the lengths disagree, or some output's weights do
    /// not sum to `1 << WEIGHT_BITS` or their absolute values to more than
    /// [`ABS_WEIGHT_SUM_MAX`] (a bug in the table builder, not bad input).
    pub fn new(starts: Vec<u32>, weights: Vec<i16>, n: usize, src_len: usize) -> Self {
        assert!(n >= 1 && weights.len() == starts.len() * n, "tap table shape");
        for (i, &s) in starts.iter().enumerate() {
            assert!(s as usize + n <= src_len, "taps of output {i} leave the source");
            let w = &weights[i * n..(i + 1) * n];
            assert_eq!(w.iter().map(|&w| w as i64).sum::<i64>(), 1 << WEIGHT_BITS, "weights of output {i}");
            assert!(w.iter().map(|&w| (w as i64).abs()).sum::<i64>() <= ABS_WEIGHT_SUM_MAX, "absolute weights of output {i}");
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
    pub fn get(&self, i: usize) -> (usize, &[i16]) {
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

/// Fraction bits of warp sample positions: coordinates reach the kernels in Q16 (i32 holds
/// +-32768 pixels, eight times the largest 4096-pixel image) and are rounded to Q8 (1/256
/// pixel, an error of at most 1/512 pixel) for the bilinear weights.
pub const WARP_COORD_BITS: u32 = 16;
/// Fraction bits of the bilinear weights and of a warped sample: Q8, each weight 0..=256 and
/// the four summing to exactly 256, so a sample is at most 255 * 256 = 65280: u16 lanes.
pub const WARP_FRAC_BITS: u32 = 8;
/// Largest total of the frame weights of one accumulation. A pixel's sum over frames of
/// sample (Q8, <= 65280) times weight is then below 65280 * 65535 < 2^32, and its sum of
/// squared samples ([`warp_square`], <= 65025) times weight below 65025 * 65535: both u32, no
/// saturation.
pub const WARP_WEIGHT_TOTAL: u16 = u16::MAX;
const _: () = assert!((255u64 << WARP_FRAC_BITS) * WARP_WEIGHT_TOTAL as u64 <= u32::MAX as u64);

/// One output row span of a warp: output pixel `i` (0..n) samples the source at
/// `(x + i * dx, y + i * dy)`, Q16 ([`WARP_COORD_BITS`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Span {
    /// Source x of the first output, Q16.
    pub x: i32,
    /// Source y of the first output, Q16.
    pub y: i32,
    /// Source x step per output, Q16.
    pub dx: i32,
    /// Source y step per output, Q16.
    pub dy: i32,
}

impl Span {
    /// A pure shift: every output steps one source pixel right (the fast path).
    pub fn is_shift(&self) -> bool {
        self.dx == 1 << WARP_COORD_BITS && self.dy == 0
    }
}

/// The accumulator rows of one warp span (`n` outputs): the Q8 sample sums of each channel
/// (planar: red, green, blue), the squared-sample sums of green (the spread across frames is
/// read from one channel: a third of the traffic of all three), `n` each, and the coverage
/// difference row (`n + 1`); and a work row.
#[derive(Debug)]
pub struct WarpRow<'a> {
    /// Sample times weight, per channel.
    pub acc: [&'a mut [u32]; 3],
    /// Squared green sample ([`warp_square`]) times weight.
    pub sq: &'a mut [u32],
    /// Coverage differences.
    pub cover: &'a mut [i32],
    /// Work space of at least `3 n` entries, any content: the vector kernel's samples between
    /// its two passes (the caller keeps it, so no row pays for a fresh buffer). The oracle
    /// does not use it.
    pub samples: &'a mut [u16],
}

/// The square of a Q8 sample in grey levels squared, rounded half up: `s^2 / 2^16`, at most
/// 65025 (`s <= 65280`, and `s^2 + 2^15` fits a u32). The square of the exact sample, not of
/// the sample rounded to 8 bits: that one overstates the spread across frames by up to
/// `2 g |round(g) - g|` (255 grey levels squared) where frames agree between two levels.
pub fn warp_square(s: u16) -> u32 {
    (s as u32 * s as u32 + (1 << 15)) >> 16
}

/// A Q16 warp coordinate ([`WARP_COORD_BITS`]) rounded half up to Q8 ([`WARP_FRAC_BITS`]).
pub fn warp_q8(v: i64) -> i64 {
    (v + (1 << (WARP_COORD_BITS - WARP_FRAC_BITS - 1))) >> (WARP_COORD_BITS - WARP_FRAC_BITS)
}

/// The Q8 bilinear weights ([`bilinear_q8`]) at a Q8 position's fractions.
pub fn warp_weights(x: i64, y: i64) -> [u16; 4] {
    let frac = (1 << WARP_FRAC_BITS) - 1;
    bilinear_q8((x & frac) as u32, (y & frac) as u32)
}

/// Bilinear weights (Q8, summing to exactly 256) of the four neighbours `[p00, p01, p10, p11]`
/// (x then y) for fractions `fx, fy` in 0..256 (Q8): each product rounded half up, the
/// rounding residue put on the largest weight (the first one on ties).
pub fn bilinear_q8(fx: u32, fy: u32) -> [u16; 4] {
    debug_assert!(fx < 256 && fy < 256);
    let (gx, gy) = (256 - fx, 256 - fy);
    let mut w = [gx * gy, fx * gy, gx * fy, fx * fy].map(|p| (p + 128) >> 8);
    let big = (0..4).fold(0, |b, k| if w[k] > w[b] { k } else { b });
    w[big] = w[big] + 256 - w.iter().sum::<u32>();
    w.map(|v| v as u16)
}
// Lucas-Kanade formats (`align`): positions Q8 in i32 (images up to 2^23 pixels wide),
// intensities Q4 in i16, steepest-descent values Q6 in i16, sums i64. Nothing saturates or
// wraps: a position outside the image panics (callers test first), a steepest-descent value
// is within SD_MAX by construction (debug builds check), and every sum is exact.

/// Fraction bits of a sample position (Q8, 1/256 pixel) and of the bilinear weights
/// `256 - f` and `f` (each in `0..=256`).
pub const POS_BITS: u32 = 8;
/// Fraction bits of a sampled or template intensity: Q4, `0..=SAMPLE_MAX` in an i16.
pub const SAMPLE_BITS: u32 = 4;
/// Largest Q4 intensity, 255 << 4 = 4080 (12 bits).
pub const SAMPLE_MAX: i32 = 255 << SAMPLE_BITS;
/// Shift from the exact Q16 bilinear sum to Q4.
pub const SAMPLE_SHIFT: u32 = 2 * POS_BITS - SAMPLE_BITS;
/// Rounding bias of [`SAMPLE_SHIFT`] (round half up; the sum is never negative).
pub const SAMPLE_BIAS: u32 = 1 << (SAMPLE_SHIFT - 1);
// Bit budget of the bilinear sample: the horizontal blend of two u8 with Q8 weights summing
// to 256 is at most 255 * 256 = 65280 (u16 lanes), the vertical blend of two of those at most
// 255 * 2^16 (24 bits: u32 lanes with 8 bits to spare). Both are exact; only the final shift
// rounds, so the result is within 1/32 of a level of the exact blend at the Q8 position.
const _: () = assert!(255 << POS_BITS <= u16::MAX as u32);
const _: () = assert!((255u64 << (2 * POS_BITS)) + SAMPLE_BIAS as u64 <= i32::MAX as u64);
const _: () = assert!(((255 << (2 * POS_BITS)) + SAMPLE_BIAS) >> SAMPLE_SHIFT == SAMPLE_MAX as u32);

/// Fraction bits of a steepest-descent value: Q6 of (central difference) x (warp Jacobian).
pub const SD_BITS: u32 = 6;
/// Bound on a steepest-descent value: the central difference is within +-255 and, in the
/// centred coordinates of `align` (|u|, |v| <= 1 with u^2 + v^2 <= 1), each parameter's
/// `|jx| + |jy|` is at most sqrt 2 (< 99/70; similarity's rotation and scale, while the
/// homography's `u^2 + |uv|` is at most 1.21), so 255 * 99/70 * 64 = 23082 fits an i16.
pub const SD_MAX: i32 = 255 * 99 * (1 << SD_BITS) / 70 + 1;
const _: () = assert!(SD_MAX <= i16::MAX as i32);

/// Lanes of [`dots`]'s row of i32 accumulators.
pub const DOT_LANES: usize = 64;
/// Products each i32 lane of [`dots`] takes before it is widened into its i64 total.
/// Budget: an operand of the first row is a Q4 sample (|a| <= 4080, 12 bits), one of a plane
/// at most [`SD_MAX`] (15 bits), so a product is under 2^27 and 16 of them under
/// 1.51e9 < 2^31 - 1. The i64 totals are exact for any image: 4080 * 23082 * n < 2^63 for
/// n < 9.7e10 pixels.
pub const DOT_ROUNDS: usize = 16;
const _: () = assert!((DOT_ROUNDS as i64) * (SAMPLE_MAX as i64) * (SD_MAX as i64) <= i32::MAX as i64);

/// Products [`dot_u8`] (and [`correlate`], a shift) sums in u32 before it widens: 65536 products of at most 255^2 stay
/// under 2^32.
pub const DOT_U8_ROUNDS: usize = 1 << 16;
const _: () = assert!((DOT_U8_ROUNDS as u64) * 255 * 255 <= u32::MAX as u64);

/// Bilinear sample of the u8 image `src` (`width x height`, at least 2x2) at the Q8 position
/// `(x, y)`, as a Q4 intensity: the definition [`scalar::bilinear_shift`] and the general-warp
/// path of `align` share (a per-pixel gather, which NEON cannot vectorize).
///
/// The integer part selects the top-left pixel, clamped to `width - 2` / `height - 2` so a
/// position on the last row or column blends it with weight 256 instead of reading past it.
/// The Q16 blend is exact; the shift to Q4 rounds half up.
///
/// # Panics
/// When the position is outside `[0, (width - 1) * 256] x [0, (height - 1) * 256]` or
/// `src` is shorter than `width * height` (debug builds check the image size).
#[inline(always)]
pub fn bilinear_point(src: &[u8], width: usize, height: usize, x: i32, y: i32) -> i16 {
    debug_assert!(width >= 2 && height >= 2 && src.len() >= width * height);
    assert!(x >= 0 && y >= 0 && x <= ((width - 1) << POS_BITS) as i32 && y <= ((height - 1) << POS_BITS) as i32, "sample position outside the image");
    let one = 1u32 << POS_BITS;
    let (xi, yi) = (((x >> POS_BITS) as usize).min(width - 2), ((y >> POS_BITS) as usize).min(height - 2));
    let (fx, fy) = (x as u32 - ((xi as u32) << POS_BITS), y as u32 - ((yi as u32) << POS_BITS));
    let px = |xx: usize, yy: usize| src[yy * width + xx] as u32;
    let top = px(xi, yi) * (one - fx) + px(xi + 1, yi) * fx;
    let bottom = px(xi, yi + 1) * (one - fx) + px(xi + 1, yi + 1) * fx;
    ((top * (one - fy) + bottom * fy + SAMPLE_BIAS) >> SAMPLE_SHIFT) as i16
}


/// Bits of a binary descriptor (BRIEF-256).
pub const BRIEF_BITS: usize = 256;
/// 64-bit words of a descriptor.
pub const BRIEF_WORDS: usize = BRIEF_BITS / 64;
/// A binary descriptor: bit `i` is bit `i % 64` of word `i / 64`.
pub type Descriptor = [u64; BRIEF_WORDS];

/// A BRIEF pattern as offset pairs into an image of box sums, with the smallest and largest
/// offset, found once per pattern: [`lanes::brief_bits`] then checks one range a descriptor
/// instead of each of its 512 loads (a compare and a branch each, about 40% of its ARM
/// instructions).
#[derive(Debug, Clone)]
pub struct BriefPattern {
    pairs: [[isize; 2]; BRIEF_BITS],
    lo: isize,
    hi: isize,
}

impl BriefPattern {
    /// The pattern whose bit `i` compares the sums at offsets `pairs[i][0]` and `pairs[i][1]`.
    pub fn new(pairs: [[isize; 2]; BRIEF_BITS]) -> Self {
        let all = pairs.iter().flatten();
        let (lo, hi) = (*all.clone().min().expect("256 pairs"), *all.max().expect("256 pairs"));
        BriefPattern { pairs, lo, hi }
    }
}

#[cfg(test)]
mod tests;
