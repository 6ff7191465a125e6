//! The viewfinder frame loop for instruction counts (`qemu/bench-screen`): draws FRAMES
//! camera frames with the SPOTS overlay at 800x480 and, with PRESENT, presents each to an
//! in-memory framebuffer of 32 bpp (XRGB8888, the row-copy path) or 16 bpp (RGB565).
//! Runs that differ only in FRAMES or PRESENT subtract to one frame's cost.
//!
//! Usage: screen_bench FORMAT FRAMES [none|32|16] [WxH]
//!   FORMAT  yuyv | nv12 | rgb888 | bgr888 | xrgb8888   (the camera's pixel format)
//!   WxH     the frame size (default 640x480; the screen is 800x480)

use std::process::ExitCode;

use painted_aperture::platform::screen::{Canvas, FbInfo, Field, Fields, MemoryFb, MemoryFramebuffer, Screen};
use painted_aperture::raster::{PixelFormat, Plane};
use painted_aperture::ui::{self, Angle, Color, Fit, Paint, Rect, Viewfinder};

const SCREEN: (usize, usize) = (800, 480);

/// The SPOTS overlay the capture screen draws: two rings of 6 and 12 spots of radius 18 (the
/// first `taken` filled, the rest outlined), the finger marker, a counter and a DONE button.
fn spots_overlay(canvas: &mut Canvas, taken: usize, finger: (i32, i32)) {
    let (cx, cy) = (SCREEN.0 as i32 / 2, SCREEN.1 as i32 / 2);
    let mut k = 0;
    for (ring, n) in [(100, 6u32), (200, 12)] {
        for i in 0..n {
            let (ux, uy) = ui::draw::unit_vector(Angle::turns(i, n));
            let (x, y) = (cx + ((ux * ring) >> 16) as i32, cy + ((uy * ring) >> 16) as i32);
            if k < taken {
                ui::disc(canvas, x, y, 18, Color::GREEN);
            } else {
                ui::ring(canvas, x, y, 18, 3, Color::WHITE);
            }
            k += 1;
        }
    }
    ui::disc(canvas, finger.0, finger.1, 26, Paint::Blend(Color::YELLOW, 96));
    ui::ring(canvas, finger.0, finger.1, 30, 4, Color::YELLOW);
    ui::text(canvas, 12, 12, &format!("{taken}/18"), 3, Color::WHITE);
    let button = Rect::new(SCREEN.0 as i32 - 150, SCREEN.1 as i32 - 70, 140, 60);
    ui::fill_rect(canvas, button, Paint::Blend(Color::BLACK, 128));
    ui::rect_outline(canvas, button, 2, Color::WHITE);
    ui::text(canvas, button.x + 29, button.y + 20, "DONE", 3, Color::WHITE);
}

fn run(args: &[String]) -> Result<(), String> {
    let [format, frames, rest @ ..] = args else { return Err("usage: screen_bench FORMAT FRAMES [none|32|16] [WxH]".into()) };
    let format = match format.as_str() {
        "yuyv" => PixelFormat::Yuyv,
        "nv12" => PixelFormat::Nv12,
        "rgb888" => PixelFormat::Rgb888,
        "bgr888" => PixelFormat::Bgr888,
        "xrgb8888" => PixelFormat::Xrgb8888,
        f => return Err(format!("unknown format {f:?}")),
    };
    let frames: usize = frames.parse().map_err(|_| format!("bad frame count {frames:?}"))?;
    let present = rest.first().map_or("none", |s| s.as_str());
    let (w, h) = match rest.get(1) {
        Some(s) => s.split_once('x').and_then(|(w, h)| Some((w.parse().ok()?, h.parse().ok()?))).ok_or(format!("bad size {s:?}"))?,
        None => (640usize, 480usize),
    };
    // A frame of texture, rows padded as cameras pad them (to 64 bytes).
    let stride = (w * format.bytes_per_pixel()).next_multiple_of(64);
    let texture = |i: usize| (i.wrapping_mul(2654435761) >> 13) as u8;
    let mut buffers = vec![(0..stride * h).map(texture).collect::<Vec<u8>>()];
    if format == PixelFormat::Nv12 {
        buffers.push((0..stride * h / 2).map(|i| texture(i + 7)).collect());
    }
    let planes: Vec<Plane<'_>> = buffers.iter().map(|b| Plane { data: b, stride }).collect();
    let fb = |bpp: u32, fields: Fields| {
        let line = SCREEN.0 as u32 * bpp / 8;
        let mut info = FbInfo::packed(SCREEN.0 as u32, SCREEN.1 as u32, line, bpp, fields);
        (info.yres_virtual, info.smem_len) = (2 * SCREEN.1 as u32, 2 * SCREEN.1 as u32 * line);
        MemoryFramebuffer::new(MemoryFb::new(info)).map_err(|e| e.to_string())
    };
    let f = |o, l| Field::new(o, l);
    let mut screen = match present {
        "none" | "32" => fb(32, Fields { red: f(16, 8), green: f(8, 8), blue: f(0, 8), transp: f(0, 0) })?,
        "16" => fb(16, Fields { red: f(11, 5), green: f(5, 6), blue: f(0, 5), transp: f(0, 0) })?,
        p => return Err(format!("unknown present mode {p:?}")),
    };
    let mut vf = Viewfinder::new(Fit::screen(w, h, SCREEN.0, SCREEN.1));
    for i in 0..frames {
        let canvas = screen.canvas();
        vf.draw(canvas, format, &planes, Color::BLACK).map_err(|e| e.to_string())?;
        spots_overlay(canvas, i % 18, (300 + 7 * i as i32 % 200, 200 + 3 * i as i32 % 80));
        if present != "none" {
            screen.present().map_err(|e| e.to_string())?;
        }
    }
    // Keep the work observable so nothing is optimised away.
    println!("{}", screen.canvas().as_slice().iter().step_by(4099).map(|&b| b as u64).sum::<u64>());
    Ok(())
}

fn main() -> ExitCode {
    let args: Vec<String> = std::env::args().skip(1).collect();
    match run(&args) {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("error: {e}");
            ExitCode::from(2)
        }
    }
}
