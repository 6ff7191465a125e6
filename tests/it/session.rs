//! Sessions through the library on both targets: a synthetic capture written and read back,
//! the importer, and an interrupted writer.

use std::fs;
use std::path::{Path, PathBuf};

use painted_aperture::raster::{io as rio, Rgb};
use painted_aperture::session::{import, FrameEntry, ImportEvent, ImportOptions, Mode, Session, SessionError, SessionWriter};
use painted_aperture::synthetic::Scene;
use serde_json::Map;

#[test]
fn synthetic_capture_round_trip() {
    let scene = Scene::new(3, (160, 120), 2, &[(0.03, 4), (0.06, 6)]);
    let dir = tempfile::tempdir().unwrap();
    let detail = scene.detail();
    let mut w = SessionWriter::create(dir.path(), Mode::Spots, Map::new(), &detail, None).unwrap();
    let frames: Vec<Rgb> = (0..scene.offsets.len()).map(|i| scene.frame(i)).collect();
    for (i, f) in frames.iter().enumerate() {
        w.add_frame(f, FrameEntry { spot: Some(i as u32), t_ms: Some(33 * i as u64), ..Default::default() }).unwrap();
    }
    let s = w.finish().unwrap();
    let s = Session::load(s.dir()).unwrap();
    assert_eq!((s.len(), s.frame_size(), s.is_complete()), (10, (80, 60), true));
    assert_eq!(s.load_detail().unwrap(), detail);
    for (i, f) in frames.iter().enumerate() {
        assert_eq!(&s.load_frame(i).unwrap(), f, "frame {i}");
        assert_eq!(s.frames()[i].spot, Some(i as u32));
    }
}

#[test]
fn writer_stopped_after_k_frames_loads_k_incomplete() {
    for k in [1, 4] {
        let dir = tempfile::tempdir().unwrap();
        let mut w = SessionWriter::create(dir.path(), Mode::Stream, Map::new(), &Rgb::new(8, 8), None).unwrap();
        for i in 0..k {
            w.add_frame(&Rgb::from_fn(4, 4, |_, _| [i as u8; 3]), FrameEntry::default()).unwrap();
        }
        drop(w); // no finish(): what a crash leaves, short of the kill (tested on the host)
        let s = Session::load(dir.path()).unwrap();
        assert_eq!((s.len(), s.is_complete()), (k, false));
    }
}

#[test]
fn import_scales_frames_and_records_sources() {
    let src = tempfile::tempdir().unwrap();
    let big = Rgb::from_fn(900, 300, |x, y| [(x / 4) as u8, (y / 2) as u8, 50]);
    rio::save(&big, &src.path().join("b_detail.png")).unwrap();
    for name in ["c1.png", "a0.jpg", "c2.png"] {
        rio::save(&big, &src.path().join(name)).unwrap();
    }
    fs::write(src.path().join("notes.txt"), "not an image").unwrap();
    let out = tempfile::tempdir().unwrap();
    let dest = out.path().join("s");
    let opts = ImportOptions { detail: Some("b_detail.png".into()), frame_width: 300 };
    let mut seen = Vec::new();
    let mut skipped = Vec::new();
    let s = import(src.path(), &dest, &opts, |e| match e {
        ImportEvent::Frame { done, total } => seen.push((done, total)),
        ImportEvent::Skipped { path, reason } => skipped.push((path.file_name().unwrap().to_owned(), reason)),
        ImportEvent::Warning(w) => panic!("no warning expected: {w}"),
    })
    .unwrap();
    assert_eq!(seen, [(1, 3), (2, 3), (3, 3)]);
    assert_eq!(skipped.len(), 1);
    assert!(skipped[0].0 == "notes.txt" && skipped[0].1.contains("not an image type"), "{skipped:?}");
    assert_eq!((s.detail_size(), s.frame_size()), ((900, 300), (300, 100)));
    let sources: Vec<_> = s.frames().iter().map(|f| f.source.clone().unwrap()).collect();
    assert_eq!(sources, ["a0.jpg", "c1.png", "c2.png"]);
    assert_eq!(s.meta().detail.source.as_deref(), Some("b_detail.png"));
    // Never enlarged: a wider --frame-width keeps the frames' own size.
    let opts = ImportOptions { frame_width: 5000, ..ImportOptions::default() };
    let s = import(src.path(), &out.path().join("t"), &opts, |_| {}).unwrap();
    assert_eq!((s.frame_size(), s.len()), ((900, 300), 3));
    // The same target twice is refused.
    let e = import(src.path(), &dest, &ImportOptions::default(), |_| {}).unwrap_err();
    assert!(matches!(e, SessionError::Exists { .. }), "{e}");
}

