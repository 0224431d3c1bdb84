//! Canopy mosaics: views from a pan/tilt head fused into one world frame (the seed's §5.2,
//! "Assembly of single canopy elements to full canopy reconstruction").
//!
//! Frames: the world has x east, y north, z up (DESIGN.md §3). At pan = tilt = 0 the camera
//! looks along the bearing `pan_zero_bearing_deg` (0: north), level, with its x axis to the
//! right and its y axis down. Pan turns clockwise seen from above (toward east for a positive
//! angle), about the world's vertical axis through `origin_mm`; tilt raises the view (positive
//! up) about the panned head's horizontal axis. Offsets place the tilt axis relative to the pan
//! axis (in the panned frame) and the camera's projection centre relative to the tilt axis (in
//! the tilted frame), so a camera on a pole or off-axis is modelled exactly:
//!
//! `world_from_camera = T(origin)·R_z(−(bearing + pan))·T(tilt_axis_offset)·R_x(tilt)·T(camera_offset)·C₀`
//!
//! with `C₀` the level camera looking north.

mod cut;

use nalgebra::{Isometry3, Matrix3, Point3, Rotation3, Translation3, UnitQuaternion, Vector3};
use phyllo_image::{GrayF32, Image};

pub use cut::{Cut, CutParams, cut};

/// The geometry of a pan/tilt head.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PanTiltHead {
    /// A point on the pan axis, world frame (mm).
    pub origin_mm: [f64; 3],
    /// The tilt axis's offset from `origin_mm`, in the panned frame (mm).
    pub tilt_axis_offset_mm: [f64; 3],
    /// The camera's projection centre (of the central stage position) relative to the tilt
    /// axis, in the tilted frame (mm): e.g. `[0, 1000, 0]` for a camera 1 m out on a pole.
    pub camera_offset_mm: [f64; 3],
    /// Compass bearing of the view at pan = 0 (°, clockwise from north).
    pub pan_zero_bearing_deg: f64,
}

impl Default for PanTiltHead {
    fn default() -> Self {
        Self {
            origin_mm: [0.0; 3],
            tilt_axis_offset_mm: [0.0; 3],
            camera_offset_mm: [0.0; 3],
            pan_zero_bearing_deg: 0.0,
        }
    }
}

impl PanTiltHead {
    /// The camera's pose in the world for a pan and tilt (°).
    pub fn world_from_camera(&self, pan_deg: f64, tilt_deg: f64) -> Isometry3<f64> {
        let level_north = Rotation3::from_matrix_unchecked(Matrix3::new(
            1.0, 0.0, 0.0, //
            0.0, 0.0, 1.0, //
            0.0, -1.0, 0.0,
        ));
        let pan = UnitQuaternion::from_axis_angle(
            &Vector3::z_axis(),
            -(self.pan_zero_bearing_deg + pan_deg).to_radians(),
        );
        let tilt = UnitQuaternion::from_axis_angle(&Vector3::x_axis(), tilt_deg.to_radians());
        let t = |v: [f64; 3]| {
            Isometry3::from_parts(
                Translation3::new(v[0], v[1], v[2]),
                UnitQuaternion::identity(),
            )
        };
        let r = |q: UnitQuaternion<f64>| Isometry3::from_parts(Translation3::identity(), q);
        t(self.origin_mm)
            * r(pan)
            * t(self.tilt_axis_offset_mm)
            * r(tilt)
            * t(self.camera_offset_mm)
            * r(UnitQuaternion::from_rotation_matrix(&level_north))
    }
}

/// One view: its angles, its confident points in its camera frame (mm) and the image
/// position each point belongs to (px), for the block means.
#[derive(Clone, Debug, PartialEq)]
pub struct MosaicView {
    /// Pan (°).
    pub pan_deg: f64,
    /// Tilt (°).
    pub tilt_deg: f64,
    /// Points in the camera frame (mm).
    pub points_mm: Vec<[f32; 3]>,
    /// Image position of each point (px).
    pub pixels: Vec<[f32; 2]>,
    /// Image size (px).
    pub size_px: (usize, usize),
}

