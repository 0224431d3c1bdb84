//! Graph-based segmentation (Felzenszwalb & Huttenlocher 2004, "Efficient graph-based image
//! segmentation", IJCV 59:167).
//!
//! The image (intensities 0–255 per channel) is smoothed by a Gaussian of `sigma` (mirror
//! border, `c b a | a b c`), each pixel is joined to its 8 neighbours by an edge weighted with
//! the Euclidean colour distance, and edges are taken in increasing weight: two components
//! merge when the edge weighs less than both of their internal differences plus `k / size`.
//! Components smaller than `min_size` are then merged along the remaining edges in the same
//! order. This is how scikit-image's `felzenszwalb` defines its parameters (its `scale` is `k`
//! for 0–255 images), so segment counts can be compared one to one; the seed uses σ = 0.5,
//! k = 100, min size = 100.
//!
//! Labels are numbered 0.. in the raster order of each segment's first pixel.

use phyllo_image::filter::Border;
use phyllo_image::filter::gaussian::gaussian_blur;
use phyllo_image::{GrayF32, Image, RgbU8};

/// Parameters (defaults: the seed's σ = 0.5, k = 100, min size = 100).
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct FhParams {
    /// Gaussian smoothing before segmentation (px); 0 for none.
    pub sigma: f32,
    /// Observation scale k (gray levels): larger gives fewer, larger segments.
    pub k: f32,
    /// Smallest segment (px); smaller ones are merged into a neighbour.
    pub min_size: usize,
}

impl Default for FhParams {
    fn default() -> Self {
        Self {
            sigma: 0.5,
            k: 100.0,
            min_size: 100,
        }
    }
}

/// A segmentation: one label per pixel and the number of segments.
#[derive(Clone, Debug, PartialEq)]
pub struct Segmentation {
    /// Label per pixel, `0..count`.
    pub labels: Image<u32>,
    /// Number of segments.
    pub count: usize,
}

struct Forest {
    parent: Vec<u32>,
    size: Vec<u32>,
    internal: Vec<f32>,
}

impl Forest {
    fn find(&mut self, mut i: u32) -> u32 {
        // Path halving.
        while self.parent[i as usize] != i {
            let p = self.parent[i as usize];
            self.parent[i as usize] = self.parent[p as usize];
            i = self.parent[i as usize];
        }
        i
    }

    fn join(&mut self, a: u32, b: u32) -> u32 {
        // The smaller index stays the root (so that labels follow raster order).
        let (root, child) = if a < b { (a, b) } else { (b, a) };
        self.parent[child as usize] = root;
        self.size[root as usize] += self.size[child as usize];
        root
    }
}

/// Segments a multi-channel image given as one plane per channel (values 0–255).
pub fn segment_planes(planes: &[GrayF32], p: &FhParams) -> Segmentation {
    let (w, h) = planes.first().map_or((0, 0), GrayF32::size);
    let n = w * h;
    if n == 0 {
        return Segmentation {
            labels: Image::new(w, h, 0),
            count: 0,
        };
    }
    let smooth: Vec<GrayF32> = planes
        .iter()
        .map(|pl| {
            if p.sigma > 0.0 {
                gaussian_blur(pl, f64::from(p.sigma), Border::Reflect)
                    .unwrap_or_else(|_| pl.clone())
            } else {
                pl.clone()
            }
        })
        .collect();
    let dist = |a: usize, b: usize| -> f32 {
        let mut s = 0.0f32;
        for pl in &smooth {
            let d = pl.as_slice()[a] - pl.as_slice()[b];
            s += d * d;
        }
        s.sqrt()
    };
    // Edges in scikit-image's order (right, down, down-right, up-right), then sorted by
    // weight (stably, so ties keep this order): key = weight bits << 32 | edge number.
    let mut ends: Vec<(u32, u32)> = Vec::with_capacity(4 * n);
    for y in 0..h {
        for x in 0..w - 1 {
            ends.push(((y * w + x + 1) as u32, (y * w + x) as u32));
        }
    }
    for y in 0..h - 1 {
        for x in 0..w {
            ends.push((((y + 1) * w + x) as u32, (y * w + x) as u32));
        }
    }
    for y in 0..h - 1 {
        for x in 0..w - 1 {
            ends.push((((y + 1) * w + x + 1) as u32, (y * w + x) as u32));
        }
    }
    for y in 0..h - 1 {
        for x in 0..w - 1 {
            ends.push(((y * w + x + 1) as u32, ((y + 1) * w + x) as u32));
        }
    }
    let mut keys: Vec<u64> = ends
        .iter()
        .enumerate()
        .map(|(i, &(a, b))| (u64::from(dist(a as usize, b as usize).to_bits()) << 32) | i as u64)
        .collect();
    radix_sort(&mut keys);
    let mut f = Forest {
        parent: (0..n as u32).collect(),
        size: vec![1; n],
        internal: vec![0.0; n],
    };
    for &key in &keys {
        let (a, b) = ends[(key & 0xFFFF_FFFF) as usize];
        let wgt = f32::from_bits((key >> 32) as u32);
        let (ra, rb) = (f.find(a), f.find(b));
        if ra == rb {
            continue;
        }
        let ta = f.internal[ra as usize] + p.k / f.size[ra as usize] as f32;
        let tb = f.internal[rb as usize] + p.k / f.size[rb as usize] as f32;
        if wgt < ta.min(tb) {
            let r = f.join(ra, rb);
            f.internal[r as usize] = wgt;
        }
    }
    for &key in &keys {
        let (a, b) = ends[(key & 0xFFFF_FFFF) as usize];
        let (ra, rb) = (f.find(a), f.find(b));
        if ra != rb
            && (f.size[ra as usize] < p.min_size as u32 || f.size[rb as usize] < p.min_size as u32)
        {
            f.join(ra, rb);
        }
    }
    let mut label_of_root = vec![u32::MAX; n];
    let mut count = 0u32;
    let mut labels = Image::new(w, h, 0u32);
    for i in 0..n {
        let r = f.find(i as u32) as usize;
        if label_of_root[r] == u32::MAX {
            label_of_root[r] = count;
            count += 1;
        }
        labels.as_mut_slice()[i] = label_of_root[r];
    }
    Segmentation {
        labels,
        count: count as usize,
    }
}

