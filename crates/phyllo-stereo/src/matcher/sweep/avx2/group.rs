//! Peaks and left-right checks of eight pixels at a time: the pixels' lane peaks transposed so
//! that each pixel's reduction is one lane, the neighbours and candidates gathered from the
//! ring (see the module docs of [`super`]).

use super::*;

/// The lane peaks and valid index ranges of a group of eight pixels `q..q + 8`, `q` a
/// multiple of 8, pixel `q + i` in slot `i`. A pixel that was not passed has best −∞ in
/// every lane.
pub(super) struct Group {
    pub(super) lanes: [Lanes; 8],
    pub(super) lo: [i32; 8],
    pub(super) hi: [i32; 8],
}

impl Group {
    /// No pixel passed.
    #[inline]
    #[target_feature(enable = "avx2,fma")]
    pub(super) fn new() -> Self {
        let neg = _mm256_set1_ps(f32::NEG_INFINITY);
        let none = Lanes {
            b1: neg,
            b2: neg,
            bi: _mm256_set1_ps(0.0),
        };
        Self {
            lanes: [none; 8],
            lo: [0; 8],
            hi: [0; 8],
        }
    }

    /// Slot `i` holds no pixel, or one that was not passed.
    #[inline]
    #[target_feature(enable = "avx2,fma")]
    pub(super) fn clear(&mut self, i: usize) {
        self.lanes[i].b1 = _mm256_set1_ps(f32::NEG_INFINITY);
    }
}

/// The 8 × 8 transpose: afterwards `r[k]` holds lane `k` of the eight vectors.
#[inline]
#[target_feature(enable = "avx2,fma")]
fn transpose8(r: &mut [__m256; 8]) {
    let t0 = _mm256_unpacklo_ps(r[0], r[1]);
    let t1 = _mm256_unpackhi_ps(r[0], r[1]);
    let t2 = _mm256_unpacklo_ps(r[2], r[3]);
    let t3 = _mm256_unpackhi_ps(r[2], r[3]);
    let t4 = _mm256_unpacklo_ps(r[4], r[5]);
    let t5 = _mm256_unpackhi_ps(r[4], r[5]);
    let t6 = _mm256_unpacklo_ps(r[6], r[7]);
    let t7 = _mm256_unpackhi_ps(r[6], r[7]);
    let s0 = _mm256_shuffle_ps::<0x44>(t0, t2);
    let s1 = _mm256_shuffle_ps::<0xee>(t0, t2);
    let s2 = _mm256_shuffle_ps::<0x44>(t1, t3);
    let s3 = _mm256_shuffle_ps::<0xee>(t1, t3);
    let s4 = _mm256_shuffle_ps::<0x44>(t4, t6);
    let s5 = _mm256_shuffle_ps::<0xee>(t4, t6);
    let s6 = _mm256_shuffle_ps::<0x44>(t5, t7);
    let s7 = _mm256_shuffle_ps::<0xee>(t5, t7);
    r[0] = _mm256_permute2f128_ps::<0x20>(s0, s4);
    r[1] = _mm256_permute2f128_ps::<0x20>(s1, s5);
    r[2] = _mm256_permute2f128_ps::<0x20>(s2, s6);
    r[3] = _mm256_permute2f128_ps::<0x20>(s3, s7);
    r[4] = _mm256_permute2f128_ps::<0x31>(s0, s4);
    r[5] = _mm256_permute2f128_ps::<0x31>(s1, s5);
    r[6] = _mm256_permute2f128_ps::<0x31>(s2, s6);
    r[7] = _mm256_permute2f128_ps::<0x31>(s3, s7);
}

/// Ring row starts `lead + (p mod slots)·pitch` of the pixels `p`.
#[inline]
#[target_feature(enable = "avx2,fma")]
fn row_starts(geo: Ring, p: __m256i) -> __m256i {
    // The ring is a few thousand floats: its offsets fit in i32.
    let slot = _mm256_and_si256(p, _mm256_set1_epi32((geo.slots - 1) as i32));
    _mm256_add_epi32(
        _mm256_set1_epi32(geo.lead as i32),
        _mm256_mullo_epi32(slot, _mm256_set1_epi32(geo.pitch as i32)),
    )
}