#[test]
fn a_writer_never_writes_an_index_the_loader_would_refuse() {
    // Entries of 1 MB (a source name no camera writes, standing in for tens of thousands of
    // frames): the fifth would take the index past MAX_INDEX.
    let long = "n".repeat(1_000_000);
    for mode in [Mode::Stream, Mode::Import] {
        let dir = tempfile::tempdir().unwrap();
        let s = dir.path().join("s");
        let mut w = SessionWriter::create(&s, mode, Map::new(), &Rgb::new(8, 8), None).unwrap();
        let mut taken = 0;
        let e = loop {
            match w.add_frame(&Rgb::new(8, 8), FrameEntry { source: Some(long.clone()), ..FrameEntry::default() }) {
                Ok(_) => taken += 1,
                Err(e) => break e,
            }
        };
        assert_eq!(taken, 4);
        assert!(matches!(e, SessionError::IndexFull { frames: 5, .. }) && e.to_string().contains("5 frames would make the index 5.0 MB, more than the 4.2 MB a session index can be"), "{e}");
        drop(w);
        match mode {
            // A capture keeps what it listed, loadable.
            Mode::Stream => assert_eq!(Session::load(&s).unwrap().len(), 4),
            // A failed import leaves nothing.
            _ => assert!(!s.exists()),
        }
    }
}

#[test]
fn import_refuses_mixed_sizes_mixed_colour_and_empty_folders() {
    let src = tempfile::tempdir().unwrap();
    let out = tempfile::tempdir().unwrap();
    let e = import(src.path(), &out.path().join("s"), &ImportOptions::default(), |_| {}).unwrap_err();
    assert!(e.to_string().contains("no images import reads (.png, .jpg"), "{e}");
    rio::save(&Rgb::new(20, 10), &src.path().join("1.png")).unwrap();
    let e = import(src.path(), &out.path().join("s"), &ImportOptions::default(), |_| {}).unwrap_err();
    assert!(e.to_string().contains("besides the detail"), "{e}");
    rio::save(&Rgb::new(20, 10), &src.path().join("2.png")).unwrap();
    rio::save(&Rgb::new(21, 10), &src.path().join("3.png")).unwrap();
    let e = import(src.path(), &out.path().join("s"), &ImportOptions::default(), |_| {}).unwrap_err();
    assert!(e.to_string().contains("3.png") && e.to_string().contains("21x10"), "{e}");
    // A grey frame among colour ones would wash the picture's colours out.
    rio::save(&Rgb::new(20, 10), &src.path().join("3.png")).unwrap();
    rio::save(&painted_aperture::raster::Gray::new(20, 10), &src.path().join("4.png")).unwrap();
    let e = import(src.path(), &out.path().join("s"), &ImportOptions::default(), |_| {}).unwrap_err();
    assert!(e.to_string().contains("4.png: is grey, but the first frame (2.png) is colour"), "{e}");
    assert!(!out.path().join("s").exists());
}

