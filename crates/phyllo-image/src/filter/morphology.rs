//! Binary and gray-level erosion, dilation, opening and closing with disc and rectangle
//! structuring elements.
//!
//! Border rule: the structuring element is clipped to the image; pixels outside neither erode
//! nor dilate (OpenCV's default border for `erode`/`dilate`). For `f32` images NaN is ignored
//! (it is the identity of the NaN-skipping `f32::min`/`max`).
//!
//! Algorithms: binary discs go through the exact distance transform (a pixel survives erosion
//! by the disc of radius r iff its squared distance to the nearest background pixel exceeds
//! r²), so their cost does not depend on r. Rectangles are separable and use van Herk (1992) /
//! Gil & Werman (1993) running extrema, three comparisons per pixel whatever the size. Gray
//! discs are stacks of row segments: per row the extrema over every half-width w ≤ r follow
//! from `E_{w+1}(x) = op(E_w(x − 1), E_w(x + 1))`, and each output pixel combines 2r + 1 of them.

use rayon::prelude::*;

use super::distance::squared_distance_transform;
use crate::image::{Image, Mask, Pixel};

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
            fn min_of(a: Self, b: Self) -> Self { a.min(b) }
            fn max_of(a: Self, b: Self) -> Self { a.max(b) }
            const MIN_IDENTITY: Self = <$t>::MAX;
            const MAX_IDENTITY: Self = <$t>::MIN;
        }
    )*};
}
int_morph!(u8, u16);

impl MorphPixel for f32 {
    fn min_of(a: Self, b: Self) -> Self {
        a.min(b)
    }
    fn max_of(a: Self, b: Self) -> Self {
        a.max(b)
    }
    const MIN_IDENTITY: Self = f32::NAN;
    const MAX_IDENTITY: Self = f32::NAN;
}

#[derive(Clone, Copy)]
struct Op<T> {
    f: fn(T, T) -> T,
    identity: T,
}

fn erode_op<T: MorphPixel>() -> Op<T> {
    Op {
        f: T::min_of,
        identity: T::MIN_IDENTITY,
    }
}

fn dilate_op<T: MorphPixel>() -> Op<T> {
    Op {
        f: T::max_of,
        identity: T::MAX_IDENTITY,
    }
}

/// Gray erosion: minimum over the element.
pub fn erode<T: MorphPixel>(image: &Image<T>, element: Element) -> Image<T> {
    apply(image, element, erode_op())
}

/// Gray dilation: maximum over the element.
pub fn dilate<T: MorphPixel>(image: &Image<T>, element: Element) -> Image<T> {
    apply(image, element, dilate_op())
}

/// Gray opening: erosion, then dilation.
pub fn open<T: MorphPixel>(image: &Image<T>, element: Element) -> Image<T> {
    dilate(&erode(image, element), element)
}

/// Gray closing: dilation, then erosion.
pub fn close<T: MorphPixel>(image: &Image<T>, element: Element) -> Image<T> {
    erode(&dilate(image, element), element)
}

fn apply<T: MorphPixel>(image: &Image<T>, element: Element, op: Op<T>) -> Image<T> {
    if image.is_empty() {
        return image.clone();
    }
    match element {
        Element::Rect {
            half_width,
            half_height,
        } => {
            let tmp = rows_running(image, half_width, op);
            columns_running(&tmp, half_height, op)
        }
        Element::Disc { radius_px } => disc(image, radius_px, op),
    }
}

/// van Herk / Gil–Werman extremum over `[x − r, x + r]` of one line, padded with the identity.
fn line_running<T: MorphPixel>(
    line: &[T],
    out: &mut [T],
    r: usize,
    op: Op<T>,
    pre: &mut Vec<T>,
    suf: &mut Vec<T>,
) {
    let n = line.len();
    let k = 2 * r + 1;
    let len = n + 2 * r;
    let at = |i: usize| {
        if i < r || i >= r + n {
            op.identity
        } else {
            line[i - r]
        }
    };
    pre.clear();
    suf.clear();
    pre.resize(len, op.identity);
    suf.resize(len, op.identity);
    for i in 0..len {
        pre[i] = if i % k == 0 {
            at(i)
        } else {
            (op.f)(pre[i - 1], at(i))
        };
    }
    for i in (0..len).rev() {
        suf[i] = if i % k == k - 1 || i == len - 1 {
            at(i)
        } else {
            (op.f)(suf[i + 1], at(i))
        };
    }
    for (x, o) in out.iter_mut().enumerate() {
        *o = (op.f)(suf[x], pre[x + 2 * r]);
    }
}

