//! Chessboard targets: the board's geometry and detection of its inner corners in an image.
//!
//! Detection runs the ChESS corner detector and the grid labelling of the `calib-targets`
//! crates (V. Vorobyev, MIT/Apache-2.0; ChESS after Bennett & Lasenby 2014), which label a
//! corner cloud by local grid invariants and so cope with perspective, blur, strong lens
//! distortion and partly visible boards. phyllo then
//! - picks the `cols × rows` board out of the labelled grid (the labelling may contain a
//!   stray corner beyond the board, or the board may be seen turned by 90°),
//! - numbers the corners as the board does (`i` along `cols`, `j` along `rows`, row-major),
//!   turning the labels by a rotation, never a reflection, so that every view sees the
//!   board from its front,
//! - optionally re-refines every corner by Förstner's operator ([`crate::corners`]),
//! - and bounds the time spent per image.
//!
//! A board that is not found comes back as a [`NotFound`] with the reason, e.g. "found 41
//! of 54 corners".

use std::collections::HashMap;
use std::sync::mpsc;
use std::time::Duration;

use calib_targets_chessboard::{ChessboardDetector, ChessboardParams, detect_corner_frame};
use calib_targets_core::{GrayImageView, default_chess_config};
use phyllo_image::GrayU8;

use crate::error::{CameraError, Result};

/// A planar chessboard: `cols × rows` inner corners, squares `square_mm` wide.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Board {
    /// Inner corners along the board's long side as the user names it (the `9` of `9x6`).
    pub cols: usize,
    /// Inner corners along the other side.
    pub rows: usize,
    /// Side of one square (mm).
    pub square_mm: f64,
}

impl Board {
    /// A board, checked: at least 2 × 2 inner corners and a positive square size.
    pub fn new(cols: usize, rows: usize, square_mm: f64) -> Result<Self> {
        if cols < 2 || rows < 2 {
            return Err(CameraError::InvalidParameter {
                name: "board".into(),
                value: cols.min(rows) as f64,
                reason: "a chessboard needs at least 2 inner corners in each direction",
            });
        }
        if !(square_mm.is_finite() && square_mm > 0.0) {
            return Err(CameraError::InvalidParameter {
                name: "square_mm".into(),
                value: square_mm,
                reason: "must be a positive length",
            });
        }
        Ok(Self {
            cols,
            rows,
            square_mm,
        })
    }

    /// Parses `"9x6"` (inner corners, columns × rows) and a square size.
    pub fn parse(spec: &str, square_mm: f64) -> Result<Self> {
        let bad = || CameraError::InvalidParameter {
            name: format!("board '{spec}'"),
            value: f64::NAN,
            reason: "expected inner corners as COLSxROWS, e.g. 9x6",
        };
        let lower = spec.to_ascii_lowercase();
        let (c, r) = lower.split_once('x').ok_or_else(bad)?;
        let cols = c.trim().parse().map_err(|_| bad())?;
        let rows = r.trim().parse().map_err(|_| bad())?;
        Self::new(cols, rows, square_mm)
    }

    /// Number of inner corners.
    pub fn corner_count(&self) -> usize {
        self.cols * self.rows
    }

    /// The corners in the board's own frame (mm, z = 0), row-major: index `j·cols + i` is at
    /// `(i·square, j·square, 0)`.
    pub fn object_points_mm(&self) -> Vec<[f64; 3]> {
        (0..self.rows)
            .flat_map(|j| {
                (0..self.cols)
                    .map(move |i| [i as f64 * self.square_mm, j as f64 * self.square_mm, 0.0])
            })
            .collect()
    }

