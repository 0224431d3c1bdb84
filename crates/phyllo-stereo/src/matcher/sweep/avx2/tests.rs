//! The AVX2 pass, group finish and sweep against the portable definitions, bit for bit.

use std::arch::x86_64::__m256;

use super::super::{PixelScore, Streams};

/// A small deterministic generator (xorshift) for test buffers.
fn buffer(seed: &mut u64, len: usize, scale: f32) -> Vec<f32> {
    (0..len)
        .map(|_| {
            *seed ^= *seed << 13;
            *seed ^= *seed >> 7;
            *seed ^= *seed << 17;
            ((*seed >> 40) as f32 / (1u64 << 24) as f32) * scale
        })
        .collect()
}

/// The AVX2 pass gives the portable pass's bits: every buffer it writes and the peak.
#[test]
fn avx2_pass_is_the_portable_pass() {
    if !(is_x86_feature_detected!("avx2") && is_x86_feature_detected!("fma")) {
        return;
    }
    let mut seed = 0x5eed_u64;
    let stride = 72;
    // Ranges with 0 to 7 inner blocks (the hot loop takes them in fours, then a pair and
    // a block), edge blocks alone, and blocks outside on either side.
    for (lo_i, hi_i) in [
        (0, 71),
        (0, 55),
        (2, 47),
        (0, 63),
        (5, 60),
        (0, 31),
        (0, 39),
        (0, 36),
        (3, 39),
        (9, 22),
        (17, 17),
        (7, 8),
        (8, 31),
        (30, 71),
    ] {
        for kind in 0..7 {
            let mut cx0 = buffer(&mut seed, stride, 3000.0);
            let mut s0 = buffer(&mut seed, stride, 20000.0);
            let mut leave = buffer(&mut seed, stride, 3000.0);
            // Kinds 5 and 6: every score equal, or each lane's scores rising to a plateau
            // from block 2 on, so that the peaks are decided by ties (first reached in
            // an odd block, the hot loop's second chain).
            if kind >= 5 {
                for (i, ((c, sv), lv)) in cx0.iter_mut().zip(&mut s0).zip(&mut leave).enumerate() {
                    *c = if kind == 5 {
                        100.0
                    } else {
                        ((i / 8).min(2) * 8 + i % 8) as f32
                    };
                    *sv = 0.0;
                    *lv = 0.0;
                }
            }
            let rb0 = buffer(&mut seed, stride, 1.0);
            // Integer images as 8-bit, ties included: scores repeat.
            let rn: Vec<f32> = buffer(&mut seed, stride, 4.0)
                .iter()
                .map(|v| v.floor())
                .collect();
            let ro = buffer(&mut seed, stride, 255.0);
            let sr = buffer(&mut seed, stride, 500.0);
            let ir: Vec<f32> = vec![1.0 / 64.0; stride];
            let st = Streams {
                leave: &leave,
                rn: &rn,
                ro: &ro,
                sr: &sr,
                ir: &ir,
            };
            // Kinds 0 and 3 leave the blocks after the first beyond the range alone.
            let nb = stride / 8;
            let sc = PixelScore {
                ln: 3.0,
                lo: 250.0,
                a_l: 1.5,
                b_l: 0.01,
                lo_i,
                hi_i,
                skip_from: if kind == 0 || kind == 3 {
                    hi_i / 8 + 2
                } else {
                    nb
                },
            };
            let run = |simd: Option<bool>| {
                let (mut cx, mut s, mut rb) = (cx0.clone(), s0.clone(), rb0.clone());
                let mut row = vec![0.0f32; stride];
                // The lane peaks as (best, second best) bits and first indices.
                macro_rules! pass {
                    ($m:literal, $sad:literal, $c:literal) => {
                        if let Some(blend) = simd {
                            // SAFETY: the features were checked above; a vector of
                            // eight f32 is their array.
                            unsafe {
                                let l = if blend {
                                    super::pixel_pass::<$m, $sad, $c, true>(
                                        &mut cx, &mut s, &mut row, &mut rb, &st, &sc,
                                    )
                                } else {
                                    super::pixel_pass::<$m, $sad, $c, false>(
                                        &mut cx, &mut s, &mut row, &mut rb, &st, &sc,
                                    )
                                };
                                let v = |x| std::mem::transmute::<__m256, [f32; 8]>(x);
                                let bi = v(l.bi).map(|i| i as i32);
                                (v(l.b1).map(f32::to_bits), v(l.b2).map(f32::to_bits), bi)
                            }
                        } else {
                            let l = super::super::pixel_pass::<$m, $sad, $c>(
                                &mut cx, &mut s, &mut row, &mut rb, &st, &sc,
                            );
                            (l.b1.map(f32::to_bits), l.b2.map(f32::to_bits), l.bi)
                        }
                    };
                }
                let peak = match kind {
                    0 => pass!(true, false, false),
                    1 => pass!(true, false, true),
                    2 => pass!(true, true, false),
                    4 => pass!(false, false, true),
                    _ => pass!(false, false, false),
                };
                let bits = |v: &[f32]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
                (peak, bits(&cx), bits(&s), bits(&row), bits(&rb))
            };
            // Both forms of the index update (a blend, or an and and a max).
            let portable = run(None);
            for blend in [false, true] {
                let simd = run(Some(blend));
                assert_eq!(
                    simd, portable,
                    "range {lo_i}..={hi_i}, kind {kind}, {blend}"
                );
            }
        }
    }
}

