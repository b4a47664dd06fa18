//! `railtrack scenario keys`: every key of the resolved scenario, with the rule validation
//! checks it by. Each listed rule is checked against validation itself: a value just outside it,
//! set on the key alone, must be refused with an error that names the key, and every key of
//! `scenario show` is listed.

use railtrack::scenario::Scenario;

/// A value just outside `rule` for a key whose value is `value` (TOML), or `None` for a rule
/// this test does not know.
fn outside(rule: &str, value: &str) -> Option<String> {
    let bad = if rule == "> 0" {
        "0.0".to_string()
    } else if rule == "≥ 0" || rule.starts_with("on the track, in [") {
        "-1.0".to_string()
    } else if rule == "1 or 2" {
        "3".to_string()
    } else if let Some(r) = rule.strip_prefix("an integer in ") {
        let (_, hi) = r.split_once("..=")?;
        (hi.parse::<u64>().ok()? + 1).to_string()
    } else if let Some(r) = rule.strip_prefix("in [") {
        let (_, hi) = r.trim_end_matches(']').split_once(", ")?;
        format!("{:?}", hi.parse::<f64>().ok()? + 1.0)
    } else {
        return None;
    };
    Some(if value.starts_with('[') {
        format!("[{bad}]")
    } else {
        bad
    })
}

fn check(sets: &[&str]) -> usize {
    let sets: Vec<String> = sets.iter().map(|s| (*s).to_string()).collect();
    let s = Scenario::from_toml_layers(None, "test", &sets).unwrap();
    let keys = s.keys();
    let mut checked = 0;
    for k in &keys {
        for rule in k.allowed.split("; ").filter(|r| !r.is_empty()) {
            let Some(bad) = outside(rule, &k.value) else {
                panic!("{}: a rule this test does not know: {rule}", k.key)
            };
            let mut with = sets.clone();
            with.push(format!("{}={bad}", k.key));
            let err = Scenario::from_toml_layers(None, "test", &with)
                .err()
                .unwrap_or_else(|| panic!("{} = {bad} was accepted (rule {rule})", k.key));
            assert!(
                err.to_string().contains(&k.key),
                "{} = {bad}: the error does not name the key: {err}",
                k.key
            );
            checked += 1;
        }
    }
    // Every key of the resolved scenario is listed.
    let shown: toml::Table = toml::from_str(&s.to_toml()).unwrap();
    fn count(t: &toml::Table) -> usize {
        t.values()
            .map(|v| match v {
                toml::Value::Table(sub) => count(sub),
                toml::Value::Array(a) if !a.is_empty() && a.iter().all(toml::Value::is_table) => {
                    a.iter().filter_map(toml::Value::as_table).map(count).sum()
                }
                _ => 1,
            })
            .sum()
    }
    assert_eq!(keys.len(), count(&shown));
    checked
}

#[test]
fn every_listed_rule_is_the_one_validation_applies() {
    let mut n = check(&[]);
    n += check(&["track.model=\"3d\"", "track.rails=2"]);
    n += check(&["track.structure=\"slab\""]);
    n += check(&["solver.integrator=\"generalized-alpha\""]);
    eprintln!("{n} rules checked");
    assert!(n > 40, "{n}");
}

#[test]
fn the_seed_keys_name_the_papers_values_and_the_units_follow_the_names() {
    let s = Scenario::paper2016();
    let keys = s.keys();
    let get = |name: &str| keys.iter().find(|k| k.key == name).unwrap().clone();
    let e = get("track.rail.youngs_modulus_pa");
    assert_eq!(e.unit, "Pa");
    assert!(e.source.contains("2.07"), "{}", e.source);
    assert_eq!(get("track.pad.damping_ns_m").unit, "N·s/m");
    assert_eq!(get("run.speeds_kmh").unit, "km/h");
    assert_eq!(get("track.rail.second_moment_m4").unit, "m⁴");
    assert!(get("track.rail.torsion_constant_m4")
        .source
        .contains("Zhai"));
}
