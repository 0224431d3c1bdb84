//! The image type: contiguous, row-major pixels, and cheap views of sub-rectangles.

use crate::error::{ImageError, Result};

/// A pixel value that can be stored in an [`Image`].
///
/// Implemented for the sample types phyllo uses: `bool` (masks), `u8`, `u16`, `u32`
/// (labels), `f32`, `f64`, and three-channel `[T; 3]` (RGB) of `u8`, `u16` and `f32`.
pub trait Pixel: Copy + Default + PartialEq + Send + Sync + std::fmt::Debug + 'static {}

impl Pixel for bool {}
impl Pixel for u8 {}
impl Pixel for u16 {}
impl Pixel for u32 {}
impl Pixel for f32 {}
impl Pixel for f64 {}
impl Pixel for [u8; 3] {}
impl Pixel for [u16; 3] {}
impl Pixel for [f32; 3] {}

/// An axis-aligned rectangle of pixels: columns `x..x + width`, rows `y..y + height`.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub struct Rect {
    /// First column.
    pub x: usize,
    /// First row.
    pub y: usize,
    /// Number of columns.
    pub width: usize,
    /// Number of rows.
    pub height: usize,
}

impl Rect {
    /// A rectangle from its top-left corner and size.
    pub const fn new(x: usize, y: usize, width: usize, height: usize) -> Self {
        Self {
            x,
            y,
            width,
            height,
        }
    }

    fn fits_in(&self, width: usize, height: usize) -> bool {
        self.x.checked_add(self.width).is_some_and(|e| e <= width)
            && self.y.checked_add(self.height).is_some_and(|e| e <= height)
    }
}

/// An owned image: `width × height` pixels stored row after row without padding.
///
/// Pixel `(x, y)` is column `x`, row `y`, counted from the top-left corner; its centre is at
/// image coordinates `(x, y)` (OpenCV's convention), so the image spans `[-0.5, width - 0.5]`.
#[derive(Clone, Debug, PartialEq)]
pub struct Image<T> {
    width: usize,
    height: usize,
    data: Vec<T>,
}

/// Gray 8-bit image.
pub type GrayU8 = Image<u8>;
/// Gray 16-bit image.
pub type GrayU16 = Image<u16>;
/// Gray 32-bit float image (also disparity, depth and certainty maps).
pub type GrayF32 = Image<f32>;
/// RGB 8-bit image.
pub type RgbU8 = Image<[u8; 3]>;
/// Binary mask: `true` = foreground.
pub type Mask = Image<bool>;

fn pixel_count(width: usize, height: usize) -> usize {
    width
        .checked_mul(height)
        .expect("image size overflows usize")
}

impl<T: Pixel> Image<T> {
    /// A `width × height` image with every pixel set to `value`.
    ///
    /// # Panics
    /// If `width × height` overflows `usize` (sizes from files are checked before this).
    pub fn new(width: usize, height: usize, value: T) -> Self {
        Self {
            width,
            height,
            data: vec![value; pixel_count(width, height)],
        }
    }

    /// An image that takes ownership of `data` (row-major, `width × height` pixels).
    pub fn from_vec(width: usize, height: usize, data: Vec<T>) -> Result<Self> {
        let expected = width.saturating_mul(height);
        if data.len() != expected {
            return Err(ImageError::BufferLength {
                width,
                height,
                expected,
                found: data.len(),
            });
        }
        Ok(Self {
            width,
            height,
            data,
        })
    }

    /// An image whose pixel `(x, y)` is `f(x, y)`.
    pub fn from_fn(width: usize, height: usize, mut f: impl FnMut(usize, usize) -> T) -> Self {
        let mut data = Vec::with_capacity(pixel_count(width, height));
        for y in 0..height {
            for x in 0..width {
                data.push(f(x, y));
            }
        }
        Self {
            width,
            height,
            data,
        }
    }

    /// Width in pixels.
    pub fn width(&self) -> usize {
        self.width
    }

    /// Height in pixels.
    pub fn height(&self) -> usize {
        self.height
    }

    /// `(width, height)`.
    pub fn size(&self) -> (usize, usize) {
        (self.width, self.height)
    }

    /// Number of pixels.
    pub fn len(&self) -> usize {
        self.data.len()
    }

    /// True if the image has no pixels.
    pub fn is_empty(&self) -> bool {
        self.data.is_empty()
    }

    /// All pixels, row-major.
    pub fn as_slice(&self) -> &[T] {
        &self.data
    }

    /// All pixels, row-major, mutable.
    pub fn as_mut_slice(&mut self) -> &mut [T] {
        &mut self.data
    }

    /// The pixel buffer.
    pub fn into_vec(self) -> Vec<T> {
        self.data
    }

