//! `palmflow`: the command line. The runtime's commands (`launch`, `check`, `graph`, `list`,
//! `echo`, `hz`, `record`, `bench`) with every operator kind of the project registered, plus
//! `palmflow model eval` and `palmflow experiment` (the paper's experiments, judged by ground truth).

use std::process::ExitCode;

mod experiment;
mod model_cmd;

fn main() -> ExitCode {
    let extra = |args: &[String]| model_cmd::dispatch(args).or_else(|| experiment::dispatch(args));
    palmflow_runtime::cli::main_with(palmflow::registry(), Some(&extra))
}
