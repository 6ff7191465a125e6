//! Host speed of the screen path at the device's sizes: one 640x480 camera frame drawn into
//! an 800x480 canvas by the viewfinder (vector kernels) and by its oracle, per format, and
//! the canvas presented to a 32 bpp and a 16 bpp in-memory framebuffer (fast path against
//! the oracle). `cargo bench --bench screen`; numbers go in BENCHMARKS.md. (Device-side cost
//! is counted under qemu-arm: `qemu/bench-screen`.)

use criterion::{criterion_group, criterion_main, Criterion, Throughput};
use painted_aperture::platform::screen::{convert, scalar, Canvas, FbLayout};
use painted_aperture::raster::{PixelFormat, Plane};
use painted_aperture::ui::{viewfinder, Color, Fit, Viewfinder};

const SCREEN: (usize, usize) = (800, 480);

fn texture(len: usize, from: usize) -> Vec<u8> {
    (0..len).map(|i| ((i + from).wrapping_mul(2654435761) >> 13) as u8).collect()
}

fn viewfinder(cr: &mut Criterion) {
    let (w, h) = (640, 480);
    for (name, format) in [("yuyv", PixelFormat::Yuyv), ("xrgb8888", PixelFormat::Xrgb8888), ("nv12", PixelFormat::Nv12), ("rgb888", PixelFormat::Rgb888)] {
        let stride = w * format.bytes_per_pixel();
        let mut buffers = vec![texture(stride * h, 0)];
        if format == PixelFormat::Nv12 {
            buffers.push(texture(stride * h / 2, 7));
        }
        let planes: Vec<Plane<'_>> = buffers.iter().map(|b| Plane { data: b, stride }).collect();
        let fit = Fit::screen(w, h, SCREEN.0, SCREEN.1);
        let mut canvas = Canvas::new(SCREEN.0, SCREEN.1);
        let mut vf = Viewfinder::new(fit);
        let mut g = cr.benchmark_group(format!("viewfinder {name} 640x480 -> 800x480"));
        g.sample_size(20);
        g.throughput(Throughput::Elements((SCREEN.0 * SCREEN.1) as u64));
        g.bench_function("lanes", |b| b.iter(|| vf.draw(&mut canvas, format, &planes, Color::BLACK).unwrap()));
        g.bench_function("scalar", |b| b.iter(|| viewfinder::scalar::draw(&mut canvas, &fit, format, &planes, Color::BLACK).unwrap()));
        g.finish();
    }
}

fn present(cr: &mut Criterion) {
    let canvas = Canvas::from_vec(SCREEN.0, SCREEN.1, texture(SCREEN.0 * SCREEN.1 * 4, 3)).unwrap();
    for (name, layout) in [("32 bpp XRGB8888", FbLayout::xrgb8888(SCREEN.0, SCREEN.1)), ("16 bpp RGB565", FbLayout::rgb565(SCREEN.0, SCREEN.1))] {
        let mut mem = vec![0u8; layout.stride() * SCREEN.1];
        let mut g = cr.benchmark_group(format!("present 800x480 {name}"));
        g.sample_size(20);
        g.throughput(Throughput::Elements((SCREEN.0 * SCREEN.1) as u64));
        g.bench_function("lanes", |b| b.iter(|| convert(&canvas, &layout, &mut mem, (0, 0))));
        g.bench_function("scalar", |b| b.iter(|| scalar::convert(&canvas, &layout, &mut mem, (0, 0))));
        g.finish();
    }
}

criterion_group!(benches, viewfinder, present);
criterion_main!(benches);
