//! The session loader on an arbitrary `session.json`, beside a small whole detail and frame
//! (so an index that gets past the JSON checks reaches the file and size checks): an error or
//! a session, never a panic; a loaded session's frames decode.
#![no_main]

use std::path::PathBuf;
use std::sync::OnceLock;

use libfuzzer_sys::fuzz_target;
use painted_aperture::raster::{io as rio, Rgb};
use painted_aperture::session::Session;

fn folder() -> &'static PathBuf {
    static DIR: OnceLock<PathBuf> = OnceLock::new();
    DIR.get_or_init(|| {
        let dir = tempfile::tempdir().unwrap().keep();
        std::fs::create_dir(dir.join("frames")).unwrap();
        rio::save(&Rgb::from_fn(8, 6, |x, y| [x as u8 * 30, y as u8 * 40, 7]), &dir.join("detail.png")).unwrap();
        rio::save(&Rgb::from_fn(4, 3, |x, y| [x as u8 * 60, y as u8 * 80, 9]), &dir.join("frames/0001.png")).unwrap();
        dir
    })
}

fuzz_target!(|index: &[u8]| {
    let dir = folder();
    std::fs::write(dir.join("session.json"), index).unwrap();
    if let Ok(s) = Session::load(dir) {
        for i in 0..s.len() {
            let _ = s.load_frame(i);
        }
        let _ = s.load_detail();
    }
});
