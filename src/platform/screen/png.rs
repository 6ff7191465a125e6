//! The in-memory screen behind `--screen png:DIR[:WxH]`: each presented picture becomes a
//! numbered PNG, for tests (golden images) and headless use. Numbering continues after the
//! highest `NNNN.png` already in the folder, so a second run never overwrites the first.

use std::path::{Path, PathBuf};

use super::{Canvas, Screen, ScreenError};
use crate::fsio;
use crate::raster::{format, io, PixelFormat, Plane};

/// A screen that writes what it shows as `DIR/0001.png`, `DIR/0002.png`, ...
#[derive(Debug)]
pub struct PngScreen {
    dir: PathBuf,
    canvas: Canvas,
    next: u32,
    /// Temporary files of pictures a killed run was writing: removed when this one shows its
    /// first picture.
    stale: Vec<PathBuf>,
}

impl PngScreen {
    /// A `width x height` screen writing into `dir`, which is made (with its parents) when
    /// the first picture is shown: a command refused before that leaves no empty folder.
    pub fn new(dir: &Path, width: usize, height: usize) -> Result<Self, ScreenError> {
        let err = |source| ScreenError::PngDir { path: dir.to_owned(), source };
        let (mut last, mut stale) = (0, Vec::new());
        let entries = match std::fs::read_dir(dir) {
            Err(e) if e.kind() == std::io::ErrorKind::NotFound => None,
            r => Some(r.map_err(err)?),
        };
        let number = |name: &str| name.strip_suffix(".png").filter(|n| !n.is_empty() && n.bytes().all(|b| b.is_ascii_digit())).and_then(|n| n.parse::<u32>().ok());
        for entry in entries.into_iter().flatten() {
            let name = entry.map_err(err)?.file_name();
            let Some(name) = name.to_str() else { continue };
            if let Some(n) = number(name) {
                last = last.max(n);
            } else if fsio::temp_target(name.as_ref()).and_then(|t| t.to_str()).is_some_and(|t| number(t).is_some()) {
                stale.push(dir.join(name));
            }
        }
        Ok(PngScreen { dir: dir.to_owned(), canvas: Canvas::new(width, height), next: last + 1, stale })
    }

    /// The folder the pictures go to.
    pub fn dir(&self) -> &Path {
        &self.dir
    }

    /// The file the next presented picture will be written to.
    pub fn next_path(&self) -> PathBuf {
        self.dir.join(format!("{:04}.png", self.next))
    }
}

impl Screen for PngScreen {
    fn size(&self) -> (usize, usize) {
        (self.canvas.width(), self.canvas.height())
    }

    fn canvas(&mut self) -> &mut Canvas {
        &mut self.canvas
    }

    /// Writes the canvas as the next numbered PNG (atomically: a reader never sees half a
    /// file).
    fn present(&mut self) -> Result<(), ScreenError> {
        let path = self.next_path();
        if self.next == 1 {
            std::fs::create_dir_all(&self.dir).map_err(|source| ScreenError::PngDir { path: self.dir.clone(), source })?;
        }
        for stale in std::mem::take(&mut self.stale) {
            // Tidying only: one that cannot be removed (or is gone already) stops nothing.
            let _ = std::fs::remove_file(&stale);
        }
        let (w, h) = self.size();
        let plane = [Plane { data: self.canvas.as_slice(), stride: w * 4 }];
        let rgb = format::to_rgb(PixelFormat::Xrgb8888, w, h, &plane).map_err(|source| ScreenError::Png { path: path.clone(), source })?;
        io::save(&rgb, &path).map_err(|source| ScreenError::Png { path, source })?;
        self.next += 1;
        Ok(())
    }
}
