//! A results folder replaced as a whole: the files of a run are written into a fresh folder
//! beside the target, which then takes the target's place in one atomic exchange
//! (`renameat2(RENAME_EXCHANGE)`). A run killed at any moment leaves the old results or the
//! new ones, never a mixture, and never files of another run (a `--strategy basic` run into
//! a folder of a `both` run keeps no stale plp.csv). Folders inside (`results/study` of
//! `derating study`) are carried over.

use std::ffi::CString;
use std::path::{Path, PathBuf};

use anyhow::{bail, Context, Result};

/// Whether a file name is one a lap study writes (so a folder of only these may be replaced).
fn is_result_file(name: &str) -> bool {
    let strategies = ["basic", "plp", "none"];
    let kinds = [".csv", "_velocity.png", "_overview.png", "_operating_points.png"];
    name == "summary.json" || strategies.iter().any(|s| kinds.iter().any(|k| name == format!("{s}{k}")))
}

pub struct ResultsFolder {
    staging: Option<tempfile::TempDir>,
    out: PathBuf,
}

impl ResultsFolder {
    /// Prepares a run's results for `out`; refuses an `out` that holds anything a lap study
    /// does not write (it would be replaced).
    pub fn new(out: &Path) -> Result<Self> {
        if out.exists() {
            let entries = std::fs::read_dir(out).with_context(|| format!("{} is no folder", out.display()))?;
            for entry in entries {
                let entry = entry?;
                let name = entry.file_name().to_string_lossy().into_owned();
                // Folders (results/study of `derating study`, say) are carried over.
                if !entry.file_type()?.is_dir() && !is_result_file(&name) {
                    bail!("{} holds `{name}`, which is no result of a lap study: the folder is replaced as a whole, so give an empty or a results folder", out.display());
                }
            }
        }
        let parent = out.parent().filter(|p| !p.as_os_str().is_empty()).unwrap_or(Path::new("."));
        std::fs::create_dir_all(parent).with_context(|| format!("cannot create {}", parent.display()))?;
        let staging = tempfile::Builder::new()
            .prefix(&derating::scratch::prefix(".derating-results"))
            .tempdir_in(parent)
            .with_context(|| format!("cannot create a folder in {}", parent.display()))?;
        Ok(Self { staging: Some(staging), out: out.to_path_buf() })
    }

    /// Where the run writes its files.
    pub fn path(&self) -> &Path {
        self.staging.as_ref().map_or(self.out.as_path(), |s| s.path())
    }

    /// Puts the new results in place of the old ones, atomically.
    pub fn commit(mut self) -> Result<()> {
        let staging = self.staging.take().expect("committed once").keep();
        if !self.out.exists() {
            return std::fs::rename(&staging, &self.out).with_context(|| format!("cannot move the results to {}", self.out.display()));
        }
        // Other commands' folders inside move into the new results first (a kill in this
        // instant leaves them in the hidden staging folder beside, never deletes them).
        for entry in std::fs::read_dir(&self.out).with_context(|| format!("cannot read {}", self.out.display()))? {
            let entry = entry?;
            if entry.file_type()?.is_dir() {
                std::fs::rename(entry.path(), staging.join(entry.file_name()))
                    .with_context(|| format!("cannot carry {} over", entry.path().display()))?;
            }
        }
        let c = |p: &Path| CString::new(p.as_os_str().as_encoded_bytes()).context("a path with a NUL byte");
        let (from, to) = (c(&staging)?, c(&self.out)?);
        // SAFETY: two NUL-terminated paths that live across the call; AT_FDCWD resolves them
        // as given. The kernel swaps the two names atomically or changes nothing.
        let done = unsafe { libc::renameat2(libc::AT_FDCWD, from.as_ptr(), libc::AT_FDCWD, to.as_ptr(), libc::RENAME_EXCHANGE) };
        if done != 0 {
            let error = std::io::Error::last_os_error();
            let _ = std::fs::remove_dir_all(&staging);
            return Err(error).with_context(|| format!("cannot replace {}", self.out.display()));
        }
        // The staging name now holds the old results.
        std::fs::remove_dir_all(&staging).with_context(|| format!("cannot remove the old results in {}", staging.display()))
    }
}
