//! `phyllo-flow`: small-baseline multi-frame stereo by optical flow (Biskup 2009, §5.2 and
//! §1.2.3).
//!
//! Modules: [`kernels`] (the optimized spatio-temporal derivative filters); the crate root holds
//! the flow itself ([`estimate_flow`], [`FlowParams`], [`Flow`]), depth and point maps
//! ([`depth_map`], [`support_point_map`], [`point_map`]) and its error type ([`FlowError`]).
//!
//! One camera on a stage takes 3 or 5 frames at equal shifts `V_x` along its x axis. The
//! frames are read as a spatio-temporal volume; spatio-temporal derivatives come from the
//! optimized filters of [`kernels`]; per pixel, the structure tensor (the 3×3 matrix of
//! products of `(I_x, I_y, I_t)` integrated over a Gaussian window) gives the displacement
//! `(u_x, u_y)` px/frame as its total least squares solution (Bigün & Granlund 1987;
//! Haußecker & Fleet 2001): the eigenvector of the smallest eigenvalue, scaled so its
//! temporal component is 1. Depth follows as `Z = −f·V_x/u_x` (the seed's equation 3).
//!
//! Two confidence measures flag where it fails (the seed's Fig. 4):
//! - **model error** `λ₃ / (λ₁ + λ₂ + λ₃)`: the share of the tensor's energy the fitted
//!   motion does not explain. It is large where brightness constancy breaks (occlusion
//!   edges, two motions in one window, specular changes).
//! - **variance bound** `sd_ux_px`: a lower bound on the standard deviation of `u_x`, from the
//!   TLS covariance `σ²·[(J_s − λ₃·I)⁻¹]_xx / N` (Nestares et al. 2000), where `J_s` is the
//!   spatial 2×2 block of the tensor, `N = 4πσ_w²` the effective number of pixels of the
//!   Gaussian window and `σ²` the residual variance of the brightness constancy equation
//!   (the local residual, at least the image's median residual). It is large where the
//!   window lacks texture across the motion (aperture problem).
//!
//! The method works for `|u_x|` of about 0.2–1 px/frame. [`FlowParams::levels`] > 1 adds
//! coarse-to-fine warping (a Gaussian pyramid; each finer level warps the frames by the
//! flow so far and estimates the remainder), which extends the range by 2× per level.

mod error;
pub mod kernels;

use phyllo_camera::Intrinsics;
use phyllo_image::filter::Border;
use phyllo_image::filter::gaussian::{
    convolve_separable, gaussian_blur, gaussian_high_pass, gaussian_kernel,
};
use phyllo_image::filter::normconv::fill_unknown;
use phyllo_image::resample::sample_bilinear;
use phyllo_image::{GrayF32, Image};
use rayon::prelude::*;

pub use crate::error::FlowError;
use crate::error::Result;
/// Point map: per pixel (X, Y, Z) in mm in the camera frame, NaN where unknown.
pub type PointMap = Image<[f32; 3]>;

/// Parameters of [`estimate_flow`].
#[derive(Clone, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct FlowParams {
    /// Standard deviation of the Gaussian integration window of the structure tensor (px).
    pub tensor_sigma_px: f64,
    /// Gaussian high-pass on every frame first (σ in px; the seed's canopy images); `None`
    /// for none.
    pub prefilter_sigma_px: Option<f64>,
    /// Pyramid levels: 1 estimates on the frames as given (|u_x| up to about 1 px/frame);
    /// each extra level halves the resolution of the first estimate and doubles the range.
    pub levels: usize,
    /// Model error test, relative part: a pixel fails when `λ₃ > κ·median(λ₃) + ε·trace`;
    /// this is ε (dimensionless; it matters on noise-free data).
    pub max_model_error: f64,
    /// Model error test, noise part: κ, the accepted multiple of the image's median `λ₃`
    /// (the residual that sensor noise alone leaves).
    pub model_error_noise_factor: f64,
    /// Move each estimate from its window's information centroid to the pixel itself with
    /// the flow's local gradient (see [`Flow::support_dx_px`]). A window estimates the
    /// `I_x²`-weighted mean flow of its pixels, which on a slanted surface (flow varying across
    /// the window) with uneven texture is the flow at that centroid, not at the centre: up to
    /// 1 % of depth on oblique views without this.
    pub support_correction: bool,
    /// Largest accepted distance from the pixel to where its estimate applies
    /// ([`Flow::support_dx_px`]), in units of the window's σ: farther, the window's information
    /// lies mostly elsewhere (strongly oriented texture, or texture at the window's edge) and
    /// the estimate does not describe the pixel.
    pub max_support_offset: f64,
    /// Smallest accepted ratio of the x-gradient energy `I_x²` in a window of half the width
    /// (σ/2) to that of the full window: rejects pixels without texture of their own whose
    /// window reaches the texture of a neighbouring surface (which would lend them its
    /// motion).
    pub min_central_texture: f64,
    /// Largest accepted variance bound on `u_x`, as a standard deviation (px/frame). An
    /// absolute bound, not one relative to the estimate: a relative one would select pixels
    /// by their (noisy) `u_x` and bias the accepted depths.
    pub max_sd_ux_px: f64,
}

impl Default for FlowParams {
    fn default() -> Self {
        Self {
            tensor_sigma_px: 2.0,
            prefilter_sigma_px: None,
            levels: 1,
            max_model_error: 2.5e-4,
            model_error_noise_factor: 3.0,
            min_central_texture: 0.3,
            support_correction: true,
            max_support_offset: 2.0,
            max_sd_ux_px: 0.02,
        }
    }
}

