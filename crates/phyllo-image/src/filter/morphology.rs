//! Binary and gray-level erosion, dilation, opening and closing with disc and rectangle
//! structuring elements.
//!
//! Border rule: the structuring element is clipped to the image; pixels outside neither erode
//! nor dilate (OpenCV's default border for `erode`/`dilate`). For `f32` images NaN is ignored
//! (it is the identity of the NaN-skipping `f32::min`/`max`).
//!
//! Algorithms: rectangles are separable; along rows the window extremum is built by doubling
//! spans (⌈log₂ k⌉ vectorised passes), down columns by van Herk (1992) / Gil & Werman (1993)
//! running extrema (three row operations per row, whatever the height). Discs are stacks of
//! row segments: per row the extrema over every half-width w ≤ r follow from
//! `E_{w+1}(x) = op(E_w(x − 1), E_w(x + 1))`, and each output pixel combines 2r + 1 of them
//! (O(r) vectorised operations per pixel). Binary discs larger than
//! `BINARY_DISC_GRAY_MAX_RADIUS` go through the exact distance transform instead (a pixel
//! survives erosion by the disc of radius r iff its squared distance to the nearest
//! background pixel exceeds r²), whose cost does not depend on r.

use rayon::prelude::*;

use super::distance::squared_distance_transform;
use crate::image::{Image, Mask, Pixel};
use crate::rows::{self, Extremum};

/// A structuring element centred on the pixel.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum Element {
    /// Offsets with dx² + dy² ≤ r².
    Disc {
        /// Radius in pixels.
        radius_px: usize,
    },
    /// A `(2·half_width + 1) × (2·half_height + 1)` rectangle.
    Rect {
        /// Half width in pixels.
        half_width: usize,
        /// Half height in pixels.
        half_height: usize,
    },
}

/// Pixel types with the order that gray morphology needs.
pub trait MorphPixel: Pixel {
    /// The smaller of two values.
    fn min_of(a: Self, b: Self) -> Self;
    /// The larger of two values.
    fn max_of(a: Self, b: Self) -> Self;
    /// The identity of `min_of` (padding for erosion).
    const MIN_IDENTITY: Self;
    /// The identity of `max_of` (padding for dilation).
    const MAX_IDENTITY: Self;
}

macro_rules! int_morph {
    ($($t:ty),*) => {$(
        impl MorphPixel for $t {
            #[inline(always)]
            fn min_of(a: Self, b: Self) -> Self { a.min(b) }
            #[inline(always)]
            fn max_of(a: Self, b: Self) -> Self { a.max(b) }
            const MIN_IDENTITY: Self = <$t>::MAX;
            const MAX_IDENTITY: Self = <$t>::MIN;
        }
    )*};
}
int_morph!(u8, u16);

impl MorphPixel for f32 {
    #[inline(always)]
    fn min_of(a: Self, b: Self) -> Self {
        a.min(b)
    }
    #[inline(always)]
    fn max_of(a: Self, b: Self) -> Self {
        a.max(b)
    }
    const MIN_IDENTITY: Self = f32::NAN;
    const MAX_IDENTITY: Self = f32::NAN;
}

#[derive(Clone, Copy)]
struct MinOp;
#[derive(Clone, Copy)]
struct MaxOp;

impl<T: MorphPixel> Extremum<T> for MinOp {
    #[inline(always)]
    fn op(a: T, b: T) -> T {
        T::min_of(a, b)
    }
    #[inline(always)]
    fn identity() -> T {
        T::MIN_IDENTITY
    }
}

impl<T: MorphPixel> Extremum<T> for MaxOp {
    #[inline(always)]
    fn op(a: T, b: T) -> T {
        T::max_of(a, b)
    }
    #[inline(always)]
    fn identity() -> T {
        T::MAX_IDENTITY
    }
}

/// Gray erosion: minimum over the element.
pub fn erode<T: MorphPixel>(image: &Image<T>, element: Element) -> Image<T> {
    apply::<T, MinOp>(image, element)
}

/// Gray dilation: maximum over the element.
pub fn dilate<T: MorphPixel>(image: &Image<T>, element: Element) -> Image<T> {
    apply::<T, MaxOp>(image, element)
}

/// Gray opening: erosion, then dilation.
pub fn open<T: MorphPixel>(image: &Image<T>, element: Element) -> Image<T> {
    dilate(&erode(image, element), element)
}

