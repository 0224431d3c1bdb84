//! The job types: the disc workflow in the dissertation's steps (Biskup 2009, Appendix S1:
//! acquisition registration → segmentation with plant ids, A2D and stored ROI crops → 3D
//! reconstruction and A3D → statistics per capture cycle and RGR per plant), the leaf-angle
//! and flow-depth workflows of the facade, and the artificial types of the dissertation's
//! scalability test (Table S3: `empty`, `cpubound`, `mixed`, `iobound`).
//!
//! A job runs on a worker thread; it reads what it needs, computes, and returns an
//! [`Outcome`]: its results and the writes that the completion applies in one transaction
//! with the job's state change (so a job that lost its lease writes nothing). No image
//! algorithm lives here: every step calls the `phyllo` facade.

use std::path::Path;

use phyllo::campaign::{KnownDiscs, assign_plants, growth_rates, statistics};
use phyllo::discs::{DiscConfig, DiscStatus, measure_disc, prepare_pair, segment_pair, unmatched};
use phyllo::image::io::{DynImage, ReadLimits, decode_bytes, encode_png};
use phyllo::image::{GrayF32, Image, Mask, Rect};
use phyllo::progress::{Progress, checkpoint};
use phyllo::segment::discs::Disc;
use phyllo::workflow::{Report, Settings, Workflow};
use serde_json::{Value, json};

use crate::blob::sha256_hex;
use crate::campaign::{by_id, config_json, observations};
use crate::db::{Val, now_us};
use crate::error::{Result, ScreenError};
use crate::platform::Platform;
use crate::queue::{Claimed, Outcome, ResultRow, Write};

/// Runs `job` (its type decides what it does).
pub fn run(p: &Platform, job: &Claimed, progress: &dyn Progress) -> Result<Outcome> {
    checkpoint(progress)?;
    match job.job_type.as_str() {
        "register" => register(p, job),
        "segment" => segment(p, job, progress),
        "reconstruct" => reconstruct(p, job, progress),
        "statistics" => cycle_statistics(p, job),
        "rgr" => plant_growth(p, job),
        "leaf_angles" => {
            workflow_job::<phyllo::leaf_angles::LeafAngleWorkflow>(p, job, "leaf", progress, |d| {
                phyllo::leaf_angles::LeafAngleOutputs {
                    dir: d.to_path_buf(),
                    ..Default::default()
                }
            })
        }
        "flow_depth" => {
            workflow_job::<phyllo::flow_depth::FlowDepth>(p, job, "flow", progress, |d| {
                phyllo::flow_depth::FlowOutputs {
                    depth: d.join("depth.pfm"),
                    confidence: Some(d.join("sd.pfm")),
                    classes: Some(d.join("classes.png")),
                    points: Some(d.join("points.ply")),
                    flow: None,
                }
            })
        }
        "empty" | "cpubound" | "mixed" | "iobound" if failing(job) => Err(ScreenError::invalid(
            format!("job {} attempt {}", job.id, job.attempt),
            "told to fail (input fail_attempts)",
        )),
        "empty" | "cpubound" | "mixed" | "iobound" if stalling(job) => {
            stall(job);
            Ok(Outcome::default())
        }
        "empty" => Ok(Outcome::default()),
        "cpubound" => artificial(job, 1.0, progress),
        "mixed" => artificial_io(p, job, 0.1, progress),
        "iobound" => artificial_io(p, job, 0.0, progress),
        other => Err(ScreenError::invalid(
            format!("job {} of type '{other}'", job.id),
            "no such job type",
        )),
    }
}

fn observation_id(job: &Claimed) -> Result<i64> {
    job.observation_id
        .ok_or_else(|| ScreenError::invalid(format!("job {}", job.id), "has no observation"))
}

/// What a disc job reads of its observation.
struct Obs {
    id: i64,
    campaign: i64,
    plate: String,
    well: String,
    sources: [Option<String>; 4],
    blobs: [Option<String>; 4],
}

