//! The per-pixel pass of the matcher written with AVX2 intrinsics, and the row sweep that
//! drives it on pointers.
//!
//! The portable [`super::pixel_pass`] is the definition; this is the same arithmetic, in the
//! same order, on eight lanes at a time, so the two give identical bits (a test checks it).
//! Written out by hand because the compiler does not vectorise the fused loop with its lane
//! peaks: it falls back to scalar code and masked stores. Measured on Jadeplant-Q (659 × 497,
//! 160 disparities, one thread, AMD EPYC Zen 1): the portable pass 196 ms, this one 67 ms;
//! the earlier design of three separately auto-vectorised loops per pixel took 96 ms.
//!
//! The blocks wholly inside the pixel's disparity range run in their own loop, without the
//! edge masks, and the pass is not inlined into the row sweep. Inlined, the sweep's own
//! state took the registers and six of the loop's stream pointers were spilled to the stack
//! on every block (68.5 → 66.6 ms). Each block of eight disparities loads seven and stores
//! four 256-bit vectors, which Zen 1 splits into 14 load and 8 store halves: at least 8
//! cycles per block against two load ports and one store port. Four of the streams run
//! along the right image's diagonal and so are unaligned.
//!
//! The hot loop takes the blocks in groups of four, alternating between two sets of lane
//! peaks that are merged after the loop, so that the two chains of maxima overlap (7 % on an
//! Intel Xeon, Jadeplant-Q, one thread), and so that its stream pointers step once per four
//! blocks. A sixteen-lane AVX-512F version of the same loop, with half the operations per
//! disparity, ran at the same speed there (docs/stereo.md lists what else was tried).
//!
//! The row sweep ([`sweep_avx2`]) is the portable sweep on raw pointers: every buffer's
//! length is checked once per row against the largest offset the row uses, and each pixel's
//! streams are then offsets from those bases, without per-pixel slices or bounds checks.
//! The pass is called through a pointer chosen once per row, which keeps it out of line
//! (the compiler otherwise inlined it and spilled the sweep's state around the hot loop).
//! Unsafe code is limited to these pointer accesses, the intrinsics, and the call into this
//! module, which happens only after `is_x86_feature_detected!` confirmed AVX2 and FMA.
#![allow(unsafe_code, reason = "SIMD intrinsics; see the module docs")]

use std::arch::x86_64::{
    __m256, _CMP_EQ_OQ, _CMP_GT_OQ, _CMP_LE_OQ, _mm256_add_ps, _mm256_and_ps, _mm256_andnot_ps,
    _mm256_blendv_ps, _mm256_cmp_ps, _mm256_cvtsi256_si32, _mm256_cvtss_f32, _mm256_cvttps_epi32,
    _mm256_fmadd_ps, _mm256_fnmadd_ps, _mm256_loadu_ps, _mm256_max_ps, _mm256_min_ps,
    _mm256_mul_ps, _mm256_permute_ps, _mm256_permute2f128_ps, _mm256_set1_ps, _mm256_setr_ps,
    _mm256_storeu_ps, _mm256_sub_ps,
};

use super::{
    Layout, Peak, PixelPeak, PixelScore, Ring, RowDelta, RowOut, ScoreTerms, zero_blocks_from,
};

/// Eight floats from `p`.
///
/// # Safety
/// `p` addresses eight readable f32, and the CPU has AVX (every caller is compiled for it).
#[inline(always)]
unsafe fn load(p: *const f32) -> __m256 {
    // SAFETY: as the caller promises.
    unsafe { _mm256_loadu_ps(p) }
}

/// Eight floats to `p`.
///
/// # Safety
/// As [`load`], for eight writable f32 that nothing else borrows.
#[inline(always)]
unsafe fn store(p: *mut f32, x: __m256) {
    // SAFETY: as the caller promises.
    unsafe { _mm256_storeu_ps(p, x) }
}

/// The streams of one pixel pass as pointers, each to `8 · nb` floats: the column, window
/// sums, score row and right maxima, which the pass reads and writes, and the read-only
/// leaving column, entering and leaving right rows and right score factors. The writable
/// four do not overlap each other or the rest.
#[derive(Clone, Copy)]
pub(super) struct Ptrs {
    cx: *mut f32,
    s: *mut f32,
    row: *mut f32,
    rb: *mut f32,
    leave: *const f32,
    rn: *const f32,
    ro: *const f32,
    sr: *const f32,
    ir: *const f32,
    nb: usize,
}

