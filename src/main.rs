//! `aperture`, the command line: parses, calls the library, prints. Exit status 0 on
//! success, 2 on a usage error (clap), 1 on any other error, with one line `error: ...`, and
//! 141 (a shell's status for SIGPIPE) when standard output is closed before the output ends.

use std::path::{Path, PathBuf};
use std::process::ExitCode;

use clap::{Parser, Subcommand};
use indicatif::{ProgressBar, ProgressStyle};
use painted_aperture::fsio::{self, PathUse};
use painted_aperture::geometry::ModelClass;
use painted_aperture::register::{self, ModelChoice, Preset, Region};
use painted_aperture::session::{ImportEvent, Session};
use painted_aperture::capture::run::{CaptureMode, Devices};
use painted_aperture::platform::screen::{self, ScreenSpec};
use painted_aperture::platform::touch::{self, Rotation, TouchSpec};
use painted_aperture::render::preview::PreviewSet;
use painted_aperture::{aperture, bench, capture, compose, demo, render, session};

#[derive(Parser)]
#[command(name = "aperture", version, about = "Synthetic-aperture shallow depth of field for camera phones")]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Render the bundled sample session (chess light field) and print the output path.
    Demo {
        /// Output image (.png or .jpg).
        #[arg(long, default_value = "aperture-demo.png")]
        out: PathBuf,
        /// Session to render instead of the bundled one (then --focus is needed too).
        #[arg(long, requires = "focus")]
        session: Option<PathBuf>,
        /// Focus region X,Y,W,H in detail pixels (default: a piece on the bundled session).
        #[arg(long)]
        focus: Option<Region>,
        /// Render a session whose capture or import stopped before the end.
        #[arg(long)]
        allow_incomplete: bool,
    },
    /// Make a session from a folder of images, in name order (IMG_9 before IMG_10).
    Import {
        /// Folder of images (.png, .jpg, .webp, .tif, .bmp, .ppm).
        dir: PathBuf,
        /// Session folder to create (new, or an empty folder).
        #[arg(long)]
        out: PathBuf,
        /// The detail image (a path, or a file name in DIR). Default: the first image.
        #[arg(long)]
        detail: Option<PathBuf>,
        /// Scale frames wider than this down to it (never enlarged).
        #[arg(long, default_value_t = 640)]
        frame_width: u32,
    },
    /// Register every frame of a session on a focus region; write a JSON report.
    Register {
        /// The session folder.
        session: PathBuf,
        /// Focus region X,Y,W,H in detail-image pixels.
        #[arg(long)]
        focus: Region,
        #[command(flatten)]
        fit: FitArgs,
        /// Where to write the report (`-`: standard output).
        #[arg(long)]
        json: PathBuf,
    },
    /// Render a session: register, blend the synthetic aperture, compose at full resolution.
    Render(RenderArgs),
    /// Registration speed against accuracy: the sweep of configurations over the data sets
    /// found (the Pareto front), or your own session (SESSION --focus: time and photometric
    /// residual per preset), or one synthetic capture per preset (--synthetic), or rendering
    /// (--render).
    #[command(long_about = BENCH_HELP)]
    #[command(group(clap::ArgGroup::new("cached").args(["synthetic", "render"]).multiple(true)))]
    #[command(group(clap::ArgGroup::new("per_preset").args(["synthetic", "target"]).multiple(true)))]
    Bench {
        /// Your own session: benchmark its frames on --focus instead of the synthetic capture.
        #[arg(value_name = "SESSION", requires = "focus", conflicts_with_all = ["render", "session", "synthetic"])]
        target: Option<PathBuf>,
        /// With SESSION: the focus region X,Y,W,H in detail-image pixels.
        #[arg(long, requires = "target")]
        focus: Option<Region>,
        /// Fewer frames and repeats (and, in the sweep, fewer configurations).
        #[arg(long)]
        quick: bool,
        /// The synthetic capture alone, per preset: focus-region corner error (the
        /// instruction-count probe of qemu/bench-arm).
        #[arg(long, conflicts_with = "render")]
        synthetic: bool,
        /// The sweep: draw time against error, with the Pareto front, into this SVG.
        #[arg(long, value_name = "FILE.svg", conflicts_with_all = ["synthetic", "render", "target"])]
        plot: Option<PathBuf>,
        /// The sweep: the repository's test data [default: tests/data].
        #[arg(long, value_name = "DIR", conflicts_with_all = ["synthetic", "render", "target"])]
        data: Option<PathBuf>,
        /// The sweep: the larger real sets, used where present [default: ../shared/data].
        #[arg(long, value_name = "DIR", conflicts_with_all = ["synthetic", "render", "target"])]
        shared: Option<PathBuf>,
        /// The sweep: only the data sets whose names start with one of these (comma-separated:
        /// `synthetic,cotton`).
        #[arg(long, value_name = "NAME,...", value_delimiter = ',', conflicts_with_all = ["synthetic", "render", "target"])]
        sets: Vec<String>,
        /// The sweep: leave OpenCV out (by default benches/opencv.py runs beside it where
        /// python3 is, in its own virtual environment).
        #[arg(long, conflicts_with_all = ["synthetic", "render", "target"])]
        no_opencv: bool,
        /// The sweep: each row's ARM instructions per frame from this JSON of the same sweep
        /// run under qemu/count --marks (qemu/bench-arm --sweep makes it and passes it).
        #[arg(long, value_name = "FILE", conflicts_with_all = ["synthetic", "render", "target"])]
        insns: Option<PathBuf>,
        /// Write the results as JSON too.
        #[arg(long)]
        json: Option<PathBuf>,
        /// With SESSION or --synthetic: presets to run (default: all).
        #[arg(long, value_enum, requires = "per_preset")]
        preset: Vec<PresetArg>,
        /// With --synthetic or --render: where the rendered capture is cached (default:
        /// painted-aperture/bench-session[-quick] in the user's cache folder).
        #[arg(long, requires = "cached")]
        session: Option<PathBuf>,
        /// Runs of each configuration or preset, the median reported (default: the sweep 5
        /// with --quick, else 7; SESSION 3, else 5; --synthetic and --render 3, else 7).
        #[arg(long, value_parser = clap::builder::RangedU64ValueParser::<usize>::new().range(1..))]
        repeat: Option<usize>,
        /// Benchmark rendering instead: warp + blend 640x480 frames, compose to 2592x1968.
        #[arg(long)]
        render: bool,
        /// With --render: only warp, N passes over the frames (an instruction-count probe).
        #[arg(long, value_name = "N", requires = "render")]
        warp_passes: Option<usize>,
    },
    /// Take a session with the camera: the detail still, then frames (SPOTS or STREAM), then
    /// pick the focus region and see the preview.
    #[command(long_about = CAPTURE_HELP)]
    Capture(CaptureArgs),
    /// Show a session's preview on a screen: the render with the `fast` preset at screen size.
    Preview {
        /// The session folder.
        session: PathBuf,
        /// Focus region X,Y,W,H in detail-image pixels.
        #[arg(long)]
        focus: Region,
        /// Where to show it: an fbdev device, or numbered PNGs in a folder (default size 800x480).
        #[arg(long, value_name = "/dev/fbN|png:DIR[:WxH]", value_parser = WithPath::<ScreenSpec>::new())]
        screen: ScreenSpec,
        /// Preview a session whose capture or import stopped before the end.
        #[arg(long)]
        allow_incomplete: bool,
        /// How the preview fills the aperture between the frames (as render's; `spread` at
        /// the preview's cheaper fineness).
        #[arg(long, value_enum, default_value_t = ReconstructArg::None)]
        reconstruct: ReconstructArg,
    },
    /// Say what is wrong with a session, one line a problem; --repair salvages it.
    #[command(long_about = CHECK_HELP)]
    Check {
        /// The session folder.
        session: PathBuf,
        /// Salvage the session: list in a new session.json every frame that decodes whole,
        /// keep the old index as session.json.bad, mark it complete. No frame file is changed.
        #[arg(long)]
        repair: bool,
    },
    /// List the cameras libcamera sees.
    Cameras,
}