/// What the classification says about a pixel (the seed's Fig. 4 classes).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
#[repr(u8)]
pub enum FlowClass {
    /// Confident: depth is reported.
    Valid = 0,
    /// The variance bound is too high (aperture problem, no texture).
    VarianceTooHigh = 1,
    /// The model error is too high (occlusion, brightness change).
    ModelErrorTooHigh = 2,
    /// Too close to the image border for the filters.
    Border = 3,
}

impl FlowClass {
    /// From the stored byte.
    pub fn from_u8(v: u8) -> Option<Self> {
        Some(match v {
            0 => Self::Valid,
            1 => Self::VarianceTooHigh,
            2 => Self::ModelErrorTooHigh,
            3 => Self::Border,
            _ => return None,
        })
    }
}

/// The flow field of the central frame with its confidence.
#[derive(Clone, Debug)]
pub struct Flow {
    /// Displacement along x at each pixel (px/frame; NaN where not estimated): the window's
    /// estimate moved to the pixel when [`FlowParams::support_correction`] is on.
    pub ux_px: GrayF32,
    /// The window's own estimate of u_x, which holds at the pixel plus
    /// (`support_dx_px`, `support_dy_px`): what [`support_point_map`] triangulates.
    pub ux_window_px: GrayF32,
    /// Displacement along y (px/frame); ≈ 0 for stage motion along the camera's x axis.
    pub uy_px: GrayF32,
    /// Model error `λ₃ / trace` (dimensionless).
    pub model_error: GrayF32,
    /// Lower bound on the standard deviation of `u_x` (px/frame).
    pub sd_ux_px: GrayF32,
    /// Trace of the structure tensor (gradient energy in the window).
    pub tensor_trace: GrayF32,
    /// `I_x²` energy in the σ/2 window over that in the σ window.
    pub central_texture: GrayF32,
    /// x offset (px) from the pixel to where the window's estimate of `u_x` applies: for a
    /// flow varying linearly across the window, `u_x(estimate) = u_x(pixel) + ∇u_x·(dx, dy)`
    /// with `(dx, dy)` the first row of `J_s⁻¹·Σ w·δ·(I_x², I_x·I_y)` (δ: offset from the
    /// pixel, w: the window). Without cross terms it is the `I_x²`-weighted centroid.
    pub support_dx_px: GrayF32,
    /// y offset (px) of that point.
    pub support_dy_px: GrayF32,
    /// [`FlowClass`] per pixel, as bytes.
    pub class: Image<u8>,
    /// Index of the frame the flow (and depth) refers to: the central one.
    pub reference_frame: usize,
    /// The residual variance floor (median over the image) used by the variance bound.
    pub residual_floor: f64,
    /// Median smallest eigenvalue `λ₃` over the image: the model error test's noise level.
    pub lambda3_floor: f64,
}

impl Flow {
    /// Share of pixels in each class: `[valid, variance, model error, border]`.
    pub fn class_shares(&self) -> [f64; 4] {
        let mut counts = [0usize; 4];
        for &c in self.class.as_slice() {
            counts[usize::from(c.min(3))] += 1;
        }
        let n = self.class.len().max(1) as f64;
        counts.map(|c| c as f64 / n)
    }

    /// Median |u_y| over valid pixels (px/frame): the check that the stage moved along x.
    pub fn median_abs_uy_px(&self) -> Option<f64> {
        let mut v: Vec<f32> = self
            .uy_px
            .as_slice()
            .iter()
            .zip(self.class.as_slice())
            .filter(|&(u, &c)| c == FlowClass::Valid as u8 && u.is_finite())
            .map(|(u, _)| u.abs())
            .collect();
        median(&mut v)
    }

    /// Median u_x over valid pixels (px/frame).
    pub fn median_ux_px(&self) -> Option<f64> {
        let mut v: Vec<f32> = self
            .ux_px
            .as_slice()
            .iter()
            .zip(self.class.as_slice())
            .filter(|&(u, &c)| c == FlowClass::Valid as u8 && u.is_finite())
            .map(|(u, _)| *u)
            .collect();
        median(&mut v)
    }
}

fn median(v: &mut [f32]) -> Option<f64> {
    if v.is_empty() {
        return None;
    }
    let mid = v.len() / 2;
    let (_, m, _) = v.select_nth_unstable_by(mid, f32::total_cmp);
    Some(f64::from(*m))
}

/// Averages several exposures per stage position (the seed averaged 5–20 video frames
/// against sensor noise): `groups[k]` holds the exposures of position `k`.
pub fn average_exposures(groups: &[Vec<GrayF32>]) -> Result<Vec<GrayF32>> {
    let mut out = Vec::with_capacity(groups.len());
    for (k, group) in groups.iter().enumerate() {
        let Some(first) = group.first() else {
            return Err(FlowError::InvalidParameter {
                name: format!("exposures of position {k}"),
                value: 0.0,
                reason: "each position needs at least one exposure",
            });
        };
        let mut sum = first.clone();
        for e in &group[1..] {
            check_size(first, e)?;
            for (s, v) in sum.as_mut_slice().iter_mut().zip(e.as_slice()) {
                *s += v;
            }
        }
        let n = group.len() as f32;
        sum.as_mut_slice().iter_mut().for_each(|s| *s /= n);
        out.push(sum);
    }
    Ok(out)
}

