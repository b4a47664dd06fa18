//! Bad scenarios: every kind of invalid input is an error that names the key (and, for ranges,
//! the value and the allowed range). Nothing panics, nothing is clamped.

use railtrack::scenario::{Scenario, ScenarioError};

fn err_sets(sets: &[&str]) -> ScenarioError {
    let sets: Vec<String> = sets.iter().map(|s| (*s).to_string()).collect();
    Scenario::load(None, &sets).expect_err("must be rejected")
}

fn err_file(text: &str) -> ScenarioError {
    Scenario::from_toml_layers(Some(text), "user.toml", &[]).expect_err("must be rejected")
}

#[test]
fn embedded_default_is_valid_and_round_trips_through_show() {
    let s = Scenario::paper2016();
    assert_eq!(s.run.speeds_kmh, vec![200.0, 250.0, 300.0]);
    let shown = s.to_toml();
    let back = Scenario::from_toml_layers(Some(&shown), "shown", &[]).unwrap();
    let mut expect = s.clone();
    expect.irregularity.wheel_flat.impact_x_m = Some(s.run.probe_x_m);
    expect.cosim.probes_x_m = Some(vec![s.run.probe_x_m]);
    assert_eq!(back, expect);
}

#[test]
fn user_file_overrides_only_what_it_names() {
    let s = Scenario::from_toml_layers(
        Some("[track]\nlength_m = 50\n[run]\nprobe_x_m = 25\nspeeds_kmh = [120]\n"),
        "u",
        &[],
    )
    .unwrap();
    assert_eq!(s.track.length_m, 50.0);
    assert_eq!(s.run.speeds_kmh, vec![120.0]);
    assert_eq!(s.track.rail, Scenario::paper2016().track.rail);
}

#[test]
fn out_of_range_values_name_key_value_and_range() {
    let cases: &[(&str, &str)] = &[
        ("track.length_m=-5", "track.length_m"),
        ("track.sleeper_spacing_m=0", "track.sleeper_spacing_m"),
        ("track.elements_per_bay=0", "track.elements_per_bay"),
        ("track.elements_per_bay=1000", "track.elements_per_bay"),
        (
            "track.rail.youngs_modulus_pa=0",
            "track.rail.youngs_modulus_pa",
        ),
        (
            "track.rail.second_moment_m4=-1e-5",
            "track.rail.second_moment_m4",
        ),
        (
            "track.rail.mass_per_length_kg_m=nan",
            "track.rail.mass_per_length_kg_m",
        ),
        ("track.rail.rayleigh_alpha=-1", "track.rail.rayleigh_alpha"),
        ("track.rail.rayleigh_beta=inf", "track.rail.rayleigh_beta"),
        ("track.pad.stiffness_n_m=0", "track.pad.stiffness_n_m"),
        ("track.pad.damping_ns_m=-1", "track.pad.damping_ns_m"),
        ("track.sleeper.mass_kg=0", "track.sleeper.mass_kg"),
        (
            "track.ballast.stiffness_n_m=-3",
            "track.ballast.stiffness_n_m",
        ),
        (
            "track.ballast.damping_ns_m=-3",
            "track.ballast.damping_ns_m",
        ),
        ("vehicle.sprung_mass_kg=0", "vehicle.sprung_mass_kg"),
        ("vehicle.unsprung_mass_kg=-1", "vehicle.unsprung_mass_kg"),
        (
            "vehicle.suspension_stiffness_n_m=0",
            "vehicle.suspension_stiffness_n_m",
        ),
        (
            "vehicle.suspension_damping_ns_m=-1",
            "vehicle.suspension_damping_ns_m",
        ),
        ("vehicle.wheel_radius_m=0", "vehicle.wheel_radius_m"),
        (
            "contact.linear_stiffness_n_m=0",
            "contact.linear_stiffness_n_m",
        ),
        ("contact.hertz_g=-1", "contact.hertz_g"),
        (
            "irregularity.wheel_flat.length_m=-0.1",
            "irregularity.wheel_flat.length_m",
        ),
        (
            "irregularity.wheel_flat.length_m=0.6",
            "irregularity.wheel_flat.length_m",
        ),
        (
            "irregularity.wheel_flat.impact_x_m=500",
            "irregularity.wheel_flat.impact_x_m",
        ),
        ("solver.theta=1.2", "solver.theta"),
        ("solver.dt_s=0", "solver.dt_s"),
        ("solver.dt_s=5", "solver.dt_s"),
        ("solver.duration_s=-2", "solver.duration_s"),
        ("solver.duration_s=1e6", "solver.duration_s"),
        ("run.speeds_kmh=[]", "run.speeds_kmh"),
        ("run.speeds_kmh=[200, -1]", "run.speeds_kmh[1]"),
        ("run.speeds_kmh=[5000]", "run.speeds_kmh[0]"),
        ("run.start_x_m=-1", "run.start_x_m"),
        ("run.probe_x_m=181", "run.probe_x_m"),
        ("cosim.probes_x_m=[10, 200]", "cosim.probes_x_m[1]"),
    ];
    for (set, key) in cases {
        let e = err_sets(&[set]);
        let value = set.split_once('=').unwrap().1;
        match &e {
            ScenarioError::Range {
                key: k,
                value: v,
                allowed,
            } => {
                assert_eq!(k, key, "{set}: {e}");
                assert!(!allowed.is_empty());
                if !value.starts_with('[') {
                    let parsed: f64 = value.parse().unwrap();
                    let shown: f64 = v.parse().unwrap_or(f64::NAN);
                    assert!(
                        shown == parsed || (shown.is_nan() && parsed.is_nan()),
                        "{set}: {e}"
                    );
                }
            }
            other => panic!("{set}: expected a range error, got {other}"),
        }
        assert!(e.to_string().starts_with(key), "{e}");
    }
}