const CHECK_HELP: &str = "Say what is wrong with a session, one line a problem, each naming the file: session.json
missing, unreadable or not a session this build reads; a listed frame missing; an image that does
not decode whole (every pixel is decoded, so a file cut short is found); an image of the wrong
size (the detail against session.json, a frame against the other frames); a frame file in frames/
that session.json does not list; a session marked incomplete (its capture or import stopped).
Exit status 1 when there is any problem; 0 and one line `SESSION: ok, N frames of WxH, detail WxH`
when there is none. Without --repair nothing is changed.

--repair salvages a damaged or incomplete session: session.json is written again listing the
frames that decode whole (the listed ones in their order, then the unlisted frame files in name
order), each with what the old index says of it where that is readable, and the session is
marked complete. The old index is kept byte for byte as session.json.bad (or .bad.1, ...: an
earlier one is never replaced). No frame file is rewritten or removed: one that is left out stays
on disk, unlisted, and is named in the output. Without a detail image that decodes whole there is
no session: the repair fails and changes nothing. A folder that a capture or import is writing
is refused.";

/// How frames are registered (`register` and `render`).
#[derive(clap::Args)]
struct FitArgs {
    /// Model to fit; `auto` keeps the simplest the matches support (GRIC).
    #[arg(long, value_enum, default_value_t = ModelArg::Auto)]
    model: ModelArg,
    /// Registration speed against accuracy.
    #[arg(long, value_enum, default_value_t = PresetArg::Balanced)]
    preset: PresetArg,
    /// Seed of the random sampling (one seed, one answer).
    #[arg(long, default_value_t = 1)]
    seed: u64,
}

impl FitArgs {
    fn settings(&self) -> register::Settings {
        register::Settings::preset(to_preset(self.preset), to_model(self.model), self.seed)
    }
}

#[derive(clap::Args)]
struct RenderArgs {
    /// The session folder.
    session: PathBuf,
    /// The focal plane: region X,Y,W,H in detail-image pixels.
    #[arg(long)]
    focus: Region,
    /// Output image (.png or .jpg).
    #[arg(long)]
    out: PathBuf,
    /// Keep only frames within this aperture radius (detail pixels of focal-plane parallax):
    /// smaller is less blur.
    #[arg(long)]
    aperture: Option<f64>,
    /// Aperture shape: disc, hexagon, star, or a mask image (.png/.jpg, white is open,
    /// black or transparent closed; its longer side spans the aperture, the shape as drawn).
    #[arg(long, default_value = "disc")]
    bokeh: String,
    /// Another region to keep in focus at the same time (repeatable).
    #[arg(long)]
    plane: Vec<Region>,
    /// How the in-focus parts are found.
    #[arg(long, value_enum, default_value_t = MatteArg::Stack)]
    matte: MatteArg,
    #[command(flatten)]
    fit: FitArgs,
    /// Write N images (2 to 64) refocused from far to near instead (OUT-01, OUT-02, ...).
    #[arg(long, value_name = "N")]
    focus_stack: Option<usize>,
    /// How the aperture between the frames is filled: `none`, each frame is one point of it
    /// (few frames leave shifted copies of the background); `spread`, each frame fills its
    /// share of the aperture, moved by each pixel's depth (a smooth blur from few frames,
    /// and a drawn --bokeh shape filled; costs a depth sweep).
    #[arg(long, value_enum, default_value_t = ReconstructArg::None)]
    reconstruct: ReconstructArg,
    /// Render a session whose capture or import stopped before the end.
    #[arg(long)]
    allow_incomplete: bool,
    /// Write the JSON report here (`-`: standard output), even when the render fails (not
    /// when its session cannot be opened: that error says why).
    #[arg(long)]
    report: Option<PathBuf>,
    /// Write the blend alone (upsampled to the detail size) here; with --focus-stack, the
    /// last (nearest) image's.
    #[arg(long)]
    blend_out: Option<PathBuf>,
    /// Write the matte (white: in focus) here; with --focus-stack, the last image's.
    #[arg(long)]
    matte_out: Option<PathBuf>,
    /// No progress bar.
    #[arg(long)]
    quiet: bool,
}