fn rows_running<T: MorphPixel>(image: &Image<T>, r: usize, op: Op<T>) -> Image<T> {
    let w = image.width();
    let mut out = Image::new(w, image.height(), op.identity);
    out.as_mut_slice()
        .par_chunks_mut(w * super::ROWS_PER_TASK)
        .enumerate()
        .for_each(|(band, o)| {
            let (mut pre, mut suf) = (Vec::new(), Vec::new());
            for (i, row) in o.chunks_exact_mut(w).enumerate() {
                line_running(
                    image.row(band * super::ROWS_PER_TASK + i),
                    row,
                    r,
                    op,
                    &mut pre,
                    &mut suf,
                );
            }
        });
    out
}

/// The same running extremum down the columns, computed a whole row at a time.
fn columns_running<T: MorphPixel>(image: &Image<T>, r: usize, op: Op<T>) -> Image<T> {
    let (w, h) = image.size();
    if r == 0 {
        return image.clone();
    }
    let k = 2 * r + 1;
    let len = h + 2 * r;
    let ident = vec![op.identity; w];
    let at = |p: usize| {
        if p < r || p >= r + h {
            &ident[..]
        } else {
            image.row(p - r)
        }
    };
    let mut pre = vec![op.identity; len * w];
    let mut suf = vec![op.identity; len * w];
    for p in 0..len {
        let src = at(p);
        if p % k == 0 {
            pre[p * w..(p + 1) * w].copy_from_slice(src);
        } else {
            let (a, b) = pre.split_at_mut(p * w);
            for ((o, &prev), &s) in b[..w].iter_mut().zip(&a[(p - 1) * w..]).zip(src) {
                *o = (op.f)(prev, s);
            }
        }
    }
    for p in (0..len).rev() {
        let src = at(p);
        if p % k == k - 1 || p == len - 1 {
            suf[p * w..(p + 1) * w].copy_from_slice(src);
        } else {
            let (a, b) = suf.split_at_mut((p + 1) * w);
            for ((o, &next), &s) in a[p * w..].iter_mut().zip(&b[..w]).zip(src) {
                *o = (op.f)(next, s);
            }
        }
    }
    let mut out = Image::new(w, h, op.identity);
    out.as_mut_slice()
        .par_chunks_mut(w)
        .enumerate()
        .for_each(|(y, o)| {
            let (s, q) = (
                &suf[y * w..(y + 1) * w],
                &pre[(y + 2 * r) * w..(y + 2 * r + 1) * w],
            );
            for ((o, &a), &b) in o.iter_mut().zip(s).zip(q) {
                *o = (op.f)(a, b);
            }
        });
    out
}

/// Output rows per task of the gray disc filter: each task recomputes the row extrema of the
/// 2r rows around its band, so bands are larger than for other filters.
const DISC_ROWS_PER_TASK: usize = 64;

