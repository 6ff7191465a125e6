//! `aperture import`: a session from a folder of images (a light-field grid, frames taken
//! from a video). Files are taken in name order (numbers as numbers); each is decoded,
//! scaled and written before the next is read, so memory holds one image at a time.
//!
//! Everything that can be known before writing is checked first: which files are images this
//! build decodes (every other one is reported as skipped, with why; FIFOs and devices are
//! skipped without being opened, so they never hang the import), that no source lies inside
//! `--out`, the `--out` folder itself, and every image's header (frames of one size, all
//! colour or all grey; a detail of another aspect ratio, or grey among colour frames, is
//! warned about: it is
//! likely the wrong file). After the first frame, a detail that looks nothing like it (a
//! thumbnail correlation) is warned about too.
//!
//! An import can always be made again from its sources, so one that fails or is interrupted
//! removes everything it wrote ([`super::SessionWriter`] with [`Mode::Import`]); one killed
//! outright leaves a loadable, incomplete session that the retry clears.

use std::path::{Path, PathBuf};

use serde_json::{Map, Value};

use super::{FrameEntry, Mode, Session, SessionError, SessionWriter, Source};
use crate::fsio::{self, PathUse};
use crate::raster::{io as rio, resize, Filter, Rgb};

/// Import settings.
#[derive(Debug, Clone)]
pub struct ImportOptions {
    /// The detail image: a path, or a file name inside the folder. Default: the first image.
    pub detail: Option<PathBuf>,
    /// Frames wider than this are scaled down to it (area filter, aspect kept); narrower
    /// ones are kept as they are. Default: 640.
    pub frame_width: usize,
}

impl Default for ImportOptions {
    fn default() -> Self {
        ImportOptions { detail: None, frame_width: 640 }
    }
}

/// What an import tells as it goes.
#[derive(Debug, Clone, PartialEq)]
pub enum ImportEvent {
    /// A file of the folder that is not used, and why.
    Skipped {
        /// The file.
        path: PathBuf,
        /// Why (`a folder`, `not an image type import reads (...)`).
        reason: String,
    },
    /// Something that is likely a mistake, though the import goes on.
    Warning(String),
    /// Frame `done` of `total` is written.
    Frame {
        /// Frames written.
        done: usize,
        /// Frames in all.
        total: usize,
    },
}

/// Thumbnail correlation below which the detail is said not to look like the frames: views of
/// one scene from nearby correlate far above it at 32 pixels wide, unrelated pictures near 0.
const SAME_SCENE_NCC: f64 = 0.5;

fn file_name(p: &Path) -> String {
    p.file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_default()
}

/// The images of `dir` in name order ([`natural_order`]); every other entry, hidden ones (a
/// leading dot) too, goes to `on` as skipped.
fn list(dir: &Path, on: &mut impl FnMut(ImportEvent)) -> Result<Vec<PathBuf>, SessionError> {
    let io = |source| SessionError::Io { path: dir.to_owned(), source };
    let mut entries: Vec<PathBuf> = std::fs::read_dir(dir).map_err(io)?.map(|e| e.map(|e| e.path())).collect::<Result<_, _>>().map_err(io)?;
    entries.sort_by(|a, b| natural_order(&file_name(a), &file_name(b)));
    let mut files = Vec::new();
    for p in entries {
        let reason = match std::fs::metadata(&p) {
            // macOS leaves `._IMG_1.jpg` beside each file it copies (AppleDouble metadata).
            _ if file_name(&p).starts_with('.') => "hidden (its name starts with a dot)".to_owned(),
            Err(e) => format!("cannot be read: {e}"),
            Ok(m) if !m.is_file() => fsio::kind_name(m.file_type()).to_owned(),
            Ok(_) if !rio::readable(&p) => format!("not an image type import reads ({})", rio::READABLE),
            Ok(_) => {
                files.push(p);
                continue;
            }
        };
        on(ImportEvent::Skipped { path: p, reason });
    }
    Ok(files)
}

/// Name order as a person reads it: runs of digits compare as numbers, so `IMG_9` comes
/// before `IMG_10` (cameras and video exports number without leading zeros); everything
/// else by its bytes, which also orders names equal as read (`7`, `07`).
fn natural_order(a: &str, b: &str) -> std::cmp::Ordering {
    use std::cmp::Ordering;
    let digits = |s: &[u8]| s.iter().take_while(|c| c.is_ascii_digit()).count();
    fn number(d: &[u8]) -> &[u8] {
        &d[d.iter().take_while(|&&c| c == b'0').count()..]
    }
    let (mut x, mut y) = (a.as_bytes(), b.as_bytes());
    while let (Some(&p), Some(&q)) = (x.first(), y.first()) {
        let o = if p.is_ascii_digit() && q.is_ascii_digit() {
            let (n, m) = (digits(x), digits(y));
            let (u, v) = (number(&x[..n]), number(&y[..m]));
            let o = u.len().cmp(&v.len()).then_with(|| u.cmp(v));
            (x, y) = (&x[n..], &y[m..]);
            o
        } else {
            (x, y) = (&x[1..], &y[1..]);
            p.cmp(&q)
        };
        if o != Ordering::Equal {
            return o;
        }
    }
    x.len().cmp(&y.len()).then_with(|| a.cmp(b))
}

