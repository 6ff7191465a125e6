//! Host speed of the fixed-point kernels, vector-friendly path against the scalar oracle, at
//! the sizes the pipeline uses. `cargo bench --bench kernels`; numbers go in BENCHMARKS.md.
//! (Device-side cost is measured as ARM instruction counts under qemu-arm, not here.)

use criterion::{criterion_group, criterion_main, BenchmarkId, Criterion, Throughput};
use painted_aperture::kernels::{lanes, pyr_down_size, scalar, BriefPattern};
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

fn features(cr: &mut Criterion) {
    // Box sums of a frame-sized image, 200 features' worth of bit tests with a pseudo-random
    // pattern inside the 31x31 patch (the real one is private to `features`).
    let (w, h) = (640, 480);
    let sums: Vec<u16> = image(w, h, 2).chunks_exact(2).map(|p| u16::from_le_bytes([p[0], p[1]]) % 6376).collect();
    let off = |i: usize| ((i * 2654435761) >> 7) as isize % 31 - 15;
    let pairs: [[isize; 2]; 256] = std::array::from_fn(|i| [off(4 * i) * w as isize + off(4 * i + 1), off(4 * i + 2) * w as isize + off(4 * i + 3)]);
    let centres: Vec<usize> = (0..200).map(|i| (40 + i % 20 * 25) + (40 + i / 20 * 40) * w).collect();
    let mut g = cr.benchmark_group("brief_bits 200 features");
    g.throughput(Throughput::Elements(centres.len() as u64));
    let pattern = BriefPattern::new(pairs);
    g.bench_function("lanes", |b| b.iter(|| centres.iter().map(|&c| lanes::brief_bits(&sums, c, &pattern)[0]).fold(0, |a, d| a ^ d)));
    g.bench_function("scalar", |b| b.iter(|| centres.iter().map(|&c| scalar::brief_bits(&sums, c, &pairs)[0]).fold(0, |a, d| a ^ d)));
    g.finish();
    // One descriptor against 1000 (a large frame's features).
    let set: Vec<[u64; 4]> = (0..1000u64).map(|i| std::array::from_fn(|k| (i * 4 + k as u64).wrapping_mul(0x9E37_79B9_7F4A_7C15))).collect();
    let mut out = vec![0; set.len()];
    let mut g = cr.benchmark_group("hamming_many 1x1000");
    g.throughput(Throughput::Elements(set.len() as u64));
    g.bench_function("lanes", |b| b.iter(|| lanes::hamming_many(&set[7], &set, &mut out)));
    g.bench_function("scalar", |b| b.iter(|| scalar::hamming_many(&set[7], &set, &mut out)));
    g.finish();
}

fn search(cr: &mut Criterion) {
    // The featureless translation search's cross terms on Middlebury Art's level 2: a 24x24
    // template against 23x23 shifts, a row of shifts at once against a dot product a shift.
    let (t, f) = (image(24, 24, 1), image(46, 46, 1));
    let (tw, fw): (Vec<u16>, Vec<u16>) = (t.iter().map(|&v| v as u16).collect(), f.iter().map(|&v| v as u16).collect());
    let mut out = vec![0u32; 23];
    let mut g = cr.benchmark_group("search 24x24 template, 23x23 shifts");
    g.throughput(Throughput::Elements(23 * 23));
    g.bench_function("lanes::correlate", |b| {
        b.iter(|| (0..23).map(|dy| (0..24).map(|y| {
            lanes::correlate(&tw[y * 24..][..24], &fw[(y + dy) * 46..][..46], &mut out);
            out[0] as u64
        }).sum::<u64>()).sum::<u64>())
    });
    g.bench_function("scalar::correlate", |b| {
        b.iter(|| (0..23).map(|dy| (0..24).map(|y| {
            scalar::correlate(&tw[y * 24..][..24], &fw[(y + dy) * 46..][..46], &mut out);
            out[0] as u64
        }).sum::<u64>()).sum::<u64>())
    });
    g.bench_function("lanes::dot_u8 a shift", |b| {
        b.iter(|| (0..23 * 23).map(|s| (0..24).map(|y| lanes::dot_u8(&t[y * 24..][..24], &f[(y + s / 23) * 46 + s % 23..])).sum::<u64>()).sum::<u64>())
    });
    g.finish();
}

fn convert(cr: &mut Criterion) {
    // A 640x480 camera frame to RGB (the session) and to grey (registration).
    use painted_aperture::raster::format::{self, scalar as oracle};
    use painted_aperture::raster::{PixelFormat, Plane};
    let (w, h) = (640, 480);
    for (f, name) in [(PixelFormat::Yuyv, "YUYV"), (PixelFormat::Nv12, "NV12"), (PixelFormat::Xrgb8888, "XRGB8888")] {
        let data: Vec<(Vec<u8>, usize)> = match f {
            PixelFormat::Nv12 => vec![(image(w, h, 1), w), (image(w, h / 2, 1), w)],
            f => vec![(image(w, h, f.bytes_per_pixel()), w * f.bytes_per_pixel())],
        };
        let planes: Vec<Plane<'_>> = data.iter().map(|(d, s)| Plane { data: d, stride: *s }).collect();
        let mut g = cr.benchmark_group(format!("convert 640x480 {name}"));
        g.throughput(Throughput::Elements((w * h) as u64));
        g.bench_function("rgb lanes", |b| b.iter(|| format::to_rgb(f, w, h, &planes).unwrap()));
        g.bench_function("rgb scalar", |b| b.iter(|| oracle::to_rgb(f, w, h, &planes).unwrap()));
        g.bench_function("gray lanes", |b| b.iter(|| format::to_gray(f, w, h, &planes).unwrap()));
        g.bench_function("gray scalar", |b| b.iter(|| oracle::to_gray(f, w, h, &planes).unwrap()));
        g.finish();
    }
}

criterion_group!(benches, pyramid, resize, features, search, convert);
criterion_main!(benches);