/// Every file under `dir` with its bytes, sorted: to show a folder is unchanged.
pub fn snapshot(dir: &Path) -> Vec<(PathBuf, Vec<u8>)> {
    let mut out = Vec::new();
    let mut stack = vec![dir.to_owned()];
    while let Some(d) = stack.pop() {
        for e in fs::read_dir(&d).unwrap() {
            let p = e.unwrap().path();
            let meta = fs::symlink_metadata(&p).unwrap();
            if meta.is_dir() {
                stack.push(p.clone());
                out.push((p, Vec::new()));
            } else if meta.is_file() {
                out.push((p.clone(), fs::read(&p).unwrap()));
            } else {
                out.push((p, b"(not a regular file)".to_vec()));
            }
        }
    }
    out.sort();
    out
}

pub fn mkfifo(p: &Path) {
    let c = std::ffi::CString::new(p.to_str().unwrap()).unwrap();
    // SAFETY: `c` is a valid NUL-terminated path that outlives the call.
    assert_eq!(unsafe { libc::mkfifo(c.as_ptr(), 0o600) }, 0, "mkfifo");
}

/// A textured picture, different for each `k`.
fn picture(w: usize, h: usize, k: u8) -> Rgb {
    Rgb::from_fn(w, h, |x, y| [((x * 7 + y * 3) as u8).wrapping_mul(k + 1), ((x ^ y) as u8).wrapping_add(k), (x * y) as u8 ^ k])
}

fn events(dir: &Path, out: &Path, opts: &ImportOptions) -> (Result<Session, SessionError>, Vec<String>, Vec<String>) {
    let (mut skipped, mut warnings) = (Vec::new(), Vec::new());
    let r = import(dir, out, opts, |e| match e {
        ImportEvent::Skipped { path, reason } => skipped.push(format!("{}: {reason}", path.file_name().unwrap().to_string_lossy())),
        ImportEvent::Warning(w) => warnings.push(w),
        ImportEvent::Frame { .. } => {}
    });
    (r, skipped, warnings)
}

#[test]
fn import_reads_webp_tiff_and_bmp_and_says_what_it_skipped() {
    let src = tempfile::tempdir().unwrap();
    let img = picture(24, 16, 1);
    rio::save(&img, &src.path().join("a.png")).unwrap();
    for name in ["b.webp", "c.tif", "d.bmp"] {
        image::save_buffer(src.path().join(name), img.as_slice(), 24, 16, image::ExtendedColorType::Rgb8).unwrap();
    }
    fs::write(src.path().join("e.gif"), b"GIF89a").unwrap();
    fs::create_dir(src.path().join("f.png")).unwrap();
    mkfifo(&src.path().join("g.png"));
    let out = tempfile::tempdir().unwrap();
    let (r, skipped, warnings) = events(src.path(), &out.path().join("s"), &ImportOptions::default());
    let s = r.unwrap();
    let sources: Vec<_> = s.frames().iter().map(|f| f.source.clone().unwrap()).collect();
    assert_eq!(sources, ["b.webp", "c.tif", "d.bmp"]);
    for i in 0..3 {
        assert_eq!(s.load_frame(i).unwrap(), img, "lossless formats decode exactly");
    }
    assert_eq!(skipped.len(), 3, "{skipped:?}");
    assert!(skipped[0].starts_with("e.gif: not an image type") && skipped[1] == "f.png: a folder" && skipped[2] == "g.png: a named pipe (FIFO)", "{skipped:?}");
    assert!(warnings.is_empty(), "{warnings:?}");
}