#[test]
fn theta_is_only_checked_for_wilson() {
    let s = Scenario::load(
        None,
        &[
            "solver.integrator=newmark".into(),
            "solver.theta=0.5".into(),
        ],
    );
    assert!(s.is_ok());
}

#[test]
fn unknown_keys_are_named_with_their_path() {
    let e = err_file("[track]\nlenght_m = 100\n");
    assert!(
        e.to_string().contains("track") && e.to_string().contains("lenght_m"),
        "{e}"
    );
    let e = err_sets(&["track.rail.youngs=2e11"]);
    assert!(
        e.to_string().contains("track.rail") && e.to_string().contains("youngs"),
        "{e}"
    );
    let e = err_file("[vehicel]\nsprung_mass_kg = 1\n");
    assert!(e.to_string().contains("vehicel"), "{e}");
}

#[test]
fn wrong_types_and_names_are_errors_with_the_key() {
    let e = err_sets(&["track.length_m=\"long\""]);
    assert!(e.to_string().starts_with("track.length_m"), "{e}");
    let e = err_sets(&["track.elements_per_bay=2.5"]);
    assert!(e.to_string().starts_with("track.elements_per_bay"), "{e}");
    let e = err_sets(&["contact.model=elastic"]);
    assert!(e.to_string().starts_with("contact.model"), "{e}");
    let e = err_sets(&["solver.integrator=euler"]);
    assert!(e.to_string().starts_with("solver.integrator"), "{e}");
    let e = err_sets(&["track=3"]);
    assert!(e.to_string().starts_with("track"), "{e}");
}

#[test]
fn malformed_input_is_reported() {
    assert!(matches!(
        err_sets(&["track.length_m"]),
        ScenarioError::SetSyntax { .. }
    ));
    assert!(matches!(
        err_sets(&[".x=1"]),
        ScenarioError::SetSyntax { .. }
    ));
    assert!(matches!(err_file("[track\n"), ScenarioError::Syntax { .. }));
    let e = Scenario::load(Some(std::path::Path::new("/nonexistent/x.toml")), &[]).unwrap_err();
    assert!(matches!(e, ScenarioError::Io { .. }), "{e}");
}