/// See [`super::pixel_pass`]; identical results. Checks the lengths and runs [`pass`] (for
/// the tests; the sweep calls [`pass`] directly).
///
/// # Safety
/// The CPU must support AVX2 and FMA.
#[cfg(test)]
#[target_feature(enable = "avx2,fma")]
#[inline]
pub(super) unsafe fn pixel_pass<const MOVE: bool, const SAD: bool, const CENTRED: bool>(
    cx: &mut [f32],
    s: &mut [f32],
    row: &mut [f32],
    rb: &mut [f32],
    st: &super::Streams<'_>,
    sc: &PixelScore,
) -> Lanes {
    let nb = cx.len() / 8;
    let len = 8 * nb;
    for n in [
        s.len(),
        row.len(),
        rb.len(),
        st.leave.len(),
        st.rn.len(),
        st.ro.len(),
        st.sr.len(),
        st.ir.len(),
    ] {
        assert!(n >= len, "a pass stream is shorter than the column");
    }
    let p = Ptrs {
        cx: cx.as_mut_ptr(),
        s: s.as_mut_ptr(),
        row: row.as_mut_ptr(),
        rb: rb.as_mut_ptr(),
        leave: st.leave.as_ptr(),
        rn: st.rn.as_ptr(),
        ro: st.ro.as_ptr(),
        sr: st.sr.as_ptr(),
        ir: st.ir.as_ptr(),
        nb,
    };
    // SAFETY: every stream holds 8·nb floats (checked above), the four written ones are
    // distinct unique borrows, and the caller promises the CPU features.
    unsafe { pass::<MOVE, SAD, CENTRED>(&p, sc) }
}

