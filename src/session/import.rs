//! `aperture import`: a session from a folder of images (a light-field grid, frames taken
//! from a video). Files are taken in name order; each is decoded, scaled and written before
//! the next is read, so memory holds one image at a time and an interrupted import leaves a
//! valid, incomplete session.

use std::path::{Path, PathBuf};

use serde_json::{Map, Value};

use super::{FrameEntry, Mode, Session, SessionError, SessionWriter};
use crate::raster::{io as rio, resize, Filter};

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

/// True for the file types import reads (by extension; folders never).
fn is_image(p: &Path) -> bool {
    !p.is_dir() && rio::format_of(p).is_ok()
}

fn file_name(p: &Path) -> String {
    p.file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_default()
}

/// Imports the images of `dir` into a new session at `out`. `progress` is called after each
/// frame with its 1-based number and the frame count.
pub fn import(dir: &Path, out: &Path, opts: &ImportOptions, mut progress: impl FnMut(usize, usize)) -> Result<Session, SessionError> {
    let read_dir = std::fs::read_dir(dir).map_err(|source| SessionError::Io { path: dir.to_owned(), source })?;
    let mut files = Vec::new();
    for e in read_dir {
        let e = e.map_err(|source| SessionError::Io { path: dir.to_owned(), source })?;
        let p = e.path();
        if is_image(&p) {
            files.push(p);
        }
    }
    files.sort_by_key(|p| p.file_name().map(|n| n.to_owned()));
    let import_err = |path: &Path, reason: String| SessionError::Import { path: path.to_owned(), reason };
    let detail = match &opts.detail {
        None => files.first().cloned().ok_or_else(|| import_err(dir, "no .png or .jpg images in the folder".into()))?,
        Some(d) if d.is_file() => d.clone(),
        Some(d) if dir.join(d).is_file() => dir.join(d),
        Some(d) => return Err(import_err(d, "--detail: no such image (as a path or inside the folder)".into())),
    };
    let same = |a: &Path, b: &Path| matches!((a.canonicalize(), b.canonicalize()), (Ok(x), Ok(y)) if x == y);
    files.retain(|f| !same(f, &detail));
    if files.is_empty() {
        return Err(import_err(dir, "no images besides the detail image to use as frames".into()));
    }
    if opts.frame_width == 0 {
        return Err(import_err(dir, "--frame-width must be at least 1".into()));
    }

    let detail_img = rio::load_rgb(&detail)?;
    let mut device = Map::new();
    device.insert("importer".into(), Value::from(concat!("aperture import ", env!("CARGO_PKG_VERSION"))));
    device.insert("source_dir".into(), Value::from(dir.to_string_lossy().into_owned()));
    let mut w = SessionWriter::create(out, Mode::Import, device, &detail_img, Some(file_name(&detail)))?;
    drop(detail_img);

    let mut source_size = None;
    for (i, f) in files.iter().enumerate() {
        let img = rio::load_rgb(f)?;
        let size = (img.width(), img.height());
        match source_size {
            None => source_size = Some(size),
            Some(s) if s != size => {
                let reason = format!("is {}x{}, but the first frame ({}) is {}x{}", size.0, size.1, file_name(&files[0]), s.0, s.1);
                return Err(import_err(f, reason));
            }
            _ => {}
        }
        let img = if img.width() > opts.frame_width {
            // Height by the same factor, rounded to nearest, at least 1.
            let h = (img.height() as f64 * opts.frame_width as f64 / img.width() as f64).round().max(1.0) as usize;
            resize(&img, opts.frame_width, h, Filter::Area)
        } else {
            img
        };
        w.add_frame(&img, FrameEntry { source: Some(file_name(f)), ..FrameEntry::default() })?;
        progress(i + 1, files.len());
    }
    w.finish()
}
