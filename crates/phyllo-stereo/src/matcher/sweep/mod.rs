//! The row sweep: per pixel one pass over its disparities that moves the column sums, forms
//! the window sums and scores, keeps the right pixels' best scores and the left pixel's peak
//! (lane by lane), then the peak's neighbours, second best and left-right candidates. The
//! portable code here is the definition; [`avx2`] is the same arithmetic in the same order
//! with AVX2 intrinsics, picked at run time, and tested bit for bit against it.

#[cfg(target_arch = "x86_64")]
mod avx2;

use super::{Kernel, Layout, Peaks};

pub(super) struct RowOut<'a> {
    /// Per left pixel x.
    pub(super) peaks: &'a mut Peaks,
    /// Right-to-left search: per reversed right index `w − 1 − xr`, the best score.
    pub(super) rb: &'a mut [f32],
}

/// The rows entering and leaving the window when it moves down one row.
pub(super) struct RowDelta<'a> {
    pub(super) l_new: &'a [f32],
    pub(super) r_new: &'a [f32],
    pub(super) l_old: &'a [f32],
    pub(super) r_old: &'a [f32],
}

/// Per-pixel factors of the score `(S − a_L·s_R) · b_L · i_R`.
pub(super) struct ScoreTerms<'a> {
    pub(super) a_left: &'a [f32],
    pub(super) b_left: &'a [f32],
    pub(super) s_right_rev: &'a [f32],
    pub(super) i_right_rev: &'a [f32],
    /// ZNCC: the score subtracts the means.
    pub(super) centred: bool,
    /// SAD (the column sums of the zero padding are not zero, see [`zero_blocks_from`]).
    pub(super) sad: bool,
}

/// Sweeps one row: moves every column's window down one row (when `delta` is given), runs
/// the horizontal window sums, scores, the right-to-left maxima, the left peak with its
/// neighbours and second best, and for the left-right check the best score among the right
/// pixel's candidates within `t` disparities of the left peak.
///
/// Per pixel there is one pass over the disparities, eight at a time ([`pixel_pass`]): the
/// column and window sums, the score, the right maxima and the left peak, all in one loop.
/// `ring` holds the score rows of the last few pixels (see [`Ring`]), so the left-right check
/// needs no per-disparity index tracking.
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
    kernel: Kernel,
) {
    #[cfg(target_arch = "x86_64")]
    if kernel == Kernel::Auto && avx2::sweep_row(col, delta, lay, terms, s, ring, t, out) {
        return;
    }
    #[cfg(not(target_arch = "x86_64"))]
    let _ = kernel;
    sweep_row_portable(col, delta, lay, terms, s, ring, t, out);
}