/// Gray closing: dilation, then erosion.
pub fn close<T: MorphPixel>(image: &Image<T>, element: Element) -> Image<T> {
    erode(&dilate(image, element), element)
}

fn apply<T: MorphPixel, O: Extremum<T>>(image: &Image<T>, element: Element) -> Image<T> {
    if image.is_empty() {
        return image.clone();
    }
    match element {
        Element::Rect {
            half_width,
            half_height,
        } => {
            let tmp = rows_window::<T, O>(image, half_width);
            columns_window::<T, O>(&tmp, half_height)
        }
        Element::Disc { radius_px } => disc::<T, O>(image, radius_px),
    }
}

/// Extremum over windows of `k` samples of `padded`, by doubling: after step j, `a[i]` holds
/// the extremum of `padded[i..i + 2^j]`; two overlapping spans then cover any `k`.
/// `out[x]` gets the window starting at `x`. Buffers `a`, `b` are scratch.
fn line_window<T: MorphPixel, O: Extremum<T>>(
    padded: &[T],
    k: usize,
    out: &mut [T],
    a: &mut Vec<T>,
    b: &mut Vec<T>,
) {
    a.clear();
    a.extend_from_slice(padded);
    b.clear();
    b.resize(padded.len(), O::identity());
    let mut span = 1;
    while span * 2 <= k {
        let valid = a.len() - span;
        rows::combine_pair::<T, O>(&mut b[..valid], &a[..valid], &a[span..span + valid]);
        std::mem::swap(a, b);
        a.truncate(valid);
        span *= 2;
    }
    let n = out.len();
    rows::combine_pair::<T, O>(out, &a[..n], &a[k - span..k - span + n]);
}

fn rows_window<T: MorphPixel, O: Extremum<T>>(image: &Image<T>, r: usize) -> Image<T> {
    let w = image.width();
    if r == 0 {
        return image.clone();
    }
    let mut out = Image::new(w, image.height(), O::identity());
    out.as_mut_slice()
        .par_chunks_mut(w * super::ROWS_PER_TASK)
        .enumerate()
        .for_each(|(band, o)| {
            let (mut a, mut b) = (Vec::new(), Vec::new());
            let mut padded = vec![O::identity(); w + 2 * r];
            for (i, row) in o.chunks_exact_mut(w).enumerate() {
                padded[r..r + w].copy_from_slice(image.row(band * super::ROWS_PER_TASK + i));
                line_window::<T, O>(&padded, 2 * r + 1, row, &mut a, &mut b);
            }
        });
    out
}

/// The window extremum down the columns: van Herk / Gil–Werman running extrema, computed a
/// whole row at a time (three row operations per row, whatever the height).
fn columns_window<T: MorphPixel, O: Extremum<T>>(image: &Image<T>, r: usize) -> Image<T> {
    let (w, h) = image.size();
    if r == 0 {
        return image.clone();
    }
    let k = 2 * r + 1;
    let len = h + 2 * r;
    let ident = vec![O::identity(); w];
    let at = |p: usize| {
        if p < r || p >= r + h {
            &ident[..]
        } else {
            image.row(p - r)
        }
    };
    let mut pre = vec![O::identity(); len * w];
    let mut suf = vec![O::identity(); len * w];
    for p in 0..len {
        let (a, b) = pre.split_at_mut(p * w);
        if p % k == 0 {
            b[..w].copy_from_slice(at(p));
        } else {
            rows::combine_pair::<T, O>(&mut b[..w], &a[(p - 1) * w..], at(p));
        }
    }
    for p in (0..len).rev() {
        let (a, b) = suf.split_at_mut((p + 1) * w);
        if p % k == k - 1 || p == len - 1 {
            a[p * w..].copy_from_slice(at(p));
        } else {
            rows::combine_pair::<T, O>(&mut a[p * w..], &b[..w], at(p));
        }
    }
    let mut out = Image::new(w, h, O::identity());
    out.as_mut_slice()
        .par_chunks_mut(w)
        .enumerate()
        .for_each(|(y, o)| {
            rows::combine_pair::<T, O>(
                o,
                &suf[y * w..(y + 1) * w],
                &pre[(y + 2 * r) * w..(y + 2 * r + 1) * w],
            );
        });
    out
}

