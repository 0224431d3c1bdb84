//! `phyllo discs` and `phyllo bench discs`.

use std::collections::BTreeMap;
use std::fmt::Write as _;
use std::path::Path;

use anyhow::{Context, Result, bail};
use phyllo::campaign::{self, Campaign};
use phyllo::discs::{DiscConfig, DiscStatus, measure_pair};
use phyllo::image::io;
use serde::Serialize;

use crate::cli::{BenchDiscsArgs, DiscsArgs};
use crate::info::emit;
use crate::plot::{Series, time_plot};
use crate::stereo::timed_runs;

fn config(path: Option<&Path>) -> Result<DiscConfig> {
    match path {
        Some(p) => Ok(DiscConfig::read(p)?),
        None => Ok(DiscConfig::default()),
    }
}

fn csv_field(s: &str) -> String {
    if s.contains([',', '"', '\n']) {
        format!("\"{}\"", s.replace('"', "\"\""))
    } else {
        s.to_string()
    }
}

fn opt(v: Option<f64>) -> String {
    v.map_or(String::new(), |v| format!("{v:.4}"))
}

fn observations_csv(c: &Campaign) -> String {
    let mut s = String::from(
        "capture,time_h,plate,well,plant_id,treatment,a2d_px,a2d_mm2,a3d_mm2,status,first_sha256,second_sha256\n",
    );
    for o in &c.observations {
        let _ = writeln!(
            s,
            "{},{},{},{},{},{},{},{},{},{},{},{}",
            csv_field(&o.capture),
            o.time_h,
            csv_field(&o.plate),
            csv_field(&o.well),
            csv_field(&o.plant_id),
            csv_field(&o.treatment),
            o.a2d_px,
            opt(o.a2d_mm2),
            opt(o.a3d_mm2),
            csv_field(&o.status),
            o.input_sha256.0,
            o.input_sha256.1
        );
    }
    s
}

fn growth_csv(c: &Campaign) -> String {
    let mut s = String::from(
        "plant_id,treatment,time_h,rgr_a2d_percent_per_h,rgr_a3d_percent_per_h,\
         rgr_a2d_percent_per_day,rgr_a3d_percent_per_day\n",
    );
    for g in &c.growth {
        let _ = writeln!(
            s,
            "{},{},{:.3},{:.4},{:.4},{:.3},{:.3}",
            csv_field(&g.plant_id),
            csv_field(&g.treatment),
            g.time_h,
            g.rgr_a2d_percent_per_h,
            g.rgr_a3d_percent_per_h,
            24.0 * g.rgr_a2d_percent_per_h,
            24.0 * g.rgr_a3d_percent_per_h
        );
    }
    s
}

fn statistics_md(c: &Campaign) -> String {
    let mut s = String::from(
        "# Leaf-disc statistics (A3D)\n\nPer capture time: outliers beyond ±2 SD of the group median removed, \
         one-way ANOVA, Levene's test (median-centred), pairwise t tests with Holm's correction, CV.\n\n",
    );
    for t in &c.statistics {
        let _ = writeln!(s, "## t = {:.2} h\n", t.time_h);
        let _ = writeln!(
            s,
            "| treatment | n | mean A3D (mm²) | CV (%) | outliers removed |\n|---|---|---|---|---|"
        );
        for i in 0..t.treatments.len() {
            let _ = writeln!(
                s,
                "| {} | {} | {:.3} | {:.2} | {} |",
                t.treatments[i],
                t.n[i],
                t.mean_a3d_mm2[i],
                t.cv_percent[i],
                t.outliers[i].join(" ")
            );
        }
        if let Some((f, p)) = t.anova {
            let _ = writeln!(s, "\nANOVA F = {f:.4}, P = {p:.4e}");
        }
        if let Some((w, p)) = t.levene {
            let _ = writeln!(s, "Levene W = {w:.4}, P = {p:.4e}");
        }
        for (a, b, tv, p, ph) in &t.pairwise {
            let _ = writeln!(
                s,
                "- {a} vs {b}: t = {tv:.4}, P = {p:.4e}, Holm P = {ph:.4e}"
            );
        }
        s.push('\n');
    }
    s
}

/// Mean and standard error per (treatment, time).
fn mean_se(values: &[(String, f64, f64)]) -> Vec<Series> {
    let mut g: BTreeMap<&str, BTreeMap<i64, Vec<f64>>> = BTreeMap::new();
    for (tr, t, v) in values {
        if v.is_finite() {
            g.entry(tr.as_str())
                .or_default()
                .entry((t * 1000.0).round() as i64)
                .or_default()
                .push(*v);
        }
    }
    g.into_iter()
        .map(|(name, by_t)| Series {
            name: name.to_string(),
            points: by_t
                .into_iter()
                .map(|(t, v)| {
                    let n = v.len() as f64;
                    let m = v.iter().sum::<f64>() / n;
                    let se = if v.len() > 1 {
                        (v.iter().map(|x| (x - m).powi(2)).sum::<f64>() / (n - 1.0)).sqrt()
                            / n.sqrt()
                    } else {
                        0.0
                    };
                    (t as f64 / 1000.0, m, se)
                })
                .collect(),
        })
        .collect()
}

