//! The `palmflow` command line. A binary calls [`main_with`] with its [`Registry`].

use std::path::PathBuf;
use std::process::ExitCode;

use clap::{Parser, Subcommand};

use crate::graph::{Overrides, load_file};
use crate::registry::Registry;

/// palmflow: run and inspect dataflow graphs of typed operators over Zenoh.
#[derive(Parser, Debug)]
#[command(name = "palmflow", version, about)]
pub struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand, Debug)]
enum Command {
    /// Validate a graph file; prints every error as FILE:LINE:COL: message. Exit 0 if valid.
    Check {
        /// Graph file.
        file: PathBuf,
    },
    /// Print a Mermaid diagram of a graph (operators, streams, machines).
    Graph {
        /// Graph file.
        file: PathBuf,
    },
}

/// Runs the CLI with `registry`. `extra` handles subcommands the runtime does not know (given
/// the raw arguments); return `None` from it to fall through to the runtime's commands.
pub fn main_with(registry: Registry, extra: Option<&dyn Fn(&[String]) -> Option<ExitCode>>) -> ExitCode {
    let args: Vec<String> = std::env::args().collect();
    if let Some(f) = extra {
        if let Some(code) = f(&args) {
            return code;
        }
    }
    let cli = match Cli::try_parse_from(&args) {
        Ok(c) => c,
        Err(e) => {
            let _ = e.print();
            return if e.use_stderr() { ExitCode::from(2) } else { ExitCode::SUCCESS };
        }
    };
    run(cli, &registry)
}

fn run(cli: Cli, reg: &Registry) -> ExitCode {
    match cli.command {
        Command::Check { file } => match load_file(&file, reg, &Overrides::default()) {
            Ok(g) => {
                println!("{}: ok ({} operators, {} machines, {} loops)", file.display(), g.operators.len(), g.machines.len(), g.loops.len());
                ExitCode::SUCCESS
            }
            Err(e) => {
                eprintln!("{e}");
                eprintln!("{}: {} error(s)", file.display(), e.diagnostics.len());
                ExitCode::FAILURE
            }
        },
        Command::Graph { file } => match load_file(&file, reg, &Overrides::default()) {
            Ok(g) => {
                print!("{}", crate::mermaid::mermaid(&g, reg));
                ExitCode::SUCCESS
            }
            Err(e) => {
                eprintln!("{e}");
                ExitCode::FAILURE
            }
        },
    }
}