const BENCH_HELP: &str = "Registration speed against accuracy.

  aperture bench [--quick] [--plot FILE.svg] [--json FILE]
          The sweep: the presets, and each with one knob turned (detector density, RANSAC cap
          and threshold, model, class by the residual, gate, refinement levels and
          convergence, direct refinement off, matching near a predicted shift, the maps solved
          together), on every data set
          found: the synthetic capture (exact maps) and a slanted and a curved synthetic
          surface (exact correspondences), tests/data (chess: gantry positions; graf:
          homographies; Middlebury: disparity) and ../shared/data where present (cotton,
          chess at 640 px, more Middlebury and graf, the handheld video: photometric residual
          only). Per set and configuration: host ms per frame (single thread, median of 5 or
          7 runs), the median registration error (DESIGN.md) and the photometric residual;
          across the sets, the Pareto front of time against error. --quick: 8 frames a set and
          22 configurations (under 2 minutes); else up to 64 frames and 33 (under 20).
          --sets synthetic,cotton: only the sets whose names start so. ARM instructions per
          frame beside the times: qemu/bench-arm --sweep [--quick] [--sets ...].
  aperture bench SESSION --focus X,Y,W,H
          Your own session: per preset, time and the photometric residual in the focus region.
  aperture bench --synthetic [--preset P]
          The synthetic capture alone, per preset (the ARM instruction-count probe).
  aperture bench --render
          Rendering: warp + blend and compose, with peak memory.

Under qemu/count --marks FILE the registration benches count their passes in ARM
instructions too (PNG decoding and the reference left out): an \"M insns\" column.

Sessions the sweep makes from files are cached in painted-aperture/ in the user's cache folder.";

const CAPTURE_HELP: &str = "Take a session with the camera.

First the detail still, at the camera's largest size. Then viewfinder frames, in one of two modes:

  spots   Spots on concentric rings over the live viewfinder. Keep a finger still in space on the
          screen and move the camera: the touch point slides over the screen, and when it enters
          a spot not yet taken, the next sharp frame is taken and the spot fills. Done when every
          spot is taken, or on a tap on DONE (top right).
  stream  Frames as fast as the camera gives them while you move the camera in circles. Blurred
          frames are dropped; a ring of sectors shows which directions still want frames (red:
          none, yellow: some, green: enough). Stops at --frames, when every direction has enough,
          or on DONE. A tap on the viewfinder moves the region the coverage is measured on.

Every frame is in the session on disk as it is taken: a crash or a pulled battery loses nothing
already taken. Then the detail still is shown: tap the subject (or drag a box around it) to pick
the focus region, and a preview of the render appears (where no frame can be aligned, the screen
says so: pick another area). The session is complete on disk for
`aperture render` (on the device or a desktop).";

/// The value parser of an option that names a device or a path after a prefix: it reads the
/// argument's bytes, so a path that is not UTF-8 (a Linux file name may be any bytes) is
/// taken as SESSION and --out are, not refused as "invalid UTF-8" naming no option.
#[derive(Clone)]
struct WithPath<T>(std::marker::PhantomData<T>);

impl<T> WithPath<T> {
    fn new() -> Self {
        WithPath(std::marker::PhantomData)
    }
}

impl<T, E> clap::builder::TypedValueParser for WithPath<T>
where
    T: for<'a> TryFrom<&'a std::ffi::OsStr, Error = E> + Clone + Send + Sync + 'static,
    E: std::fmt::Display,
{
    type Value = T;

    fn parse_ref(&self, cmd: &clap::Command, arg: Option<&clap::Arg>, value: &std::ffi::OsStr) -> Result<T, clap::Error> {
        T::try_from(value).map_err(|e| {
            let arg = arg.map_or_else(|| "...".to_owned(), |a| a.to_string());
            cmd.clone().error(clap::error::ErrorKind::ValueValidation, format!("invalid value '{}' for '{arg}': {e}", value.to_string_lossy()))
        })
    }
}