/// The pixels `q..q + 8` as i32 lanes.
#[inline]
#[target_feature(enable = "avx2,fma")]
fn pixels(q: usize) -> __m256i {
    // Rows are far narrower than 2³¹ pixels.
    _mm256_add_epi32(
        _mm256_set1_epi32(q as i32),
        _mm256_setr_epi32(0, 1, 2, 3, 4, 5, 6, 7),
    )
}

/// [`super::finish_pixel`] for the group of eight pixels `q..q + 8`, on its transposed lane
/// peaks: the same peak, first index and second best as [`super::finish_peak`] (the lanes
/// folded in the same order, so even the sign of a zero agrees), and the neighbours around
/// the peak from the ring, into the records. Eight pixels at once, without the serial chain
/// of horizontal reductions a pixel at a time needs.
///
/// # Safety
/// AVX2 and FMA; `ring` is the whole ring of `geo`, holding the rows of pixels `q..q + 8`;
/// `pk` holds pixels `q..q + 8`.
#[inline(never)]
#[target_feature(enable = "avx2,fma")]
pub(super) unsafe fn finish_group(q: usize, g: &Group, ring: *const f32, geo: Ring, pk: PeakPtrs) {
    let mut t1 = g.lanes.map(|l| l.b1);
    let mut t2 = g.lanes.map(|l| l.b2);
    let mut ti = g.lanes.map(|l| l.bi);
    transpose8(&mut t1);
    transpose8(&mut t2);
    transpose8(&mut ti);
    let neg = _mm256_set1_ps(f32::NEG_INFINITY);
    let big = _mm256_set1_ps(f32::MAX);
    let mut best = neg;
    for v in t1 {
        best = _mm256_max_ps(best, v);
    }
    let mut idx = big;
    for k in 0..8 {
        let at_best = _mm256_cmp_ps::<{ _CMP_EQ_OQ }>(t1[k], best);
        idx = _mm256_min_ps(idx, _mm256_blendv_ps(big, ti[k], at_best));
    }
    let mut second = neg;
    for k in 0..8 {
        let off = _mm256_andnot_ps(_mm256_set1_ps(-0.0), _mm256_sub_ps(ti[k], idx));
        let near = _mm256_cmp_ps::<{ _CMP_LE_OQ }>(off, _mm256_set1_ps(1.0));
        second = _mm256_max_ps(second, _mm256_blendv_ps(t1[k], t2[k], near));
    }
    let valid = _mm256_cmp_ps::<{ _CMP_GT_OQ }>(best, neg);
    let vi = _mm256_castps_si256(valid);
    // SAFETY: the group's arrays hold eight i32 each.
    let (lo, hi) = unsafe {
        (
            _mm256_loadu_si256(g.lo.as_ptr().cast()),
            _mm256_loadu_si256(g.hi.as_ptr().cast()),
        )
    };
    // The index is a small whole number in f32 (exact in i32); the clamp to lo..=hi, where
    // the peak lies, keeps the reads inside the row whatever the lanes say.
    let idx = _mm256_max_epi32(_mm256_min_epi32(_mm256_cvttps_epi32(idx), hi), lo);
    let at = _mm256_add_epi32(row_starts(geo, pixels(q)), idx);
    let one = _mm256_set1_epi32(1);
    let nan = _mm256_set1_ps(f32::NAN);
    let has_left = _mm256_and_si256(vi, _mm256_cmpgt_epi32(idx, lo));
    let has_right = _mm256_and_si256(vi, _mm256_cmpgt_epi32(hi, idx));
    // SAFETY: only lanes with a peak and a neighbour inside lo..=hi are read, from their
    // rows in the ring; the records hold pixels q..q + 8.
    unsafe {
        let left = _mm256_mask_i32gather_ps::<4>(
            nan,
            ring,
            _mm256_sub_epi32(at, one),
            _mm256_castsi256_ps(has_left),
        );
        let right = _mm256_mask_i32gather_ps::<4>(
            nan,
            ring,
            _mm256_add_epi32(at, one),
            _mm256_castsi256_ps(has_right),
        );
        _mm256_storeu_si256(
            pk.index.add(q).cast(),
            _mm256_blendv_epi8(_mm256_set1_epi32(-1), idx, vi),
        );
        _mm256_storeu_ps(pk.best.add(q), _mm256_blendv_ps(nan, best, valid));
        _mm256_storeu_ps(pk.left_nb.add(q), left);
        _mm256_storeu_ps(pk.right_nb.add(q), right);
        _mm256_storeu_ps(pk.second.add(q), _mm256_blendv_ps(nan, second, valid));
    }
}

