//! `railtrack bench` writes the JSON keys and the plot that users and tools rely on. (Only the
//! shape is checked: speed is reported, never asserted.)

use std::process::Command;

#[test]
fn bench_writes_the_public_json_keys_and_a_plot() {
    let dir = std::env::temp_dir().join(format!("railtrack-bench-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let (json, png) = (dir.join("bench.json"), dir.join("bench.png"));
    let out = Command::new(env!("CARGO_BIN_EXE_railtrack"))
        .args(["bench", "--quick", "--steps", "1000", "--json"])
        .arg(&json)
        .arg("--plot")
        .arg(&png)
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let v: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&json).unwrap()).unwrap();
    let seed = &v["solver"]["seed_1epb"];
    assert!(seed["step_us_p50"].as_f64().unwrap() > 0.0);
    assert_eq!(seed["dofs"], 504);
    assert_eq!(seed["wheels"], 1);
    for name in [
        "seed_2epb",
        "seed_4epb",
        "1km_1epb",
        "10km_1epb",
        "seed_1epb_4wheels",
        "seed_1epb_16wheels",
        "coupled_window60m_line180m",
        "coupled_window60m_line100km",
        "coupled_seed_1epb_two_rails",
        "coupled_seed_2epb_two_rails",
        "coupled_300m_two_rails_wheelset",
        "coupled_300m_two_rails_train4_32wheels",
    ] {
        assert!(
            v["solver"][name]["step_us_p99"].as_f64().is_some(),
            "{name}"
        );
    }
    for name in [
        "iceoryx2_busy",
        "iceoryx2_bare",
        "iceoryx2_spin",
        "iceoryx2_block",
        "uds_blocking",
        "uds_spin",
        "udp_blocking",
    ] {
        for key in [
            "p50_us", "p90_us", "p99_us", "p999_us", "p9999_us", "max_us",
        ] {
            assert!(
                v["transport"][name][key].as_f64().unwrap() > 0.0,
                "{name}.{key}"
            );
            assert!(
                v["transport_16_wheels"][name][key].as_f64().unwrap() > 0.0,
                "16 wheels {name}.{key}"
            );
        }
        assert_eq!(v["transport"][name]["samples"], 1000);
    }
    // iceoryx2's own method beside the rows: as many ping-pongs as samples.
    let a = &v["iceoryx2_anchor"];
    assert_eq!(a["iterations"], 1000);
    assert_eq!(a["payload_bytes"], 1);
    let one_way = a["one_way_ns"].as_f64().unwrap();
    assert!(one_way > 0.0 && one_way.is_finite(), "{a}");
    assert!(a["iceoryx2_bare_half_round_trip_ns"].as_f64().unwrap() > 0.0);
    for name in ["iceoryx2_busy", "iceoryx2_spin", "iceoryx2_block"] {
        let w = &v["wait_slow_peer_1ms"][name];
        // The peer sleeps 1 ms before each answer: no round trip can be shorter.
        assert!(w["p50_us"].as_f64().unwrap() >= 1000.0, "{name}: {w}");
        assert!(w["cpu_us_per_round_trip"]["client"].as_f64().unwrap() >= 0.0);
    }
    assert!(v["end_to_end"]["in_process_s"].as_f64().unwrap() > 0.0);
    assert!(v["end_to_end"]["cosim_s"].as_f64().unwrap() > 0.0);
    let cells = v["wait_matrix_client_work_50us"]["cells"]
        .as_array()
        .unwrap();
    assert_eq!(cells.len(), 9, "every server × client wait");
    for c in cells {
        // The client works 50 µs before each step: no step can be shorter.
        assert!(c["step_us"].as_f64().unwrap() >= 50.0, "{c}");
        assert!(c["exchange_us_p50"].as_f64().unwrap() > 0.0, "{c}");
    }
    assert!(
        v["wait_matrix_client_work_50us"]["default_over_best"]
            .as_f64()
            .unwrap()
            >= 1.0
    );
    for key in ["cases_per_s_1_worker", "cases_per_s_all_cores", "speedup"] {
        assert!(v["study"][key].as_f64().unwrap() > 0.0, "study.{key}");
    }
    // The Python rows are null where python3 lacks the package; CI has it.
    if std::env::var_os("RAILTRACK_REQUIRE_PYPKG").is_some() {
        for key in [
            "embedded_step_us",
            "embedded_step_fast_us",
            "client_step_us",
            "client_step_fast_us",
        ] {
            assert!(
                v["python_handles"][key].as_f64().is_some(),
                "python_handles.{key}: {}",
                String::from_utf8_lossy(&out.stdout)
            );
        }
    }
    // The Dask row is null where python3 lacks the package or Dask; CI has both.
    if std::env::var_os("RAILTRACK_REQUIRE_DASK").is_some() {
        assert!(
            v["study"]["dask"]["overhead_ms_per_case"]
                .as_f64()
                .is_some(),
            "{}",
            String::from_utf8_lossy(&out.stdout)
        );
    }
    assert_eq!(&std::fs::read(&png).unwrap()[1..4], b"PNG");
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn bench_rejects_a_bad_sample_count() {
    let out = Command::new(env!("CARGO_BIN_EXE_railtrack"))
        .args(["bench", "--steps", "5"])
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&out.stderr).contains("--steps 5"));
}

