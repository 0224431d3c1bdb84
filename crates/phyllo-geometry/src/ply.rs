//! PLY point clouds (Turk 1994; the format of the Stanford 3D scanning repository).
//!
//! Written as `binary_little_endian 1.0` with one `vertex` element: `float x, y, z` (mm, in the
//! frame the points are given in — for phyllo's stereo output the left camera's: x right,
//! y down, z forward), then as present `uchar red, green, blue`, `float confidence`,
//! `float nx, ny, nz`. A comment line records the frame and unit.

use std::io::{BufRead, BufReader, BufWriter, Read, Write};
use std::path::{Path, PathBuf};

use phyllo_image::{GrayF32, Image, RgbU8};

/// Errors of PLY reading and writing.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum PlyError {
    /// The file could not be read or written.
    #[error("{}: {source}", path.display())]
    Io {
        /// The file.
        path: PathBuf,
        /// What the operating system said.
        #[source]
        source: std::io::Error,
    },
    /// The file is not a PLY file this reader understands.
    #[error("{}: {reason}", path.display())]
    Format {
        /// The file.
        path: PathBuf,
        /// What is wrong.
        reason: String,
    },
    /// The attribute arrays have different lengths.
    #[error("point cloud: {what} has {got} entries for {points} points")]
    Length {
        /// Which attribute.
        what: &'static str,
        /// Its length.
        got: usize,
        /// Number of points.
        points: usize,
    },
}

/// A point cloud with optional per-point attributes.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct PointCloud {
    /// Positions (mm).
    pub points_mm: Vec<[f32; 3]>,
    /// Colours.
    pub colors: Option<Vec<[u8; 3]>>,
    /// Confidence per point (e.g. the correlation peak).
    pub confidence: Option<Vec<f32>>,
    /// Unit normals.
    pub normals: Option<Vec<[f32; 3]>>,
    /// A label per point (e.g. the leaf patch it belongs to; 0 for none), written as the
    /// `int` property `patch_id`.
    pub patch_ids: Option<Vec<i32>>,
    /// Free-text comment lines for the header (frame, unit, provenance).
    pub comments: Vec<String>,
}

impl PointCloud {
    /// The finite points of a point map, with the colour and confidence of their pixels.
    pub fn from_point_map(
        points: &Image<[f32; 3]>,
        colors: Option<&RgbU8>,
        confidence: Option<&GrayF32>,
    ) -> Self {
        let mut cloud = Self {
            colors: colors.map(|_| Vec::new()),
            confidence: confidence.map(|_| Vec::new()),
            ..Self::default()
        };
        let (w, h) = points.size();
        for y in 0..h {
            for x in 0..w {
                let p = points[(x, y)];
                if !p.iter().all(|v| v.is_finite()) {
                    continue;
                }
                cloud.points_mm.push(p);
                if let (Some(c), Some(img)) = (cloud.colors.as_mut(), colors) {
                    c.push(img.get(x, y).unwrap_or([0, 0, 0]));
                }
                if let (Some(c), Some(img)) = (cloud.confidence.as_mut(), confidence) {
                    c.push(img.get(x, y).unwrap_or(f32::NAN));
                }
            }
        }
        cloud
    }

    fn check(&self) -> Result<(), PlyError> {
        let n = self.points_mm.len();
        let lens = [
            ("colors", self.colors.as_ref().map(Vec::len)),
            ("confidence", self.confidence.as_ref().map(Vec::len)),
            ("normals", self.normals.as_ref().map(Vec::len)),
            ("patch_ids", self.patch_ids.as_ref().map(Vec::len)),
        ];
        for (what, len) in lens {
            if let Some(got) = len
                && got != n
            {
                return Err(PlyError::Length {
                    what,
                    got,
                    points: n,
                });
            }
        }
        Ok(())
    }
}

/// Writes a binary little-endian PLY file.
pub fn write(path: &Path, cloud: &PointCloud) -> Result<(), PlyError> {
    let io = |source| PlyError::Io {
        path: path.to_path_buf(),
        source,
    };
    let file = std::fs::File::create(path).map_err(io)?;
    write_to(BufWriter::new(file), cloud).map_err(|e| match e {
        PlyError::Io { source, .. } => io(source),
        other => other,
    })
}