/// Output rows per task of the gray disc filter: each task recomputes the row extrema of the
/// 2r rows around its band, so bands are larger than for other filters.
const DISC_ROWS_PER_TASK: usize = 64;

fn disc<T: MorphPixel, O: Extremum<T>>(image: &Image<T>, radius: usize) -> Image<T> {
    let (w, h) = image.size();
    let half = super::disc_half_widths(radius);
    let r = radius;
    let mut out = Image::new(w, h, O::identity());
    out.as_mut_slice()
        .par_chunks_mut(w * DISC_ROWS_PER_TASK)
        .enumerate()
        .for_each(|(band, o)| {
            let y0 = band * DISC_ROWS_PER_TASK;
            let y1 = y0 + o.len() / w;
            let src0 = y0.saturating_sub(r);
            let src1 = (y1 + r).min(h);
            // ext[((row − src0) · (r + 1) + hw) · w ..][..w]: extremum over [x − hw, x + hw].
            // Rows are padded with r identities on each side; the recurrence
            // E_{w+1}(x) = op(E_w(x − 1), E_w(x + 1)) is exact on the image columns because it
            // never looks further than r beyond them.
            let len = w + 2 * r;
            let mut ext = vec![O::identity(); (src1 - src0) * (r + 1) * w];
            let mut cur = vec![O::identity(); len];
            let mut next = vec![O::identity(); len];
            for sy in src0..src1 {
                let base = (sy - src0) * (r + 1) * w;
                cur.fill(O::identity());
                cur[r..r + w].copy_from_slice(image.row(sy));
                ext[base..base + w].copy_from_slice(image.row(sy));
                for hw in 1..=r {
                    next[0] = O::op(cur[0], cur[1.min(len - 1)]);
                    next[len - 1] = O::op(cur[len - 1], cur[len.saturating_sub(2)]);
                    if len > 2 {
                        rows::combine_pair::<T, O>(
                            &mut next[1..len - 1],
                            &cur[..len - 2],
                            &cur[2..],
                        );
                        if hw == 1 {
                            rows::combine_into::<T, O>(&mut next[1..len - 1], &cur[1..len - 1]);
                        }
                    }
                    std::mem::swap(&mut cur, &mut next);
                    ext[base + hw * w..base + (hw + 1) * w].copy_from_slice(&cur[r..r + w]);
                }
            }
            for (i, orow) in o.chunks_exact_mut(w).enumerate() {
                let y = y0 + i;
                for (dy_i, &hw) in half.iter().enumerate() {
                    let sy = y as isize + dy_i as isize - r as isize;
                    if sy < 0 || sy >= h as isize {
                        continue;
                    }
                    let at = ((sy as usize - src0) * (r + 1) + hw) * w;
                    rows::combine_into::<T, O>(orow, &ext[at..at + w]);
                }
            }
        });
    out
}

/// Binary discs up to this radius go through the 8-bit gray disc filter (vectorised, O(r)
/// per pixel, memory O(r²·width) per task); larger ones through the distance transform
/// (O(1) per pixel). Measured on 1280×960 masks: the gray path is faster up to well past
/// r = 30.
const BINARY_DISC_GRAY_MAX_RADIUS: usize = 48;

/// Binary erosion: a pixel stays foreground iff every in-image pixel under the element is.
pub fn erode_mask(mask: &Mask, element: Element) -> Mask {
    match element {
        Element::Disc { radius_px } if radius_px > BINARY_DISC_GRAY_MAX_RADIUS => {
            let r2 = (radius_px * radius_px) as f64;
            squared_distance_transform(mask).map(|d| d > r2)
        }
        _ => erode(&mask.map(u8::from), element).map(|v| v != 0),
    }
}

/// Binary dilation: a pixel becomes foreground iff any in-image pixel under the element is.
pub fn dilate_mask(mask: &Mask, element: Element) -> Mask {
    match element {
        Element::Disc { radius_px } if radius_px > BINARY_DISC_GRAY_MAX_RADIUS => {
            let r2 = (radius_px * radius_px) as f64;
            squared_distance_transform(&mask.map(|v| !v)).map(|d| d <= r2)
        }
        _ => dilate(&mask.map(u8::from), element).map(|v| v != 0),
    }
}

/// Binary opening: erosion, then dilation (removes specks smaller than the element).
pub fn open_mask(mask: &Mask, element: Element) -> Mask {
    dilate_mask(&erode_mask(mask, element), element)
}