/// [`sweep_row`] with the portable pass, for any CPU: the definition that the AVX2 sweep
/// (`avx2::sweep_avx2`) follows step for step.
#[allow(clippy::too_many_arguments, reason = "one row's buffers")]
fn sweep_row_portable(
    col: &mut [f32],
    delta: Option<&RowDelta<'_>>,
    lay: Layout,
    terms: &ScoreTerms<'_>,
    s: &mut [f32],
    ring: &mut [f32],
    t: usize,
    out: &mut RowOut<'_>,
) {
    let (w, n) = (lay.w, lay.n);
    let geo = Ring::new(lay.stride, t);
    // A pixel's peak is found one pixel later, when its pass has long finished, so that the
    // next pass need not wait for it; its left-right check `lag` pixels later, when the
    // scores of its right neighbours are all known and its own peak was recorded an
    // iteration before (so that the check does not wait for that either).
    let lag = t + 2;
    let stride = lay.stride;
    let sad = terms.sad;
    s.fill(0.0);
    ring.fill(f32::NEG_INFINITY);
    out.rb.fill(f32::NEG_INFINITY);
    out.peaks.reset();
    let zeros = vec![0.0f32; stride];
    let mut last_xc = None;
    // The last pixel passed, waiting for its peak.
    let mut pending: Option<Pending> = None;
    for x in 0..w {
        // Column x's window moves down one row (the entering row added, the leaving one
        // dropped); column x − 2n − 1 leaves the horizontal window.
        let rbase = lay.base(x);
        let (ln, lo_v, rn, ro) = match delta {
            Some(dl) => (
                dl.l_new[x],
                dl.l_old[x],
                &dl.r_new[rbase..rbase + stride],
                &dl.r_old[rbase..rbase + stride],
            ),
            None => (0.0, 0.0, &zeros[..], &zeros[..]),
        };
        let (head, tail) = col.split_at_mut(x * stride);
        let cx = &mut tail[..stride];
        let leave: &[f32] = if x > 2 * n {
            &head[(x - 2 * n - 1) * stride..(x - 2 * n) * stride]
        } else {
            &zeros
        };
        if x < 2 * n {
            move_columns(cx, s, leave, rn, ro, ln, lo_v, sad);
            continue;
        }
        let xc = x - n;
        last_xc = Some(xc);
        let at = geo.row_start(xc);
        let row = &mut ring[at..at + stride];
        let passed = if let Some((lo, hi)) = lay.index_range(xc) {
            let b = lay.base(xc);
            let st = Streams {
                leave,
                rn,
                ro,
                sr: &terms.s_right_rev[b..b + stride],
                ir: &terms.i_right_rev[b..b + stride],
            };
            let sc = PixelScore {
                ln,
                lo: lo_v,
                a_l: terms.a_left[xc],
                b_l: terms.b_left[xc],
                lo_i: lo,
                hi_i: hi,
                skip_from: zero_blocks_from(x, lay.d_min, stride / 8, terms.sad),
            };
            let rbs = &mut out.rb[b..b + stride];
            let lanes = match (delta.is_some(), sad, terms.centred) {
                (false, _, true) => pixel_pass::<false, false, true>(cx, s, row, rbs, &st, &sc),
                (false, _, false) => pixel_pass::<false, false, false>(cx, s, row, rbs, &st, &sc),
                (true, true, _) => pixel_pass::<true, true, false>(cx, s, row, rbs, &st, &sc),
                (true, false, true) => pixel_pass::<true, false, true>(cx, s, row, rbs, &st, &sc),
                (true, false, false) => pixel_pass::<true, false, false>(cx, s, row, rbs, &st, &sc),
            };
            Some(Pending {
                xc,
                at,
                lanes,
                lo,
                hi,
            })
        } else {
            row.fill(f32::NEG_INFINITY);
            move_columns(cx, s, leave, rn, ro, ln, lo_v, sad);
            None
        };
        if let Some(p) = pending.take() {
            finish_pixel(ring, stride, p, out);
        }
        pending = passed;
        if xc >= lag {
            lr_candidates(ring, geo, t, xc - lag, xc, out);
        }
    }
    if let Some(p) = pending.take() {
        finish_pixel(ring, stride, p, out);
    }
    // The last pixels' checks: their right neighbours beyond the last pixel were never scored.
    if let Some(last) = last_xc {
        for x0 in (last + 1).saturating_sub(lag)..=last {
            lr_candidates(ring, geo, t, x0, last, out);
        }
    }
}

/// Where the sweep keeps the score rows of the last pixels for a left-right tolerance of `t`
/// disparities: at least those of the 2t + 1 candidates of the pixel being checked, `t + 2`
/// pixels back, and of the two pixels after them (the one whose peak is being found and the
/// one being scored). The AVX2 sweep, which finds peaks and checks eight pixels at a time,
/// needs more: see [`Ring::new`]. Pixel x's row is in slot `x mod slots`, `slots` a power of
/// two. Rows start on a cache line and are at least `t` floats apart, with `t` floats before
/// the first: the floats between rows stay −∞, so that a candidate up to `t` disparities
/// outside the row reads −∞ and needs no test.
#[derive(Clone, Copy)]
pub(super) struct Ring {
    slots: usize,
    /// Floats from one row's start to the next.
    pitch: usize,
    /// The first row's start.
    lead: usize,
}

