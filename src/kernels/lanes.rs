//! The vector-friendly versions: the same arithmetic as [`super::scalar`], reorganised into
//! whole-row passes over u16 lanes that LLVM vectorizes (NEON `vld2`/`vmla.i16`/`vmlal.u16`
//! on the device). Bounds checks are hoisted by slicing rows to their exact length before
//! each loop; the one `unsafe` is [`brief_bits`]'s gather, whose offsets are data, checked
//! as a range once a descriptor.

use super::{pyr_down_size, warp_q8, warp_square, warp_weights, BriefPattern, Descriptor, Span, Taps, WarpRow, BRIEF_BITS, DOT_LANES, DOT_ROUNDS, DOT_U8_ROUNDS, H_SHIFT, POS_BITS, PYR_BIAS, PYR_SHIFT, SAMPLE_BIAS, SAMPLE_MAX, SAMPLE_SHIFT, SD_MAX, V_SHIFT, WARP_FRAC_BITS, WIDEN_LANE};

/// `out[j] = f([rows[0][j], .., rows[K - 1][j]])` for every `j` of `out`, in
/// [`WIDEN_LANE`]-byte lanes, then the odd byte left over.
///
/// Plain loops over `K`, not `array::map`: the library build does not inline `map`, and the
/// loop then neither knows the lengths nor vectorizes.
///
/// # Panics
/// When a row is shorter than `out`.
#[inline(always)]
fn widen<const K: usize>(rows: [&[u8]; K], out: &mut [u16], f: impl Fn([u8; K]) -> u16) {
    let (lanes, rest) = out.as_chunks_mut::<WIDEN_LANE>();
    let n = lanes.len();
    let mut chunks: [&[[u8; WIDEN_LANE]]; K] = [&[]; K];
    for k in 0..K {
        chunks[k] = &rows[k].as_chunks::<WIDEN_LANE>().0[..n];
    }
    let mut v = [0u8; K];
    for i in 0..n {
        for j in 0..WIDEN_LANE {
            for k in 0..K {
                v[k] = chunks[k][i][j];
            }
            lanes[i][j] = f(v);
        }
    }
    let done = n * WIDEN_LANE;
    for (j, o) in rest.iter_mut().enumerate() {
        for k in 0..K {
            v[k] = rows[k][done + j];
        }
        *o = f(v);
    }
}

/// One pyramid level down; bit-identical to [`super::scalar::pyr_down`].
///
/// Each source row is padded by one replicated pixel on the left (and one or two on the
/// right), split into even and odd pixels, and filtered as
/// `e[x] + 3 o[x] + 3 e[x+1] + o[x+1]` into u16; the vertical pass adds four such rows with
/// the same weights, all in u16 lanes (bit budget in `kernels`).
///
/// # Panics
/// When a buffer's length does not match its size, or `channels` is not 1 or 3.
pub fn pyr_down(src: &[u8], width: usize, height: usize, channels: usize, dst: &mut [u8]) {
    match channels {
        1 => pyr_down_n::<1>(src, width, height, dst),
        3 => pyr_down_n::<3>(src, width, height, dst),
        _ => panic!("pyr_down: {channels} channels (1 or 3 supported)"),
    }
}

// One instance per channel count, never inlined, so each stays a symbol of its own in the
// library: `qemu/neon-check` finds them in the disassembly by name.
#[inline(never)]
fn pyr_down_n<const C: usize>(src: &[u8], width: usize, height: usize, dst: &mut [u8]) {
    let (ow, oh) = pyr_down_size(width, height);
    assert_eq!(src.len(), width * height * C, "source length");
    assert_eq!(dst.len(), ow * oh * C, "destination length");
    if ow == 0 || oh == 0 {
        return;
    }
    let n = ow * C;
    // Horizontal pass of every source row (each feeds two output rows).
    let mut hrows = vec![0u16; height * n];
    let mut padded = vec![0u8; (2 * ow + 2) * C];
    let mut even = vec![0u16; (ow + 1) * C];
    let mut odd = vec![0u16; (ow + 1) * C];
    for (row, out) in src.chunks_exact(width * C).zip(hrows.chunks_exact_mut(n)) {
        padded[..C].copy_from_slice(&row[..C]);
        padded[C..C + row.len()].copy_from_slice(row);
        let last = &row[row.len() - C..];
        for px in padded[C + row.len()..].chunks_exact_mut(C) {
            px.copy_from_slice(last);
        }
        split_even_odd::<C>(&padded, &mut even, &mut odd);
        h_binomial(&even[..n], &odd[..n], &even[C..C + n], &odd[C..C + n], out);
    }
    // Vertical pass: output row y reads source rows 2y - 1 ..= 2y + 2, clamped.
    let row = |r: usize| &hrows[r.min(height - 1) * n..][..n];
    for (y, out) in dst.chunks_exact_mut(n).enumerate() {
        let top = row((2 * y).saturating_sub(1));
        v_binomial(top, row(2 * y), row(2 * y + 1), row(2 * y + 2), out);
    }
}

