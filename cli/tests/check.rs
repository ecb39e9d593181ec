//! `palmflow check`: every validation error, each from its own small file, with its message and
//! its location (computed here from the file text: the `|` in a needle marks the reported spot).

use std::path::{Path, PathBuf};
use std::process::Command;

fn bin() -> &'static str {
    env!("CARGO_BIN_EXE_palmflow-toy")
}

fn graphs() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/graphs")
}

fn check(file: &Path) -> (i32, String) {
    let out = Command::new(bin()).arg("check").arg(file).output().unwrap();
    (out.status.code().unwrap_or(-1), String::from_utf8_lossy(&out.stderr).into_owned())
}

/// `line:col` (1-based) of the `|` in `needle` inside `text`.
fn locate(text: &str, needle: &str) -> (usize, usize) {
    let at = needle.find('|').expect("needle marks the spot with |");
    let plain = needle.replace('|', "");
    let start = text.find(&plain).unwrap_or_else(|| panic!("needle `{plain}` not in file")) + at;
    let line = text[..start].matches('\n').count() + 1;
    let col = text[..start].rsplit('\n').next().unwrap().chars().count() + 1;
    (line, col)
}

fn expect(name: &str, cases: &[(&str, &[&str])], total: usize) {
    let file = graphs().join("check").join(name);
    let text = std::fs::read_to_string(&file).unwrap();
    let (code, stderr) = check(&file);
    assert_eq!(code, 1, "{name}: exit code\n{stderr}");
    let lines: Vec<&str> = stderr.lines().filter(|l| !l.ends_with("error(s)")).collect();
    assert_eq!(lines.len(), total, "{name}: expected {total} errors, got\n{stderr}");
    for (needle, parts) in cases {
        let (l, c) = locate(&text, needle);
        let prefix = format!("{}:{l}:{c}: ", file.display());
        let line = lines
            .iter()
            .find(|x| x.starts_with(&prefix))
            .unwrap_or_else(|| panic!("{name}: no error at {l}:{c}; got\n{stderr}"));
        for p in *parts {
            assert!(line.contains(p), "{name}: `{line}` lacks `{p}`");
        }
    }
}

#[test]
fn valid_graph_passes() {
    let (code, stderr) = check(&graphs().join("lockstep.yaml"));
    assert_eq!(code, 0, "{stderr}");
    let (code, stderr) = check(&graphs().join("pipeline.yaml"));
    assert_eq!(code, 0, "{stderr}");
}

#[test]
fn yaml_syntax_error() {
    expect("syntax.yaml", &[("|[1, 2 }", &["YAML syntax error", "mismatched bracket"])], 1);
}

#[test]
fn unknown_key() {
    expect(
        "unknown_key.yaml",
        &[("|colour", &["operator `src`", "unknown key `colour`", "kind, machine, loop, params, inputs"])],
        1,
    );
}

#[test]
fn unknown_kind() {
    expect("unknown_kind.yaml", &[("|toy_sauce", &["unknown operator kind `toy_sauce`", "toy_source"])], 1);
}

#[test]
fn unknown_input_port() {
    expect(
        "unknown_input_port.yaml",
        &[("|extra", &["`sink`", "toy_sink", "no input port `extra`", "inputs are: in"])],
        1,
    );
}

#[test]
fn unknown_output_port() {
    expect(
        "unknown_output_port.yaml",
        &[("|src/output", &["`sink.in`", "`src`", "no output port `output`", "outputs are: out"])],
        1,
    );
}

#[test]
fn input_from_missing_operator() {
    expect("missing_operator.yaml", &[("|scr/out", &["`sink.in`", "no operator `scr`"])], 1);
}

#[test]
fn type_mismatch() {
    expect(
        "type_mismatch.yaml",
        &[(
            "state: |plant/joint_state",
            &["type mismatch", "`plant/joint_state` (palmflow/JointState/1)", "`ctrl.state` (palmflow/LcsState/2)"],
        )],
        1,
    );
}

