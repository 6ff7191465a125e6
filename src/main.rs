//! `aperture`, the command line: parses, calls the library, prints. Exit status 0 on
//! success, 2 on a usage error (clap), 1 on any other error, with one line `error: ...`.

use std::path::{Path, PathBuf};
use std::process::ExitCode;

use clap::{Parser, Subcommand};
use painted_aperture::geometry::ModelClass;
use painted_aperture::register::{self, ModelChoice, Preset, Region};
use indicatif::{ProgressBar, ProgressStyle};
use painted_aperture::raster::io as rio;
use painted_aperture::{aperture, bench, capture, compose, demo, fsio, render, session};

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
        /// Session to render instead of the bundled one.
        #[arg(long)]
        session: Option<PathBuf>,
        /// Focus region X,Y,W,H in detail pixels (default: a piece on the bundled session).
        #[arg(long)]
        focus: Option<Region>,
    },
    /// Make a session from a folder of images, in name order.
    Import {
        /// Folder of .png / .jpg images.
        dir: PathBuf,
        /// Session folder to create.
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
        /// Where to write the report.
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
        /// Where the rendered capture is cached (default: target/bench-session[-quick]).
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
    /// Write N images refocused from far to near instead (OUT-01, OUT-02, ...).
    #[arg(long, value_name = "N")]
    focus_stack: Option<usize>,
    /// Write the JSON report here.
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

/// `OUT-01.png`, `OUT-02.png`, ... for a focus stack.
fn stack_path(out: &Path, k: usize, n: usize) -> PathBuf {
    let stem = out.file_stem().unwrap_or_default().to_string_lossy();
    let ext = out.extension().unwrap_or_default().to_string_lossy();
    let digits = n.to_string().len().max(2);
    out.with_file_name(format!("{stem}-{:0digits$}.{ext}", k + 1))
}

fn write_json(path: &Path, value: &impl serde::Serialize) -> Result<(), Box<dyn std::error::Error>> {
    let text = serde_json::to_string_pretty(value)? + "\n";
    fsio::write_atomic(path, text.as_bytes()).map_err(|e| format!("{}: {e}", path.display()))?;
    Ok(())
}

fn render_cmd(a: RenderArgs) -> Result<(), Box<dyn std::error::Error>> {
    // Check every output name and the shape before the long part; write nothing on error.
    for p in [Some(&a.out), a.blend_out.as_ref(), a.matte_out.as_ref()].into_iter().flatten() {
        rio::format_of(p)?;
    }
    let settings = render::RenderSettings {
        focus: a.focus,
        planes: a.plane,
        aperture: aperture::Aperture { radius: a.aperture, shape: aperture::Shape::parse(&a.bokeh)? },
        matte: compose::Matte { kind: match a.matte { MatteArg::Seed => compose::MatteKind::Seed, MatteArg::Stack => compose::MatteKind::Stack }, ..Default::default() },
        register: a.fit.settings(),
        focus_stack: a.focus_stack,
    };
    let s = session::Session::load(&a.session)?;
    let bar = if a.quiet { ProgressBar::hidden() } else { ProgressBar::new(0) };
    bar.set_style(ProgressStyle::with_template("{msg:>9} [{bar:40}] {pos}/{len}").expect("template is valid").progress_chars("=> "));
    let out = render::render(&s, &settings, &mut |stage, done, total| {
        bar.set_message(stage.to_string());
        bar.set_length(total as u64);
        bar.set_position(done as u64);
    })?;
    bar.finish_and_clear();
    let n = out.images.len();
    for (k, img) in out.images.iter().enumerate() {
        let path = if a.focus_stack.is_some() { stack_path(&a.out, k, n) } else { a.out.clone() };
        rio::save(img, &path)?;
        println!("{}", path.display());
    }
    if let Some(p) = &a.blend_out {
        rio::save(&out.enlarged_blend(), p)?;
    }
    if let Some(p) = &a.matte_out {
        rio::save(&out.matte, p)?;
    }
    if let Some(p) = &a.report {
        write_json(p, &out.report)?;
    }
    let r = &out.report;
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
        Command::Demo { out, session, focus } => {
            let session = session.unwrap_or_else(demo::bundled_session);
            let path = demo::render(&session, focus.unwrap_or(demo::FOCUS), &out)?;
            println!("{}", path.display());
        }
        Command::Import { dir, out, detail, frame_width } => {
            let opts = session::ImportOptions { detail, frame_width: frame_width as usize };
            let s = session::import(&dir, &out, &opts, |_, _| {})?;
            let (w, h) = s.frame_size();
            let (dw, dh) = s.detail_size();
            println!("{}: detail {dw}x{dh}, {} frames of {w}x{h}", out.display(), s.len());
        }
        Command::Register { session, focus, fit, json } => {
            let s = session::Session::load(&session)?;
            let report = register::register(&s, focus, &fit.settings(), |_, _| {})?;
            write_json(&json, &report)?;
            let ok = report.frames.iter().filter(|f| f.status == "ok").count();
            println!("{}: {ok} of {} frames registered in {:.1} ms", json.display(), report.frames.len(), report.total_ms);
        }
        Command::Bench { quick, json, session, repeat, render: true, warp_passes, .. } => {
            let scene = render::bench::scene(quick);
            let dir = session.unwrap_or_else(|| PathBuf::from(if quick { "target/bench-render-quick" } else { "target/bench-render" }));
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
            let dir = session.unwrap_or_else(|| PathBuf::from(if quick { "target/bench-session-quick" } else { "target/bench-session" }));
            let s = bench::session(&scene, &dir)?;
            let results = bench::run(&scene, &s, &presets, repeat.unwrap_or(if quick { 3 } else { 7 }), !baseline)?;
            let (fw, fh) = s.frame_size();
            println!("registration, {} frames of {fw}x{fh}, focus {:?}", s.len(), bench::focus(&scene));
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
    match run(Cli::parse()) {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            // One line: error messages carry their context; newlines would split it.
            eprintln!("error: {}", e.to_string().replace('\n', " "));
            ExitCode::FAILURE
        }
    }
}