/// Pixel pairs of `padded` to widened `even` and `odd` pixels (NEON: `vld2`/`vld3` + `vmovl`).
#[inline(always)]
fn split_even_odd<const C: usize>(padded: &[u8], even: &mut [u16], odd: &mut [u16]) {
    let pairs = padded.chunks_exact(2 * C);
    for ((pair, e), o) in pairs.zip(even.chunks_exact_mut(C)).zip(odd.chunks_exact_mut(C)) {
        for c in 0..C {
            e[c] = pair[c] as u16;
            o[c] = pair[C + c] as u16;
        }
    }
}

#[inline(always)]
fn h_binomial(e0: &[u16], o0: &[u16], e1: &[u16], o1: &[u16], out: &mut [u16]) {
    let n = out.len();
    let (e0, o0, e1, o1) = (&e0[..n], &o0[..n], &e1[..n], &o1[..n]);
    for i in 0..n {
        out[i] = e0[i] + 3 * (o0[i] + e1[i]) + o1[i];
    }
}

#[inline(always)]
fn v_binomial(r0: &[u16], r1: &[u16], r2: &[u16], r3: &[u16], out: &mut [u8]) {
    let n = out.len();
    let (r0, r1, r2, r3) = (&r0[..n], &r1[..n], &r2[..n], &r3[..n]);
    for i in 0..n {
        let s = r0[i] + 3 * (r1[i] + r2[i]) + r3[i] + PYR_BIAS as u16;
        out[i] = (s >> PYR_SHIFT) as u8;
    }
}

/// Separable resampling by tap tables; bit-identical to [`super::scalar::resample`].
///
/// The horizontal pass (a gather: each output reads its own window) fills one i32 Q8 row per
/// source row, in a ring as deep as the vertical window; the vertical pass is a row-wide multiply-accumulate
/// into i32 (NEON `vmla.i32`), one source row per tap, then a clamp to 0..=255.
///
/// # Panics
/// When a buffer's length does not match the tables, or `channels` is not 1 or 3.
pub fn resample(src: &[u8], xt: &Taps, yt: &Taps, channels: usize, dst: &mut [u8]) {
    let n = xt.len() * channels;
    assert_eq!(dst.len(), n * yt.len(), "destination length");
    resample_rows(src, xt, yt, channels, &mut |y, row| dst[y * n..(y + 1) * n].copy_from_slice(row));
}

/// [`resample`] a row at a time: `each(y, row)` takes output row `y`, top to bottom, and no
/// output image is made (a consumer such as the composite uses each row as it comes). The
/// kernel itself; [`resample`] is this writing into an image (one row copy each), and is what
/// the tests compare with the oracle.
///
/// # Panics
/// When the source's length does not match the tables, or `channels` is not 1 or 3.
pub fn resample_rows(src: &[u8], xt: &Taps, yt: &Taps, channels: usize, each: &mut dyn FnMut(usize, &[u8])) {
    match channels {
        1 => resample_n::<1>(src, xt, yt, each),
        3 => resample_n::<3>(src, xt, yt, each),
        _ => panic!("resample: {channels} channels (1 or 3 supported)"),
    }
}

#[inline(never)]
fn resample_n<const C: usize>(src: &[u8], xt: &Taps, yt: &Taps, each: &mut dyn FnMut(usize, &[u8])) {
    let (sw, sh, ow) = (xt.src_len(), yt.src_len(), xt.len());
    assert_eq!(src.len(), sw * sh * C, "source length");
    let n = ow * C;
    if n == 0 || yt.is_empty() {
        return;
    }
    // The horizontal pass of each source row, kept in a ring of as many rows as a window
    // has taps (row r in slot r % taps): windows move down the source, so each row is computed
    // once and memory is a few rows, not an image.
    let taps = yt.taps();
    let mut hrows = vec![0i32; taps * n];
    let mut held = vec![usize::MAX; taps];
    let mut acc = vec![0i32; n];
    let mut out = vec![0u8; n];
    for y in 0..yt.len() {
        let (sy, ws) = yt.get(y);
        for r in sy..sy + taps {
            if held[r % taps] != r {
                h_taps::<C>(&src[r * sw * C..(r + 1) * sw * C], xt, &mut hrows[(r % taps) * n..][..n]);
                held[r % taps] = r;
            }
        }
        acc.fill(1 << (V_SHIFT - 1));
        for (j, &w) in ws.iter().enumerate() {
            let r = (sy + j) % taps;
            v_mac(&mut acc, &hrows[r * n..][..n], w);
        }
        for (o, &a) in out.iter_mut().zip(&acc) {
            *o = (a >> V_SHIFT).clamp(0, 255) as u8;
        }
        each(y, &out);
    }
}

#[inline(always)]
fn h_taps<const C: usize>(row: &[u8], xt: &Taps, out: &mut [i32]) {
    for (x, px) in out.chunks_exact_mut(C).enumerate() {
        let (sx, ws) = xt.get(x);
        let window = &row[sx * C..(sx + ws.len()) * C];
        let mut acc = [1i32 << (H_SHIFT - 1); C];
        for (s, &w) in window.chunks_exact(C).zip(ws) {
            for c in 0..C {
                acc[c] += w as i32 * s[c] as i32;
            }
        }
        for c in 0..C {
            px[c] = acc[c] >> H_SHIFT;
        }
    }
}

