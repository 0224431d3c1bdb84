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
//! Pixels whose whole disparity range is valid (most of them) are passed eight at a time
//! by [`pass8`], with the pass body inlined, so that the call, the register saves and the
//! set-up are paid once per eight pixels: with one disparity block per pixel a Jadeplant-Q
//! match still took 11 ms of its 25 (one thread), nearly all of it such per-pixel cost.
//! Peaks are found, and left-right checks made, for eight pixels at a time
//! ([`finish_group`], [`check_group`]): their lane peaks transposed so that each pixel's
//! reduction is one lane, and the neighbours and candidates gathered from the ring. A pixel
//! at a time, the horizontal reductions formed a serial chain of some forty cycles per
//! pixel. Measured with same-time A/B runs on an AMD EPYC (Zen 3), one thread, Jadeplant-Q:
//! the groups 4 %, `pass8` 5 %, the row outputs without masked stores 2.5 %, the index
//! update as a blend (AMD only, see [`blend_is_one_op`]) 1 %.
//! Unsafe code is limited to these pointer accesses, the intrinsics, and the call into this
//! module, which happens only after `is_x86_feature_detected!` confirmed AVX2 and FMA.
#![allow(unsafe_code, reason = "SIMD intrinsics; see the module docs")]

use std::arch::x86_64::{
    __cpuid, __m256, __m256i, _CMP_EQ_OQ, _CMP_GT_OQ, _CMP_LE_OQ, _mm256_add_epi32, _mm256_add_ps,
    _mm256_and_ps, _mm256_and_si256, _mm256_andnot_ps, _mm256_blendv_epi8, _mm256_blendv_ps,
    _mm256_castps_si256, _mm256_castsi256_ps, _mm256_cmp_ps, _mm256_cmpgt_epi32,
    _mm256_cvttps_epi32, _mm256_fmadd_ps, _mm256_fnmadd_ps, _mm256_loadu_ps, _mm256_loadu_si256,
    _mm256_mask_i32gather_ps, _mm256_max_epi32, _mm256_max_ps, _mm256_min_epi32, _mm256_min_ps,
    _mm256_mul_ps, _mm256_mullo_epi32, _mm256_permute2f128_ps, _mm256_set1_epi32, _mm256_set1_ps,
    _mm256_setr_epi32, _mm256_setr_ps, _mm256_shuffle_ps, _mm256_storeu_ps, _mm256_storeu_si256,
    _mm256_sub_epi32, _mm256_sub_ps, _mm256_unpackhi_ps, _mm256_unpacklo_ps,
};

use std::ops::RangeInclusive;
use std::sync::OnceLock;

use super::{Layout, Peaks, PixelScore, Ring, RowDelta, RowOut, ScoreTerms, zero_blocks_from};

mod group;

use group::{Group, PeakPtrs, check_group, finish_group};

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
pub(super) unsafe fn pixel_pass<
    const MOVE: bool,
    const SAD: bool,
    const CENTRED: bool,
    const BLEND: bool,
>(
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
    let mut lanes = std::mem::MaybeUninit::<Lanes>::uninit();
    // SAFETY: every stream holds 8·nb floats (checked above), the four written ones are
    // distinct unique borrows, and the caller promises the CPU features; the pass writes
    // the lanes.
    unsafe {
        pass::<MOVE, SAD, CENTRED, BLEND>(&p, sc, lanes.as_mut_ptr());
        lanes.assume_init()
    }
}

/// The pass itself, on pointers; its lane peaks into `out` (a slot of the pixel's group,
/// written in place rather than returned and copied).
///
/// # Safety
/// The CPU must support AVX2 and FMA, `p` must be as [`Ptrs`] describes, and `out` must
/// be writable.
#[target_feature(enable = "avx2,fma")]
#[inline(never)]
unsafe fn pass<const MOVE: bool, const SAD: bool, const CENTRED: bool, const BLEND: bool>(
    p: &Ptrs,
    sc: &PixelScore,
    out: *mut Lanes,
) {
    // SAFETY: as the caller promises.
    unsafe { pass_body::<MOVE, SAD, CENTRED, BLEND>(p, sc, out) }
}

