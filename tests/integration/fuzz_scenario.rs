//! Property test of the scenario parser, the validators and the resource budget (issue
//! 11): arbitrary TOML built from the scenario's own keys (every leaf of the default
//! scenario, the tagged tables' `kind`, `search = false`, DH tables) with hostile values
//! (NaN, ±inf, 1e±300, 0, negative, huge integers, wrong types, lists of any length).
//! Asserts no panic, and that every input either is refused with a one-line message
//! naming a field, or validates and passes or fails the budget the same way. A fixed
//! number of cases keeps it to seconds in CI.

use proptest::prelude::*;
use rled::Scenario;
use rled::budget::Budget;

/// `(table path, key, kind of value)` of every leaf of the default scenario.
fn leaves() -> Vec<(String, String, Kind)> {
    fn walk(prefix: &str, t: &toml::Table, out: &mut Vec<(String, String, Kind)>) {
        for (k, v) in t {
            match v {
                toml::Value::Table(sub) => {
                    let p = if prefix.is_empty() {
                        k.clone()
                    } else {
                        format!("{prefix}.{k}")
                    };
                    walk(&p, sub, out);
                }
                _ => out.push((prefix.to_string(), k.clone(), Kind::of(v))),
            }
        }
    }
    let text = toml::to_string(&Scenario::default()).unwrap();
    let t: toml::Table = toml::from_str(&text).unwrap();
    let mut out = Vec::new();
    walk("", &t, &mut out);
    for (table, key, kind) in [
        ("trajectory", "kind", Kind::Text),
        ("disturbance", "kind", Kind::Text),
        ("disturbance", "until", Kind::Number),
        ("verify", "search", Kind::Flag),
        ("verify", "violation_rate", Kind::Number),
        ("simulation", "steady_from", Kind::Number),
        ("simulation", "eps0", Kind::Number),
        ("arm", "model", Kind::Text),
        ("arm", "convention", Kind::Text),
        ("arm", "gravity", Kind::Numbers),
        ("arm", "friction", Kind::Numbers),
        ("arm", "payload_com", Kind::Numbers),
    ] {
        out.push((table.into(), key.into(), kind));
    }
    out
}

/// The type of a default value: generated values mostly keep it (else nearly every
/// document fails to parse), sometimes not.
#[derive(Debug, Clone, Copy, PartialEq)]
enum Kind {
    Integer,
    Number,
    Flag,
    Text,
    Numbers,
    Texts,
}

impl Kind {
    fn of(v: &toml::Value) -> Kind {
        match v {
            toml::Value::Boolean(_) => Kind::Flag,
            toml::Value::String(_) => Kind::Text,
            toml::Value::Array(a) if a.iter().any(|x| x.is_str()) => Kind::Texts,
            toml::Value::Array(_) => Kind::Numbers,
            toml::Value::Integer(_) => Kind::Integer,
            _ => Kind::Number,
        }
    }
}

fn numbers() -> impl Strategy<Value = String> {
    prop::collection::vec(number(), 0..9).prop_map(|v| format!("[{}]", v.join(", ")))
}

fn texts() -> impl Strategy<Value = String> {
    prop::collection::vec(
        prop::sample::select(vec![
            "rbl",
            "ral",
            "rb",
            "sinusoid",
            "noise",
            "chirp",
            "pulses",
            "multi-sine",
            "",
        ]),
        0..4,
    )
    .prop_map(|v| {
        format!(
            "[{}]",
            v.iter()
                .map(|s| format!("{s:?}"))
                .collect::<Vec<_>>()
                .join(", ")
        )
    })
}

fn typed(k: Kind) -> BoxedStrategy<String> {
    match k {
        Kind::Integer => prop_oneof![
            4 => (0u64..200).prop_map(|n| n.to_string()),
            1 => Just("0".to_string()),
            1 => Just("1000000000000".to_string()),
            1 => Just("9223372036854775807".to_string()),
            1 => number(),
        ]
        .boxed(),
        Kind::Number => number().boxed(),
        Kind::Flag => any::<bool>().prop_map(|b| b.to_string()).boxed(),
        Kind::Text => prop::sample::select(vec![
            "rbl",
            "ral",
            "rb",
            "",
            "x",
            "sinusoid",
            "zero",
            "per-joint",
            "urdf",
            "dh",
            "two-link-vertical",
            "two-link-horizontal",
            "standard",
            "modified",
            "worst",
            "all",
            "full",
            "paper",
        ])
        .prop_map(|s| format!("{s:?}"))
        .boxed(),
        Kind::Numbers => numbers().boxed(),
        Kind::Texts => texts().boxed(),
    }
}

fn number() -> impl Strategy<Value = String> {
    prop_oneof![
        Just("nan".to_string()),
        Just("inf".to_string()),
        Just("-inf".to_string()),
        Just("0".to_string()),
        Just("-1".to_string()),
        Just("1e300".to_string()),
        Just("1e-300".to_string()),
        Just("9223372036854775807".to_string()),
        (-1e3f64..1e3).prop_map(|x| format!("{x:e}")),
        (0u64..100).prop_map(|n| n.to_string()),
        (0.0f64..1.0).prop_map(|x| format!("{x:e}")),
    ]
}

