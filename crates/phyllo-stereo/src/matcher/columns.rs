//! Column and window statistics of a band: per-column sums over the window's rows moved down
//! one row at a time, their box sums along a row, the score factors of each criterion, and the
//! per-disparity column sums of the products (or absolute differences) of the two images.

use multiversion::multiversion;

use super::{Criterion, Layout, Padded, RowStats};

/// Box sums along a row of per-column sums of both images (`[Σ L, Σ L², Σ R, Σ R²]` per
/// column): `Σ_{|k| ≤ n} col[x + k]` for `x ∈ [n, w − n)`, 0 elsewhere, into the left and
/// right row statistics. In f64 so that long rows do not drift; the four sums run side by
/// side in one vector.
#[multiversion(targets("x86_64+avx2+fma"))]
pub(super) fn box_rows(col: &[[f64; 4]], n: usize, left: &mut RowStats, right: &mut RowStats) {
    let w = col.len();
    for v in [
        &mut left.sum,
        &mut left.sum_sq,
        &mut right.sum,
        &mut right.sum_sq,
    ] {
        v.fill(0.0);
    }
    if w < 2 * n + 1 {
        return;
    }
    let (ls, lq) = (&mut left.sum[..w], &mut left.sum_sq[..w]);
    let (rs, rq) = (&mut right.sum[..w], &mut right.sum_sq[..w]);
    let mut s = [0.0f64; 4];
    for c in &col[..2 * n + 1] {
        for k in 0..4 {
            s[k] += c[k];
        }
    }
    let mut put = |x: usize, s: &[f64; 4]| {
        ls[x] = s[0] as f32;
        lq[x] = s[1] as f32;
        rs[x] = s[2] as f32;
        rq[x] = s[3] as f32;
    };
    put(n, &s);
    for x in n + 1..w - n {
        let (a, b) = (col[x + n], col[x - n - 1]);
        for k in 0..4 {
            s[k] += a[k] - b[k];
        }
        put(x, &s);
    }
}

/// The per-pixel score factors of a row, see [`ScoreTerms`] (the right ones not yet
/// reversed).
pub(super) struct Factors<'a> {
    pub(super) a_left: &'a mut [f32],
    pub(super) b_left: &'a mut [f32],
    pub(super) s_right: &'a mut [f32],
    pub(super) i_right: &'a mut [f32],
}

/// The score factors `(S − a_L·s_R)·b_L·i_R` of a row for the criterion, from the window
/// statistics of both images.
#[multiversion(targets("x86_64+avx2+fma"))]
pub(super) fn score_factors(
    criterion: Criterion,
    area: f32,
    ls: &RowStats,
    rs: &RowStats,
    f: Factors<'_>,
) {
    // 1/√v, or 0 for a flat window; written without a branch so that it vectorises.
    let inv_sqrt = |v: f32| {
        let r = 1.0 / v.sqrt();
        if v > 1e-6 * area { r } else { 0.0 }
    };
    let centred_sq = |sum: f32, sq: f32| sq - sum * sum / area;
    let Factors {
        a_left,
        b_left,
        s_right,
        i_right,
    } = f;
    match criterion {
        Criterion::C2 => {
            a_left.fill(0.0);
            s_right.fill(0.0);
            for (b, &sq) in b_left.iter_mut().zip(&ls.sum_sq) {
                *b = inv_sqrt(sq);
            }
            for (i, &sq) in i_right.iter_mut().zip(&rs.sum_sq) {
                *i = inv_sqrt(sq);
            }
        }
        Criterion::Zncc => {
            for (((a, b), &sum), &sq) in a_left
                .iter_mut()
                .zip(b_left.iter_mut())
                .zip(&ls.sum)
                .zip(&ls.sum_sq)
            {
                *a = sum / area;
                *b = inv_sqrt(centred_sq(sum, sq));
            }
            for (((s, i), &sum), &sq) in s_right
                .iter_mut()
                .zip(i_right.iter_mut())
                .zip(&rs.sum)
                .zip(&rs.sum_sq)
            {
                *s = sum;
                *i = inv_sqrt(centred_sq(sum, sq));
            }
        }
        Criterion::Sad => {
            a_left.fill(0.0);
            b_left.fill(-1.0);
            s_right.fill(0.0);
            i_right.fill(1.0);
        }
    }
}