/// Segments an RGB image.
pub fn segment_rgb(image: &RgbU8, p: &FhParams) -> Segmentation {
    let planes: Vec<GrayF32> = (0..3).map(|c| image.map(|px| f32::from(px[c]))).collect();
    segment_planes(&planes, p)
}

/// Segments a gray image (values 0–255).
pub fn segment_gray(image: &GrayF32, p: &FhParams) -> Segmentation {
    segment_planes(std::slice::from_ref(image), p)
}

/// LSD radix sort of u64 keys, 16 bits per pass (stable, O(n)).
fn radix_sort(keys: &mut Vec<u64>) {
    let mut tmp = vec![0u64; keys.len()];
    for pass in 0..4 {
        let shift = pass * 16;
        let mut counts = vec![0usize; 1 << 16];
        for &k in keys.iter() {
            counts[((k >> shift) & 0xFFFF) as usize] += 1;
        }
        if counts.contains(&keys.len()) {
            continue;
        }
        let mut sum = 0;
        for c in &mut counts {
            let v = *c;
            *c = sum;
            sum += v;
        }
        for &k in keys.iter() {
            let d = ((k >> shift) & 0xFFFF) as usize;
            tmp[counts[d]] = k;
            counts[d] += 1;
        }
        std::mem::swap(keys, &mut tmp);
    }
}

#[cfg(test)]
#[allow(
    clippy::unwrap_used,
    reason = "test code: a failed unwrap is a failed test"
)]
mod tests {
    use super::*;

    #[test]
    fn two_flat_regions_are_two_segments() {
        let img = GrayF32::from_fn(40, 30, |x, _| if x < 20 { 50.0 } else { 200.0 });
        // Unsmoothed: a sharp edge (smoothing would leave two intermediate columns).
        let s = segment_gray(
            &img,
            &FhParams {
                sigma: 0.0,
                min_size: 10,
                ..FhParams::default()
            },
        );
        assert_eq!(s.count, 2);
        assert_eq!(s.labels[(0, 0)], 0);
        assert_eq!(s.labels[(39, 29)], 1);
        // A small blob is merged away by min_size.
        let mut img = GrayF32::new(40, 30, 50.0);
        for y in 10..13 {
            for x in 10..13 {
                img[(x, y)] = 250.0;
            }
        }
        assert_eq!(
            segment_gray(
                &img,
                &FhParams {
                    sigma: 0.0,
                    min_size: 20,
                    ..FhParams::default()
                }
            )
            .count,
            1
        );
        assert_eq!(
            segment_gray(
                &img,
                &FhParams {
                    sigma: 0.0,
                    min_size: 5,
                    ..FhParams::default()
                }
            )
            .count,
            2
        );
    }

    #[test]
    fn radix_sort_sorts() {
        let mut v: Vec<u64> = (0..5000u64)
            .map(|i| (i * 2_654_435_761) ^ (i << 40))
            .collect();
        let mut w = v.clone();
        radix_sort(&mut v);
        w.sort_unstable();
        assert_eq!(v, w);
    }
}