#[derive(clap::Args)]
struct CaptureArgs {
    /// The camera: `libcamera` (the first), `libcamera:N`, or `replay:SESSION` (a recorded
    /// session played as a camera).
    #[arg(long, default_value = "libcamera", value_name = "libcamera[:N]|replay:SESSION", value_parser = WithPath::<capture::CameraSpec>::new())]
    camera: capture::CameraSpec,
    /// How frames are taken.
    #[arg(long, value_enum)]
    mode: ModeArg,
    /// The session folder to make (new, or an empty folder).
    #[arg(long)]
    out: PathBuf,
    /// SPOTS: rings of spots around the centre spot (6, 12, ... spots a ring).
    #[arg(long, default_value_t = 2, value_parser = clap::value_parser!(u32).range(1..=capture::spots::MAX_RINGS as i64))]
    rings: u32,
    /// STREAM: frames to take at most.
    #[arg(long, default_value_t = 64, value_parser = clap::value_parser!(u32).range(1..=MAX_STREAM_FRAMES as i64))]
    frames: u32,
    /// The touchscreen: `auto` (the first with touch axes), a device (/dev/input/eventN),
    /// `none` (STREAM only), or `replay:LOG` (a touch.log played back).
    #[arg(long, default_value = "auto", value_name = "auto|DEVICE|none|replay:LOG", value_parser = WithPath::<TouchSpec>::new())]
    touch: TouchSpec,
    /// The touch panel is mounted turned this many degrees clockwise.
    #[arg(long, default_value = "0", value_name = "0|90|180|270")]
    rotate: Rotation,
    /// Where to show the viewfinder: an fbdev device, or numbered PNGs in a folder (default
    /// size 800x480).
    #[arg(long, default_value = "/dev/fb0", value_name = "/dev/fbN|png:DIR[:WxH]", value_parser = WithPath::<ScreenSpec>::new())]
    screen: ScreenSpec,
    /// With `replay:`: frames at their recorded times, or as fast as they can be read.
    #[arg(long, value_enum, default_value_t = PaceArg::Recorded)]
    pace: PaceArg,
    /// How the preview after the capture fills the aperture between the frames (as
    /// render's; `spread` at the preview's cheaper fineness).
    #[arg(long, value_enum, default_value_t = ReconstructArg::None)]
    reconstruct: ReconstructArg,
}

/// Most frames a STREAM capture takes: about half a minute of a 30 fps camera, and 1 GB of
/// raw 640x480 frames on disk.
const MAX_STREAM_FRAMES: u32 = 1000;

#[derive(Clone, Copy, clap::ValueEnum)]
enum ModeArg {
    Spots,
    Stream,
}

#[derive(Clone, Copy, clap::ValueEnum)]
enum PaceArg {
    Recorded,
    Fast,
}

#[derive(Clone, Copy, clap::ValueEnum)]
enum ReconstructArg {
    None,
    Spread,
}

impl From<ReconstructArg> for render::Reconstruct {
    fn from(a: ReconstructArg) -> Self {
        match a {
            ReconstructArg::None => render::Reconstruct::None,
            ReconstructArg::Spread => render::Reconstruct::Spread,
        }
    }
}

#[derive(Clone, Copy, clap::ValueEnum)]
enum MatteArg {
    Seed,
    Stack,
}

fn to_model(m: ModelArg) -> ModelChoice {
    match m {
        ModelArg::Auto => ModelChoice::Auto,
        ModelArg::Translation => ModelChoice::Fixed(ModelClass::Translation),
        ModelArg::Similarity => ModelChoice::Fixed(ModelClass::Similarity),
        ModelArg::Affine => ModelChoice::Fixed(ModelClass::Affine),
        ModelArg::Homography => ModelChoice::Fixed(ModelClass::Homography),
    }
}

/// Standard output was a pipe its reader closed (`aperture check S | head`): the reader has
/// what it wanted, so the command stops there quietly, where `println!` would panic.
#[derive(Debug)]
struct StdoutClosed;

impl std::fmt::Display for StdoutClosed {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str("standard output was closed")
    }
}

impl std::error::Error for StdoutClosed {}

/// `text` on standard output; a closed pipe is [`StdoutClosed`], another failure a one-line
/// error.
fn out_text(text: std::fmt::Arguments) -> Result<(), Box<dyn std::error::Error>> {
    use std::io::Write as _;
    std::io::stdout().write_fmt(text).map_err(|e| -> Box<dyn std::error::Error> { if e.kind() == std::io::ErrorKind::BrokenPipe { Box::new(StdoutClosed) } else { format!("writing to standard output: {e}").into() } })
}

/// `println!` through [`out_text`], returning its error from the function.
macro_rules! out {
    ($($arg:tt)*) => {
        out_text(format_args!("{}\n", format_args!($($arg)*)))?
    };
}

/// `eprintln!` that cannot panic: a line standard error cannot take (closed, as in
/// `aperture ... 2>&1 | head -1` once `head` is gone) is dropped, and the command goes on to
/// its own exit status.
macro_rules! err_line {
    ($($arg:tt)*) => {{
        use std::io::Write as _;
        let _ = writeln!(std::io::stderr(), $($arg)*);
    }};
}

fn write_json(path: &Path, value: &impl serde::Serialize) -> Result<(), Box<dyn std::error::Error>> {
    Ok(fsio::write_json(path, value)?)
}

/// A JSON file a command reads (`what`: the option that names it), at most 64 MB.
fn read_json(path: &Path, what: &'static str) -> Result<serde_json::Value, Box<dyn std::error::Error>> {
    let bytes = fsio::read_bounded(path, 64 << 20, what)?;
    serde_json::from_slice(&bytes).map_err(|e| format!("{what} {}: not JSON: {e}", path.display()).into())
}

/// Opens a session for a command: an incomplete one only with `allow_incomplete`, and then
/// with its warning line.
fn open_session(dir: &Path, allow_incomplete: bool) -> Result<Session, Box<dyn std::error::Error>> {
    let s = Session::open(dir, allow_incomplete)?;
    if let Some(w) = s.incomplete_warning() {
        err_line!("warning: {w}");
    }
    Ok(s)
}