fn load_obs(p: &Platform, id: i64) -> Result<Obs> {
    let rows = p.block_on(p.db().rows(
        "SELECT campaign_id, plate, well, source_first, source_second, source_first_ref, source_second_ref, \
         first_blob, second_blob, first_ref_blob, second_ref_blob FROM observation WHERE id = $1",
        &[id.into()],
    ))?;
    let r = rows
        .first()
        .ok_or_else(|| ScreenError::invalid(format!("observation {id}"), "does not exist"))?;
    Ok(Obs {
        id,
        campaign: r.i(0),
        plate: r.s(1),
        well: r.s(2),
        sources: [r.os(3), r.os(4), r.os(5), r.os(6)],
        blobs: [r.os(7), r.os(8), r.os(9), r.os(10)],
    })
}

fn blob_insert(hash: &str, kind: &str, origin: &str, size: usize) -> Write {
    Write::new(
        "INSERT INTO blob (hash, kind, origin, size_bytes, created_us) VALUES ($1, $2, $3, $4, $5) \
         ON CONFLICT (hash) DO NOTHING",
        vec![
            hash.into(),
            kind.into(),
            origin.into(),
            (size as i64).into(),
            now_us().into(),
        ],
    )
}

/// Registration: the observation's images copied into the blob store (by content), checked
/// to decode and to have one size.
fn register(p: &Platform, job: &Claimed) -> Result<Outcome> {
    let obs = load_obs(p, observation_id(job)?)?;
    let mut hashes: [Option<String>; 4] = Default::default();
    let mut writes = Vec::new();
    let mut sizes = Vec::new();
    for (k, src) in obs.sources.iter().enumerate() {
        let Some(src) = src else { continue };
        let path = Path::new(src);
        let bytes = std::fs::read(path).map_err(|e| ScreenError::io("read", path, e))?;
        let img =
            decode_bytes(&bytes, path, &ReadLimits::default()).map_err(phyllo::Error::from)?;
        sizes.push((path.to_path_buf(), img.size()));
        let hash = p.store().put(&bytes)?;
        writes.push(blob_insert(&hash, "image", src, bytes.len()));
        hashes[k] = Some(hash);
    }
    if let Some((first, size)) = sizes.first()
        && let Some((other, s)) = sizes.iter().find(|(_, s)| s != size)
    {
        return Err(ScreenError::Workflow(phyllo::Error::SizeMismatch {
            a: first.display().to_string(),
            a_size: *size,
            b: other.display().to_string(),
            b_size: *s,
            rule: "the images of a capture must have one size",
        }));
    }
    writes.push(Write::new(
        "UPDATE observation SET first_blob = $1, second_blob = $2, first_ref_blob = $3, second_ref_blob = $4, \
         status = 'registered' WHERE id = $5",
        vec![
            hashes[0].clone().into(),
            hashes[1].clone().into(),
            hashes[2].clone().into(),
            hashes[3].clone().into(),
            obs.id.into(),
        ],
    ));
    Ok(Outcome {
        invalid: false,
        results: vec![ResultRow {
            subject: format!("observation:{}", obs.id),
            body: json!({ "blobs": hashes }),
        }],
        writes,
    })
}

fn gray(p: &Platform, hash: &Option<String>, what: &str) -> Result<Option<GrayF32>> {
    let Some(h) = hash else { return Ok(None) };
    let bytes = p.store().get(h)?;
    let img = decode_bytes(&bytes, Path::new(what), &ReadLimits::default())
        .map_err(phyllo::Error::from)?;
    Ok(Some(img.to_gray_f32()))
}

/// A capture's images: first, second and the flat-field references.
type Images = (GrayF32, GrayF32, Option<(GrayF32, GrayF32)>);

/// The observation's images.
fn images(p: &Platform, obs: &Obs) -> Result<Images> {
    let missing = || ScreenError::invalid(format!("observation {}", obs.id), "is not registered");
    let a = gray(p, &obs.blobs[0], "first image")?.ok_or_else(missing)?;
    let b = gray(p, &obs.blobs[1], "second image")?.ok_or_else(missing)?;
    let refs = match (
        gray(p, &obs.blobs[2], "first reference")?,
        gray(p, &obs.blobs[3], "second reference")?,
    ) {
        (Some(x), Some(y)) => Some((x, y)),
        _ => None,
    };
    Ok((a, b, refs))
}

