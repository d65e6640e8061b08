//! The `sosh` binary: see the `sosh_cli` library for the commands.

fn main() -> std::process::ExitCode {
    sosh_cli::main()
}