#[test]
fn zone_and_vehicle_errors_name_the_zone_or_key() {
    let hc = "vehicle.kind=half-car";
    let start = "run.start_x_m=30";
    let cases: Vec<(Vec<&str>, &str)> = vec![
        (
            vec!["track.zones=[{from_m=50.0, to_m=40.0}]"],
            "track.zones[0].to_m = 40: must be greater than from_m = 50 m",
        ),
        (
            vec!["track.zones=[{from_m=-1.0, to_m=40.0}]"],
            "track.zones[0].from_m = -1",
        ),
        (
            vec!["track.zones=[{from_m=10.0, to_m=400.0}]"],
            "track.zones[0].to_m = 400",
        ),
        (
            vec!["track.zones=[{from_m=10.0, to_m=20.0}, {from_m=15.0, to_m=30.0}]"],
            "track.zones[1].from_m = 15: zone [15, 30) m overlaps track.zones[0]",
        ),
        (
            vec!["track.zones=[{from_m=10.0, to_m=20.0, pad_stiffness_n_m=0.0}]"],
            "track.zones[0].pad_stiffness_n_m = 0",
        ),
        (
            vec!["track.zones=[{from_m=10.0, to_m=20.0, ballast_damping_ns_m=-5.0}]"],
            "track.zones[0].ballast_damping_ns_m = -5",
        ),
        (
            vec!["track.zones=[{from_m=10.0, to_m=20.0, ballast_gap_m=-1e-3}]"],
            "track.zones[0].ballast_gap_m = -0.001",
        ),
        (vec!["vehicle.kind=trolley"], "vehicle.kind"),
        (vec!["irregularity.track.psd=bumpy"], "irregularity.track.psd"),
        (
            vec!["irregularity.track.psd=china-hsr"],
            "irregularity.track.wavelength_min_m = 1: must be ≥ 2 m with psd = \"china-hsr\"",
        ),
        (
            vec![
                "irregularity.track.psd=china-hsr",
                "irregularity.track.wavelength_min_m=2.0",
                "irregularity.track.wavelength_max_m=250.0",
            ],
            "irregularity.track.wavelength_max_m = 250: must be ≤ 200 m",
        ),
        (
            vec!["irregularity.track.rails=cross-level"],
            "irregularity.track.rails = \"cross-level\": needs two rails",
        ),
        (
            vec![
                "track.rails=2",
                "irregularity.track.psd=german-low",
                "irregularity.track.rails=cross-level",
            ],
            "irregularity.track.rails = \"cross-level\": needs a spectrum that defines a \
             cross-level density",
        ),
        (vec!["irregularity.track.wavelength_min_m=0"], "irregularity.track.wavelength_min_m = 0"),
        (vec!["irregularity.track.wavelength_max_m=0.5"], "irregularity.track.wavelength_max_m = 0.5"),
        (vec!["irregularity.track.profile_csv=/nonexistent.csv"], "irregularity.track.profile_csv"),
        (vec!["irregularity.joints=[{x_m=500.0, depth_m=1e-3, length_m=1.0}]"], "irregularity.joints[0].x_m = 500"),
        (vec!["irregularity.joints=[{x_m=50.0, depth_m=1e-3, length_m=0.0}]"], "irregularity.joints[0].length_m = 0"),
        (vec!["irregularity.corrugation={wavelength_m=0.05, amplitude_m=1e-5, from_m=20.0, to_m=10.0}"], "irregularity.corrugation.to_m = 10"),
        (vec!["irregularity.corrugation={wavelength_m=0.0, amplitude_m=1e-5, from_m=20.0, to_m=30.0}"], "irregularity.corrugation.wavelength_m = 0"),
        (vec!["receptance.min_hz=0"], "receptance.min_hz = 0"),
        (
            vec!["receptance.max_hz=5"],
            "receptance.max_hz = 5: must be a finite number > receptance.min_hz = 10 Hz",
        ),
        (vec!["receptance.points=1"], "receptance.points = 1"),
        (vec!["track.rail.element=beam"], "track.rail.element"),
        (
            vec!["track.rail.shear_coefficient=1.5"],
            "track.rail.shear_coefficient = 1.5: must be in (0, 1]",
        ),
        (
            vec!["track.rail.shear_modulus_pa=0"],
            "track.rail.shear_modulus_pa = 0",
        ),
        (vec!["track.rail.area_m2=-1"], "track.rail.area_m2 = -1"),
        (
            vec!["solver.integrator=hht", "solver.hht_alpha=-0.5"],
            "solver.hht_alpha = -0.5: must be in [-1/3, 0]",
        ),
        (
            vec!["solver.integrator=hht", "solver.hht_alpha=0.1"],
            "solver.hht_alpha = 0.1",
        ),
        (
            vec![
                "solver.integrator=generalized-alpha",
                "solver.rho_infinity=1.5",
            ],
            "solver.rho_infinity = 1.5: must be in [0, 1]",
        ),
        (
            vec![
                "solver.integrator=generalized-alpha",
                "solver.alpha_variant=hulbert",
            ],
            "solver.alpha_variant: unknown variant `hulbert`, expected `chung-hulbert` or \
             `arnold-bruls`",
        ),
        (vec!["vehicle.cars=2"], "vehicle.cars = 2: a train needs"),
        (vec![hc, start, "vehicle.cars=0"], "vehicle.cars = 0"),
        (vec![hc, start, "vehicle.cars=17"], "vehicle.cars = 17"),
        (vec![hc], "run.start_x_m = 6: must be at least 17 m"),
        (
            vec![hc, start, "vehicle.half_car.wheelset_mass_kg=0"],
            "vehicle.half_car.wheelset_mass_kg = 0",
        ),
        (
            vec![hc, start, "vehicle.half_car.wheelbase_m=20"],
            "vehicle.half_car.wheelbase_m = 20",
        ),
        (
            vec![
                hc,
                "run.start_x_m=60",
                "vehicle.cars=2",
                "vehicle.car_length_m=10",
            ],
            "vehicle.car_length_m = 10: must exceed one car's wheel span 17 m",
        ),
        (
            vec![hc, start, "vehicle.coupler_stiffness_n_m=-1"],
            "vehicle.coupler_stiffness_n_m = -1",
        ),
        (vec!["vehicle.half_car.bogie_mas_kg=1"], "bogie_mas_kg"),
    ];
    for (sets, needle) in cases {
        let e = err_sets(&sets).to_string();
        assert!(e.contains(needle), "{sets:?}: {e}");
    }
}