fn profile(p: &Platform, campaign: i64) -> Result<DiscConfig> {
    Ok(p.block_on(by_id(p.db(), campaign))?.profile)
}

fn png(img: DynImage, what: &str) -> Result<Vec<u8>> {
    Ok(encode_png(&img, Path::new(what)).map_err(phyllo::Error::from)?)
}

/// Segmentation: the discs of the pair, matched between its images, their plant ids (from the
/// earlier captures of the well), A2D, and the ROI crop and mask of each stored.
fn segment(p: &Platform, job: &Claimed, progress: &dyn Progress) -> Result<Outcome> {
    let obs = load_obs(p, observation_id(job)?)?;
    let config = profile(p, obs.campaign)?;
    let (a, b, refs) = images(p, &obs)?;
    checkpoint(progress)?;
    let seg = segment_pair(&a, &b, refs.as_ref().map(|(x, y)| (x, y)), &config)?;
    checkpoint(progress)?;
    if seg.discs.is_empty() {
        return Ok(observation_step(
            obs.id,
            "invalid",
            json!({ "discs": 0, "status": "INVALID: no disc found in the first image" }),
            Vec::new(),
        ));
    }
    let known_rows = p.block_on(p.db().rows(
        "SELECT disc_index, last_x_px, last_y_px FROM plant WHERE campaign_id = $1 AND plate = $2 AND well = $3 \
         ORDER BY disc_index",
        &[obs.campaign.into(), obs.plate.as_str().into(), obs.well.as_str().into()],
    ))?;
    let mut known: KnownDiscs = known_rows
        .iter()
        .map(|r| (r.i(0) as u64, (r.f(1), r.f(2))))
        .collect();
    let centroids: Vec<(f64, f64)> = seg.discs.iter().map(|d| d.centroid_px).collect();
    let ids = assign_plants(&mut known, &centroids, config.segmentation.track_radius_px);
    let mut writes = Vec::new();
    let mut listed = Vec::new();
    let (w, h) = a.size();
    for (k, ((disc, matched), id)) in seg.discs.iter().zip(&seg.matched).zip(&ids).enumerate() {
        let key = format!("{}:{}:{id}", obs.plate, obs.well);
        let roi = disc.roi;
        // The crop is cut from the image as acquired (as `phyllo discs --crops` does).
        let crop = Image::from_fn(roi.width, roi.height, |x, y| {
            a[((x + roi.x).min(w - 1), (y + roi.y).min(h - 1))]
                .round()
                .clamp(0.0, 255.0) as u8
        });
        let mask = disc.mask.map(|m| if m { 255u8 } else { 0 });
        let crop_png = png(DynImage::GrayU8(crop), "crop")?;
        let mask_png = png(DynImage::GrayU8(mask), "mask")?;
        let (crop_hash, mask_hash) = (p.store().put(&crop_png)?, p.store().put(&mask_png)?);
        writes.push(blob_insert(&crop_hash, "crop", &key, crop_png.len()));
        writes.push(blob_insert(&mask_hash, "mask", &key, mask_png.len()));
        let c = known
            .iter()
            .find(|e| e.0 == *id)
            .map_or(disc.centroid_px, |e| e.1);
        writes.push(Write::new(
            "INSERT INTO plant (campaign_id, plant_key, plate, well, disc_index, last_x_px, last_y_px) \
             VALUES ($1, $2, $3, $4, $5, $6, $7) \
             ON CONFLICT (campaign_id, plant_key) DO UPDATE SET last_x_px = $6, last_y_px = $7",
            vec![
                obs.campaign.into(),
                key.as_str().into(),
                obs.plate.as_str().into(),
                obs.well.as_str().into(),
                (*id as i64).into(),
                Val::from(c.0),
                Val::from(c.1),
            ],
        ));
        let status = if *matched {
            "segmented".to_string()
        } else {
            match unmatched(disc.clone(), &config).status {
                DiscStatus::Invalid(r) => format!("INVALID: {r}"),
                DiscStatus::Valid => "VALID".into(),
            }
        };
        writes.push(Write::new(
            "INSERT INTO plant_observation (observation_id, plant_id, disc_order, matched, centroid_x_px, centroid_y_px, \
             r_max_px, roi_x, roi_y, roi_width, roi_height, mask_blob, crop_blob, a2d_px, status) \
             VALUES ($1, (SELECT id FROM plant WHERE campaign_id = $2 AND plant_key = $3), $4, $5, $6, $7, $8, $9, $10, \
             $11, $12, $13, $14, $15, $16) ON CONFLICT (observation_id, disc_order) DO NOTHING",
            vec![
                obs.id.into(),
                obs.campaign.into(),
                key.as_str().into(),
                (k as i64).into(),
                i64::from(*matched).into(),
                Val::from(disc.centroid_px.0),
                Val::from(disc.centroid_px.1),
                Val::from(disc.r_max_px),
                (roi.x as i64).into(),
                (roi.y as i64).into(),
                (roi.width as i64).into(),
                (roi.height as i64).into(),
                mask_hash.as_str().into(),
                crop_hash.as_str().into(),
                (disc.a2d_px as i64).into(),
                status.as_str().into(),
            ],
        ));
        listed.push(json!({ "plant": key, "a2d_px": disc.a2d_px, "matched": matched }));
    }
    Ok(observation_step(
        obs.id,
        "segmented",
        json!({ "discs": listed }),
        writes,
    ))
}