impl MosaicView {
    /// From a point map: the finite points, at their grid positions.
    pub fn from_point_map(pan_deg: f64, tilt_deg: f64, points: &Image<[f32; 3]>) -> Self {
        let (w, h) = points.size();
        let mut v = Self {
            pan_deg,
            tilt_deg,
            points_mm: Vec::new(),
            pixels: Vec::new(),
            size_px: (w, h),
        };
        for y in 0..h {
            for x in 0..w {
                let p = points[(x, y)];
                if p.iter().all(|c| c.is_finite()) {
                    v.points_mm.push(p);
                    v.pixels.push([x as f32, y as f32]);
                }
            }
        }
        v
    }

    /// From points in the camera frame (a cloud of `phyllo flow-depth --points`), their
    /// image positions by projecting with `(fx, fy, cx, cy)` (px); points behind the camera or
    /// not finite are dropped.
    pub fn from_points(
        pan_deg: f64,
        tilt_deg: f64,
        points: &[[f32; 3]],
        focal_px: (f64, f64),
        principal_point_px: (f64, f64),
        size_px: (usize, usize),
    ) -> Self {
        let mut v = Self {
            pan_deg,
            tilt_deg,
            points_mm: Vec::new(),
            pixels: Vec::new(),
            size_px,
        };
        for p in points {
            let z = f64::from(p[2]);
            if !(p.iter().all(|c| c.is_finite()) && z > 0.0) {
                continue;
            }
            let x = focal_px.0 * f64::from(p[0]) / z + principal_point_px.0;
            let y = focal_px.1 * f64::from(p[1]) / z + principal_point_px.1;
            v.points_mm.push(*p);
            v.pixels.push([x as f32, y as f32]);
        }
        v
    }
}

/// The confident points of every view in the world frame (mm), and each point's distance
/// from its view's camera (mm).
pub fn merge(head: &PanTiltHead, views: &[MosaicView]) -> (Vec<[f32; 3]>, Vec<f32>) {
    merge_kept(head, views, None)
}

/// [`merge`] of the points a [`Cut`] keeps (all of them for `None`).
pub fn merge_kept(
    head: &PanTiltHead,
    views: &[MosaicView],
    cut: Option<&Cut>,
) -> (Vec<[f32; 3]>, Vec<f32>) {
    let mut points = Vec::new();
    let mut ranges = Vec::new();
    for (i, v) in views.iter().enumerate() {
        let pose = head.world_from_camera(v.pan_deg, v.tilt_deg);
        let keep = cut.and_then(|c| c.keep.get(i));
        for (k, p) in v.points_mm.iter().enumerate() {
            if keep.is_some_and(|flags| !flags.get(k).copied().unwrap_or(true)) {
                continue;
            }
            let c = Point3::new(f64::from(p[0]), f64::from(p[1]), f64::from(p[2]));
            let w = pose * c;
            points.push([w.x as f32, w.y as f32, w.z as f32]);
            ranges.push(c.coords.norm() as f32);
        }
    }
    (points, ranges)
}

/// The mean point (camera frame) of each of `k × k` image blocks of a view, row by row (the
/// seed's quadrants for k = 2); `None` for a block without points.
pub fn block_means(view: &MosaicView, k: usize) -> Vec<Option<[f64; 3]>> {
    let (w, h) = view.size_px;
    let k = k.max(1);
    let mut sums = vec![([0.0f64; 3], 0usize); k * k];
    for (p, px) in view.points_mm.iter().zip(&view.pixels) {
        let fx = f64::from(px[0]) + 0.5;
        let fy = f64::from(px[1]) + 0.5;
        if !(fx >= 0.0 && fy >= 0.0 && fx < w as f64 && fy < h as f64) {
            continue;
        }
        let bx = ((fx * k as f64 / w as f64) as usize).min(k - 1);
        let by = ((fy * k as f64 / h as f64) as usize).min(k - 1);
        let s = &mut sums[by * k + bx];
        for (acc, v) in s.0.iter_mut().zip(p) {
            *acc += f64::from(*v);
        }
        s.1 += 1;
    }
    sums.into_iter()
        .map(|(s, n)| (n > 0).then(|| s.map(|v| v / n as f64)))
        .collect()
}

