//! The `precast` command line: render, compare, inspect, benchmark. Each
//! command lives in `cli/`; this is the process edge, and the one place
//! that decides the exit status: 0 on success (and for `--help`,
//! `--version`); 2 for a command line clap refuses (an unknown flag or
//! command, a missing argument, a value of the wrong type, a flag without
//! the one it needs), printed by clap with the usage; 1 for everything a
//! command refuses or fails at (a missing or malformed file, an option
//! value out of range, a device or render error, a failed check such as
//! `rms --min-share`), printed as one `error: ...` line.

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
    // On a usage error `parse` prints clap's message and exits 2.
    let args = cli::Cli::parse();
    if let Err(e) = cli::run(args) {
        eprintln!("error: {e:#}");
        std::process::exit(1);
    }
}