#[test]
fn import_warns_about_a_detail_that_looks_wrong() {
    let src = tempfile::tempdir().unwrap();
    for i in 0..2 {
        rio::save(&picture(40, 30, 3), &src.path().join(format!("view{i}.png"))).unwrap();
    }
    // Middlebury's disparity map sorts first: grey, and nothing like the views.
    rio::save(&Rgb::from_fn(40, 30, |x, _| [(x * 6) as u8; 3]).to_gray(), &src.path().join("disp1.png")).unwrap();
    rio::save(&picture(60, 30, 3), &src.path().join("wide.png")).unwrap();
    let out = tempfile::tempdir().unwrap();
    let (r, _, warnings) = events(src.path(), &out.path().join("s"), &ImportOptions { detail: Some("disp1.png".into()), ..Default::default() });
    let e = r.unwrap_err();
    assert!(e.to_string().contains("wide.png") && e.to_string().contains("60x30"), "frames of two sizes: {e}");
    assert!(!out.path().join("s").exists(), "refused before anything is written");
    assert!(warnings.is_empty());
    fs::remove_file(src.path().join("wide.png")).unwrap();
    let (r, _, warnings) = events(src.path(), &out.path().join("s"), &ImportOptions::default());
    r.unwrap();
    assert_eq!(warnings.len(), 2, "{warnings:?}");
    assert!(warnings[0].contains("disp1.png") && warnings[0].contains("grey"), "{warnings:?}");
    assert!(warnings[1].contains("looks unlike") && warnings[1].contains("--detail"), "{warnings:?}");
    rio::save(&picture(60, 30, 3), &src.path().join("wide.png")).unwrap();
    fs::remove_file(src.path().join("disp1.png")).unwrap();
    let (r, _, warnings) = events(src.path(), &out.path().join("t"), &ImportOptions { detail: Some("wide.png".into()), ..Default::default() });
    r.unwrap();
    assert!(warnings.iter().any(|w| w.contains("60x30") && w.contains("shape")), "{warnings:?}");
}

#[test]
fn import_never_writes_into_a_users_folder_and_a_failure_leaves_nothing() {
    let src = tempfile::tempdir().unwrap();
    for i in 0..3 {
        rio::save(&picture(20, 10, i), &src.path().join(format!("{i}.png"))).unwrap();
    }
    let before = snapshot(src.path());
    // Into the photo folder itself, or a folder of the user's holding a detail.png.
    let e = import(src.path(), src.path(), &ImportOptions::default(), |_| {}).unwrap_err();
    assert!(e.to_string().contains("--out") && e.to_string().contains("the folder to import"), "{e}");
    let theirs = tempfile::tempdir().unwrap();
    rio::save(&picture(5, 5, 9), &theirs.path().join("detail.png")).unwrap();
    let theirs_before = snapshot(theirs.path());
    let e = import(src.path(), theirs.path(), &ImportOptions::default(), |_| {}).unwrap_err();
    assert!(matches!(e, SessionError::NotOurs { .. }), "{e}");
    assert_eq!(snapshot(theirs.path()), theirs_before);
    // A frame whose header is good and whose data is cut short: the import fails part way
    // and removes what it made, so the retry (once fixed) succeeds.
    let cut = src.path().join("2.png");
    let bytes = fs::read(&cut).unwrap();
    fs::write(&cut, &bytes[..bytes.len() - 30]).unwrap();
    let out = tempfile::tempdir().unwrap();
    let s = out.path().join("s");
    let e = import(src.path(), &s, &ImportOptions::default(), |_| {}).unwrap_err();
    assert!(e.to_string().contains("2.png"), "{e}");
    assert!(!s.exists(), "a failed import leaves nothing");
    fs::write(&cut, &bytes).unwrap();
    assert_eq!(snapshot(src.path()), before, "sources unchanged");
    assert_eq!(import(src.path(), &s, &ImportOptions::default(), |_| {}).unwrap().len(), 2);
}

#[test]
fn import_refuses_a_jpeg_cut_short() {
    // The JPEG decoder fills the rows it misses with grey: the file must reach its end marker.
    let src = tempfile::tempdir().unwrap();
    for i in 0..3 {
        rio::save(&picture(40, 30, i), &src.path().join(format!("{i}.jpg"))).unwrap();
    }
    let cut = src.path().join("2.jpg");
    let bytes = fs::read(&cut).unwrap();
    fs::write(&cut, &bytes[..bytes.len() * 2 / 3]).unwrap();
    let out = tempfile::tempdir().unwrap();
    let e = import(src.path(), &out.path().join("s"), &ImportOptions::default(), |_| {}).unwrap_err();
    assert!(e.to_string().ends_with("2.jpg: the file ends before its end-of-image marker (cut short)"), "{e}");
    assert!(!out.path().join("s").exists());
}