#[inline(always)]
fn v_mac(acc: &mut [i32], row: &[i32], w: i16) {
    let row = &row[..acc.len()];
    for (a, &h) in acc.iter_mut().zip(row) {
        *a += w as i32 * h;
    }
}

/// Harris response; bit-identical to [`super::scalar::harris`].
///
/// Row passes: a source row's central differences and their products, into a ring of five
/// i32 rows (the window's height; rows clamped at the borders). The window's vertical sums
/// are running sums (per output row, the row entering the window added and the
/// one leaving subtracted in one pass), padded by replication, summed horizontally, and the
/// response taken from those. Memory is a few rows, not images.
///
/// # Panics
/// When a buffer's length does not match `width * height`.
#[inline(never)]
pub fn harris(src: &[u8], width: usize, height: usize, out: &mut [i32]) {
    use super::HARRIS_RADIUS;
    assert_eq!(src.len(), width * height, "source length");
    assert_eq!(out.len(), width * height, "output length");
    let (w, h) = (width, height);
    if w == 0 || h == 0 {
        return;
    }
    let r = HARRIS_RADIUS;
    let taps = 2 * r + 1;
    let clamp = |y: isize| y.clamp(0, h as isize - 1) as usize;
    let row = |y: usize| &src[y * w..][..w];
    // The products (xx, yy, xy) of source row `y`.
    let (mut gx, mut gy) = (vec![0i16; w], vec![0i16; w]);
    let mut products_of = |y: usize, p: &mut [Vec<i32>; 3]| {
        gradients(row(y.saturating_sub(1)), row(y), row((y + 1).min(h - 1)), &mut gx, &mut gy);
        let [xx, yy, xy] = p;
        products(&gx, &gy, xx, yy, xy);
    };
    // ring[slot] holds the products of source row `held[slot]`, slot = row % taps; `fresh`
    // takes a new row's products, swapped into its slot once the row leaving the window (which
    // may have the same slot) is out of the sums.
    let mut ring = vec![[vec![0i32; w], vec![0i32; w], vec![0i32; w]]; taps];
    let mut held = vec![usize::MAX; taps];
    let mut fresh = [vec![0i32; w], vec![0i32; w], vec![0i32; w]];
    // Vertical sums of the window of output row y, with `r` replicated entries each side,
    // and their horizontal sums.
    let mut vs = [vec![0i32; w + 2 * r], vec![0i32; w + 2 * r], vec![0i32; w + 2 * r]];
    let mut hs = [vec![0i32; w], vec![0i32; w], vec![0i32; w]];
    for y in 0..h {
        if y == 0 {
            // The window is rows clamp(-r ..= r): all of them enter.
            for k in 0..taps {
                let sy = clamp(k as isize - r as isize);
                let slot = sy % taps;
                if held[slot] != sy {
                    held[slot] = sy;
                    products_of(sy, &mut ring[slot]);
                }
                for (v, p) in vs.iter_mut().zip(&ring[slot]) {
                    add_into(&mut v[r..r + w], p);
                }
            }
        } else {
            // Then one row enters and one leaves per output row.
            let (entering, leaving) = (clamp((y + r) as isize), clamp(y as isize - r as isize - 1));
            let (slot, out_slot) = (entering % taps, leaving % taps);
            let new = held[slot] != entering;
            if new {
                products_of(entering, &mut fresh);
            }
            let incoming = if new { &fresh } else { &ring[slot] };
            for ((v, p), q) in vs.iter_mut().zip(incoming).zip(&ring[out_slot]) {
                update(&mut v[r..r + w], p, q);
            }
            if new {
                held[slot] = entering;
                std::mem::swap(&mut ring[slot], &mut fresh);
            }
        }
        for (v, hsum) in vs.iter_mut().zip(hs.iter_mut()) {
            let (first, last) = (v[r], v[r + w - 1]);
            v[..r].fill(first);
            v[r + w..].fill(last);
            window_sum(v, hsum);
        }
        response(&hs[0], &hs[1], &hs[2], &mut out[y * w..][..w]);
    }
}

/// Central differences of row `mid` (replicated at the ends) and between rows `down` and `up`.
#[inline(always)]
fn gradients(up: &[u8], mid: &[u8], down: &[u8], gx: &mut [i16], gy: &mut [i16]) {
    let w = gx.len();
    if w > 1 {
        gx[0] = mid[1] as i16 - mid[0] as i16;
        gx[w - 1] = mid[w - 1] as i16 - mid[w - 2] as i16;
        for ((g, &a), &b) in gx[1..w - 1].iter_mut().zip(&mid[2..]).zip(&mid[..w - 2]) {
            *g = a as i16 - b as i16;
        }
    } else {
        gx[0] = 0;
    }
    for ((g, &a), &b) in gy.iter_mut().zip(down).zip(up) {
        *g = a as i16 - b as i16;
    }
}

/// The gradients' products gx^2, gy^2 and gx gy. (A pass of its own: fused with the
/// differences, LLVM squared them on ARM through widened bytes and half the work stayed
/// scalar.)
#[inline(always)]
fn products(gx: &[i16], gy: &[i16], xx: &mut [i32], yy: &mut [i32], xy: &mut [i32]) {
    let n = xx.len();
    let (gx, gy, yy, xy) = (&gx[..n], &gy[..n], &mut yy[..n], &mut xy[..n]);
    for i in 0..n {
        let (a, b) = (gx[i] as i32, gy[i] as i32);
        xx[i] = a * a;
        yy[i] = b * b;
        xy[i] = a * b;
    }
}

