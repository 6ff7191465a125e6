//! Image files through the `image` crate: PNG and JPEG written, those and WebP, TIFF and BMP
//! read. Files are written atomically ([`crate::fsio::write_atomic`]): a crash never leaves
//! half an image under the final name. Files are read only when regular and of bounded size
//! ([`crate::fsio::open_regular`]): a FIFO or a device never hangs a load.

use std::fs::File;
use std::io::{BufReader, Cursor};
use std::path::Path;

use image::metadata::Orientation;
use image::{DynamicImage, ImageFormat, ImageReader};

use super::{Gray, Raster, RasterError, Rgb};
use crate::fsio;

/// JPEG quality for saved images: high, since outputs are final photographs.
pub const JPEG_QUALITY: u8 = 95;

/// Largest image file read: a 50-megapixel 16-bit TIFF is about 300 MB; past that a file is
/// not a photograph this tool can use, and reading it would only fill memory.
pub const MAX_IMAGE_FILE: u64 = 384 << 20;

/// The decoders this build has (PNG and JPEG for cameras and outputs; WebP, TIFF and BMP for
/// photos a desktop user imports; PPM, the raw frames a capture records), as a list for
/// messages.
pub const READABLE: &str = ".png, .jpg, .webp, .tif, .bmp, .ppm";

/// True when the file name asks for a format this build decodes ([`READABLE`]).
pub fn readable(path: &Path) -> bool {
    matches!(ImageFormat::from_path(path), Ok(ImageFormat::Png | ImageFormat::Jpeg | ImageFormat::WebP | ImageFormat::Tiff | ImageFormat::Bmp | ImageFormat::Pnm))
}

/// A reader of a regular file of bounded size, its format sniffed from the contents.
fn reader(path: &Path) -> Result<ImageReader<BufReader<File>>, RasterError> {
    reader_of(open_image(path)?.0, path)
}

/// An image file opened, and its length: a regular file of at most [`MAX_IMAGE_FILE`]
/// bytes, and not empty (which a decoder calls a lack of bytes in its own terms).
fn open_image(path: &Path) -> Result<(File, u64), RasterError> {
    let (file, len) = fsio::open_regular(path, MAX_IMAGE_FILE, "an image file")?;
    if len == 0 {
        return Err(RasterError::EmptyFile { path: path.to_owned() });
    }
    Ok((file, len))
}

/// [`reader`] of a file already opened.
fn reader_of(file: File, path: &Path) -> Result<ImageReader<BufReader<File>>, RasterError> {
    let r = ImageReader::new(BufReader::new(file))
        .with_guessed_format()
        .map_err(|e| RasterError::Decode { path: path.to_owned(), source: image::ImageError::IoError(e) })?;
    // Every type read starts with its own signature: content that shows none is no image,
    // whatever its name says (its decoder would call a 3-byte file cut short).
    if r.format().is_none() {
        return Err(RasterError::NotAnImage { path: path.to_owned() });
    }
    Ok(r)
}

/// Decodes the whole file, turned upright by its EXIF orientation (phones save pictures as
/// the sensor read them and say in the tag how to show them).
/// Refused as [`verify`] refuses a file: one cut short is no picture.
fn decode(path: &Path) -> Result<DynamicImage, RasterError> {
    let err = |source| RasterError::Decode { path: path.to_owned(), source };
    let (r, missing) = whole_reader(path)?;
    let mut decoder = r.into_decoder().map_err(err)?;
    let turn = orientation(&mut decoder);
    // The allocation limit `ImageReader::decode` checks before it decodes.
    image::Limits::default().reserve(image::ImageDecoder::total_bytes(&decoder)).map_err(err)?;
    let mut img = DynamicImage::from_decoder(decoder).map_err(err)?;
    cut_short(path, missing)?;
    img.apply_orientation(turn);
    Ok(img)
}

/// A decoder's EXIF orientation; none where the file has no tag or an unreadable one (the
/// picture is then shown as stored, as every viewer does).
fn orientation(decoder: &mut impl image::ImageDecoder) -> Orientation {
    decoder.orientation().unwrap_or(Orientation::NoTransforms)
}

