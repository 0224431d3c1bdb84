//! `phyllo bench dashboard`: the page times of a large campaign. A campaign of four 96-well
//! plates is written straight into the database (observations, plants, disc measurements, four
//! finished jobs per observation, a few failed ones, nodes, log lines) by set-based SQL, then
//! the dashboard is served on a loopback port and every page and API answer is fetched
//! `repeats` times over HTTP; the median and the slowest time per page are reported.

use std::io::{Read as _, Write as _};
use std::sync::Arc;
use std::time::{Duration, Instant};

use serde::Serialize;

use super::{AppState, Auth, router};
use crate::campaign::{CheckedCampaign, insert_campaign};
use crate::db::now_us;
use crate::error::{Result, ScreenError};
use crate::platform::Platform;

/// The wells of the benchmark's campaign: 4 plates × 96.
pub const WELLS: usize = 384;

/// What was generated.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Generated {
    /// Observations (one disc each).
    pub observations: i64,
    /// Jobs.
    pub jobs: i64,
    /// Seconds the generation took.
    pub seconds: f64,
}

/// One page's times.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct PageTime {
    /// The path fetched.
    pub path: String,
    /// Its HTTP status.
    pub status: u16,
    /// Bytes of the answer.
    pub bytes: usize,
    /// Median time to the last byte (ms).
    pub median_ms: f64,
    /// Slowest (ms).
    pub max_ms: f64,
}

fn layout_csv() -> String {
    let mut t = String::from("plate,well,treatment,genotype,leaf,position\n");
    for plate in 1..=4 {
        for r in "ABCDEFGH".chars() {
            for c in 1..=12 {
                let treatment = if c <= 6 { "control" } else { "glyphosate" };
                t += &format!("P{plate},{r}{c},{treatment},Col-0,9,middle\n");
            }
        }
    }
    t
}

