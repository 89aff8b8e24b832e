//! The `coastnav` command: argument parsing and dispatch (`cli`); everything it
//! runs lives in the library crates.

mod cli;

fn main() -> std::process::ExitCode {
    cli::main()
}