fn disc<T: MorphPixel>(image: &Image<T>, radius: usize, op: Op<T>) -> Image<T> {
    let (w, h) = image.size();
    let half = super::disc_half_widths(radius);
    let r = radius;
    let mut out = Image::new(w, h, op.identity);
    out.as_mut_slice()
        .par_chunks_mut(w * DISC_ROWS_PER_TASK)
        .enumerate()
        .for_each(|(band, o)| {
            let y0 = band * DISC_ROWS_PER_TASK;
            let y1 = y0 + o.len() / w;
            let src0 = y0.saturating_sub(r);
            let src1 = (y1 + r).min(h);
            // ext[(row − src0) * (r + 1) + hw] holds the extremum over [x − hw, x + hw] of that row.
            let mut ext: Vec<Vec<T>> = Vec::with_capacity((src1 - src0) * (r + 1));
            // Rows are padded with r identities on each side; the recurrence is exact on the
            // image columns because it never looks further than r beyond them.
            let len = w + 2 * r;
            for sy in src0..src1 {
                let mut cur = vec![op.identity; len];
                cur[r..r + w].copy_from_slice(image.row(sy));
                ext.push(image.row(sy).to_vec());
                for hw in 1..=r {
                    let at = |p: usize| cur.get(p).copied().unwrap_or(op.identity);
                    let next: Vec<T> = (0..len)
                        .map(|p| {
                            let left = if p > 0 { at(p - 1) } else { op.identity };
                            let pair = (op.f)(left, at(p + 1));
                            if hw == 1 { (op.f)(pair, cur[p]) } else { pair }
                        })
                        .collect();
                    cur = next;
                    ext.push(cur[r..r + w].to_vec());
                }
            }
            for (i, orow) in o.chunks_exact_mut(w).enumerate() {
                let y = y0 + i;
                for (dy_i, &hw) in half.iter().enumerate() {
                    let sy = y as isize + dy_i as isize - r as isize;
                    if sy < 0 || sy >= h as isize {
                        continue;
                    }
                    let e = &ext[(sy as usize - src0) * (r + 1) + hw];
                    for (o, &v) in orow.iter_mut().zip(e) {
                        *o = (op.f)(*o, v);
                    }
                }
            }
        });
    out
}

/// Binary erosion: a pixel stays foreground iff every in-image pixel under the element is.
pub fn erode_mask(mask: &Mask, element: Element) -> Mask {
    match element {
        Element::Disc { radius_px } => {
            let r2 = (radius_px * radius_px) as f64;
            squared_distance_transform(mask).map(|d| d > r2)
        }
        Element::Rect { .. } => erode(&mask.map(u8::from), element).map(|v| v != 0),
    }
}

/// Binary dilation: a pixel becomes foreground iff any in-image pixel under the element is.
pub fn dilate_mask(mask: &Mask, element: Element) -> Mask {
    match element {
        Element::Disc { radius_px } => {
            let r2 = (radius_px * radius_px) as f64;
            squared_distance_transform(&mask.map(|v| !v)).map(|d| d <= r2)
        }
        Element::Rect { .. } => dilate(&mask.map(u8::from), element).map(|v| v != 0),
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

    fn naive<T: MorphPixel>(image: &Image<T>, element: Element, op: Op<T>) -> Image<T> {
        let (w, h) = image.size();
        let offs = offsets(element);
        Image::from_fn(w, h, |x, y| {
            let mut acc = op.identity;
            for &(dx, dy) in &offs {
                let (sx, sy) = (x as isize + dx, y as isize + dy);
                if (0..w as isize).contains(&sx) && (0..h as isize).contains(&sy) {
                    acc = (op.f)(acc, image[(sx as usize, sy as usize)]);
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
            prop_assert_eq!(erode(&img, el), naive(&img, el, erode_op()));
            prop_assert_eq!(dilate(&img, el), naive(&img, el, dilate_op()));
            let f: Image<f32> = Image::from_fn(w, h, |_, _| if rng.next_f32() < 0.2 { f32::NAN } else { rng.next_f32() });
            let (a, b) = (erode(&f, el), naive(&f, el, erode_op()));
            prop_assert!(a.as_slice().iter().zip(b.as_slice()).all(|(x, y)| x == y || (x.is_nan() && y.is_nan())));
        }

        #[test]
        fn binary_matches_naive(w in 1usize..40, h in 1usize..40, seed in 0u64.., p in 0.2f32..0.95, el in element()) {
            let m = random_mask(w, h, seed, p);
            let as_u8 = m.map(u8::from);
            let er = naive(&as_u8, el, erode_op()).map(|v| v != 0);
            let di = naive(&as_u8, el, dilate_op()).map(|v| v != 0);
            prop_assert_eq!(erode_mask(&m, el), er);
            prop_assert_eq!(dilate_mask(&m, el), di);
            let op = naive(&naive(&as_u8, el, erode_op()), el, dilate_op()).map(|v| v != 0);
            prop_assert_eq!(open_mask(&m, el), op);
        }
    }
}
