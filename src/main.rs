//! The `palmflow` binary: the runtime's CLI with this project's operator kinds.
//!
//! The real operator kinds are registered here by the lead (`registry.add::<Kind>("name")`);
//! the runtime itself depends on no operator crate.

fn main() -> std::process::ExitCode {
    let registry = palmflow_runtime::Registry::new();
    palmflow_runtime::cli::main_with(registry, None)
}
