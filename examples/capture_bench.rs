//! The capture's costs on the device, for instruction counts (`qemu/bench-capture`). Each
//! step runs once with its work and once without (`--baseline`: the same loading and set-up),
//! so two counts subtract to the work alone.
//!
//! Usage: capture_bench STEP [--baseline] ARGS
//!   record FORMAT N          N 640x480 camera frames (yuyv | bgr888) converted to RGB and
//!                            recorded into a raw session (the baseline makes the frames only)
//!   live SESSION X,Y,W,H     STREAM's live registration of every frame of SESSION on the
//!                            region (the baseline decodes the frames and prepares the reference)
//!   preview SESSION X,Y,W,H [spread]
//!                            the last frame to the preview on an 800x480 32 bpp screen, the
//!                            frames already kept at preview size (the baseline keeps them);
//!                            `spread`: the preview reconstructs between the frames

use std::path::Path;
use std::process::ExitCode;

use painted_aperture::capture::stream::Live;
use painted_aperture::capture::{Frame, OwnedPlane};
use painted_aperture::platform::screen::{FbInfo, Field, Fields, MemoryFb, MemoryFramebuffer};
use painted_aperture::raster::{format, PixelFormat, Rgb};
use painted_aperture::register::Region;
use painted_aperture::render::preview::PreviewSet;
use painted_aperture::render::Reconstruct;
use painted_aperture::session::{FrameEntry, Mode, Session, SessionWriter, Storage};

fn record(format_name: &str, n: usize, baseline: bool) -> Result<(), String> {
    let format = match format_name {
        "yuyv" => PixelFormat::Yuyv,
        "bgr888" => PixelFormat::Bgr888,
        f => return Err(format!("unknown format {f:?}")),
    };
    let (w, h) = (640, 480);
    let texture = Rgb::from_fn(w, h, |x, y| [(x * 7 + y * 3) as u8, (x ^ y) as u8, (x * y / 64) as u8]);
    let bytes = format::from_rgb(if format == PixelFormat::Yuyv { PixelFormat::Bgr888 } else { format }, &texture).map_err(|e| e.to_string())?;
    let data = if format == PixelFormat::Yuyv {
        // YUYV from the texture's grey, neutral chroma: the converter's work does not depend
        // on the values.
        texture.to_gray().as_slice().iter().flat_map(|&y| [y, 128]).collect()
    } else {
        bytes
    };
    let stride = data.len() / h;
    let frame = Frame { format, width: w, height: h, planes: vec![OwnedPlane { data, stride }], t_ms: 0, sequence: 0 };
    let dir = tempfile_dir()?;
    let mut writer = SessionWriter::create_stored(&dir.join("s"), Mode::Stream, Default::default(), &Rgb::new(64, 48), None, Storage::Raw).map_err(|e| e.to_string())?;
    for i in 0..n {
        if !baseline {
            let rgb = frame.to_rgb().map_err(|e| e.to_string())?;
            writer.add_frame(&rgb, FrameEntry { t_ms: Some(i as u64 * 33), sharpness: Some(1.0), ..FrameEntry::default() }).map_err(|e| e.to_string())?;
        }
    }
    drop(writer);
    std::fs::remove_dir_all(&dir).map_err(|e| e.to_string())
}

/// A fresh folder under the system's temporary folder.
fn tempfile_dir() -> Result<std::path::PathBuf, String> {
    let dir = std::env::temp_dir().join(format!("capture-bench-{}", std::process::id()));
    std::fs::create_dir_all(&dir).map_err(|e| e.to_string())?;
    Ok(dir)
}

fn live(session: &Path, region: Region, baseline: bool) -> Result<(), String> {
    let s = Session::load(session).map_err(|e| e.to_string())?;
    let detail = s.load_detail().map_err(|e| e.to_string())?.to_gray();
    let frames: Vec<_> = (0..s.len()).map(|i| s.load_frame(i).map(|f| f.to_gray()).map_err(|e| e.to_string())).collect::<Result<_, _>>()?;
    let live = Live::new(&detail, s.frame_size(), region);
    let mut found = 0;
    if !baseline {
        found = frames.iter().enumerate().filter(|(i, f)| live.position(f, *i).is_some()).count();
    }
    eprintln!("registered {found} of {}", frames.len());
    Ok(())
}

fn preview(session: &Path, region: Region, reconstruct: Reconstruct, baseline: bool) -> Result<(), String> {
    let s = Session::load(session).map_err(|e| e.to_string())?;
    let mut set = PreviewSet::new(&s.load_detail().map_err(|e| e.to_string())?, s.frame_size(), (800, 480), reconstruct);
    for i in 0..s.len() {
        set.add(&s.load_frame(i).map_err(|e| e.to_string())?, s.frames()[i].file.clone());
    }
    let fields = Fields { red: Field::new(16, 8), green: Field::new(8, 8), blue: Field::new(0, 8), transp: Field::default() };
    let mut screen = MemoryFramebuffer::new(MemoryFb::new(FbInfo::packed(800, 480, 3200, 32, fields))).map_err(|e| e.to_string())?;
    if !baseline {
        painted_aperture::capture::run::show_preview(&mut screen, &set, region).map_err(|e| e.to_string())?;
    }
    Ok(())
}

fn run(args: &[String]) -> Result<(), String> {
    let usage = "usage: capture_bench record|live|preview [--baseline] ARGS";
    let (step, rest) = args.split_first().ok_or(usage)?;
    let baseline = rest.first().is_some_and(|a| a == "--baseline");
    let rest = if baseline { &rest[1..] } else { rest };
    let region = |s: &String| s.parse::<Region>();
    match (step.as_str(), rest) {
        ("record", [format, n]) => record(format, n.parse().map_err(|_| format!("bad count {n:?}"))?, baseline),
        ("live", [session, r]) => live(Path::new(session), region(r)?, baseline),
        ("preview", [session, r]) => preview(Path::new(session), region(r)?, Reconstruct::None, baseline),
        ("preview", [session, r, spread]) if spread == "spread" => preview(Path::new(session), region(r)?, Reconstruct::Spread, baseline),
        _ => Err(usage.into()),
    }
}

fn main() -> ExitCode {
    let args: Vec<String> = std::env::args().skip(1).collect();
    match run(&args) {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("error: {e}");
            ExitCode::FAILURE
        }
    }
}