fn check_size(a: &GrayF32, b: &GrayF32) -> Result<()> {
    if a.size() == b.size() {
        Ok(())
    } else {
        Err(FlowError::SizeMismatch {
            a: a.size(),
            b: b.size(),
        })
    }
}

fn invalid(name: &str, value: f64, reason: &'static str) -> FlowError {
    FlowError::InvalidParameter {
        name: name.into(),
        value,
        reason,
    }
}

fn check(frames: &[GrayF32], params: &FlowParams) -> Result<kernels::FilterSet> {
    if frames.len() < 3 {
        return Err(FlowError::TooFewFrames { got: frames.len() });
    }
    let Some(set) = kernels::for_frames(frames.len()) else {
        return Err(FlowError::FrameCount { got: frames.len() });
    };
    for (i, f) in frames.iter().enumerate() {
        if f.size() != frames[0].size() {
            return Err(FlowError::FrameSize {
                index: i,
                size: f.size(),
                first: frames[0].size(),
            });
        }
        if f.as_slice().iter().any(|v| !v.is_finite()) {
            return Err(FlowError::NonFiniteFrame { index: i });
        }
    }
    if !(params.tensor_sigma_px.is_finite() && params.tensor_sigma_px >= 0.5) {
        return Err(invalid(
            "tensor_sigma_px",
            params.tensor_sigma_px,
            "must be at least 0.5",
        ));
    }
    if let Some(s) = params.prefilter_sigma_px
        && !(s.is_finite() && s > 0.0)
    {
        return Err(invalid("prefilter_sigma_px", s, "must be finite and > 0"));
    }
    if !(1..=8).contains(&params.levels) {
        return Err(invalid("levels", params.levels as f64, "must be 1 to 8"));
    }
    for (name, v) in [
        ("max_model_error", params.max_model_error),
        ("model_error_noise_factor", params.model_error_noise_factor),
        ("min_central_texture", params.min_central_texture),
        ("max_support_offset", params.max_support_offset),
        ("max_sd_ux_px", params.max_sd_ux_px),
    ] {
        if !(v.is_finite() && v > 0.0) {
            return Err(invalid(name, v, "must be finite and > 0"));
        }
    }
    let (w, h) = frames[0].size();
    let margin = border_margin(&set, params.tensor_sigma_px);
    let min_size = (2 * margin + 1) << (params.levels - 1);
    if w < min_size || h < min_size {
        return Err(FlowError::WindowTooLarge {
            window: (min_size, min_size),
            image: (w, h),
        });
    }
    Ok(set)
}

/// Pixels from the border that the filters and the window reach beyond the image.
fn border_margin(set: &kernels::FilterSet, sigma: f64) -> usize {
    // The whole Gaussian window (radius round(4σ), as gaussian_kernel) inside the image: a
    // mirrored border moves the opposite way and would bias the pixels that see it.
    set.spatial_radius() + ((sigma * 8.0 + 1.0).round() as usize | 1) / 2
}

/// Estimates the flow of the central frame of `frames` (3 or 5 equally spaced frames).
pub fn estimate_flow(frames: &[GrayF32], params: &FlowParams) -> Result<Flow> {
    let set = check(frames, params)?;
    let frames: Vec<GrayF32> = match params.prefilter_sigma_px {
        Some(s) => frames
            .iter()
            .map(|f| gaussian_high_pass(f, s))
            .collect::<std::result::Result<_, _>>()?,
        None => frames.to_vec(),
    };
    // Gaussian pyramid, finest first.
    let mut pyramid = vec![frames];
    for _ in 1..params.levels {
        let Some(last) = pyramid.last() else { break };
        let next: Vec<GrayF32> = last.iter().map(downsample).collect();
        pyramid.push(next);
    }
    let mut flow: Option<Flow> = None;
    for level in pyramid.iter().rev() {
        let (w, h) = level[0].size();
        flow = Some(match flow {
            None => tensor_flow(level, &set, params)?,
            Some(coarse) => {
                let (ux, uy) = upsample_flow(&coarse, w, h, params.tensor_sigma_px)?;
                let warped = warp_frames(level, &ux, &uy);
                let mut fine = tensor_flow(&warped, &set, params)?;
                for (f, u) in fine.ux_px.as_mut_slice().iter_mut().zip(ux.as_slice()) {
                    *f += u;
                }
                for (f, u) in fine.uy_px.as_mut_slice().iter_mut().zip(uy.as_slice()) {
                    *f += u;
                }
                // The variance bound was relative to the remainder; re-classify against the
                // full flow.
                classify(&mut fine, &set, params);
                fine
            }
        });
    }
    let mut flow = flow.ok_or(FlowError::TooFewFrames { got: 0 })?;
    flow.ux_window_px = flow.ux_px.clone();
    if params.support_correction {
        correct_support(&mut flow, params.tensor_sigma_px);
    }
    Ok(flow)
}