/// How a file was turned to show it upright, in words for the session (`None`: as stored).
fn turned(o: Orientation) -> Option<&'static str> {
    match o {
        Orientation::NoTransforms => None,
        Orientation::Rotate90 => Some("rotated 90 degrees clockwise"),
        Orientation::Rotate180 => Some("rotated 180 degrees"),
        Orientation::Rotate270 => Some("rotated 90 degrees anticlockwise"),
        Orientation::FlipHorizontal => Some("mirrored left to right"),
        Orientation::FlipVertical => Some("mirrored top to bottom"),
        Orientation::Rotate90FlipH => Some("rotated 90 degrees clockwise and mirrored left to right"),
        Orientation::Rotate270FlipH => Some("rotated 90 degrees anticlockwise and mirrored left to right"),
    }
}

/// Reads an image file as RGB (grey and alpha are converted; 16-bit is reduced to 8).
pub fn load_rgb(path: &Path) -> Result<Rgb, RasterError> {
    rgb(decode(path)?)
}

/// [`load_rgb`], and whether any pixel is less than opaque: its alpha is dropped, so it
/// shows the colour stored under it (often black), which a caller may want to say.
pub fn load_rgb_seeing_alpha(path: &Path) -> Result<(Rgb, bool), RasterError> {
    let img = decode(path)?;
    let see_through = match &img {
        DynamicImage::ImageRgba8(b) => b.pixels().any(|p| p[3] < u8::MAX),
        DynamicImage::ImageLumaA8(b) => b.pixels().any(|p| p[1] < u8::MAX),
        // Deeper alpha is rare: a copy is worth its memory there.
        other if other.color().has_alpha() => other.to_rgba16().pixels().any(|p| p[3] < u16::MAX),
        _ => false,
    };
    Ok((rgb(img)?, see_through))
}

fn rgb(img: DynamicImage) -> Result<Rgb, RasterError> {
    let img = img.into_rgb8();
    let (w, h) = img.dimensions();
    Raster::from_vec(w as usize, h as usize, img.into_raw())
}

/// Reads an image file as grey times its alpha, where it has one: how much of each pixel
/// is drawn white (a transparent pixel is black whatever colour is stored under it), as a
/// mask drawn on a transparent canvas means.
pub fn load_coverage(path: &Path) -> Result<Gray, RasterError> {
    let img = decode(path)?;
    if !img.color().has_alpha() {
        return load_gray_of(img);
    }
    let img = img.into_luma_alpha8();
    let (w, h) = img.dimensions();
    // Rounded to nearest: 255 * 255 stays 255, any alpha 0 gives 0.
    let v = img.pixels().map(|p| ((p[0] as u32 * p[1] as u32 + 127) / 255) as u8).collect();
    Raster::from_vec(w as usize, h as usize, v)
}

fn load_gray_of(img: DynamicImage) -> Result<Gray, RasterError> {
    let img = img.into_luma8();
    let (w, h) = img.dimensions();
    Raster::from_vec(w as usize, h as usize, img.into_raw())
}

/// Reads an image file as grey (colour by the `image` crate's Rec. 709 luma).
pub fn load_gray(path: &Path) -> Result<Gray, RasterError> {
    load_gray_of(decode(path)?)
}

/// The chunk every PNG ends with: length 0, `IEND`, its CRC.
const PNG_END: [u8; 12] = [0, 0, 0, 0, b'I', b'E', b'N', b'D', 0xAE, 0x42, 0x60, 0x82];

/// [`reader`], with what the file lacks of its format's end ([`missing_end`]).
fn whole_reader(path: &Path) -> Result<(ImageReader<BufReader<File>>, Option<&'static str>), RasterError> {
    let (file, len) = open_image(path)?;
    let io = |source| RasterError::Io { path: path.to_owned(), source };
    // A second handle for positional reads, which leave the decoder's offset alone.
    let probe = file.try_clone().map_err(io)?;
    let r = reader_of(file, path)?;
    let missing = missing_end(&probe, len, r.format()).map_err(io)?;
    Ok((r, missing))
}

/// The end a whole file of `format` has and this one lacks, in words (`None`: it has it, or
/// the format's decoder refuses a file cut short by itself). The PNG decoder stops once it
/// has the pixels, so a PNG must also end with its `IEND` chunk; the JPEG decoder fills the
/// rows it misses with grey, so a JPEG must reach its end-of-image marker ([`jpeg_ends`]).
fn missing_end(file: &File, len: u64, format: Option<ImageFormat>) -> std::io::Result<Option<&'static str>> {
    use std::os::unix::fs::FileExt;
    match format {
        Some(ImageFormat::Png) => {
            let mut tail = [0; PNG_END.len()];
            let n = PNG_END.len() as u64;
            let whole = len >= n && file.read_exact_at(&mut tail, len - n).is_ok() && tail == PNG_END;
            Ok((!whole).then_some("its IEND chunk"))
        }
        Some(ImageFormat::Jpeg) => {
            Ok((!jpeg_ends(ReadAt(file, 0))?).then_some("its end-of-image marker"))
        }
        _ => Ok(None),
    }
}

