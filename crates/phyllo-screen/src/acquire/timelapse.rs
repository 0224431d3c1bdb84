//! The two-camera leaf-angle rig of §5.1: both cameras triggered together on a time-lapse
//! schedule. Each pair's images are written with the time difference between the two
//! exposures' starts, and a pair whose cameras fired further apart than the limit (20 ms in
//! the dissertation: the wind moves leaves) is flagged, so that the analysis can leave it out.

use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, Ordering};

use serde::Serialize;

use super::devices::{Clock, Exposure, Trigger};
use crate::error::{Result, ScreenError};

/// A time-lapse: how often, how many, and the limit of the time difference.
#[derive(Clone, Debug)]
pub struct Timelapse {
    /// Seconds between pairs (on the clock).
    pub every_s: f64,
    /// Pairs to take.
    pub count: u64,
    /// Pairs whose exposures started further apart than this (ms) are flagged. Default 20.
    pub limit_ms: f64,
    /// The exposure of both cameras.
    pub exposure: Exposure,
    /// Where the images and `pairs.csv` go.
    pub dir: PathBuf,
}

/// One pair taken.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct PairRecord {
    /// Its number.
    pub index: u64,
    /// When the first camera's exposure started (clock s).
    pub time_s: f64,
    /// |t_left − t_right| (ms).
    pub dt_ms: f64,
    /// Over the limit.
    pub flagged: bool,
    /// The left image.
    pub left: PathBuf,
    /// The right image.
    pub right: PathBuf,
}

/// Takes `t.count` pairs every `t.every_s` on `clock` (the schedule is kept: a pair that
/// starts late does not shift the ones after it), writes `pair_NNNN_left.png`,
/// `pair_NNNN_right.png` and `pairs.csv` (index, time_s, dt_ms, flagged, left, right), and
/// returns the records.
pub fn run(
    trigger: &mut dyn Trigger,
    clock: &dyn Clock,
    t: &Timelapse,
    stop: &AtomicBool,
) -> Result<Vec<PairRecord>> {
    if !(t.every_s.is_finite() && t.every_s > 0.0) {
        return Err(ScreenError::invalid(
            "time-lapse interval",
            format!("{} s is not positive", t.every_s),
        ));
    }
    std::fs::create_dir_all(&t.dir).map_err(|e| ScreenError::io("create", &t.dir, e))?;
    let start = clock.now_s();
    let mut out = Vec::new();
    let mut csv = String::from("index,time_s,dt_ms,flagged,left,right\n");
    for k in 0..t.count {
        let due = start + k as f64 * t.every_s;
        let wait = due - clock.now_s();
        if wait > 0.0 {
            clock.sleep_s(wait);
        }
        if stop.load(Ordering::Relaxed) {
            break;
        }
        let frames = trigger.fire(&t.exposure)?;
        let [l, r] = frames.as_slice() else {
            return Err(ScreenError::invalid(
                "trigger",
                format!("fired {} cameras, not two", frames.len()),
            ));
        };
        let dt_ms = (l.meta.time_s - r.meta.time_s).abs() * 1000.0;
        let mut paths = Vec::new();
        for (f, side) in [(l, "left"), (r, "right")] {
            let name = format!("pair_{k:04}_{side}.png");
            let bytes = phyllo::image::io::encode_png(&f.image, Path::new(&name))
                .map_err(phyllo::Error::from)?;
            paths.push(super::write_atomic(&t.dir, &name, &bytes)?);
        }
        let rec = PairRecord {
            index: k,
            time_s: l.meta.time_s.min(r.meta.time_s),
            dt_ms,
            flagged: dt_ms > t.limit_ms,
            left: paths[0].clone(),
            right: paths[1].clone(),
        };
        csv += &format!(
            "{},{:.3},{:.3},{},{},{}\n",
            rec.index,
            rec.time_s,
            rec.dt_ms,
            rec.flagged,
            rec.left.display(),
            rec.right.display()
        );
        super::write_atomic(&t.dir, "pairs.csv", csv.as_bytes())?;
        out.push(rec);
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::acquire::devices::{Camera, Frame, FrameMeta, ThreadTrigger, WallClock};
    use phyllo::image::Image;
    use phyllo::image::io::DynImage;
    use std::sync::Arc;
    use std::time::Duration;

    /// A camera whose exposure starts `delay` after it is triggered (a slow USB stack, a busy
    /// driver) and that reports the wall-clock start.
    struct Delayed {
        delay: Duration,
        clock: Arc<dyn Clock>,
    }

    impl Camera for Delayed {
        fn name(&self) -> String {
            format!("delayed {:?}", self.delay)
        }

        fn capture(&mut self, exposure: &Exposure) -> Result<Frame> {
            std::thread::sleep(self.delay);
            let t = self.clock.now_s();
            Ok(Frame {
                image: DynImage::GrayU8(Image::from_fn(8, 6, |x, y| (x * 30 + y) as u8)),
                meta: FrameMeta {
                    device: self.name(),
                    time_s: t,
                    exposure: exposure.clone(),
                },
            })
        }
    }

    /// Two cameras fired together by the thread trigger start within a few ms; one that lags
    /// by 60 ms is flagged against the 20 ms limit; the schedule is kept.
    #[test]
    fn pairs_are_timed_and_late_ones_flagged() {
        let clock: Arc<dyn Clock> = Arc::new(WallClock);
        let dir = std::env::temp_dir().join(format!("phyllo-timelapse-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        let run_with = |lag_ms: u64, sub: &str| {
            let mut trig = ThreadTrigger {
                cameras: vec![
                    Box::new(Delayed {
                        delay: Duration::ZERO,
                        clock: clock.clone(),
                    }),
                    Box::new(Delayed {
                        delay: Duration::from_millis(lag_ms),
                        clock: clock.clone(),
                    }),
                ],
            };
            let t = Timelapse {
                every_s: 0.2,
                count: 4,
                limit_ms: 20.0,
                exposure: Exposure::default(),
                dir: dir.join(sub),
            };
            run(&mut trig, &*clock, &t, &AtomicBool::new(false)).expect("time-lapse")
        };
        let together = run_with(0, "together");
        assert_eq!(together.len(), 4);
        assert!(
            together.iter().all(|r| r.dt_ms < 20.0 && !r.flagged),
            "{together:?}"
        );
        let spacing = together[3].time_s - together[0].time_s;
        assert!(
            (spacing - 0.6).abs() < 0.05,
            "schedule kept: {spacing} s for 3 intervals"
        );
        let lagging = run_with(60, "lagging");
        assert!(
            lagging.iter().all(|r| r.dt_ms >= 55.0 && r.flagged),
            "{lagging:?}"
        );
        let csv = std::fs::read_to_string(dir.join("lagging/pairs.csv")).expect("pairs.csv");
        assert_eq!(csv.lines().count(), 5);
        assert!(csv.lines().nth(1).is_some_and(|l| l.contains(",true,")));
        assert!(dir.join("lagging/pair_0003_right.png").is_file());
        let _ = std::fs::remove_dir_all(&dir);
    }
}