/// `u(p) = u(c) + ∇u·(p − c)`: the estimate, which holds at the window's information
/// centroid `c`, moved to the pixel `p`; `∇u` from differences of the estimates `2σ` px
/// away, over valid pixels only (central where both sides are valid, else one-sided).
fn correct_support(flow: &mut Flow, sigma: f64) {
    let s = (2.0 * sigma).ceil() as usize;
    let (w, h) = flow.ux_px.size();
    let f: &Flow = flow;
    let valid = |x: usize, y: usize| f.class[(x, y)] == FlowClass::Valid as u8;
    let u = &f.ux_window_px;
    let d = s as f32;
    let pick = |a: Option<f32>, here: f32, b: Option<f32>| match (a, b) {
        (Some(a), Some(b)) => (b - a) / (2.0 * d),
        (Some(a), None) => (here - a) / d,
        (None, Some(b)) => (b - here) / d,
        (None, None) => 0.0,
    };
    let mut out = u.clone();
    out.as_mut_slice()
        .par_chunks_mut(w)
        .enumerate()
        .for_each(|(y, row)| {
            for (x, o) in row.iter_mut().enumerate() {
                if !valid(x, y) {
                    continue;
                }
                let here = u[(x, y)];
                let gx = pick(
                    (x >= s && valid(x - s, y)).then(|| u[(x - s, y)]),
                    here,
                    (x + s < w && valid(x + s, y)).then(|| u[(x + s, y)]),
                );
                let gy = pick(
                    (y >= s && valid(x, y - s)).then(|| u[(x, y - s)]),
                    here,
                    (y + s < h && valid(x, y + s)).then(|| u[(x, y + s)]),
                );
                let c = gx * f.support_dx_px[(x, y)] + gy * f.support_dy_px[(x, y)];
                if c.is_finite() {
                    *o = here - c;
                }
            }
        });
    flow.ux_px = out;
}

/// Halves the resolution: Gaussian σ = 1 px, then every second pixel.
fn downsample(f: &GrayF32) -> GrayF32 {
    let blurred = gaussian_blur(f, 1.0, Border::Reflect101).unwrap_or_else(|_| f.clone());
    let (w, h) = f.size();
    GrayF32::from_fn(w.div_ceil(2), h.div_ceil(2), |x, y| blurred[(2 * x, 2 * y)])
}

/// The coarse flow at the finer level's size (values doubled), invalid pixels filled by
/// normalized convolution from their valid neighbours.
fn upsample_flow(coarse: &Flow, w: usize, h: usize, sigma: f64) -> Result<(GrayF32, GrayF32)> {
    let certainty = coarse.class.map(|c| {
        if c == FlowClass::Valid as u8 {
            1.0f32
        } else {
            0.0
        }
    });
    let fill = |u: &GrayF32| -> Result<GrayF32> {
        let filled = fill_unknown(u, &certainty, 2.0 * sigma)?;
        Ok(filled.map(|v| if v.is_finite() { v } else { 0.0 }))
    };
    let (ux, uy) = (fill(&coarse.ux_px)?, fill(&coarse.uy_px)?);
    let (cw, ch) = coarse.ux_px.size();
    let up = |u: &GrayF32| {
        GrayF32::from_fn(w, h, |x, y| {
            let xs = (x as f32 + 0.5) / 2.0 - 0.5;
            let ys = (y as f32 + 0.5) / 2.0 - 0.5;
            let (xc, yc) = (
                xs.clamp(0.0, (cw - 1) as f32),
                ys.clamp(0.0, (ch - 1) as f32),
            );
            2.0 * sample_bilinear(u, xc, yc).unwrap_or(0.0)
        })
    };
    Ok((up(&ux), up(&uy)))
}

/// Keys' cubic convolution weights (a = −0.5) for the fractional offset `t` ∈ [0, 1).
fn cubic_weights(t: f32) -> [f32; 4] {
    let a = -0.5f32;
    let w = |x: f32| {
        let x = x.abs();
        if x <= 1.0 {
            ((a + 2.0) * x - (a + 3.0)) * x * x + 1.0
        } else if x < 2.0 {
            ((a * x - 5.0 * a) * x + 8.0 * a) * x - 4.0 * a
        } else {
            0.0
        }
    };
    [w(1.0 + t), w(t), w(1.0 - t), w(2.0 - t)]
}

fn bicubic_clamped(img: &GrayF32, x: f32, y: f32) -> f32 {
    let (w, h) = img.size();
    let (xf, yf) = (x.floor(), y.floor());
    let (wx, wy) = (cubic_weights(x - xf), cubic_weights(y - yf));
    let (xi, yi) = (xf as isize, yf as isize);
    let mut sum = 0.0;
    for (j, wyj) in wy.iter().enumerate() {
        let yy = (yi + j as isize - 1).clamp(0, h as isize - 1) as usize;
        let row = img.row(yy);
        let mut acc = 0.0;
        for (i, wxi) in wx.iter().enumerate() {
            let xx = (xi + i as isize - 1).clamp(0, w as isize - 1) as usize;
            acc += wxi * row[xx];
        }
        sum += wyj * acc;
    }
    sum
}

/// Frame `k` resampled at `x + (k − c)·u`: with the right flow every frame looks like the
/// central one.
fn warp_frames(frames: &[GrayF32], ux: &GrayF32, uy: &GrayF32) -> Vec<GrayF32> {
    let c = (frames.len() / 2) as f32;
    frames
        .iter()
        .enumerate()
        .map(|(k, f)| {
            let s = k as f32 - c;
            if s == 0.0 {
                return f.clone();
            }
            let (w, h) = f.size();
            let mut out = GrayF32::new(w, h, 0.0);
            out.as_mut_slice()
                .par_chunks_mut(w)
                .enumerate()
                .for_each(|(y, row)| {
                    for (x, o) in row.iter_mut().enumerate() {
                        *o = bicubic_clamped(
                            f,
                            x as f32 + s * ux[(x, y)],
                            y as f32 + s * uy[(x, y)],
                        );
                    }
                });
            out
        })
        .collect()
}

