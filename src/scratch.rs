//! Temporary folders named after the process that made them (`derating-fmu-<pid>-…`), so that
//! a later run can remove the ones a process killed with SIGKILL left behind: no handler runs
//! then, and nothing else would ever delete them.

use std::path::Path;

/// The prefix of a temporary folder of `kind` made by this process.
pub fn prefix(kind: &str) -> String {
    format!("{kind}-{}-", std::process::id())
}

/// Whether a process of this PID is alive (or cannot be told: then it is taken as alive).
fn alive(pid: i32) -> bool {
    // SAFETY: kill(2) with signal 0 sends nothing; it only checks that the process exists.
    let result = unsafe { libc::kill(pid, 0) };
    result == 0 || std::io::Error::last_os_error().raw_os_error() != Some(libc::ESRCH)
}

/// Removes the folders of `kinds` in `dir` whose process no longer runs; returns how many.
/// A PID reused by a live process keeps its folder (removed once that process is gone too).
pub fn sweep(dir: &Path, kinds: &[&str]) -> usize {
    let Ok(entries) = std::fs::read_dir(dir) else { return 0 };
    let mut removed = 0;
    for entry in entries.flatten() {
        let name = entry.file_name().to_string_lossy().into_owned();
        let Some(rest) = kinds.iter().find_map(|kind| name.strip_prefix(kind).and_then(|r| r.strip_prefix('-'))) else { continue };
        let Some(pid) = rest.split('-').next().and_then(|p| p.parse::<i32>().ok()).filter(|&p| p > 0) else { continue };
        let is_dir = entry.file_type().is_ok_and(|t| t.is_dir());
        if is_dir && pid != std::process::id() as i32 && !alive(pid) && std::fs::remove_dir_all(entry.path()).is_ok() {
            removed += 1;
        }
    }
    removed
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn folders_of_dead_processes_go_the_others_stay() {
        let dir = tempfile::tempdir().unwrap();
        let mut child = std::process::Command::new("true").spawn().unwrap();
        let dead = child.id();
        child.wait().unwrap();
        for name in [format!("derating-fmu-{dead}-a"), prefix("derating-fmu") + "b", "derating-fmu-x-c".into(), format!("other-{dead}-d")] {
            std::fs::create_dir_all(dir.path().join(&name).join("inside")).unwrap();
        }
        assert_eq!(sweep(dir.path(), &["derating-fmu"]), 1);
        let mut left: Vec<String> =
            std::fs::read_dir(dir.path()).unwrap().map(|e| e.unwrap().file_name().to_string_lossy().into_owned()).collect();
        left.sort();
        assert_eq!(left, [prefix("derating-fmu") + "b", "derating-fmu-x-c".into(), format!("other-{dead}-d")]);
    }
}