impl Ring {
    /// The ring for rows of `stride` floats and tolerance `t`. The AVX2 sweep checks pixels
    /// in groups of eight, as soon as the eight's candidates are all scored and their peaks
    /// found. A pixel at a time, that is at most `lag = 8·⌈(7 + max(t, 1))/8⌉` pixels behind
    /// the pixel just scored, and the group's candidates reach `t` further back: `lag + t + 1`
    /// rows. Eight pixels at a time ([`avx2`]'s `pass8`), seven more pixels are scored before
    /// the check, so it keeps `lag + t + 8` rows (32 for 2 ≤ t ≤ 8); for t ≤ 1 `pass8` splits
    /// the check around its passes instead, and 16 rows do. More than the portable sweep's
    /// 2t + 3 either way.
    pub(super) fn new(stride: usize, t: usize) -> Self {
        let guard = t.max(1);
        let lag = (7 + t.max(1)).next_multiple_of(8);
        let rows = if t <= 1 { lag + t + 1 } else { lag + t + 8 };
        Self {
            slots: rows.next_power_of_two(),
            pitch: (stride + guard).next_multiple_of(16),
            lead: guard.next_multiple_of(16),
        }
    }

    /// The floats the ring takes.
    pub(super) fn len(&self) -> usize {
        self.lead + self.slots * self.pitch
    }

    /// Where pixel x's row starts.
    #[inline(always)]
    fn row_start(&self, x: usize) -> usize {
        self.lead + (x & (self.slots - 1)) * self.pitch
    }
}

/// A pixel whose pass has run and whose peak is still to be found.
struct Pending {
    xc: usize,
    /// Where its score row starts in the ring.
    at: usize,
    lanes: LanePeaks,
    /// Its valid disparity indices `lo..=hi`.
    lo: usize,
    hi: usize,
}

/// Finds and records the peak of a pixel passed earlier.
#[inline(always)]
fn finish_pixel(ring: &[f32], stride: usize, p: Pending, out: &mut RowOut<'_>) {
    let Pending {
        xc,
        at,
        lanes,
        lo,
        hi,
    } = p;
    if let Some(peak) = finish_peak(lanes) {
        record_peak(out, xc, &ring[at..at + stride], &peak, lo, hi);
    }
}

/// The read-only streams of one pixel's pass, all `stride` long: the column leaving the
/// horizontal window, the right rows entering and leaving the vertical window, and the right
/// windows' score factors.
pub(super) struct Streams<'a> {
    leave: &'a [f32],
    rn: &'a [f32],
    ro: &'a [f32],
    sr: &'a [f32],
    ir: &'a [f32],
}

/// One pixel's scalars for its pass: the left values entering and leaving the column, its
/// score factors, its valid disparity indices `lo_i..=hi_i`, and the block from which on
/// (when beyond `hi_i`) the pass leaves the buffers alone, see [`zero_blocks_from`].
pub(super) struct PixelScore {
    ln: f32,
    lo: f32,
    a_l: f32,
    b_l: f32,
    lo_i: usize,
    hi_i: usize,
    skip_from: usize,
}

/// The first block of disparity indices whose column sums at entering column `x` are all
/// zero and stay zero, for the product criteria (not SAD): every disparity of the block
/// exceeds x, so the right pixel x − d lies in the zero padding of the right rows, and so does
/// that of every column before x. Their window sums are then zero too (a row starts them at
/// zero), and no pixel up to x scores them, so the pass need not move them; their score rows
/// in the ring keep the −∞ the row started with (pixels further left skip more). For the
/// left image border this saves about a tenth of all blocks on Jadeplant-Q and full Aloe.
fn zero_blocks_from(x: usize, d_min: i32, nb: usize, sad: bool) -> usize {
    if sad {
        return nb;
    }
    match usize::try_from(x as i64 - i64::from(d_min)) {
        Ok(v) => (v / 8 + 1).min(nb),
        Err(_) => 0,
    }
}