/// The pass itself, on pointers.
///
/// # Safety
/// The CPU must support AVX2 and FMA, and `p` must be as [`Ptrs`] describes.
#[target_feature(enable = "avx2,fma")]
#[inline(never)]
unsafe fn pass<const MOVE: bool, const SAD: bool, const CENTRED: bool>(
    p: &Ptrs,
    sc: &PixelScore,
) -> Lanes {
    let Ptrs {
        cx,
        s,
        row,
        rb,
        leave,
        rn,
        ro,
        sr,
        ir,
        nb,
    } = *p;
    let (ln, lo) = (_mm256_set1_ps(sc.ln), _mm256_set1_ps(sc.lo));
    let (a_l, b_l) = (_mm256_set1_ps(sc.a_l), _mm256_set1_ps(sc.b_l));
    let (lo_f, hi_f) = (
        // Through i32 (disparity indices are far below 2³¹): one conversion instruction
        // instead of the unsigned 64-bit sequence.
        _mm256_set1_ps(sc.lo_i as i32 as f32),
        _mm256_set1_ps(sc.hi_i as i32 as f32),
    );
    let sign = _mm256_set1_ps(-0.0);
    let neg = _mm256_set1_ps(f32::NEG_INFINITY);
    let eight = _mm256_set1_ps(8.0);
    let (jlo, jhi) = (sc.lo_i / 8, sc.hi_i / 8);
    let mut b1 = neg;
    let mut b2 = neg;
    let mut bi = _mm256_set1_ps(0.0);
    // SAFETY (every `load` and `store` below): block j < nb of a stream is inside its
    // 8·nb floats (`Ptrs`), and only the four writable streams are stored to.
    //
    // The column and window updates of block `$j`; evaluates to its window sums.
    macro_rules! update {
        ($j:expr) => {{
            let o = 8 * $j;
            let mut c = unsafe { load(cx.add(o)) };
            if MOVE {
                if SAD {
                    let dn = _mm256_andnot_ps(sign, _mm256_sub_ps(ln, unsafe { load(rn.add(o)) }));
                    let dp = _mm256_andnot_ps(sign, _mm256_sub_ps(lo, unsafe { load(ro.add(o)) }));
                    c = _mm256_add_ps(c, _mm256_sub_ps(dn, dp));
                } else {
                    c = _mm256_fnmadd_ps(
                        lo,
                        unsafe { load(ro.add(o)) },
                        _mm256_fmadd_ps(ln, unsafe { load(rn.add(o)) }, c),
                    );
                }
                unsafe { store(cx.add(o), c) };
            }
            let sv = _mm256_sub_ps(_mm256_add_ps(unsafe { load(s.add(o)) }, c), unsafe {
                load(leave.add(o))
            });
            unsafe { store(s.add(o), sv) };
            sv
        }};
    }
    // The scores of block `$j` from its window sums `sv` (disparity indices `kidx`), masked
    // to lo_i..=hi_i when `$edge`, into the row, the right-to-left maxima and the peaks.
    macro_rules! score {
        ($j:expr, $sv:expr, $kidx:expr, $edge:expr) => {
            score!($j, $sv, $kidx, $edge, b1, b2, bi)
        };
        ($j:expr, $sv:expr, $kidx:expr, $edge:expr, $b1:ident, $b2:ident, $bi:ident) => {{
            let o = 8 * $j;
            let (sv, kidx) = ($sv, $kidx);
            let num = if CENTRED {
                _mm256_sub_ps(sv, _mm256_mul_ps(a_l, unsafe { load(sr.add(o)) }))
            } else {
                sv
            };
            let mut v = _mm256_mul_ps(_mm256_mul_ps(num, b_l), unsafe { load(ir.add(o)) });
            if $edge {
                let ok = _mm256_and_ps(
                    _mm256_cmp_ps::<{ _CMP_GT_OQ }>(kidx, _mm256_sub_ps(lo_f, _mm256_set1_ps(0.5))),
                    _mm256_cmp_ps::<{ _CMP_GT_OQ }>(_mm256_add_ps(hi_f, _mm256_set1_ps(0.5)), kidx),
                );
                v = _mm256_blendv_ps(neg, v, ok);
            }
            unsafe { store(row.add(o), v) };
            // max(a, b) is `a > b ? a : b`, as the portable `vmax`.
            let r = _mm256_max_ps(unsafe { load(rb.add(o)) }, v);
            unsafe { store(rb.add(o), r) };
            $b2 = _mm256_max_ps($b2, _mm256_min_ps(v, $b1));
            // The index rises from block to block and is ≥ 0, so this is
            // `v > b1 ? kidx : bi` in two single-uop operations instead of a blend.
            $bi = _mm256_max_ps(
                $bi,
                _mm256_and_ps(_mm256_cmp_ps::<{ _CMP_GT_OQ }>(v, $b1), kidx),
            );
            $b1 = _mm256_max_ps(v, $b1);
        }};
    }
    // A block outside lo_i..=hi_i: moved, scored −∞.
    macro_rules! outside {
        ($j:expr) => {{
            let j = $j;
            update!(j);
            unsafe { store(row.add(8 * j), neg) };
        }};
    }
    // Blocks wholly outside lo_i..=hi_i, the two edge blocks (masked), and the blocks between
    // them in separate loops, so that the hot loop has no branch.
    if jlo > jhi || jhi >= nb {
        for j in 0..nb {
            outside!(j);
        }
        return Lanes { b1, b2, bi };
    }
    for j in 0..jlo {
        outside!(j);
    }
    let first = _mm256_setr_ps(0.0, 1.0, 2.0, 3.0, 4.0, 5.0, 6.0, 7.0);
    // The disparity indices of block `j` (exact in f32).
    macro_rules! at {
        ($j:expr) => {
            _mm256_add_ps(first, _mm256_set1_ps((8 * $j) as i32 as f32))
        };
    }
    // An edge block `j`, masked to lo_i..=hi_i.
    macro_rules! edge {
        ($j:expr) => {{
            let j = $j;
            let sv = update!(j);
            score!(j, sv, at!(j), true);
        }};
    }
    edge!(jlo);
    if jhi > jlo {
        // The hot loop over groups of four blocks. Blocks 1 and 3 of a group keep their own
        // lane peaks (c1, c2, ci), so that two chains of maxima run side by side; they are
        // merged exactly below. A leftover pair and block follow.
        let (mut c1, mut c2, mut ci) = (neg, neg, _mm256_set1_ps(0.0));
        let mut kidx = at!(jlo + 1);
        // Blocks `$j` and `$j + 1` into the two chains.
        macro_rules! two {
            ($j:expr) => {{
                let j = $j;
                let sv0 = update!(j);
                let sv1 = update!(j + 1);
                score!(j, sv0, kidx, false);
                let k1 = _mm256_add_ps(kidx, eight);
                score!(j + 1, sv1, k1, false, c1, c2, ci);
                kidx = _mm256_add_ps(k1, eight);
            }};
        }
        let mut j = jlo + 1;
        while j + 4 <= jhi {
            two!(j);
            two!(j + 2);
            j += 4;
        }
        if j + 2 <= jhi {
            two!(j);
            j += 2;
        }
        if j < jhi {
            let sv = update!(j);
            score!(j, sv, kidx, false);
        }
        // Merged lane peaks: the larger best (the first index on a tie), and the largest of
        // the two second bests and the smaller best.
        let gt = _mm256_cmp_ps::<{ _CMP_GT_OQ }>(c1, b1);
        let eq = _mm256_cmp_ps::<{ _CMP_EQ_OQ }>(c1, b1);
        b2 = _mm256_max_ps(_mm256_max_ps(b2, c2), _mm256_min_ps(b1, c1));
        bi = _mm256_blendv_ps(bi, ci, gt);
        bi = _mm256_blendv_ps(bi, _mm256_min_ps(bi, ci), eq);
        b1 = _mm256_max_ps(b1, c1);
        edge!(jhi);
    }
    // Blocks beyond the scored ones from `skip_from` on hold zeros and are left alone.
    for j in jhi + 1..sc.skip_from.clamp(jhi + 1, nb) {
        outside!(j);
    }
    Lanes { b1, b2, bi }
}

