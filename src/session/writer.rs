//! The crash-safe writer. Order of writes: `frames/`, the detail image, `session.json`
//! (no frames, incomplete); then per frame its PNG, then `session.json` again listing it.
//! Each file is complete under its final name before anything refers to it, so whatever the
//! moment of a crash, the index names only whole files.

use std::path::{Path, PathBuf};

use serde_json::{Map, Value};

use super::{Checker, DetailEntry, FrameEntry, Mode, Session, SessionError, SessionFile, FORMAT_NAME, INDEX, VERSION};
use crate::fsio;
use crate::raster::{io as rio, Rgb};

/// Writes a session frame by frame.
#[derive(Debug)]
pub struct SessionWriter {
    dir: PathBuf,
    meta: SessionFile,
    frame_size: Option<(usize, usize)>,
}

impl SessionWriter {
    /// Starts a session in `dir` (created if needed; refused if it already holds one) with its
    /// detail image.
    pub fn create(dir: &Path, mode: Mode, device: Map<String, Value>, detail: &Rgb, detail_source: Option<String>) -> Result<Self, SessionError> {
        let io = |path: &Path| {
            let path = path.to_owned();
            move |source| SessionError::Io { path, source }
        };
        if dir.join(INDEX).exists() {
            return Err(SessionError::Exists { path: dir.to_owned() });
        }
        let frames = dir.join("frames");
        std::fs::create_dir_all(&frames).map_err(io(&frames))?;
        let file = "detail.png".to_owned();
        rio::save(detail, &dir.join(&file))?;
        let meta = SessionFile {
            format: FORMAT_NAME.to_owned(),
            version: VERSION,
            mode,
            device,
            detail: DetailEntry { file, width: detail.width(), height: detail.height(), source: detail_source },
            frames: Vec::new(),
            complete: false,
        };
        let w = SessionWriter { dir: dir.to_owned(), meta, frame_size: None };
        fsio::sync_dir(&frames).map_err(io(&frames))?;
        w.write_index()?;
        Ok(w)
    }

    /// Adds a frame (its `file` is set here) and rewrites the index; returns its 0-based index.
    /// Every frame must have the size of the first.
    pub fn add_frame(&mut self, img: &Rgb, mut entry: FrameEntry) -> Result<usize, SessionError> {
        let i = self.meta.frames.len();
        entry.file = format!("frames/{:04}.png", i + 1);
        let size = (img.width(), img.height());
        if let Some(want) = self.frame_size {
            let check = Checker { dir: &self.dir, index: self.dir.join(INDEX) };
            let file = entry.source.as_deref().unwrap_or(&entry.file);
            check.size(&format!("frame {}", i + 1), file, size, want, "the size of frame 1")?;
        }
        rio::save(img, &self.dir.join(&entry.file))?;
        self.frame_size = Some(size);
        self.meta.frames.push(entry);
        self.write_index()?;
        Ok(i)
    }

    /// Number of frames written.
    pub fn len(&self) -> usize {
        self.meta.frames.len()
    }

    /// True before the first frame.
    pub fn is_empty(&self) -> bool {
        self.meta.frames.is_empty()
    }

    /// Marks the session complete and opens it for reading.
    pub fn finish(mut self) -> Result<Session, SessionError> {
        self.meta.complete = true;
        self.write_index()?;
        Session::load(&self.dir)
    }

    fn write_index(&self) -> Result<(), SessionError> {
        let path = self.dir.join(INDEX);
        let mut text = serde_json::to_string_pretty(&self.meta).expect("session metadata serializes");
        text.push('\n');
        fsio::write_atomic(&path, text.as_bytes()).map_err(|source| SessionError::Io { path, source })
    }
}
