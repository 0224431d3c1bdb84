//! The group tests against scipy.stats on a committed fixture (made by
//! scripts/peers/groups_fixture.py): ANOVA, Levene, pairwise t tests with Holm's correction,
//! pairwise t tests with the SD pooled over all groups (R's `pairwise.t.test` default, from
//! its formula), outliers beyond ±2 SD of the median and coefficients of variation, each to
//! 1e-6.

#![allow(
    clippy::unwrap_used,
    reason = "test code: a failed unwrap is a failed test"
)]

use phyllo_analysis::groups::{anova, cv_percent, levene, outliers, pairwise_t, pairwise_t_pooled};

fn close(a: f64, b: f64, what: &str) {
    let tol = 1e-6 * b.abs().max(1e-3);
    assert!((a - b).abs() <= tol, "{what}: phyllo {a} vs scipy {b}");
}

#[test]
fn group_tests_match_scipy() {
    let path = concat!(env!("CARGO_MANIFEST_DIR"), "/tests/data/groups_scipy.json");
    let fixture: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(path).unwrap()).unwrap();
    let cases = fixture["cases"].as_array().unwrap();
    assert_eq!(cases.len(), 6);
    for (c, case) in cases.iter().enumerate() {
        let groups: Vec<Vec<f64>> = case["groups"]
            .as_array()
            .unwrap()
            .iter()
            .map(|g| {
                g.as_array()
                    .unwrap()
                    .iter()
                    .map(|v| v.as_f64().unwrap())
                    .collect()
            })
            .collect();
        let refs: Vec<&[f64]> = groups.iter().map(Vec::as_slice).collect();
        let f = anova(&refs).unwrap();
        close(
            f.f,
            case["anova"]["f"].as_f64().unwrap(),
            &format!("case {c} F"),
        );
        close(
            f.p,
            case["anova"]["p"].as_f64().unwrap(),
            &format!("case {c} ANOVA P"),
        );
        let l = levene(&refs).unwrap();
        close(
            l.f,
            case["levene"]["w"].as_f64().unwrap(),
            &format!("case {c} W"),
        );
        close(
            l.p,
            case["levene"]["p"].as_f64().unwrap(),
            &format!("case {c} Levene P"),
        );
        let pairs = pairwise_t(&refs).unwrap();
        for (p, s) in pairs.iter().zip(case["pairs"].as_array().unwrap()) {
            assert_eq!(p.a as u64, s["a"].as_u64().unwrap());
            assert_eq!(p.b as u64, s["b"].as_u64().unwrap());
            close(p.test.t, s["t"].as_f64().unwrap(), &format!("case {c} t"));
            close(p.test.p, s["p"].as_f64().unwrap(), &format!("case {c} t P"));
            close(
                p.p_holm,
                s["p_holm"].as_f64().unwrap(),
                &format!("case {c} Holm P"),
            );
        }
        // R's pairwise.t.test default: the SD pooled over all groups.
        let pooled = pairwise_t_pooled(&refs).unwrap();
        let expected = case["pooled_pairs"].as_array().unwrap();
        assert_eq!(pooled.len(), expected.len());
        for (p, s) in pooled.iter().zip(expected) {
            assert_eq!(
                (p.a as u64, p.b as u64),
                (s["a"].as_u64().unwrap(), s["b"].as_u64().unwrap())
            );
            assert_eq!(p.test.df, s["df"].as_f64().unwrap());
            close(
                p.test.t,
                s["t"].as_f64().unwrap(),
                &format!("case {c} pooled t"),
            );
            close(
                p.test.p,
                s["p"].as_f64().unwrap(),
                &format!("case {c} pooled P"),
            );
            close(
                p.p_holm,
                s["p_holm"].as_f64().unwrap(),
                &format!("case {c} pooled Holm P"),
            );
        }
        for (g, group) in groups.iter().enumerate() {
            let (_, removed) = outliers(group, 2.0);
            let expected: Vec<usize> = case["outliers"][g]
                .as_array()
                .unwrap()
                .iter()
                .map(|v| v.as_u64().unwrap() as usize)
                .collect();
            assert_eq!(removed, expected, "case {c} group {g} outliers");
            close(
                cv_percent(group),
                case["cv_percent"][g].as_f64().unwrap(),
                "CV",
            );
        }
    }
}