/// `Σ taps[k]·frames[k]`.
fn temporal(frames: &[GrayF32], taps: &[f32]) -> GrayF32 {
    let (w, h) = frames[0].size();
    let mut out = GrayF32::new(w, h, 0.0);
    out.as_mut_slice()
        .par_chunks_mut(w * 16)
        .enumerate()
        .for_each(|(band, chunk)| {
            let start = band * w * 16;
            for (f, &t) in frames.iter().zip(taps) {
                if t == 0.0 {
                    continue;
                }
                let src = &f.as_slice()[start..start + chunk.len()];
                for (o, v) in chunk.iter_mut().zip(src) {
                    *o += t * v;
                }
            }
        });
    out
}

/// One level: derivatives, tensor, TLS solution and confidence.
fn tensor_flow(frames: &[GrayF32], set: &kernels::FilterSet, params: &FlowParams) -> Result<Flow> {
    let smooth_t = temporal(frames, &set.temporal_smoothing);
    // Equilibration: I_t scaled to the noise level of I_x and I_y; u is scaled back below.
    let balance = set.noise_balance();
    let taps_t: Vec<f32> = set
        .temporal_derivative
        .iter()
        .map(|&v| (f64::from(v) * balance) as f32)
        .collect();
    let deriv_t = temporal(frames, &taps_t);
    let (d, p) = (&set.spatial_derivative, &set.spatial_smoothing);
    let ix = convolve_separable(&smooth_t, d, p, Border::Reflect101)?;
    let iy = convolve_separable(&smooth_t, p, d, Border::Reflect101)?;
    let it = convolve_separable(&deriv_t, p, p, Border::Reflect101)?;
    drop((smooth_t, deriv_t));
    let g = gaussian_kernel(params.tensor_sigma_px)?;
    let product = |a: &GrayF32, b: &GrayF32| -> Result<GrayF32> {
        let mut prod = a.clone();
        prod.as_mut_slice()
            .par_iter_mut()
            .zip(b.as_slice())
            .for_each(|(x, y)| *x *= y);
        Ok(convolve_separable(&prod, &g, &g, Border::Reflect101)?)
    };
    let jxx = product(&ix, &ix)?;
    let jxy = product(&ix, &iy)?;
    let jyy = product(&iy, &iy)?;
    let jxt = product(&ix, &it)?;
    let jyt = product(&iy, &it)?;
    let jtt = product(&it, &it)?;
    // The x-gradient energy near the pixel: u_x is measured by I_x alone (a horizontal edge
    // gives none), so a pixel whose own neighbourhood has none borrows its window's motion.
    let mut ix2 = ix.clone();
    ix2.as_mut_slice().par_iter_mut().for_each(|x| *x *= *x);
    let central = {
        let gi = gaussian_kernel(params.tensor_sigma_px / 2.0)?;
        convolve_separable(&ix2, &gi, &gi, Border::Reflect101)?
    };
    // Where the window's estimate of u_x applies: for a flow varying linearly across the
    // window, u_x(est) = u_x(p) + ∇u_x·A with A = first row of J_s⁻¹·Σ w·δ·(I_x², I_x I_y)
    // (δ the offset from p). First moments with the kernel g(δ)·δ.
    let r = (g.len() / 2) as f32;
    let g_moment: Vec<f32> = g
        .iter()
        .enumerate()
        .map(|(i, v)| v * (i as f32 - r))
        .collect();
    let mut ixy = ix.clone();
    ixy.as_mut_slice()
        .par_iter_mut()
        .zip(iy.as_slice())
        .for_each(|(x, y)| *x *= y);
    let moment = |img: &GrayF32, along_x: bool| -> Result<GrayF32> {
        if along_x {
            Ok(convolve_separable(img, &g_moment, &g, Border::Reflect101)?)
        } else {
            Ok(convolve_separable(img, &g, &g_moment, Border::Reflect101)?)
        }
    };
    let mxx_x = moment(&ix2, true)?;
    let mxx_y = moment(&ix2, false)?;
    let mxy_x = moment(&ixy, true)?;
    let mxy_y = moment(&ixy, false)?;
    drop(ixy);
    drop(ix2);
    drop((ix, iy, it));
    let (w, h) = frames[0].size();
    let mut flow = Flow {
        ux_px: GrayF32::new(w, h, f32::NAN),
        ux_window_px: GrayF32::new(w, h, f32::NAN),
        uy_px: GrayF32::new(w, h, f32::NAN),
        model_error: GrayF32::new(w, h, f32::NAN),
        sd_ux_px: GrayF32::new(w, h, f32::NAN),
        tensor_trace: GrayF32::new(w, h, f32::NAN),
        central_texture: GrayF32::new(w, h, f32::NAN),
        support_dx_px: GrayF32::new(w, h, 0.0),
        support_dy_px: GrayF32::new(w, h, 0.0),
        class: Image::new(w, h, FlowClass::Border as u8),
        reference_frame: frames.len() / 2,
        residual_floor: 0.0,
        lambda3_floor: 0.0,
    };
    // Per pixel: [u_x, u_y, model error, residual variance σ²·(1+|u|²) (in sd_ux_px until
    // the floor is known), [(J_s − λ₃I)⁻¹]_xx, trace, support dx, support dy, central
    // texture].
    let b_eq = balance as f32;
    let mut rec = vec![[0f32; 9]; w * h];
    rec.par_chunks_mut(w).enumerate().for_each(|(y, row)| {
        for (x, out) in row.iter_mut().enumerate() {
            let i = y * w + x;
            let (xx, xy, yy) = (jxx.as_slice()[i], jxy.as_slice()[i], jyy.as_slice()[i]);
            let tt = jtt.as_slice()[i];
            let j = [
                f64::from(xx),
                f64::from(xy),
                f64::from(yy),
                f64::from(jxt.as_slice()[i]),
                f64::from(jyt.as_slice()[i]),
                f64::from(tt),
            ];
            let r = solve_tensor(j);
            // Back from the equilibrated time axis: u = u'/s; the inverse refers to the
            // scaled equation, divided by s² for u.
            let (a, b, d) = (j[0], j[1], j[2]);
            let det = a * d - b * b;
            let (sdx, sdy) = if det > 0.0 {
                let first_row = |mxx: &GrayF32, mxy: &GrayF32| {
                    ((d * f64::from(mxx.as_slice()[i]) - b * f64::from(mxy.as_slice()[i])) / det)
                        as f32
                };
                (first_row(&mxx_x, &mxy_x), first_row(&mxx_y, &mxy_y))
            } else {
                (0.0, 0.0)
            };
            let ct = if xx > 0.0 {
                central.as_slice()[i] / xx
            } else {
                0.0
            };
            *out = [
                r[0] / b_eq,
                r[1] / b_eq,
                r[2],
                r[3],
                r[4] / (b_eq * b_eq),
                xx + yy + tt,
                sdx,
                sdy,
                ct,
            ];
        }
    });
    let mut inv_xx = GrayF32::new(w, h, f32::NAN);
    for (k, img) in [
        &mut flow.ux_px,
        &mut flow.uy_px,
        &mut flow.model_error,
        &mut flow.sd_ux_px,
        &mut inv_xx,
        &mut flow.tensor_trace,
        &mut flow.support_dx_px,
        &mut flow.support_dy_px,
        &mut flow.central_texture,
    ]
    .into_iter()
    .enumerate()
    {
        img.as_mut_slice()
            .par_iter_mut()
            .zip(rec.par_iter())
            .for_each(|(o, r)| *o = r[k]);
    }
    drop(rec);
    // The residual floor: the median residual variance over the image's textured pixels.
    let margin = border_margin(set, params.tensor_sigma_px);
    let mut res: Vec<f32> = Vec::new();
    for y in margin..h.saturating_sub(margin) {
        for x in margin..w.saturating_sub(margin) {
            let r = flow.sd_ux_px[(x, y)];
            if r.is_finite() && flow.ux_px[(x, y)].is_finite() {
                res.push(r);
            }
        }
    }
    let floor = median(&mut res).unwrap_or(0.0).max(f64::MIN_POSITIVE);
    flow.residual_floor = floor;
    let mut l3: Vec<f32> = Vec::new();
    for y in margin..h.saturating_sub(margin) {
        for x in margin..w.saturating_sub(margin) {
            let v = flow.model_error[(x, y)] * flow.tensor_trace[(x, y)];
            if v.is_finite() {
                l3.push(v);
            }
        }
    }
    flow.lambda3_floor = median(&mut l3).unwrap_or(0.0);
    let n_eff = 4.0 * std::f64::consts::PI * params.tensor_sigma_px * params.tensor_sigma_px;
    for (s, k) in flow
        .sd_ux_px
        .as_mut_slice()
        .iter_mut()
        .zip(inv_xx.as_slice())
    {
        let sigma2 = f64::from(*s).max(floor);
        *s = if k.is_finite() && *k > 0.0 {
            (sigma2 * f64::from(*k) / n_eff).sqrt() as f32
        } else {
            f32::INFINITY
        };
    }
    classify(&mut flow, set, params);
    Ok(flow)
}