/// The peaks of a group of eight found at once are the portable ones, bit for bit: rows
/// of few levels (many ties, zeros of both signs), partly or wholly unscored rows, and
/// peaks at the ends of the valid range.
#[test]
fn group_finish_is_the_portable_finish() {
    use super::super::{LanePeaks, Peaks, Ring, RowOut, finish_peak, record_peak, vmax};
    use super::{Group, Lanes, PeakPtrs, finish_group};
    if !(is_x86_feature_detected!("avx2") && is_x86_feature_detected!("fma")) {
        return;
    }
    let mut seed = 0x9e37_u64;
    let mut next = |m: u64| {
        seed ^= seed << 13;
        seed ^= seed >> 7;
        seed ^= seed << 17;
        seed % m
    };
    // SAFETY: a vector of eight f32 has the layout of their array.
    let v = |a: [f32; 8]| unsafe { std::mem::transmute::<[f32; 8], __m256>(a) };
    for trial in 0..500 {
        let stride = 8 * (1 + next(5) as usize);
        let geo = Ring::new(stride, 1);
        let mut ring = vec![f32::NEG_INFINITY; geo.len()];
        let q = 8 * next(4) as usize;
        let w = q + 8;
        // SAFETY: AVX2 was checked at the start of the test.
        let mut group = unsafe { Group::new() };
        let mut expect = Peaks::new(w);
        for i in 0..8 {
            let unscored = next(8) == 0;
            let lo = next(stride as u64) as usize;
            let hi = lo + next((stride - lo) as u64) as usize;
            let levels = 2 + next(if trial % 2 == 0 { 3 } else { 30 });
            let at = geo.row_start(q + i);
            for k in 0..stride {
                ring[at + k] = if unscored || k < lo || k > hi {
                    f32::NEG_INFINITY
                } else {
                    match next(levels) {
                        0 if next(2) == 0 => -0.0,
                        l => l as f32,
                    }
                };
            }
            let row = &ring[at..at + stride];
            let (mut b1, mut b2) = ([f32::NEG_INFINITY; 8], [f32::NEG_INFINITY; 8]);
            let mut bi = [0i32; 8];
            for (j, &x) in row.iter().enumerate() {
                let k = j % 8;
                b2[k] = vmax(b2[k], if x < b1[k] { x } else { b1[k] });
                if x > b1[k] {
                    bi[k] = j as i32;
                }
                b1[k] = vmax(x, b1[k]);
            }
            let lanes = Lanes {
                b1: v(b1),
                b2: v(b2),
                bi: v(bi.map(|j| j as f32)),
            };
            if unscored {
                // SAFETY: AVX2 was checked at the start of the test.
                unsafe { group.clear(i) };
            } else {
                (group.lanes[i], group.lo[i], group.hi[i]) = (lanes, lo as i32, hi as i32);
            }
            if let Some(peak) = finish_peak(LanePeaks { b1, b2, bi }) {
                let mut rb = [];
                let mut out = RowOut {
                    peaks: &mut expect,
                    rb: &mut rb,
                };
                record_peak(&mut out, q + i, row, &peak, lo, hi);
            }
        }
        let mut got = Peaks::new(w);
        // SAFETY: AVX2 and FMA were checked; the ring and records hold the group.
        unsafe { finish_group(q, &group, ring.as_ptr(), geo, PeakPtrs::new(&mut got)) };
        let bits = |p: &Peaks| {
            let b = |v: &Vec<f32>| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
            (
                p.index.clone(),
                [&p.best, &p.left_nb, &p.right_nb, &p.second, &p.lr].map(b),
            )
        };
        assert!(bits(&got) == bits(&expect), "trial {trial}");
    }
}