    /// The relabellings of the board onto itself by a rotation in its plane: identity and
    /// 180° for every board, plus ±90° for a square one. Each maps a corner index to the
    /// index of the corner that takes its place.
    pub fn symmetries(&self) -> Vec<Vec<usize>> {
        let (c, r) = (self.cols, self.rows);
        let idx = |i: usize, j: usize| j * c + i;
        let mut out = vec![
            (0..c * r).collect::<Vec<_>>(),
            (0..c * r)
                .map(|k| idx(c - 1 - k % c, r - 1 - k / c))
                .collect(),
        ];
        if c == r {
            out.push((0..c * r).map(|k| idx(k / c, c - 1 - k % c)).collect());
            out.push((0..c * r).map(|k| idx(c - 1 - k / c, k % c)).collect());
        }
        out
    }
}

/// How to detect a board.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct DetectOptions {
    /// Longest time spent on one image; the detection is abandoned after it.
    pub timeout: Duration,
    /// Re-refine each corner with Förstner's operator over a window of this radius (px;
    /// OpenCV's `cornerSubPix` default window 11 × 11 is radius 5). `None` keeps the
    /// detector's own sub-pixel positions.
    pub refine_radius_px: Option<usize>,
}

impl Default for DetectOptions {
    fn default() -> Self {
        Self {
            timeout: Duration::from_secs(10),
            refine_radius_px: Some(5),
        }
    }
}

/// The inner corners of a board in one image, in the board's order
/// ([`Board::object_points_mm`]).
#[derive(Clone, Debug, PartialEq)]
pub struct BoardCorners {
    /// Image positions (px), one per board corner.
    pub image_px: Vec<[f64; 2]>,
}

/// Why a board was not found.
#[derive(Clone, Debug, PartialEq, Eq, thiserror::Error)]
#[error("{reason}")]
pub struct NotFound {
    /// A sentence, e.g. "found 41 of 54 corners".
    pub reason: String,
}

fn not_found(reason: impl Into<String>) -> NotFound {
    NotFound {
        reason: reason.into(),
    }
}

/// Finds the inner corners of `board` in a gray image.
pub fn detect(
    image: &GrayU8,
    board: &Board,
    options: &DetectOptions,
) -> Result<BoardCorners, NotFound> {
    let mut found = detect_refined(image, board, options, &[options.refine_radius_px])?;
    Ok(found.swap_remove(0))
}

/// [`detect`] once, with the corners refined at each of `radii` (`None`: the detector's own
/// positions), in that order: `calibrate` picks the radius whose corners the camera model
/// fits best ([`DetectOptions::refine_radius_px`] is not used).
pub fn detect_refined(
    image: &GrayU8,
    board: &Board,
    options: &DetectOptions,
    radii: &[Option<usize>],
) -> Result<Vec<BoardCorners>, NotFound> {
    if radii.is_empty() {
        return Err(not_found("no refinement radius given"));
    }
    let (w, h) = image.size();
    if w < 16 || h < 16 {
        return Err(not_found(format!(
            "image of {w}×{h} px is too small for a board"
        )));
    }
    // The detection runs on its own thread so that the caller never waits longer than the
    // time bound, whatever the image holds.
    let image = image.clone();
    let (board, radii) = (*board, radii.to_vec());
    let (tx, rx) = mpsc::channel();
    std::thread::Builder::new()
        .name("phyllo-board".into())
        .spawn(move || {
            let _ = tx.send(detect_now(&image, &board, &radii));
        })
        .map_err(|e| not_found(format!("could not start the detector: {e}")))?;
    match rx.recv_timeout(options.timeout) {
        Ok(result) => result,
        Err(mpsc::RecvTimeoutError::Timeout) => Err(not_found(format!(
            "detection took longer than {:.1} s and was abandoned",
            options.timeout.as_secs_f64()
        ))),
        Err(mpsc::RecvTimeoutError::Disconnected) => Err(not_found("the corner detector failed")),
    }
}

/// The detection strategies, cheapest first: a coarse-to-fine (pyramid) ChESS pass with the
/// default grid parameters, the same corners with the three-configuration sweep, then a
/// full-resolution pass with the sweep (which finds more corners on small or blurred
/// cells).
const STRATEGIES: [(bool, bool); 3] = [(true, false), (true, true), (false, true)];