/// A triangle mesh.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Mesh {
    /// Vertices (mm).
    pub vertices: Vec<[f32; 3]>,
    /// Triangles as vertex indices, counter-clockwise seen from the cameras.
    pub faces: Vec<[u32; 3]>,
}

/// Distinct values of `v` (to 1e-6°), sorted.
fn levels(v: impl Iterator<Item = f64>) -> Vec<f64> {
    let mut l: Vec<f64> = v.collect();
    l.sort_by(f64::total_cmp);
    l.dedup_by(|a, b| (*a - *b).abs() < 1e-6);
    l
}

/// The coarse mesh of the seed: each view's `k × k` block means in the world frame as nodes of
/// one grid over the pan/tilt angles (pan to the right, tilt up), joined into triangles
/// between neighbouring nodes (two per grid cell with four nodes, one with three).
pub fn grid_mesh(head: &PanTiltHead, views: &[MosaicView], k: usize) -> Mesh {
    let k = k.max(1);
    let pans = levels(views.iter().map(|v| v.pan_deg));
    let tilts = levels(views.iter().map(|v| v.tilt_deg));
    let (cols, rows) = (pans.len() * k, tilts.len() * k);
    let mut node: Vec<Option<u32>> = vec![None; cols * rows];
    let mut mesh = Mesh::default();
    let index = |l: &[f64], v: f64| l.iter().position(|a| (a - v).abs() < 1e-6).unwrap_or(0);
    for v in views {
        let (ip, it) = (index(&pans, v.pan_deg), index(&tilts, v.tilt_deg));
        let pose = head.world_from_camera(v.pan_deg, v.tilt_deg);
        for (b, m) in block_means(v, k).into_iter().enumerate() {
            let Some(m) = m else { continue };
            let (by, bx) = (b / k, b % k);
            let col = ip * k + bx;
            // Higher tilt is higher up; image rows go down.
            let row = (tilts.len() - 1 - it) * k + by;
            let w = pose * Point3::new(m[0], m[1], m[2]);
            node[row * cols + col] = Some(mesh.vertices.len() as u32);
            mesh.vertices.push([w.x as f32, w.y as f32, w.z as f32]);
        }
    }
    for r in 0..rows.saturating_sub(1) {
        for c in 0..cols.saturating_sub(1) {
            let a = node[r * cols + c];
            let b = node[r * cols + c + 1];
            let d = node[(r + 1) * cols + c];
            let e = node[(r + 1) * cols + c + 1];
            match (a, b, d, e) {
                (Some(a), Some(b), Some(d), Some(e)) => {
                    mesh.faces.push([a, d, b]);
                    mesh.faces.push([b, d, e]);
                }
                (Some(a), Some(b), Some(d), None) => mesh.faces.push([a, d, b]),
                (Some(a), Some(b), None, Some(e)) => mesh.faces.push([a, e, b]),
                (Some(a), None, Some(d), Some(e)) => mesh.faces.push([a, d, e]),
                (None, Some(b), Some(d), Some(e)) => mesh.faces.push([b, d, e]),
                _ => {}
            }
        }
    }
    mesh
}

/// A height map of the outer canopy: the highest point (world z, mm) in each cell of a grid
/// over world x-y.
#[derive(Clone, Debug)]
pub struct HeightMap {
    /// World x of the first column's left edge (mm).
    pub x0_mm: f64,
    /// World y of the first row's top edge (mm); rows go south (decreasing y).
    pub y0_mm: f64,
    /// Cell size (mm).
    pub cell_mm: f64,
    /// Highest z per cell (mm); NaN where no point fell.
    pub z_mm: GrayF32,
}

