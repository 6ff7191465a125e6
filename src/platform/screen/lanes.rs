//! The vector-friendly row kernels of [`super::convert`]: the same arithmetic as
//! [`super::scalar`], a row at a time over fixed-size pixel chunks, which LLVM vectorizes
//! (NEON `vld4.8`, shifts and `vsli`/`vorr`, `vst2.8` on the device). No `unsafe`.

use super::layout::Shifts;

/// A canvas row (B, G, R, X bytes) to RGB565, two bytes a pixel, little endian: red's top 5
/// bits at 11, green's top 6 at 5, blue's top 5 at 0.
///
/// Each pixel is read as one word, `B | G << 8 | R << 16 | X << 24`, its channels' kept
/// bits shifted into place and masked in u32 lanes (NEON: `vld1`, `vshr.u32`, `vand`,
/// `vmovn`, four pixels a step). Byte-wise or half-word forms are worse on ARM: the X byte
/// is unused, and LLVM then moves the others lane by lane instead of deinterleaving them.
///
/// # Panics
/// When `src` holds fewer pixels than `dst`.
#[inline(never)]
pub fn pack_rgb565(src: &[u8], dst: &mut [u8]) {
    let out = dst.as_chunks_mut::<2>().0;
    let px = &src.as_chunks::<4>().0[..out.len()];
    for i in 0..out.len() {
        let p = u32::from_le_bytes(px[i]);
        out[i] = ((p >> 8 & 0xf800 | p >> 5 & 0x07e0 | p >> 3 & 0x001f) as u16).to_le_bytes();
    }
}

/// A canvas row to any layout of 1- to 8-bit channels, `BYTES` bytes a pixel, little
/// endian: the general path, with the shifts as data (NEON shifts by a register).
///
/// # Panics
/// When `src` holds fewer pixels than `dst`.
#[inline(never)]
pub fn pack_fields<const BYTES: usize>(src: &[u8], s: &Shifts, dst: &mut [u8]) {
    let out = dst.as_chunks_mut::<BYTES>().0;
    let px = &src.as_chunks::<4>().0[..out.len()];
    let ([db, dg, dr], [ob, og, or]) = (s.drop, s.offset);
    let (ones, keep) = (s.ones, s.keep);
    for i in 0..out.len() {
        // The pixel as one little-endian word (a 32-bit lane), channels masked out of it.
        let p = u32::from_le_bytes(px[i]);
        let (b, g, r) = (p & 0xff, p >> 8 & 0xff, p >> 16 & 0xff);
        let v = (b >> db) << ob | (g >> dg) << og | (r >> dr) << or | ones | p & keep;
        // Written byte by byte (BYTES is a constant, so this is straight-line code): a
        // `copy_from_slice` of part of `to_le_bytes` kept LLVM from vectorizing.
        for (k, o) in out[i].iter_mut().enumerate() {
            *o = (v >> (8 * k)) as u8;
        }
    }
}