/// One pixel pass's lane peaks: each lane's best, second best and the first index of its
/// best, for [`finish`].
#[derive(Clone, Copy)]
pub(super) struct Lanes {
    b1: __m256,
    b2: __m256,
    bi: __m256,
}

/// Every lane set to the largest lane (`MAX`) or the smallest.
#[inline]
#[target_feature(enable = "avx2,fma")]
fn spread<const MAX: bool>(v: __m256) -> __m256 {
    let f = |a, b| {
        if MAX {
            _mm256_max_ps(a, b)
        } else {
            _mm256_min_ps(a, b)
        }
    };
    let m = f(v, _mm256_permute2f128_ps::<1>(v, v));
    let m = f(m, _mm256_permute_ps::<0b01_00_11_10>(m));
    f(m, _mm256_permute_ps::<0b10_11_00_01>(m))
}

/// [`super::finish_peak`] without branches: the same peak, index and second best.
#[inline]
#[target_feature(enable = "avx2,fma")]
fn finish(lanes: Lanes) -> Option<Peak> {
    let Lanes { b1, b2, bi } = lanes;
    let best = spread::<true>(b1);
    let top = _mm256_cvtss_f32(best);
    if !top.is_finite() {
        return None;
    }
    let at_best = _mm256_cmp_ps::<{ _CMP_EQ_OQ }>(b1, best);
    let idx = _mm256_blendv_ps(_mm256_set1_ps(f32::MAX), bi, at_best);
    let spread_index = spread::<false>(idx);
    let off = _mm256_andnot_ps(_mm256_set1_ps(-0.0), _mm256_sub_ps(bi, spread_index));
    let near = _mm256_cmp_ps::<{ _CMP_LE_OQ }>(off, _mm256_set1_ps(1.0));
    let second = spread::<true>(_mm256_blendv_ps(b1, b2, near));
    // The index is a small whole number in f32: truncation to i32 is exact, without the
    // saturating float-to-usize conversion.
    let index = _mm256_cvtsi256_si32(_mm256_cvttps_epi32(spread_index)) as u32 as usize;
    Some(Peak {
        best: top,
        index,
        second: _mm256_cvtss_f32(second),
    })
}

/// Sweeps one row with the AVX2 pixel pass when the CPU has AVX2 and FMA; `false` (nothing
/// done) otherwise.
#[allow(clippy::too_many_arguments, reason = "one row's buffers")]
pub(super) fn sweep_row(
    col: &mut [f32],
    delta: Option<&RowDelta<'_>>,
    lay: Layout,
    terms: &ScoreTerms<'_>,
    s: &mut [f32],
    ring: &mut [f32],
    t: usize,
    out: &mut RowOut<'_>,
) -> bool {
    if !(is_x86_feature_detected!("avx2") && is_x86_feature_detected!("fma")) {
        return false;
    }
    // SAFETY: the features were just checked.
    unsafe { sweep_avx2(col, delta, lay, terms, s, ring, t, out) };
    true
}

