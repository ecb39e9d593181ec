//! The palmflow CLI with the toy operator kinds, for the runtime's tests (`cli/tests`).

fn main() -> std::process::ExitCode {
    let mut registry = palmflow_runtime::Registry::new();
    palmflow_toy::register(&mut registry);
    palmflow_cli::main_with(registry, |c: palmflow_cli::NoCommands| match c {})
}
