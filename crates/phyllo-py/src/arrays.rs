//! NumPy arrays ↔ phyllo images. Out: an image's buffer becomes the array's (no copy). In: a
//! C-contiguous `float32` array is read in place where a function only reads gray `f32`
//! pixels (the matcher); anything else is converted into phyllo's own image first (one copy):
//! `uint8`, `uint16`, `float32` and `float64` (narrowed to `float32`), shaped `(H, W)` for gray
//! or `(H, W, 3)` for RGB.

use numpy::ndarray::{Array2, Array3};
use numpy::{
    IntoPyArray, PyArrayDescrMethods, PyReadonlyArray2, PyUntypedArray, PyUntypedArrayMethods,
};
use phyllo::image::io::DynImage;
use phyllo::image::{GrayF32, Image, ImageView, Pixel};
use pyo3::prelude::*;

use crate::errors;

/// An image's pixels as a `(H, W)` or `(H, W, C)` array, moving its buffer.
fn gray_array<'py, T: Pixel + numpy::Element>(py: Python<'py>, img: Image<T>) -> Bound<'py, PyAny> {
    let (w, h) = img.size();
    match Array2::from_shape_vec((h, w), img.into_vec()) {
        Ok(a) => a.into_pyarray(py).into_any(),
        Err(_) => unreachable_shape(py),
    }
}

fn rgb_array<'py, T: Pixel + numpy::Element>(
    py: Python<'py>,
    img: Image<[T; 3]>,
) -> Bound<'py, PyAny>
where
    [T; 3]: Pixel,
{
    let (w, h) = img.size();
    match Array3::from_shape_vec((h, w, 3), img.into_vec().into_flattened()) {
        Ok(a) => a.into_pyarray(py).into_any(),
        Err(_) => unreachable_shape(py),
    }
}

