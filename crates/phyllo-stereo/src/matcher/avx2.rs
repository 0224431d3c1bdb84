//! The per-pixel pass of the matcher written with AVX2 intrinsics.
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
//! The only unsafe operations are unaligned loads and stores of `[f32; 8]` chunks through
//! their own pointers, and the call into this module, which happens only after
//! `is_x86_feature_detected!` confirmed AVX2 and FMA.
#![allow(unsafe_code, reason = "SIMD intrinsics; see the module docs")]

use std::arch::x86_64::{
    __m256, _CMP_EQ_OQ, _CMP_GT_OQ, _CMP_LE_OQ, _mm256_add_ps, _mm256_and_ps, _mm256_andnot_ps,
    _mm256_blendv_ps, _mm256_cmp_ps, _mm256_cvtsi256_si32, _mm256_cvtss_f32, _mm256_cvttps_epi32,
    _mm256_fmadd_ps, _mm256_fnmadd_ps, _mm256_loadu_ps, _mm256_max_ps, _mm256_min_ps,
    _mm256_mul_ps, _mm256_permute_ps, _mm256_permute2f128_ps, _mm256_set1_ps, _mm256_setr_ps,
    _mm256_storeu_ps, _mm256_sub_ps,
};

use super::{Blocks, Layout, Peak, PixelScore, RowDelta, RowOut, ScoreTerms, Streams};

#[inline(always)]
fn load(v: &[f32; 8]) -> __m256 {
    // SAFETY: the pointer addresses eight valid f32; AVX is enabled in every caller
    // (`pixel_pass` below, reached only after feature detection).
    unsafe { _mm256_loadu_ps(v.as_ptr()) }
}

#[inline(always)]
fn store(v: &mut [f32; 8], x: __m256) {
    // SAFETY: as in `load`, for a unique borrow of eight f32.
    unsafe { _mm256_storeu_ps(v.as_mut_ptr(), x) }
}

