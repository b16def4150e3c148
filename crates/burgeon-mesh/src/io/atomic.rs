//! Atomic file replacement: write a temporary file, then rename it over the target.

use std::ffi::OsString;
use std::fs::{self, File, OpenOptions};
use std::io::{self, BufWriter, Write};
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicU64, Ordering};

use super::IoError;

/// Distinguishes temporary files of concurrent writes within one process.
static TEMP_COUNTER: AtomicU64 = AtomicU64::new(0);

/// Write `bytes` produced by `write` atomically: to a temporary file in the
/// same directory (name starting with '.' and ending with '.tmp'), flush +
/// sync, then rename over `path`. On any error the temp file is removed and
/// `path` is untouched.
///
/// `write` gets a buffered writer. The temporary file is
/// `.<file name>.<process id>-<counter>.tmp`, created exclusively, and is
/// also removed if `write` panics. Readers of `path` see either the old file
/// or the complete new one, never a partial write; the replaced file gets
/// the default permissions of a new file. After the rename the directory is
/// synced too (on Unix), so the new name survives a crash.
///
/// # Errors
/// [`IoError::Io`] naming `path` if the temporary file cannot be created,
/// `write` fails, or flushing, syncing or renaming fails.
pub fn write_atomic(path: &Path, write: impl FnOnce(&mut dyn Write) -> io::Result<()>) -> Result<(), IoError> {
    let io_error = |source| IoError::io(path, source);
    let file_name = path
        .file_name()
        .ok_or_else(|| io_error(io::Error::new(io::ErrorKind::InvalidInput, "path does not name a file")))?;
    let dir = match path.parent() {
        Some(parent) if !parent.as_os_str().is_empty() => parent,
        _ => Path::new("."),
    };
    let (temp, file) = create_temp(dir, file_name).map_err(io_error)?;
    let result = (|| {
        let mut writer = BufWriter::new(file);
        write(&mut writer)?;
        writer.flush()?;
        let file = writer.into_inner().map_err(io::IntoInnerError::into_error)?;
        file.sync_all()?;
        drop(file);
        fs::rename(&temp.path, path)
    })();
    match result {
        Ok(()) => {
            temp.disarm();
            sync_dir(dir);
            Ok(())
        }
        // Dropping `temp` removes the temporary file.
        Err(e) => Err(io_error(e)),
    }
}

/// A temporary file that is deleted when dropped, unless disarmed.
struct TempFile {
    path: PathBuf,
    armed: bool,
}

impl TempFile {
    fn disarm(mut self) {
        self.armed = false;
    }
}

impl Drop for TempFile {
    fn drop(&mut self) {
        if self.armed {
            // Best effort: the original error (or panic) is what matters.
            let _ = fs::remove_file(&self.path);
        }
    }
}

fn create_temp(dir: &Path, file_name: &std::ffi::OsStr) -> io::Result<(TempFile, File)> {
    let mut last_error = None;
    for _ in 0..16 {
        let mut name = OsString::from(".");
        name.push(file_name);
        name.push(format!(".{}-{}.tmp", std::process::id(), TEMP_COUNTER.fetch_add(1, Ordering::Relaxed)));
        let path = dir.join(name);
        match OpenOptions::new().write(true).create_new(true).open(&path) {
            Ok(file) => return Ok((TempFile { path, armed: true }, file)),
            // A leftover from a crashed process with a recycled id: try another name.
            Err(e) if e.kind() == io::ErrorKind::AlreadyExists => last_error = Some(e),
            Err(e) => return Err(e),
        }
    }
    Err(last_error.unwrap_or_else(|| io::Error::other("cannot create a temporary file")))
}

/// Makes a rename durable by syncing its directory; best effort, Unix only.
fn sync_dir(dir: &Path) {
    #[cfg(unix)]
    if let Ok(d) = File::open(dir) {
        let _ = d.sync_all();
    }
    #[cfg(not(unix))]
    let _ = dir;
}