/// Sets the class of every pixel from the thresholds.
fn classify(flow: &mut Flow, set: &kernels::FilterSet, params: &FlowParams) {
    let (w, h) = flow.ux_px.size();
    let margin = border_margin(set, params.tensor_sigma_px);
    let mut class = std::mem::replace(&mut flow.class, Image::new(0, 0, 0));
    let f: &Flow = flow;
    let max_offset = (params.max_support_offset * params.tensor_sigma_px) as f32;
    class
        .as_mut_slice()
        .par_chunks_mut(w.max(1))
        .enumerate()
        .for_each(|(y, row)| {
            for (x, c) in row.iter_mut().enumerate() {
                let inside = x >= margin && y >= margin && x + margin < w && y + margin < h;
                let ux = f.ux_px[(x, y)];
                let sd = f.sd_ux_px[(x, y)];
                let me = f64::from(f.model_error[(x, y)]);
                let trace = f64::from(f.tensor_trace[(x, y)]);
                let (dx, dy) = (f.support_dx_px[(x, y)], f.support_dy_px[(x, y)]);
                let textured = f64::from(f.central_texture[(x, y)]) >= params.min_central_texture
                    && dx * dx + dy * dy <= max_offset * max_offset;
                let me_limit = params.model_error_noise_factor * f.lambda3_floor / trace
                    + params.max_model_error;
                *c = if !inside {
                    FlowClass::Border
                } else if !(ux.is_finite() && f64::from(sd) <= params.max_sd_ux_px && textured) {
                    FlowClass::VarianceTooHigh
                } else if me.is_nan() || me > me_limit {
                    FlowClass::ModelErrorTooHigh
                } else {
                    FlowClass::Valid
                } as u8;
            }
        });
    flow.class = class;
}

