//! One writer per output folder: [`FolderLock`] holds an advisory lock on
//! `DIR/.pericell.lock` while a run, sweep, study or calibration writes
//! into `DIR`, so a second process writing the same folder is refused
//! (naming the first) instead of interleaving its files. The lock is the
//! operating system's (`flock`): it is released when the process ends,
//! however it ends, so a crash leaves no stale lock. Within one process the
//! lock is reentrant (a calibration's sweeps lock their own folders below
//! it; a study locks the folder its sweep also locks).

use crate::error::IoError;
use std::collections::HashMap;
use std::fs::{File, OpenOptions, TryLockError};
use std::io::{Read, Seek, Write};
use std::path::{Path, PathBuf};
use std::sync::{Mutex, OnceLock};

/// The lock file's name inside a locked folder.
pub const LOCK_FILE: &str = ".pericell.lock";

/// Folders this process holds, by canonical path: the lock file and how
/// many holders share it.
type Held = Mutex<HashMap<PathBuf, (File, usize)>>;

fn held() -> &'static Held {
    static HELD: OnceLock<Held> = OnceLock::new();
    HELD.get_or_init(|| Mutex::new(HashMap::new()))
}

/// A held folder lock; dropping it releases the lock (the last holder in
/// this process).
#[derive(Debug)]
pub struct FolderLock {
    key: PathBuf,
}

impl FolderLock {
    /// Creates `dir` if needed and locks it for `what` (e.g. `pericell run`),
    /// or fails naming the process that holds it.
    pub fn acquire(dir: &Path, what: &str) -> Result<Self, IoError> {
        std::fs::create_dir_all(dir).map_err(IoError::file("create folder", dir))?;
        let key = dir
            .canonicalize()
            .map_err(IoError::file("open folder", dir))?;
        let mut map = held().lock().expect("no panics while locked");
        if let Some(entry) = map.get_mut(&key) {
            entry.1 += 1;
            return Ok(Self { key });
        }
        let path = key.join(LOCK_FILE);
        let mut file = OpenOptions::new()
            .read(true)
            .write(true)
            .create(true)
            .truncate(false)
            .open(&path)
            .map_err(IoError::file("create", &path))?;
        match file.try_lock() {
            Ok(()) => {}
            Err(TryLockError::WouldBlock) => {
                let mut holder = String::new();
                let _ = file.read_to_string(&mut holder);
                return Err(IoError::Locked {
                    dir: dir.to_path_buf(),
                    holder: holder.trim().to_string(),
                });
            }
            Err(TryLockError::Error(e)) => return Err(IoError::file("lock", &path)(e)),
        }
        let note = format!("process {} ({what})\n", std::process::id());
        let _ = file.set_len(0).and_then(|_| {
            file.rewind()?;
            file.write_all(note.as_bytes())
        });
        map.insert(key.clone(), (file, 1));
        Ok(Self { key })
    }
}

impl Drop for FolderLock {
    fn drop(&mut self) {
        let mut map = held().lock().expect("no panics while locked");
        if let Some(entry) = map.get_mut(&self.key) {
            entry.1 -= 1;
            if entry.1 == 0 {
                // Closing the file releases the lock.
                map.remove(&self.key);
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_folder_is_reentrant_here_and_refused_to_others() {
        let dir = std::env::temp_dir().join(format!("pericell-lock-{}", std::process::id()));
        let a = FolderLock::acquire(&dir, "test").unwrap();
        let b = FolderLock::acquire(&dir, "test again").unwrap();
        drop(a);
        // Another open file description conflicts even in this process.
        let other = File::open(dir.join(LOCK_FILE)).unwrap();
        assert!(matches!(other.try_lock(), Err(TryLockError::WouldBlock)));
        drop(b);
        assert!(other.try_lock().is_ok());
        let _ = std::fs::remove_dir_all(&dir);
    }
}