#[test]
fn import_takes_names_as_read_skips_hidden_files_and_refuses_frames_too_small() {
    let src = tempfile::tempdir().unwrap();
    for (i, name) in ["IMG_9.png", "IMG_10.png", "IMG_8.png"].iter().enumerate() {
        rio::save(&picture(20, 10, i as u8), &src.path().join(name)).unwrap();
    }
    // What macOS leaves beside a copied file: no picture, though named like one.
    fs::write(src.path().join("._IMG_9.png"), b"\0\x05\x16\x07 AppleDouble").unwrap();
    let out = tempfile::tempdir().unwrap();
    let (r, skipped, _) = events(src.path(), &out.path().join("s"), &ImportOptions::default());
    let s = r.unwrap();
    assert_eq!(s.meta().detail.source.as_deref(), Some("IMG_8.png"), "the first in reading order is the detail");
    let sources: Vec<_> = s.frames().iter().map(|f| f.source.clone().unwrap()).collect();
    assert_eq!(sources, ["IMG_9.png", "IMG_10.png"]);
    assert_eq!(skipped, ["._IMG_9.png: hidden (its name starts with a dot)"]);
    // Frames that no focus region fits in: a panorama strip scaled to 640 wide.
    let strip = tempfile::tempdir().unwrap();
    for i in 0..3 {
        rio::save(&picture(2000, 20, i), &strip.path().join(format!("{i}.png"))).unwrap();
    }
    let e = import(strip.path(), &out.path().join("t"), &ImportOptions::default(), |_| {}).unwrap_err().to_string();
    assert!(e.ends_with("1.png: is 2000x20, 640x6 as a frame: a frame needs at least 8 pixels a side, the smallest focus region"), "{e}");
    assert!(!out.path().join("t").exists());
}

#[test]
fn import_says_once_that_transparent_pixels_keep_the_colours_under_them() {
    let src = tempfile::tempdir().unwrap();
    let rgba = |see_through: bool| image::RgbaImage::from_fn(24, 16, |x, y| image::Rgba([(x * 9) as u8, (y * 13) as u8, 40, if see_through && x < 4 { 0 } else { 255 }]));
    rgba(false).save(src.path().join("0.png")).unwrap(); // an alpha channel, all opaque
    rgba(true).save(src.path().join("1.png")).unwrap();
    rgba(true).save(src.path().join("2.png")).unwrap();
    let out = tempfile::tempdir().unwrap();
    let (r, _, warnings) = events(src.path(), &out.path().join("s"), &ImportOptions::default());
    let s = r.unwrap();
    assert_eq!(warnings.len(), 1, "{warnings:?}");
    assert!(warnings[0].ends_with("1.png: has transparent pixels; import keeps the colours stored under them (often black), as it does in any other picture here: flatten them first if they should show something else"), "{warnings:?}");
    assert_eq!(s.load_frame(0).unwrap().row(0)[..3], [0, 0, 40], "the colour under alpha 0");
}

#[test]
fn two_imports_into_one_new_folder_never_mix() {
    let (a, b) = (tempfile::tempdir().unwrap(), tempfile::tempdir().unwrap());
    for i in 0..4 {
        rio::save(&picture(16, 12, 10 + i), &a.path().join(format!("{i}.png"))).unwrap();
        rio::save(&picture(16, 12, 20 + i), &b.path().join(format!("{i}.png"))).unwrap();
    }
    let out = tempfile::tempdir().unwrap();
    for trial in 0..6 {
        let s = out.path().join(format!("s{trial}"));
        let results: Vec<Result<Session, Box<SessionError>>> = std::thread::scope(|scope| {
            let runs: Vec<_> = [a.path(), b.path()].into_iter().map(|src| scope.spawn(|| import(src, &s, &ImportOptions::default(), |_| {}).map_err(Box::new))).collect();
            runs.into_iter().map(|r| r.join().unwrap()).collect()
        });
        let won: Vec<usize> = (0..2).filter(|&i| results[i].is_ok()).collect();
        assert_eq!(won.len(), 1, "trial {trial}: exactly one wins: {:?}", results.iter().map(|r| r.as_ref().err().map(|e| e.to_string())).collect::<Vec<_>>());
        let loser = results[1 - won[0]].as_ref().unwrap_err();
        assert!(matches!(loser.as_ref(), SessionError::Busy { .. } | SessionError::Exists { .. }), "trial {trial}: {loser}");
        let src = [a.path(), b.path()][won[0]];
        let s = Session::load(&s).unwrap();
        assert_eq!(s.load_detail().unwrap(), rio::load_rgb(&src.join("0.png")).unwrap(), "trial {trial}: the winner's detail");
        for i in 0..3 {
            assert_eq!(s.load_frame(i).unwrap(), rio::load_rgb(&src.join(format!("{}.png", i + 1))).unwrap(), "trial {trial}: the winner's frames");
        }
    }
}