/// The bytes of the binary PLY file [`write`] writes.
pub fn to_bytes(cloud: &PointCloud) -> Result<Vec<u8>, PlyError> {
    let mut out = Vec::new();
    write_to(&mut out, cloud)?;
    Ok(out)
}

fn write_to(mut w: impl Write, cloud: &PointCloud) -> Result<(), PlyError> {
    cloud.check()?;
    let io = |source| PlyError::Io {
        path: PathBuf::new(),
        source,
    };
    let mut header = String::from("ply\nformat binary_little_endian 1.0\n");
    for c in &cloud.comments {
        header += &format!("comment {}\n", c.replace('\n', " "));
    }
    header += &format!("element vertex {}\n", cloud.points_mm.len());
    header += "property float x\nproperty float y\nproperty float z\n";
    if cloud.colors.is_some() {
        header += "property uchar red\nproperty uchar green\nproperty uchar blue\n";
    }
    if cloud.confidence.is_some() {
        header += "property float confidence\n";
    }
    if cloud.normals.is_some() {
        header += "property float nx\nproperty float ny\nproperty float nz\n";
    }
    if cloud.patch_ids.is_some() {
        header += "property int patch_id\n";
    }
    header += "end_header\n";
    w.write_all(header.as_bytes()).map_err(io)?;
    let mut rec = Vec::with_capacity(31);
    for i in 0..cloud.points_mm.len() {
        rec.clear();
        for v in cloud.points_mm[i] {
            rec.extend_from_slice(&v.to_le_bytes());
        }
        if let Some(c) = &cloud.colors {
            rec.extend_from_slice(&c[i]);
        }
        if let Some(c) = &cloud.confidence {
            rec.extend_from_slice(&c[i].to_le_bytes());
        }
        if let Some(nrm) = &cloud.normals {
            for v in nrm[i] {
                rec.extend_from_slice(&v.to_le_bytes());
            }
        }
        if let Some(ids) = &cloud.patch_ids {
            rec.extend_from_slice(&ids[i].to_le_bytes());
        }
        w.write_all(&rec).map_err(io)?;
    }
    w.flush().map_err(io)
}

#[derive(Clone, Copy, PartialEq)]
enum Ty {
    U8,
    F32,
    F64,
    I32,
    U32,
    I16,
    U16,
    I8,
}

impl Ty {
    fn parse(s: &str) -> Option<Self> {
        Some(match s {
            "uchar" | "uint8" => Self::U8,
            "char" | "int8" => Self::I8,
            "short" | "int16" => Self::I16,
            "ushort" | "uint16" => Self::U16,
            "int" | "int32" => Self::I32,
            "uint" | "uint32" => Self::U32,
            "float" | "float32" => Self::F32,
            "double" | "float64" => Self::F64,
            _ => return None,
        })
    }
    fn size(self) -> usize {
        match self {
            Self::U8 | Self::I8 => 1,
            Self::I16 | Self::U16 => 2,
            Self::F32 | Self::I32 | Self::U32 => 4,
            Self::F64 => 8,
        }
    }
    fn read(self, b: &[u8]) -> f64 {
        match self {
            Self::U8 => f64::from(b[0]),
            Self::I8 => f64::from(b[0] as i8),
            Self::I16 => f64::from(i16::from_le_bytes([b[0], b[1]])),
            Self::U16 => f64::from(u16::from_le_bytes([b[0], b[1]])),
            Self::I32 => f64::from(i32::from_le_bytes([b[0], b[1], b[2], b[3]])),
            Self::U32 => f64::from(u32::from_le_bytes([b[0], b[1], b[2], b[3]])),
            Self::F32 => f64::from(f32::from_le_bytes([b[0], b[1], b[2], b[3]])),
            Self::F64 => f64::from_le_bytes([b[0], b[1], b[2], b[3], b[4], b[5], b[6], b[7]]),
        }
    }
}

/// Reads a PLY file with one `vertex` element (binary little-endian or ASCII): positions,
/// and colours, confidence and normals where present.
pub fn read(path: &Path) -> Result<PointCloud, PlyError> {
    let file = std::fs::File::open(path).map_err(|source| PlyError::Io {
        path: path.to_path_buf(),
        source,
    })?;
    read_from(BufReader::new(file), path)
}

