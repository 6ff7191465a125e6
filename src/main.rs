//! `aperture`, the command line: parses, calls the library, prints. Exit status 0 on
//! success, 2 on a usage error (clap), 1 on any other error, with one line `error: ...`.

use std::path::PathBuf;
use std::process::ExitCode;

use clap::{Parser, Subcommand};
use painted_aperture::geometry::ModelClass;
use painted_aperture::register::{self, ModelChoice, Preset, Region};
use painted_aperture::{bench, capture, demo, fsio, session};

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
        /// Model to fit; `auto` keeps the simplest the matches support (GRIC).
        #[arg(long, value_enum, default_value_t = ModelArg::Auto)]
        model: ModelArg,
        /// Speed against accuracy.
        #[arg(long, value_enum, default_value_t = PresetArg::Balanced)]
        preset: PresetArg,
        /// Seed of the random sampling (one seed, one answer).
        #[arg(long, default_value_t = 1)]
        seed: u64,
        /// Where to write the report.
        #[arg(long)]
        json: PathBuf,
    },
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
    },
    /// List the cameras libcamera sees.
    Cameras,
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
        Command::Demo { out, session } => {
            let session = session.unwrap_or_else(demo::bundled_session);
            let path = demo::render(&session, &out)?;
            println!("{}", path.display());
        }
        Command::Import { dir, out, detail, frame_width } => {
            let opts = session::ImportOptions { detail, frame_width: frame_width as usize };
            let s = session::import(&dir, &out, &opts, |_, _| {})?;
            let (w, h) = s.frame_size();
            let (dw, dh) = s.detail_size();
            println!("{}: detail {dw}x{dh}, {} frames of {w}x{h}", out.display(), s.len());
        }
        Command::Register { session, focus, model, preset, seed, json } => {
            let model = match model {
                ModelArg::Auto => ModelChoice::Auto,
                ModelArg::Translation => ModelChoice::Fixed(ModelClass::Translation),
                ModelArg::Similarity => ModelChoice::Fixed(ModelClass::Similarity),
                ModelArg::Affine => ModelChoice::Fixed(ModelClass::Affine),
                ModelArg::Homography => ModelChoice::Fixed(ModelClass::Homography),
            };
            let s = session::Session::load(&session)?;
            let report = register::register(&s, focus, &register::Settings::preset(to_preset(preset), model, seed), |_, _| {})?;
            let mut text = serde_json::to_string_pretty(&report)?;
            text.push('\n');
            fsio::write_atomic(&json, text.as_bytes()).map_err(|e| format!("{}: {e}", json.display()))?;
            let ok = report.frames.iter().filter(|f| f.status == "ok").count();
            println!("{}: {ok} of {} frames registered in {:.1} ms", json.display(), report.frames.len(), report.total_ms);
        }
        Command::Bench { quick, json, preset: presets, session, baseline, repeat } => {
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
                let text = serde_json::to_string_pretty(&results)? + "\n";
                fsio::write_atomic(&path, text.as_bytes()).map_err(|e| format!("{}: {e}", path.display()))?;
            }
        }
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