#[test]
fn a_short_soak_reports_latency_and_memory_per_window() {
    let dir = std::env::temp_dir().join(format!("railtrack-soak-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let json = dir.join("soak.json");
    let out = Command::new(env!("CARGO_BIN_EXE_railtrack"))
        .args(["bench", "--soak", "--steps", "200000", "--json"])
        .arg(&json)
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let v: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&json).unwrap()).unwrap();
    assert_eq!(v["steps"], 200_000);
    let w = v["windows"].as_array().unwrap();
    assert_eq!(w.len(), 2);
    for x in w {
        assert!(x["step_us"]["p50_us"].as_f64().unwrap() > 0.0);
        assert!(x["rss_kb"]["vehicle"].as_u64().unwrap() > 0);
        assert!(x["rss_kb"]["server"].as_u64().unwrap() > 0);
    }
    let _ = std::fs::remove_dir_all(&dir);
}

/// Every whole-coupled-step case of the full bench (20 000 solver samples, not `--quick`) runs
/// its steps and their warm-up without leaving its track.
#[test]
fn the_full_bench_coupled_cases_stay_on_their_tracks() {
    use railtrack::bench::{coupled_case, report::coupled_cases};
    let cases = coupled_cases(20_000).expect("the cases' scenarios validate");
    assert!(cases.len() >= 12, "{} cases", cases.len());
    for (name, s, speed_kmh, steps) in cases {
        let c = coupled_case(&s, speed_kmh, steps).unwrap_or_else(|e| panic!("{name}: {e}"));
        assert!(c.step_us_p50 > 0.0, "{name}");
    }
}

#[test]
fn the_paced_loop_counts_every_period_with_and_without_realtime() {
    let dir = std::env::temp_dir().join(format!("railtrack-paced-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let (json, png) = (dir.join("paced.json"), dir.join("paced.png"));
    let out = Command::new(env!("CARGO_BIN_EXE_railtrack"))
        .args(["bench", "--paced", "2000", "--seconds", "0.25", "--json"])
        .arg(&json)
        .arg("--plot")
        .arg(&png)
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let v: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&json).unwrap()).unwrap();
    let p = &v["paced"];
    assert_eq!(p["hz"], 2000.0);
    // The default deadline is a tenth of the 500 µs period.
    assert_eq!(p["deadline_us"], 50.0);
    for (mode, rt) in [("without_realtime", false), ("with_realtime", true)] {
        let r = &p[mode];
        assert_eq!(r["realtime"], rt);
        assert_eq!(r["periods"], 500);
        let (misses, ratio) = (
            r["misses"].as_u64().unwrap(),
            r["miss_ratio"].as_f64().unwrap(),
        );
        assert!((ratio - misses as f64 / 500.0).abs() < 1e-15);
        for key in ["p50_us", "p99_us", "p999_us", "p9999_us", "max_us"] {
            assert!(r["round_trip"][key].as_f64().unwrap() > 0.0, "{mode} {key}");
            assert!(r["lateness"][key].as_f64().unwrap() > 0.0, "{mode} {key}");
        }
        assert_eq!(r["round_trip"]["samples"], 500);
        let counted: u64 = r["histogram"]
            .as_array()
            .unwrap()
            .iter()
            .map(|b| b[1].as_u64().unwrap())
            .sum();
        assert_eq!(counted, 500, "{mode}: every round trip in a bin");
    }
    assert!(std::fs::metadata(&png).unwrap().len() > 1000);
    let bad = Command::new(env!("CARGO_BIN_EXE_railtrack"))
        .args(["bench", "--paced", "1000"])
        .output()
        .unwrap();
    assert!(String::from_utf8_lossy(&bad.stderr).contains("--paced needs --seconds"));
    let _ = std::fs::remove_dir_all(&dir);
}