/// [`read`] on bytes already read; `path` names them in errors.
pub fn parse(bytes: &[u8], path: &Path) -> Result<PointCloud, PlyError> {
    read_from(bytes, path)
}

/// The longest header line read (bytes).
const MAX_HEADER_LINE: u64 = 4096;

fn read_from(mut r: impl BufRead, path: &Path) -> Result<PointCloud, PlyError> {
    let bad = |reason: String| PlyError::Format {
        path: path.to_path_buf(),
        reason,
    };
    let io = |source| PlyError::Io {
        path: path.to_path_buf(),
        source,
    };
    let mut line = Vec::new();
    let mut next = |r: &mut dyn BufRead| -> Result<String, PlyError> {
        line.clear();
        let k = r
            .take(MAX_HEADER_LINE + 1)
            .read_until(b'\n', &mut line)
            .map_err(io)?;
        if k == 0 || k as u64 > MAX_HEADER_LINE {
            return Err(bad("truncated or oversized header".into()));
        }
        let text =
            std::str::from_utf8(&line).map_err(|_| bad("the header is not ASCII text".into()))?;
        Ok(text.trim_end().to_string())
    };
    if next(&mut r)? != "ply" {
        return Err(bad("not a PLY file (no 'ply' magic)".into()));
    }
    let (mut ascii, mut count, mut props, mut comments) = (false, None, Vec::new(), Vec::new());
    loop {
        let l = next(&mut r)?;
        let parts: Vec<&str> = l.split_whitespace().collect();
        match parts.as_slice() {
            ["format", "ascii", _] => ascii = true,
            ["format", "binary_little_endian", _] => ascii = false,
            ["format", f, _] => return Err(bad(format!("format {f} is not supported"))),
            ["comment", ..] => comments.push(l.trim_start_matches("comment").trim().to_string()),
            ["element", "vertex", n] => {
                count = Some(
                    n.parse::<usize>()
                        .map_err(|_| bad(format!("bad vertex count '{n}'")))?,
                );
            }
            ["element", e, ..] => {
                return Err(bad(format!("element '{e}' is not supported (points only)")));
            }
            ["property", "list", ..] => {
                return Err(bad("list properties are not supported".into()));
            }
            ["property", t, name] => {
                let ty = Ty::parse(t).ok_or_else(|| bad(format!("unknown property type '{t}'")))?;
                props.push((ty, name.to_string()));
            }
            ["end_header"] => break,
            _ => return Err(bad(format!("unexpected header line '{l}'"))),
        }
    }
    let n = count.ok_or_else(|| bad("no vertex element".into()))?;
    let idx = |name: &str| props.iter().position(|p| p.1 == name);
    let (Some(ix), Some(iy), Some(iz)) = (idx("x"), idx("y"), idx("z")) else {
        return Err(bad("vertex lacks x, y or z".into()));
    };
    let colour = idx("red").zip(idx("green")).zip(idx("blue"));
    let conf = idx("confidence");
    let normal = idx("nx").zip(idx("ny")).zip(idx("nz"));
    let patch = idx("patch_id");
    let mut cloud = PointCloud {
        patch_ids: patch.map(|_| Vec::with_capacity(n.min(1 << 24))),
        colors: colour.map(|_| Vec::with_capacity(n.min(1 << 24))),
        confidence: conf.map(|_| Vec::with_capacity(n.min(1 << 24))),
        normals: normal.map(|_| Vec::with_capacity(n.min(1 << 24))),
        comments,
        ..PointCloud::default()
    };
    let mut rest = String::new();
    if ascii {
        r.read_to_string(&mut rest).map_err(io)?;
    }
    let mut words = rest.split_ascii_whitespace();
    let rec: usize = props.iter().map(|p| p.0.size()).sum();
    let mut buf = vec![0u8; rec];
    let mut vals = vec![0.0f64; props.len()];
    for k in 0..n {
        if ascii {
            for v in &mut vals {
                let wd = words
                    .next()
                    .ok_or_else(|| bad(format!("vertex {k}: too few values")))?;
                *v = wd
                    .parse()
                    .map_err(|_| bad(format!("vertex {k}: bad value '{wd}'")))?;
            }
        } else {
            r.read_exact(&mut buf)
                .map_err(|_| bad(format!("truncated at vertex {k} of {n}")))?;
            let mut off = 0;
            for (v, (ty, _)) in vals.iter_mut().zip(&props) {
                *v = ty.read(&buf[off..]);
                off += ty.size();
            }
        }
        cloud
            .points_mm
            .push([vals[ix] as f32, vals[iy] as f32, vals[iz] as f32]);
        if let (Some(c), Some(((r_, g), b))) = (cloud.colors.as_mut(), colour) {
            c.push([vals[r_] as u8, vals[g] as u8, vals[b] as u8]);
        }
        if let (Some(c), Some(i)) = (cloud.confidence.as_mut(), conf) {
            c.push(vals[i] as f32);
        }
        if let (Some(c), Some(((a, b), d))) = (cloud.normals.as_mut(), normal) {
            c.push([vals[a] as f32, vals[b] as f32, vals[d] as f32]);
        }
        if let (Some(c), Some(i)) = (cloud.patch_ids.as_mut(), patch) {
            c.push(vals[i] as i32);
        }
    }
    Ok(cloud)
}