/// The pixels of [`pass8`]: the left values entering and leaving their columns and their
/// score factors (each from the first pixel on, 8 floats), the column stride, the ring, and
/// the first pixel and the last disparity index.
struct Eight {
    ln: *const f32,
    lo: *const f32,
    a_l: *const f32,
    b_l: *const f32,
    stride: usize,
    ring: *mut f32,
    geo: Ring,
    xc: usize,
    hi: usize,
}

/// Eight neighbouring pixels' passes in one call, for pixels whose whole disparity range
/// is valid (so none of their blocks is skipped): pixel `e.xc + i` has the streams of the
/// first (`p0`) moved `i` columns on (`i·stride` floats for the column and the leaving
/// column, `i` floats back along the reversed right rows), its ring row, and its lane peaks
/// into slot `i` of `out`. The per-pixel set-up stays in registers and the sweep's state
/// out of the loop (about a sixth of the time a pixel took besides its blocks).
///
/// # Safety
/// AVX2 and FMA; each pixel's streams are as [`Ptrs`] describes (the entering and leaving
/// right rows are read only with `MOVE`), `e` holds eight floats from each of its pointers
/// and the ring of `e.geo`, and `out` is writable.
#[target_feature(enable = "avx2,fma")]
#[inline(never)]
unsafe fn pass8<const MOVE: bool, const SAD: bool, const CENTRED: bool, const BLEND: bool>(
    p0: &Ptrs,
    e: &Eight,
    out: *mut Group,
) {
    for i in 0..8 {
        // SAFETY: as the caller promises.
        unsafe {
            let p = Ptrs {
                cx: p0.cx.add(i * e.stride),
                s: p0.s,
                row: e.ring.add(e.geo.row_start(e.xc + i)),
                rb: p0.rb.sub(i),
                leave: p0.leave.add(i * e.stride),
                rn: if MOVE { p0.rn.sub(i) } else { p0.rn },
                ro: if MOVE { p0.ro.sub(i) } else { p0.ro },
                sr: p0.sr.sub(i),
                ir: p0.ir.sub(i),
                nb: p0.nb,
            };
            let sc = PixelScore {
                ln: *e.ln.add(i),
                lo: *e.lo.add(i),
                a_l: *e.a_l.add(i),
                b_l: *e.b_l.add(i),
                lo_i: 0,
                hi_i: e.hi,
                skip_from: p0.nb,
            };
            pass_body::<MOVE, SAD, CENTRED, BLEND>(&p, &sc, &raw mut (*out).lanes[i]);
            // Disparity indices are far below 2³¹.
            (*out).lo[i] = 0;
            (*out).hi[i] = e.hi as i32;
        }
    }
}

