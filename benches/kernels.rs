//! Host speed of the fixed-point kernels, vector-friendly path against the scalar oracle, at
//! the sizes the pipeline uses. `cargo bench --bench kernels`; numbers go in BENCHMARKS.md.
//! (Device-side cost is measured as ARM instruction counts under qemu-arm, not here.)

use criterion::{criterion_group, criterion_main, BenchmarkId, Criterion, Throughput};
use painted_aperture::kernels::{lanes, pyr_down_size, scalar};
use painted_aperture::raster::resize::taps;
use painted_aperture::raster::Filter;

/// Deterministic texture (no RNG needed for timing).
fn image(w: usize, h: usize, c: usize) -> Vec<u8> {
    (0..w * h * c).map(|i| ((i * 2654435761) >> 13) as u8).collect()
}

fn pyramid(cr: &mut Criterion) {
    let mut g = cr.benchmark_group("pyr_down 640x480 grey");
    let (w, h) = (640, 480);
    let src = image(w, h, 1);
    let (ow, oh) = pyr_down_size(w, h);
    let mut dst = vec![0; ow * oh];
    g.throughput(Throughput::Elements((w * h) as u64));
    g.bench_function("lanes", |b| b.iter(|| lanes::pyr_down(&src, w, h, 1, &mut dst)));
    g.bench_function("scalar", |b| b.iter(|| scalar::pyr_down(&src, w, h, 1, &mut dst)));
    g.finish();
}

fn resize(cr: &mut Criterion) {
    // Import (detail-sized view to a frame) and compose (frame-sized blend to the detail).
    let cases = [("area 1400x800->350x200 rgb", Filter::Area, (1400, 800), (350, 200)), ("bilinear 640x480->2592x1968 rgb", Filter::Bilinear, (640, 480), (2592, 1968)), ("bicubic 640x480->2592x1968 rgb", Filter::Bicubic, (640, 480), (2592, 1968))];
    for (name, filter, (sw, sh), (ow, oh)) in cases {
        let mut g = cr.benchmark_group(name);
        g.sample_size(20);
        let src = image(sw, sh, 3);
        let (xt, yt) = (taps(filter, sw, ow), taps(filter, sh, oh));
        let mut dst = vec![0; ow * oh * 3];
        g.throughput(Throughput::Elements((ow * oh) as u64));
        g.bench_function(BenchmarkId::from_parameter("lanes"), |b| b.iter(|| lanes::resample(&src, &xt, &yt, 3, &mut dst)));
        g.bench_function(BenchmarkId::from_parameter("scalar"), |b| b.iter(|| scalar::resample(&src, &xt, &yt, 3, &mut dst)));
        g.finish();
    }
}

criterion_group!(benches, pyramid, resize);
criterion_main!(benches);
