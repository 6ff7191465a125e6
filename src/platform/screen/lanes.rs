//! The vector-friendly row kernels of [`super::convert`]: the same arithmetic as
//! [`super::scalar`], a row at a time over fixed-size pixel chunks, which LLVM vectorizes
//! (NEON `vld4.8`, shifts and `vsli`/`vorr`, `vst2.8` on the device). No `unsafe`.

use super::layout::Shifts;

/// A canvas row (B, G, R, X bytes) to RGB565, two bytes a pixel, little endian: red's top 5
/// bits at 11, green's top 6 at 5, blue's top 5 at 0.
///
/// # Panics
/// When `src` holds fewer pixels than `dst`.
#[inline(never)]
pub fn pack_rgb565(src: &[u8], dst: &mut [u8]) {
    let out = dst.as_chunks_mut::<2>().0;
    let px = &src.as_chunks::<4>().0[..out.len()];
    for (o, &[b, g, r, _]) in out.iter_mut().zip(px) {
        let v = (r as u16 >> 3) << 11 | (g as u16 >> 2) << 5 | b as u16 >> 3;
        *o = v.to_le_bytes();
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
    for (o, p) in out.iter_mut().zip(px) {
        let (b, g, r) = (p[0] as u32, p[1] as u32, p[2] as u32);
        let v = (b >> db) << ob | (g >> dg) << og | (r >> dr) << or | ones | u32::from_le_bytes(*p) & keep;
        o.copy_from_slice(&v.to_le_bytes()[..BYTES]);
    }
}