/// The body of [`pass`] and [`pass8`].
///
/// # Safety
/// As [`pass`].
// Not `#[target_feature]` (which rules out `inline(always)`): always inlined into the
// two callers, which are compiled for AVX2 and FMA, so the intrinsics are too.
#[inline(always)]
unsafe fn pass_body<const MOVE: bool, const SAD: bool, const CENTRED: bool, const BLEND: bool>(
    p: &Ptrs,
    sc: &PixelScore,
    out: *mut Lanes,
) {
    // SAFETY: the caller is compiled for AVX2 and FMA (so are the intrinsics, inlined into it)
    // and promises the rest: every `load` and `store` below touches block j < nb of a stream,
    // inside its 8·nb floats (`Ptrs`), stores go only to the four writable streams, which
    // nothing else borrows, and `out` is writable.
    unsafe {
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
        // The column and window updates of block `$j`; evaluates to its window sums.
        macro_rules! update {
            ($j:expr) => {{
                let o = 8 * $j;
                let mut c = load(cx.add(o));
                if MOVE {
                    if SAD {
                        let dn = _mm256_andnot_ps(sign, _mm256_sub_ps(ln, load(rn.add(o))));
                        let dp = _mm256_andnot_ps(sign, _mm256_sub_ps(lo, load(ro.add(o))));
                        c = _mm256_add_ps(c, _mm256_sub_ps(dn, dp));
                    } else {
                        c = _mm256_fnmadd_ps(
                            lo,
                            load(ro.add(o)),
                            _mm256_fmadd_ps(ln, load(rn.add(o)), c),
                        );
                    }
                    store(cx.add(o), c);
                }
                let sv = _mm256_sub_ps(_mm256_add_ps(load(s.add(o)), c), load(leave.add(o)));
                store(s.add(o), sv);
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
                    _mm256_sub_ps(sv, _mm256_mul_ps(a_l, load(sr.add(o))))
                } else {
                    sv
                };
                let mut v = _mm256_mul_ps(_mm256_mul_ps(num, b_l), load(ir.add(o)));
                if $edge {
                    let ok = _mm256_and_ps(
                        _mm256_cmp_ps::<{ _CMP_GT_OQ }>(kidx, _mm256_sub_ps(lo_f, _mm256_set1_ps(0.5))),
                        _mm256_cmp_ps::<{ _CMP_GT_OQ }>(_mm256_add_ps(hi_f, _mm256_set1_ps(0.5)), kidx),
                    );
                    v = _mm256_blendv_ps(neg, v, ok);
                }
                store(row.add(o), v);
                // max(a, b) is `a > b ? a : b`, as the portable `vmax`.
                let r = _mm256_max_ps(load(rb.add(o)), v);
                store(rb.add(o), r);
                $b2 = _mm256_max_ps($b2, _mm256_min_ps(v, $b1));
                // `v > b1 ? kidx : bi`: a blend where that is one operation (`BLEND`, AMD
                // Zen), else — the index rises from block to block and is ≥ 0 — an `and` and a
                // `max`, two single-uop operations where a blend takes three (Intel since Ice
                // Lake).
                let gt = _mm256_cmp_ps::<{ _CMP_GT_OQ }>(v, $b1);
                $bi = if BLEND {
                    _mm256_blendv_ps($bi, kidx, gt)
                } else {
                    _mm256_max_ps($bi, _mm256_and_ps(gt, kidx))
                };
                $b1 = _mm256_max_ps(v, $b1);
            }};
        }
        // A block outside lo_i..=hi_i: moved, scored −∞.
        macro_rules! outside {
            ($j:expr) => {{
                let j = $j;
                update!(j);
                store(row.add(8 * j), neg);
            }};
        }
        // Blocks wholly outside lo_i..=hi_i, the two edge blocks (masked), and the blocks between
        // them in separate loops, so that the hot loop has no branch.
        if jlo > jhi || jhi >= nb {
            for j in 0..nb {
                outside!(j);
            }
            out.write(Lanes { b1, b2, bi });
            return;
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
        // (Unmasked when `$full`: the range covers the whole block, as for most pixels.)
        macro_rules! edge {
            ($j:expr, $full:expr) => {{
                let j = $j;
                let sv = update!(j);
                if $full {
                    score!(j, sv, at!(j), false);
                } else {
                    score!(j, sv, at!(j), true);
                }
            }};
        }
        let top_full = sc.hi_i % 8 == 7;
        edge!(jlo, sc.lo_i.is_multiple_of(8) && (jhi > jlo || top_full));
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
            edge!(jhi, top_full);
        }
        // Blocks beyond the scored ones from `skip_from` on hold zeros and are left alone.
        for j in jhi + 1..sc.skip_from.clamp(jhi + 1, nb) {
            outside!(j);
        }
        out.write(Lanes { b1, b2, bi });
    }
}

/// One pixel pass's lane peaks: each lane's best, second best and the first index of its
/// best, for [`finish_group`].
#[derive(Clone, Copy)]
pub(super) struct Lanes {
    b1: __m256,
    b2: __m256,
    bi: __m256,
}

/// The pass for a row with or without a row delta, SAD or not, centred (ZNCC) or not.
fn pass_for<const BLEND: bool>(
    moved: bool,
    sad: bool,
    centred: bool,
) -> unsafe fn(&Ptrs, &PixelScore, *mut Lanes) {
    match (moved, sad, centred) {
        (false, _, true) => pass::<false, false, true, BLEND>,
        (false, _, false) => pass::<false, false, false, BLEND>,
        (true, true, _) => pass::<true, true, false, BLEND>,
        (true, false, true) => pass::<true, false, true, BLEND>,
        (true, false, false) => pass::<true, false, false, BLEND>,
    }
}

