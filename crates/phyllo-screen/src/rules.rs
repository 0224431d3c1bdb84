//! Workflow rules (Biskup 2009, Appendix S1: the `workflow` program's two kinds), stored per
//! campaign in the `rules` table and applied in the transaction that completes a job:
//!
//! - **state-based**: when a job of type `on` reaches `state`, create a job of type `create`
//!   for the same observation;
//! - **code-based**: a named function of phyllo's rule registry ([`CODE_RULES`]) that looks at
//!   the database and decides which jobs to create.
//!
//! Rules fire idempotently: every job they create carries a de-duplication key derived from
//! what it is for, so a rule that fires twice (a job run twice, the same completion seen from
//! two rules) creates one job.
//!
//! The rules file of a campaign (TOML):
//!
//! ```toml
//! [[rule]]                 # state-based
//! on = "register"
//! state = "done"
//! create = "segment"
//!
//! [[rule]]                 # code-based, with parameters
//! on = "reconstruct"
//! state = "done"
//! code = "plant_growth"
//! params = { min_observations = 2 }
//! ```

use serde::{Deserialize, Serialize};
use serde_json::Value;

use crate::db::{Db, Tx, Val};
use crate::error::{Result, ScreenError};
use crate::queue::{Claimed, NewJob, state};

/// Every job type the platform runs.
pub const JOB_TYPES: [&str; 11] = [
    "register",
    "segment",
    "reconstruct",
    "statistics",
    "rgr",
    "leaf_angles",
    "flow_depth",
    "empty",
    "cpubound",
    "mixed",
    "iobound",
];

/// The code-based rules of the registry: (name, what it does).
pub const CODE_RULES: [(&str, &str); 2] = [
    (
        "cycle_statistics",
        "once every observation of a capture cycle (one capture time) is measured or invalid, \
         create the cycle's statistics job",
    ),
    (
        "plant_growth",
        "once a plant has at least `min_observations` (default 2) valid observations, create \
         its RGR job (again for every further observation)",
    ),
];

/// One rule as a file declares it.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RuleSpec {
    /// The job type whose jobs trigger it.
    pub on: String,
    /// The state they reach (done, invalid, dead, …).
    pub state: String,
    /// State-based: the job type to create.
    pub create: Option<String>,
    /// Code-based: the registry's rule name.
    pub code: Option<String>,
    /// Code-based: its parameters.
    #[serde(default)]
    pub params: serde_json::Map<String, Value>,
}

/// A rules file.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RulesFile {
    /// The rules.
    #[serde(default, rename = "rule")]
    pub rules: Vec<RuleSpec>,
}

/// A campaign's rules.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct RuleSet {
    /// Its rules.
    pub rules: Vec<RuleSpec>,
}

impl RulesFile {
    /// The disc workflow of the dissertation: registration → segmentation → reconstruction →
    /// statistics per capture cycle and RGR per plant.
    pub fn disc_workflow() -> Self {
        let state_rule = |on: &str, create: &str| RuleSpec {
            on: on.into(),
            state: state::DONE.into(),
            create: Some(create.into()),
            code: None,
            params: serde_json::Map::new(),
        };
        let code_rule = |on: &str, st: &str, code: &str| RuleSpec {
            on: on.into(),
            state: st.into(),
            create: None,
            code: Some(code.into()),
            params: serde_json::Map::new(),
        };
        Self {
            rules: vec![
                state_rule("register", "segment"),
                state_rule("segment", "reconstruct"),
                code_rule("reconstruct", state::DONE, "cycle_statistics"),
                code_rule("segment", state::INVALID, "cycle_statistics"),
                code_rule("reconstruct", state::DONE, "plant_growth"),
            ],
        }
    }

    /// Parses and checks a rules file; `source` names it in errors.
    pub fn parse(text: &str, source: &str) -> Result<Self> {
        let f: Self = toml::from_str(text)
            .map_err(|e| ScreenError::invalid(source.to_string(), e.to_string()))?;
        for (k, r) in f.rules.iter().enumerate() {
            let at = |what: &str| format!("{source}: rule {} ({what})", k + 1);
            for (what, t) in [("on", Some(&r.on)), ("create", r.create.as_ref())] {
                if let Some(t) = t
                    && !JOB_TYPES.contains(&t.as_str())
                {
                    return Err(ScreenError::invalid(
                        at(what),
                        format!("unknown job type '{t}' (known: {})", JOB_TYPES.join(", ")),
                    ));
                }
            }
            if !state::ALL.contains(&r.state.as_str()) {
                return Err(ScreenError::invalid(
                    at("state"),
                    format!(
                        "unknown state '{}' (known: {})",
                        r.state,
                        state::ALL.join(", ")
                    ),
                ));
            }
            match (&r.create, &r.code) {
                (Some(_), None) => {}
                (None, Some(c)) if CODE_RULES.iter().any(|(n, _)| n == c) => {}
                (None, Some(c)) => {
                    let names: Vec<&str> = CODE_RULES.iter().map(|(n, _)| *n).collect();
                    return Err(ScreenError::invalid(
                        at("code"),
                        format!(
                            "unknown rule '{c}' (the registry has: {})",
                            names.join(", ")
                        ),
                    ));
                }
                _ => {
                    return Err(ScreenError::invalid(
                        at("create, code"),
                        "a rule gives either `create` (state-based) or `code` (code-based)",
                    ));
                }
            }
        }
        Ok(f)
    }
}

