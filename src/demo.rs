//! `aperture demo`: renders the bundled chess light field, focused on a piece of the front
//! rows, with every default of `aperture render`.

use std::path::{Path, PathBuf};

use crate::register::{ModelChoice, Preset, Region, Settings};
use crate::render::{self, Outputs, RenderError, RenderSettings};
use crate::session::{Session, SessionError};

/// The bundled session, where the source tree put it.
pub fn bundled_session() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/data/chess")
}

/// The demo's focus region on the bundled session (detail pixels).
pub const FOCUS: Region = Region { x: 970, y: 440, w: 90, h: 160 };

/// Renders `session` (opened by the caller) focused on `focus` to `out`, with every check of
/// [`render::render_to_files`], and returns the absolute path written.
pub fn render(session: &Session, focus: Region, out: &Path) -> Result<PathBuf, RenderError> {
    let settings = RenderSettings::new(focus, Settings::preset(Preset::Balanced, ModelChoice::Auto, 1));
    let outputs = Outputs { image: out.to_owned(), ..Outputs::default() };
    render::render_to_files(session, &settings, &[], &outputs, &mut |_, _, _| {}, &mut |_| {})?;
    out.canonicalize().map_err(|source| SessionError::Io { path: out.to_owned(), source }.into())
}