#[inline(always)]
fn update(acc: &mut [i32], add: &[i32], sub: &[i32]) {
    let (add, sub) = (&add[..acc.len()], &sub[..acc.len()]);
    for i in 0..acc.len() {
        acc[i] += add[i] - sub[i];
    }
}

#[inline(always)]
fn add_into(acc: &mut [i32], row: &[i32]) {
    let row = &row[..acc.len()];
    for (a, &b) in acc.iter_mut().zip(row) {
        *a += b;
    }
}

/// Sums of 5 consecutive entries of the padded row `v` (a pass of its own: fused with the
/// response, LLVM vectorized neither on ARM).
#[inline(always)]
fn window_sum(v: &[i32], out: &mut [i32]) {
    const _: () = assert!(super::HARRIS_RADIUS == 2, "window_sum adds 5 taps");
    let n = out.len();
    let v = &v[..n + 4];
    // Written out: as an iterator sum over the taps, LLVM did not vectorize it for ARM.
    for i in 0..n {
        out[i] = v[i] + v[i + 1] + v[i + 2] + v[i + 3] + v[i + 4];
    }
}

/// The response from the window sums. The sums of squares are non-negative, they and `|sxy|`
/// are below 2^21 and the trace below 2^22, so every product is an unsigned 32 x 32 -> 64-bit
/// multiply (NEON `vmull.u32`; SSE2 `pmuludq`, where a signed i64 multiply stays scalar) with
/// the same value as the signed one; the differences are then taken in i64.
#[inline(always)]
fn response(sxx: &[i32], syy: &[i32], sxy: &[i32], out: &mut [i32]) {
    use super::{HARRIS_K_SHIFT, HARRIS_OUT_SHIFT};
    let n = out.len();
    let (sxx, syy, sxy) = (&sxx[..n], &syy[..n], &sxy[..n]);
    for i in 0..n {
        let (a, b, c) = (sxx[i] as u32 as u64, syy[i] as u32 as u64, sxy[i].unsigned_abs() as u64);
        let t = (sxx[i] as u32 + syy[i] as u32) as u64;
        out[i] = (((a * b) as i64 - (c * c) as i64 - ((t * t) >> HARRIS_K_SHIFT) as i64) >> HARRIS_OUT_SHIFT) as i32;
    }
}

/// 5x5 box sums; bit-identical to [`super::scalar::box5`]. Two separable passes of row-wide
/// u16 adds: the five bytes of each horizontal window widened and summed in one pass
/// (`widen`), then a running sum of those down the columns, each output row the one above it
/// plus the row entering the window less the row leaving it (NEON `vadd.i16`, `vsub.i16`;
/// wrapping, and exact since every sum fits in u16). Only the border is zeroed.
///
/// # Panics
/// When a buffer's length does not match `width * height`.
#[inline(never)]
pub fn box5(src: &[u8], width: usize, height: usize, out: &mut [u16]) {
    let (w, h, r) = (width, height, super::BOX5_RADIUS);
    assert_eq!(src.len(), w * h, "source length");
    assert_eq!(out.len(), w * h, "output length");
    if w <= 2 * r || h <= 2 * r {
        out.fill(0);
        return;
    }
    let n = w - 2 * r;
    // Horizontal 5-sums of every row, then vertical 5-sums of those.
    let mut rows = vec![0u16; h * n];
    for (y, dst) in rows.chunks_exact_mut(n).enumerate() {
        let row = &src[y * w..][..w];
        let window: [&[u8]; 2 * super::BOX5_RADIUS + 1] = std::array::from_fn(|k| &row[k..]);
        widen(window, dst, |v| v.iter().map(|&b| b as u16).sum());
    }
    let hrow = |y: usize| &rows[y * n..][..n];
    out[..r * w].fill(0);
    out[(h - r) * w..].fill(0);
    for y in r..h - r {
        let (above, rest) = out.split_at_mut(y * w);
        let line = &mut rest[..w];
        line[..r].fill(0);
        line[r + n..].fill(0);
        let dst = &mut line[r..r + n];
        if y == r {
            dst.copy_from_slice(hrow(0));
            for k in 1..=2 * r {
                dst.iter_mut().zip(hrow(k)).for_each(|(o, &v)| *o += v);
            }
        } else {
            let prev = &above[(y - 1) * w + r..][..n];
            let (enter, leave) = (hrow(y + r), hrow(y - r - 1));
            for i in 0..n {
                dst[i] = prev[i].wrapping_add(enter[i]).wrapping_sub(leave[i]);
            }
        }
    }
}

