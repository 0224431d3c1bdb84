//! The matcher written out directly from its definition: every score summed over its window
//! in f64, every search done separately. O(W·H·D·window); for tests and small images only.
//! It follows the same rules as [`crate::matcher::match_pair`] (valid windows, first maximum
//! wins, second best at least 2 disparities away, peak at the end of the range rejected when
//! refining), so the two must agree pixel for pixel up to rounding.

use phyllo_image::GrayF32;

use crate::error::Result;
use crate::matcher::{Criterion, Disparity, MatchParams};

fn window_score(l: &GrayF32, r: &GrayF32, x: usize, y: usize, d: i64, p: &MatchParams) -> f64 {
    let (n, m) = (p.window.half_width() as i64, p.window.half_height() as i64);
    let (mut slr, mut sl, mut sr, mut sll, mut srr, mut sad) = (0.0f64, 0.0, 0.0, 0.0, 0.0, 0.0);
    for j in -m..=m {
        for i in -n..=n {
            let a = f64::from(l[((x as i64 + i) as usize, (y as i64 + j) as usize)]);
            let b = f64::from(r[((x as i64 + i - d) as usize, (y as i64 + j) as usize)]);
            slr += a * b;
            sl += a;
            sr += b;
            sll += a * a;
            srr += b * b;
            sad += (a - b).abs();
        }
    }
    let area = p.window.area() as f64;
    let inv = |v: f64| if v > 1e-6 * area { 1.0 / v.sqrt() } else { 0.0 };
    match p.criterion {
        Criterion::C2 => slr * inv(sll) * inv(srr),
        Criterion::Zncc => {
            (slr - sl * sr / area) * inv(sll - sl * sl / area) * inv(srr - sr * sr / area)
        }
        Criterion::Sad => -sad,
    }
}

/// Matches by the definition (see the module docs).
pub fn match_pair(left: &GrayF32, right: &GrayF32, p: &MatchParams) -> Result<Disparity> {
    let (w, h) = left.size();
    p.validate(w, h)?;
    if p.truncate_border_windows && p.criterion == Criterion::C2 {
        let (px, py) = (0, p.window.half_height());
        let inner = MatchParams {
            truncate_border_windows: false,
            ..*p
        };
        let d = interior(
            &crate::matcher::zero_pad(left, px, py),
            &crate::matcher::zero_pad(right, px, py),
            &inner,
        )?;
        return Ok(crate::matcher::crop(d, px, py, w, h));
    }
    interior(left, right, p)
}

fn interior(left: &GrayF32, right: &GrayF32, p: &MatchParams) -> Result<Disparity> {
    let (w, h) = left.size();
    let (n, m) = (p.window.half_width(), p.window.half_height());
    let (dmin, dmax) = (
        i64::from(p.disparities.min_px),
        i64::from(p.disparities.max_px),
    );
    let range = |x: usize| {
        let hi = (x as i64 - n as i64).min(dmax);
        let lo = (x as i64 - (w - 1 - n) as i64).max(dmin);
        (lo, hi)
    };
    let mut disparity = GrayF32::new(w, h, f32::NAN);
    let mut peak = GrayF32::new(w, h, f32::NAN);
    let mut peak_ratio = GrayF32::new(w, h, f32::NAN);
    for y in m..h - m {
        let scores: Vec<Vec<(i64, f64)>> = (0..w)
            .map(|x| {
                if x < n || x >= w - n {
                    return Vec::new();
                }
                let (lo, hi) = range(x);
                (lo..=hi)
                    .map(|d| (d, window_score(left, right, x, y, d, p)))
                    .collect()
            })
            .collect();
        // Right to left: for right pixel xr, the best over left pixels x = xr + d.
        let right_best = |xr: i64| {
            let mut best: Option<(i64, f64)> = None;
            for d in dmin..=dmax {
                let x = xr + d;
                if x < 0 || x >= w as i64 {
                    continue;
                }
                if let Some(&(_, v)) = scores[x as usize].iter().find(|(dd, _)| *dd == d)
                    && best.is_none_or(|b| v > b.1)
                {
                    best = Some((d, v));
                }
            }
            best.map(|b| b.0)
        };
        for x in n..w - n {
            let sc = &scores[x];
            if sc.is_empty() {
                continue;
            }
            let (mut bi, mut best) = (0, f64::NEG_INFINITY);
            for (k, &(_, v)) in sc.iter().enumerate() {
                if v > best {
                    best = v;
                    bi = k;
                }
            }
            let second = sc
                .iter()
                .enumerate()
                .filter(|(k, _)| k.abs_diff(bi) >= 2)
                .map(|(_, &(_, v))| v)
                .fold(f64::NEG_INFINITY, f64::max);
            peak[(x, y)] = best as f32;
            let ratio = if p.criterion == Criterion::Sad {
                if best < 0.0 {
                    second / best
                } else {
                    f64::INFINITY
                }
            } else {
                (1.0 - second) / (1.0 - best).max(1e-9)
            };
            peak_ratio[(x, y)] = if second.is_finite() {
                ratio as f32
            } else {
                f32::NAN
            };
            let d_int = sc[bi].0;
            if let Some(tol) = p.lr_tolerance_px {
                match right_best(x as i64 - d_int) {
                    Some(back) if ((back - d_int) as f32).abs() <= tol => {}
                    _ => continue,
                }
            }
            if let Some(t) = p.min_texture {
                let (mut s, mut s2) = (0.0f64, 0.0f64);
                for yy in y - m..=y + m {
                    for xx in x - n..=x + n {
                        let v = f64::from(left[(xx, yy)]);
                        s += v;
                        s2 += v * v;
                    }
                }
                let area = p.window.area() as f64;
                let mean = s / area;
                if ((s2 / area - mean * mean).max(0.0).sqrt() as f32) < t {
                    continue;
                }
            }
            if let Some(u) = p.min_peak_ratio
                && (peak_ratio[(x, y)].is_nan() || peak_ratio[(x, y)] < u)
            {
                continue;
            }
            let mut d = d_int as f64;
            if p.subpixel {
                if bi == 0 || bi + 1 >= sc.len() {
                    continue;
                }
                let (a, c) = (sc[bi - 1].1, sc[bi + 1].1);
                let denom = a - 2.0 * best + c;
                if denom < 0.0 {
                    d += (0.5 * (a - c) / denom).clamp(-0.5, 0.5);
                }
            }
            disparity[(x, y)] = d as f32;
        }
    }
    Ok(Disparity {
        disparity,
        peak,
        peak_ratio,
    })
}