/// The narrowest `--frame-width`: four of the smallest focus regions across.
pub const MIN_FRAME_WIDTH: usize = 4 * crate::register::MIN_REGION_FRAME_PX;

/// Imports the images of `dir` into a new session at `out`, telling `on` what it skipped,
/// what looks wrong and each frame written.
pub fn import(dir: &Path, out: &Path, opts: &ImportOptions, mut on: impl FnMut(ImportEvent)) -> Result<Session, SessionError> {
    let import_err = |path: &Path, reason: String| SessionError::Import { path: path.to_owned(), reason };
    let same = |a: &Path, b: &Path| matches!((a.canonicalize(), b.canonicalize()), (Ok(x), Ok(y)) if x == y);
    if opts.frame_width < MIN_FRAME_WIDTH {
        return Err(SessionError::FrameWidth(opts.frame_width));
    }
    // The folders first (--out the photo folder itself, or a folder inside it is fine; the
    // photo folder inside --out is not), then each source once they are known.
    fsio::check_paths(&[PathUse::read("the folder to import", dir), PathUse::folder("--out", out)])?;
    let mut files = list(dir, &mut on)?;
    let detail = match &opts.detail {
        None => files.first().cloned().ok_or_else(|| import_err(dir, format!("no images import reads ({}) in the folder", rio::READABLE)))?,
        // A name inside the folder first: that is where the pictures are.
        Some(d) => match (dir.join(d), d.is_file()) {
            (inside, true) if inside.is_file() && !same(&inside, d) => {
                return Err(import_err(d, format!("--detail: names both this file and {}: give the path of the one you mean", inside.display())));
            }
            (inside, _) if inside.is_file() => inside,
            (_, true) => d.clone(),
            _ => return Err(import_err(d, "--detail: no such image (as a path or inside the folder)".into())),
        },
    };
    files.retain(|f| !same(f, &detail));
    if files.is_empty() {
        return Err(import_err(dir, "no images besides the detail image to use as frames".into()));
    }
    let mut uses = vec![PathUse::folder("--out", out), PathUse::read("the detail image", &detail)];
    uses.extend(files.iter().map(|f| PathUse::read("an image to import", f)));
    fsio::check_paths(&uses)?;

    // Every header before anything is written.
    let headers = files.iter().map(|f| rio::header(f)).collect::<Result<Vec<_>, _>>()?;
    let first = headers[0];
    for (f, &h) in files.iter().zip(&headers).skip(1) {
        if (h.width, h.height) != (first.width, first.height) {
            let reason = format!("is {}x{}, but the first frame ({}) is {}x{}", h.width, h.height, file_name(&files[0]), first.width, first.height);
            return Err(import_err(f, reason));
        }
        if h.grey != first.grey {
            // Averaged in, a grey frame washes the colours out of the whole picture.
            let kind = |grey| if grey { "grey" } else { "colour" };
            let reason = format!("is {}, but the first frame ({}) is {}: the frames must all be colour or all grey (take the odd ones out of the folder)", kind(h.grey), file_name(&files[0]), kind(first.grey));
            return Err(import_err(f, reason));
        }
    }
    let (fw, fh) = frame_size(first.width, first.height, opts.frame_width);
    let least = crate::register::MIN_REGION_FRAME_PX;
    if fw.min(fh) < least {
        let scaled = if fw < first.width { format!(", {fw}x{fh} as a frame") } else { String::new() };
        let reason = format!("is {}x{}{scaled}: a frame needs at least {least} pixels a side, the smallest focus region", first.width, first.height);
        return Err(import_err(&files[0], reason));
    }
    let d = rio::header(&detail)?;
    if !super::same_shape((d.width, d.height), (first.width, first.height)) {
        on(ImportEvent::Warning(format!("{}: the detail is {}x{}, of another shape than the frames ({}x{}): is it the right image? (--detail picks another)", detail.display(), d.width, d.height, first.width, first.height)));
    }
    if d.grey && !first.grey {
        on(ImportEvent::Warning(format!("{}: the detail is grey and the frames are colour: is it the right image? (--detail picks another)", detail.display())));
    }

    let mut transparency_said = false;
    let detail_img = load(&detail, &mut transparency_said, &mut on)?;
    let mut device = Map::new();
    device.insert("importer".into(), Value::from(concat!("aperture import ", env!("CARGO_PKG_VERSION"))));
    device.insert("source_dir".into(), Value::from(dir.to_string_lossy().into_owned()));
    let turned = |h: rio::Header| h.turned.map(str::to_owned);
    let mut w = SessionWriter::create(out, Mode::Import, device, &detail_img, Some(Source { file: file_name(&detail), turned: turned(d) }))?;
    for (i, f) in files.iter().enumerate() {
        let img = load(f, &mut transparency_said, &mut on)?;
        if i == 0 {
            let ncc = thumbnail_correlation(&detail_img, &img);
            if ncc < SAME_SCENE_NCC {
                on(ImportEvent::Warning(format!("{}: the detail looks unlike the first frame {} (thumbnail correlation {ncc:.2}): is it from the same scene? (--detail picks another)", detail.display(), file_name(f))));
            }
        }
        let (fw, fh) = frame_size(img.width(), img.height(), opts.frame_width);
        let img = if fw < img.width() { resize(&img, fw, fh, Filter::Area) } else { img };
        w.add_frame(&img, FrameEntry { source: Some(file_name(f)), turned: turned(headers[i]), ..FrameEntry::default() })?;
        on(ImportEvent::Frame { done: i + 1, total: files.len() });
    }
    w.finish()
}

