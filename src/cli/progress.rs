//! Progress on stderr for the commands that can run past a few seconds
//! (batch, bench, experiment, a CPU render): one bar style for all of them,
//! and the notes printed beside a bar.
//!
//! Bars draw to indicatif's `ProgressDrawTarget::stderr()`, which draws
//! nothing when stderr is not a terminal, so pipes, logs and tests see no
//! bar; `--quiet` hides bars and notes everywhere. Stdout is never touched
//! here except through [`Bar::println`], which prints the same line with
//! the bar lifted off the terminal for it.

use std::sync::atomic::{AtomicBool, Ordering};

use indicatif::{ProgressBar, ProgressDrawTarget, ProgressStyle};

/// Set once from the global `--quiet` flag, before any command runs.
static QUIET: AtomicBool = AtomicBool::new(false);

/// Hides every bar and note of this process (`--quiet`).
pub fn set_quiet(quiet: bool) {
    QUIET.store(quiet, Ordering::Relaxed);
}

fn quiet() -> bool {
    QUIET.load(Ordering::Relaxed)
}

/// A bar of `len` steps counted in `unit` ("jobs", "renders", "rows").
pub struct Bar(ProgressBar);

impl Bar {
    pub fn new(len: u64, unit: &str) -> Bar {
        let target = if quiet() {
            ProgressDrawTarget::hidden()
        } else {
            ProgressDrawTarget::stderr()
        };
        let bar = ProgressBar::with_draw_target(Some(len), target);
        let template = format!(
            "{{msg}} [{{bar:30}}] {{pos}}/{{len}} {unit} ({{elapsed}} elapsed, ~{{eta}} left)"
        );
        bar.set_style(
            ProgressStyle::with_template(&template)
                .unwrap_or_else(|_| ProgressStyle::default_bar())
                .progress_chars("=> "),
        );
        Bar(bar)
    }

    /// The indicatif bar, for library calls that advance it themselves.
    pub fn inner(&self) -> &ProgressBar {
        &self.0
    }

    /// What the next steps are doing.
    pub fn set_message(&self, msg: impl Into<String>) {
        self.0.set_message(msg.into());
    }

    /// One step done.
    pub fn inc(&self) {
        self.0.inc(1);
    }

    /// A line on stdout, exactly as `println!` prints it.
    pub fn println(&self, line: impl std::fmt::Display) {
        self.0.suspend(|| println!("{line}"));
    }

    /// A progress note on stderr (nothing with `--quiet`).
    pub fn note(&self, line: impl std::fmt::Display) {
        if !quiet() {
            self.0.suspend(|| eprintln!("{line}"));
        }
    }
}

impl Drop for Bar {
    /// A finished or abandoned bar leaves no trace on the terminal.
    fn drop(&mut self) {
        self.0.finish_and_clear();
    }
}
