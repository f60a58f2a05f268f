//! Reading the text files a user names (parameter sets, tracks, system files): regular files
//! only, up to a size, so `/dev/zero`, a FIFO or a folder is refused at once instead of
//! filling the memory or blocking for ever.

use std::io::Read;
use std::path::Path;

/// The largest text file read \[bytes\]: a TUMFTM track of 10^6 points is about 40 MB.
pub const MAX_TEXT_FILE_BYTES: u64 = 64 << 20;

/// The file's text, or why not (not a regular file, too large, unreadable, not UTF-8).
pub fn read_text(path: &Path) -> Result<String, String> {
    let meta = std::fs::metadata(path).map_err(|e| e.to_string())?;
    if !meta.is_file() {
        return Err("is not a regular file (a device, a FIFO or a folder is not read)".into());
    }
    if meta.len() > MAX_TEXT_FILE_BYTES {
        return Err(format!("is {} bytes, more than the {MAX_TEXT_FILE_BYTES} a text file may have", meta.len()));
    }
    let mut text = String::new();
    // The size was checked; `take` also bounds a file that grows while it is read.
    std::fs::File::open(path).and_then(|f| f.take(MAX_TEXT_FILE_BYTES + 1).read_to_string(&mut text)).map_err(|e| e.to_string())?;
    if text.len() as u64 > MAX_TEXT_FILE_BYTES {
        return Err(format!("grew past the {MAX_TEXT_FILE_BYTES} bytes a text file may have"));
    }
    Ok(text)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn devices_folders_and_fifos_are_refused_at_once() {
        assert!(read_text(Path::new("/dev/zero")).unwrap_err().contains("not a regular file"));
        assert!(read_text(Path::new("/tmp")).unwrap_err().contains("not a regular file"));
        let dir = tempfile::tempdir().unwrap();
        let fifo = dir.path().join("fifo");
        let made = std::process::Command::new("mkfifo").arg(&fifo).status().is_ok_and(|s| s.success());
        if made {
            assert!(read_text(&fifo).unwrap_err().contains("not a regular file"));
        }
        let file = dir.path().join("p.toml");
        std::fs::write(&file, "a = 1\n").unwrap();
        assert_eq!(read_text(&file).unwrap(), "a = 1\n");
    }
}
