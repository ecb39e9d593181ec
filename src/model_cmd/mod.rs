//! `palmflow model eval --urdf FILE --cases IN.json --out OUT.json`: the robot model's
//! kinematics and dynamics on a list of cases, for checking against outside values (Pinocchio).

use std::path::PathBuf;
use std::process::ExitCode;

use clap::Parser;

mod eval;

/// Evaluates M, nle, g, RNEA, ABA, frame poses and Jacobians for every case of IN.json.
#[derive(Parser, Debug)]
#[command(name = "palmflow model eval")]
struct EvalArgs {
    /// Robot URDF.
    #[arg(long)]
    urdf: PathBuf,
    /// Cases (the schema of shared/reference/panda_dynamics_public.json).
    #[arg(long)]
    cases: PathBuf,
    /// Output JSON.
    #[arg(long)]
    out: PathBuf,
}

/// Handles `palmflow model ...`; `None` lets the runtime handle every other command.
pub fn dispatch(args: &[String]) -> Option<ExitCode> {
    if args.get(1).map(String::as_str) != Some("model") {
        return None;
    }
    if args.get(2).map(String::as_str) != Some("eval") {
        eprintln!("usage: palmflow model eval --urdf FILE --cases IN.json --out OUT.json");
        return Some(ExitCode::from(2));
    }
    let parsed = match EvalArgs::try_parse_from(args.iter().skip(2)) {
        Ok(a) => a,
        Err(e) => {
            let _ = e.print();
            return Some(if e.use_stderr() { ExitCode::from(2) } else { ExitCode::SUCCESS });
        }
    };
    Some(match eval::run(&parsed.urdf, &parsed.cases, &parsed.out) {
        Ok(()) => {
            println!("wrote {}", parsed.out.display());
            ExitCode::SUCCESS
        }
        Err(e) => {
            eprintln!("palmflow model eval: {e}");
            ExitCode::FAILURE
        }
    })
}