fn detect_now(
    image: &GrayU8,
    board: &Board,
    radii: &[Option<usize>],
) -> Result<Vec<BoardCorners>, NotFound> {
    let (w, h) = image.size();
    let f = image.to_f32();
    let mut last = not_found("no strategy ran");
    for (pyramid, sweep) in STRATEGIES {
        let grid = labelled_grid(image.as_slice(), w, h, pyramid, sweep);
        let mut picked = match pick_board(&grid, board) {
            Ok(p) => p,
            Err(e) => {
                last = e;
                continue;
            }
        };
        let found = picked.iter().filter(|p| p.is_some()).count();
        if found < picked.len() && fill_missing(&mut picked, board, &f).is_none() {
            last = not_found(format!("found {found} of {} corners", picked.len()));
            continue;
        }
        let raw: Vec<[f64; 2]> = picked.into_iter().flatten().collect();
        return Ok(radii
            .iter()
            .map(|refine| {
                let mut corners = BoardCorners {
                    image_px: raw.clone(),
                };
                if let Some(radius) = *refine {
                    for p in &mut corners.image_px {
                        if let Some((u, v)) =
                            crate::corners::refine_corner(&f, (p[0], p[1]), radius)
                            && (u - p[0]).hypot(v - p[1]) < radius as f64
                        {
                            *p = [u, v];
                        }
                    }
                }
                corners
            })
            .collect());
    }
    Err(last)
}

/// Labelled grid corners `(u, v) → position`: ChESS corners (single scale or pyramid) and
/// the default grid parameters, or the richest result of the parameter sweep.
fn labelled_grid(
    data: &[u8],
    w: usize,
    h: usize,
    pyramid: bool,
    sweep: bool,
) -> HashMap<(i32, i32), [f64; 2]> {
    let view = GrayImageView {
        width: w,
        height: h,
        data,
    };
    let mut config = default_chess_config();
    if pyramid {
        config.multiscale = chess_corners::MultiscaleConfig::pyramid_default();
    }
    let frame = detect_corner_frame(&view, &config);
    let params = if sweep {
        ChessboardParams::sweep_default().to_vec()
    } else {
        vec![ChessboardParams::default()]
    };
    params
        .iter()
        .filter_map(|p| {
            ChessboardDetector::new(p.clone())
                .ok()?
                .detect(&frame.corners)
        })
        .max_by_key(|d| d.corners.len())
        .map(|d| {
            d.corners
                .iter()
                .map(|c| {
                    (
                        (c.grid.u, c.grid.v),
                        [f64::from(c.position.x), f64::from(c.position.y)],
                    )
                })
                .collect()
        })
        .unwrap_or_default()
}

/// Largest share of a board's corners that may be missing from the labelled grid and be
/// recovered from their neighbours.
const MAX_MISSING_SHARE: f64 = 0.1;