/// Reconstruction: each matched disc's A3D from the pair and its stored segmentation (ROI and
/// mask), A2D in mm², and its final status.
fn reconstruct(p: &Platform, job: &Claimed, progress: &dyn Progress) -> Result<Outcome> {
    let obs = load_obs(p, observation_id(job)?)?;
    let config = profile(p, obs.campaign)?;
    let (a, b, refs) = images(p, &obs)?;
    checkpoint(progress)?;
    let pair = prepare_pair(&a, &b, refs.as_ref().map(|(x, y)| (x, y)), &config)?;
    let rows = p.block_on(p.db().rows(
        "SELECT disc_order, matched, centroid_x_px, centroid_y_px, r_max_px, roi_x, roi_y, roi_width, roi_height, \
         mask_blob, a2d_px FROM plant_observation WHERE observation_id = $1 ORDER BY disc_order",
        &[obs.id.into()],
    ))?;
    let mut writes = Vec::new();
    let mut listed = Vec::new();
    for r in &rows {
        if r.i(1) == 0 {
            continue;
        }
        let bytes = p.store().get(&r.s(9))?;
        let m = decode_bytes(&bytes, Path::new("mask"), &ReadLimits::default())
            .map_err(phyllo::Error::from)?;
        let mask: Mask = m.to_gray_f32().map(|v| v > 127.0);
        let disc = Disc {
            centroid_px: (r.f(2), r.f(3)),
            r_max_px: r.f(4),
            mask,
            roi: Rect {
                x: r.i(5) as usize,
                y: r.i(6) as usize,
                width: r.i(7) as usize,
                height: r.i(8) as usize,
            },
            a2d_px: r.i(10) as usize,
        };
        checkpoint(progress)?;
        let d = measure_disc(&pair, disc, &config)?;
        let status = match &d.status {
            DiscStatus::Valid => "VALID".to_string(),
            DiscStatus::Invalid(why) => format!("INVALID: {why}"),
        };
        listed.push(json!({ "disc": r.i(0), "a3d_mm2": d.a3d_mm2, "status": status }));
        writes.push(Write::new(
            "UPDATE plant_observation SET a2d_mm2 = $1, a3d_mm2 = $2, mean_z_mm = $3, status = $4 \
             WHERE observation_id = $5 AND disc_order = $6",
            vec![
                d.a2d_mm2.into(),
                d.a3d_mm2.into(),
                d.mean_z_mm.into(),
                status.into(),
                obs.id.into(),
                r.i(0).into(),
            ],
        ));
    }
    Ok(observation_step(
        obs.id,
        "measured",
        json!({ "discs": listed }),
        writes,
    ))
}

