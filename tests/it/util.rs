//! Paths and loaders shared by the test modules.

use std::path::PathBuf;

use painted_aperture::session::Session;

/// A file or folder under tests/data.
pub fn data(rel: &str) -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("tests/data").join(rel)
}

/// The bundled chess session.
pub fn chess() -> Session {
    Session::load(&data("chess")).expect("bundled chess session loads")
}
