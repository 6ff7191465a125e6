//! A render from a session on disk to files: what `aperture render` and `aperture demo` run.
//!
//! Order, so that a mistake costs nothing and a failure leaves what it can: the settings and
//! every path are checked first (no output may be a session file, the bokeh mask or another
//! output; every folder must be writable and every name fit), before the long part; the
//! outputs appear together once all are made, so an interruption leaves what was there; the
//! report is written even when the render fails, saying why: its settings refused, or a
//! failure after registration, with every frame's registration.

use std::path::{Path, PathBuf};

use super::{register_planes, FailedReport, Progress, RenderError, RenderReport, RenderSettings};
use crate::compose;
use crate::fsio::{self, FsError, PathUse};
use crate::raster::{io as rio, Raster, RasterError, Rgb};
use crate::session::Session;

/// Where a render's results go.
#[derive(Debug, Clone, Default)]
pub struct Outputs {
    /// The picture (a focus stack: `NAME-01.EXT`, `NAME-02.EXT`, ... beside it).
    pub image: PathBuf,
    /// The blend alone, enlarged to the detail size.
    pub blend: Option<PathBuf>,
    /// The matte (white: in focus).
    pub matte: Option<PathBuf>,
    /// The JSON report.
    pub report: Option<PathBuf>,
}

impl Outputs {
    /// The image files a render writes: `image`, or a focus stack's numbered names (at
    /// least two digits, as many as the count needs).
    pub fn images(&self, focus_stack: Option<usize>) -> Vec<PathBuf> {
        let Some(n) = focus_stack else { return vec![self.image.clone()] };
        let stem = self.image.file_stem().unwrap_or_default().to_string_lossy();
        let ext = self.image.extension().unwrap_or_default().to_string_lossy();
        let digits = n.to_string().len().max(2);
        (0..n).map(|k| self.image.with_file_name(format!("{stem}-{:0digits$}.{ext}", k + 1))).collect()
    }

    /// The image outputs' names say a type a render writes, at a render of `(w, h)`.
    fn types(&self, (w, h): (usize, usize)) -> Result<(), RenderError> {
        // The names as given: a focus stack's are made from --out's.
        let given = [("--out", Some(&self.image)), ("--blend-out", self.blend.as_ref()), ("--matte-out", self.matte.as_ref())];
        for (role, p) in given.into_iter().filter_map(|(role, p)| Some((role, p?))) {
            match rio::format_of(p) {
                Err(_) => return Err(RenderError::OutputType { role, path: p.clone() }),
                Ok(image::ImageFormat::Jpeg) if w.max(h) > rio::JPEG_MAX_SIDE => return Err(RenderError::JpegTooLarge { role, path: p.clone(), w, h }),
                Ok(_) => {}
            }
        }
        Ok(())
    }

    /// Every output, for [`fsio::check_paths`].
    fn uses(&self, focus_stack: Option<usize>) -> Vec<PathUse> {
        let mut v: Vec<PathUse> = self.images(focus_stack).into_iter().map(|p| PathUse::write("--out", p)).collect();
        v.extend(self.blend.iter().map(|p| PathUse::write("--blend-out", p)));
        v.extend(self.matte.iter().map(|p| PathUse::write("--matte-out", p)));
        v.extend(self.report.iter().map(|p| PathUse::report("--report", p)));
        v
    }
}