/// The smallest eigenvalue of the symmetric positive semi-definite 3×3 matrix
/// `[a b c; b d e; c e f]`: Newton's method on the characteristic polynomial from 0, which
/// for a polynomial with real roots converges monotonically to the smallest one (no
/// trigonometry; a few iterations where λ₃ ≪ λ₂, the common case).
fn smallest_eigenvalue(a: f64, b: f64, c: f64, d: f64, e: f64, f: f64) -> f64 {
    // det(λI − J) = λ³ − c2·λ² + c1·λ − c0.
    let c2 = a + d + f;
    let c1 = a * d + a * f + d * f - b * b - c * c - e * e;
    let c0 = a * (d * f - e * e) - b * (b * f - e * c) + c * (b * e - d * c);
    if c0 <= 0.0 {
        return 0.0;
    }
    let mut l = 0.0f64;
    for _ in 0..64 {
        let p = ((l - c2) * l + c1) * l - c0;
        let dp = (3.0 * l - 2.0 * c2) * l + c1;
        if dp <= 0.0 {
            break;
        }
        let step = p / dp;
        l -= step;
        if step.abs() <= 1e-15 * l.abs().max(1e-300) {
            break;
        }
    }
    l
}

/// TLS solution of one tensor `[Jxx, Jxy, Jyy, Jxt, Jyt, Jtt]`:
/// `[u_x, u_y, model error, residual variance, [(J_s − λ₃I)⁻¹]_xx]`.
fn solve_tensor(j: [f64; 6]) -> [f32; 5] {
    let [xx, xy, yy, xt, yt, tt] = j;
    let trace = xx + yy + tt;
    if trace.is_nan() || trace <= 0.0 {
        return [f32::NAN, f32::NAN, f32::NAN, f32::NAN, f32::NAN];
    }
    let l3 = smallest_eigenvalue(xx, xy, xt, yy, yt, tt).max(0.0);
    // (J_s − λ₃ I)·u = −(Jxt, Jyt): the first two rows of (J − λ₃I)·(u_x, u_y, 1) = 0.
    let (a, b, d) = (xx - l3, xy, yy - l3);
    let det = a * d - b * b;
    let me = (l3 / trace) as f32;
    if det.is_nan() || det <= 1e-12 * trace * trace {
        return [f32::NAN, f32::NAN, me, f32::NAN, f32::NAN];
    }
    let ux = (-xt * d + yt * b) / det;
    let uy = (-yt * a + xt * b) / det;
    let residual = l3 * (1.0 + ux * ux + uy * uy);
    [ux as f32, uy as f32, me, residual as f32, (d / det) as f32]
}

/// Depth `Z = −f·V_x/u_x` (mm) of the valid pixels of `flow`, NaN elsewhere; `step_mm` is
/// the stage shift between consecutive frames along the camera's x axis.
pub fn depth_map(flow: &Flow, focal_px: f64, step_mm: f64) -> Result<GrayF32> {
    if !(focal_px.is_finite() && focal_px > 0.0) {
        return Err(invalid("focal_px", focal_px, "must be finite and > 0"));
    }
    if !(step_mm.is_finite() && step_mm != 0.0) {
        return Err(invalid("step_mm", step_mm, "must be finite and not 0"));
    }
    Ok(GrayF32::from_fn(
        flow.ux_px.width(),
        flow.ux_px.height(),
        |x, y| {
            let u = f64::from(flow.ux_px[(x, y)]);
            let z = -focal_px * step_mm / u;
            if flow.class[(x, y)] == FlowClass::Valid as u8 && z.is_finite() && z > 0.0 {
                z as f32
            } else {
                f32::NAN
            }
        },
    ))
}

/// Point map (mm) in the camera frame of the central frame, each valid pixel's point placed
/// where its window's estimate holds (the pixel plus the support offset) with the depth of
/// the window's own u_x: exact for any surface whose flow is linear across the window (every
/// plane), without the gradient estimate [`FlowParams::support_correction`] needs. NaN where
/// not valid. The points do not sit exactly on the pixel grid; use [`depth_map`] and
/// [`point_map`] for per-pixel values.
pub fn support_point_map(flow: &Flow, intrinsics: &Intrinsics, step_mm: f64) -> Result<PointMap> {
    let (fx, fy) = (intrinsics.fx_px, intrinsics.fy_px);
    if !(fx.is_finite() && fx > 0.0 && fy.is_finite() && fy > 0.0) {
        return Err(invalid("focal_px", fx, "must be finite and > 0"));
    }
    if !(step_mm.is_finite() && step_mm != 0.0) {
        return Err(invalid("step_mm", step_mm, "must be finite and not 0"));
    }
    let (cx, cy) = (intrinsics.cx_px, intrinsics.cy_px);
    Ok(Image::from_fn(
        flow.ux_px.width(),
        flow.ux_px.height(),
        |x, y| {
            let z = -fx * step_mm / f64::from(flow.ux_window_px[(x, y)]);
            if flow.class[(x, y)] != FlowClass::Valid as u8 || !(z.is_finite() && z > 0.0) {
                return [f32::NAN; 3];
            }
            let qx = x as f64 + f64::from(flow.support_dx_px[(x, y)]);
            let qy = y as f64 + f64::from(flow.support_dy_px[(x, y)]);
            [
                ((qx - cx) * z / fx) as f32,
                ((qy - cy) * z / fy) as f32,
                z as f32,
            ]
        },
    ))
}

