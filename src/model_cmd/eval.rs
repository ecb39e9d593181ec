//! `palmflow model eval`: evaluate the dynamics on a file of test cases and write the results
//! in the field names and conventions of the Pinocchio oracle file
//! (`shared/reference/panda_dynamics_public.json`), so that
//! `compare_dynamics.py ORACLE.json OUT.json` can check them.
//!
//! IN.json: `{"cases": [{"id": int, "q": [nq], "v": [nv], "a": [nv], "fd": {"tau": [nv]}}, ..]}`
//! (other fields ignored). OUT.json: `{"meta": {..}, "cases": [{"id", "q", "v", "a", "M",
//! "nle", "g", "tau", "fd": {"tau", "qdd"}, "flange": {"p", "R", "J"}, "ee_offset": {"p", "R",
//! "J"}, "link_poses": {link: {"p", "R"}}}, ..]}` with matrices as row-major nested lists.
//! `flange` is the frame [`FLANGE_FRAME`]; `ee_offset` the point [`EE_OFFSET`] (in flange
//! coordinates) with the flange's axes; `J` is the 6 x nv LOCAL_WORLD_ALIGNED Jacobian of the
//! frame origin (linear rows first); `link_poses` has every URDF link; `R` has the frame axes as
//! columns in world coordinates.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use nalgebra::{DMatrix, Matrix3, Matrix6xX, Vector3};
use serde::{Deserialize, Serialize};

use palmflow_model::{Data, Model, ModelError, ReferenceFrame};
use palmflow_model::{aba, crba, forward_kinematics, gravity, nonlinear_effects, rnea};

/// The flange frame of the oracle file.
pub const FLANGE_FRAME: &str = "panda_link8";
/// The `ee_offset` point in flange coordinates \[m\] (the oracle's "panda_link8 + R_link8
/// [0, 0, 0.107]").
pub const EE_OFFSET: [f64; 3] = [0.0, 0.0, 0.107];

/// What can go wrong in [`run`].
#[derive(Debug, thiserror::Error)]
pub enum EvalError {
    /// A file could not be read or written.
    #[error("cannot {action} {path}: {source}")]
    Io {
        /// `read` or `write`.
        action: &'static str,
        /// The file.
        path: PathBuf,
        /// The OS error.
        source: std::io::Error,
    },
    /// The cases file is not the expected JSON.
    #[error(
        "{path} is not a cases file ({source}); expected {{\"cases\": [{{\"id\", \"q\", \"v\", \
         \"a\", \"fd\": {{\"tau\"}}}}]}}"
    )]
    Json {
        /// The file.
        path: PathBuf,
        /// The JSON error.
        source: serde_json::Error,
    },
    /// The URDF could not be loaded or lacks the flange frame.
    #[error(transparent)]
    Model(#[from] ModelError),
    /// A case has a missing field or a vector of the wrong length.
    #[error("case id {id}: field {field} {problem}")]
    Case {
        /// The case id.
        id: i64,
        /// The field (`q`, `v`, `a`, `fd.tau`).
        field: &'static str,
        /// What is wrong, with expected and found lengths.
        problem: String,
    },
}

#[derive(Deserialize)]
struct CasesIn {
    cases: Vec<CaseIn>,
}

#[derive(Deserialize)]
struct CaseIn {
    id: i64,
    q: Option<Vec<f64>>,
    v: Option<Vec<f64>>,
    a: Option<Vec<f64>>,
    fd: Option<FdIn>,
}

#[derive(Deserialize)]
struct FdIn {
    tau: Option<Vec<f64>>,
}

#[derive(Serialize)]
struct Fd {
    tau: Vec<f64>,
    qdd: Vec<f64>,
}

#[derive(Serialize)]
struct FramePose {
    p: Vec<f64>,
    #[serde(rename = "R")]
    r: Vec<Vec<f64>>,
}

#[derive(Serialize)]
struct FrameOut {
    p: Vec<f64>,
    #[serde(rename = "R")]
    r: Vec<Vec<f64>>,
    #[serde(rename = "J")]
    j: Vec<Vec<f64>>,
}

#[derive(Serialize)]
struct CaseOut {
    id: i64,
    q: Vec<f64>,
    v: Vec<f64>,
    a: Vec<f64>,
    #[serde(rename = "M")]
    m: Vec<Vec<f64>>,
    nle: Vec<f64>,
    g: Vec<f64>,
    tau: Vec<f64>,
    fd: Fd,
    flange: FrameOut,
    ee_offset: FrameOut,
    link_poses: BTreeMap<String, FramePose>,
}

#[derive(Serialize)]
struct Out {
    meta: serde_json::Value,
    cases: Vec<CaseOut>,
}

fn rows(m: &DMatrix<f64>) -> Vec<Vec<f64>> {
    m.row_iter().map(|r| r.iter().copied().collect()).collect()
}

fn rows3(m: &Matrix3<f64>) -> Vec<Vec<f64>> {
    (0..3).map(|i| (0..3).map(|j| m[(i, j)]).collect()).collect()
}

fn rows6(m: &Matrix6xX<f64>) -> Vec<Vec<f64>> {
    (0..6).map(|i| m.row(i).iter().copied().collect()).collect()
}

fn field(id: i64, name: &'static str, x: Option<Vec<f64>>, n: usize) -> Result<Vec<f64>, EvalError> {
    let x =
        x.ok_or(EvalError::Case { id, field: name, problem: format!("is missing; expected a list of {n} numbers") })?;
    if x.len() != n {
        return Err(EvalError::Case { id, field: name, problem: format!("has length {}, expected {n}", x.len()) });
    }
    Ok(x)
}