#[derive(Serialize)]
struct Summary {
    observations: usize,
    valid: usize,
    invalid: usize,
    plants: usize,
    outputs: Vec<String>,
}

pub fn run(a: &DiscsArgs, json: bool) -> Result<()> {
    let cfg = config(a.config.as_deref())?;
    let layout = campaign::read_layout(&a.layout)?;
    let captures = campaign::read_captures(&a.captures)?;
    if captures.is_empty() {
        bail!("{}: no captures", a.captures.display());
    }
    let crops = a.crops.then(|| a.output.join("crops"));
    let c =
        campaign::run(&layout, &captures, &cfg, crops.as_deref()).context("the campaign failed")?;
    std::fs::create_dir_all(&a.output)
        .with_context(|| format!("cannot create {}", a.output.display()))?;
    let mut outputs = Vec::new();
    let mut write = |name: &str, text: String| -> Result<()> {
        let p = a.output.join(name);
        std::fs::write(&p, text).with_context(|| format!("cannot write {}", p.display()))?;
        outputs.push(p.display().to_string());
        Ok(())
    };
    write("observations.csv", observations_csv(&c))?;
    write("growth.csv", growth_csv(&c))?;
    write("statistics.md", statistics_md(&c))?;
    write(
        "statistics.json",
        serde_json::to_string_pretty(&serde_json::json!({
            "config": cfg,
            "statistics": c.statistics,
        }))
        .context("cannot encode")?,
    )?;
    let valid: Vec<_> = c
        .observations
        .iter()
        .filter(|o| o.status == "VALID")
        .collect();
    let (t0, t1) = valid.iter().fold((f64::MAX, f64::MIN), |(a, b), o| {
        (a.min(o.time_h), b.max(o.time_h))
    });
    let nights = cfg.schedule().nights(t0.min(t1), t1.max(t0));
    let a2: Vec<(String, f64, f64)> = valid
        .iter()
        .map(|o| (o.treatment.clone(), o.time_h, o.a2d_mm2.unwrap_or(f64::NAN)))
        .collect();
    let a3: Vec<(String, f64, f64)> = valid
        .iter()
        .map(|o| (o.treatment.clone(), o.time_h, o.a3d_mm2.unwrap_or(f64::NAN)))
        .collect();
    let rgr: Vec<(String, f64, f64)> = c
        .growth
        .iter()
        .map(|g| (g.treatment.clone(), g.time_h, g.rgr_a3d_percent_per_h))
        .collect();
    write(
        "a2d.svg",
        time_plot(
            "Projected area A2D (mean ± SE)",
            "A2D (mm²)",
            &mean_se(&a2),
            &nights,
        ),
    )?;
    write(
        "a3d.svg",
        time_plot(
            "3D area A3D (mean ± SE)",
            "A3D (mm²)",
            &mean_se(&a3),
            &nights,
        ),
    )?;
    write(
        "rgr.svg",
        time_plot(
            "Relative growth rate of A3D (mean ± SE)",
            "RGR (%/h)",
            &mean_se(&rgr),
            &nights,
        ),
    )?;
    let mut plants: Vec<&str> = valid.iter().map(|o| o.plant_id.as_str()).collect();
    plants.sort_unstable();
    plants.dedup();
    let s = Summary {
        observations: c.observations.len(),
        valid: valid.len(),
        invalid: c.observations.len() - valid.len(),
        plants: plants.len(),
        outputs,
    };
    emit(&s, json, || {
        format!(
            "{} observations ({} valid, {} invalid) of {} plants; wrote {}",
            s.observations,
            s.valid,
            s.invalid,
            s.plants,
            s.outputs.join(", ")
        )
    })
}

#[derive(Serialize)]
struct BenchLine {
    tool: &'static str,
    width: usize,
    height: usize,
    discs: usize,
    valid: usize,
    threads: usize,
    runs: usize,
    median_ms: f64,
    min_ms: f64,
    discs_per_s: f64,
}

#[expect(
    clippy::print_stdout,
    reason = "the benchmark's one JSON line is its output"
)]
pub fn bench(a: &BenchDiscsArgs) -> Result<()> {
    if a.runs == 0 {
        bail!("--runs must be at least 1");
    }
    let setup = config(a.config.as_deref())?.setup()?;
    let read =
        |p: &Path| io::read_gray_f32(p).with_context(|| format!("cannot read {}", p.display()));
    let (f, s) = (read(&a.first)?, read(&a.second)?);
    let m = measure_pair(&f, &s, None, &setup)?;
    let (median_ms, min_ms) = timed_runs(a.runs, || Ok(measure_pair(&f, &s, None, &setup)?))?;
    let line = BenchLine {
        tool: "phyllo",
        width: f.width(),
        height: f.height(),
        discs: m.discs.len(),
        valid: m
            .discs
            .iter()
            .filter(|d| d.status == DiscStatus::Valid)
            .count(),
        threads: phyllo::stereo_match::threads(),
        runs: a.runs,
        median_ms,
        min_ms,
        discs_per_s: m.discs.len() as f64 / (median_ms / 1e3),
    };
    println!("{}", serde_json::to_string(&line).context("cannot encode")?);
    Ok(())
}