/// Writes the campaign `bench` with `observations` observations (rounded up to whole captures
/// of [`WELLS`] wells, 0.5 h apart) and four finished jobs per observation into an initialised,
/// campaign-free database.
pub fn generate(p: &Platform, observations: usize) -> Result<Generated> {
    let t0 = Instant::now();
    let checked = CheckedCampaign::from_text(
        "bench",
        &layout_csv(),
        None,
        None,
        ["layout", "profile", "rules"],
    )
    .map_err(crate::campaign::CampaignField::into_error)?;
    let captures = observations.div_ceil(WELLS) as i64;
    let n = captures * WELLS as i64;
    p.block_on(async {
        let db = p.db();
        let id = insert_campaign(db, &checked).await?;
        let now = now_us();
        let profile: String = db
            .rows(
                "SELECT f.hash FROM campaign_config cc JOIN config f ON f.id = cc.config_id \
                 WHERE cc.campaign_id = $1 AND cc.role = 'profile'",
                &[id.into()],
            )
            .await?
            .first()
            .map(|r| r.s(0))
            .unwrap_or_default();
        let hash = "0".repeat(64);
        // Well w of 384: plate w / 96 + 1, row (w % 96) / 12, column w % 12 + 1.
        let plate_of = |w: &str| format!("'P' || CAST({w} / 96 + 1 AS TEXT)");
        let well_of = |w: &str| {
            format!("substr('ABCDEFGH', ({w} % 96) / 12 + 1, 1) || CAST({w} % 12 + 1 AS TEXT)")
        };
        let (plate, well) = (plate_of("w"), well_of("w"));
        let mut tx = db.begin().await?;
        tx.exec(
            &format!(
                "WITH RECURSIVE s(w) AS (SELECT 0 UNION ALL SELECT w + 1 FROM s WHERE w < {last}) \
                 INSERT INTO plant (campaign_id, plant_key, plate, well, disc_index, last_x_px, last_y_px) \
                 SELECT $1, {plate} || ':' || {well} || ':1', {plate}, {well}, 0, 640, 480 FROM s",
                last = WELLS - 1
            ),
            &[id.into()],
        )
        .await?;
        tx.exec(
            &format!(
                "WITH RECURSIVE s(k) AS (SELECT 0 UNION ALL SELECT k + 1 FROM s WHERE k < {last}) \
                 INSERT INTO observation (campaign_id, capture, time_h, plate, well, source_first, source_second, \
                 first_blob, second_blob, status, created_us) \
                 SELECT $1, 'c' || CAST(k / {WELLS} AS TEXT), (k / {WELLS}) * 0.5, {p2}, {w2}, 'first.png', 'second.png', \
                 $2, $2, 'measured', $3 + k FROM s",
                last = n - 1,
                p2 = plate_of(&format!("(k % {WELLS})")),
                w2 = well_of(&format!("(k % {WELLS})")),
            ),
            &[id.into(), hash.as_str().into(), (now - n).into()],
        )
        .await?;
        tx.exec(
            "INSERT INTO plant_observation (observation_id, plant_id, disc_order, matched, centroid_x_px, \
             centroid_y_px, r_max_px, roi_x, roi_y, roi_width, roi_height, mask_blob, crop_blob, a2d_px, \
             a2d_mm2, a3d_mm2, mean_z_mm, status) \
             SELECT o.id, p.id, 0, 1, 640, 480, 60, 560, 400, 160, 160, $2, $2, 11000, \
             38 + o.time_h * 0.3, 40 + o.time_h * 0.32 + (p.id % 7) * 0.5, 110, 'VALID' \
             FROM observation o JOIN plant p ON p.campaign_id = o.campaign_id AND p.plate = o.plate AND p.well = o.well \
             WHERE o.campaign_id = $1",
            &[id.into(), hash.as_str().into()],
        )
        .await?;
        // Four finished jobs per observation, run when it was captured (the campaign ends
        // now), taking about as long as the disc pipeline's steps; one in a thousand dead.
        let span_us = (captures as f64 * 0.5 * 3.6e9) as i64;
        for (k, (job_type, ms)) in [("register", 40), ("segment", 900), ("reconstruct", 2600), ("rgr", 15)]
            .iter()
            .enumerate()
        {
            tx.exec(
                &format!(
                    "INSERT INTO job (campaign_id, observation_id, job_type, state, priority, attempt, failures, rescues, \
                     max_attempts, run_after_us, dedupe_key, config_hash, input, error, created_us, started_us, finished_us) \
                     SELECT $1, o.id, '{job_type}', CASE WHEN o.id % 1000 = {k} THEN 'dead' ELSE 'done' END, 0, 1, \
                     CASE WHEN o.id % 1000 = {k} THEN 5 ELSE 0 END, 0, 5, $2, '{job_type}:observation:' || CAST(o.id AS TEXT), \
                     $3, '{{\"observation\": ' || CAST(o.id AS TEXT) || '}}', \
                     CASE WHEN o.id % 1000 = {k} THEN 'simulated failure' ELSE NULL END, \
                     $2 + CAST(o.time_h * 3600000000 AS BIGINT), $2 + CAST(o.time_h * 3600000000 AS BIGINT) + {k} * 5000000, \
                     $2 + CAST(o.time_h * 3600000000 AS BIGINT) + {k} * 5000000 + {ms} * (900 + (o.id % 201)) \
                     FROM observation o WHERE o.campaign_id = $1"
                ),
                &[id.into(), (now - span_us).into(), profile.as_str().into()],
            )
            .await?;
        }
        tx.exec(
            "INSERT INTO logging (time_us, level, source, job_id, message) \
             SELECT finished_us, 'error', 'bench-worker', id, 'simulated failure' FROM job \
             WHERE campaign_id = $1 AND state = 'dead'",
            &[id.into()],
        )
        .await?;
        for k in 1..=4 {
            tx.exec(
                "INSERT INTO nodes (name, host, pid, state, started_us, heartbeat_us, jobs_done, current_job) \
                 VALUES ($1, 'bench', 0, 'running', $2, $2, 0, NULL)",
                &[format!("bench-node-{k}").into(), now.into()],
            )
            .await?;
        }
        tx.commit().await?;
        // As autovacuum would have left a campaign that grew over days: statistics and the
        // visibility map (index-only scans) up to date.
        if db.backend() == crate::db::Backend::Postgres {
            db.exec(
                "VACUUM ANALYZE observation, plant, plant_observation, job, logging",
                &[],
            )
            .await?;
        }
        let jobs = db
            .rows("SELECT COUNT(*) FROM job", &[])
            .await?
            .first()
            .map_or(0, |r| r.i(0));
        Ok(Generated {
            observations: n,
            jobs,
            seconds: t0.elapsed().as_secs_f64(),
        })
    })
}