/// One line on standard error, or on standard output when that is not taken by a JSON
/// output (`-`).
fn say(stdout_is_json: bool, line: &str) -> Result<(), Box<dyn std::error::Error>> {
    if stdout_is_json {
        err_line!("{line}");
    } else {
        out!("{line}");
    }
    Ok(())
}

fn render_cmd(a: RenderArgs) -> Result<(), Box<dyn std::error::Error>> {
    let mask = aperture::Shape::mask_file(&a.bokeh);
    let s = open_session(&a.session, a.allow_incomplete)?;
    let mut settings = render::RenderSettings {
        focus: a.focus,
        planes: a.plane,
        aperture: aperture::Aperture { radius: a.aperture, shape: aperture::Shape::Disc },
        matte: compose::Matte { kind: match a.matte { MatteArg::Seed => compose::MatteKind::Seed, MatteArg::Stack => compose::MatteKind::Stack }, ..Default::default() },
        register: a.fit.settings(),
        focus_stack: a.focus_stack,
        reconstruct: a.reconstruct.into(),
        fineness: aperture::Fineness::RENDER,
    };
    let outputs = render::Outputs { image: a.out, blend: a.blend_out, matte: a.matte_out, report: a.report };
    let json_on_stdout = outputs.report.as_deref() == Some(Path::new("-"));
    let inputs: Vec<PathUse> = mask.into_iter().map(|m| PathUse::read("the --bokeh mask", m)).collect();
    // The numbers first (the mask is read only once they are right), then the mask; either
    // refusal is in the report too.
    let shape = match settings.check(s.detail_size(), s.frame_size()) {
        Ok(()) => aperture::Shape::parse(&a.bokeh).map_err(render::RenderError::from),
        Err(e) => Err(e),
    };
    settings.aperture.shape = shape.map_err(|e| render::refuse(&s, &settings, &inputs, &outputs, e))?;
    let bar = if a.quiet { ProgressBar::hidden() } else { ProgressBar::new(0) };
    bar.set_style(ProgressStyle::with_template("{msg:>9} [{bar:40}] {pos}/{len}").expect("template is valid").progress_chars("=> "));
    let mut printed = Ok(());
    let report = render::render_to_files(
        &s,
        &settings,
        &inputs,
        &outputs,
        &mut |stage, done, total| {
            bar.set_message(stage.to_string());
            bar.set_length(total as u64);
            bar.set_position(done as u64);
        },
        // Every output is in place before the first name is printed; a standard output that
        // went away stops only the printing.
        &mut |path| {
            if printed.is_ok() {
                printed = bar.suspend(|| say(json_on_stdout, &path.display().to_string()));
            }
        },
    );
    bar.finish_and_clear();
    let r = report?;
    printed?;
    let ok = r.frames.len() - r.left_out.len();
    err_line!("{ok} of {} frames registered, {} in the aperture, {:.0} ms", r.frames.len(), r.aperture.used, r.timings_ms.total);
    let few = std::iter::once(register::few_registered(&r.frames, "focus region", r.focus)).chain(r.planes.iter().map(|p| register::few_registered(&p.frames, "--plane region", p.region)));
    for warning in few.flatten() {
        err_line!("warning: {warning}");
    }
    Ok(())
}

/// The presets a bench runs: those named, else all three.
fn bench_presets(named: Vec<PresetArg>) -> Vec<Preset> {
    if named.is_empty() { vec![Preset::Fast, Preset::Balanced, Preset::Accurate] } else { named.into_iter().map(to_preset).collect() }
}

fn to_preset(p: PresetArg) -> Preset {
    match p {
        PresetArg::Fast => Preset::Fast,
        PresetArg::Balanced => Preset::Balanced,
        PresetArg::Accurate => Preset::Accurate,
    }
}

#[derive(Clone, Copy, clap::ValueEnum)]
enum ModelArg {
    Auto,
    Translation,
    Similarity,
    Affine,
    Homography,
}

#[derive(Clone, Copy, clap::ValueEnum)]
enum PresetArg {
    Fast,
    Balanced,
    Accurate,
}

