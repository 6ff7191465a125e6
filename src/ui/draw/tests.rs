//! Each shape against its per-pixel definition, and small cases pinned pixel by pixel.

use proptest::prelude::*;

use super::*;

const W: Color = Color::WHITE;

/// The canvas as '#' (any channel set) and '.' rows.
fn picture(c: &Canvas) -> Vec<String> {
    (0..c.height()).map(|y| c.row(y).chunks_exact(4).map(|p| if p[..3] != [0, 0, 0] { '#' } else { '.' }).collect()).collect()
}

/// The set of painted pixels as a bitmap.
fn painted(c: &Canvas) -> Vec<bool> {
    c.as_slice().chunks_exact(4).map(|p| p[..3] != [0, 0, 0]).collect()
}

fn in_disc(dx: i64, dy: i64, r: i64) -> bool {
    dx * dx + dy * dy <= r * r + r
}

#[test]
fn mix_is_rounded_division() {
    for t in 0..=255 * 255u32 {
        let exact = (2 * t + 255) / 510; // round(t / 255); never a tie (255 is odd)
        let got = ((t + 128 + ((t + 128) >> 8)) >> 8) as u8;
        assert_eq!(got as u32, exact, "t = {t}");
    }
    assert_eq!(mix(200, 100, 0), 100);
    assert_eq!(mix(200, 100, 255), 200);
    assert_eq!(mix(255, 0, 128), 128);
}

#[test]
fn blends_are_mix_on_each_channel() {
    let bytes: Vec<u8> = (0..4096u32).map(|i| (i.wrapping_mul(2654435761) >> 9) as u8).collect();
    for alpha in [0u8, 1, 77, 128, 254, 255] {
        for c in [Color::rgb(0, 0, 0), Color::rgb(255, 255, 255), Color::rgb(13, 200, 99)] {
            let mut got = bytes.clone();
            blend_pixels(&mut got, c, alpha);
            for (p, q) in bytes.chunks_exact(4).zip(got.chunks_exact(4)) {
                assert_eq!(q, [mix(c.b, p[0], alpha), mix(c.g, p[1], alpha), mix(c.r, p[2], alpha), 255], "alpha {alpha} {c:?}");
            }
        }
    }
}

#[test]
fn rectangles_clip() {
    let mut c = Canvas::new(5, 4);
    fill_rect(&mut c, Rect::new(-1, 2, 3, 9), W);
    rect_outline(&mut c, Rect::new(2, 0, 3, 3), 1, W);
    assert_eq!(picture(&c), ["..###", "..#.#", "#####", "##..."]);
    // Outline bands that meet fill the rectangle; blends touch each pixel once.
    let mut c = Canvas::new(4, 4);
    rect_outline(&mut c, Rect::new(0, 0, 4, 4), 1, Paint::Blend(W, 128));
    assert!(c.as_slice().chunks_exact(4).enumerate().all(|(i, p)| p[0] == if [5, 6, 9, 10].contains(&i) { 0 } else { 128 }));
    rect_outline(&mut c, Rect::new(0, 0, 4, 4), 2, W);
    assert!(painted(&c).iter().all(|&p| p));
    fill_rect(&mut c, Rect::new(10, 10, 5, 5), Color::BLACK); // off the canvas: nothing
    assert!(painted(&c).iter().all(|&p| p));
}

#[test]
fn small_discs_and_rings() {
    let mut c = Canvas::new(7, 7);
    disc(&mut c, 3, 3, 0, W);
    assert_eq!(painted(&c).iter().filter(|&&p| p).count(), 1);
    disc(&mut c, 3, 3, 2, W);
    assert_eq!(picture(&c), [".......", "..###..", ".#####.", ".#####.", ".#####.", "..###..", "......."]);
    let mut c = Canvas::new(7, 7);
    ring(&mut c, 3, 3, 3, 1, W);
    assert_eq!(picture(&c), ["..###..", ".#...#.", "#.....#", "#.....#", "#.....#", ".#...#.", "..###.."]);
    let mut c = Canvas::new(7, 7);
    ring(&mut c, 3, 3, 2, 5, W); // wider than the radius: the disc
    assert_eq!(painted(&c).iter().filter(|&&p| p).count(), 21);
}

