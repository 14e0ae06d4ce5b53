//! Write-then-rename output files: a reader never sees a half-written artefact.

use std::fs::File;
use std::io::{BufWriter, Write};
use std::path::{Path, PathBuf};

/// A temporary name beside `dest` that no other writer uses: `.<name>.<pid>-<random>.partial`.
/// The pid alone is not enough: two hosts (Kubernetes pods on one volume) may share a pid.
pub fn unique_partial(dest: &Path) -> PathBuf {
    use std::hash::{BuildHasher, Hasher};
    static COUNTER: std::sync::atomic::AtomicU64 = std::sync::atomic::AtomicU64::new(0);
    let mut h = std::collections::hash_map::RandomState::new().build_hasher();
    h.write_u64(COUNTER.fetch_add(1, std::sync::atomic::Ordering::Relaxed));
    let dir = dest
        .parent()
        .filter(|d| !d.as_os_str().is_empty())
        .unwrap_or(Path::new("."));
    let name = dest
        .file_name()
        .and_then(|n| n.to_str())
        .unwrap_or("output");
    dir.join(format!(
        ".{name}.{}-{:016x}.partial",
        std::process::id(),
        h.finish()
    ))
}

/// Moves a completed folder `partial` to `dest`, replacing what was there: the old folder is
/// renamed aside first and removed only after the new one is in place, so `dest` is always a
/// complete folder (old or new), also when two processes finish at once (the last one wins).
pub fn replace_dir(partial: &Path, dest: &Path) -> std::io::Result<()> {
    let mut aside = Vec::new();
    let mut result = Err(std::io::Error::other("another process keeps replacing it"));
    for _ in 0..16 {
        if dest.exists() {
            let old = unique_partial(dest).with_extension("old");
            match std::fs::rename(dest, &old) {
                Ok(()) => aside.push(old),
                Err(e) if e.kind() == std::io::ErrorKind::NotFound => {}
                Err(e) => return Err(e),
            }
        }
        match std::fs::rename(partial, dest) {
            Ok(()) => {
                result = Ok(());
                break;
            }
            // Another process put its folder there between the two renames: move it aside too.
            Err(_) if dest.exists() => continue,
            Err(e) => {
                result = Err(e);
                break;
            }
        }
    }
    for old in aside {
        let _ = std::fs::remove_dir_all(old);
    }
    result
}

/// An exclusive advisory lock (`flock`) on a lock file, held until dropped. Processes that build
/// the same artefact, or write the same run folder, take it in turn: the second waits and then
/// finds the first one's complete output.
pub struct DirLock {
    _file: File,
}

impl DirLock {
    /// Locks `path` (created if missing), waiting for another holder; says so when it waits.
    pub fn acquire(path: &Path, what: &str) -> std::io::Result<Self> {
        if let Some(dir) = path.parent().filter(|d| !d.as_os_str().is_empty()) {
            std::fs::create_dir_all(dir)?;
        }
        let file = std::fs::OpenOptions::new()
            .create(true)
            .truncate(false)
            .write(true)
            .open(path)?;
        match file.try_lock() {
            Ok(()) => {}
            Err(std::fs::TryLockError::WouldBlock) => {
                tracing::info!(
                    "{}: another simrig is building {what}; waiting for it",
                    path.display()
                );
                file.lock()?;
            }
            Err(std::fs::TryLockError::Error(e)) => return Err(e),
        }
        Ok(Self { _file: file })
    }
}

/// A file written under a unique partial name beside its destination and renamed on [`commit`].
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
        let tmp = unique_partial(dest);
        let file = std::fs::OpenOptions::new()
            .write(true)
            .create_new(true)
            .open(&tmp)?;
        Ok(Self {
            dest: dest.to_path_buf(),
            tmp,
            writer: Some(BufWriter::new(file)),
        })
    }

    /// The partial file's path (unique per writer).
    pub fn partial_path(&self) -> &Path {
        &self.tmp
    }

    /// The destination.
    pub fn dest(&self) -> &Path {
        &self.dest
    }

    /// Flushes, syncs and renames into place.
    /// On failure (a full disk) the partial file is removed: nothing half-written remains.
    pub fn commit(mut self) -> std::io::Result<PathBuf> {
        let done = match self.writer.take() {
            Some(mut w) => w
                .flush()
                .and_then(|()| w.get_ref().sync_all())
                .and_then(|()| std::fs::rename(&self.tmp, &self.dest)),
            None => Err(std::io::Error::other("file already committed")),
        };
        match done {
            Ok(()) => Ok(self.dest.clone()),
            Err(e) => {
                let _ = std::fs::remove_file(&self.tmp);
                Err(e)
            }
        }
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

    #[test]
    fn concurrent_writers_never_share_a_partial_file() -> std::io::Result<()> {
        let dir = tempfile::tempdir()?;
        let dest = dir.path().join("report.json");
        let mut a = AtomicFile::create(&dest)?;
        let mut b = AtomicFile::create(&dest)?;
        assert_ne!(a.partial_path(), b.partial_path());
        a.write_all(&[b'a'; 10_000])?;
        b.write_all(&[b'b'; 20_000])?;
        b.commit()?;
        assert_eq!(std::fs::read(&dest)?, vec![b'b'; 20_000]);
        a.commit()?;
        assert_eq!(std::fs::read(&dest)?, vec![b'a'; 10_000]);
        assert_eq!(std::fs::read_dir(dir.path())?.count(), 1);
        Ok(())
    }

    #[test]
    fn a_second_lock_waits_for_the_first() -> std::io::Result<()> {
        let dir = tempfile::tempdir()?;
        let path = dir.path().join(".lock");
        let first = DirLock::acquire(&path, "a test")?;
        let (tx, rx) = std::sync::mpsc::channel();
        let p = path.clone();
        let waiter = std::thread::spawn(move || {
            let _second = DirLock::acquire(&p, "a test");
            let _ = tx.send(());
        });
        assert!(
            rx.recv_timeout(std::time::Duration::from_millis(300))
                .is_err()
        );
        drop(first);
        assert!(rx.recv_timeout(std::time::Duration::from_secs(10)).is_ok());
        let _ = waiter.join();
        Ok(())
    }
}