/// Renders `session` with `settings` to `outputs`; `inputs` are further files the render
/// reads (the bokeh mask). The outputs appear together ([`fsio::OutputSet`]): an interrupted
/// render leaves what was there before. `written` then hears each image. Returns the report.
pub fn render_to_files(session: &Session, settings: &RenderSettings, inputs: &[PathUse], outputs: &Outputs, progress: Progress, written: &mut dyn FnMut(&Path)) -> Result<RenderReport, RenderError> {
    if let Err(e) = settings.check(session.detail_size(), session.frame_size()) {
        return Err(refuse(session, settings, inputs, outputs, e));
    }
    match outputs.types(session.detail_size()) {
        Err(e @ RenderError::JpegTooLarge { .. }) => return Err(refuse(session, settings, inputs, outputs, e)),
        r => r?,
    }
    let images = outputs.images(settings.focus_stack);
    let mut uses = session.paths();
    uses.extend_from_slice(inputs);
    uses.extend(outputs.uses(settings.focus_stack));
    fsio::check_paths(&uses)?;

    // A failed render still writes its report, saying why. Should that write fail too (in a
    // folder found writable a moment ago), the render's own error is the one worth telling.
    let fail = |error: RenderError, report: FailedReport| -> RenderError {
        if let Some(p) = &outputs.report {
            let _ = fsio::write_json(p, &report);
        }
        error
    };
    let registered = register_planes(session, settings, progress).map_err(|e| {
        let report = FailedReport::new(&e, session, &settings.regions(), Vec::new());
        fail(e, report)
    })?;
    let reports = registered.reports.clone();
    let failed = |e: RenderError| {
        let report = FailedReport::new(&e, session, &settings.regions(), reports.clone());
        fail(e, report)
    };
    // Every output waits in its temporary file until all are made, then all appear at once.
    let mut set = fsio::OutputSet::default();
    let mut save = |k: usize, img: Rgb| stage(&mut set, &img, &images[k]);
    let (blend, matte, report) = registered.finish(progress, &mut save).map_err(failed)?;
    let rest = || -> Result<(), RenderError> {
        if let Some(p) = &outputs.blend {
            stage(&mut set, &compose::enlarge(&blend, matte.width(), matte.height()), p)?;
        }
        if let Some(p) = &outputs.matte {
            stage(&mut set, &matte, p)?;
        }
        if let Some(p) = &outputs.report {
            set.add(p, &fsio::json_bytes(&report)).map_err(|source| FsError::Io { path: p.clone(), source })?;
        }
        Ok(set.commit().map_err(|(path, source)| FsError::Io { path, source })?)
    };
    rest().map_err(failed)?;
    images.iter().for_each(|p| written(p));
    Ok(report)
}

/// A render refused before its work (`error`: its settings, or its bokeh mask) still writes
/// its report, saying why, where the paths' checks find that safe; returns `error`.
pub fn refuse(session: &Session, settings: &RenderSettings, inputs: &[PathUse], outputs: &Outputs, error: RenderError) -> RenderError {
    if let Some(p) = &outputs.report {
        let mut uses = session.paths();
        uses.extend_from_slice(inputs);
        // The stack's names only when its count is one a render would make.
        uses.extend(outputs.uses(settings.focus_stack.filter(|n| (2..=super::MAX_FOCUS_STACK).contains(n))));
        if fsio::check_paths(&uses).is_ok() {
            let _ = fsio::write_json(p, &FailedReport::new(&error, session, &settings.regions(), Vec::new()));
        }
    }
    error
}

/// Encodes `img` for `path` into `set`.
fn stage<const C: usize>(set: &mut fsio::OutputSet, img: &Raster<C>, path: &Path) -> Result<(), RenderError> {
    let bytes = rio::encode(img, rio::format_of(path)?, path)?;
    set.add(path, &bytes).map_err(|source| RasterError::Io { path: path.to_owned(), source })?;
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_jpeg_too_large_is_refused_by_its_option() {
        let o = Outputs { image: "o.png".into(), blend: Some("b.jpg".into()), ..Outputs::default() };
        o.types((65535, 400)).unwrap();
        let e = o.types((65536, 400)).unwrap_err();
        assert!(matches!(e, RenderError::JpegTooLarge { role: "--blend-out", .. }), "{e}");
        assert_eq!(e.to_string(), "--blend-out b.jpg: a JPEG is at most 65535 pixels a side, and the render is 65536x400: write a .png");
        assert!(matches!(Outputs { image: "o.gif".into(), ..o }.types((10, 10)), Err(RenderError::OutputType { role: "--out", .. })));
    }
}