#[test]
fn unit_vectors() {
    assert_eq!(unit_vector(Angle(0)), (65536, 0));
    assert_eq!(unit_vector(Angle::degrees(90)), (0, 65536));
    assert_eq!(unit_vector(Angle::degrees(180)), (-65536, 0));
    assert_eq!(unit_vector(Angle::degrees(-90)), (0, -65536));
    assert_eq!(unit_vector(Angle::degrees(45)), (46341, 46341));
    // Within one Q16 unit of the float value everywhere (a stated tolerance: the reference is libm).
    for a in (0..Angle::TURN).step_by(7) {
        let (c, s) = unit_vector(Angle(a));
        let t = a as f64 / Angle::TURN as f64 * std::f64::consts::TAU;
        assert!((c as f64 - t.cos() * 65536.0).abs() <= 1.0 && (s as f64 - t.sin() * 65536.0).abs() <= 1.0, "{a}: {c} {s}");
    }
    assert_eq!(Angle::degrees(90), Angle(16384));
    assert_eq!(Angle::degrees(-90), Angle(49152));
    assert_eq!(Angle::degrees(720), Angle(0));
    assert_eq!(Angle::turns(1, 3), Angle(21845));
    assert_eq!(Angle::turns(3, 3), Angle(65536));
}

#[test]
fn quarter_sector_by_hand() {
    // [0, 90 degrees): the ray to the right is in, the ray down is out, the centre is out.
    let mut c = Canvas::new(5, 5);
    sector(&mut c, 2, 2, 0, 2, Angle(0), Angle::degrees(90), W);
    assert_eq!(picture(&c), [".....", ".....", "...##", "...##", "...#."]);
}

#[test]
fn sectors_tile_the_annulus() {
    // Sectors of a turn split n ways (some over half a turn) cover every pixel once.
    for (n, start) in [(1, 0), (2, 5000), (3, 0), (16, 123), (7, 40000)] {
        let mut count = vec![0u8; 61 * 61];
        let mut pieces: Vec<(Angle, Angle)> = (0..n).map(|k| (Angle(Angle::turns(k, n).0 + start), Angle(Angle::turns(k + 1, n).0 - Angle::turns(k, n).0))).collect();
        if n == 2 {
            pieces = vec![(Angle(start), Angle(40000)), (Angle(start + 40000), Angle(Angle::TURN - 40000))];
        }
        for (s, sweep) in pieces {
            let mut c = Canvas::new(61, 61);
            sector(&mut c, 30, 30, 11, 29, s, sweep, W);
            for (n, p) in count.iter_mut().zip(painted(&c)) {
                *n += p as u8;
            }
        }
        for (i, &k) in count.iter().enumerate() {
            let (dx, dy) = ((i % 61) as i64 - 30, (i / 61) as i64 - 30);
            let want = in_disc(dx, dy, 29) && !in_disc(dx, dy, 11);
            assert_eq!(k, want as u8, "n {n}: pixel ({dx}, {dy}) painted {k} times");
        }
    }
}

proptest! {
    #[test]
    fn discs_rings_and_sectors_match_their_definitions(cx in -10i32..40, cy in -10i32..30, r in 0u32..25, width in 1u32..30, start in 0u32..65536, sweep in 1u32..65536) {
        let (w, h) = (33, 21);
        let (mut d, mut g, mut s) = (Canvas::new(w, h), Canvas::new(w, h), Canvas::new(w, h));
        disc(&mut d, cx, cy, r, W);
        ring(&mut g, cx, cy, r, width, W);
        let r_in = r.saturating_sub(width);
        sector(&mut s, cx, cy, r_in, r, Angle(start), Angle(sweep), W);
        let (ri, rr) = (r_in as i64, r as i64);
        let (pd, pg, ps) = (painted(&d), painted(&g), painted(&s));
        for y in 0..h {
            for x in 0..w {
                let (dx, dy) = (x as i64 - cx as i64, y as i64 - cy as i64);
                let i = y * w + x;
                prop_assert_eq!(pd[i], in_disc(dx, dy, rr), "disc at ({}, {})", x, y);
                let hole = rr >= width as i64 && in_disc(dx, dy, rr - width as i64);
                prop_assert_eq!(pg[i], in_disc(dx, dy, rr) && !hole, "ring at ({}, {})", x, y);
                // The angle test against the float angle, away from the edges (a degree: the
                // Q16 edge vectors are within 1/65536 of the true ones).
                let on = ps[i];
                let annulus = in_disc(dx, dy, rr) && !in_disc(dx, dy, ri);
                if !annulus { prop_assert!(!on); continue; }
                let a = ((dy as f64).atan2(dx as f64) / std::f64::consts::TAU * 65536.0).rem_euclid(65536.0);
                let from_start = (a - start as f64).rem_euclid(65536.0);
                let margin = 65536.0 / 360.0;
                if from_start < sweep as f64 - margin && from_start > margin { prop_assert!(on, "sector misses ({}, {})", x, y); }
                if from_start > sweep as f64 + margin && from_start < 65536.0 - margin { prop_assert!(!on, "sector paints ({}, {})", x, y); }
            }
        }
    }
}
