//! `palmflow experiment NAME` end to end at a reduced size: each experiment runs the real graph
//! in child processes and writes its run folders, `experiment.json` and `experiment.html`. These
//! tests check the files and the fields they hold, not the success rates (those are measured and
//! reported, see the README).

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

use serde_json::Value;

fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

fn text(o: &Output) -> String {
    format!("stdout:\n{}\nstderr:\n{}", String::from_utf8_lossy(&o.stdout), String::from_utf8_lossy(&o.stderr))
}

/// Runs `palmflow experiment ARGS --out DIR` and returns the folder and its `experiment.json`.
fn experiment(name: &str, args: &[&str]) -> (PathBuf, Value) {
    let out = Path::new(env!("CARGO_TARGET_TMPDIR")).join(format!("experiment-{name}"));
    let _ = std::fs::remove_dir_all(&out);
    let o = Command::new(env!("CARGO_BIN_EXE_palmflow"))
        .args(["experiment", name, "--jobs", "2", "--settle-s", "1.0", "--out", out.to_str().unwrap()])
        .args(args)
        .current_dir(root())
        .output()
        .expect("run palmflow");
    // The experiment's exit code says whether it ran, not whether its runs succeeded.
    assert!(o.status.success(), "{}", text(&o));
    let json: Value = serde_json::from_slice(&std::fs::read(out.join("experiment.json")).unwrap()).unwrap();
    let html = std::fs::read_to_string(out.join("experiment.html")).unwrap();
    assert!(html.contains("against the paper") && html.contains("<svg"), "experiment.html has the table and plots");
    (out, json)
}

/// Every arm of every section: its runs, rates and run folders are consistent.
fn check_arms(json: &Value, runs_per_arm: usize) -> Vec<Value> {
    let mut arms = Vec::new();
    for s in json["sections"].as_array().unwrap() {
        assert!(!s["headline"].as_str().unwrap().is_empty(), "{s}");
        for a in s["arms"].as_array().unwrap() {
            let runs = a["runs"].as_array().unwrap();
            assert_eq!(runs.len(), runs_per_arm, "{a}");
            let ok = runs.iter().filter(|r| r["success"] == true).count();
            assert_eq!(a["rate"]["successes"], ok as u64);
            assert_eq!(a["rate"]["runs"], runs.len() as u64);
            let ci: Vec<f64> = a["rate"]["wilson95"].as_array().unwrap().iter().map(|v| v.as_f64().unwrap()).collect();
            let rate = a["rate"]["rate"].as_f64().unwrap();
            assert!(0.0 <= ci[0] && ci[0] <= rate && rate <= ci[1] && ci[1] <= 1.0, "{a}");
            assert!(!a["paper"].as_str().unwrap().is_empty(), "the paper's number is given: {a}");
            for r in runs {
                let dir = Path::new(r["run_dir"].as_str().unwrap());
                let summary: Value = serde_json::from_slice(&std::fs::read(dir.join("summary.json")).unwrap()).unwrap();
                let report = &summary["operators"]["report"];
                assert_eq!(report["judged_by"], "ground truth", "{report}");
                assert_eq!(r["success"], report["success"], "the experiment reads the run's verdict");
                assert_eq!(r["task_success"], report["task_success"]);
                assert!(r["true_distance_at_declaration_m"].is_array() && r["reasons"].is_array(), "{r}");
                assert_eq!(r["success"] == true, r["reasons"].as_array().unwrap().is_empty(), "{r}");
                assert!(dir.join("report.html").exists());
                assert_eq!(r["c3_x0_ee_offset_p99_mm"], report["c3_x0_ee_offset_mm"]["p99"], "{r}");
                let share = r["c3_x0_clamped_share"].as_f64().unwrap();
                assert!((0.0..=1.0).contains(&share), "{r}");
            }
            arms.push(a.clone());
        }
    }
    arms
}

fn sets(arm: &Value) -> Vec<String> {
    arm["runs"][0]["set"].as_array().unwrap().iter().map(|s| s.as_str().unwrap().to_string()).collect()
}

#[test]
fn sweep_runs_seeded_variations() {
    let (_, j) = experiment("sweep", &["--runs", "2", "--first-seed", "3"]);
    assert_eq!(j["experiment"], "sweep");
    let arms = check_arms(&j, 2);
    let runs = arms[0]["runs"].as_array().unwrap();
    assert_eq!((runs[0]["seed"].as_u64(), runs[1]["seed"].as_u64()), (Some(3), Some(4)));
    let offset = |r: &Value| {
        r["set"]
            .as_array()
            .unwrap()
            .iter()
            .find_map(|s| s.as_str().unwrap().strip_prefix("sim.tray_offset_m="))
            .map(String::from)
    };
    assert!(offset(&runs[0]).is_some() && offset(&runs[0]) != offset(&runs[1]), "each seed moves the tray differently");
    assert!(sets(&arms[0]).contains(&"sim.camera.seed=3".to_string()));
    assert!(sets(&arms[0]).contains(&"task.settle_s=1".to_string()), "{:?}", sets(&arms[0]));
    let dir = Path::new(runs[0]["run_dir"].as_str().unwrap());
    assert!(dir.join("recording.mcap").metadata().unwrap().len() > 0, "runs are recorded by default");
}