/// [`pass_for`] for [`pass8`].
fn pass8_for<const BLEND: bool>(
    moved: bool,
    sad: bool,
    centred: bool,
) -> unsafe fn(&Ptrs, &Eight, *mut Group) {
    match (moved, sad, centred) {
        (false, _, true) => pass8::<false, false, true, BLEND>,
        (false, _, false) => pass8::<false, false, false, BLEND>,
        (true, true, _) => pass8::<true, true, false, BLEND>,
        (true, false, true) => pass8::<true, false, true, BLEND>,
        (true, false, false) => pass8::<true, false, false, BLEND>,
    }
}

/// Whether a variable blend of 256 bits is a single operation: on AMD processors (Zen 1 to
/// 4), where the pass's index update then takes two operations instead of three (1 % of a
/// Jadeplant-Q match on Zen 3); on Intel since Ice Lake it takes three µops. From the CPU
/// vendor, read once.
fn blend_is_one_op() -> bool {
    static AMD: OnceLock<bool> = OnceLock::new();
    *AMD.get_or_init(|| {
        let v = __cpuid(0);
        [v.ebx, v.edx, v.ecx] == [0x6874_7541, 0x6974_6e65, 0x444d_4163] // "AuthenticAMD"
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
    unsafe { sweep_avx2(col, delta, lay, terms, s, ring, t, out, blend_is_one_op()) };
    true
}

/// [`super::sweep_row_portable`] on pointers: the same steps in the same order, so the same
/// bits (a test checks it), without the per-pixel slicing, bounds checks and stream structs
/// (7 % fewer instructions on Jadeplant-Q than the sweep on slices). Every buffer's length
/// is checked once per row against the largest offset the row uses. `blend`: the form of
/// the pass's index update ([`blend_is_one_op`]; both give the same bits).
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
    blend: bool,
) {
    let (w, nd, n, stride) = (lay.w, lay.nd, lay.n, lay.stride);
    let nb = stride / 8;
    let geo = Ring::new(stride, t);
    let sad = terms.sad;
    s.fill(0.0);
    ring.fill(f32::NEG_INFINITY);
    out.rb.fill(f32::NEG_INFINITY);
    let zeros = vec![0.0f32; stride];
    // The largest offset into a reversed right row: base(0) + stride. Base(w − 1) ≥ 0 as
    // the padding exceeds |d_min|.
    assert!(i64::try_from(lay.pad).is_ok_and(|p| p + i64::from(lay.d_min) >= 0));
    let rev = lay.base(0) + stride;
    assert!(nd <= stride && stride % 8 == 0 && w > 2 * n);
    assert!(col.len() >= w * stride && s.len() >= stride && ring.len() >= geo.len());
    assert!(out.rb.len() >= rev && out.peaks.len() >= w + 7);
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
    let zp = zeros.as_ptr();
    let (srp, irp) = (terms.s_right_rev.as_ptr(), terms.i_right_rev.as_ptr());
    let (alp, blp) = (terms.a_left.as_ptr(), terms.b_left.as_ptr());
    // Why the pointer arithmetic and accesses below are sound: x < w and xc < w, so columns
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
    let run = if blend {
        pass_for::<true>(delta.is_some(), sad, terms.centred)
    } else {
        pass_for::<false>(delta.is_some(), sad, terms.centred)
    };
    let run8 = if blend {
        pass8_for::<true>(delta.is_some(), sad, terms.centred)
    } else {
        pass8_for::<false>(delta.is_some(), sad, terms.centred)
    };
    // Whether the eight pixels from xc (in the row, their leaving columns too) all have
    // their whole disparity range valid: [`pass8`] takes them. The valid ranges are
    // intervals that move with the pixel, so the first and the last decide.
    let full = |xc: usize| lay.index_range(xc) == Some((0, nd - 1));
    let steady = |xc: usize| xc & 7 == 0 && xc > n && xc + 7 < w - n && full(xc) && full(xc + 7);
    // The streams of entering column x (pixel x − n) as a pass takes them, its ring row
    // still to be set: zeros for the leaving column before the row's first window, and for
    // the right rows of a band's first row. (Before pixel 0, x < n, the pixel's streams
    // point at pixel 0's: only the column streams are used there.)
    let streams = |x: usize| {
        let (b, rbase) = (lay.base(x.saturating_sub(n)), lay.base(x));
        let (rn, ro) = match rows {
            // SAFETY: rbase ≤ base(0), and the right rows hold base(0) + stride floats.
            Some((_, _, r_new, r_old)) => unsafe { (r_new.add(rbase), r_old.add(rbase)) },
            None => (zp, zp),
        };
        Ptrs {
            // SAFETY: x < w, and `col` holds w·stride floats.
            cx: unsafe { colp.add(x * stride) },
            s: sp,
            row: ringp,
            // SAFETY: b ≤ base(0), and `rb` holds base(0) + stride floats.
            rb: unsafe { rbp.add(b) },
            leave: if x > 2 * n {
                // SAFETY: x − 2n − 1 < x < w, a column of `col`.
                unsafe { colp.add((x - 2 * n - 1) * stride).cast_const() }
            } else {
                zp
            },
            rn,
            ro,
            // SAFETY (both): b ≤ base(0), and the factor rows hold base(0) + stride floats.
            sr: unsafe { srp.add(b) },
            ir: unsafe { irp.add(b) },
            nb,
        }
    };
    // Peaks are found for the pixels below `found`, and checked below `checked`, eight at a
    // time from the group of the first pixel: a group's peaks once its last pixel's pass is
    // a pixel behind (as in the portable sweep), its checks once the candidates of all its
    // pixels are scored ([`Ring::new`] keeps their rows).
    // Two groups: the one being passed, and the one before, whose peaks are found after the
    // pass of the next group's first pixel.
    let mut groups = [Group::new(), Group::new()];
    let mut found = n / 8 * 8;
    let mut checked = found;
    // The groups write every record from `found` to the end of the last pixel's group; the
    // rest get none.
    let groups_end = (w - n).next_multiple_of(8).max(found);
    out.peaks.reset_outside(found, groups_end);
    let pk = PeakPtrs::new(out.peaks);
    let mut last_xc = None;
    // At a group's first pixel `xc`, once the pixels up to `newest` are passed: the peaks of
    // the group before, and the checks of every group whose candidates are all scored.
    let next_group =
        |found: &mut usize, checked: &mut usize, xc: usize, newest: usize, g: &Group| {
            if xc == *found + 8 {
                // SAFETY: AVX2 and FMA (this function's features); the group's pixels
                // found..found + 8 were passed, their rows are in the ring, and the records
                // hold w + 7 pixels.
                unsafe { finish_group(*found, g, ringp, geo, pk) };
                *found = xc;
                while *checked + 8 <= *found && *checked + 7 + t <= newest {
                    // SAFETY: as above; the candidates of pixels checked..checked + 8 up to
                    // `newest` are scored and still in the ring (`Ring::new`).
                    unsafe { check_group(*checked, newest, t, 0..=2 * t, false, ringp, geo, pk) };
                    *checked += 8;
                }
            }
        };
    let mut x = 0;
    while x < w {
        let xc = x.wrapping_sub(n);
        if steady(xc) {
            let (ln, lo) = match rows {
                // SAFETY: x + 7 < w (a steady group), and the left rows hold w floats.
                Some((l_new, l_old, _, _)) => unsafe { (l_new.add(x), l_old.add(x)) },
                None => (zp, zp),
            };
            let p0 = streams(x);
            let e = Eight {
                ln,
                lo,
                // SAFETY (both): xc + 7 < w, and the factor rows hold w floats.
                a_l: unsafe { alp.add(xc) },
                b_l: unsafe { blp.add(xc) },
                stride,
                ring: ringp,
                geo,
                xc,
                hi: nd - 1,
            };
            if t <= 1 {
                // The group before is found and its left candidates taken before the eight
                // passes overwrite their rows, its right candidates after (which need the
                // row of this group's first pixel): so a ring of 16 rows does. For t ≤ 1
                // every group start checks the group before it, so none is left behind.
                assert!(xc == found + 8 && checked == found, "groups out of step");
                // SAFETY: AVX2 and FMA; the group before was passed and its rows are in
                // the ring; the records hold w + 7 pixels.
                unsafe { finish_group(found, &groups[(found >> 3) & 1], ringp, geo, pk) };
                // SAFETY: as above; its left candidates (up to xc − 1) are scored.
                unsafe { check_group(found, xc - 1, t, 0..=t, false, ringp, geo, pk) };
                // SAFETY: AVX2 and FMA; `p0` are pixel xc's streams and the seven next
                // pixels' lie `i` columns on inside the same buffers (a steady group), `e`
                // holds eight floats from each pointer, and the group slot is writable.
                unsafe { run8(&p0, &e, &raw mut groups[(xc >> 3) & 1]) };
                if t == 1 {
                    // SAFETY: as the first check; its right candidates (up to xc + 7) are
                    // now scored.
                    unsafe { check_group(found, xc + 7, t, 2..=2, true, ringp, geo, pk) };
                }
                (found, checked) = (xc, xc);
            } else {
                // SAFETY: as the `run8` above.
                unsafe { run8(&p0, &e, &raw mut groups[(xc >> 3) & 1]) };
                let g = &groups[(found >> 3) & 1];
                next_group(&mut found, &mut checked, xc, xc + 7, g);
            }
            last_xc = Some(xc + 7);
            x += 8;
            continue;
        }
        let (ln, lo_v) = match rows {
            // SAFETY: x < w, and the left rows hold w floats.
            Some((l_new, l_old, _, _)) => unsafe { (*l_new.add(x), *l_old.add(x)) },
            None => (0.0, 0.0),
        };
        let mut p = streams(x);
        let range = if x < 2 * n { None } else { lay.index_range(xc) };
        if range.is_none() {
            if x >= 2 * n {
                let at = geo.row_start(xc);
                for k in 0..stride {
                    // SAFETY: pixel xc's ring row is `stride` floats from row_start(xc).
                    unsafe { *ringp.add(at + k) = f32::NEG_INFINITY };
                }
            }
            // SAFETY: each stream of `p` holds `stride` floats (see `streams`), the two
            // written ones (column x, the window sums) are distinct from each other and
            // from the three read ones, and nothing else borrows them now.
            let (cx, s, leave, rn, ro) = unsafe {
                (
                    std::slice::from_raw_parts_mut(p.cx, stride),
                    std::slice::from_raw_parts_mut(p.s, stride),
                    std::slice::from_raw_parts(p.leave, stride),
                    std::slice::from_raw_parts(p.rn, stride),
                    std::slice::from_raw_parts(p.ro, stride),
                )
            };
            super::move_columns(cx, s, leave, rn, ro, ln, lo_v, sad);
            if x < 2 * n {
                x += 1;
                continue;
            }
        }
        last_xc = Some(xc);
        let group = &mut groups[(xc >> 3) & 1];
        let slot = xc & 7;
        if let Some((lo, hi)) = range {
            // SAFETY: row_start(xc) + stride lies inside the ring.
            p.row = unsafe { ringp.add(geo.row_start(xc)) };
            let sc = PixelScore {
                ln,
                lo: lo_v,
                // SAFETY (both): xc < w, and the factor rows hold w floats.
                a_l: unsafe { *alp.add(xc) },
                b_l: unsafe { *blp.add(xc) },
                lo_i: lo,
                hi_i: hi,
                skip_from: zero_blocks_from(x, lay.d_min, nb, sad),
            };
            // Disparity indices are far below 2³¹.
            (group.lo[slot], group.hi[slot]) = (lo as i32, hi as i32);
            // SAFETY: AVX2 and FMA; `p` is as `Ptrs` describes (see `streams`, its row
            // pixel xc's ring row) and the lane slot is writable.
            unsafe { run(&p, &sc, &raw mut group.lanes[slot]) };
        } else {
            group.clear(slot);
        }
        let g = &groups[(found >> 3) & 1];
        next_group(&mut found, &mut checked, xc, xc, g);
        x += 1;
    }
    // The last group (its slots past the last pixel emptied), and the last pixels' checks:
    // their candidates beyond the last pixel were never scored.
    if let Some(last) = last_xc {
        let group = &mut groups[(found >> 3) & 1];
        for i in last + 1 - found..8 {
            group.clear(i);
        }
        // SAFETY: AVX2 and FMA; the group's pixels were passed (the rest cleared), their
        // rows are in the ring, and the records hold w + 7 pixels.
        unsafe { finish_group(found, group, ringp, geo, pk) };
        while checked <= last {
            // SAFETY: as above; every candidate up to the last pixel is scored.
            unsafe { check_group(checked, last, t, 0..=2 * t, false, ringp, geo, pk) };
            checked += 8;
        }
    }
}

#[cfg(test)]
mod tests;
