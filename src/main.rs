//! `derating`: lap studies of derating strategies for an electric sports car (the command
//! line lives in `cli/`).

mod cli;

fn main() -> std::process::ExitCode {
    cli::main()
}
