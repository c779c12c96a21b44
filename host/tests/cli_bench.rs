//! `fringe bench --json` runs every case on a small image and reports a positive median for
//! each (timings themselves are checked in benchmarks, never here).

use std::process::Command;

#[test]
fn every_bench_case_runs_and_reports_json() {
    let out = Command::new(env!("CARGO_BIN_EXE_fringe"))
        .args(["bench", "--size", "150x97", "--repeat", "2", "--json"])
        .output()
        .expect("runs fringe");
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "stderr: {err}");
    let rows: Vec<serde_json::Value> = String::from_utf8_lossy(&out.stdout)
        .lines()
        .map(|l| serde_json::from_str(l).unwrap_or_else(|e| panic!("not JSON ({e}): {l}")))
        .collect();
    let names: Vec<&str> = rows.iter().filter_map(|r| r["name"].as_str()).collect();
    for want in [
        "phase-shift-heterodyne",
        "phase-shift-hierarchical",
        "phase-shift-heterodyne-portable",
        "ftp-one-frame",
        "least-squares-dct-unwrap",
        "phase-shift-fused",
        "fused-kernel-only",
    ] {
        assert!(names.contains(&want), "case {want} missing from {names:?}");
    }
    // Each NumPy peer runs beside its case of ours, or says why it could not (no python3 or
    // NumPy here).
    for name in ["numpy-heterodyne", "numpy-ftp"] {
        let peer = rows.iter().find(|r| r["name"] == name).expect("the NumPy peer");
        assert!(names.contains(&peer["ours"].as_str().unwrap_or("?")), "{peer}");
        if peer["available"] == false {
            eprintln!("{name} unavailable: {}", peer["reason"]);
            assert!(peer["reason"].as_str().is_some_and(|r| !r.is_empty()), "{peer}");
        } else {
            assert!(peer["speedup"].as_f64().is_some_and(|s| s > 0.0), "{peer}");
        }
    }
    for r in &rows {
        assert_eq!((r["width"].as_u64(), r["height"].as_u64()), (Some(150), Some(97)), "{r}");
        assert_eq!(r["repeat"].as_u64(), Some(2), "{r}");
        if r["available"] == false {
            continue;
        }
        let m = r["median_ms"].as_f64().unwrap_or(f64::NAN);
        assert!(m > 0.0 && m.is_finite(), "{r}");
        assert!(r["min_ms"].as_f64() <= Some(m) && Some(m) <= r["max_ms"].as_f64(), "{r}");
    }
}