    /// Row `y`.
    ///
    /// # Panics
    /// If `y >= height`.
    pub fn row(&self, y: usize) -> &[T] {
        &self.data[y * self.width..(y + 1) * self.width]
    }

    /// Row `y`, mutable.
    ///
    /// # Panics
    /// If `y >= height`.
    pub fn row_mut(&mut self, y: usize) -> &mut [T] {
        &mut self.data[y * self.width..(y + 1) * self.width]
    }

    /// Iterator over rows, top to bottom.
    pub fn rows(&self) -> impl ExactSizeIterator<Item = &[T]> + '_ {
        self.data.chunks_exact(self.width.max(1)).take(self.height)
    }

    /// Pixel `(x, y)`, or `None` outside the image.
    pub fn get(&self, x: usize, y: usize) -> Option<T> {
        (x < self.width && y < self.height).then(|| self.data[y * self.width + x])
    }

    /// Pixel `(x, y)`, mutable, or `None` outside the image.
    pub fn get_mut(&mut self, x: usize, y: usize) -> Option<&mut T> {
        (x < self.width && y < self.height).then(|| &mut self.data[y * self.width + x])
    }

    /// A view of the whole image.
    pub fn as_view(&self) -> ImageView<'_, T> {
        ImageView {
            data: &self.data,
            width: self.width,
            height: self.height,
            stride: self.width,
        }
    }

    /// A view of the sub-rectangle `rect` (no copy).
    pub fn view(&self, rect: Rect) -> Result<ImageView<'_, T>> {
        self.as_view().view(rect)
    }

    /// Applies `f` to every pixel.
    pub fn map<U: Pixel>(&self, f: impl FnMut(T) -> U) -> Image<U> {
        Image {
            width: self.width,
            height: self.height,
            data: self.data.iter().copied().map(f).collect(),
        }
    }

    /// Checks that `other` has the same size as `self`.
    pub fn check_same_size<U: Pixel>(&self, other: &Image<U>, what: &'static str) -> Result<()> {
        if self.size() == other.size() {
            Ok(())
        } else {
            Err(ImageError::SizeMismatch {
                what,
                expected: self.size(),
                found: other.size(),
            })
        }
    }
}

impl<T: Pixel> std::ops::Index<(usize, usize)> for Image<T> {
    type Output = T;
    fn index(&self, (x, y): (usize, usize)) -> &T {
        assert!(
            x < self.width && y < self.height,
            "pixel ({x}, {y}) outside {}x{}",
            self.width,
            self.height
        );
        &self.data[y * self.width + x]
    }
}

impl<T: Pixel> std::ops::IndexMut<(usize, usize)> for Image<T> {
    fn index_mut(&mut self, (x, y): (usize, usize)) -> &mut T {
        assert!(
            x < self.width && y < self.height,
            "pixel ({x}, {y}) outside {}x{}",
            self.width,
            self.height
        );
        &mut self.data[y * self.width + x]
    }
}

/// A borrowed rectangle of an image: rows of `width` pixels, `stride` apart in memory.
#[derive(Clone, Copy, Debug)]
pub struct ImageView<'a, T> {
    data: &'a [T],
    width: usize,
    height: usize,
    stride: usize,
}

impl<'a, T: Pixel> ImageView<'a, T> {
    /// A view of a caller's buffer: `height` rows of `width` pixels, row `y` starting at
    /// `y × stride` (`stride ≥ width`; the last row needs only `width` pixels). Nothing is
    /// copied.
    pub fn from_slice(data: &'a [T], width: usize, height: usize, stride: usize) -> Result<Self> {
        let needed = match height {
            _ if width == 0 || height == 0 => Some(0),
            _ => (height - 1)
                .checked_mul(stride)
                .and_then(|n| n.checked_add(width)),
        };
        match needed {
            Some(n) if stride >= width && n <= data.len() => Ok(Self {
                data: &data[..n],
                width,
                height,
                stride: if width == 0 { 0 } else { stride },
            }),
            _ => Err(ImageError::BufferLength {
                width,
                height,
                expected: needed
                    .unwrap_or(usize::MAX)
                    .max(width.saturating_mul(height)),
                found: data.len(),
            }),
        }
    }

    /// Width in pixels.
    pub fn width(&self) -> usize {
        self.width
    }

    /// Height in pixels.
    pub fn height(&self) -> usize {
        self.height
    }

