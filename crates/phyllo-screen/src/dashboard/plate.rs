//! The campaign page: its summary and the plate map, each well coloured by its latest A3D or
//! RGR and bordered by its treatment.

use askama::Template;
use axum::Extension;
use axum::extract::{Path, RawQuery, State};

use super::auth::{Role, urlencode};
use super::pages::{Common, PageError, PageResult, St, common, opt, render};
use super::params::form_pairs;
use super::{DashError, data};

struct WellV {
    label: String,
    href: String,
    colour: String,
    ink: &'static str,
    value: String,
    treatment: String,
    treatment_index: usize,
    title: String,
}

struct PlateV {
    name: String,
    columns: Vec<usize>,
    rows: Vec<(String, Vec<Option<WellV>>)>,
}

#[derive(Template)]
#[template(path = "campaign.html")]
struct CampaignT {
    page: Common,
    name: String,
    name_url: String,
    state: String,
    observations: i64,
    finished: i64,
    captures: i64,
    cycle_time: String,
    profile_sha256: String,
    colour_by: String,
    unit: String,
    scale_min: String,
    scale_max: String,
    plates: Vec<PlateV>,
    treatments: Vec<String>,
    latest: Option<data::LatestImage>,
}

/// A colour from dark blue through green to yellow for `t` in 0–1 (a viridis-like ramp) and
/// the text colour that reads on it.
fn ramp(t: f64) -> (String, &'static str) {
    const STOPS: [(f64, [f64; 3]); 5] = [
        (0.0, [68.0, 1.0, 84.0]),
        (0.25, [59.0, 82.0, 139.0]),
        (0.5, [33.0, 145.0, 140.0]),
        (0.75, [94.0, 201.0, 98.0]),
        (1.0, [253.0, 231.0, 37.0]),
    ];
    let t = t.clamp(0.0, 1.0);
    let k = STOPS.iter().position(|s| s.0 >= t).unwrap_or(4).max(1);
    let (a, b) = (STOPS[k - 1], STOPS[k]);
    let u = (t - a.0) / (b.0 - a.0);
    let c: Vec<u8> = (0..3)
        .map(|i| (a.1[i] + u * (b.1[i] - a.1[i])).round() as u8)
        .collect();
    (
        format!("#{:02x}{:02x}{:02x}", c[0], c[1], c[2]),
        if t > 0.55 { "#000" } else { "#fff" },
    )
}

pub(super) async fn campaign_page(
    State(s): St,
    Extension(role): Extension<Role>,
    Path(name): Path<String>,
    RawQuery(q): RawQuery,
) -> PageResult {
    let pairs = form_pairs(q.as_deref().unwrap_or(""));
    let by = pairs.get("colour").map_or("a3d", String::as_str);
    if by != "a3d" && by != "rgr" {
        return Err(PageError(DashError::BadRequest(format!(
            "colour '{by}': say a3d or rgr"
        ))));
    }
    let o = data::campaign_overview(&s.db, &name).await?;
    let value = |w: &data::WellCell| {
        if by == "a3d" {
            w.latest_a3d_mm2
        } else {
            w.latest_rgr_percent_per_h
        }
    };
    let vals: Vec<f64> = o.wells.iter().filter_map(value).collect();
    let lo = vals.iter().copied().fold(f64::INFINITY, f64::min);
    let hi = vals.iter().copied().fold(f64::NEG_INFINITY, f64::max);
    let mut plates: Vec<PlateV> = Vec::new();
    for w in &o.wells {
        let p = match plates.iter_mut().position(|p| p.name == w.plate) {
            Some(k) => &mut plates[k],
            None => {
                plates.push(PlateV {
                    name: w.plate.clone(),
                    columns: Vec::new(),
                    rows: Vec::new(),
                });
                plates.last_mut().expect("just pushed")
            }
        };
        let ncol = p.columns.len().max(w.col + 1);
        p.columns = (1..=ncol).collect();
        while p.rows.len() <= w.row {
            let label = ((b'A' + p.rows.len() as u8) as char).to_string();
            p.rows.push((label, Vec::new()));
        }
        for r in &mut p.rows {
            r.1.resize_with(ncol, || None);
        }
        let v = value(w);
        let (colour, ink) = match v {
            Some(v) if hi > lo => ramp((v - lo) / (hi - lo)),
            Some(_) => ramp(0.5),
            None => ("#e4e4e4".to_string(), "#444"),
        };
        let href = w.plant_id.as_ref().map_or(String::new(), |pid| {
            format!(
                "/campaigns/{}/plants/{}",
                urlencode(&o.summary.name),
                urlencode(pid)
            )
        });
        p.rows[w.row].1[w.col] = Some(WellV {
            label: w.well.clone(),
            href,
            colour,
            ink,
            value: opt(v, if by == "a3d" { 1 } else { 2 }),
            treatment_index: o
                .treatments
                .iter()
                .position(|t| *t == w.treatment)
                .unwrap_or(0)
                % 6,
            title: format!(
                "{} {} · {} · {} · A3D {} mm² · RGR {} %/h at {} h",
                w.plate,
                w.well,
                w.treatment,
                w.genotype,
                opt(w.latest_a3d_mm2, 2),
                opt(w.latest_rgr_percent_per_h, 3),
                opt(w.latest_time_h, 2)
            ),
            treatment: w.treatment.clone(),
        });
    }
    let t = CampaignT {
        page: common(
            &s,
            role,
            format!("Campaign {}", o.summary.name),
            "campaigns",
        ),
        name_url: urlencode(&o.summary.name),
        name: o.summary.name.clone(),
        state: o.summary.state.clone(),
        observations: o.summary.observations,
        finished: o.summary.finished,
        captures: o.summary.captures,
        cycle_time: opt(o.summary.cycle_time_h, 2),
        profile_sha256: o.profile_sha256.clone(),
        colour_by: by.to_string(),
        unit: if by == "a3d" {
            "A3D (mm²)"
        } else {
            "RGR of A3D (%/h)"
        }
        .into(),
        scale_min: opt(Some(lo).filter(|v| v.is_finite()), 2),
        scale_max: opt(Some(hi).filter(|v| v.is_finite()), 2),
        plates,
        treatments: o.treatments.clone(),
        latest: o.latest_image.clone(),
    };
    Ok(render(&t))
}
