//! Paths and loaders shared by the test modules.

use std::path::PathBuf;

use painted_aperture::session::{FrameEntry, Mode, Session, SessionWriter};
use painted_aperture::synthetic::Scene;

/// A file or folder under tests/data.
pub fn data(rel: &str) -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("tests/data").join(rel)
}

/// A folder of the shared third-party data beside the repository (`../shared/data`, as CI
/// has it); a clear failure where it is missing.
pub fn shared(rel: &str) -> PathBuf {
    let path = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../shared/data").join(rel);
    assert!(path.is_dir(), "{} not found: this test reads the shared data beside the repository (../shared/data)", path.display());
    path
}

/// The bundled chess session.
pub fn chess() -> Session {
    Session::load(&data("chess")).expect("bundled chess session loads")
}

/// `scene` written as a session in a temporary folder (kept as long as the `TempDir`).
pub fn write_scene(scene: &Scene) -> (Session, tempfile::TempDir) {
    let dir = tempfile::tempdir().unwrap();
    let mut w = SessionWriter::create(dir.path(), Mode::Spots, Default::default(), &scene.detail(), None).unwrap();
    for i in 0..scene.offsets.len() {
        w.add_frame(&scene.frame(i), FrameEntry { spot: Some(i as u32), ..Default::default() }).unwrap();
    }
    (w.finish().unwrap(), dir)
}

/// A synthetic scene and its session on disk.
pub struct Synthetic {
    /// The scene (the truth).
    pub scene: Scene,
    /// Its session.
    pub session: Session,
    _dir: tempfile::TempDir,
}

impl Synthetic {
    /// Writes `scene` as a session.
    pub fn new(scene: Scene) -> Self {
        let (session, dir) = write_scene(&scene);
        Synthetic { scene, session, _dir: dir }
    }
}