/// Loads `urdf`, evaluates every case of `cases_in` and writes `out` (see the module doc).
pub fn run(urdf: &Path, cases_in: &Path, out: &Path) -> Result<(), EvalError> {
    let model = Model::from_urdf_file(urdf)?;
    let text = std::fs::read_to_string(cases_in).map_err(|source| EvalError::Io {
        action: "read",
        path: cases_in.to_path_buf(),
        source,
    })?;
    let input: CasesIn =
        serde_json::from_str(&text).map_err(|source| EvalError::Json { path: cases_in.to_path_buf(), source })?;
    let flange = model.frame(FLANGE_FRAME)?;
    let offset = Vector3::from(EE_OFFSET);
    let (nq, nv) = (model.nq(), model.nv());
    let mut data = Data::new(&model);
    let mut jac = Matrix6xX::zeros(nv);
    let mut cases = Vec::with_capacity(input.cases.len());
    for c in input.cases {
        let id = c.id;
        let q = field(id, "q", c.q, nq)?;
        let v = field(id, "v", c.v, nv)?;
        let a = field(id, "a", c.a, nv)?;
        let fd_tau = field(id, "fd.tau", c.fd.and_then(|f| f.tau), nv)?;

        let m = rows(crba(&model, &mut data, &q)?);
        let nle = nonlinear_effects(&model, &mut data, &q, &v)?.as_slice().to_vec();
        let g = gravity(&model, &mut data, &q)?.as_slice().to_vec();
        let tau = rnea(&model, &mut data, &q, &v, &a)?.as_slice().to_vec();
        let qdd = aba(&model, &mut data, &q, &v, &fd_tau)?.as_slice().to_vec();

        let mut kin = forward_kinematics(&model, &mut data, &q, &v)?;
        let x_flange = kin.frame_placement(flange);
        kin.point_jacobian(flange, &Vector3::zeros(), ReferenceFrame::LocalWorldAligned, &mut jac);
        let flange_out = FrameOut { p: x_flange.trans.as_slice().to_vec(), r: rows3(&x_flange.rot), j: rows6(&jac) };
        kin.point_jacobian(flange, &offset, ReferenceFrame::LocalWorldAligned, &mut jac);
        let ee_out = FrameOut {
            p: x_flange.transform_point(&offset).as_slice().to_vec(),
            r: rows3(&x_flange.rot),
            j: rows6(&jac),
        };
        let link_poses = model
            .frames()
            .iter()
            .map(|f| {
                let x = kin.frame_placement(model.frame(&f.name)?);
                Ok((f.name.clone(), FramePose { p: x.trans.as_slice().to_vec(), r: rows3(&x.rot) }))
            })
            .collect::<Result<_, ModelError>>()?;
        cases.push(CaseOut {
            id,
            q,
            v,
            a,
            m,
            nle,
            g,
            tau,
            fd: Fd { tau: fd_tau, qdd },
            flange: flange_out,
            ee_offset: ee_out,
            link_poses,
        });
    }
    let meta = serde_json::json!({
        "generator": "palmflow-model eval",
        "urdf": urdf.display().to_string(),
        "cases_from": cases_in.display().to_string(),
        "joint_order": model.joint_names(),
        "gravity_world": model.gravity().as_slice(),
        "conventions": "as the oracle file: row-major matrices, linear Jacobian rows first, \
                        LOCAL_WORLD_ALIGNED Jacobians, R columns = frame axes in world",
        "flange": FLANGE_FRAME,
        "ee_offset": EE_OFFSET,
    });
    let json =
        serde_json::to_string_pretty(&Out { meta, cases }).expect("serialising plain numbers and strings cannot fail");
    std::fs::write(out, json).map_err(|source| EvalError::Io { action: "write", path: out.to_path_buf(), source })
}

/// `run` on the public oracle file, checked by the oracle's own comparison script
/// (`model/tests/data/compare_dynamics.py`, a copy of `shared/tools/compare_dynamics.py`).
#[cfg(test)]
mod tests {
    use super::*;
    use std::process::Command;

    fn root() -> PathBuf {
        PathBuf::from(env!("CARGO_MANIFEST_DIR"))
    }

    fn temp_file(name: &str) -> PathBuf {
        // One fixed folder (the files are small and named per test): nothing piles up across runs.
        let dir = std::env::temp_dir().join("palmflow-model-eval");
        std::fs::create_dir_all(&dir).unwrap();
        dir.join(name)
    }

    fn urdf() -> PathBuf {
        root().join("models/panda_arm.urdf")
    }

    fn oracle() -> PathBuf {
        root().join("model/tests/data/panda_dynamics_public.json")
    }

    #[test]
    fn eval_output_passes_the_oracle_script() {
        let out = temp_file("out.json");
        run(&urdf(), &oracle(), &out).unwrap();
        let script = root().join("model/tests/data/compare_dynamics.py");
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
        let script = root().join("model/tests/data/compare_dynamics.py");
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
        let tray = root().join("models/tray.urdf");
        let err = run(&tray, &oracle(), &temp_file("z.json")).unwrap_err();
        let msg = err.to_string();
        assert!(msg.contains("panda_link8") && msg.contains("\"tray\""), "{msg}");
    }
}