/// Finds the `cols × rows` board in a labelled grid and numbers its corners; corners the
/// grid lacks are `None`.
fn pick_board(
    grid: &HashMap<(i32, i32), [f64; 2]>,
    board: &Board,
) -> Result<Vec<Option<[f64; 2]>>, NotFound> {
    let n = board.corner_count();
    if grid.is_empty() {
        return Err(not_found(format!(
            "found 0 of {n} corners: no chessboard grid in the image"
        )));
    }
    let (mut u0, mut v0, mut u1, mut v1) = (i32::MAX, i32::MAX, i32::MIN, i32::MIN);
    for &(u, v) in grid.keys() {
        u0 = u0.min(u);
        v0 = v0.min(v);
        u1 = u1.max(u);
        v1 = v1.max(v);
    }
    let (gw, gh) = ((u1 - u0 + 1) as usize, (v1 - v0 + 1) as usize);
    let (c, r) = (board.cols as i32, board.rows as i32);
    // A turned board is numbered by a 90° rotation of the labels: board i runs down the
    // image grid and board j leftwards (det +1, never a mirror).
    let key = |turned: bool, ou: i32, ov: i32, i: i32, j: i32| {
        if turned {
            (ou + (r - 1 - j), ov + i)
        } else {
            (ou + i, ov + j)
        }
    };
    // Every window of the board's size, upright or turned, with the corners it holds; the
    // window may reach one row or column beyond the labelled grid.
    let mut windows = Vec::new();
    for turned in [false, true] {
        if c == r && turned {
            break;
        }
        let (ww, wh) = if turned { (r, c) } else { (c, r) };
        for ou in u0 - 1..=u1 - ww + 2 {
            for ov in v0 - 1..=v1 - wh + 2 {
                let count = (0..r)
                    .flat_map(|j| (0..c).map(move |i| (i, j)))
                    .filter(|&(i, j)| grid.contains_key(&key(turned, ou, ov, i, j)))
                    .count();
                windows.push((count, turned, ou, ov));
            }
        }
    }
    let best = windows.iter().map(|w| w.0).max().unwrap_or(0);
    let at_best: Vec<_> = windows.iter().filter(|w| w.0 == best).collect();
    if best == n && at_best.len() > 1 {
        return Err(not_found(format!(
            "the labelled grid is {gw}×{gh} corners and holds {} different {c}×{r} boards: \
             is the board size right?",
            at_best.len()
        )));
    }
    let missing = n - best;
    if at_best.len() > 1 || (missing as f64) > MAX_MISSING_SHARE * n as f64 {
        return Err(not_found(format!("found {best} of {n} corners")));
    }
    let &(_, turned, ou, ov) = at_best[0];
    Ok((0..r)
        .flat_map(|j| (0..c).map(move |i| (i, j)))
        .map(|(i, j)| grid.get(&key(turned, ou, ov, i, j)).copied())
        .collect())
}

/// Predicts the missing corners of a board from a homography of their labelled neighbours
/// (board index within 2) and locates them by Förstner refinement; `None` if one cannot be
/// recovered.
fn fill_missing(
    corners: &mut [Option<[f64; 2]>],
    board: &Board,
    image: &phyllo_image::GrayF32,
) -> Option<()> {
    let c = board.cols as i64;
    let known: Vec<(i64, i64, [f64; 2])> = corners
        .iter()
        .enumerate()
        .filter_map(|(k, p)| p.map(|p| (k as i64 % c, k as i64 / c, p)))
        .collect();
    for (k, slot) in corners.iter_mut().enumerate() {
        if slot.is_some() {
            continue;
        }
        let (i, j) = (k as i64 % c, k as i64 / c);
        let near: Vec<&(i64, i64, [f64; 2])> = known
            .iter()
            .filter(|(a, b, _)| (a - i).abs() <= 2 && (b - j).abs() <= 2)
            .collect();
        if near.len() < 6 {
            return None;
        }
        let plane: Vec<[f64; 2]> = near
            .iter()
            .map(|(a, b, _)| [*a as f64, *b as f64])
            .collect();
        let img: Vec<[f64; 2]> = near.iter().map(|(_, _, p)| *p).collect();
        let h = crate::zhang::homography(&plane, &img)?;
        let q = h * nalgebra::Vector3::new(i as f64, j as f64, 1.0);
        let guess = (q.x / q.z, q.y / q.z);
        // The local cell size sets the refinement window.
        let q1 = h * nalgebra::Vector3::new(i as f64 + 1.0, j as f64, 1.0);
        let cell = (q1.x / q1.z - guess.0).hypot(q1.y / q1.z - guess.1);
        let radius = ((cell * 0.35) as usize).clamp(2, 10);
        let (u, v) = crate::corners::refine_corner(image, guess, radius)?;
        if (u - guess.0).hypot(v - guess.1) > 0.25 * cell {
            return None;
        }
        *slot = Some([u, v]);
    }
    Some(())
}