/// Per-column sums `[Σ L, Σ L², Σ R, Σ R²]` over the 2m + 1 rows of a window, moved down one
/// row at a time (the entering rows added, the leaving ones subtracted; exact in f64 for 8-
/// and 16-bit images).
pub(super) struct ColumnSums {
    pub(super) c: Vec<[f64; 4]>,
}

/// `sign · [l, l², r, r²]`.
#[inline(always)]
fn row_terms(l: f32, r: f32, sign: f64) -> [f64; 4] {
    let (l, r) = (f64::from(l), f64::from(r));
    // Written out: `array::map` here is not inlined into the loops (a fifth of a match).
    [sign * l * 1.0, sign * l * l, sign * r * 1.0, sign * r * r]
}

/// `c += sign · [l, l², r, r²]` per column.
#[multiversion(targets("x86_64+avx2+fma"))]
fn add_rows(c: &mut [[f64; 4]], l: &[f32], r: &[f32], sign: f64) {
    for ((c, &l), &r) in c.iter_mut().zip(l).zip(r) {
        let t = row_terms(l, r, sign);
        for k in 0..4 {
            c[k] += t[k];
        }
    }
}

/// [`add_rows`] of the entering rows, then of the leaving ones (`[l_new, r_new, l_old,
/// r_old]`), in one pass: the same operations in the same order.
#[multiversion(targets("x86_64+avx2+fma"))]
fn move_rows(c: &mut [[f64; 4]], rows: [&[f32]; 4]) {
    let [l_new, r_new, l_old, r_old] = rows;
    for ((((c, &ln), &rn), &lo), &ro) in c.iter_mut().zip(l_new).zip(r_new).zip(l_old).zip(r_old) {
        let (tn, to) = (row_terms(ln, rn, 1.0), row_terms(lo, ro, -1.0));
        for k in 0..4 {
            c[k] = c[k] + tn[k] + to[k];
        }
    }
}

impl ColumnSums {
    /// The sums over rows `y − m ..= y + m`.
    pub(super) fn new(left: Padded<'_>, right: Padded<'_>, y: usize, m: usize) -> Self {
        let mut c = Self {
            c: vec![[0.0; 4]; left.zeros.len()],
        };
        for yy in y - m..=y + m {
            add_rows(&mut c.c, left.row(yy), right.row(yy), 1.0);
        }
        c
    }

    /// Moves the window from rows `y − 1 − m ..= y − 1 + m` to `y − m ..= y + m`.
    pub(super) fn advance(&mut self, left: Padded<'_>, right: Padded<'_>, y: usize, m: usize) {
        let (l_new, r_new) = (left.row(y + m), right.row(y + m));
        let (l_old, r_old) = (left.row(y - m - 1), right.row(y - m - 1));
        move_rows(&mut self.c, [l_new, r_new, l_old, r_old]);
    }
}

/// `row` reversed into `out`, `pad` floats in: `out` is `row.len() + 2·pad` long, and its
/// padding zero (the reversed, zero-padded right row that [`Layout`] describes).
#[multiversion(targets("x86_64+avx2+fma"))]
pub(super) fn reverse_into(row: &[f32], pad: usize, out: &mut [f32]) {
    for (o, &v) in out[pad..pad + row.len()].iter_mut().zip(row.iter().rev()) {
        *o = v;
    }
}

/// `col[x·D + di] += sign · p(l[x], r(x − d))` for every x and disparity.
#[multiversion(targets("x86_64+avx2+fma", "x86_64+sse4.2"))]
pub(super) fn update_columns(
    col: &mut [f32],
    lay: Layout,
    l: &[f32],
    r_rev: &[f32],
    sign: f32,
    sad: bool,
) {
    for (x, (cx, &lv)) in col.chunks_exact_mut(lay.stride).zip(l).enumerate() {
        let b = lay.base(x);
        let rr = &r_rev[b..b + lay.stride];
        if sad {
            for (c, &rv) in cx.iter_mut().zip(rr) {
                *c += sign * (lv - rv).abs();
            }
        } else {
            let k = sign * lv;
            for (c, &rv) in cx.iter_mut().zip(rr) {
                *c += k * rv;
            }
        }
    }
}