/// Warp and accumulate one row span; bit-identical to [`super::scalar::warp_accumulate`].
///
/// A shift (the camera translates, so most frames) has one set of bilinear weights for the
/// whole span and consecutive source pixels: the outputs inside the source are one run, done
/// in two vector passes that meet in `row.samples` (`bilinear_rows`, then
/// `accumulate_rows`; fused, with u32 sums in the loop, LLVM goes four lanes wide and
/// widens each byte on its own), and the coverage as the run's two ends. Any other span is a
/// gather, which NEON cannot do (`gather_rows`); its outputs inside the source are one run
/// too, and the same accumulation pass takes its samples.
///
/// # Panics
/// As the oracle, and when `row.samples` is shorter than `3 n` (a span of `n` outputs).
#[inline(never)]
pub fn warp_accumulate(src: &[u8], sw: usize, sh: usize, span: Span, w: u16, row: WarpRow) {
    let WarpRow { acc, sq, cover, samples } = row;
    let n = cover.len() - 1;
    assert_eq!(src.len(), sw * sh * 3, "source length");
    assert!(acc.iter().all(|a| a.len() == n) && sq.len() == n, "accumulator lengths");
    assert!(samples.len() >= 3 * n, "work row shorter than three entries an output");
    if !span.is_shift() {
        let Some((lo, hi)) = gather_rows(src, sw, sh, span, n, samples) else { return };
        let [r, g, b] = acc;
        accumulate_rows(&samples[..3 * (hi - lo)], w, &mut r[lo..hi], &mut g[lo..hi], &mut b[lo..hi], &mut sq[lo..hi]);
        cover[lo] += w as i32;
        cover[hi] -= w as i32;
        return;
    }
    let (x, y) = (warp_q8(span.x as i64), warp_q8(span.y as i64));
    let (ix, iy) = (x >> WARP_FRAC_BITS, y >> WARP_FRAC_BITS);
    if iy < 0 || iy + 1 >= sh as i64 || sw < 2 {
        return;
    }
    // Outputs i with 0 <= ix + i <= sw - 2.
    let (lo, hi) = ((-ix).clamp(0, n as i64) as usize, (sw as i64 - 1 - ix).clamp(0, n as i64) as usize);
    if lo >= hi {
        return;
    }
    let k = warp_weights(x, y);
    let m = 3 * (hi - lo);
    let first = (iy as usize * sw + (ix + lo as i64) as usize) * 3;
    let (top, bottom) = (&src[first..first + m + 3], &src[first + sw * 3..first + sw * 3 + m + 3]);
    let s = &mut samples[..m];
    bilinear_rows([&top[..m], &top[3..], &bottom[..m], &bottom[3..]], k, s);
    let [r, g, b] = acc;
    accumulate_rows(s, w, &mut r[lo..hi], &mut g[lo..hi], &mut b[lo..hi], &mut sq[lo..hi]);
    cover[lo] += w as i32;
    cover[hi] -= w as i32;
}

/// The bilinear samples of a general span's outputs whose 2x2 neighbourhood is inside the
/// source, three a output from `out[0]`, as the oracle forms them; the run `[lo, hi)` of those
/// outputs, `None` when there are none. Each Q8 coordinate moves monotonically along the span
/// (its Q16 position is linear), so the outputs inside are one run: found from both ends,
/// then gathered without a test a pixel. Positions step by addition, `x + i dx` exactly.
fn gather_rows(src: &[u8], sw: usize, sh: usize, span: Span, n: usize, out: &mut [u16]) -> Option<(usize, usize)> {
    if sw < 2 || sh < 2 {
        return None;
    }
    let q16 = |i: usize| (span.x as i64 + i as i64 * span.dx as i64, span.y as i64 + i as i64 * span.dy as i64);
    let inside = |i: usize| {
        let (x, y) = q16(i);
        let (ix, iy) = (warp_q8(x) >> WARP_FRAC_BITS, warp_q8(y) >> WARP_FRAC_BITS);
        ix >= 0 && iy >= 0 && ix + 1 < sw as i64 && iy + 1 < sh as i64
    };
    let lo = (0..n).find(|&i| inside(i))?;
    let hi = (lo..n).rev().find(|&i| inside(i)).unwrap_or(lo) + 1;
    let stride = sw * 3;
    let (mut x, mut y) = q16(lo);
    for o in out[..3 * (hi - lo)].as_chunks_mut::<3>().0 {
        let (qx, qy) = (warp_q8(x), warp_q8(y));
        let k = warp_weights(qx, qy);
        let p = ((qy >> WARP_FRAC_BITS) as usize * sw + (qx >> WARP_FRAC_BITS) as usize) * 3;
        let (t, b) = (&src[p..p + 6], &src[p + stride..p + stride + 6]);
        for c in 0..3 {
            o[c] = t[c] as u16 * k[0] + t[3 + c] as u16 * k[1] + b[c] as u16 * k[2] + b[3 + c] as u16 * k[3];
        }
        (x, y) = (x + span.dx as i64, y + span.dy as i64);
    }
    Some((lo, hi))
}

/// The four-neighbour sums of a shift over the interleaved bytes: `out[j] = t0[j] k[0] +
/// t1[j] k[1] + b0[j] k[2] + b1[j] k[3]`.
#[inline(never)]
fn bilinear_rows(rows: [&[u8]; 4], k: [u16; 4], out: &mut [u16]) {
    // Weights sum to 256, so each sum is at most 65280: u16 arithmetic is exact.
    widen(rows, out, |[a, b, c, d]| a as u16 * k[0] + b as u16 * k[1] + c as u16 * k[2] + d as u16 * k[3]);
}