/// One pixel pass's buffers cut into eight-lane blocks, all as many as `cx` has.
pub(super) struct Blocks<'a> {
    pub(super) cx: &'a mut [[f32; 8]],
    pub(super) s: &'a mut [[f32; 8]],
    pub(super) row: &'a mut [[f32; 8]],
    pub(super) rb: &'a mut [[f32; 8]],
    pub(super) leave: &'a [[f32; 8]],
    pub(super) rn: &'a [[f32; 8]],
    pub(super) ro: &'a [[f32; 8]],
    pub(super) sr: &'a [[f32; 8]],
    pub(super) ir: &'a [[f32; 8]],
}

impl<'a> Blocks<'a> {
    #[inline(always)]
    pub(super) fn new(
        cx: &'a mut [f32],
        s: &'a mut [f32],
        row: &'a mut [f32],
        rb: &'a mut [f32],
        st: &Streams<'a>,
    ) -> Self {
        let (cx, _) = cx.as_chunks_mut::<8>();
        let nb = cx.len();
        Self {
            cx,
            s: &mut s.as_chunks_mut::<8>().0[..nb],
            row: &mut row.as_chunks_mut::<8>().0[..nb],
            rb: &mut rb.as_chunks_mut::<8>().0[..nb],
            leave: &st.leave.as_chunks::<8>().0[..nb],
            rn: &st.rn.as_chunks::<8>().0[..nb],
            ro: &st.ro.as_chunks::<8>().0[..nb],
            sr: &st.sr.as_chunks::<8>().0[..nb],
            ir: &st.ir.as_chunks::<8>().0[..nb],
        }
    }
}

/// Column and horizontal window updates only (disparities that are not scored here).
#[allow(clippy::too_many_arguments, reason = "the loop's streams")]
#[inline(always)]
fn move_columns(
    cx: &mut [f32],
    s: &mut [f32],
    leave: &[f32],
    rn: &[f32],
    ro: &[f32],
    ln: f32,
    lo: f32,
    sad: bool,
) {
    let len = cx.len();
    let (s, leave, rn, ro) = (&mut s[..len], &leave[..len], &rn[..len], &ro[..len]);
    for k in 0..len {
        let c = if sad {
            cx[k] + ((ln - rn[k]).abs() - (lo - ro[k]).abs())
        } else {
            (-lo).mul_add(ro[k], ln.mul_add(rn[k], cx[k]))
        };
        cx[k] = c;
        s[k] += c - leave[k];
    }
}

/// Lane-wise maximum written as a compare and select, which compiles to one `max`
/// instruction (`f32::max` adds NaN handling; scores are never NaN).
#[inline(always)]
fn vmax(a: f32, b: f32) -> f32 {
    if a > b { a } else { b }
}