/// Loads an image to import; the first with transparent pixels is warned about (`said`),
/// the rest are likely alike.
fn load(f: &Path, said: &mut bool, on: &mut impl FnMut(ImportEvent)) -> Result<Rgb, SessionError> {
    let (img, see_through) = rio::load_rgb_seeing_alpha(f)?;
    if see_through && !std::mem::replace(said, true) {
        on(ImportEvent::Warning(format!("{}: has transparent pixels; import keeps the colours stored under them (often black), as it does in any other picture here: flatten them first if they should show something else", f.display())));
    }
    Ok(img)
}

/// The size a `width` x `height` image is imported at: scaled down to `frame_width` when
/// wider, the height by the same factor rounded to nearest, at least 1.
fn frame_size(width: usize, height: usize, frame_width: usize) -> (usize, usize) {
    if width <= frame_width {
        return (width, height);
    }
    (frame_width, (height as f64 * frame_width as f64 / width as f64).round().max(1.0) as usize)
}

/// Zero-mean normalised correlation of two images' grey thumbnails, 32 pixels wide (the
/// second's shape): near 1 for views of one scene, near 0 for unrelated pictures.
fn thumbnail_correlation(a: &Rgb, b: &Rgb) -> f64 {
    let w = 32.min(b.width());
    let h = ((b.height() * w) as f64 / b.width() as f64).round().max(1.0) as usize;
    let (ta, tb) = (resize(&a.to_gray(), w, h, Filter::Area), resize(&b.to_gray(), w, h, Filter::Area));
    let n = (w * h) as f64;
    let mean = |t: &[u8]| t.iter().map(|&v| v as f64).sum::<f64>() / n;
    let (ma, mb) = (mean(ta.as_slice()), mean(tb.as_slice()));
    let (mut ab, mut aa, mut bb) = (0.0, 0.0, 0.0);
    for (&u, &v) in ta.as_slice().iter().zip(tb.as_slice()) {
        let (u, v) = (u as f64 - ma, v as f64 - mb);
        ab += u * v;
        aa += u * u;
        bb += v * v;
    }
    if aa == 0.0 || bb == 0.0 {
        return if aa == bb { 1.0 } else { 0.0 }; // flat pictures: alike only when both are
    }
    ab / (aa * bb).sqrt()
}

#[cfg(test)]
mod tests {
    use super::natural_order;

    #[test]
    fn names_are_in_the_order_a_person_reads_them() {
        let mut names = ["IMG_10.jpg", "IMG_9.jpg", "IMG_010.jpg", "b.png", "IMG_1.jpg", "a10b.png", "a9c.png", "a9b.png", "frame.png", "frame1.png", "é2.png", "é10.png"];
        names.sort_by(|a, b| natural_order(a, b));
        assert_eq!(names, ["IMG_1.jpg", "IMG_9.jpg", "IMG_010.jpg", "IMG_10.jpg", "a9b.png", "a9c.png", "a10b.png", "b.png", "frame.png", "frame1.png", "é2.png", "é10.png"]);
    }
}
