//! `eval::run` on the public oracle file, checked by the oracle's own comparison script
//! (`compare_dynamics.py`, a copy of `shared/tools/compare_dynamics.py`).

use std::path::{Path, PathBuf};
use std::process::Command;

use palmflow_model::eval::{EvalError, run};

fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

fn temp_file(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("palmflow-model-eval-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    dir.join(name)
}

fn urdf() -> PathBuf {
    root().join("../models/panda_arm.urdf")
}

fn oracle() -> PathBuf {
    root().join("tests/data/panda_dynamics_public.json")
}

#[test]
fn eval_output_passes_the_oracle_script() {
    let out = temp_file("out.json");
    run(&urdf(), &oracle(), &out).unwrap();
    let script = root().join("tests/data/compare_dynamics.py");
    let result = Command::new("python3").arg(&script).arg(oracle()).arg(&out).output();
    let output = match result {
        Ok(o) => o,
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => {
            println!("SKIPPED the oracle script: python3 is not installed ({e})");
            return;
        }
        Err(e) => panic!("running python3: {e}"),
    };
    let stdout = String::from_utf8_lossy(&output.stdout);
    let stderr = String::from_utf8_lossy(&output.stderr);
    println!("{stdout}{stderr}");
    assert!(output.status.success(), "compare_dynamics.py failed: {stdout}{stderr}");
    assert!(stdout.contains("20 cases"), "{stdout}");
}

#[test]
fn eval_output_fails_the_oracle_script_when_a_value_is_wrong() {
    // The oracle check can fail: corrupt one number of our output and the script must say so.
    let out = temp_file("corrupt.json");
    run(&urdf(), &oracle(), &out).unwrap();
    let mut json: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(&out).unwrap()).unwrap();
    let m = &mut json["cases"][3]["M"][2][4];
    *m = serde_json::json!(m.as_f64().unwrap() + 1e-6);
    std::fs::write(&out, serde_json::to_string(&json).unwrap()).unwrap();
    let script = root().join("tests/data/compare_dynamics.py");
    match Command::new("python3").arg(&script).arg(oracle()).arg(&out).output() {
        Ok(o) => assert!(!o.status.success(), "the script accepted a corrupted M"),
        Err(e) => println!("SKIPPED the oracle script: python3 not runnable ({e})"),
    }
}

fn write_cases(name: &str, json: &str) -> PathBuf {
    let p = temp_file(name);
    std::fs::write(&p, json).unwrap();
    p
}

#[test]
fn a_case_with_a_wrong_vector_length_names_the_case_id() {
    let q7 = "[0.1, 0.2, 0.3, -1.0, 0.5, 1.0, 0.7]";
    let good = format!(r#"{{"id": 4, "q": {q7}, "v": {q7}, "a": {q7}, "fd": {{"tau": {q7}}}}}"#);
    let bad = format!(r#"{{"id": 17, "q": {q7}, "v": [1.0, 2.0], "a": {q7}, "fd": {{"tau": {q7}}}, "extra": 3}}"#);
    let cases = write_cases("bad.json", &format!(r#"{{"cases": [{good}, {bad}]}}"#));
    let err = run(&urdf(), &cases, &temp_file("bad_out.json")).unwrap_err();
    let msg = err.to_string();
    assert!(matches!(err, EvalError::Case { id: 17, field: "v", .. }), "{msg}");
    assert!(msg.contains("17") && msg.contains("length 2") && msg.contains("expected 7"), "{msg}");

    let missing = format!(r#"{{"cases": [{{"id": 9, "q": {q7}, "v": {q7}, "a": {q7}}}]}}"#);
    let cases = write_cases("missing.json", &missing);
    let err = run(&urdf(), &cases, &temp_file("missing_out.json")).unwrap_err();
    assert!(matches!(err, EvalError::Case { id: 9, field: "fd.tau", .. }), "{err}");
}

#[test]
fn bad_files_are_errors_not_panics() {
    let cases = write_cases("notjson.json", "this is not json");
    let err = run(&urdf(), &cases, &temp_file("x.json")).unwrap_err();
    assert!(matches!(err, EvalError::Json { .. }), "{err}");
    let err = run(&urdf(), Path::new("/nonexistent/cases.json"), &temp_file("y.json")).unwrap_err();
    assert!(matches!(err, EvalError::Io { action: "read", .. }), "{err}");
    // A URDF without the flange frame: the error names the missing frame and lists the others.
    let tray = root().join("../models/tray.urdf");
    let err = run(&tray, &oracle(), &temp_file("z.json")).unwrap_err();
    let msg = err.to_string();
    assert!(msg.contains("panda_link8") && msg.contains("\"tray\""), "{msg}");
}