fn run(cli: Cli) -> Result<(), Box<dyn std::error::Error>> {
    match cli.command {
        Command::Demo { out, session, focus, allow_incomplete } => {
            let s = open_session(&session.unwrap_or_else(demo::bundled_session), allow_incomplete)?;
            let path = demo::render(&s, focus.unwrap_or(demo::FOCUS), &out)?;
            out!("{}", path.display());
        }
        Command::Import { dir, out, detail, frame_width } => {
            let opts = session::ImportOptions { detail, frame_width: frame_width as usize };
            let s = session::import(&dir, &out, &opts, |event| match event {
                ImportEvent::Skipped { path, reason } => err_line!("skipped {}: {reason}", path.display()),
                ImportEvent::Warning(w) => err_line!("warning: {w}"),
                ImportEvent::Frame { .. } => {}
            })?;
            let (w, h) = s.frame_size();
            let (dw, dh) = s.detail_size();
            out!("{}: detail {dw}x{dh}, {} frames of {w}x{h}", out.display(), s.len());
        }
        Command::Register { session, focus, fit, json } => {
            let s = open_session(&session, true)?;
            focus.check("focus region", s.detail_size(), s.frame_size())?;
            let mut uses = s.paths();
            uses.push(PathUse::report("--json", &json));
            fsio::check_paths(&uses)?;
            let report = register::register(&s, focus, &fit.settings(), |_, _| {})?;
            write_json(&json, &report)?;
            let ok = report.frames.iter().filter(|f| f.status == "ok").count();
            say(json == Path::new("-"), &format!("{}: {ok} of {} frames registered in {:.1} ms", json.display(), report.frames.len(), report.total_ms))?;
            register::check_registered(&report.frames, "focus region", focus)?;
            if let Some(warning) = register::few_registered(&report.frames, "focus region", focus) {
                err_line!("warning: {warning}");
            }
        }
        Command::Bench { quick, json, session, repeat, render: true, warp_passes, .. } => {
            fsio::check_paths(&json.iter().map(|j| PathUse::report("--json", j)).collect::<Vec<_>>())?;
            let scene = render::bench::scene(quick);
            let dir = session.unwrap_or_else(|| bench::default_cache(if quick { "bench-render-quick" } else { "bench-render" }));
            let (s, made) = render::bench::session(&scene, &dir)?;
            let r = render::bench::run(&scene, &s, repeat.unwrap_or(if quick { 3 } else { 7 }), warp_passes)?;
            if warp_passes.is_none() {
                let (fw, fh) = s.frame_size();
                let (dw, dh) = render::bench::DETAIL;
                out!("render, {} frames of {fw}x{fh} composed to {dw}x{dh}", r.frames);
                out!("warp + blend {:.1} ms ({:.2} ms/frame), compose {:.1} ms, total {:.1} ms", r.warp_ms, r.warp_ms_per_frame, r.compose_ms, r.total_ms);
                match r.peak_rss_mb {
                    Some(mb) => out!("peak RSS of a full render {mb:.1} MB{}", if made { " (includes making the session: run again)" } else { "" }),
                    None => out!("peak RSS: /proc/self/status not available"),
                }
            }
            if let Some(path) = json {
                write_json(&path, &r)?;
            }
        }
        Command::Bench { target: Some(target), focus: Some(focus), quick, json, preset: presets, repeat, .. } => {
            let presets = bench_presets(presets);
            // Measuring the frames an incomplete capture has harms nothing: warned, not refused.
            let s = open_session(&target, true)?;
            focus.check("focus region", s.detail_size(), s.frame_size())?;
            let mut uses = s.paths();
            uses.extend(json.iter().map(|j| PathUse::report("--json", j)));
            fsio::check_paths(&uses)?;
            let counter = bench::insns::Counter::from_env()?;
            let results = bench::run_session(&s, focus, &presets, repeat.unwrap_or(if quick { 3 } else { 5 }), counter.as_ref())?;
            let (fw, fh) = s.frame_size();
            out!("registration of {}, {} frames of {fw}x{fh}, focus {focus}", target.display(), s.len());
            out!("{:<10} {:>10} {:>12}{} {:>24}", "preset", "registered", "ms/frame", bench::insns::head(counter.is_some(), 12), "residual grey (med/max)");
            for r in &results {
                let residual = if r.registered == 0 { format!("{:>14}", "-") } else { format!("{:>14.2} / {:<7.2}", r.median_residual, r.worst_residual) };
                out!("{:<10} {:>7}/{:<2} {:>12.3}{} {residual}", r.preset, r.registered, r.frames, r.ms_per_frame, bench::insns::cell(counter.is_some(), r.insns_per_frame, 12));
            }
            if let Some(path) = json {
                write_json(&path, &results)?;
            }
            if results.iter().all(|r| r.registered == 0) {
                return Err(format!("{}: no frame registered on the focus region {focus} with any preset (`aperture register` says why)", target.display()).into());
            }
        }
        Command::Bench { quick, synthetic: false, json, plot, data, shared, sets: only, no_opencv, insns, repeat, .. } => {
            let src = bench::data::Sources {
                tests: data.unwrap_or_else(|| "tests/data".into()),
                shared: shared.unwrap_or_else(|| "../shared/data".into()),
                cache: bench::default_cache(""),
            };
            let uses: Vec<PathUse> = json.iter().map(|j| PathUse::report("--json", j)).chain(plot.iter().map(|p| PathUse::write("--plot", p))).collect();
            fsio::check_paths(&uses)?;
            let counter = bench::insns::Counter::from_env()?;
            let counted = insns.map(|path| read_json(&path, "--insns").map(|v| (path, v))).transpose()?;
            let wanted = |name: &str| only.is_empty() || only.iter().any(|o| name.starts_with(o.as_str()));
            let (sets, missing) = bench::data::data_sets(&src, quick, &wanted)?;
            for m in &missing {
                err_line!("skipped {m}");
            }
            if sets.is_empty() {
                return Err(format!("--sets {}: no data set here by that name (the sets: {})", only.join(","), bench::data::NAMES.join(", ")).into());
            }
            let (max_frames, repeat) = (if quick { 8 } else { 64 }, repeat.unwrap_or(if quick { 5 } else { 7 }));
            let configs = bench::sweep::configs(quick);
            let bar = ProgressBar::new((sets.len() * configs.len() * repeat) as u64);
            bar.set_style(ProgressStyle::with_template("[{bar:40}] {pos}/{len} {msg}").expect("template is valid").progress_chars("=> "));
            // OpenCV set by set, just before our own runs on the set: the same spell of the
            // machine times both (its speed wanders within a sweep).
            let (script, venv) = (Path::new("benches/opencv.py"), bench::default_cache("opencv-venv"));
            let mut opencv = !no_opencv && bench::opencv::environment(script, &venv).map_err(|why| err_line!("skipped OpenCV: {why}")).is_ok();
            let mut said = false;
            let external = |set: &bench::data::DataSet| {
                if !opencv {
                    return Vec::new();
                }
                bar.set_message(format!("{}: OpenCV (benches/opencv.py)", set.name));
                match bench::opencv::run(script, &venv, std::slice::from_ref(set), max_frames, repeat) {
                    Ok((ext, version)) => {
                        if !std::mem::replace(&mut said, true) {
                            bar.suspend(|| err_line!("OpenCV {version} on the same frames (benches/opencv.py)"));
                        }
                        ext
                    }
                    Err(why) => {
                        bar.suspend(|| err_line!("skipped OpenCV: {why}"));
                        opencv = false;
                        Vec::new()
                    }
                }
            };
            let mut sw = bench::sweep::sweep(&sets, &configs, external, max_frames, repeat, counter.as_ref(), |set, config| {
                bar.set_message(format!("{set}: {config}"));
                bar.inc(1);
            })?;
            bar.finish_and_clear();
            if let Some((path, v)) = counted {
                if bench::sweep::with_insns(&mut sw, &v) == 0 {
                    return Err(format!("--insns {}: no ARM counts for these sets and configurations (a sweep run under qemu/count --marks writes them)", path.display()).into());
                }
            }
            out_text(format_args!("{}", bench::sweep::print(&sw)))?;
            if let Some(path) = plot {
                bench::sweep::plot(&sw, &path)?;
                out!("plot: {}", path.display());
            }
            if let Some(path) = json {
                write_json(&path, &sw)?;
            }
        }
        Command::Bench { quick, json, preset: presets, session, repeat, .. } => {
            fsio::check_paths(&json.iter().map(|j| PathUse::report("--json", j)).collect::<Vec<_>>())?;
            let presets = bench_presets(presets);
            let scene = bench::scene(quick);
            let counter = bench::insns::Counter::from_env()?;
            let dir = session.unwrap_or_else(|| bench::default_cache(if quick { "bench-session-quick" } else { "bench-session" }));
            let s = bench::session(&scene, &dir)?;
            let results = bench::run(&scene, &s, &presets, repeat.unwrap_or(if quick { 3 } else { 7 }), counter.as_ref())?;
            let (fw, fh) = s.frame_size();
            out!("registration, {} frames of {fw}x{fh}, focus {} (capture cached in {})", s.len(), bench::focus(&scene), dir.display());
            out!("{:<10} {:>10} {:>12}{} {:>14} {:>13}", "preset", "registered", "ms/frame", bench::insns::head(counter.is_some(), 12), "median err px", "worst err px");
            for r in &results {
                out!("{:<10} {:>7}/{:<2} {:>12.3}{} {:>14.4} {:>13.4}", r.preset, r.registered, r.frames, r.ms_per_frame, bench::insns::cell(counter.is_some(), r.insns_per_frame, 12), r.median_error_px, r.worst_error_px);
            }
            if let Some(path) = json {
                write_json(&path, &results)?;
            }
        }
        Command::Render(a) => render_cmd(a)?,
        Command::Capture(a) => capture_cmd(a)?,
        Command::Preview { session, focus, screen, allow_incomplete, reconstruct } => {
            let s = open_session(&session, allow_incomplete)?;
            fsio::check_paths(&[s.paths(), screen_folder(&screen).into_iter().collect()].concat())?;
            focus.check("focus region", s.detail_size(), s.frame_size())?;
            let mut screen = screen::open(&screen)?;
            let mut set = PreviewSet::new(&s.load_detail()?, s.frame_size(), screen.size(), reconstruct.into());
            for i in 0..s.len() {
                set.add(&s.load_frame(i)?, s.frames()[i].file.clone());
            }
            capture::run::show_preview(screen.as_mut(), &set, focus)?;
        }
        Command::Check { session, repair: false } => {
            let r = session::check(&session)?;
            let lines = r.lines();
            for line in &lines {
                out!("{line}");
            }
            if !r.is_ok() {
                let advice = match r.would_repair() {
                    Some(true) => " (aperture check --repair salvages what is whole)",
                    Some(false) => " (in files session.json does not list: --repair leaves them alone, remove them if they are not needed)",
                    None => "",
                };
                return Err(session::SessionError::CheckFailed { path: session, problems: lines.len(), advice }.into());
            }
            let ((w, h), (dw, dh)) = (r.frame_size().unwrap_or_default(), r.detail_size().unwrap_or_default());
            out!("{}: ok, {} frames of {w}x{h}, detail {dw}x{dh}", session.display(), r.whole_frames());
        }
        Command::Check { session, repair: true } => {
            let r = session::repair(&session)?;
            for p in &r.left_out {
                out!("left out: {p}");
            }
            let added: Vec<PathBuf> = r.added.iter().map(|f| r.session.dir().join(f)).collect();
            match session::in_one_line(&added.iter().map(PathBuf::as_path).collect::<Vec<_>>(), "frame files") {
                Some(line) => out!("added: {line}"),
                None => {
                    for f in &added {
                        out!("added: {}", f.display());
                    }
                }
            }
            if r.changed && r.mode_unknown {
                out!("the old index does not say how the frames were taken: recorded as \"import\"");
            }
            let s = &r.session;
            let ((w, h), (dw, dh)) = (s.frame_size(), s.detail_size());
            let what = match (&r.kept_as, r.changed) {
                (Some(bad), true) => format!("repaired (the old index is kept as {})", bad.display()),
                (None, true) => "repaired (a new index)".to_owned(),
                (_, false) => "session.json unchanged".to_owned(),
            };
            out!("{}: {what}, {} frames of {w}x{h}, detail {dw}x{dh}", session.display(), s.len());
        }
        Command::Cameras => {
            let cams = capture::list_cameras()?;
            out!("{} camera(s)", cams.len());
            for (i, c) in cams.iter().enumerate() {
                out!("{i}: {}", c.id);
            }
        }
    }
    Ok(())
}

