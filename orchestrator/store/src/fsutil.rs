//! File helpers: atomic writes (temporary file, fsync, rename, fsync of the folder), and setting
//! a damaged file aside without losing it.

use crate::{Result, StoreError};
use std::io::Write;
use std::path::{Path, PathBuf};

fn io(path: &Path) -> impl FnOnce(std::io::Error) -> StoreError + '_ {
    move |source| StoreError::Io { path: path.to_path_buf(), source }
}

/// `create_dir_all` with the path in the error.
pub fn create_dir_all(path: &Path) -> Result<()> {
    std::fs::create_dir_all(path).map_err(io(path))
}

/// Write `bytes` to `path` so that readers see either the old or the new content, never a part.
pub fn write_atomic(path: &Path, bytes: &[u8]) -> Result<()> {
    let dir = path.parent().unwrap_or(Path::new("."));
    create_dir_all(dir)?;
    let name = path.file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_default();
    let tmp = dir.join(format!(".{name}.tmp-{}", std::process::id()));
    let result = (|| {
        let mut f = std::fs::File::create(&tmp).map_err(io(&tmp))?;
        f.write_all(bytes).map_err(io(&tmp))?;
        f.sync_all().map_err(io(&tmp))?;
        std::fs::rename(&tmp, path).map_err(io(path))?;
        sync_dir(dir);
        Ok(())
    })();
    if result.is_err() {
        let _ = std::fs::remove_file(&tmp);
    }
    result
}

/// Rename `path` to `path.<tag>` (`path.<tag>-2`, ... if that is taken) so that nothing reads it
/// any more while it is kept for inspection; returns the new path.
pub fn set_aside(path: &Path, tag: &str) -> Result<PathBuf> {
    let name = path.file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_default();
    let dir = path.parent().unwrap_or(Path::new("."));
    let target = (1..)
        .map(|n| dir.join(if n == 1 { format!("{name}.{tag}") } else { format!("{name}.{tag}-{n}") }))
        .find(|p| !p.exists())
        .unwrap_or_else(|| dir.join(format!("{name}.{tag}")));
    std::fs::rename(path, &target).map_err(io(path))?;
    sync_dir(dir);
    Ok(target)
}

/// `rename` with the path in the error, made durable.
pub fn rename(from: &Path, to: &Path) -> Result<()> {
    std::fs::rename(from, to).map_err(io(from))?;
    sync_dir(to.parent().unwrap_or(Path::new(".")));
    Ok(())
}

/// Can files be created in `dir`? (A probe file is created and removed.)
pub fn writable(dir: &Path) -> bool {
    let probe = dir.join(format!(".write-probe-{}", std::process::id()));
    let ok = std::fs::File::create(&probe).is_ok();
    let _ = std::fs::remove_file(&probe);
    ok
}

/// Is the file system of `dir` out of space? (A probe of 64 KiB written there fails with "no
/// space left"; the probe is removed.)
pub fn no_space_left(dir: &Path) -> bool {
    let probe = dir.join(format!(".space-probe-{}", std::process::id()));
    let written = std::fs::File::create(&probe).and_then(|mut f| {
        f.write_all(&[0u8; 64 * 1024])?;
        f.sync_all()
    });
    let _ = std::fs::remove_file(&probe);
    written.is_err_and(|e| e.kind() == std::io::ErrorKind::StorageFull)
}

/// fsync a folder so that a rename in it is durable (best effort: not every file system can).
fn sync_dir(dir: &Path) {
    if let Ok(d) = std::fs::File::open(dir) {
        let _ = d.sync_all();
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn replaces_whole_files_and_leaves_no_temporaries() {
        let dir = tempfile::tempdir().expect("tmp");
        let p = dir.path().join("a/b.json");
        write_atomic(&p, b"one").expect("write");
        write_atomic(&p, b"two").expect("write");
        assert_eq!(std::fs::read(&p).expect("read"), b"two");
        let names: Vec<_> =
            std::fs::read_dir(dir.path().join("a")).expect("ls").map(|e| e.expect("entry").file_name()).collect();
        assert_eq!(names.len(), 1);
    }

    #[test]
    fn set_aside_keeps_every_damaged_copy() {
        let dir = tempfile::tempdir().expect("tmp");
        let p = dir.path().join("result.json");
        for text in ["torn 1", "torn 2"] {
            std::fs::write(&p, text).expect("write");
            set_aside(&p, "damaged").expect("set aside");
            assert!(!p.exists());
        }
        assert_eq!(std::fs::read_to_string(dir.path().join("result.json.damaged")).expect("first"), "torn 1");
        assert_eq!(std::fs::read_to_string(dir.path().join("result.json.damaged-2")).expect("second"), "torn 2");
    }

    #[test]
    fn errors_name_the_path() {
        let e = write_atomic(Path::new("/proc/forbidden/x.json"), b"x").unwrap_err();
        assert!(e.to_string().contains("/proc/forbidden"), "{e}");
    }
}