#[cfg(test)]
#[allow(
    clippy::unwrap_used,
    reason = "test code: a failed unwrap is a failed test"
)]
mod tests {
    use super::*;

    fn grid_of(w: i32, h: i32) -> HashMap<(i32, i32), [f64; 2]> {
        let mut g = HashMap::new();
        for v in 0..h {
            for u in 0..w {
                g.insert((u + 3, v - 2), [f64::from(u) * 10.0, f64::from(v) * 10.0]);
            }
        }
        g
    }

    #[test]
    fn board_parses_and_rejects() {
        let b = Board::parse("9x6", 25.0).unwrap();
        assert_eq!((b.cols, b.rows, b.corner_count()), (9, 6, 54));
        assert!(Board::parse("9*6", 25.0).is_err());
        assert!(Board::parse("1x6", 25.0).is_err());
        assert!(Board::parse("9x6", f64::NAN).is_err());
        assert_eq!(b.object_points_mm()[10], [25.0, 25.0, 0.0]);
    }

    fn complete(p: Vec<Option<[f64; 2]>>) -> Vec<[f64; 2]> {
        p.into_iter().map(|x| x.unwrap()).collect()
    }

    #[test]
    fn picks_upright_and_turned_boards_by_rotation() {
        let b = Board::new(4, 3, 1.0).unwrap();
        let up = complete(pick_board(&grid_of(4, 3), &b).unwrap());
        assert_eq!(up[1], [10.0, 0.0]);
        assert_eq!(up[4], [0.0, 10.0]);
        let turned = complete(pick_board(&grid_of(3, 4), &b).unwrap());
        // Board x (i) runs down the image, board y (j) runs leftwards: a rotation, so the
        // board keeps its handedness (x × y as for the upright board).
        let (p0, pi, pj) = (turned[0], turned[1], turned[4]);
        let (ex, ey) = (
            [pi[0] - p0[0], pi[1] - p0[1]],
            [pj[0] - p0[0], pj[1] - p0[1]],
        );
        assert_eq!(ex, [0.0, 10.0]);
        assert_eq!(ey, [-10.0, 0.0]);
        assert_eq!(ex[0] * ey[1] - ex[1] * ey[0], 100.0);
    }

    #[test]
    fn partial_boards_and_wrong_sizes_say_why() {
        let b = Board::new(9, 6, 1.0).unwrap();
        // A few missing corners are left for the image to fill.
        let mut g = grid_of(9, 6);
        g.remove(&(5, 1));
        let p = pick_board(&g, &b).unwrap();
        assert_eq!(p.iter().filter(|x| x.is_none()).count(), 1);
        // Many missing corners: not found, with the count.
        let mut g = grid_of(9, 6);
        for u in 3..12 {
            g.remove(&(u, 1));
        }
        let e = pick_board(&g, &b).unwrap_err();
        assert_eq!(e.reason, "found 45 of 54 corners");
        let e = pick_board(&grid_of(10, 6), &b).unwrap_err();
        assert!(e.reason.contains("is the board size right"), "{e}");
        // Stray corners beyond the board are ignored.
        let mut g = grid_of(9, 6);
        g.insert((12, 4), [1.0, 1.0]);
        g.insert((12, 5), [1.0, 2.0]);
        assert!(complete(pick_board(&g, &b).unwrap()).len() == 54);
    }

    #[test]
    fn symmetries_are_permutations() {
        for b in [
            Board::new(9, 6, 1.0).unwrap(),
            Board::new(5, 5, 1.0).unwrap(),
        ] {
            for s in b.symmetries() {
                let mut sorted = s.clone();
                sorted.sort_unstable();
                assert_eq!(sorted, (0..b.corner_count()).collect::<Vec<_>>());
            }
        }
    }
}