#[test]
fn ablation_switches_the_force_objective_off() {
    let (_, j) = experiment("ablation", &["--runs", "1"]);
    let arms = check_arms(&j, 1);
    assert_eq!(arms.len(), 2);
    assert_eq!((arms[0]["paper"].as_str(), arms[1]["paper"].as_str()), (Some("80 % (8/10)"), Some("30 % (3/10)")));
    assert!(!sets(&arms[0]).iter().any(|s| s.contains("force")));
    assert!(sets(&arms[1]).contains(&"osc.controller.force.enabled=false".to_string()), "{:?}", sets(&arms[1]));
}

#[test]
fn reliability_runs_cycles_without_reset() {
    let (_, j) = experiment("reliability", &["--runs", "1", "--cycles", "2", "--no-recordings"]);
    let arms = check_arms(&j, 1);
    let dir = Path::new(arms[0]["runs"][0]["run_dir"].as_str().unwrap());
    assert!(!dir.join("recording.mcap").exists(), "--no-recordings: summary and report only");
    assert!(sets(&arms[0]).contains(&"task.cycles=2".to_string()));
    let cycles = arms[0]["cycles_truly_completed"].as_array().unwrap();
    assert!(cycles.len() == 1 && cycles[0].as_u64().unwrap() <= 2);
    assert!(j["sections"][0]["headline"].as_str().unwrap().contains("the paper: 6"));
}

#[test]
fn payloads_put_objects_on_the_tray_and_model_the_stacked_trays() {
    let (_, j) = experiment("payloads", &["--runs", "1"]);
    let arms = check_arms(&j, 1);
    assert_eq!(arms.len(), 4);
    let mug = sets(&arms[0]);
    assert!(mug.iter().any(|s| s.starts_with("sim.payloads=") && s.contains("0.319")), "{mug:?}");
    assert!(sets(&arms[1]).iter().any(|s| s.contains("0.515")));
    let unmodelled = sets(&arms[2]);
    assert!(
        unmodelled.iter().any(|s| s.ends_with("tray_stacked.yaml"))
            && !unmodelled.iter().any(|s| s.contains("object_scene"))
    );
    assert!(sets(&arms[3]).iter().any(|s| s.starts_with("c3.object_scene=") && s.ends_with("tray_stacked.yaml")));
}

#[test]
fn perturbation_pushes_the_tray_during_the_lift_and_the_place() {
    let (_, j) = experiment("perturbation", &["--runs", "1", "--levels", "1"]);
    let arms = check_arms(&j, 1);
    assert_eq!(arms.len(), 3, "the unpushed runs, one level for the lift, one for the place");
    assert_eq!(arms[0]["name"], "no push");
    let headline = j["sections"][0]["headline"].as_str().unwrap();
    assert!(headline.contains("during the lift") && headline.contains("during the place"), "{headline}");
    // The push really acted in the run (the simulator reports it): 0.2 N s along +y.
    let dir = Path::new(arms[1]["runs"][0]["run_dir"].as_str().unwrap());
    let s: Value = serde_json::from_slice(&std::fs::read(dir.join("summary.json")).unwrap()).unwrap();
    let push = &s["operators"]["sim"]["pushes"][0]["applied"];
    if !push.is_null() {
        let impulse: Vec<f64> = push["impulse_n_s"].as_array().unwrap().iter().map(|v| v.as_f64().unwrap()).collect();
        assert!((impulse[1] - 0.2).abs() < 1e-9 && impulse[0] == 0.0, "{push}");
    } else {
        assert_eq!(arms[1]["runs"][0]["success"], false, "a push that never fired: the lift never came");
    }
}

#[test]
fn wall_rotates_the_tray_both_ways() {
    let (_, j) = experiment("wall", &["--runs", "1"]);
    let arms = check_arms(&j, 1);
    let names: Vec<&str> = arms.iter().map(|a| a["name"].as_str().unwrap()).collect();
    assert_eq!(names, ["tray at +45 deg", "tray at -45 deg"]);
    assert!(sets(&arms[1]).contains(&"sim.tray_yaw_deg=-44.67".to_string()));
}

#[test]
fn paper_runs_every_experiment_on_the_papers_configuration() {
    let (out, j) =
        experiment("paper", &["--runs", "1", "--cycles", "2", "--levels", "1", "--set", "task.time_limit_s=8"]);
    let names: Vec<&str> = j["sections"].as_array().unwrap().iter().map(|s| s["name"].as_str().unwrap()).collect();
    assert_eq!(names, ["sweep", "ablation", "reliability", "payloads", "perturbation", "wall"]);
    let arms = check_arms(&j, 1);
    assert!(arms[0]["graph"].as_str().unwrap().ends_with("graphs/paper.yaml"), "{}", arms[0]);
    assert!(arms.last().unwrap()["graph"].as_str().unwrap().ends_with("graphs/wall.yaml"));
    assert!(out.join("sweep").is_dir() && out.join("wall").is_dir(), "a folder per experiment");
}