/// Writes a triangle mesh as binary little-endian PLY (`vertex` x, y, z as float; `face`
/// with a `uchar` count and `int` indices, the layout MeshLab and Open3D read).
pub fn write_mesh(
    path: &Path,
    mesh: &crate::mosaic::Mesh,
    comments: &[String],
) -> Result<(), PlyError> {
    let io = |source| PlyError::Io {
        path: path.to_path_buf(),
        source,
    };
    let file = std::fs::File::create(path).map_err(io)?;
    let mut w = BufWriter::new(file);
    let mut header = String::from("ply\nformat binary_little_endian 1.0\n");
    for c in comments {
        header += &format!("comment {}\n", c.replace('\n', " "));
    }
    header += &format!("element vertex {}\n", mesh.vertices.len());
    header += "property float x\nproperty float y\nproperty float z\n";
    header += &format!("element face {}\n", mesh.faces.len());
    header += "property list uchar int vertex_indices\nend_header\n";
    w.write_all(header.as_bytes()).map_err(io)?;
    for v in &mesh.vertices {
        for c in v {
            w.write_all(&c.to_le_bytes()).map_err(io)?;
        }
    }
    for f in &mesh.faces {
        w.write_all(&[3u8]).map_err(io)?;
        for &i in f {
            w.write_all(&(i as i32).to_le_bytes()).map_err(io)?;
        }
    }
    w.flush().map_err(io)
}

#[cfg(test)]
#[allow(
    clippy::unwrap_used,
    reason = "test code: a failed unwrap is a failed test"
)]
mod tests {
    use super::*;

    #[test]
    fn round_trip_and_header() {
        let dir = std::env::temp_dir().join(format!("phyllo-ply-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let p = dir.join("c.ply");
        let cloud = PointCloud {
            points_mm: vec![[1.0, -2.5, 800.0], [0.25, 3.0, 1200.5]],
            colors: Some(vec![[10, 200, 30], [0, 0, 255]]),
            confidence: Some(vec![0.99, 0.5]),
            normals: Some(vec![[0.0, 0.0, -1.0], [0.6, 0.0, -0.8]]),
            patch_ids: Some(vec![7, 0]),
            comments: vec!["frame: left camera, mm".into()],
        };
        write(&p, &cloud).unwrap();
        let back = read(&p).unwrap();
        assert_eq!(back, cloud);
        let bytes = std::fs::read(&p).unwrap();
        let header_end = bytes
            .windows(11)
            .position(|w| w == b"end_header\n")
            .unwrap()
            + 11;
        assert_eq!(bytes.len() - header_end, 2 * (12 + 3 + 4 + 12 + 4));
        let mismatched = PointCloud {
            colors: Some(vec![[0, 0, 0]]),
            ..cloud
        };
        assert!(matches!(
            write(&p, &mismatched),
            Err(PlyError::Length { .. })
        ));
        std::fs::write(&p, b"ply\nformat binary_big_endian 1.0\nend_header\n").unwrap();
        assert!(read(&p).unwrap_err().to_string().contains("not supported"));
        let _ = std::fs::remove_dir_all(&dir);
    }
}