/// The outcome of a step of an observation's pipeline: its one result, its `writes`, and the
/// observation's new `status` (`invalid`: no downstream jobs).
fn observation_step(obs: i64, status: &str, body: Value, mut writes: Vec<Write>) -> Outcome {
    writes.push(Write::new(
        "UPDATE observation SET status = $1 WHERE id = $2",
        vec![status.into(), obs.into()],
    ));
    Outcome {
        invalid: status == "invalid",
        results: vec![ResultRow {
            subject: format!("observation:{obs}"),
            body,
        }],
        writes,
    }
}

fn campaign_of(job: &Claimed) -> Result<i64> {
    job.campaign_id
        .ok_or_else(|| ScreenError::invalid(format!("job {}", job.id), "has no campaign"))
}

/// The statistics of one capture cycle (all treatments at one capture time).
fn cycle_statistics(p: &Platform, job: &Claimed) -> Result<Outcome> {
    let campaign = campaign_of(job)?;
    let t = job.input["time_h"].as_f64().ok_or_else(|| {
        ScreenError::invalid(format!("job {}", job.id), "its input has no time_h")
    })?;
    let c = p.block_on(by_id(p.db(), campaign))?;
    let obs = p.block_on(observations(p.db(), &c))?;
    let stats = statistics(&obs);
    let at: Vec<_> = stats.iter().filter(|s| s.time_h == t).collect();
    Ok(Outcome {
        invalid: false,
        results: vec![ResultRow {
            subject: format!("cycle:{campaign}:{t}"),
            body: serde_json::to_value(&at).unwrap_or(Value::Null),
        }],
        writes: Vec::new(),
    })
}

/// A plant's RGR between its consecutive valid observations, up to the capture time of the
/// job (input `time_h`; every capture of the well up to then is finished when it runs).
fn plant_growth(p: &Platform, job: &Claimed) -> Result<Outcome> {
    let campaign = campaign_of(job)?;
    let bad = |what: &str| {
        ScreenError::invalid(
            format!("job {}", job.id),
            format!("its input has no {what}"),
        )
    };
    let plant = job.input["plant"].as_i64().ok_or_else(|| bad("plant"))?;
    let until_h = job.input["time_h"].as_f64().ok_or_else(|| bad("time_h"))?;
    let key = p
        .block_on(
            p.db()
                .rows("SELECT plant_key FROM plant WHERE id = $1", &[plant.into()]),
        )?
        .first()
        .map(|r| r.s(0))
        .unwrap_or_default();
    let c = p.block_on(by_id(p.db(), campaign))?;
    let obs: Vec<_> = p
        .block_on(observations(p.db(), &c))?
        .into_iter()
        .filter(|o| o.plant_id == key && o.time_h <= until_h)
        .collect();
    let growth = growth_rates(&obs, c.profile.running_mean_h());
    Ok(Outcome {
        invalid: false,
        results: vec![ResultRow {
            subject: format!("plant:{campaign}:{key}:{until_h}"),
            body: serde_json::to_value(&growth).unwrap_or(Value::Null),
        }],
        writes: Vec::new(),
    })
}

/// A facade workflow as a job: its input from the job, its config from the campaign's
/// configuration of `role`; its report's files stored as blobs, its summary as the result.
fn workflow_job<W: Workflow>(
    p: &Platform,
    job: &Claimed,
    role: &str,
    progress: &dyn Progress,
    outputs: impl Fn(&Path) -> <W::Report as Report>::Outputs,
) -> Result<Outcome>
where
    W::Input: serde::de::DeserializeOwned,
{
    let campaign = campaign_of(job)?;
    let config: W::Config =
        serde_json::from_value(p.block_on(config_json(p.db(), campaign, role))?).map_err(|e| {
            ScreenError::Json {
                what: format!("{role} configuration"),
                source: e,
            }
        })?;
    config.validate()?;
    let input: W::Input =
        serde_json::from_value(job.input.clone()).map_err(|e| ScreenError::Json {
            what: format!("input of job {}", job.id),
            source: e,
        })?;
    let report = W::run(&input, &config, progress)?;
    let dir = p.scratch().join(format!("job-{}-{}", job.id, job.attempt));
    std::fs::create_dir_all(&dir).map_err(|e| ScreenError::io("create", &dir, e))?;
    let out = outputs(&dir);
    let written = report.write(&out)?;
    let mut files = serde_json::Map::new();
    let mut writes = Vec::new();
    for f in &written {
        let bytes = std::fs::read(f).map_err(|e| ScreenError::io("read", f, e))?;
        let hash = p.store().put(&bytes)?;
        let name = f.strip_prefix(&dir).unwrap_or(f).display().to_string();
        writes.push(blob_insert(&hash, W::NAME, &name, bytes.len()));
        files.insert(name, Value::String(hash));
    }
    let summary = report.summary(&out, &written);
    let _ = std::fs::remove_dir_all(&dir);
    Ok(Outcome {
        invalid: false,
        results: vec![ResultRow {
            subject: format!("job:{}", job.id),
            body: json!({ "summary": summary, "files": files }),
        }],
        writes,
    })
}

