//! `aperture demo`: renders the bundled chess light field, focused on a piece of the front
//! rows, with every default of `aperture render`.

use std::path::{Path, PathBuf};

use crate::raster::io as rio;
use crate::register::{ModelChoice, Preset, Region, Settings};
use crate::render::{self, RenderError, RenderSettings};
use crate::session::{Session, SessionError};

/// The bundled session, where the source tree put it.
pub fn bundled_session() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/data/chess")
}

/// The demo's focus region on the bundled session (detail pixels).
pub const FOCUS: Region = Region { x: 970, y: 440, w: 90, h: 160 };

/// Renders `session` focused on `focus` to `out` and returns the absolute path written.
pub fn render(session: &Path, focus: Region, out: &Path) -> Result<PathBuf, RenderError> {
    let session = Session::load(session)?;
    rio::format_of(out).map_err(SessionError::from)?;
    let settings = RenderSettings::new(focus, Settings::preset(Preset::Balanced, ModelChoice::Auto, 1));
    let img = render::render(&session, &settings, &mut |_, _, _| {})?;
    rio::save(&img.images[0], out).map_err(SessionError::from)?;
    out.canonicalize().map_err(|source| SessionError::Io { path: out.to_owned(), source }.into())
}