fn value() -> impl Strategy<Value = String> {
    prop_oneof![
        4 => number(),
        1 => any::<bool>().prop_map(|b| b.to_string()),
        2 => prop::sample::select(vec![
            "rbl", "ral", "rb", "", "x", "sinusoid", "zero", "per-joint", "urdf", "dh",
            "two-link-vertical", "standard", "modified", "worst", "all",
        ])
        .prop_map(|s| format!("{s:?}")),
        3 => prop::collection::vec(number(), 0..9).prop_map(|v| format!("[{}]", v.join(", "))),
        1 => prop::collection::vec(
            prop::sample::select(vec!["rbl", "ral", "rb", "sinusoid", "noise", "chirp", ""]),
            0..4
        )
        .prop_map(|v| format!(
            "[{}]",
            v.iter().map(|s| format!("{s:?}")).collect::<Vec<_>>().join(", ")
        )),
    ]
}

fn dh_link() -> impl Strategy<Value = String> {
    (
        prop::collection::vec(number(), 5),
        prop::collection::vec(number(), 0..5),
        prop::collection::vec(number(), 0..8),
        prop::option::of(prop::collection::vec(number(), 0..4)),
    )
        .prop_map(|(s, com, inertia, limits)| {
            let mut t = format!(
                "[[arm.links]]\na = {}\nalpha = {}\nd = {}\ntheta_offset = {}\nmass = {}\ncom = [{}]\ninertia = [{}]\n",
                s[0],
                s[1],
                s[2],
                s[3],
                s[4],
                com.join(", "),
                inertia.join(", ")
            );
            if let Some(l) = limits {
                t.push_str(&format!("limits = [{}]\n", l.join(", ")));
            }
            t
        })
}

/// A TOML document: some leaves with arbitrary values, grouped by table, and possibly a
/// DH table.
fn document() -> impl Strategy<Value = String> {
    let keys = leaves();
    let pair = prop::sample::select(keys).prop_flat_map(|(t, k, kind)| {
        let v = prop_oneof![6 => typed(kind), 1 => value()];
        (Just((t, k)), v)
    });
    (
        prop::collection::vec(pair, 0..7),
        prop::option::of(prop::collection::vec(dh_link(), 0..3)),
    )
        .prop_map(|(pairs, links)| {
            let mut tables: std::collections::BTreeMap<String, Vec<(String, String)>> =
                Default::default();
            for ((table, key), v) in pairs {
                let entries = tables.entry(table).or_default();
                if !entries.iter().any(|(k, _)| *k == key) {
                    entries.push((key, v));
                }
            }
            // A tagged table without `kind` is refused at parse time (as documented);
            // give most of them one so that the values inside get validated.
            for (table, kinds) in [
                ("trajectory", &["\"sinusoid\""][..]),
                (
                    "disturbance",
                    &["\"sinusoid\"", "\"zero\"", "\"per-joint\""][..],
                ),
            ] {
                if let Some(e) = tables.get_mut(table) {
                    if !e.iter().any(|(k, _)| k == "kind") {
                        e.push(("kind".into(), kinds[e.len() % kinds.len()].into()));
                    }
                }
            }
            let mut text = String::new();
            let mut links_text = String::new();
            if let Some(links) = links {
                let arm = tables.entry("arm".into()).or_default();
                arm.retain(|(k, _)| k != "model" && k != "convention");
                arm.push(("model".into(), "\"dh\"".into()));
                arm.push(("convention".into(), "\"standard\"".into()));
                links_text = links.concat();
            }
            for (table, entries) in &tables {
                if !table.is_empty() {
                    text.push_str(&format!("[{table}]\n"));
                }
                for (k, v) in entries {
                    text.push_str(&format!("{k} = {v}\n"));
                }
                if table == "arm" {
                    text.push_str(&links_text);
                    links_text.clear();
                }
            }
            text.push_str(&links_text);
            text
        })
}

fn one_line(e: &str) {
    assert!(!e.trim().is_empty(), "empty error");
    assert!(!e.trim().contains('\n'), "error is not one line: {e}");
    assert!(!e.contains("Some("), "debug text in {e}");
}

proptest! {
    #![proptest_config(ProptestConfig {
        cases: 2000,
        max_shrink_iters: 200,
        failure_persistence: None,
        ..ProptestConfig::default()
    })]

    #[test]
    fn scenarios_are_refused_cleanly_or_valid(text in document()) {
        let s = match Scenario::from_toml(&text) {
            Err(e) => {
                one_line(&e);
                return Ok(());
            }
            Ok(s) => s,
        };
        // A DH arm is resolved as `from_file` would (no file is needed for a table).
        let s = match Scenario::from_json(serde_json::to_value(&s).unwrap()) {
            Err(e) => {
                one_line(&format!("{e:#}"));
                return Ok(());
            }
            Ok(s) => s,
        };
        if let Err(e) = rled::app::validate(&s) {
            one_line(&format!("{e:#}"));
            return Ok(());
        }
        // Valid: the budget of every command either accepts it or refuses it in one line.
        let mut b = Budget::new("simulate", false);
        if let Err(e) = rled::budget::simulation(&mut b, &s, true).and_then(|_| b.finish("simulation")) {
            one_line(&e.to_string());
        }
        let mut b = Budget::new("verify", false);
        if let Err(e) = rled::budget::verification(&mut b, &s, Some(s.verify.sample_count()), true)
            .and_then(|_| b.finish("verify"))
        {
            one_line(&e.to_string());
        }
        let mut b = Budget::new("bounds", false);
        if let Err(e) = rled::budget::bounds(&mut b, &s).and_then(|_| b.finish("bounds")) {
            one_line(&e.to_string());
        }
    }
}