/// [`super::sweep_row_portable`] on pointers: the same steps in the same order, so the same
/// bits (a test checks it), without the per-pixel slicing, bounds checks and stream structs
/// (7 % fewer instructions on Jadeplant-Q than the sweep on slices). Every buffer's length
/// is checked once per row against the largest offset the row uses.
///
/// # Safety
/// The CPU must support AVX2 and FMA.
#[allow(clippy::too_many_arguments, reason = "one row's buffers")]
#[target_feature(enable = "avx2,fma")]
unsafe fn sweep_avx2(
    col: &mut [f32],
    delta: Option<&RowDelta<'_>>,
    lay: Layout,
    terms: &ScoreTerms<'_>,
    s: &mut [f32],
    ring: &mut [f32],
    t: usize,
    out: &mut RowOut<'_>,
) {
    let (w, nd, n, stride) = (lay.w, lay.nd, lay.n, lay.stride);
    let nb = stride / 8;
    let geo = Ring::new(stride, t);
    // As in the portable sweep: a pixel's peak is found one pixel later, its left-right
    // check `lag` pixels later.
    let lag = t + 2;
    let sad = terms.sad;
    s.fill(0.0);
    ring.fill(f32::NEG_INFINITY);
    out.rb.fill(f32::NEG_INFINITY);
    out.peaks.fill(PixelPeak::NONE);
    let zeros = vec![0.0f32; stride];
    // The largest offset into a reversed right row: base(0) + stride. Base(w − 1) ≥ 0 as
    // the padding exceeds |d_min|.
    assert!(i64::try_from(lay.pad).is_ok_and(|p| p + i64::from(lay.d_min) >= 0));
    let rev = lay.base(0) + stride;
    assert!(nd <= stride && stride % 8 == 0 && w > 2 * n);
    assert!(col.len() >= w * stride && s.len() >= stride && ring.len() >= geo.len());
    assert!(out.rb.len() >= rev && out.peaks.len() >= w);
    assert!(terms.s_right_rev.len() >= rev && terms.i_right_rev.len() >= rev);
    assert!(terms.a_left.len() >= w && terms.b_left.len() >= w);
    if let Some(dl) = delta {
        assert!(dl.l_new.len() >= w && dl.l_old.len() >= w);
        assert!(dl.r_new.len() >= rev && dl.r_old.len() >= rev);
    }
    let colp = col.as_mut_ptr();
    let sp = s.as_mut_ptr();
    let ringp = ring.as_mut_ptr();
    let rbp = out.rb.as_mut_ptr();
    let peaks = out.peaks.as_mut_ptr();
    let zp = zeros.as_ptr();
    let (srp, irp) = (terms.s_right_rev.as_ptr(), terms.i_right_rev.as_ptr());
    let (alp, blp) = (terms.a_left.as_ptr(), terms.b_left.as_ptr());
    // SAFETY (all pointer arithmetic and accesses below): x < w and xc < w, so columns
    // x·stride.. lie in `col`; bases are at most base(0), so stride floats from any base lie
    // in the reversed rows and `rb`; ring rows start at row_start(·) and end at least `t`
    // floats before the ring's end; the index read around a peak is clamped to its range.
    // The pass's four written streams (column x, the window sums, pixel xc's ring row, the
    // right maxima from base(xc)) are distinct buffers, and column x is not the leaving
    // column x − 2n − 1.
    let rows = delta.map(|dl| {
        (
            dl.l_new.as_ptr(),
            dl.l_old.as_ptr(),
            dl.r_new.as_ptr(),
            dl.r_old.as_ptr(),
        )
    });
    // The pass for this row's criterion, chosen once; called through the pointer, it stays
    // out of line, so that the sweep's state does not crowd the hot loop's registers.
    let run: unsafe fn(&Ptrs, &PixelScore) -> Lanes = match (delta.is_some(), sad, terms.centred) {
        (false, _, true) => pass::<false, false, true>,
        (false, _, false) => pass::<false, false, false>,
        (true, true, _) => pass::<true, true, false>,
        (true, false, true) => pass::<true, false, true>,
        (true, false, false) => pass::<true, false, false>,
    };
    let mut last_xc = None;
    let mut pending: Option<(usize, usize, Lanes, usize, usize)> = None;
    for x in 0..w {
        let rbase = lay.base(x);
        let (ln, lo_v, rn, ro) = match rows {
            Some((l_new, l_old, r_new, r_old)) => unsafe {
                (
                    *l_new.add(x),
                    *l_old.add(x),
                    r_new.add(rbase),
                    r_old.add(rbase),
                )
            },
            None => (0.0, 0.0, zp, zp),
        };
        let cx = unsafe { colp.add(x * stride) };
        let leave = if x > 2 * n {
            unsafe { colp.add((x - 2 * n - 1) * stride).cast_const() }
        } else {
            zp
        };
        let xc = x.wrapping_sub(n);
        let range = if x < 2 * n { None } else { lay.index_range(xc) };
        if range.is_none() {
            if x >= 2 * n {
                let at = geo.row_start(xc);
                for k in 0..stride {
                    unsafe { *ringp.add(at + k) = f32::NEG_INFINITY };
                }
            }
            let (cx, s, leave, rn, ro) = unsafe {
                (
                    std::slice::from_raw_parts_mut(cx, stride),
                    std::slice::from_raw_parts_mut(sp, stride),
                    std::slice::from_raw_parts(leave, stride),
                    std::slice::from_raw_parts(rn, stride),
                    std::slice::from_raw_parts(ro, stride),
                )
            };
            super::move_columns(cx, s, leave, rn, ro, ln, lo_v, sad);
            if x < 2 * n {
                continue;
            }
        }
        last_xc = Some(xc);
        let at = geo.row_start(xc);
        let passed = range.map(|(lo, hi)| {
            let b = lay.base(xc);
            let p = Ptrs {
                cx,
                s: sp,
                row: unsafe { ringp.add(at) },
                rb: unsafe { rbp.add(b) },
                leave,
                rn,
                ro,
                sr: unsafe { srp.add(b) },
                ir: unsafe { irp.add(b) },
                nb,
            };
            let sc = PixelScore {
                ln,
                lo: lo_v,
                a_l: unsafe { *alp.add(xc) },
                b_l: unsafe { *blp.add(xc) },
                lo_i: lo,
                hi_i: hi,
                skip_from: zero_blocks_from(x, lay.d_min, nb, sad),
            };
            let lanes = unsafe { run(&p, &sc) };
            (xc, at, lanes, lo, hi)
        });
        if let Some(p) = pending.take() {
            unsafe { record(p, ringp, peaks) };
        }
        pending = passed;
        if xc >= lag {
            unsafe { check(ringp, geo, t, xc - lag, xc, peaks) };
        }
    }
    if let Some(p) = pending.take() {
        unsafe { record(p, ringp, peaks) };
    }
    // The last pixels' checks: their right neighbours beyond the last pixel were never scored.
    if let Some(last) = last_xc {
        for x0 in (last + 1).saturating_sub(lag)..=last {
            unsafe { check(ringp, geo, t, x0, last, peaks) };
        }
    }
}

