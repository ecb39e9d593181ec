//! `palmflow`: the command line. The runtime's commands (`launch`, `check`, `graph`, `list`,
//! `echo`, `hz`, `record`, `bench`) with every operator kind of the project registered, plus
//! `palmflow model eval` and `palmflow experiment` (the paper's experiments, judged by ground truth).

use std::process::ExitCode;

mod experiment;
mod model_cmd;

/// The binary's commands beside the runtime's.
#[derive(clap::Subcommand, Debug)]
enum Commands {
    /// The robot model's tools.
    Model {
        #[command(subcommand)]
        command: model_cmd::ModelCommand,
    },
    /// Runs one of the paper's experiments through the real graph, judged by ground truth.
    Experiment(experiment::ExperimentArgs),
}

fn main() -> ExitCode {
    palmflow_cli::main_with(palmflow::registry(), |c: Commands| match c {
        Commands::Model { command } => model_cmd::run(command),
        Commands::Experiment(args) => experiment::run(args),
    })
}