/// [`super::lr_candidates`] for the eight pixels `c..c + 8`: for each pixel with a peak
/// `d0`, the largest of the candidates `(x0 + k − t, d0 + k − t)`, k = 0..=2t in that order
/// (k = t: its peak),
/// that lie in `0..=x_last`, into its record. Only the candidates `ks` (k = 0..=2t for the
/// whole check); `resume`: carry on from the maxima of the candidates before `ks`, which an
/// earlier call left in the records (the same maxima in the same order as one call).
///
/// # Safety
/// AVX2 and FMA; `ring` is the whole ring of `geo`, holding the rows of every candidate in
/// `ks` and `0..=x_last`; `pk` holds pixels `c..c + 8`, their peaks found.
#[inline(never)]
#[target_feature(enable = "avx2,fma")]
#[allow(clippy::too_many_arguments, reason = "a group's check and its part")]
pub(super) unsafe fn check_group(
    c: usize,
    x_last: usize,
    t: usize,
    ks: RangeInclusive<usize>,
    resume: bool,
    ring: *const f32,
    geo: Ring,
    pk: PeakPtrs,
) {
    // SAFETY: the records hold pixels c..c + 8.
    let d0 = unsafe { _mm256_loadu_si256(pk.index.add(c).cast()) };
    let has = _mm256_cmpgt_epi32(d0, _mm256_set1_epi32(-1));
    let x0 = pixels(c);
    // Pixels are far below 2³¹.
    let end = _mm256_set1_epi32(x_last as i32 + 1);
    let neg = _mm256_set1_ps(f32::NEG_INFINITY);
    // SAFETY (both): the records hold pixels c..c + 8.
    let mut v = if resume {
        unsafe { _mm256_loadu_ps(pk.lr.add(c)) }
    } else {
        neg
    };
    let own = unsafe { _mm256_loadu_ps(pk.best.add(c)) };
    for k in ks {
        if k == t {
            // The pixel's own candidate is its peak.
            v = _mm256_max_ps(_mm256_blendv_ps(neg, own, _mm256_castsi256_ps(has)), v);
            continue;
        }
        let off = _mm256_set1_epi32(k as i32 - t as i32);
        let p = _mm256_add_epi32(x0, off);
        let inside = _mm256_and_si256(
            _mm256_cmpgt_epi32(p, _mm256_set1_epi32(-1)),
            _mm256_cmpgt_epi32(end, p),
        );
        let ok = _mm256_and_si256(has, inside);
        let addr = _mm256_add_epi32(row_starts(geo, p), _mm256_add_epi32(d0, off));
        // SAFETY: only candidates of pixels with a peak, inside 0..=x_last, are read: their
        // rows are in the ring, and a candidate at most t floats outside its row reads the
        // ring's −∞ guard.
        let r = unsafe { _mm256_mask_i32gather_ps::<4>(neg, ring, addr, _mm256_castsi256_ps(ok)) };
        // `r > v ? r : v`, as the portable loop; a lane not read is −∞ and keeps v.
        v = _mm256_max_ps(r, v);
    }
    // SAFETY: as above.
    unsafe { _mm256_storeu_ps(pk.lr.add(c), v) };
}

/// The records of [`super::Peaks`] as pointers.
#[derive(Clone, Copy)]
pub(super) struct PeakPtrs {
    index: *mut i32,
    best: *mut f32,
    left_nb: *mut f32,
    right_nb: *mut f32,
    second: *mut f32,
    lr: *mut f32,
}

impl PeakPtrs {
    pub(super) fn new(p: &mut Peaks) -> Self {
        Self {
            index: p.index.as_mut_ptr(),
            best: p.best.as_mut_ptr(),
            left_nb: p.left_nb.as_mut_ptr(),
            right_nb: p.right_nb.as_mut_ptr(),
            second: p.second.as_mut_ptr(),
            lr: p.lr.as_mut_ptr(),
        }
    }
}