/// [`super::finish_pixel`] on pointers: the peak of pixel `xc` (ring row at `at`, valid
/// indices `lo..=hi`) from its lanes, into its record.
///
/// # Safety
/// AVX2 and FMA; `ring` holds the row at `at` and the floats up to `at + hi + 1`, `peaks`
/// holds pixel `xc`.
#[target_feature(enable = "avx2,fma")]
#[inline]
unsafe fn record(
    (xc, at, lanes, lo, hi): (usize, usize, Lanes, usize, usize),
    ring: *const f32,
    peaks: *mut PixelPeak,
) {
    if let Some(peak) = finish(lanes) {
        // The peak lies in lo..=hi (only those indices score above −∞); the clamp makes
        // the reads safe whatever the lanes say.
        let bi = peak.index.min(hi);
        // SAFETY: as the caller promises.
        unsafe {
            *peaks.add(xc) = PixelPeak {
                index: bi as i32,
                best: peak.best,
                left_nb: if bi > lo {
                    *ring.add(at + bi - 1)
                } else {
                    f32::NAN
                },
                right_nb: if bi < hi {
                    *ring.add(at + bi + 1)
                } else {
                    f32::NAN
                },
                second: peak.second,
                lr: (*peaks.add(xc)).lr,
            };
        }
    }
}

