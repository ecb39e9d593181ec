//! The palmflow CLI with the runtime's toy operator kinds, for the runtime's own tests.

fn main() -> std::process::ExitCode {
    let mut registry = palmflow_runtime::Registry::new();
    palmflow_runtime::toy::register(&mut registry);
    palmflow_runtime::cli::main_with(registry, None)
}