/// Reads of a file from an offset of its own: positional, so the offset the file shares with
/// a decoder's handle stays where it is.
struct ReadAt<'a>(&'a File, u64);

impl std::io::Read for ReadAt<'_> {
    fn read(&mut self, buf: &mut [u8]) -> std::io::Result<usize> {
        let n = std::os::unix::fs::FileExt::read_at(self.0, buf, self.1)?;
        self.1 += n as u64;
        Ok(n)
    }
}

/// Whether a JPEG's markers run on to its end-of-image marker (`FF D9`). A segment is
/// skipped by its length, so the markers of an EXIF thumbnail inside one are never read; a
/// scan's entropy-coded data byte by byte up to the next marker (a `FF` there is followed by
/// 0 or a restart marker), so every scan of a progressive JPEG is passed. What follows the
/// marker (a phone's motion-photo video) is not read.
fn jpeg_ends(r: impl std::io::Read) -> std::io::Result<bool> {
    use std::io::{BufRead, Read};
    let mut r = BufReader::with_capacity(64 << 10, r);
    loop {
        // To the next 0xFF a buffer at a time: the entropy-coded data is most of the file.
        let buf = r.fill_buf()?;
        let Some(ff) = buf.iter().position(|&b| b == 0xFF) else {
            if buf.is_empty() {
                return Ok(false);
            }
            let n = buf.len();
            r.consume(n);
            continue;
        };
        r.consume(ff + 1);
        // Fill bytes (more 0xFF) come before the code.
        let b = loop {
            match next_byte(&mut r)? {
                Some(0xFF) => {}
                Some(b) => break b,
                None => return Ok(false),
            }
        };
        match b {
            0xD9 => return Ok(true),
            // No length: a data byte 0xFF, TEM, a restart marker, SOI.
            0x00 | 0x01 | 0xD0..=0xD8 => {}
            _ => {
                let (Some(hi), Some(lo)) = (next_byte(&mut r)?, next_byte(&mut r)?) else { return Ok(false) };
                // The length counts its own two bytes.
                let skip = u64::from(u16::from_be_bytes([hi, lo]).saturating_sub(2));
                if std::io::copy(&mut r.by_ref().take(skip), &mut std::io::sink())? < skip {
                    return Ok(false);
                }
            }
        }
    }
}

/// The next byte, `None` at the end.
fn next_byte(r: &mut impl std::io::Read) -> std::io::Result<Option<u8>> {
    let mut b = [0];
    match r.read_exact(&mut b) {
        Ok(()) => Ok(Some(b[0])),
        Err(e) if e.kind() == std::io::ErrorKind::UnexpectedEof => Ok(None),
        Err(e) => Err(e),
    }
}

/// [`RasterError::CutShort`] when the file lacks its end.
fn cut_short(path: &Path, missing: Option<&'static str>) -> Result<(), RasterError> {
    match missing {
        Some(end) => Err(RasterError::CutShort { path: path.to_owned(), end }),
        None => Ok(()),
    }
}

/// Decodes a whole image file and drops the pixels: the test that a file is whole. Returns
/// its width and height. A file that decodes but lacks its format's end is cut short
/// ([`missing_end`], [`RasterError::CutShort`]); a PPM cut short misses pixels, which its
/// decoder refuses. Bounded as [`load_rgb`] is: a regular file of at most [`MAX_IMAGE_FILE`]
/// bytes, and the `image` crate's allocation limit.
pub fn verify(path: &Path) -> Result<(usize, usize), RasterError> {
    let (r, missing) = whole_reader(path)?;
    let img = r.decode().map_err(|source| RasterError::Decode { path: path.to_owned(), source })?;
    cut_short(path, missing)?;
    Ok((img.width() as usize, img.height() as usize))
}

/// What an image file's header says.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Header {
    /// Width in pixels.
    pub width: usize,
    /// Height in pixels.
    pub height: usize,
    /// Grey (with or without alpha), not colour.
    pub grey: bool,
    /// How the pixels are turned to show the picture upright (its EXIF orientation), in
    /// words; `None` when they are shown as stored. Width and height are the upright ones.
    pub turned: Option<&'static str>,
}

