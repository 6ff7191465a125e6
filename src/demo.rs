//! `aperture demo`: renders the bundled chess light field. Until registration lands this is
//! the plain average of the frames (the archive's rectification already aligns one plane),
//! scaled up to the detail resolution.

use std::path::{Path, PathBuf};

use crate::aperture::Average;
use crate::raster::{io as rio, resize, Filter, Rgb};
use crate::session::{Session, SessionError};

/// The bundled session, where the source tree put it.
pub fn bundled_session() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/data/chess")
}

/// The plain average of a session's frames, at the detail image's size.
pub fn plain_average(session: &Session) -> Result<Rgb, SessionError> {
    let (w, h) = session.frame_size();
    let mut avg = Average::new(w, h);
    for i in 0..session.len() {
        avg.add(&session.load_frame(i)?);
    }
    let mean = avg.mean().expect("a loaded session has frames");
    let (dw, dh) = session.detail_size();
    Ok(resize(&mean, dw, dh, Filter::Bilinear))
}

/// Renders `session` to `out` and returns the absolute path written.
pub fn render(session: &Path, out: &Path) -> Result<PathBuf, SessionError> {
    let session = Session::load(session)?;
    rio::format_of(out)?;
    let img = plain_average(&session)?;
    rio::save(&img, out)?;
    out.canonicalize().map_err(|source| SessionError::Io { path: out.to_owned(), source })
}
