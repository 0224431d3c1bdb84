//! The stereo pipeline: an image pair (and a rig) → rectified pair → disparity and
//! confidence → depth, point map and point cloud, with the inputs' hashes and the settings
//! recorded.

use std::path::{Path, PathBuf};
use std::time::Instant;

use phyllo_camera::StereoRig;
use phyllo_camera::rectify::{self, Keep};
use phyllo_camera::rigfile::{self, Rig};
use phyllo_geometry::ply::PointCloud;
use phyllo_image::{GrayF32, RgbU8};
use phyllo_stereo::matcher::{Disparity, MatchParams, match_pair};
use phyllo_stereo::triangulate::{PointMap, Rectified};
use serde::Serialize;

use crate::calibration::{Error, file_hash, rgb_u8_of};

/// How the pair is to be treated.
#[derive(Clone, Debug)]
pub struct StereoInput {
    /// Left image.
    pub left: PathBuf,
    /// Right image.
    pub right: PathBuf,
    /// Rig file (phyllo TOML, OpenCV YAML/XML, Middlebury calib.txt).
    pub rig: Option<PathBuf>,
    /// The pair is already rectified (the rig, if given, is a rectified one).
    pub rectified: bool,
    /// Matching parameters.
    pub params: MatchParams,
}

/// What a stereo run produced.
#[derive(Clone, Debug)]
pub struct StereoRun {
    /// Disparity and confidence, in the (rectified) left image.
    pub result: Disparity,
    /// The rectified left image in colour (for point colours).
    pub left_rgb: RgbU8,
    /// Triangulation constants, where a rig was given.
    pub rectified: Option<Rectified>,
    /// Rotation from the left camera's frame to the frame of the point map (identity when
    /// the pair came rectified): vectors given in the left camera frame (a reference normal,
    /// north) are turned by it before they are compared with the points.
    pub rectified_from_left: nalgebra::Rotation3<f64>,
    /// The record of the run.
    pub record: StereoRecord,
}

/// Provenance and settings of a run.
#[derive(Clone, Debug, Serialize)]
pub struct StereoRecord {
    /// Left image and its SHA-256.
    pub left: (String, String),
    /// Right image and its SHA-256.
    pub right: (String, String),
    /// Rig file and its SHA-256.
    pub rig: Option<(String, String)>,
    /// Whether phyllo rectified the pair.
    pub rectified_here: bool,
    /// Matching parameters, as text.
    pub params: String,
    /// Image size (px).
    pub size_px: (usize, usize),
    /// Share of pixels with a valid disparity.
    pub valid_share: f64,
    /// Matching time (s).
    pub match_s: f64,
}

fn image_err(path: &Path) -> impl FnOnce(phyllo_image::ImageError) -> Error + '_ {
    move |source| Error::Image {
        path: path.to_path_buf(),
        source,
    }
}

/// Reads the pair, rectifies it when needed, and matches it.
pub fn run(input: &StereoInput) -> Result<StereoRun, Error> {
    let l = phyllo_image::io::read(&input.left).map_err(image_err(&input.left))?;
    let r = phyllo_image::io::read(&input.right).map_err(image_err(&input.right))?;
    if l.size() != r.size() {
        return Err(Error::Input(format!(
            "{} is {}×{} px but {} is {}×{} px: a stereo pair must have one size",
            input.left.display(),
            l.size().0,
            l.size().1,
            input.right.display(),
            r.size().0,
            r.size().1
        )));
    }
    let size = (l.size().0 as u32, l.size().1 as u32);
    let rig: Option<StereoRig> = match &input.rig {
        None => None,
        Some(p) => match rigfile::read(p, Some(size))? {
            Rig::Stereo(s) => Some(s),
            Rig::Mono(_) => {
                return Err(Error::Input(format!(
                    "{} holds one camera; stereo needs a rig of two (for a stage set-up run \
                     `phyllo rectify --stage-baseline-mm` first)",
                    p.display()
                )));
            }
        },
    };
    if let Some(rig) = &rig
        && (rig.left.width_px, rig.left.height_px) != size
    {
        return Err(Error::Input(format!(
            "the rig's cameras are {}×{} px but the images {}×{} px",
            rig.left.width_px, rig.left.height_px, size.0, size.1
        )));
    }
    let (mut lg, mut rg, mut left_rgb) = (l.to_gray_f32(), r.to_gray_f32(), rgb_u8_of(&l));
    let mut rectified_from_left = nalgebra::Rotation3::identity();
    let (rectified, rectified_here) = match (&rig, input.rectified) {
        (None, false) => {
            return Err(Error::Input(
                "the pair is not marked rectified and no rig was given: pass --rig RIG to \
                 rectify it, or --rectified if it already is"
                    .into(),
            ));
        }
        (None, true) => (None, false),
        (Some(rig), true) => (Some(Rectified::from_rig(rig).map_err(stereo_err)?), false),
        (Some(rig), false) => {
            let rect = rectify::rectify(rig, Keep::ValidOnly)?;
            let (a, b) = rect.apply(&lg, &rg, 0.0)?;
            let (c, _) = rect.apply(&left_rgb, &rgb_u8_of(&r), [0, 0, 0])?;
            (lg, rg, left_rgb) = (a, b, c);
            rectified_from_left = rect.rectified_from_left;
            (
                Some(Rectified::from_rig(&rect.rig).map_err(stereo_err)?),
                true,
            )
        }
    };
    let t = Instant::now();
    let result = match_pair(&lg, &rg, &input.params).map_err(stereo_err)?;
    let match_s = t.elapsed().as_secs_f64();
    let valid = result
        .disparity
        .as_slice()
        .iter()
        .filter(|v| v.is_finite())
        .count();
    let record = StereoRecord {
        left: (input.left.display().to_string(), file_hash(&input.left)?),
        right: (input.right.display().to_string(), file_hash(&input.right)?),
        rig: input
            .rig
            .as_ref()
            .map(|p| Ok::<_, Error>((p.display().to_string(), file_hash(p)?)))
            .transpose()?,
        rectified_here,
        params: format!("{:?}", input.params),
        size_px: lg.size(),
        valid_share: valid as f64 / lg.len().max(1) as f64,
        match_s,
    };
    Ok(StereoRun {
        result,
        left_rgb,
        rectified,
        rectified_from_left,
        record,
    })
}

fn stereo_err(e: phyllo_stereo::StereoError) -> Error {
    Error::Input(e.to_string())
}

impl StereoRun {
    /// Depth (mm) and point map, where the run had a rig.
    pub fn geometry(&self) -> Option<(GrayF32, PointMap)> {
        self.rectified.map(|r| {
            (
                r.depth_map(&self.result.disparity),
                r.point_map(&self.result.disparity),
            )
        })
    }

    /// The point cloud: finite points with their colour and peak score, the frame and
    /// provenance in the header comments.
    pub fn cloud(&self) -> Option<PointCloud> {
        let (_, points) = self.geometry()?;
        let mut cloud =
            PointCloud::from_point_map(&points, Some(&self.left_rgb), Some(&self.result.peak));
        cloud.comments = vec![
            "phyllo stereo point cloud; mm; frame: left (rectified) camera, x right, y down, z forward".into(),
            format!("left {} sha256 {}", self.record.left.0, self.record.left.1),
            format!("right {} sha256 {}", self.record.right.0, self.record.right.1),
            format!("params {}", self.record.params),
        ];
        Some(cloud)
    }
}
