//! Registration of an arbitrary small frame on an arbitrary detail and focus region, with
//! each preset: a report or a failure, never a panic, and no non-finite matrix.
#![no_main]

use libfuzzer_sys::fuzz_target;
use painted_aperture::raster::Gray;
use painted_aperture::register::{register_frame, ModelChoice, Preset, Reference, Region, Settings};

fuzz_target!(|input: &[u8]| {
    let [dw, dh, fw, fh, rx, ry, rw, rh, p, data @ ..] = input else { return };
    let (dw, dh, fw, fh) = (8 + *dw as usize % 120, 8 + *dh as usize % 90, 8 + *fw as usize % 120, 8 + *fh as usize % 90);
    if data.len() < 2 {
        return;
    }
    let (a, b) = data.split_at(data.len() / 2);
    let image = |w: usize, h: usize, bytes: &[u8]| Gray::from_fn(w, h, |x, y| [bytes[(y * w + x) % bytes.len()]]);
    let (detail, frame) = (image(dw, dh, a), image(fw, fh, b));
    let (x, y) = (*rx as u32 % dw as u32, *ry as u32 % dh as u32);
    let region = Region { x, y, w: 1 + *rw as u32 % (dw as u32 - x), h: 1 + *rh as u32 % (dh as u32 - y) };
    if region.check("focus region", (dw, dh), (fw, fh)).is_err() {
        return;
    }
    let preset = [Preset::Fast, Preset::Balanced, Preset::Accurate][*p as usize % 3];
    let settings = Settings::preset(preset, ModelChoice::Auto, 1);
    let reference = Reference::new(&detail, (fw, fh), region, &settings);
    if let Ok(r) = register_frame(&reference, &frame, &settings, 0) {
        assert!(r.matrix.is_none_or(|m| m.iter().all(|v| v.is_finite())), "{r:?}");
    }
});
