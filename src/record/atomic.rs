//! Write-then-rename output files: a reader never sees a half-written artefact.

use std::fs::File;
use std::io::{BufWriter, Write};
use std::path::{Path, PathBuf};

/// A file written under `.<name>.partial` beside its destination and renamed on [`commit`].
/// Dropped without commit (an error, a panic, Ctrl-C), it removes the partial file.
///
/// [`commit`]: AtomicFile::commit
pub struct AtomicFile {
    dest: PathBuf,
    tmp: PathBuf,
    writer: Option<BufWriter<File>>,
}

impl AtomicFile {
    /// Creates the partial file (and the destination's folder).
    pub fn create(dest: &Path) -> std::io::Result<Self> {
        let dir = dest
            .parent()
            .filter(|d| !d.as_os_str().is_empty())
            .unwrap_or(Path::new("."));
        std::fs::create_dir_all(dir)?;
        let name = dest
            .file_name()
            .and_then(|n| n.to_str())
            .unwrap_or("output");
        let tmp = dir.join(format!(".{name}.partial"));
        let file = File::create(&tmp)?;
        Ok(Self {
            dest: dest.to_path_buf(),
            tmp,
            writer: Some(BufWriter::new(file)),
        })
    }

    /// The partial file's path (for writers that need a path, such as rerun's).
    pub fn partial_path(&self) -> &Path {
        &self.tmp
    }

    /// The destination.
    pub fn dest(&self) -> &Path {
        &self.dest
    }

    /// Flushes, syncs and renames into place.
    pub fn commit(mut self) -> std::io::Result<PathBuf> {
        if let Some(mut w) = self.writer.take() {
            w.flush()?;
            w.get_ref().sync_all()?;
        }
        std::fs::rename(&self.tmp, &self.dest)?;
        Ok(self.dest.clone())
    }

    /// Writes the whole content and commits.
    pub fn write_all(dest: &Path, bytes: &[u8]) -> std::io::Result<PathBuf> {
        let mut f = Self::create(dest)?;
        f.write_all(bytes)?;
        f.commit()
    }
}

impl Write for AtomicFile {
    fn write(&mut self, buf: &[u8]) -> std::io::Result<usize> {
        match &mut self.writer {
            Some(w) => w.write(buf),
            None => Err(std::io::Error::other("file already committed")),
        }
    }
    fn flush(&mut self) -> std::io::Result<()> {
        match &mut self.writer {
            Some(w) => w.flush(),
            None => Ok(()),
        }
    }
}

impl std::io::Seek for AtomicFile {
    fn seek(&mut self, pos: std::io::SeekFrom) -> std::io::Result<u64> {
        match &mut self.writer {
            Some(w) => w.seek(pos),
            None => Err(std::io::Error::other("file already committed")),
        }
    }
}

impl Drop for AtomicFile {
    fn drop(&mut self) {
        if self.writer.take().is_some() {
            let _ = std::fs::remove_file(&self.tmp);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn uncommitted_file_leaves_nothing() -> std::io::Result<()> {
        let dir = tempfile::tempdir()?;
        let dest = dir.path().join("out.bin");
        {
            let mut f = AtomicFile::create(&dest)?;
            f.write_all(b"half")?;
        }
        assert!(!dest.exists());
        assert_eq!(std::fs::read_dir(dir.path())?.count(), 0);
        AtomicFile::write_all(&dest, b"whole")?;
        assert_eq!(std::fs::read(&dest)?, b"whole");
        Ok(())
    }
}