/// One pixel's pass over its disparities, eight lanes at a time and all in one loop: the
/// column moves down a row (`MOVE`), the horizontal window sum, the score into `row`, the
/// right-to-left maxima `rb`, and each lane's best, second best (the two largest of its
/// scores, a tie counted twice) and the first index of its best, for [`finish_peak`].
/// Disparities outside `lo_i..=hi_i` are moved but not scored (−∞ in `row`).
#[inline(always)]
fn pixel_pass<const MOVE: bool, const SAD: bool, const CENTRED: bool>(
    cx: &mut [f32],
    s: &mut [f32],
    row: &mut [f32],
    rb: &mut [f32],
    st: &Streams<'_>,
    sc: &PixelScore,
) -> LanePeaks {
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
    let (ln, lo, a_l, b_l) = (sc.ln, sc.lo, sc.a_l, sc.b_l);
    let (jlo, jhi) = (sc.lo_i / 8, sc.hi_i / 8);
    let mut b1 = [f32::NEG_INFINITY; 8];
    let mut b2 = [f32::NEG_INFINITY; 8];
    let mut bi = [0i32; 8];
    // Blocks beyond the scored ones from `skip_from` on are left alone.
    let end = if jlo > jhi || jhi >= nb {
        nb
    } else {
        sc.skip_from.clamp(jhi + 1, nb)
    };
    for j in 0..end {
        let mut sv = [0.0f32; 8];
        for k in 0..8 {
            let c = if MOVE {
                if SAD {
                    cx[j][k] + ((ln - rn[j][k]).abs() - (lo - ro[j][k]).abs())
                } else {
                    (-lo).mul_add(ro[j][k], ln.mul_add(rn[j][k], cx[j][k]))
                }
            } else {
                cx[j][k]
            };
            if MOVE {
                cx[j][k] = c;
            }
            sv[k] = s[j][k] + c - leave[j][k];
            s[j][k] = sv[k];
        }
        if j < jlo || j > jhi {
            row[j] = [f32::NEG_INFINITY; 8];
            continue;
        }
        let mut v = [0.0f32; 8];
        for k in 0..8 {
            v[k] = if CENTRED {
                (sv[k] - a_l * sr[j][k]) * b_l * ir[j][k]
            } else {
                sv[k] * b_l * ir[j][k]
            };
        }
        if j == jlo || j == jhi {
            for (k, vk) in v.iter_mut().enumerate() {
                let i = 8 * j + k;
                if i < sc.lo_i || i > sc.hi_i {
                    *vk = f32::NEG_INFINITY;
                }
            }
        }
        row[j] = v;
        let base = (8 * j) as i32;
        for k in 0..8 {
            rb[j][k] = vmax(rb[j][k], v[k]);
            let lower = if v[k] < b1[k] { v[k] } else { b1[k] };
            b2[k] = vmax(b2[k], lower);
            bi[k] = if v[k] > b1[k] { base + k as i32 } else { bi[k] };
            b1[k] = vmax(v[k], b1[k]);
        }
    }
    LanePeaks { b1, b2, bi }
}

/// One pixel pass's lane peaks (lane `k` holds the indices `k mod 8`): each lane's best,
/// second best, and the first index of its best.
#[derive(Clone, Copy)]
struct LanePeaks {
    b1: [f32; 8],
    b2: [f32; 8],
    bi: [i32; 8],
}

/// The row's peak from its lane peaks (see [`pixel_pass`]); `None` when no disparity was
/// scored. The index is the first that scores the best. The second best — the best score at
/// least 2 indices from the peak — is the best lane value over all lanes, except that a lane
/// whose best sits next to or at the peak contributes its second best instead (its other
/// entries lie ≥ 7 indices from the peak).
#[inline(always)]
fn finish_peak(lanes: LanePeaks) -> Option<Peak> {
    let LanePeaks { b1, b2, bi } = lanes;
    let best = b1.iter().copied().fold(f32::NEG_INFINITY, vmax);
    if !best.is_finite() {
        return None;
    }
    let mut index = i32::MAX;
    for k in 0..8 {
        if b1[k] == best {
            index = index.min(bi[k]);
        }
    }
    let mut second = f32::NEG_INFINITY;
    for k in 0..8 {
        let near = (bi[k] - index).abs() <= 1;
        second = vmax(second, if near { b2[k] } else { b1[k] });
    }
    Some(Peak {
        best,
        index: index as usize,
        second,
    })
}

