//! `aperture`, the command line: parses, calls the library, prints. Exit status 0 on
//! success, 2 on a usage error (clap), 1 on any other error, with one line `error: ...`.

use std::path::{Path, PathBuf};
use std::process::ExitCode;

use clap::{Parser, Subcommand};
use indicatif::{ProgressBar, ProgressStyle};
use painted_aperture::fsio::{self, PathUse};
use painted_aperture::geometry::ModelClass;
use painted_aperture::register::{self, ModelChoice, Preset, Region};
use painted_aperture::session::{ImportEvent, Session};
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
    /// Make a session from a folder of images, in name order.
    Import {
        /// Folder of images (.png, .jpg, .webp, .tif, .bmp).
        dir: PathBuf,
        /// Session folder to create (new, or an empty folder).
        #[arg(long)]
        out: PathBuf,
        /// The detail image (a path, or a file name in DIR). Default: the first image.
        #[arg(long)]
        detail: Option<PathBuf>,
        /// Scale frames wider than this down to it (never enlarged).
        #[arg(long, default_value_t = 640, value_parser = clap::value_parser!(u32).range(1..))]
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
    /// Registration speed and accuracy per preset on a synthetic capture with exact truth.
    Bench {
        /// Fewer frames and repeats.
        #[arg(long)]
        quick: bool,
        /// Write the results as JSON too.
        #[arg(long)]
        json: Option<PathBuf>,
        /// Presets to run (default: all).
        #[arg(long, value_enum)]
        preset: Vec<PresetArg>,
        /// Where the rendered capture is cached (default: painted-aperture/bench-session[-quick]
        /// in the user's cache folder).
        #[arg(long)]
        session: Option<PathBuf>,
        /// Decode frames and prepare the reference, but register nothing (the baseline of an
        /// instruction count).
        #[arg(long)]
        baseline: bool,
        /// Runs per preset (the median is reported; default 3 with --quick, else 7).
        #[arg(long)]
        repeat: Option<usize>,
        /// Benchmark rendering instead: warp + blend 640x480 frames, compose to 2592x1968.
        #[arg(long)]
        render: bool,
        /// With --render: only warp, N passes over the frames (an instruction-count probe).
        #[arg(long, value_name = "N", requires = "render")]
        warp_passes: Option<usize>,
    },
    /// List the cameras libcamera sees.
    Cameras,
}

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
    /// Aperture shape: disc, hexagon, star, or a mask image (.png/.jpg, white is open).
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
    /// Render a session whose capture or import stopped before the end.
    #[arg(long)]
    allow_incomplete: bool,
    /// Write the JSON report here (`-`: standard output), even when the render fails.
    #[arg(long)]
    report: Option<PathBuf>,
    /// Write the blend alone (upsampled to the detail size) here.
    #[arg(long)]
    blend_out: Option<PathBuf>,
    /// Write the matte (white: in focus) here.
    #[arg(long)]
    matte_out: Option<PathBuf>,
    /// No progress bar.
    #[arg(long)]
    quiet: bool,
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

fn write_json(path: &Path, value: &impl serde::Serialize) -> Result<(), Box<dyn std::error::Error>> {
    Ok(fsio::write_json(path, value)?)
}

/// Opens a session for a command: an incomplete one only with `allow_incomplete`, and then
/// with its warning line.
fn open_session(dir: &Path, allow_incomplete: bool) -> Result<Session, Box<dyn std::error::Error>> {
    let s = Session::open(dir, allow_incomplete)?;
    if let Some(w) = s.incomplete_warning() {
        eprintln!("warning: {w}");
    }
    Ok(s)
}