/// The header of an image file, without decoding the pixels.
pub fn header(path: &Path) -> Result<Header, RasterError> {
    let err = |source| RasterError::Decode { path: path.to_owned(), source };
    let mut decoder = reader(path)?.into_decoder().map_err(err)?;
    let (w, h) = image::ImageDecoder::dimensions(&decoder);
    let grey = matches!(image::ImageDecoder::color_type(&decoder), image::ColorType::L8 | image::ColorType::La8 | image::ColorType::L16 | image::ColorType::La16);
    let turn = orientation(&mut decoder);
    let quarter = matches!(turn, Orientation::Rotate90 | Orientation::Rotate270 | Orientation::Rotate90FlipH | Orientation::Rotate270FlipH);
    let (w, h) = if quarter { (h, w) } else { (w, h) };
    Ok(Header { width: w as usize, height: h as usize, grey, turned: turned(turn) })
}

/// Width and height from the file header, without decoding the pixels.
pub fn dimensions(path: &Path) -> Result<(usize, usize), RasterError> {
    header(path).map(|h| (h.width, h.height))
}

/// The format a file name asks for: `.png`, `.jpg` or `.jpeg` (any case).
pub fn format_of(path: &Path) -> Result<ImageFormat, RasterError> {
    match ImageFormat::from_path(path) {
        Ok(f @ (ImageFormat::Png | ImageFormat::Jpeg)) => Ok(f),
        _ => Err(RasterError::UnknownExtension { path: path.to_owned() }),
    }
}

/// The largest side a JPEG can have (its header's 16-bit sizes).
pub const JPEG_MAX_SIDE: usize = 65535;

/// Encodes to PNG or JPEG bytes; `path` only names the image in errors.
pub fn encode<const C: usize>(img: &Raster<C>, format: ImageFormat, path: &Path) -> Result<Vec<u8>, RasterError> {
    let err = |source| RasterError::Encode { path: path.to_owned(), source };
    let color = if C == 1 { image::ExtendedColorType::L8 } else { image::ExtendedColorType::Rgb8 };
    let (w, h) = (img.width() as u32, img.height() as u32);
    let mut bytes = Vec::new();
    match format {
        ImageFormat::Jpeg => {
            let enc = image::codecs::jpeg::JpegEncoder::new_with_quality(&mut bytes, JPEG_QUALITY);
            image::ImageEncoder::write_image(enc, img.as_slice(), w, h, color).map_err(err)?;
        }
        _ => {
            let enc = image::codecs::png::PngEncoder::new(Cursor::new(&mut bytes));
            image::ImageEncoder::write_image(enc, img.as_slice(), w, h, color).map_err(err)?;
        }
    }
    Ok(bytes)
}

/// Binary PPM (P6) bytes of an RGB image: a short text header, then the pixels as they are
/// (what a capture records: it costs a copy, where a PNG costs a compression).
pub fn encode_ppm(img: &Rgb) -> Vec<u8> {
    let header = format!("P6\n{} {}\n255\n", img.width(), img.height());
    let mut bytes = Vec::with_capacity(header.len() + img.as_slice().len());
    bytes.extend_from_slice(header.as_bytes());
    bytes.extend_from_slice(img.as_slice());
    bytes
}