/// A JPEG of `img` whose EXIF orientation tag is `tag` (1-8): the TIFF header of the EXIF
/// chunk, one IFD with one SHORT entry, 0x0112.
fn jpeg_with_orientation(img: &Rgb, tag: u16, path: &Path) {
    use image::ImageEncoder;
    let mut exif = vec![0x49, 0x49, 42, 0, 8, 0, 0, 0, 1, 0, 0x12, 0x01, 3, 0, 1, 0, 0, 0];
    exif.extend(tag.to_le_bytes());
    exif.extend([0, 0, 0, 0, 0, 0]);
    let mut out = Vec::new();
    let mut enc = image::codecs::jpeg::JpegEncoder::new_with_quality(&mut out, 95);
    enc.set_exif_metadata(exif).unwrap();
    enc.write_image(img.as_slice(), img.width() as u32, img.height() as u32, image::ExtendedColorType::Rgb8).unwrap();
    fs::write(path, out).unwrap();
}

#[test]
fn import_turns_phone_pictures_upright_and_says_so() {
    // Stored 80x48 with the top left quarter red and the rest grey; orientation 8 says "turn
    // 90 degrees anticlockwise to view": upright 48x80, the red quarter at the bottom left.
    let stored = Rgb::from_fn(80, 48, |x, y| if x < 40 && y < 24 { [220, 30, 30] } else { [120, 120, 120] });
    let src = tempfile::tempdir().unwrap();
    for i in 0..3 {
        jpeg_with_orientation(&stored, 8, &src.path().join(format!("{i}.jpg")));
    }
    jpeg_with_orientation(&stored, 1, &src.path().join("3.jpg"));
    let out = tempfile::tempdir().unwrap();
    let e = import(src.path(), &out.path().join("s"), &ImportOptions::default(), |_| {}).unwrap_err();
    assert!(e.to_string().contains("3.jpg") && e.to_string().contains("80x48"), "an unturned frame is of another shape upright: {e}");
    fs::remove_file(src.path().join("3.jpg")).unwrap();
    let s = import(src.path(), &out.path().join("s"), &ImportOptions::default(), |_| {}).unwrap();
    assert_eq!((s.detail_size(), s.frame_size()), ((48, 80), (48, 80)));
    let turned = Some("rotated 90 degrees anticlockwise".to_owned());
    assert_eq!(s.meta().detail.turned, turned);
    assert!(s.frames().iter().all(|f| f.turned == turned), "{:?}", s.frames());
    for img in [s.load_detail().unwrap(), s.load_frame(0).unwrap()] {
        let (red, grey) = (img.pixel(10, 70), img.pixel(10, 10));
        assert!(red[0] > 180 && red[1] < 80 && grey[0].abs_diff(120) < 20, "red {red:?}, grey {grey:?}");
    }
    // A picture without the tag is as stored, and says nothing.
    jpeg_with_orientation(&stored, 1, &src.path().join("0.jpg"));
    assert_eq!(rio::header(&src.path().join("0.jpg")).unwrap().turned, None);
    assert_eq!(rio::load_rgb(&src.path().join("0.jpg")).unwrap().width(), 80);
}