#[test]
fn required_input_without_producer() {
    expect(
        "no_producer.yaml",
        &[("|inputs: {}", &["`ctrl`", "required input `state`", "palmflow/LcsState/2", "no producer"])],
        1,
    );
}

#[test]
fn two_producers_for_one_input() {
    expect("two_producers.yaml", &[("|in: b/out", &["`sink.in`", "two producers", "first wired at 9:11"])], 1);
}

#[test]
fn cycle_without_delay() {
    expect("cycle.yaml", &[("in: |g/out", &["cycle without a delay element", "`f` -> `g`", ".delayed()"])], 1);
}

#[test]
fn late_input_closes_a_cycle_only_inside_a_loop() {
    // The robot boundary's late torque input orders nothing inside its loop (lockstep.yaml
    // loads), but outside a loop the same wiring is a cycle.
    expect(
        "late_cycle.yaml",
        &[("torque: |ctrl/torque", &["cycle without a delay element", "`b`", "late", "one loop"])],
        1,
    );
    let out = Command::new(bin()).arg("check").arg(graphs().join("lockstep.yaml")).output().unwrap();
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
}

#[test]
fn a_loop_triggered_inside_needs_the_members_one_outside_input() {
    // `est`'s only input comes from inside the loop: nothing from outside would run a cycle.
    expect(
        "trigger_inside.yaml",
        &[("trigger: |est/lcs_state", &["produced inside the loop by `est`", "0 inputs from outside", "robot_state"])],
        1,
    );
}

#[test]
fn loop_split_across_machines() {
    expect(
        "loop_split.yaml",
        &[("  |control: { trigger", &["loop `control`", "ctrl on `mpc`", "est, relay on `robot`"])],
        1,
    );
}

#[test]
fn undefined_machine() {
    expect(
        "undefined_machine.yaml",
        &[("|moon", &["operator `sink`", "undefined machine `moon`", "defined machines: robot"])],
        1,
    );
}

#[test]
fn bad_parameter_type() {
    expect("bad_param_type.yaml", &[("|fast", &["operator `src`", "parameter `period_s`", "invalid type", "f64"])], 1);
}

#[test]
fn bad_parameter_range() {
    expect(
        "bad_param_range.yaml",
        &[("|5.0e9", &["operator `gain`", "parameter `gain`", "must be in [-1000000, 1000000]", "5000000000"])],
        1,
    );
}

#[test]
fn bad_parameter_nan() {
    expect("bad_param_nan.yaml", &[("|.nan", &["operator `gain`", "parameter `gain`", "NaN"])], 1);
}

#[test]
fn all_errors_reported_at_once() {
    expect(
        "many_errors.yaml",
        &[
            ("|speed", &["unknown key `speed`"]),
            ("count: |0", &["parameter `count`", ">= 1"]),
            ("|toy_gian", &["unknown operator kind"]),
        ],
        3,
    );
}

#[test]
fn missing_file_is_an_error_not_a_panic() {
    let (code, stderr) = check(Path::new("/nonexistent/graph.yaml"));
    assert_eq!(code, 1);
    assert!(stderr.contains("cannot read the graph file"), "{stderr}");
}

#[test]
fn mermaid_diagram() {
    let out = Command::new(bin()).arg("graph").arg(graphs().join("lockstep.yaml")).output().unwrap();
    assert!(out.status.success());
    let text = String::from_utf8(out.stdout).unwrap();
    assert!(text.starts_with("flowchart LR"), "{text}");
    assert!(text.contains("subgraph l_control"), "{text}");
    assert!(text.contains("plant -->|\"joint_state→robot_state: JointState/1\"| franka"), "{text}");
    assert!(text.contains("franka -.->|\"torque_cmd→torque: JointTorque/1\"| plant"), "{text}");
    assert!(text.contains("ctrl ==>|\"torque→torque: JointTorque/1\"| franka"), "{text}");
}

#[test]
fn loop_rt_priority_out_of_range() {
    expect(
        "bad_rt_priority.yaml",
        &[("rt_priority: |120", &["loop `control`", "rt_priority 120", "SCHED_FIFO priority 1-99"])],
        1,
    );
}
