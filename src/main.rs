//! The `precast` command line: render, compare, inspect, benchmark. Each
//! command lives in `cli/`; this is the process edge.

mod cli;

use clap::Parser;

fn main() {
    // Rust ignores SIGPIPE, so a print to a closed pipe (`precast attributes
    // ... | head`) would panic; with the default action the process ends
    // quietly, as Unix tools do.
    #[cfg(unix)]
    // SAFETY: first thing in main, before any other thread exists; SIG_DFL
    // is a valid disposition for SIGPIPE and no handler is replaced.
    unsafe {
        libc::signal(libc::SIGPIPE, libc::SIG_DFL);
    }
    if let Err(e) = cli::run(cli::Cli::parse()) {
        eprintln!("error: {e:#}");
        std::process::exit(1);
    }
}