/// One GET over a fresh connection: (status, bytes).
fn fetch(addr: std::net::SocketAddr, path: &str) -> Result<(u16, usize)> {
    let io = |e| ScreenError::io("fetch", path.to_string(), e);
    let mut s = std::net::TcpStream::connect(addr).map_err(io)?;
    s.set_read_timeout(Some(Duration::from_secs(60)))
        .map_err(io)?;
    write!(
        s,
        "GET {path} HTTP/1.1\r\nHost: {addr}\r\nConnection: close\r\n\r\n"
    )
    .map_err(io)?;
    let mut raw = Vec::new();
    s.read_to_end(&mut raw).map_err(io)?;
    let status = std::str::from_utf8(raw.get(9..12).unwrap_or(b"000"))
        .ok()
        .and_then(|c| c.parse().ok())
        .unwrap_or(0);
    Ok((status, raw.len()))
}

/// The pages and answers timed.
pub fn paths(plant: &str) -> Vec<String> {
    [
        "/",
        "/campaigns/bench",
        &format!("/campaigns/bench/plants/{plant}"),
        "/jobs",
        "/nodes",
        "/runtime",
        "/acquisition",
        "/api/campaigns",
        "/api/campaigns/bench",
        &format!("/api/campaigns/bench/plants/{plant}"),
        "/api/jobs",
        "/api/runtime",
        "/brapi/v2/studies",
        "/brapi/v2/observationunits?studyDbId=bench",
        "/brapi/v2/observations?studyDbId=bench&pageSize=1000",
    ]
    .iter()
    .map(|s| s.to_string())
    .collect()
}

/// Serves the dashboard of `p` on a loopback port and times every page of [`paths`].
pub fn time_pages(p: &Platform, repeats: usize) -> Result<Vec<PageTime>> {
    let state = Arc::new(AppState::new(p, Auth::default()));
    let listener = p
        .block_on(tokio::net::TcpListener::bind("127.0.0.1:0"))
        .map_err(|e| ScreenError::io("listen on", "127.0.0.1:0", e))?;
    let addr = listener
        .local_addr()
        .map_err(|e| ScreenError::io("listen on", "127.0.0.1:0", e))?;
    let app = router(state);
    p.spawn(async move {
        let _ = axum::serve(listener, app).await;
    });
    let plant = p
        .block_on(
            p.db()
                .rows("SELECT plant_key FROM plant ORDER BY id LIMIT 1", &[]),
        )?
        .first()
        .map(|r| r.s(0))
        .unwrap_or_default()
        .replace(':', "%3A");
    let mut out = Vec::new();
    for path in paths(&plant) {
        let (status, bytes) = fetch(addr, &path)?; // warm-up
        let mut ms: Vec<f64> = Vec::with_capacity(repeats);
        for _ in 0..repeats.max(1) {
            let t = Instant::now();
            fetch(addr, &path)?;
            ms.push(t.elapsed().as_secs_f64() * 1e3);
        }
        ms.sort_by(f64::total_cmp);
        out.push(PageTime {
            path,
            status,
            bytes,
            median_ms: ms[ms.len() / 2],
            max_ms: ms[ms.len() - 1],
        });
    }
    Ok(out)
}