/// An artificial job fails its first `fail_attempts` (input, default 0) attempts: the retry,
/// backoff and dead-letter paths exercised without a broken image.
fn failing(job: &Claimed) -> bool {
    job.input["fail_attempts"]
        .as_i64()
        .is_some_and(|n| job.attempt <= n)
}

/// Whether an artificial job is told to hang on this attempt (input `stall_attempts`: the
/// attempts that sleep `stall_for_s` seconds without calling the progress hook).
fn stalling(job: &Claimed) -> bool {
    job.input["stall_attempts"]
        .as_i64()
        .is_some_and(|n| job.attempt <= n)
}

/// An artificial job's hang: a sleep without a sign of life.
fn stall(job: &Claimed) {
    let s = job.input["stall_for_s"]
        .as_f64()
        .unwrap_or(1.0)
        .clamp(0.0, 3600.0);
    std::thread::sleep(std::time::Duration::from_secs_f64(s));
}

/// The computation of Table S3's CPUBOUND job, scaled by `share`: `rounds` (input, default
/// 2000) rounds of SHA-256 over 64 KiB, deterministic; its digest is the result. Each round
/// is a step of the progress hook (and a point where a cancelled job stops).
fn artificial(job: &Claimed, share: f64, progress: &dyn Progress) -> Result<Outcome> {
    let rounds = (job.input["rounds"].as_f64().unwrap_or(2000.0) * share).round() as usize;
    let mut buf = vec![0u8; 64 * 1024];
    let mut digest = String::new();
    progress.stage("rounds", rounds as u64);
    for k in 0..rounds {
        let i = k % buf.len();
        buf[i] = buf[i].wrapping_add(1);
        digest = sha256_hex(&buf);
        progress.advance(1);
        if k % 64 == 63 {
            checkpoint(progress)?;
        }
    }
    Ok(Outcome {
        invalid: false,
        results: vec![ResultRow {
            subject: format!("job:{}", job.id),
            body: json!({ "rounds": rounds, "digest": digest }),
        }],
        writes: Vec::new(),
    })
}

/// Table S3's MIXED (a tenth of the computation) and IOBOUND jobs: a file of `mb` MiB (input,
/// default 10: a typical output) generated and stored in the blob store.
fn artificial_io(
    p: &Platform,
    job: &Claimed,
    share: f64,
    progress: &dyn Progress,
) -> Result<Outcome> {
    let mut out = artificial(job, share, progress)?;
    let mb = job.input["mb"].as_f64().unwrap_or(10.0).max(0.0);
    let n = (mb * 1024.0 * 1024.0) as usize;
    // Content unique to the job, so every job writes a new blob.
    let mut state = (job.id as u64).wrapping_mul(0x9e37_79b9_7f4a_7c15) | 1;
    let bytes: Vec<u8> = (0..n)
        .map(|_| {
            state ^= state << 13;
            state ^= state >> 7;
            state ^= state << 17;
            state as u8
        })
        .collect();
    let hash = p.store().put(&bytes)?;
    out.writes
        .push(blob_insert(&hash, "bench", &job.job_type, n));
    Ok(out)
}