/// The height map of `points` with square cells of `cell_mm`, or `None` for no points or a
/// cell size that is not positive or would give more than 64 million cells.
pub fn height_map(points: &[[f32; 3]], cell_mm: f64) -> Option<HeightMap> {
    if points.is_empty() || !(cell_mm.is_finite() && cell_mm > 0.0) {
        return None;
    }
    let (mut x0, mut x1, mut y0, mut y1) = (f64::MAX, f64::MIN, f64::MAX, f64::MIN);
    for p in points {
        let (x, y) = (f64::from(p[0]), f64::from(p[1]));
        x0 = x0.min(x);
        x1 = x1.max(x);
        y0 = y0.min(y);
        y1 = y1.max(y);
    }
    let w = ((x1 - x0) / cell_mm).floor() as usize + 1;
    let h = ((y1 - y0) / cell_mm).floor() as usize + 1;
    if w.checked_mul(h)? > 64_000_000 {
        return None;
    }
    let mut z = GrayF32::new(w, h, f32::NAN);
    for p in points {
        let col = ((f64::from(p[0]) - x0) / cell_mm).floor() as usize;
        let row = ((y1 - f64::from(p[1])) / cell_mm).floor() as usize;
        let cell = &mut z[(col.min(w - 1), row.min(h - 1))];
        if cell.is_nan() || p[2] > *cell {
            *cell = p[2];
        }
    }
    Some(HeightMap {
        x0_mm: x0,
        y0_mm: y1,
        cell_mm,
        z_mm: z,
    })
}

#[cfg(test)]
#[allow(clippy::unwrap_used, reason = "tests fail loudly")]
mod tests {
    use super::*;

    #[test]
    fn head_poses_follow_the_conventions() {
        let head = PanTiltHead {
            origin_mm: [100.0, 200.0, 3000.0],
            camera_offset_mm: [0.0, 500.0, 0.0],
            ..PanTiltHead::default()
        };
        // Level, pan 0: looking north, 500 mm north of the axis, camera y down.
        let p = head.world_from_camera(0.0, 0.0);
        let look = p.rotation * Vector3::z();
        assert!((look - Vector3::y()).norm() < 1e-12);
        assert!((p.rotation * Vector3::y() + Vector3::z()).norm() < 1e-12);
        assert!((p.translation.vector - Vector3::new(100.0, 700.0, 3000.0)).norm() < 1e-9);
        // Pan 90: looking east; tilt −90: looking down.
        let east = head.world_from_camera(90.0, 0.0).rotation * Vector3::z();
        assert!((east - Vector3::x()).norm() < 1e-12, "{east}");
        let down = head.world_from_camera(30.0, -90.0).rotation * Vector3::z();
        assert!((down + Vector3::z()).norm() < 1e-12, "{down}");
        // Tilting up by 30° raises the pole's tip.
        let up = head.world_from_camera(0.0, 30.0).translation.vector;
        assert!((up.z - 3000.0 - 250.0).abs() < 1e-9, "{up}");
    }

    #[test]
    fn block_means_and_mesh_of_a_grid_of_views() {
        let head = PanTiltHead::default();
        // Each view sees a wall 1 m ahead: points at z = 1000 in its camera frame.
        let wall = Image::from_fn(40, 30, |x, y| [x as f32 - 20.0, y as f32 - 15.0, 1000.0]);
        let views: Vec<MosaicView> = [
            (-10.0, 0.0),
            (0.0, 0.0),
            (10.0, 0.0),
            (-10.0, 10.0),
            (0.0, 10.0),
            (10.0, 10.0),
        ]
        .into_iter()
        .map(|(pan_deg, tilt_deg)| MosaicView::from_point_map(pan_deg, tilt_deg, &wall))
        .collect();
        let q = block_means(&views[0], 2);
        assert_eq!(q.len(), 4);
        let m = q[0].unwrap();
        assert!(
            (m[0] + 10.5).abs() < 1e-9 && (m[1] + 8.0).abs() < 1e-9,
            "{m:?}"
        );
        let mesh = grid_mesh(&head, &views, 2);
        assert_eq!(mesh.vertices.len(), 6 * 4);
        // A 6 × 4 node grid: 5 × 3 cells, two triangles each.
        assert_eq!(mesh.faces.len(), 30);
        let (pts, ranges) = merge(&head, &views);
        assert_eq!(pts.len(), 6 * 40 * 30);
        assert!(ranges.iter().all(|r| (*r - 1000.0).abs() < 1.0));
        let hm = height_map(&pts, 50.0).unwrap();
        assert!(hm.z_mm.as_slice().iter().any(|z| z.is_finite()));
        assert!(height_map(&pts, 0.0).is_none());
    }
}