/// The folder a `png:` screen adds its pictures to: never where a session keeps its own.
fn screen_folder(spec: &screen::ScreenSpec) -> Option<PathUse> {
    match spec {
        screen::ScreenSpec::Png { dir, .. } => Some(PathUse::fill("--screen png:", dir)),
        screen::ScreenSpec::Fbdev(_) => None,
    }
}

fn capture_cmd(a: CaptureArgs) -> Result<(), Box<dyn std::error::Error>> {
    // Inputs (a replayed session and touch log) and the new session folder must not meet;
    // everything is opened before anything is written, so a missing device writes nothing.
    let pace = match a.pace {
        PaceArg::Recorded => capture::Pace::Recorded,
        PaceArg::Fast => capture::Pace::Fast,
    };
    // A replayed session is opened first: its files, and the places a repair of it reads.
    let replayed = match &a.camera {
        capture::CameraSpec::Replay { session } => Some(capture::ReplaySource::open(session, pace)?),
        _ => None,
    };
    let mut uses = vec![PathUse::folder("--out", &a.out)];
    uses.extend(replayed.iter().flat_map(|r| r.session().paths()));
    if let TouchSpec::Replay(log) = &a.touch {
        uses.push(PathUse::read("--touch replay:", log));
    }
    uses.extend(screen_folder(&a.screen));
    fsio::check_paths(&uses)?;
    let mode = match a.mode {
        ModeArg::Spots => CaptureMode::Spots { rings: a.rings },
        ModeArg::Stream => CaptureMode::Stream { frames: a.frames as usize },
    };
    let camera: Box<dyn capture::FrameSource> = match replayed {
        Some(r) => Box::new(r),
        None => capture::open(&a.camera, pace)?,
    };
    let screen = screen::open(&a.screen)?;
    let touch_start = std::time::Instant::now();
    let touch = match &a.touch {
        TouchSpec::None => None,
        spec => Some(touch::open(spec, screen.size(), a.rotate, touch_start)?),
    };
    let touch_replayed = matches!(a.touch, TouchSpec::Replay(_));
    let devices = Devices { camera, touch: touch.map(|t| t as Box<dyn touch::Touch>), screen, touch_start, touch_replayed };
    let c = capture::run::capture(devices, mode, &a.out, a.reconstruct.into())?;
    let (fw, fh) = c.session.frame_size();
    let (dw, dh) = c.session.detail_size();
    out!("{}: detail {dw}x{dh}, {} frames of {fw}x{fh}, focus {}", a.out.display(), c.session.len(), c.focus);
    Ok(())
}