/// One line on standard error, or on standard output when that is not taken by a JSON
/// output (`-`).
fn say(stdout_is_json: bool, line: &str) {
    if stdout_is_json { eprintln!("{line}") } else { println!("{line}") }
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
    };
    // The numbers first (the mask is read only once they are right), then the mask.
    settings.check(s.detail_size(), s.frame_size())?;
    settings.aperture.shape = aperture::Shape::parse(&a.bokeh)?;
    let outputs = render::Outputs { image: a.out, blend: a.blend_out, matte: a.matte_out, report: a.report };
    let json_on_stdout = outputs.report.as_deref() == Some(Path::new("-"));
    let inputs: Vec<PathUse> = mask.into_iter().map(|m| PathUse::read("the --bokeh mask", m)).collect();
    let bar = if a.quiet { ProgressBar::hidden() } else { ProgressBar::new(0) };
    bar.set_style(ProgressStyle::with_template("{msg:>9} [{bar:40}] {pos}/{len}").expect("template is valid").progress_chars("=> "));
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
        &mut |path| bar.suspend(|| say(json_on_stdout, &path.display().to_string())),
    );
    bar.finish_and_clear();
    let r = report?;
    let ok = r.frames.len() - r.left_out.len();
    eprintln!("{ok} of {} frames registered, {} in the aperture, {:.0} ms", r.frames.len(), r.aperture.used, r.timings_ms.total);
    Ok(())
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
            println!("{}", path.display());
        }
        Command::Import { dir, out, detail, frame_width } => {
            let opts = session::ImportOptions { detail, frame_width: frame_width as usize };
            let s = session::import(&dir, &out, &opts, |event| match event {
                ImportEvent::Skipped { path, reason } => eprintln!("skipped {}: {reason}", path.display()),
                ImportEvent::Warning(w) => eprintln!("warning: {w}"),
                ImportEvent::Frame { .. } => {}
            })?;
            let (w, h) = s.frame_size();
            let (dw, dh) = s.detail_size();
            println!("{}: detail {dw}x{dh}, {} frames of {w}x{h}", out.display(), s.len());
        }
        Command::Register { session, focus, fit, json } => {
            let s = open_session(&session, true)?;
            focus.check("focus region", s.detail_size(), s.frame_size())?;
            let mut uses = s.paths();
            uses.push(PathUse::write("--json", &json));
            fsio::check_paths(&uses)?;
            let report = register::register(&s, focus, &fit.settings(), |_, _| {})?;
            write_json(&json, &report)?;
            let ok = report.frames.iter().filter(|f| f.status == "ok").count();
            say(json == Path::new("-"), &format!("{}: {ok} of {} frames registered in {:.1} ms", json.display(), report.frames.len(), report.total_ms));
            register::check_registered(&report.frames, focus)?;
        }
        Command::Bench { quick, json, session, repeat, render: true, warp_passes, .. } => {
            let scene = render::bench::scene(quick);
            let dir = session.unwrap_or_else(|| bench::default_cache(if quick { "bench-render-quick" } else { "bench-render" }));
            let (s, made) = render::bench::session(&scene, &dir)?;
            let r = render::bench::run(&scene, &s, repeat.unwrap_or(if quick { 3 } else { 7 }), warp_passes)?;
            if warp_passes.is_none() {
                let (fw, fh) = s.frame_size();
                let (dw, dh) = render::bench::DETAIL;
                println!("render, {} frames of {fw}x{fh} composed to {dw}x{dh}", r.frames);
                println!("warp + blend {:.1} ms ({:.2} ms/frame), compose {:.1} ms, total {:.1} ms", r.warp_ms, r.warp_ms_per_frame, r.compose_ms, r.total_ms);
                match r.peak_rss_mb {
                    Some(mb) => println!("peak RSS of a full render {mb:.1} MB{}", if made { " (includes making the session: run again)" } else { "" }),
                    None => println!("peak RSS: /proc/self/status not available"),
                }
            }
            if let Some(path) = json {
                write_json(&path, &r)?;
            }
        }
        Command::Bench { quick, json, preset: presets, session, baseline, repeat, .. } => {
            let presets: Vec<Preset> = if presets.is_empty() { vec![Preset::Fast, Preset::Balanced, Preset::Accurate] } else { presets.into_iter().map(to_preset).collect() };
            let scene = bench::scene(quick);
            let dir = session.unwrap_or_else(|| bench::default_cache(if quick { "bench-session-quick" } else { "bench-session" }));
            let s = bench::session(&scene, &dir)?;
            let results = bench::run(&scene, &s, &presets, repeat.unwrap_or(if quick { 3 } else { 7 }), !baseline)?;
            let (fw, fh) = s.frame_size();
            println!("registration, {} frames of {fw}x{fh}, focus {} (capture cached in {})", s.len(), bench::focus(&scene), dir.display());
            println!("{:<10} {:>10} {:>12} {:>14} {:>13}", "preset", "registered", "ms/frame", "median err px", "worst err px");
            for r in &results {
                println!("{:<10} {:>7}/{:<2} {:>12.3} {:>14.4} {:>13.4}", r.preset, r.registered, r.frames, r.ms_per_frame, r.median_error_px, r.worst_error_px);
            }
            if let Some(path) = json {
                write_json(&path, &results)?;
            }
        }
        Command::Render(a) => render_cmd(a)?,
        Command::Cameras => {
            let cams = capture::list_cameras()?;
            println!("{} camera(s)", cams.len());
            for (i, c) in cams.iter().enumerate() {
                println!("{i}: {}", c.id);
            }
        }
    }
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
    let cli = Cli::parse();
    // Before any file is made: SIGINT and SIGTERM remove what is unfinished (fsio::interrupt).
    if let Err(e) = fsio::install() {
        eprintln!("error: cannot watch for interruptions: {e}");
        return ExitCode::FAILURE;
    }
    match run(cli) {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            // One line: error messages carry their context; newlines would split it.
            eprintln!("error: {}", e.to_string().replace('\n', " "));
            ExitCode::FAILURE
        }
    }
}
