//! An .fmu (or .ssp) archive opened with every entry checked before anything is read or
//! written.

use std::io::{Read, Write};
use std::path::{Path, PathBuf};

use model_description::ModelDescription;

use super::{fail, Described, ImportErrorKind, Result};

/// Refuses archives that would unpack to more than this (zip bombs).
pub(super) const MAX_UNPACKED_BYTES: u64 = 2 << 30;
const MAX_ENTRIES: usize = 100_000;

/// An opened .fmu whose every entry was checked before anything is read or written: none
/// would escape the unpack folder (absolute paths, `..`, symbolic links) and together they
/// stay under the size limit.
pub(super) struct Archive<'a> {
    path: &'a Path,
    zip: zip::ZipArchive<std::fs::File>,
    /// (index, path inside the FMU, is a folder) of every entry.
    entries: Vec<(usize, PathBuf, bool)>,
    /// What the entries unpack to, as their headers declare (checked again while writing).
    unpacked_bytes: u64,
}

/// An entry's name for messages (zip decodes names, and a name may not decode).
fn entry_name(entry: &zip::read::ZipFile<'_, impl Read>) -> String {
    entry.name().map_or_else(|e| format!("<a name that does not decode: {e}>"), |n| n.into_owned())
}

impl<'a> Archive<'a> {
    pub(super) fn open(path: &'a Path) -> Result<Self> {
        let file = std::fs::File::open(path).or_else(|e| fail(path, ImportErrorKind::Io, format!("cannot open: {e}")))?;
        let mut zip = zip::ZipArchive::new(file).or_else(|e| fail(path, ImportErrorKind::Archive, format!("not a zip archive: {e}")))?;
        if zip.len() > MAX_ENTRIES {
            return fail(path, ImportErrorKind::Archive, format!("{} entries is more than an FMU needs", zip.len()));
        }
        let mut total = 0u64;
        let mut entries = Vec::with_capacity(zip.len());
        for i in 0..zip.len() {
            let entry = zip.by_index_raw(i).or_else(|e| fail(path, ImportErrorKind::Archive, format!("entry {i}: {e}")))?;
            // An absolute name is refused as it stands, not read as a relative one.
            let absolute = entry.name().is_ok_and(|n| n.starts_with(['/', '\\']));
            let Some(relative) = entry.enclosed_name().filter(|_| !absolute) else {
                return fail(
                    path,
                    ImportErrorKind::Archive,
                    format!("entry `{}` would be written outside the FMU's directory", entry_name(&entry)),
                );
            };
            if entry.is_symlink() {
                return fail(path, ImportErrorKind::Archive, format!("entry `{}` is a symbolic link", entry_name(&entry)));
            }
            total = total.saturating_add(entry.size());
            if total > MAX_UNPACKED_BYTES {
                return fail(path, ImportErrorKind::Archive, "unpacks to more than 2 GiB");
            }
            entries.push((i, relative, entry.is_dir()));
        }
        Ok(Self { path, zip, entries, unpacked_bytes: total })
    }

    pub(super) fn unpacked_bytes(&self) -> u64 {
        self.unpacked_bytes
    }

    /// The index of the file entry at `relative`.
    pub(super) fn find(&self, relative: &Path) -> Option<usize> {
        self.entries.iter().find(|(_, r, is_dir)| !is_dir && r == relative).map(|&(i, _, _)| i)
    }

    /// Streams entry `i` into `out`, at most its declared size (+1 to notice a lie), so a
    /// forged header cannot flood the disk or the memory.
    pub(super) fn copy(&mut self, i: usize, out: &mut impl Write) -> Result<()> {
        let mut entry = self.zip.by_index(i).or_else(|e| fail(self.path, ImportErrorKind::Archive, format!("entry {i}: {e}")))?;
        let declared = entry.size();
        let name = entry_name(&entry);
        let copied = std::io::copy(&mut (&mut entry).take(declared + 1), out)
            .or_else(|e| fail(self.path, ImportErrorKind::Archive, format!("{name}: {e}")))?;
        if copied > declared {
            return fail(self.path, ImportErrorKind::Archive, format!("entry `{name}` is larger than its header says"));
        }
        Ok(())
    }

    pub(super) fn read(&mut self, i: usize) -> Result<Vec<u8>> {
        let declared = self.zip.by_index_raw(i).map_or(0, |e| e.size());
        let mut bytes = Vec::with_capacity(declared.min(MAX_UNPACKED_BYTES) as usize);
        self.copy(i, &mut bytes)?;
        Ok(bytes)
    }

    /// Its modelDescription.xml, read and checked; an FMI 3.0 one as the importer's view.
    pub(super) fn model_description(&mut self) -> Result<Described> {
        let path = self.path;
        let Some(i) = self.find(Path::new("modelDescription.xml")) else {
            return fail(path, ImportErrorKind::Archive, "no modelDescription.xml");
        };
        let xml = String::from_utf8(self.read(i)?)
            .or_else(|_| fail(path, ImportErrorKind::ModelDescription, "modelDescription.xml is not UTF-8"))?;
        let version = model_description::fmi_version(&xml).or_else(|e| fail(path, ImportErrorKind::ModelDescription, e.to_string()))?;
        if version.starts_with("3.") {
            let d3 = model_description::fmi3::ModelDescription::from_xml(&xml)
                .or_else(|e| fail(path, ImportErrorKind::ModelDescription, e.to_string()))?;
            let view = super::view::view(d3);
            return Ok(Described { description: view.description, fmi3: Some((view.types, view.unusable)) });
        }
        Ok(Described {
            description: ModelDescription::from_xml(&xml).or_else(|e| fail(path, ImportErrorKind::ModelDescription, e.to_string()))?,
            fmi3: None,
        })
    }

    /// Writes every entry below `into`.
    pub(super) fn unpack(&mut self, into: &Path) -> Result<()> {
        for (i, relative, is_dir) in std::mem::take(&mut self.entries) {
            let target = into.join(&relative);
            let folder = if is_dir { Some(target.as_path()) } else { target.parent() };
            if let Some(folder) = folder {
                std::fs::create_dir_all(folder).or_else(|e| fail(self.path, ImportErrorKind::Io, format!("{}: {e}", folder.display())))?;
            }
            if is_dir {
                continue;
            }
            let mut out =
                std::fs::File::create(&target).or_else(|e| fail(self.path, ImportErrorKind::Io, format!("{}: {e}", target.display())))?;
            self.copy(i, &mut out)?;
            out.flush().or_else(|e| fail(self.path, ImportErrorKind::Io, format!("{}: {e}", target.display())))?;
        }
        Ok(())
    }
}