/// The pointer sweep gives the portable sweep's bits: the peak records, the right
/// maxima, the column and window sums and the ring, for every criterion's pass, with and
/// without a row delta, for tolerances 0 to 2 and ranges below, across and above zero.
#[test]
fn avx2_sweep_is_the_portable_sweep() {
    use super::super::{Layout, Peaks, Ring, RowDelta, RowOut, ScoreTerms};
    if !(is_x86_feature_detected!("avx2") && is_x86_feature_detected!("fma")) {
        return;
    }
    let mut seed = 0xa5a5_u64;
    let (w, n) = (61, 2);
    for (d_min, nd) in [(0i32, 24usize), (-3, 13), (5, 37), (-20, 9), (0, 40)] {
        let d_max: i32 = d_min + nd as i32 - 1;
        let pad = d_min.unsigned_abs().max(d_max.unsigned_abs()) as usize + n + 10;
        let stride = nd.div_ceil(8) * 8;
        let lay = Layout {
            w,
            nd,
            n,
            d_min,
            pad,
            stride,
        };
        let rl = w + 2 * pad;
        for t in [0, 1, 2, 9] {
            for kind in 0..6 {
                let (moved, sad, centred) = match kind {
                    0 => (true, false, false),
                    1 => (true, false, true),
                    2 => (true, true, false),
                    3 => (false, false, true),
                    4 => (false, false, false),
                    _ => (false, true, false),
                };
                let int = |v: Vec<f32>| v.iter().map(|x| x.floor()).collect::<Vec<_>>();
                let col0 = int(buffer(&mut seed, w * stride, 3000.0));
                let (l_new, l_old) = (buffer(&mut seed, w, 255.0), buffer(&mut seed, w, 255.0));
                let (r_new, r_old) = (buffer(&mut seed, rl, 255.0), buffer(&mut seed, rl, 255.0));
                let a_left = buffer(&mut seed, w, 2.0);
                let b_left = buffer(&mut seed, w, 0.01);
                let s_right = buffer(&mut seed, rl, 500.0);
                let i_right = buffer(&mut seed, rl, 0.01);
                let terms = ScoreTerms {
                    a_left: &a_left,
                    b_left: &b_left,
                    s_right_rev: &s_right,
                    i_right_rev: &i_right,
                    centred,
                    sad,
                };
                let delta = RowDelta {
                    l_new: &l_new,
                    r_new: &r_new,
                    l_old: &l_old,
                    r_old: &r_old,
                };
                // None: the portable sweep; Some(blend): the AVX2 sweep with that form
                // of the index update (both, whatever this CPU's vendor).
                let run = |simd: Option<bool>| {
                    let mut col = col0.clone();
                    let mut s = vec![0.0f32; stride];
                    let mut ring = vec![0.0f32; Ring::new(stride, t).len()];
                    let mut peaks = Peaks::new(w);
                    let mut rb = vec![0.0f32; rl + stride];
                    let mut out = RowOut {
                        peaks: &mut peaks,
                        rb: &mut rb,
                    };
                    let d = moved.then_some(&delta);
                    if let Some(blend) = simd {
                        // SAFETY: AVX2 and FMA were checked above.
                        unsafe {
                            super::sweep_avx2(
                                &mut col, d, lay, &terms, &mut s, &mut ring, t, &mut out, blend,
                            );
                        }
                    } else {
                        super::super::sweep_row_portable(
                            &mut col, d, lay, &terms, &mut s, &mut ring, t, &mut out,
                        );
                    }
                    let bits = |v: &[f32]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
                    let pk = (
                        peaks.index.clone(),
                        [
                            &peaks.best,
                            &peaks.left_nb,
                            &peaks.right_nb,
                            &peaks.second,
                            &peaks.lr,
                        ]
                        .map(|v| bits(v)),
                    );
                    (pk, bits(&rb), bits(&col), bits(&s), bits(&ring))
                };
                let portable = run(None);
                for blend in [false, true] {
                    let fast = run(Some(blend));
                    assert!(
                        fast.0.0.iter().filter(|&&i| i >= 0).count() > w / 2,
                        "most pixels have a peak"
                    );
                    let what = format!("range {d_min}+{nd}, t {t}, kind {kind}, {blend}");
                    assert!(fast == portable, "{what}");
                }
            }
        }
    }
}