    /// Row `y` of the view.
    ///
    /// # Panics
    /// If `y >= height`.
    pub fn row(&self, y: usize) -> &'a [T] {
        assert!(
            y < self.height,
            "row {y} outside view of height {}",
            self.height
        );
        &self.data[y * self.stride..y * self.stride + self.width]
    }

    /// Pixel `(x, y)` of the view, or `None` outside it.
    pub fn get(&self, x: usize, y: usize) -> Option<T> {
        (x < self.width && y < self.height).then(|| self.data[y * self.stride + x])
    }

    /// A view of a sub-rectangle of this view (coordinates relative to this view).
    pub fn view(&self, rect: Rect) -> Result<ImageView<'a, T>> {
        if !rect.fits_in(self.width, self.height) {
            return Err(ImageError::RoiOutside {
                rect,
                width: self.width,
                height: self.height,
            });
        }
        if rect.width == 0 || rect.height == 0 {
            return Ok(ImageView {
                data: &[],
                width: rect.width,
                height: rect.height,
                stride: 0,
            });
        }
        let start = rect.y * self.stride + rect.x;
        let end = (rect.y + rect.height - 1) * self.stride + rect.x + rect.width;
        Ok(ImageView {
            data: &self.data[start..end],
            width: rect.width,
            height: rect.height,
            stride: self.stride,
        })
    }

    /// Copies the view into an owned, contiguous image.
    pub fn to_image(&self) -> Image<T> {
        let mut data = Vec::with_capacity(self.width * self.height);
        for y in 0..self.height {
            data.extend_from_slice(self.row(y));
        }
        Image {
            width: self.width,
            height: self.height,
            data,
        }
    }
}

/// Pixel types that convert losslessly into `f32` (for filters that compute in float).
pub trait ToF32: Pixel {
    /// The value as `f32`, unscaled (`200u8` becomes `200.0`).
    fn to_f32(self) -> f32;
}
impl ToF32 for u8 {
    fn to_f32(self) -> f32 {
        f32::from(self)
    }
}
impl ToF32 for u16 {
    fn to_f32(self) -> f32 {
        f32::from(self)
    }
}
impl ToF32 for f32 {
    fn to_f32(self) -> f32 {
        self
    }
}
impl ToF32 for bool {
    fn to_f32(self) -> f32 {
        f32::from(u8::from(self))
    }
}

impl<T: ToF32> Image<T> {
    /// The image as `f32`, values unchanged (not rescaled to [0, 1]).
    pub fn to_f32(&self) -> GrayF32 {
        self.map(ToF32::to_f32)
    }
}

impl GrayF32 {
    /// Rounds to `u8` after the affine map `v · scale + offset`, clamping to [0, 255];
    /// NaN becomes 0.
    pub fn to_u8_scaled(&self, scale: f32, offset: f32) -> GrayU8 {
        self.map(|v| {
            let s = v * scale + offset;
            if s.is_nan() {
                0
            } else {
                s.round().clamp(0.0, 255.0) as u8
            }
        })
    }

    /// Rounds to `u16` after the affine map `v · scale + offset`, clamping to [0, 65535];
    /// NaN becomes 0.
    pub fn to_u16_scaled(&self, scale: f32, offset: f32) -> GrayU16 {
        self.map(|v| {
            let s = v * scale + offset;
            if s.is_nan() {
                0
            } else {
                s.round().clamp(0.0, 65535.0) as u16
            }
        })
    }

    /// Smallest and largest finite value, or `None` if no pixel is finite.
    pub fn finite_range(&self) -> Option<(f32, f32)> {
        let mut range: Option<(f32, f32)> = None;
        for &v in self.as_slice().iter().filter(|v| v.is_finite()) {
            range = Some(match range {
                None => (v, v),
                Some((lo, hi)) => (lo.min(v), hi.max(v)),
            });
        }
        range
    }
}

impl GrayU8 {
    /// A mask of the pixels that are not zero.
    pub fn to_mask(&self) -> Mask {
        self.map(|v| v != 0)
    }
}

impl Mask {
    /// The mask as 0 (background) / 255 (foreground), as mask files store it.
    pub fn to_u8(&self) -> GrayU8 {
        self.map(|v| if v { 255 } else { 0 })
    }

    /// Number of foreground pixels.
    pub fn count(&self) -> usize {
        self.as_slice().iter().filter(|&&v| v).count()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn views_are_windows_into_the_parent() {
        let img = Image::from_fn(7, 5, |x, y| (10 * y + x) as u8);
        let v = img.view(Rect::new(2, 1, 3, 4)).expect("inside");
        assert_eq!(v.row(0), &[12, 13, 14]);
        assert_eq!(v.get(2, 3), Some(44));
        let vv = v.view(Rect::new(1, 2, 2, 2)).expect("inside");
        assert_eq!(vv.to_image().as_slice(), &[33, 34, 43, 44]);
        assert!(img.view(Rect::new(5, 0, 3, 1)).is_err());
        assert!(img.view(Rect::new(usize::MAX, 0, 3, 1)).is_err());
    }

    #[test]
    fn from_vec_checks_length() {
        assert!(Image::from_vec(3, 2, vec![0u8; 5]).is_err());
        assert!(Image::from_vec(3, 2, vec![0u8; 6]).is_ok());
    }
}