/// An image's buffer always has `width × height` pixels; `None` if that ever failed.
fn unreachable_shape(py: Python<'_>) -> Bound<'_, PyAny> {
    py.None().into_bound(py)
}

/// An image as an array: gray `(H, W)`, RGB `(H, W, 3)`, of the image's sample type.
pub(crate) fn image_to_py(py: Python<'_>, img: DynImage) -> Bound<'_, PyAny> {
    match img {
        DynImage::GrayU8(i) => gray_array(py, i),
        DynImage::GrayU16(i) => gray_array(py, i),
        DynImage::GrayF32(i) => gray_array(py, i),
        DynImage::RgbU8(i) => rgb_array(py, i),
        DynImage::RgbU16(i) => rgb_array(py, i),
        DynImage::RgbF32(i) => rgb_array(py, i),
        other => gray_array(py, other.to_gray_f32()),
    }
}

/// A gray `f32` map (disparity, depth) as a `(H, W)` array, moving its buffer.
pub(crate) fn map_to_py(py: Python<'_>, map: GrayF32) -> Bound<'_, PyAny> {
    gray_array(py, map)
}

/// A point map as an `(H, W, 3)` array, moving its buffer.
pub(crate) fn points_to_py(py: Python<'_>, map: Image<[f32; 3]>) -> Bound<'_, PyAny> {
    rgb_array(py, map)
}

/// The dtype's name and the array's shape, for messages.
fn describe(a: &Bound<'_, PyUntypedArray>) -> (String, Vec<usize>) {
    let dtype = a
        .dtype()
        .str()
        .map(|s| s.to_string())
        .unwrap_or_else(|_| "?".to_owned());
    (dtype, a.shape().to_vec())
}

/// Copies a typed array of shape `(H, W)` or `(H, W, 3)` into an image.
fn copy_typed<T>(
    py: Python<'_>,
    what: &str,
    obj: &Bound<'_, PyAny>,
    gray: fn(Image<T>) -> DynImage,
    rgb: fn(Image<[T; 3]>) -> DynImage,
) -> PyResult<DynImage>
where
    T: Pixel + numpy::Element,
    [T; 3]: Pixel,
{
    let any: &Bound<'_, PyUntypedArray> = obj.cast()?;
    match any.ndim() {
        2 => {
            let a = obj.extract::<numpy::PyReadonlyArray2<'_, T>>()?;
            let v = a.as_array();
            let (h, w) = v.dim();
            let data: Vec<T> = v.iter().copied().collect();
            Image::from_vec(w, h, data)
                .map(gray)
                .map_err(|e| errors::input(py, what, e.to_string()))
        }
        3 if any.shape()[2] == 3 => {
            let a = obj.extract::<numpy::PyReadonlyArray3<'_, T>>()?;
            let v = a.as_array();
            let (h, w, _) = v.dim();
            let mut data = Vec::with_capacity(w * h);
            for row in v.outer_iter() {
                for px in row.outer_iter() {
                    data.push([px[0], px[1], px[2]]);
                }
            }
            Image::from_vec(w, h, data)
                .map(rgb)
                .map_err(|e| errors::input(py, what, e.to_string()))
        }
        _ => {
            let (dtype, shape) = describe(any);
            Err(errors::input(
                py,
                what,
                format!(
                    "an image is shaped (H, W) or (H, W, 3); this array is {dtype} of shape {shape:?}"
                ),
            ))
        }
    }
}

/// Any accepted array as a phyllo image (a copy; `float64` narrowed to `float32`).
pub(crate) fn py_to_image(
    py: Python<'_>,
    what: &str,
    obj: &Bound<'_, PyAny>,
) -> PyResult<DynImage> {
    let Ok(any) = obj.cast::<PyUntypedArray>() else {
        return Err(errors::input(
            py,
            what,
            format!(
                "expected a NumPy array, got {}",
                obj.get_type()
                    .name()
                    .map(|n| n.to_string())
                    .unwrap_or_default()
            ),
        ));
    };
    let dtype = any.dtype();
    if dtype.is_equiv_to(&numpy::dtype::<u8>(py)) {
        copy_typed(py, what, obj, DynImage::GrayU8, DynImage::RgbU8)
    } else if dtype.is_equiv_to(&numpy::dtype::<u16>(py)) {
        copy_typed(py, what, obj, DynImage::GrayU16, DynImage::RgbU16)
    } else if dtype.is_equiv_to(&numpy::dtype::<f32>(py)) {
        copy_typed(py, what, obj, DynImage::GrayF32, DynImage::RgbF32)
    } else if dtype.is_equiv_to(&numpy::dtype::<f64>(py)) {
        let narrowed = obj.call_method1("astype", ("float32",))?;
        copy_typed(py, what, &narrowed, DynImage::GrayF32, DynImage::RgbF32)
    } else {
        let (dtype, shape) = describe(any);
        Err(errors::input(
            py,
            what,
            format!(
                "dtype {dtype} (shape {shape:?}) is not an image type: use uint8, uint16, float32 or float64"
            ),
        ))
    }
}

/// Gray `f32` pixels: borrowed from a C-contiguous `float32 (H, W)` array, else converted.
pub(crate) enum Gray<'py> {
    /// The caller's array, read in place.
    Borrowed(PyReadonlyArray2<'py, f32>),
    /// A converted copy.
    Owned(GrayF32),
}

impl<'py> Gray<'py> {
    /// `obj` as gray pixels (RGB through phyllo's gray conversion, as files are read).
    pub(crate) fn from_py(py: Python<'py>, what: &str, obj: &Bound<'py, PyAny>) -> PyResult<Self> {
        if let Ok(a) = obj.extract::<PyReadonlyArray2<'py, f32>>()
            && a.is_c_contiguous()
        {
            return Ok(Self::Borrowed(a));
        }
        Ok(Self::Owned(py_to_image(py, what, obj)?.to_gray_f32()))
    }

    /// Whether the caller's buffer is read in place.
    pub(crate) fn is_borrowed(&self) -> bool {
        matches!(self, Self::Borrowed(_))
    }

    /// The pixels as a view.
    pub(crate) fn view(&self) -> PyResult<ImageView<'_, f32>> {
        match self {
            Self::Owned(img) => Ok(img.as_view()),
            Self::Borrowed(a) => {
                let (h, w) = a.as_array().dim();
                let data = a
                    .as_slice()
                    .map_err(|e| pyo3::exceptions::PyValueError::new_err(e.to_string()))?;
                ImageView::from_slice(data, w, h, w)
                    .map_err(|e| pyo3::exceptions::PyValueError::new_err(e.to_string()))
            }
        }
    }
}