/// [`super::lr_candidates`] on pointers.
///
/// # Safety
/// `ring` is the whole ring of `geo`, `peaks` holds pixel `x0`, whose index (if any) is
/// below the ring's row length.
#[inline(always)]
unsafe fn check(
    ring: *const f32,
    geo: Ring,
    t: usize,
    x0: usize,
    x_last: usize,
    peaks: *mut PixelPeak,
) {
    // SAFETY: as the caller promises; candidates lie at most t floats outside a row, inside
    // the ring's guards.
    unsafe {
        let pk = &mut *peaks.add(x0);
        let Ok(d0) = usize::try_from(pk.index) else {
            return;
        };
        if t == 1 && x0 >= 1 && x0 < x_last {
            let a = *ring.add(geo.row_start(x0 - 1) + d0 - 1);
            let c = *ring.add(geo.row_start(x0 + 1) + d0 + 1);
            let v = if a > pk.best { a } else { pk.best };
            pk.lr = if c > v { c } else { v };
            return;
        }
        let k_lo = t.saturating_sub(x0);
        let k_hi = (2 * t + 1).min(x_last + t + 1 - x0);
        let mut v = f32::NEG_INFINITY;
        for k in k_lo..k_hi {
            let r = *ring.add(geo.row_start(x0 + k - t) + d0 + k - t);
            v = if r > v { r } else { v };
        }
        pk.lr = v;
    }
}

#[cfg(test)]
mod tests {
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
                    for (i, ((c, sv), lv)) in
                        cx0.iter_mut().zip(&mut s0).zip(&mut leave).enumerate()
                    {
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
                let run = |simd: bool| {
                    let (mut cx, mut s, mut rb) = (cx0.clone(), s0.clone(), rb0.clone());
                    let mut row = vec![0.0f32; stride];
                    macro_rules! pass {
                        ($m:literal, $sad:literal, $c:literal) => {
                            if simd {
                                // SAFETY: the features were checked above.
                                unsafe {
                                    super::finish(super::pixel_pass::<$m, $sad, $c>(
                                        &mut cx, &mut s, &mut row, &mut rb, &st, &sc,
                                    ))
                                }
                            } else {
                                super::super::finish_peak(super::super::pixel_pass::<$m, $sad, $c>(
                                    &mut cx, &mut s, &mut row, &mut rb, &st, &sc,
                                ))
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
                    let peak = peak.map(|p| (p.best.to_bits(), p.index, p.second.to_bits()));
                    let bits = |v: &[f32]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
                    (peak, bits(&cx), bits(&s), bits(&row), bits(&rb))
                };
                assert_eq!(run(true), run(false), "range {lo_i}..={hi_i}, kind {kind}");
            }
        }
    }

    /// The pointer sweep gives the portable sweep's bits: the peak records, the right
    /// maxima, the column and window sums and the ring, for every criterion's pass, with and
    /// without a row delta, for tolerances 0 to 2 and ranges below, across and above zero.
    #[test]
    fn avx2_sweep_is_the_portable_sweep() {
        use super::super::{Layout, PixelPeak, Ring, RowDelta, RowOut, ScoreTerms};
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
            for t in 0..3 {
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
                    let (r_new, r_old) =
                        (buffer(&mut seed, rl, 255.0), buffer(&mut seed, rl, 255.0));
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
                    let run = |simd: bool| {
                        let mut col = col0.clone();
                        let mut s = vec![0.0f32; stride];
                        let mut ring = vec![0.0f32; Ring::new(stride, t).len()];
                        let mut peaks = vec![PixelPeak::NONE; w];
                        let mut rb = vec![0.0f32; rl + stride];
                        let mut out = RowOut {
                            peaks: &mut peaks,
                            rb: &mut rb,
                        };
                        let d = moved.then_some(&delta);
                        if simd {
                            assert!(super::sweep_row(
                                &mut col, d, lay, &terms, &mut s, &mut ring, t, &mut out
                            ));
                        } else {
                            super::super::sweep_row_portable(
                                &mut col, d, lay, &terms, &mut s, &mut ring, t, &mut out,
                            );
                        }
                        let bits = |v: &[f32]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
                        let pk: Vec<_> = peaks
                            .iter()
                            .map(|p| {
                                (
                                    p.index,
                                    bits(&[p.best, p.left_nb, p.right_nb, p.second, p.lr]),
                                )
                            })
                            .collect();
                        (pk, bits(&rb), bits(&col), bits(&s), bits(&ring))
                    };
                    let (fast, portable) = (run(true), run(false));
                    assert!(
                        fast.0.iter().filter(|p| p.0 >= 0).count() > w / 2,
                        "most pixels have a peak"
                    );
                    assert!(fast == portable, "range {d_min}+{nd}, t {t}, kind {kind}");
                }
            }
        }
    }
}