/// The deinterleaving multiply-accumulate of a shift's samples into the planes (`vld3.16`,
/// `vmla.i32`), with the square of the green sample ([`warp_square`]: `vmlal.u16` onto 2^15,
/// then a shift). Each plane a separate `&mut` argument: LLVM then knows they do not overlap
/// (in an array it does not, and checks at run time).
#[inline(never)]
fn accumulate_rows(samples: &[u16], w: u16, r: &mut [u32], g: &mut [u32], b: &mut [u32], sq: &mut [u32]) {
    let px = samples.as_chunks::<3>().0;
    let n = px.len();
    let (r, g, b, sq) = (&mut r[..n], &mut g[..n], &mut b[..n], &mut sq[..n]);
    let w = w as u32;
    for i in 0..n {
        let [sr, sg, sb] = px[i];
        r[i] += sr as u32 * w;
        g[i] += sg as u32 * w;
        b[i] += sb as u32 * w;
        sq[i] += warp_square(sg) * w;
    }
}

/// Composite of one row; bit-identical to [`super::scalar::composite`]. The matte is spread
/// to one u16 weight per byte, then one u16 multiply-add pass over the interleaved bytes
/// (`d * m + b * (256 - m) + 128` is at most 65408: u16 lanes, NEON `vmla.i16`) in
/// [`WIDEN_LANE`]-byte lanes.
///
/// # Panics
/// As the oracle.
#[inline(never)]
pub fn composite(detail: &mut [u8], blend: &[u8], matte: &[u8]) {
    assert!(detail.len() == 3 * matte.len() && blend.len() == detail.len(), "composite row lengths");
    // The matte stretched to 0..=256 (widened in byte lanes), then spread to the channels.
    let mut m1 = vec![0u16; matte.len()];
    widen([matte], &mut m1, |[m]| m as u16 + (m as u16 >> 7));
    let mut m3 = vec![0u16; detail.len()];
    for (w, &m) in m3.as_chunks_mut::<3>().0.iter_mut().zip(&m1) {
        *w = [m; 3];
    }
    // In WIDEN_LANE-byte lanes, as `widen` (which has no u16 input).
    let mix = |d: u8, b: u8, m: u16| ((d as u16 * m + b as u16 * (256 - m) + 128) >> 8) as u8;
    let (lanes, rest) = detail.as_chunks_mut::<WIDEN_LANE>();
    let n = lanes.len();
    let (b2, m2) = (&blend.as_chunks::<WIDEN_LANE>().0[..n], &m3.as_chunks::<WIDEN_LANE>().0[..n]);
    for i in 0..n {
        for j in 0..WIDEN_LANE {
            lanes[i][j] = mix(lanes[i][j], b2[i][j], m2[i][j]);
        }
    }
    let done = n * WIDEN_LANE;
    for (j, d) in rest.iter_mut().enumerate() {
        *d = mix(*d, blend[done + j], m3[done + j]);
    }
}

/// Bilinear samples of a shifted grid; bit-identical to [`super::scalar::bilinear_shift`].
///
/// Every sample shares one pair of Q8 weights, so each source row is blended horizontally
/// once into u16 (NEON `vmla.i16`) and each output row is the vertical blend of two of those
/// in u32 (`vmull.u16` / `vmlal.u16`, then a narrowing shift). A zero weight never reads its
/// pixel, so a grid ending exactly on the last column or row stays inside the image, as the
/// clamp of [`super::bilinear_point`] does.
///
/// # Panics
/// When a position leaves the image or `out` is not `cols * rows` long.
#[inline(never)]
pub fn bilinear_shift(src: &[u8], width: usize, height: usize, (x, y): (i32, i32), cols: usize, out: &mut [i16]) {
    assert_eq!(src.len(), width * height, "source length");
    assert_eq!(out.len() % cols.max(1), 0, "output length");
    if cols == 0 || out.is_empty() {
        return;
    }
    let rows = out.len() / cols;
    // The grid's last position, as in `bilinear_point`'s check.
    let (xe, ye) = (x as i64 + ((cols - 1) << POS_BITS) as i64, y as i64 + ((rows - 1) << POS_BITS) as i64);
    let inside = x >= 0 && y >= 0 && width >= 2 && height >= 2 && xe <= ((width - 1) << POS_BITS) as i64 && ye <= ((height - 1) << POS_BITS) as i64;
    assert!(inside, "sample position outside the image");
    let (xi, yi) = ((x >> POS_BITS) as usize, (y >> POS_BITS) as usize);
    let (fx, fy) = ((x as u32 & ((1 << POS_BITS) - 1)) as u16, y as u32 & ((1 << POS_BITS) - 1));
    let h_pass = |r: usize, out: &mut [u16]| h_blend(&src[r * width + xi..(r + 1) * width], fx, out);
    let (mut upper, mut lower) = (vec![0u16; cols], vec![0u16; cols]);
    h_pass(yi, &mut upper);
    for (r, o) in out.chunks_exact_mut(cols).enumerate() {
        if fy == 0 {
            v_blend(&upper, &upper, 0, o);
            if r + 1 < rows {
                h_pass(yi + r + 1, &mut upper);
            }
        } else {
            h_pass(yi + r + 1, &mut lower);
            v_blend(&upper, &lower, fy, o);
            std::mem::swap(&mut upper, &mut lower);
        }
    }
}