/// Binary closing: dilation, then erosion (fills gaps smaller than the element).
pub fn close_mask(mask: &Mask, element: Element) -> Mask {
    erode_mask(&dilate_mask(mask, element), element)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::testutil::{SplitMix, random_mask};
    use proptest::prelude::*;

    fn offsets(element: Element) -> Vec<(isize, isize)> {
        match element {
            Element::Disc { radius_px } => {
                let r = radius_px as isize;
                (-r..=r)
                    .flat_map(|dy| (-r..=r).map(move |dx| (dx, dy)))
                    .filter(|(dx, dy)| dx * dx + dy * dy <= r * r)
                    .collect()
            }
            Element::Rect {
                half_width,
                half_height,
            } => {
                let (a, b) = (half_width as isize, half_height as isize);
                (-b..=b)
                    .flat_map(|dy| (-a..=a).map(move |dx| (dx, dy)))
                    .collect()
            }
        }
    }

    fn naive<T: MorphPixel, O: Extremum<T>>(image: &Image<T>, element: Element) -> Image<T> {
        let (w, h) = image.size();
        let offs = offsets(element);
        Image::from_fn(w, h, |x, y| {
            let mut acc = O::identity();
            for &(dx, dy) in &offs {
                let (sx, sy) = (x as isize + dx, y as isize + dy);
                if (0..w as isize).contains(&sx) && (0..h as isize).contains(&sy) {
                    acc = O::op(acc, image[(sx as usize, sy as usize)]);
                }
            }
            acc
        })
    }

    fn element() -> impl Strategy<Value = Element> {
        prop_oneof![
            (0usize..9).prop_map(|radius_px| Element::Disc { radius_px }),
            (0usize..7, 0usize..7).prop_map(|(half_width, half_height)| Element::Rect {
                half_width,
                half_height
            }),
        ]
    }

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(96))]
        #[test]
        fn gray_matches_naive(w in 1usize..40, h in 1usize..40, seed in 0u64.., el in element()) {
            let mut rng = SplitMix(seed);
            let img: Image<u8> = Image::from_fn(w, h, |_, _| (rng.next_u64() % 256) as u8);
            prop_assert_eq!(erode(&img, el), naive::<_, MinOp>(&img, el));
            prop_assert_eq!(dilate(&img, el), naive::<_, MaxOp>(&img, el));
            let f: Image<f32> = Image::from_fn(w, h, |_, _| if rng.uniform_f32() < 0.2 { f32::NAN } else { rng.uniform_f32() });
            let (a, b) = (erode(&f, el), naive::<_, MinOp>(&f, el));
            prop_assert!(a.as_slice().iter().zip(b.as_slice()).all(|(x, y)| x == y || (x.is_nan() && y.is_nan())));
        }

        #[test]
        fn binary_matches_naive(w in 1usize..40, h in 1usize..40, seed in 0u64.., p in 0.2f32..0.95, el in element()) {
            let m = random_mask(w, h, seed, p);
            let as_u8 = m.map(u8::from);
            let er = naive::<_, MinOp>(&as_u8, el).map(|v| v != 0);
            let di = naive::<_, MaxOp>(&as_u8, el).map(|v| v != 0);
            prop_assert_eq!(erode_mask(&m, el), er);
            prop_assert_eq!(dilate_mask(&m, el), di);
            let op = naive::<_, MaxOp>(&naive::<_, MinOp>(&as_u8, el), el).map(|v| v != 0);
            prop_assert_eq!(open_mask(&m, el), op);
        }
    }

    #[test]
    fn large_binary_discs_through_the_distance_transform_match_naive() {
        for (seed, r) in [
            (1u64, BINARY_DISC_GRAY_MAX_RADIUS + 1),
            (2, BINARY_DISC_GRAY_MAX_RADIUS + 4),
        ] {
            let m = random_mask(61, 57, seed, 0.995);
            let el = Element::Disc { radius_px: r };
            let as_u8 = m.map(u8::from);
            assert_eq!(
                erode_mask(&m, el),
                naive::<_, MinOp>(&as_u8, el).map(|v| v != 0)
            );
            let sparse = random_mask(61, 57, seed, 0.002);
            assert_eq!(
                dilate_mask(&sparse, el),
                naive::<_, MaxOp>(&sparse.map(u8::from), el).map(|v| v != 0)
            );
        }
    }
}