/// Stores a campaign's rules.
pub async fn store(tx: &mut Tx, campaign_id: i64, rules: &RulesFile) -> Result<()> {
    for r in &rules.rules {
        tx.exec(
            "INSERT INTO rules (campaign_id, kind, on_job_type, on_state, creates, code, params) \
             VALUES ($1, $2, $3, $4, $5, $6, $7)",
            &[
                campaign_id.into(),
                (if r.code.is_some() { "code" } else { "state" }).into(),
                r.on.as_str().into(),
                r.state.as_str().into(),
                r.create.clone().into(),
                r.code.clone().into(),
                Value::Object(r.params.clone()).to_string().into(),
            ],
        )
        .await?;
    }
    Ok(())
}

/// A campaign's rules from the database.
pub async fn load(db: &Db, campaign_id: i64) -> Result<RuleSet> {
    let rows = db
        .rows(
            "SELECT on_job_type, on_state, creates, code, params FROM rules WHERE campaign_id = $1 ORDER BY id",
            &[campaign_id.into()],
        )
        .await?;
    let rules = rows
        .iter()
        .map(|r| {
            let params: serde_json::Map<String, Value> =
                serde_json::from_str(&r.s(4)).unwrap_or_default();
            RuleSpec {
                on: r.s(0),
                state: r.s(1),
                create: r.os(2),
                code: r.os(3),
                params,
            }
        })
        .collect();
    Ok(RuleSet { rules })
}

/// The jobs the rules create for `job` reaching `final_state` (inside its completion).
pub async fn fire(
    tx: &mut Tx,
    job: &Claimed,
    final_state: &str,
    rules: &RuleSet,
) -> Result<Vec<NewJob>> {
    let mut out = Vec::new();
    let max_attempts = job_max_attempts(tx, job.id).await?;
    for r in rules
        .rules
        .iter()
        .filter(|r| r.on == job.job_type && r.state == final_state)
    {
        if let Some(t) = &r.create {
            let Some(obs) = job.observation_id else {
                continue;
            };
            out.push(NewJob {
                campaign_id: job.campaign_id,
                observation_id: Some(obs),
                job_type: t.clone(),
                priority: 0,
                dedupe_key: Some(format!("{t}:observation:{obs}")),
                input: serde_json::json!({ "observation": obs }),
                config_hash: job.config_hash.clone(),
                max_attempts,
            });
        } else if let Some(c) = &r.code {
            out.extend(code_rule(tx, c, &r.params, job, max_attempts).await?);
        }
    }
    Ok(out)
}

async fn job_max_attempts(tx: &mut Tx, id: i64) -> Result<i64> {
    let rows = tx
        .rows("SELECT max_attempts FROM job WHERE id = $1", &[id.into()])
        .await?;
    Ok(rows.first().map_or(5, |r| r.i(0)))
}

async fn code_rule(
    tx: &mut Tx,
    name: &str,
    params: &serde_json::Map<String, Value>,
    job: &Claimed,
    max_attempts: i64,
) -> Result<Vec<NewJob>> {
    let (Some(campaign), Some(obs)) = (job.campaign_id, job.observation_id) else {
        return Ok(Vec::new());
    };
    let new = |job_type: &str, key: String, input: Value| NewJob {
        campaign_id: Some(campaign),
        observation_id: None,
        job_type: job_type.into(),
        priority: 0,
        dedupe_key: Some(key),
        input,
        config_hash: job.config_hash.clone(),
        max_attempts,
    };
    match name {
        "cycle_statistics" => {
            let rows = tx
                .rows(
                    "SELECT time_h FROM observation WHERE id = $1",
                    &[obs.into()],
                )
                .await?;
            let Some(t) = rows.first().map(|r| r.f(0)) else {
                return Ok(Vec::new());
            };
            let open = tx
                .rows(
                    "SELECT COUNT(*) FROM observation WHERE campaign_id = $1 AND time_h = $2 \
                     AND status NOT IN ('measured', 'invalid', 'failed')",
                    &[campaign.into(), Val::from(t)],
                )
                .await?;
            if open.first().map_or(1, |r| r.i(0)) > 0 {
                return Ok(Vec::new());
            }
            Ok(vec![new(
                "statistics",
                format!("statistics:{campaign}:{}", t.to_bits()),
                serde_json::json!({ "time_h": t }),
            )])
        }
        "plant_growth" => {
            let min = params
                .get("min_observations")
                .and_then(Value::as_i64)
                .unwrap_or(2)
                .max(1) as usize;
            // Each plant valid in this observation: its valid observations so far, by time;
            // every one with at least `min - 1` valid ones before it gets its RGR job. The
            // set of jobs is the same whatever order the observations finish in (a job made
            // once is made again only as a duplicate, which the key drops).
            let plants = tx
                .rows(
                    "SELECT plant_id FROM plant_observation WHERE observation_id = $1 AND status = 'VALID' \
                     ORDER BY disc_order",
                    &[obs.into()],
                )
                .await?;
            let mut out = Vec::new();
            for plant in plants.iter().map(|r| r.i(0)) {
                let series = tx
                    .rows(
                        "SELECT o.id, o.time_h FROM plant_observation q JOIN observation o ON o.id = q.observation_id \
                         WHERE q.plant_id = $1 AND q.status = 'VALID' ORDER BY o.time_h, o.id",
                        &[plant.into()],
                    )
                    .await?;
                for r in series.iter().skip(min - 1) {
                    let mut j = new(
                        "rgr",
                        format!("rgr:{plant}:{}", r.i(0)),
                        serde_json::json!({ "plant": plant, "time_h": r.f(1) }),
                    );
                    j.observation_id = Some(r.i(0));
                    out.push(j);
                }
            }
            Ok(out)
        }
        other => Err(ScreenError::invalid(
            format!("rule '{other}'"),
            "not in the rule registry",
        )),
    }
}