/// Point map (mm) in the camera frame of the reference (central) frame from a depth map.
pub fn point_map(depth_mm: &GrayF32, intrinsics: &Intrinsics) -> PointMap {
    let (fx, fy) = (intrinsics.fx_px, intrinsics.fy_px);
    let (cx, cy) = (intrinsics.cx_px, intrinsics.cy_px);
    Image::from_fn(depth_mm.width(), depth_mm.height(), |x, y| {
        let z = f64::from(depth_mm[(x, y)]);
        if z.is_finite() {
            [
                ((x as f64 - cx) * z / fx) as f32,
                ((y as f64 - cy) * z / fy) as f32,
                z as f32,
            ]
        } else {
            [f32::NAN; 3]
        }
    })
}

#[cfg(test)]
#[allow(clippy::unwrap_used, reason = "tests fail loudly")]
mod tests {
    use super::*;

    fn texture(x: f64, y: f64) -> f32 {
        (100.0
            + 30.0 * (0.31 * x + 0.17 * y).sin()
            + 20.0 * (0.23 * x - 0.41 * y).sin()
            + 15.0 * (0.53 * x + 0.07 * y).cos()
            + 10.0 * (0.11 * x - 0.61 * y).cos()) as f32
    }

    fn translating(n: usize, ux: f64, uy: f64) -> Vec<GrayF32> {
        (0..n)
            .map(|k| {
                let t = k as f64 - (n / 2) as f64;
                GrayF32::from_fn(160, 120, |x, y| {
                    texture(x as f64 - ux * t, y as f64 - uy * t)
                })
            })
            .collect()
    }

    #[test]
    fn eigenvalue_matches_nalgebra() {
        let m = nalgebra::Matrix3::<f64>::new(4.0, 1.0, 0.5, 1.0, 3.0, 0.2, 0.5, 0.2, 0.1);
        let e = m.symmetric_eigenvalues().min();
        let got = smallest_eigenvalue(4.0, 1.0, 0.5, 3.0, 0.2, 0.1);
        assert!((got - e).abs() < 1e-12, "{got} vs {e}");
    }

    #[test]
    fn recovers_a_translation_of_smooth_texture() {
        for n in [3, 5] {
            for ux in [-0.9, -0.5, -0.2, 0.3, 0.7] {
                let f = estimate_flow(&translating(n, ux, 0.0), &FlowParams::default()).unwrap();
                let m = f.median_ux_px().unwrap();
                let tol = if n == 5 { 3e-4 } else { 8.5e-3 };
                assert!((m - ux).abs() < tol * ux.abs(), "{n} frames, u {ux}: {m}");
                assert!(f.median_abs_uy_px().unwrap() < 1e-3);
                assert!(f.class_shares()[0] > 0.5, "{:?}", f.class_shares());
            }
        }
    }

    #[test]
    fn pyramid_extends_the_range() {
        let frames = translating(5, -6.5, 0.0);
        let plain = estimate_flow(&frames, &FlowParams::default()).unwrap();
        let pyr = estimate_flow(
            &frames,
            &FlowParams {
                levels: 3,
                ..FlowParams::default()
            },
        )
        .unwrap();
        let m = pyr.median_ux_px().unwrap();
        assert!((m + 6.5).abs() < 0.01, "pyramid: {m}");
        let p = plain.median_ux_px().map_or(0.0, |m| m);
        assert!(
            (p + 6.5).abs() > 0.05 || plain.class_shares()[0] < 0.5,
            "plain: {p}"
        );
    }

    #[test]
    fn bad_input_is_an_error() {
        let f = translating(5, 0.5, 0.0);
        let p = FlowParams::default();
        assert!(matches!(
            estimate_flow(&f[..2], &p),
            Err(FlowError::TooFewFrames { got: 2 })
        ));
        assert!(matches!(
            estimate_flow(&f[..4], &p),
            Err(FlowError::FrameCount { got: 4 })
        ));
        let mut g = f.clone();
        g[3] = GrayF32::new(90, 80, 0.0);
        assert!(matches!(
            estimate_flow(&g, &p),
            Err(FlowError::FrameSize { index: 3, .. })
        ));
        let mut g = f.clone();
        g[1][(3, 3)] = f32::NAN;
        assert!(matches!(
            estimate_flow(&g, &p),
            Err(FlowError::NonFiniteFrame { index: 1 })
        ));
        let flow = estimate_flow(&f, &p).unwrap();
        assert!(depth_map(&flow, 900.0, 0.0).is_err());
        assert!(depth_map(&flow, f64::NAN, 1.0).is_err());
    }

    #[test]
    fn untextured_pixels_are_rejected() {
        let frames: Vec<GrayF32> = translating(5, 0.5, 0.0)
            .into_iter()
            .map(|mut f| {
                for y in 0..120 {
                    for x in 80..160 {
                        f[(x, y)] = 80.0;
                    }
                }
                f
            })
            .collect();
        let flow = estimate_flow(&frames, &FlowParams::default()).unwrap();
        for y in 12..108 {
            for x in 92..148 {
                assert_ne!(flow.class[(x, y)], FlowClass::Valid as u8, "({x}, {y})");
            }
        }
    }
}
