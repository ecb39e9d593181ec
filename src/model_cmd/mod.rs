//! `palmflow model eval --urdf FILE --cases IN.json --out OUT.json`: the robot model's
//! kinematics and dynamics on a list of cases, for checking against outside values (Pinocchio).

use std::path::PathBuf;
use std::process::ExitCode;

mod eval;

/// The arguments of `palmflow model eval`.
#[derive(clap::Args, Debug)]
pub struct EvalArgs {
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

/// `palmflow model ...`: the robot model's tools.
#[derive(clap::Subcommand, Debug)]
pub enum ModelCommand {
    /// Evaluates M, nle, g, RNEA, ABA, frame poses and Jacobians for every case of IN.json.
    Eval(EvalArgs),
}

/// Runs `palmflow model ...`.
pub fn run(command: ModelCommand) -> ExitCode {
    let ModelCommand::Eval(parsed) = command;
    match eval::run(&parsed.urdf, &parsed.cases, &parsed.out) {
        Ok(()) => {
            println!("wrote {}", parsed.out.display());
            ExitCode::SUCCESS
        }
        Err(e) => {
            eprintln!("palmflow model eval: {e}");
            ExitCode::FAILURE
        }
    }
}
