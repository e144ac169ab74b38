//! One run at a time in an output folder: an advisory lock (`fs4`, flock on
//! Unix, LockFileEx on Windows) on `OUT/.contextnet3d.lock`, held for the
//! whole run by the CLI and by Python's `prepare` / `collect` alike (both
//! take it here). Two runs into one folder would otherwise replace each
//! other's files and remove each other's temporaries.
//!
//! The lock file says who holds it (pid, host, command), so a second run can
//! name the first. The operating system drops the lock when the holder dies,
//! however it dies, so a killed run never leaves the folder locked.

use std::fs::{self, File, OpenOptions};
use std::io::{Read, Seek, SeekFrom, Write};
use std::path::{Path, PathBuf};

use fs4::fs_std::FileExt;

use crate::error::{Error, Result};

/// The lock file's name inside the output folder.
pub const LOCK_FILE: &str = ".contextnet3d.lock";

/// An output folder this process holds the lock of. Every function that
/// writes into an output folder takes one, so none can run unlocked.
#[derive(Debug)]
pub struct LockedOutput {
    dir: PathBuf,
    file: File,
}

fn this_host() -> String {
    fs::read_to_string("/proc/sys/kernel/hostname")
        .map(|h| h.trim().to_string())
        .ok()
        .filter(|h| !h.is_empty())
        .or_else(|| std::env::var("HOSTNAME").ok())
        .or_else(|| std::env::var("COMPUTERNAME").ok())
        .unwrap_or_else(|| "this machine".into())
}

fn this_command() -> String {
    std::env::args().collect::<Vec<_>>().join(" ").replace('\n', " ")
}

/// What the lock file says about its holder, for a message.
fn holder(file: &mut File) -> String {
    let mut text = String::new();
    let _ = file.seek(SeekFrom::Start(0)).and_then(|_| file.read_to_string(&mut text));
    let field = |key: &str| text.lines().find_map(|l| l.strip_prefix(key).map(str::to_string));
    match (field("pid="), field("host="), field("command=")) {
        (Some(pid), host, command) => {
            let mut who = format!("pid {pid}");
            if let Some(host) = host {
                who.push_str(&format!(" on {host}"));
            }
            if let Some(command) = command {
                who.push_str(&format!(": {command}"));
            }
            who
        }
        _ => "a process that has not yet written its name".into(),
    }
}

impl LockedOutput {
    /// Creates `dir` if needed and takes its lock. When another run holds it:
    /// with `wait`, calls `on_wait` with the holder's description and blocks
    /// until it is free; otherwise fails at once naming the holder.
    pub fn acquire(dir: &Path, wait: bool, on_wait: &mut dyn FnMut(&str)) -> Result<Self> {
        fs::create_dir_all(dir).map_err(|e| Error::io(dir, e))?;
        let path = dir.join(LOCK_FILE);
        let mut file =
            OpenOptions::new().read(true).write(true).create(true).truncate(false).open(&path).map_err(|e| Error::io(&path, e))?;
        let free = FileExt::try_lock_exclusive(&file).map_err(|e| Error::io(&path, e))?;
        if !free {
            let who = holder(&mut file);
            if !wait {
                return Err(Error::io(
                    dir,
                    std::io::Error::new(
                        std::io::ErrorKind::WouldBlock,
                        format!(
                            "another run is writing to this folder ({who}); wait for it to end, \
                             or rerun with --wait-for-lock (Python: wait_for_lock=True) to wait for it"
                        ),
                    ),
                ));
            }
            on_wait(&who);
            FileExt::lock_exclusive(&file).map_err(|e| Error::io(&path, e))?;
        }
        let text = format!("pid={}\nhost={}\ncommand={}\n", std::process::id(), this_host(), this_command());
        (|| {
            file.set_len(0)?;
            file.seek(SeekFrom::Start(0))?;
            file.write_all(text.as_bytes())?;
            file.flush()
        })()
        .map_err(|e| Error::io(&path, e))?;
        Ok(LockedOutput { dir: dir.to_path_buf(), file })
    }

    /// The output folder.
    pub fn dir(&self) -> &Path {
        &self.dir
    }
}

impl Drop for LockedOutput {
    fn drop(&mut self) {
        // Clear the holder's name first, so that nobody reads a stale one;
        // closing the file releases the lock.
        let _ = self.file.set_len(0);
        let _ = FileExt::unlock(&self.file);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_second_lock_on_one_folder_is_refused_naming_the_first_and_free_after_it() {
        let dir = std::env::temp_dir().join(format!("c3d-lock-{}", std::process::id()));
        let _ = fs::remove_dir_all(&dir);
        let first = LockedOutput::acquire(&dir, false, &mut |_| {}).unwrap();
        let error = LockedOutput::acquire(&dir, false, &mut |_| {}).unwrap_err().to_string();
        assert!(error.contains(&format!("pid {}", std::process::id())) && error.contains("--wait-for-lock"), "{error}");
        drop(first);
        let again = LockedOutput::acquire(&dir, false, &mut |_| {}).unwrap();
        assert_eq!(again.dir(), dir);
        drop(again);
        fs::remove_dir_all(dir).unwrap();
    }
}