/// Saves as PNG or JPEG, chosen by the file's extension, atomically.
pub fn save<const C: usize>(img: &Raster<C>, path: &Path) -> Result<(), RasterError> {
    let bytes = encode(img, format_of(path)?, path)?;
    crate::fsio::write_atomic(path, &bytes).map_err(|source| RasterError::Io { path: path.to_owned(), source })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn png_round_trip_and_jpeg_close() {
        let dir = tempfile::tempdir().unwrap();
        let img = Rgb::from_fn(32, 16, |x, y| [(x * 8) as u8, (y * 16) as u8, 128]);
        let png = dir.path().join("a.png");
        save(&img, &png).unwrap();
        assert_eq!(load_rgb(&png).unwrap(), img);
        assert_eq!(dimensions(&png).unwrap(), (32, 16));
        let jpg = dir.path().join("a.JPG");
        save(&img, &jpg).unwrap();
        let back = load_rgb(&jpg).unwrap();
        let worst = img.as_slice().iter().zip(back.as_slice()).map(|(a, b)| a.abs_diff(*b)).max();
        assert!(worst.unwrap() < 16, "JPEG q95 error {worst:?}");
        let gray = img.to_gray();
        save(&gray, &png).unwrap();
        assert_eq!(load_gray(&png).unwrap(), gray);
        assert_eq!(load_coverage(&png).unwrap(), gray, "no alpha: the grey");
    }

    #[test]
    fn content_of_no_image_type_is_said_to_be_no_image() {
        let dir = tempfile::tempdir().unwrap();
        for (name, bytes) in [("junk.png", &b"abc"[..]), ("passwd", b"root:x:0:0:root:/root:/bin/bash\n"), ("a.jpg", b"<html></html>")] {
            let p = dir.path().join(name);
            std::fs::write(&p, bytes).unwrap();
            let said = [header(&p).map(|_| ()), verify(&p).map(|_| ()), load_rgb(&p).map(|_| ())].map(|r| r.unwrap_err().to_string());
            assert!(said.iter().all(|e| e.ends_with(&format!("{name}: not an image: its content starts as none of the types read ({READABLE})"))), "{said:?}");
        }
    }

    #[test]
    fn an_empty_file_is_said_to_be_empty() {
        let dir = tempfile::tempdir().unwrap();
        for name in ["e.jpg", "e.png"] {
            let p = dir.path().join(name);
            std::fs::write(&p, b"").unwrap();
            let said = [header(&p).map(|_| ()), verify(&p).map(|_| ()), load_rgb(&p).map(|_| ())].map(|r| r.unwrap_err().to_string());
            assert!(said.iter().all(|e| e.ends_with(&format!("{name}: the file is empty (0 bytes), not an image"))), "{said:?}");
        }
    }

    #[test]
    fn coverage_is_grey_times_alpha() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("m.png");
        // White everywhere, opaque only in the left half, half-transparent at one pixel.
        let rgba = image::RgbaImage::from_fn(4, 2, |x, y| image::Rgba([255, 255, 255, if (x, y) == (1, 1) { 128 } else if x < 2 { 255 } else { 0 }]));
        rgba.save(&p).unwrap();
        assert_eq!(load_coverage(&p).unwrap().as_slice(), [255, 255, 0, 0, 255, 128, 0, 0]);
        assert!(load_gray(&p).unwrap().as_slice().iter().all(|&v| v == 255), "grey alone ignores alpha");
    }

    #[test]
    fn ppm_round_trip() {
        let dir = tempfile::tempdir().unwrap();
        let img = Rgb::from_fn(7, 5, |x, y| [x as u8, y as u8, 200]);
        let p = dir.path().join("a.ppm");
        std::fs::write(&p, encode_ppm(&img)).unwrap();
        assert_eq!(dimensions(&p).unwrap(), (7, 5));
        assert_eq!(load_rgb(&p).unwrap(), img);
    }

    /// The CRC-32 of PNG chunks (ISO 3309), bit by bit.
    fn crc32(bytes: &[u8]) -> u32 {
        !bytes.iter().fold(!0u32, |c, &b| (0..8).fold(c ^ u32::from(b), |c, _| if c & 1 == 1 { (c >> 1) ^ 0xEDB8_8320 } else { c >> 1 }))
    }

    #[test]
    fn decoder_errors_are_said_in_a_users_words() {
        let dir = tempfile::tempdir().unwrap();
        let png = encode(&Rgb::from_fn(16, 8, |x, y| [x as u8, y as u8, 7]), ImageFormat::Png, Path::new("a.png")).unwrap();
        let said = |name: &str, bytes: &[u8]| {
            let p = dir.path().join(name);
            std::fs::write(&p, bytes).unwrap();
            load_rgb(&p).unwrap_err().to_string()
        };
        // IHDR: 8 bytes of signature, length, type, then width and height; its CRC after 13 bytes.
        assert_eq!(crc32(&png[12..29]), u32::from_be_bytes(png[29..33].try_into().unwrap()), "the test's CRC");
        let mut damaged = png.clone();
        damaged[30] ^= 1;
        let e = said("crc.png", &damaged);
        assert!(e.contains("crc.png: Format error decoding Png: CRC error: expected 0x") && e.ends_with("(damaged)") && !e.contains("ChunkType"), "{e}");
        let mut huge = png.clone();
        huge[16..24].copy_from_slice(&[0, 0, 0xEA, 0x60, 0, 0, 0xEA, 0x60]);
        let crc = crc32(&huge[12..29]).to_be_bytes();
        huge[29..33].copy_from_slice(&crc);
        assert!(said("huge.png", &huge).ends_with("huge.png: too large to decode in the memory limit (512 MiB)"));
        let mut bmp = std::io::Cursor::new(Vec::new());
        image::RgbImage::new(16, 8).write_to(&mut bmp, ImageFormat::Bmp).unwrap();
        let bmp = bmp.into_inner();
        let e = said("cut.bmp", &bmp[..bmp.len() - 40]);
        assert!(e.ends_with("cut.bmp: the file ends before its pixels do (cut short)"), "{e}");
    }

    #[test]
    fn verify_and_load_refuse_every_cut_of_a_png_a_jpeg_and_a_ppm() {
        let dir = tempfile::tempdir().unwrap();
        let img = Rgb::from_fn(23, 11, |x, y| [(x * 11) as u8, (y * 23) as u8, (x ^ y) as u8]);
        let png = encode(&img, ImageFormat::Png, Path::new("a.png")).unwrap();
        let jpeg = encode(&img, ImageFormat::Jpeg, Path::new("a.jpg")).unwrap();
        for (name, bytes) in [("a.png", png), ("a.jpg", jpeg), ("a.ppm", encode_ppm(&img))] {
            let p = dir.path().join(name);
            std::fs::write(&p, &bytes).unwrap();
            assert_eq!(verify(&p).unwrap(), (23, 11), "{name} whole");
            // Every cut, the last bytes of IEND included (the decoder alone takes those), and
            // a JPEG's scan (its decoder fills the rows it misses with grey).
            for cut in 0..bytes.len() {
                std::fs::write(&p, &bytes[..cut]).unwrap();
                let e = verify(&p).expect_err(&format!("{name} cut to {cut} of {} bytes", bytes.len()));
                assert!(e.to_string().contains(name), "{e}");
                load_rgb(&p).expect_err(&format!("{name} loaded cut to {cut} of {} bytes", bytes.len()));
            }
            std::fs::write(&p, &bytes[..bytes.len() - 1]).unwrap();
            if name != "a.ppm" {
                assert!(matches!(verify(&p), Err(RasterError::CutShort { .. })));
                assert!(matches!(load_gray(&p), Err(RasterError::CutShort { .. })));
            }
        }
        let e = verify(&dir.path().join("a.jpg")).unwrap_err().to_string();
        assert!(e.ends_with("a.jpg: the file ends before its end-of-image marker (cut short)"), "{e}");
    }

    #[test]
    fn a_jpeg_ends_after_its_last_scan() {
        let seg = |code: u8, body: &[u8]| [&[0xFF, code][..], &((body.len() + 2) as u16).to_be_bytes(), body].concat();
        // A thumbnail, whole, inside an APP1 segment: its markers are no marker of the file.
        let thumb = [&[0xFF, 0xD8][..], &seg(0xDA, &[1, 1, 0]), &[0x12, 0xFF, 0xD9]].concat();
        let scan = |data: &[u8]| [seg(0xDA, &[1, 1, 0x11]), data.to_vec()].concat();
        // A progressive JPEG's shape: two scans, a table between them; stuffed 0xFF data
        // bytes, a restart marker and fill bytes in the first.
        let file = [
            &[0xFF, 0xD8][..],
            &seg(0xE1, &thumb),
            &seg(0xC2, &[8, 0, 1, 0, 1, 1, 1, 0x11, 0]),
            &scan(&[0x55, 0xFF, 0x00, 0xAA, 0xFF, 0xD0, 0x33, 0xFF, 0xFF]),
            &seg(0xC4, &[0x10, 0xFF, 0xD9]),
            &scan(&[0x44, 0xFF, 0x00]),
            &[0xFF, 0xD9],
        ]
        .concat();
        assert!(jpeg_ends(&file[..]).unwrap());
        for cut in 0..file.len() {
            assert!(!jpeg_ends(&file[..cut]).unwrap(), "cut to {cut} of {}", file.len());
        }
        // What follows the end (a motion photo's video) is not read.
        let more = [&file[..], &[0xFF, 0xDA, 0, 9, 1, 2]].concat();
        assert!(jpeg_ends(&more[..]).unwrap());
    }

    #[test]
    fn errors_name_the_file() {
        let dir = tempfile::tempdir().unwrap();
        let bad = dir.path().join("bad.png");
        std::fs::write(&bad, b"not a png").unwrap();
        let e = load_rgb(&bad).unwrap_err().to_string();
        assert!(e.contains("bad.png"), "{e}");
        assert!(load_rgb(&dir.path().join("missing.png")).is_err());
        let e = save(&Rgb::new(1, 1), &dir.path().join("x.tiff")).unwrap_err();
        assert!(matches!(e, RasterError::UnknownExtension { .. }));
    }
}