/// `row[i] * (256 - f) + row[i + 1] * f` in u16 (at most 255 * 256); `row[i + 1]` is read only
/// when `f > 0`.
#[inline(always)]
fn h_blend(row: &[u8], f: u16, out: &mut [u16]) {
    let n = out.len();
    let (a, b) = (&row[..n], if f == 0 { &row[..n] } else { &row[1..=n] });
    let w0 = (1 << POS_BITS) - f;
    widen([a, b], out, |[a, b]| a as u16 * w0 + b as u16 * f);
}

#[inline(always)]
fn v_blend(top: &[u16], bottom: &[u16], f: u32, out: &mut [i16]) {
    let n = out.len();
    let (top, bottom) = (&top[..n], &bottom[..n]);
    let w0 = (1 << POS_BITS) - f;
    for i in 0..n {
        out[i] = ((top[i] as u32 * w0 + bottom[i] as u32 * f + SAMPLE_BIAS) >> SAMPLE_SHIFT) as i16;
    }
}

/// Sums of products; bit-identical to [`super::scalar::dots`].
///
/// Products go into a row of [`DOT_LANES`] i32 accumulators, elementwise (NEON `vmlal.s16`);
/// after [`DOT_ROUNDS`] products per lane, the most the bit budget in `kernels` allows, the
/// row is added into the i64 total.
///
/// # Panics
/// When a plane's length differs from `a`'s, or `out` is not `1 + planes.len()` long. Debug
/// builds also check the budget's preconditions: `|a[i]| <= SAMPLE_MAX`, `|planes[j][i]| <=
/// SD_MAX`.
#[inline(never)]
pub fn dots(a: &[i16], planes: &[&[i16]], out: &mut [i64]) {
    assert_eq!(out.len(), 1 + planes.len(), "output length");
    debug_assert!(a.iter().all(|&v| (v as i32).abs() <= SAMPLE_MAX), "dots: a sample exceeds SAMPLE_MAX");
    let mut acc = [0i32; DOT_LANES];
    out[0] = blocked_sum(a, a, &mut acc, |v, _| v as i32);
    for (o, p) in out[1..].iter_mut().zip(planes) {
        assert_eq!(p.len(), a.len(), "plane length");
        debug_assert!(p.iter().all(|&v| (v as i32).abs() <= SD_MAX), "dots: a plane value exceeds SD_MAX");
        *o = blocked_sum(a, p, &mut acc, |v, w| v as i32 * w as i32);
    }
}

/// The sum of `a[i] * b[i]` over the shorter of the two; equal to [`super::scalar::dot_u8`].
/// A u32 sum over blocks of [`DOT_U8_ROUNDS`] products (LLVM's reduction: `vmlal.u16` into
/// u32 lanes), each block widened into the u64 total.
#[inline(never)]
pub fn dot_u8(a: &[u8], b: &[u8]) -> u64 {
    let n = a.len().min(b.len());
    let (a, b) = (&a[..n], &b[..n]);
    a.chunks(DOT_U8_ROUNDS)
        .zip(b.chunks(DOT_U8_ROUNDS))
        .map(|(x, y)| x.iter().zip(y).map(|(&p, &q)| p as u32 * q as u32).sum::<u32>() as u64)
        .sum()
}

/// `out[d]` the sum of `a[i] * b[i + d]` over `a`, for every `d` of `out`: bytes held in u16
/// (at most 255); equal to [`super::scalar::correlate`]. Shifts eight at a time, their sums in
/// registers across the whole of `a` (LLVM takes four terms of `a` a step, `vmlal.u16` into
/// eight u32 vectors, one a shift), where a dot product a shift spends its time on a short
/// row's set-up and reduction (the translation search's rows are 10-60 pixels). The bytes
/// come widened because loads that widen bytes go through the stack on 32-bit ARM
/// ([`super::WIDEN_LANE`]); the caller widens each row once and correlates it many times.
///
/// # Panics
/// When `a` is longer than [`DOT_U8_ROUNDS`] (the u32 budget) or `b` shorter than
/// `a.len() + out.len() - 1`.
#[inline(never)]
pub fn correlate(a: &[u16], b: &[u16], out: &mut [u32]) {
    const GROUP: usize = 8;
    let n = out.len();
    assert!(a.len() <= DOT_U8_ROUNDS, "correlate: a over the u32 budget");
    assert!(n == 0 || b.len() + 1 >= a.len() + n, "correlate: b too short");
    debug_assert!(a.iter().chain(b).all(|&v| v <= 255), "correlate: a value over a byte");
    // Past the last whole group, one more group ending at the last shift (it overlaps the one
    // before: a few sums made twice, alike); under eight shifts, dot products.
    let group = |d0: usize, o: &mut [u32]| {
        let run = &b[d0..d0 + a.len() + GROUP - 1];
        let mut acc = [0u32; GROUP];
        for (i, &t) in a.iter().enumerate() {
            let w: &[u16; GROUP] = run[i..i + GROUP].try_into().expect("a group of values");
            for j in 0..GROUP {
                acc[j] += t as u32 * w[j] as u32;
            }
        }
        o.copy_from_slice(&acc);
    };
    if n >= GROUP {
        for d0 in (0..n - GROUP).step_by(GROUP).chain([n - GROUP]) {
            group(d0, &mut out[d0..d0 + GROUP]);
        }
        return;
    }
    for (d, o) in out.iter_mut().enumerate() {
        *o = a.iter().zip(&b[d..]).map(|(&x, &y)| x as u32 * y as u32).sum();
    }
}