/// For pixel `x0` with left peak `d0`: the best score of its right pixel `x0 − d0` among the
/// candidates `(x0 + k, d0 + k)`, |k| ≤ t, that lie at or before pixel `x_last` (k = 0 is
/// the pixel's own peak). Candidates outside the disparity range read the −∞ between the
/// ring's rows.
#[inline(always)]
fn lr_candidates(
    ring: &[f32],
    geo: Ring,
    t: usize,
    x0: usize,
    x_last: usize,
    out: &mut RowOut<'_>,
) {
    let Ok(d0) = usize::try_from(out.peaks.index[x0]) else {
        return;
    };
    // Candidate k (0..=2t) is (x0 + k − t, d0 + k − t); it exists for x0 + k ≥ t and
    // x0 + k − t ≤ x_last. A row's start is at least t floats into the ring.
    let k_lo = t.saturating_sub(x0);
    let k_hi = (2 * t + 1).min(x_last + t + 1 - x0);
    let mut v = f32::NEG_INFINITY;
    for k in k_lo..k_hi {
        // The pixel's own candidate is its peak.
        let r = if k == t {
            out.peaks.best[x0]
        } else {
            ring[geo.row_start(x0 + k - t) + d0 + k - t]
        };
        v = if r > v { r } else { v };
    }
    out.peaks.lr[x0] = v;
}

/// A score row's peak.
pub(super) struct Peak {
    best: f32,
    index: usize,
    /// The best score at least 2 indices from the peak.
    second: f32,
}
#[inline(always)]
fn record_peak(out: &mut RowOut<'_>, xc: usize, row: &[f32], peak: &Peak, lo: usize, hi: usize) {
    let bi = peak.index;
    let p = &mut out.peaks;
    p.index[xc] = bi as i32;
    p.best[xc] = peak.best;
    p.left_nb[xc] = if bi > lo { row[bi - 1] } else { f32::NAN };
    p.right_nb[xc] = if bi < hi { row[bi + 1] } else { f32::NAN };
    p.second[xc] = peak.second;
}

#[cfg(test)]
mod tests {
    use super::{LanePeaks, finish_peak, vmax};

    /// `finish_peak` from the lane peaks gives what its definition says, computed directly
    /// on the row: the best score, its first index, and the best score at least 2 indices
    /// away; rows with many ties and partly unscored (−∞) rows included.
    #[test]
    fn peak_from_lanes_is_the_row_peak() {
        let mut seed = 0x9e37_79b9_u64;
        let mut next = |m: u64| {
            seed ^= seed << 13;
            seed ^= seed >> 7;
            seed ^= seed << 17;
            seed % m
        };
        for trial in 0..4000 {
            let len = 8 * (1 + next(6) as usize);
            let lo = next(len as u64) as usize;
            let hi = lo + next((len - lo) as u64) as usize;
            let levels = 2 + next(if trial % 2 == 0 { 3 } else { 40 });
            let row: Vec<f32> = (0..len)
                .map(|i| {
                    if (lo..=hi).contains(&i) {
                        next(levels) as f32
                    } else {
                        f32::NEG_INFINITY
                    }
                })
                .collect();
            let (mut b1, mut b2) = ([f32::NEG_INFINITY; 8], [f32::NEG_INFINITY; 8]);
            let mut bi = [0i32; 8];
            for (i, &v) in row.iter().enumerate() {
                let k = i % 8;
                b2[k] = vmax(b2[k], if v < b1[k] { v } else { b1[k] });
                if v > b1[k] {
                    bi[k] = i as i32;
                }
                b1[k] = vmax(v, b1[k]);
            }
            let peak = finish_peak(LanePeaks { b1, b2, bi }).expect("a scored row has a peak");
            let best = row.iter().copied().fold(f32::NEG_INFINITY, vmax);
            let index = row
                .iter()
                .position(|&v| v == best)
                .expect("the best is in the row");
            let second = row
                .iter()
                .enumerate()
                .filter(|(i, _)| i.abs_diff(index) >= 2)
                .map(|(_, &v)| v)
                .fold(f32::NEG_INFINITY, vmax);
            assert_eq!(
                (peak.best, peak.index, peak.second),
                (best, index, second),
                "row {row:?}"
            );
        }
        let unscored = LanePeaks {
            b1: [f32::NEG_INFINITY; 8],
            b2: [f32::NEG_INFINITY; 8],
            bi: [0; 8],
        };
        assert!(finish_peak(unscored).is_none());
    }
}