/// See [`super::pixel_pass`]; identical results.
///
/// # Safety
/// The CPU must support AVX2 and FMA.
#[target_feature(enable = "avx2,fma")]
#[inline(never)]
#[allow(
    clippy::needless_range_loop,
    reason = "the cold loops index five streams by block through `update!`"
)]
pub(super) unsafe fn pixel_pass<const MOVE: bool, const SAD: bool, const CENTRED: bool>(
    cx: &mut [f32],
    s: &mut [f32],
    row: &mut [f32],
    rb: &mut [f32],
    st: &Streams<'_>,
    sc: &PixelScore,
) -> Lanes {
    let Blocks {
        cx,
        s,
        row,
        rb,
        leave,
        rn,
        ro,
        sr,
        ir,
    } = Blocks::new(cx, s, row, rb, st);
    let nb = cx.len();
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
    // The column and window updates of one block (its column, window, leaving column,
    // entering and leaving right rows); evaluates to the window sums.
    macro_rules! update {
        ($c:expr, $s:expr, $lv:expr, $rn:expr, $ro:expr) => {{
            let (c_b, s_b): (&mut [f32; 8], &mut [f32; 8]) = ($c, $s);
            let mut c = load(c_b);
            if MOVE {
                if SAD {
                    let dn = _mm256_andnot_ps(sign, _mm256_sub_ps(ln, load($rn)));
                    let dp = _mm256_andnot_ps(sign, _mm256_sub_ps(lo, load($ro)));
                    c = _mm256_add_ps(c, _mm256_sub_ps(dn, dp));
                } else {
                    c = _mm256_fnmadd_ps(lo, load($ro), _mm256_fmadd_ps(ln, load($rn), c));
                }
                store(c_b, c);
            }
            let sv = _mm256_sub_ps(_mm256_add_ps(load(s_b), c), load($lv));
            store(s_b, sv);
            sv
        }};
    }
    // The scores of one block (its row, right maxima and right score factors; disparity
    // indices `kidx`) from its window sums `sv`, masked to lo_i..=hi_i when `$edge`, into
    // the row, the right-to-left maxima and the peaks.
    macro_rules! score {
        ($row:expr, $rb:expr, $sr:expr, $ir:expr, $sv:expr, $kidx:expr, $edge:expr) => {
            score!($row, $rb, $sr, $ir, $sv, $kidx, $edge, b1, b2, bi)
        };
        ($row:expr, $rb:expr, $sr:expr, $ir:expr, $sv:expr, $kidx:expr, $edge:expr,
         $b1:ident, $b2:ident, $bi:ident) => {{
            let (row_b, rb_b): (&mut [f32; 8], &mut [f32; 8]) = ($row, $rb);
            let (sv, kidx) = ($sv, $kidx);
            let num = if CENTRED {
                _mm256_sub_ps(sv, _mm256_mul_ps(a_l, load($sr)))
            } else {
                sv
            };
            let mut v = _mm256_mul_ps(_mm256_mul_ps(num, b_l), load($ir));
            if $edge {
                let ok = _mm256_and_ps(
                    _mm256_cmp_ps::<{ _CMP_GT_OQ }>(kidx, _mm256_sub_ps(lo_f, _mm256_set1_ps(0.5))),
                    _mm256_cmp_ps::<{ _CMP_GT_OQ }>(_mm256_add_ps(hi_f, _mm256_set1_ps(0.5)), kidx),
                );
                v = _mm256_blendv_ps(neg, v, ok);
            }
            store(row_b, v);
            // max(a, b) is `a > b ? a : b`, as the portable `vmax`.
            let r = _mm256_max_ps(load(rb_b), v);
            store(rb_b, r);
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
    // Blocks wholly outside lo_i..=hi_i, the two edge blocks (masked), and the blocks between
    // them in separate loops, so that the hot loop has no branch.
    if jlo > jhi || jhi >= nb {
        for j in 0..nb {
            update!(&mut cx[j], &mut s[j], &leave[j], &rn[j], &ro[j]);
            store(&mut row[j], neg);
        }
        return Lanes { b1, b2, bi };
    }
    for j in 0..jlo {
        update!(&mut cx[j], &mut s[j], &leave[j], &rn[j], &ro[j]);
        store(&mut row[j], neg);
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
            let sv = update!(&mut cx[j], &mut s[j], &leave[j], &rn[j], &ro[j]);
            score!(&mut row[j], &mut rb[j], &sr[j], &ir[j], sv, at!(j), true);
        }};
    }
    edge!(jlo);
    if jhi > jlo {
        // The hot loop over zipped groups of four blocks: one pointer per stream, no shared
        // index, the pointers stepped once per four blocks (per two, their steps were a fifth
        // of the loop's instructions). Blocks 1 and 3 of a group keep their own lane peaks
        // (c1, c2, ci), so that two chains of maxima run side by side; they are merged
        // exactly below. A leftover pair and block follow.
        let (mut c1, mut c2, mut ci) = (neg, neg, _mm256_set1_ps(0.0));
        let mut kidx = at!(jlo + 1);
        let (a, z) = (jlo + 1, jhi);
        let z4 = a + (z - a) / 4 * 4;
        macro_rules! groups {
            ($k:literal, $v:expr) => {
                $v[a..z4].as_chunks::<$k>().0.iter()
            };
            ($k:literal, mut $v:expr) => {
                $v[a..z4].as_chunks_mut::<$k>().0.iter_mut()
            };
        }
        // Two blocks (`$i` and `$i + 1` of the streams given) into the two chains.
        macro_rules! two {
            ($c:ident, $s:ident, $row:ident, $rb:ident, $lv:ident, $rn:ident, $ro:ident,
             $sr:ident, $ir:ident, $i:expr) => {{
                let (i0, i1) = ($i, $i + 1);
                let (c_0, c_1) = $c.split_at_mut(i1);
                let (s_0, s_1) = $s.split_at_mut(i1);
                let (row_0, row_1) = $row.split_at_mut(i1);
                let (rb_0, rb_1) = $rb.split_at_mut(i1);
                let sv0 = update!(&mut c_0[i0], &mut s_0[i0], &$lv[i0], &$rn[i0], &$ro[i0]);
                let sv1 = update!(&mut c_1[0], &mut s_1[0], &$lv[i1], &$rn[i1], &$ro[i1]);
                score!(
                    &mut row_0[i0],
                    &mut rb_0[i0],
                    &$sr[i0],
                    &$ir[i0],
                    sv0,
                    kidx,
                    false
                );
                let k1 = _mm256_add_ps(kidx, eight);
                score!(
                    &mut row_1[0],
                    &mut rb_1[0],
                    &$sr[i1],
                    &$ir[i1],
                    sv1,
                    k1,
                    false,
                    c1,
                    c2,
                    ci
                );
                kidx = _mm256_add_ps(k1, eight);
            }};
        }
        let streams = groups!(4, mut cx)
            .zip(groups!(4, mut s))
            .zip(groups!(4, mut row))
            .zip(groups!(4, mut rb))
            .zip(groups!(4, leave))
            .zip(groups!(4, rn).zip(groups!(4, ro)))
            .zip(groups!(4, sr).zip(groups!(4, ir)));
        for ((((((c_b, s_b), row_b), rb_b), lv_b), (rn_b, ro_b)), (sr_b, ir_b)) in streams {
            two!(c_b, s_b, row_b, rb_b, lv_b, rn_b, ro_b, sr_b, ir_b, 0);
            two!(c_b, s_b, row_b, rb_b, lv_b, rn_b, ro_b, sr_b, ir_b, 2);
        }
        let mut j = z4;
        if j + 2 <= z {
            two!(cx, s, row, rb, leave, rn, ro, sr, ir, j);
            j += 2;
        }
        if j < z {
            let sv = update!(&mut cx[j], &mut s[j], &leave[j], &rn[j], &ro[j]);
            score!(&mut row[j], &mut rb[j], &sr[j], &ir[j], sv, kidx, false);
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
        update!(&mut cx[j], &mut s[j], &leave[j], &rn[j], &ro[j]);
        store(&mut row[j], neg);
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

/// [`super::pixel_pass`] through this module's AVX2 version. Only [`sweep_row`] makes one,
/// after checking the CPU.
#[derive(Clone, Copy)]
struct Avx2(());

impl super::PixelPass for Avx2 {
    type Lanes = Lanes;

    #[inline(always)]
    fn run<const MOVE: bool, const SAD: bool, const CENTRED: bool>(
        self,
        cx: &mut [f32],
        s: &mut [f32],
        row: &mut [f32],
        rb: &mut [f32],
        st: &Streams<'_>,
        sc: &PixelScore,
    ) -> Lanes {
        // SAFETY: an `Avx2` exists only inside `sweep_row`'s feature check.
        unsafe { pixel_pass::<MOVE, SAD, CENTRED>(cx, s, row, rb, st, sc) }
    }

    #[inline(always)]
    fn finish(self, lanes: Lanes) -> Option<Peak> {
        // SAFETY: as in `run`.
        unsafe { finish(lanes) }
    }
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
    super::sweep_row_with(Avx2(()), col, delta, lay, terms, s, ring, t, out);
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
}
