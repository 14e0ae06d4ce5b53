//! Reading the files a user hands simrig (scenarios, URDFs, meshes, part and model files,
//! reports): regular files only, and never more than a size cap per kind of file, so that a FIFO
//! does not hang a run and `/dev/zero` or a runaway export does not eat the machine's memory.

use std::fs::File;
use std::io::Read;
use std::path::Path;

/// Size caps per kind of file (bytes). Far above any sane file of that kind; small enough that
/// reading one cannot exhaust a CI machine.
pub mod cap {
    /// A scenario, `part.yaml` or any other small YAML / JSON settings file.
    pub const SETTINGS: u64 = 4 << 20;
    /// A URDF (xacro-expanded descriptions of large robots are a few MB).
    pub const URDF: u64 = 32 << 20;
    /// A mesh file (STL, OBJ, DAE, PLY).
    pub const MESH: u64 = 512 << 20;
    /// A dataset file (an image, a mask, a pose, `camera.txt`).
    pub const DATA: u64 = 512 << 20;
    /// A report, a skill or a model's JSON.
    pub const REPORT: u64 = 256 << 20;
    /// A demonstration recording.
    pub const RECORDING: u64 = 2 << 30;
    /// Network weights.
    pub const WEIGHTS: u64 = 1 << 30;
}

/// Reads a whole user file, refusing anything that is not a regular file (a FIFO, a device, a
/// folder) and anything larger than `cap` bytes, with an error that says which.
pub fn read_bounded(path: &Path, cap: u64) -> std::io::Result<Vec<u8>> {
    let meta = std::fs::metadata(path)?;
    if !meta.is_file() {
        let what = if meta.is_dir() {
            "a folder"
        } else {
            "not a regular file (a FIFO, socket or device)"
        };
        return Err(std::io::Error::new(
            std::io::ErrorKind::InvalidInput,
            format!("{what}: expected a regular file"),
        ));
    }
    if meta.len() > cap {
        return Err(too_large(cap));
    }
    let file = File::open(path)?;
    let mut bytes = Vec::with_capacity(meta.len() as usize);
    // `take` keeps the cap even if the file grows while it is read.
    file.take(cap + 1).read_to_end(&mut bytes)?;
    if bytes.len() as u64 > cap {
        return Err(too_large(cap));
    }
    Ok(bytes)
}

/// [`read_bounded`] for text: the bytes must be UTF-8.
pub fn read_text_bounded(path: &Path, cap: u64) -> std::io::Result<String> {
    let bytes = read_bounded(path, cap)?;
    String::from_utf8(bytes).map_err(|e| {
        std::io::Error::new(
            std::io::ErrorKind::InvalidData,
            format!(
                "not UTF-8 text (invalid byte at offset {}): is it a binary file?",
                e.utf8_error().valid_up_to()
            ),
        )
    })
}

fn too_large(cap: u64) -> std::io::Error {
    std::io::Error::new(
        std::io::ErrorKind::InvalidInput,
        format!(
            "larger than {} MiB: expected a smaller file of this kind",
            cap >> 20
        ),
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn devices_folders_and_oversized_files_are_refused() -> std::io::Result<()> {
        let dir = tempfile::tempdir()?;
        assert!(read_bounded(dir.path(), cap::SETTINGS).is_err());
        if Path::new("/dev/zero").exists() {
            let e = read_bounded(Path::new("/dev/zero"), cap::SETTINGS).unwrap_err();
            assert!(e.to_string().contains("regular file"), "{e}");
        }
        let big = dir.path().join("big.yaml");
        std::fs::write(&big, vec![b'a'; 2048])?;
        assert!(
            read_bounded(&big, 1024)
                .unwrap_err()
                .to_string()
                .contains("larger")
        );
        assert_eq!(read_bounded(&big, 4096)?.len(), 2048);
        Ok(())
    }
}