/// The sum of `f(a[i], b[i])`: blocks of `DOT_LANES * DOT_ROUNDS` terms accumulated
/// elementwise into `acc` (each lane takes at most `DOT_ROUNDS` of them), then widened.
#[inline(always)]
fn blocked_sum(a: &[i16], b: &[i16], acc: &mut [i32; DOT_LANES], f: impl Fn(i16, i16) -> i32 + Copy) -> i64 {
    let mut total = 0i64;
    for (ba, bb) in a.chunks(DOT_LANES * DOT_ROUNDS).zip(b.chunks(DOT_LANES * DOT_ROUNDS)) {
        acc.fill(0);
        for (ca, cb) in ba.chunks(DOT_LANES).zip(bb.chunks(DOT_LANES)) {
            mac(&mut acc[..ca.len()], ca, cb, f);
        }
        total += acc.iter().map(|&v| v as i64).sum::<i64>();
    }
    total
}

#[inline(always)]
fn mac(acc: &mut [i32], a: &[i16], b: &[i16], f: impl Fn(i16, i16) -> i32) {
    let n = acc.len();
    let (a, b) = (&a[..n], &b[..n]);
    for i in 0..n {
        acc[i] += f(a[i], b[i]);
    }
}


/// Bytes of a descriptor; a chunk of the transposed gather holds one bit of each.
const BYTES: usize = BRIEF_BITS / 8;

/// BRIEF bit tests; bit-identical to [`super::scalar::brief_bits`].
///
/// A gather, then a vertical pack. The gather reads the two sums of every test into `a` and
/// `b`, transposed: slot `j * 32 + k` holds test `8k + j`, bit `j` of byte `k`. The pack then
/// compares lanes of consecutive bytes at once (`a < b`, NEON `vcgt.u16` on 8 lanes, `vmovn`)
/// and merges the 8 chunks into bits (`vand`, `vorr`); the bytes are the descriptor's
/// little-endian words. The gather stays scalar loads: ARMv7 NEON has no gather instruction,
/// so LLVM emits one `ldrh` per sum (`qemu/neon-check` counts the pack only), unchecked
/// within the pattern's range, which is checked once. No branch depends on the data, unlike
/// a test-and-set loop, which mispredicts half its bits.
///
/// # Panics
/// When an offset leaves `sums`.
#[inline(never)]
pub fn brief_bits(sums: &[u16], centre: usize, pattern: &BriefPattern) -> Descriptor {
    let inside = |o: isize| centre.checked_add_signed(o).is_some_and(|i| i < sums.len());
    assert!(inside(pattern.lo) && inside(pattern.hi), "a BRIEF offset leaves the box sums");
    // A pointer to the centre, so a load is one `ldrh` with the offset as its index (wrapping:
    // the centre itself need not be in the slice, only where the offsets take it).
    let base = sums.as_ptr().wrapping_add(centre);
    // SAFETY: every offset lies in `pattern.lo ..= pattern.hi` (`BriefPattern::new` sets the
    // fields, and nothing else does), so `centre + o` lies between two in-bounds indices.
    let at = |o: isize| unsafe { *base.wrapping_offset(o) };
    let (mut a, mut b) = ([0u16; BRIEF_BITS], [0u16; BRIEF_BITS]);
    for (k, tests) in pattern.pairs.chunks_exact(8).enumerate() {
        for (j, &[p, q]) in tests.iter().enumerate() {
            a[j * BYTES + k] = at(p);
            b[j * BYTES + k] = at(q);
        }
    }
    // Byte by byte with the 8 tests of a byte unrolled, so the loop over bytes is the
    // vectorized one. (Looping over tests outside and bytes inside instead, LLVM kept half the
    // bytes in scalar registers.)
    let mut bytes = [0u8; BYTES];
    for (k, o) in bytes.iter_mut().enumerate() {
        let mut byte = 0u8;
        for j in 0..8 {
            byte |= ((a[j * BYTES + k] < b[j * BYTES + k]) as u8) << j;
        }
        *o = byte;
    }
    std::array::from_fn(|w| u64::from_le_bytes(std::array::from_fn(|i| bytes[8 * w + i])))
}

/// Hamming distances of `query` to each of `set`; bit-identical to
/// [`super::scalar::hamming_many`]. XOR and popcount per 64-bit word, which LLVM vectorizes
/// over pairs of descriptors (NEON `veor`, `vcnt.8`, then `vpaddl.u8/u16/u32`; on x86_64
/// without POPCNT, SSE2 bit tricks).
///
/// # Panics
/// When `out` and `set` differ in length.
#[inline(never)]
pub fn hamming_many(query: &Descriptor, set: &[Descriptor], out: &mut [u32]) {
    assert_eq!(set.len(), out.len(), "output length");
    for (d, o) in set.iter().zip(out) {
        *o = query.iter().zip(d).map(|(x, y)| (x ^ y).count_ones()).sum();
    }
}