fn main() -> ExitCode {
    // libcamera logs to standard error in colour and at INFO; a user is owed plain text and
    // only its errors (unless they asked for more through the same variables). Set while
    // this process has one thread.
    for (var, value) in [("LIBCAMERA_LOG_NO_COLOR", "1"), ("LIBCAMERA_LOG_LEVELS", "*:ERROR")] {
        if std::env::var_os(var).is_none() {
            std::env::set_var(var, value);
        }
    }
    let cli = match Cli::try_parse() {
        Ok(cli) => cli,
        Err(e) if !e.use_stderr() || e.kind() == clap::error::ErrorKind::DisplayHelpOnMissingArgumentOrSubcommand => e.exit(),
        Err(e) => {
            err_line!("{}", usage_line(&e.render().to_string()));
            return ExitCode::from(2);
        }
    };
    // Before any file is made: SIGINT and SIGTERM remove what is unfinished (fsio::interrupt).
    if let Err(e) = fsio::install() {
        err_line!("error: cannot watch for interruptions: {e}");
        return ExitCode::FAILURE;
    }
    match run(cli) {
        Ok(()) => ExitCode::SUCCESS,
        // What a shell reports for a program SIGPIPE ended (128 + 13), as for `git log | head`:
        // not a success, since the command did not finish.
        Err(e) if e.is::<StdoutClosed>() => ExitCode::from(141),
        Err(e) => {
            // One line: error messages carry their context; newlines would split it.
            err_line!("error: {}", e.to_string().replace('\n', " "));
            ExitCode::from(if is_usage(&*e) { 2 } else { 1 })
        }
    }
}

/// Clap's account of a usage error in the one line every error gets: its paragraphs (the
/// error with its list, a tip) joined, the usage block left to `--help`, which it names.
fn usage_line(rendered: &str) -> String {
    let said: Vec<String> = rendered
        .split("\n\n")
        .filter(|p| !p.trim_start().starts_with("Usage:") && !p.trim_start().starts_with("For more information"))
        .map(|p| p.split_whitespace().collect::<Vec<_>>().join(" "))
        .filter(|p| !p.is_empty())
        .collect();
    format!("{} (--help says more)", said.join("; "))
}

/// Whether the command line alone is wrong (exit status 2, as for what clap refuses):
/// option values no session could make right, checked where the rest of the settings are.
fn is_usage(e: &(dyn std::error::Error + 'static)) -> bool {
    use aperture::ApertureError as A;
    use render::RenderError as R;
    let shape = |a: &A| matches!(a, A::Radius(_) | A::UnknownShape { .. });
    match e.downcast_ref::<R>() {
        Some(R::Stack(_) | R::StackWithPlanes | R::Planes(_) | R::OutputType { .. }) => true,
        Some(R::Aperture(a)) => shape(a),
        _ => e.downcast_ref::<A>().is_some_and(shape) || matches!(e.downcast_ref::<session::SessionError>(), Some(session::SessionError::FrameWidth(_))),
    }
}
