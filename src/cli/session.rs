//! What every command shares: stdout that reports its errors, progress bars, the FMU log,
//! and Ctrl-C.
//!
//! Ctrl-C, SIGTERM and SIGHUP ask the run to stop where it can: the master between two
//! steps (its error says when), the in-process runs at their next progress report (the
//! progress callback returns `ControlFlow::Break`, the run ends as cancelled and the command
//! returns `Cancelled`). `cli::main` turns either into exit code 130. Every owner's destructor
//! runs on the way out, so temporary folders (unpacked FMUs, FMUs exported on the fly, a
//! results folder being written) are removed and the old results stay. A second signal quits
//! at once.

use std::io::{IsTerminal, Write};
use std::ops::ControlFlow;
use std::path::Path;
use std::sync::{Arc, Mutex};

use anyhow::{Context, Result};
use derating::importer::LogTarget;
use derating::master::Interrupt;
use indicatif::{MultiProgress, ProgressBar, ProgressStyle};

/// The error of an in-process run the user stopped (its progress callback said Break).
#[derive(Debug)]
pub struct Cancelled;

impl std::fmt::Display for Cancelled {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str("interrupted")
    }
}

impl std::error::Error for Cancelled {}

/// `Err(Cancelled)` for a run its progress callback stopped.
pub fn unless_cancelled(cancelled: bool) -> Result<()> {
    if cancelled {
        return Err(Cancelled.into());
    }
    Ok(())
}

/// Exit code of a run stopped by a signal (128 + SIGINT, as shells report it).
pub const INTERRUPTED_EXIT_CODE: u8 = 130;

pub struct Session {
    pub interrupt: Interrupt,
}

impl Session {
    /// Installs the signal handler; without it (another handler was installed first) the
    /// signals keep their default, which ends the process.
    pub fn start() -> Self {
        let interrupt = Interrupt::default();
        let raised = interrupt.clone();
        let installed = ctrlc::set_handler(move || {
            if raised.is_raised() {
                std::process::exit(INTERRUPTED_EXIT_CODE.into());
            }
            raised.raise();
            let _ = writeln!(std::io::stderr(), "interrupted: stopping and cleaning up (again to quit at once)");
        });
        if let Err(e) = installed {
            let _ = writeln!(std::io::stderr(), "warning: no Ctrl-C handler ({e}); a signal ends the run without cleaning up");
        }
        // What runs killed with SIGKILL left (they could not clean up): unpacked and exported
        // FMUs, unpacked SSPs of processes that are gone.
        derating::scratch::sweep(&std::env::temp_dir(), &["derating-fmu", "derating-fmus", "derating-ssp"]);
        Self { interrupt }
    }

    /// A progress bar (hidden for `--json` or when stderr is no terminal) whose every update
    /// is also where an interrupted run stops.
    pub fn bar(&self, hidden: bool, label: &str) -> Bar {
        self.bar_in(None, hidden, label)
    }

    /// A bar of its own, or one line of `group` (bars of runs that go on side by side).
    pub fn bar_in(&self, group: Option<&MultiProgress>, hidden: bool, label: &str) -> Bar {
        let bar = if hidden || !std::io::stderr().is_terminal() {
            ProgressBar::hidden()
        } else {
            let bar = ProgressBar::new(1000);
            let bar = match group {
                Some(group) => group.add(bar),
                None => bar,
            };
            bar.set_style(
                ProgressStyle::with_template("{msg:>12} [{bar:40}] {percent:>3}% {elapsed}").expect("valid template").progress_chars("=> "),
            );
            bar.set_message(label.to_string());
            bar
        };
        Bar { bar, interrupt: self.interrupt.clone() }
    }
}

pub struct Bar {
    bar: ProgressBar,
    interrupt: Interrupt,
}

impl Bar {
    pub fn set_length(&self, length: u64) {
        self.bar.set_length(length);
    }

    /// Shows `position`, whatever the user asked (for work that stops on its own).
    pub fn show_position(&self, position: u64) {
        self.bar.set_position(position);
    }

    /// Shows `position` and says whether to go on: Break once the user asked the run to stop.
    pub fn set_position(&self, position: u64) -> ControlFlow<()> {
        if self.interrupt.is_raised() {
            return ControlFlow::Break(());
        }
        self.bar.set_position(position);
        ControlFlow::Continue(())
    }

    /// `set_position` on a bar of 1000 steps.
    pub fn set_fraction(&self, fraction: f64) -> ControlFlow<()> {
        self.set_position((fraction * 1000.0) as u64)
    }

    pub fn finish_and_clear(&self) {
        self.bar.finish_and_clear();
    }
}

/// Writes to stdout; a reader that went away (`| head`) is no error, a full disk is.
pub fn emit(text: &str) -> Result<()> {
    match std::io::stdout().lock().write_all(text.as_bytes()) {
        Err(e) if e.kind() == std::io::ErrorKind::BrokenPipe => Ok(()),
        other => other.context("cannot write to stdout"),
    }
}

/// `println!` through `emit`: an error instead of a panic when stdout cannot be written.
macro_rules! say {
    ($($arg:tt)*) => {
        $crate::cli::session::emit(&format!("{}\n", format_args!($($arg)*)))
    };
}
pub(crate) use say;

/// `eprintln!` that cannot panic: a message to stderr, lost (rather than aborting the run)
/// if stderr itself cannot be written.
macro_rules! tell {
    ($($arg:tt)*) => {{
        use std::io::Write as _;
        let _ = writeln!(std::io::stderr(), $($arg)*);
    }};
}
pub(crate) use tell;

/// Where FMU log messages go: a file, or stderr.
pub fn log_target(path: Option<&Path>) -> Result<LogTarget> {
    Ok(match path {
        Some(p) => {
            LogTarget::File(Arc::new(Mutex::new(std::fs::File::create(p).with_context(|| format!("cannot create {}", p.display()))?)))
        }
        None => LogTarget::Stderr,
    })
}
