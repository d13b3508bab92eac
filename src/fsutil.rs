//! Output discipline: every result, CSV and figure is written to a
//! temporary file beside its target and renamed into place, so a reader (or
//! an interrupted run) never sees half a file; an output folder is held by
//! one run at a time (a lock file with the holder's pid), and what a killed
//! run left behind (temporary files, a stale lock) is cleared by the next.
//! Input files are read through [`read_input`]: regular files of bounded
//! size only. Every error names the path it is about.

use std::io::Write;
use std::path::{Path, PathBuf};

/// An I/O error with the path it happened on.
fn at(path: &Path, e: std::io::Error) -> std::io::Error {
    std::io::Error::new(e.kind(), format!("{}: {e}", path.display()))
}

/// The most bytes an input file (problem, design, result, checkpoint,
/// sweep record) may have: they are kilobytes, a long run's result or
/// checkpoint megabytes (a checkpoint keeps every start's history: 1024
/// starts of a long run would be hundreds).
pub const MAX_INPUT_BYTES: u64 = 1 << 30;

/// Reads an input file whole: a regular file (not a folder, FIFO or
/// device, which would block or never end) of at most
/// [`MAX_INPUT_BYTES`].
pub fn read_input(path: &Path) -> std::io::Result<Vec<u8>> {
    use std::io::{Error, ErrorKind, Read};
    // The kind is judged on the file opened, not on the path before it is
    // opened (a path swapped for a FIFO in between would block the read);
    // opening without blocking keeps a FIFO's open from waiting for a
    // writer, and changes nothing for a regular file.
    let mut options = std::fs::OpenOptions::new();
    options.read(true);
    #[cfg(unix)]
    std::os::unix::fs::OpenOptionsExt::custom_flags(&mut options, libc::O_NONBLOCK);
    let file = options.open(path)?;
    if !file.metadata()?.is_file() {
        return Err(Error::new(ErrorKind::InvalidInput, "not a regular file"));
    }
    let mut bytes = Vec::new();
    file.take(MAX_INPUT_BYTES + 1).read_to_end(&mut bytes)?;
    if bytes.len() as u64 > MAX_INPUT_BYTES {
        return Err(Error::new(
            ErrorKind::InvalidData,
            format!("larger than {} MiB", MAX_INPUT_BYTES >> 20),
        ));
    }
    Ok(bytes)
}

/// [`read_input`] as UTF-8 text, without a leading byte-order mark
/// (allowed in every input file).
pub fn read_input_text(path: &Path) -> std::io::Result<String> {
    let mut text = String::from_utf8(read_input(path)?).map_err(|_| {
        std::io::Error::new(
            std::io::ErrorKind::InvalidData,
            "stream did not contain valid UTF-8",
        )
    })?;
    if text.starts_with('\u{feff}') {
        text.drain(..'\u{feff}'.len_utf8());
    }
    Ok(text)
}

/// An `--out` option's value, checked when the command line is read (a
/// bad option, exit 2): the path and every existing ancestor must be a
/// folder, and the nearest existing one must take a new entry (probed by
/// making and removing a folder there: permissions alone do not say it,
/// for root or under /proc), so a run is not refused only after its work.
pub fn output_folder(arg: &str) -> Result<PathBuf, String> {
    if arg.is_empty() {
        return Err("an empty path".into());
    }
    let path = PathBuf::from(arg);
    let mut existing = None;
    for p in path.ancestors().filter(|p| !p.as_os_str().is_empty()) {
        match std::fs::metadata(p) {
            Ok(m) if m.is_dir() => {
                existing = Some(p.to_path_buf());
                break;
            }
            Ok(_) => return Err(format!("{} is a file, not a folder", p.display())),
            // A dangling link: no folder can be made where it stands.
            Err(e)
                if e.kind() == std::io::ErrorKind::NotFound
                    && std::fs::symlink_metadata(p).is_ok_and(|m| m.file_type().is_symlink()) =>
            {
                return Err(format!("{} is a link to a missing folder", p.display()))
            }
            Err(e) if e.kind() == std::io::ErrorKind::NotFound => continue,
            Err(e) => return Err(format!("{}: {e}", p.display())),
        }
    }
    // A relative path none of whose ancestors exists lives in the current
    // folder.
    let existing = existing.unwrap_or_else(|| PathBuf::from("."));
    // Unique per process and moment (shards in containers share pids and
    // folders); a name someone else holds already shows the folder takes
    // entries.
    let nanos = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map_or(0, |d| d.as_nanos());
    let probe = existing.join(format!(".slewgear-probe-{}-{nanos}", std::process::id()));
    match std::fs::create_dir(&probe) {
        Ok(()) => {
            let _ = std::fs::remove_dir(&probe);
        }
        Err(e) if e.kind() == std::io::ErrorKind::AlreadyExists => {}
        Err(e) => return Err(format!("cannot write in {}: {e}", existing.display())),
    }
    Ok(path)
}

/// The name of a problem's default folder under `results/`: the problem
/// file's stem (so that a copied file with an unchanged `name` does not
/// land on the original's results), else the problem's name; refused when
/// it would name no folder of its own (a file `...json` has the stem `..`,
/// and `results/..` is the current folder).
pub fn results_name(path: &Path, name: &str) -> Result<String, String> {
    let stem = path
        .file_stem()
        .map_or_else(|| name.to_string(), |s| s.to_string_lossy().into_owned());
    if matches!(stem.as_str(), "" | "." | "..") || stem.contains(['/', '\\']) {
        return Err(format!(
            "{}: its name gives no folder of its own under results/ (`{stem}`); give --out",
            path.display()
        ));
    }
    Ok(stem)
}

/// Writes `bytes` to `path` atomically (temporary file + rename); on
/// failure the temporary file is removed and the error names the path.
pub fn write_atomic(path: &Path, bytes: &[u8]) -> std::io::Result<()> {
    if let Some(dir) = path.parent() {
        if !dir.as_os_str().is_empty() {
            std::fs::create_dir_all(dir).map_err(|e| at(dir, e))?;
        }
    }
    let name = path
        .file_name()
        .map(|s| s.to_string_lossy().into_owned())
        .unwrap_or_default();
    let tmp = path.with_file_name(format!(".{name}.tmp{}", std::process::id()));
    let written = (|| {
        let mut f = std::fs::File::create(&tmp)?;
        f.write_all(bytes)?;
        f.sync_all()?;
        std::fs::rename(&tmp, path)
    })();
    if let Err(e) = written {
        let _ = std::fs::remove_file(&tmp);
        return Err(at(path, e));
    }
    Ok(())
}

/// True for the name of a temporary file [`write_atomic`] makes
/// (`.NAME.tmpPID`).
fn is_temporary(name: &str) -> bool {
    name.starts_with('.')
        && name
            .rsplit_once(".tmp")
            .is_some_and(|(_, pid)| !pid.is_empty() && pid.bytes().all(|b| b.is_ascii_digit()))
}

/// Removes the temporary files a killed run left in `dir`; returns how
/// many. Call only while holding the folder's [`OutputLock`].
pub fn remove_temporaries(dir: &Path) -> std::io::Result<usize> {
    let mut n = 0;
    let entries = match std::fs::read_dir(dir) {
        Ok(e) => e,
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok(0),
        Err(e) => return Err(at(dir, e)),
    };
    for entry in entries {
        let entry = entry.map_err(|e| at(dir, e))?;
        if is_temporary(&entry.file_name().to_string_lossy()) {
            std::fs::remove_file(entry.path()).map_err(|e| at(&entry.path(), e))?;
            n += 1;
        }
    }
    Ok(n)
}

/// Why an output folder could not be claimed.
#[derive(Debug, thiserror::Error)]
pub enum LockError {
    #[error("{path}: another slewgear run (pid {pid}) is writing into this folder; wait for it or give another --out")]
    Held { path: String, pid: u32 },
    #[error(transparent)]
    Io(#[from] std::io::Error),
}

/// The lock on an output folder, released (the file removed) on drop.
#[derive(Debug)]
pub struct OutputLock {
    path: PathBuf,
}

/// The lock file's name inside an output folder.
pub const LOCK_FILE: &str = ".slewgear.lock";

impl OutputLock {
    /// Creates `dir` if needed and takes its lock. A lock whose holder is
    /// no longer running (on Linux: no /proc entry, or one whose start time
    /// is not the holder's — its pid reused by another process) is stale
    /// and taken over; a live holder's is refused with its pid. The file
    /// holds `pid start-time` (the start time in clock ticks since boot,
    /// from /proc; a lock of the pid alone is judged by the pid).
    pub fn claim(dir: &Path) -> Result<Self, LockError> {
        std::fs::create_dir_all(dir).map_err(|e| at(dir, e))?;
        let path = dir.join(LOCK_FILE);
        let me = std::process::id();
        for _ in 0..2 {
            match std::fs::OpenOptions::new()
                .write(true)
                .create_new(true)
                .open(&path)
            {
                Ok(mut f) => {
                    let text = match start_time(me) {
                        Some(t) => format!("{me} {t}"),
                        None => me.to_string(),
                    };
                    f.write_all(text.as_bytes()).map_err(|e| at(&path, e))?;
                    return Ok(OutputLock { path });
                }
                Err(e) if e.kind() == std::io::ErrorKind::AlreadyExists => {
                    let text = std::fs::read_to_string(&path).unwrap_or_default();
                    let mut words = text.split_whitespace();
                    let holder = words.next().and_then(|w| w.parse::<u32>().ok());
                    let started = words.next().and_then(|w| w.parse::<u64>().ok());
                    let alive = |pid| {
                        process_alive(pid) && started.is_none_or(|t| start_time(pid) == Some(t))
                    };
                    match holder {
                        Some(pid) if pid != me && alive(pid) => {
                            return Err(LockError::Held {
                                path: dir.display().to_string(),
                                pid,
                            })
                        }
                        // Stale (or unreadable, or ours): take it over.
                        _ => std::fs::remove_file(&path).map_err(|e| at(&path, e))?,
                    }
                }
                Err(e) => return Err(at(&path, e).into()),
            }
        }
        Err(at(
            &path,
            std::io::Error::other("the lock file keeps reappearing"),
        )
        .into())
    }
}

impl Drop for OutputLock {
    fn drop(&mut self) {
        let _ = std::fs::remove_file(&self.path);
    }
}

/// A process's start time in clock ticks since boot (field 22 of
/// /proc/PID/stat, counted after the command name's closing parenthesis,
/// which may itself hold spaces); None off Linux or for no such process.
fn start_time(pid: u32) -> Option<u64> {
    let stat = std::fs::read_to_string(format!("/proc/{pid}/stat")).ok()?;
    let rest = &stat[stat.rfind(')')? + 1..];
    rest.split_whitespace().nth(19)?.parse().ok()
}

/// Whether a process is running (Linux: its /proc entry exists and its
/// state is not zombie or dead — a killed holder stays a zombie until its
/// parent reaps it, and a retry right after the kill found the folder
/// held; elsewhere every holder counts as alive, so a lock is never taken
/// from a live run).
fn process_alive(pid: u32) -> bool {
    let proc_root = Path::new("/proc");
    if !proc_root.join("self").exists() {
        return true;
    }
    match std::fs::read_to_string(proc_root.join(pid.to_string()).join("stat")) {
        Ok(stat) => {
            let state = stat
                .rfind(')')
                .and_then(|i| stat[i + 1..].split_whitespace().next());
            !matches!(state, Some("Z" | "X" | "x"))
        }
        Err(_) => proc_root.join(pid.to_string()).exists(),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A killed child that its parent has not reaped yet (a zombie) holds
    /// no folder.
    #[test]
    fn a_zombie_is_not_alive() {
        let mut child = std::process::Command::new("sleep")
            .arg("30")
            .spawn()
            .unwrap();
        let pid = child.id();
        assert!(process_alive(pid));
        child.kill().unwrap();
        // Not reaped yet: a zombie until `wait`.
        let t = std::time::Instant::now();
        while process_alive(pid) && t.elapsed().as_secs() < 10 {
            std::thread::sleep(std::time::Duration::from_millis(10));
        }
        assert!(
            !process_alive(pid),
            "a killed, unreaped child counts as alive"
        );
        assert!(std::path::Path::new(&format!("/proc/{pid}")).exists());
        child.wait().unwrap();
    }

    #[test]
    fn temporaries_are_recognised() {
        assert!(is_temporary(".result.json.tmp1234"));
        assert!(is_temporary(".tip.svg.tmp7"));
        assert!(!is_temporary("result.json"));
        assert!(!is_temporary(".tmp"));
        assert!(!is_temporary(".notes.tmpx"));
    }

    #[test]
    fn a_live_lock_is_refused_and_a_stale_one_taken_over() {
        let dir_guard = tempfile::Builder::new()
            .prefix("slewgear_lock_")
            .tempdir()
            .unwrap();
        let dir = dir_guard.path();
        // pid 1 is always alive on Linux.
        std::fs::write(dir.join(LOCK_FILE), "1").unwrap();
        match OutputLock::claim(dir) {
            Err(LockError::Held { pid: 1, .. }) => {}
            other => panic!("{other:?}"),
        }
        // pid 1 with another start time than its own: a dead run's lock
        // whose pid was reused — stale.
        let t1 = start_time(1).expect("pid 1's start time");
        std::fs::write(dir.join(LOCK_FILE), format!("1 {}", t1 + 1)).unwrap();
        let lock = OutputLock::claim(dir).unwrap();
        let mine = std::fs::read_to_string(dir.join(LOCK_FILE)).unwrap();
        let me = std::process::id();
        assert_eq!(mine, format!("{me} {}", start_time(me).unwrap()));
        drop(lock);
        // pid 1 with its own start time: alive.
        std::fs::write(dir.join(LOCK_FILE), format!("1 {t1}")).unwrap();
        assert!(matches!(
            OutputLock::claim(dir),
            Err(LockError::Held { pid: 1, .. })
        ));
        // A pid beyond the kernel's maximum never runs.
        std::fs::write(dir.join(LOCK_FILE), "4294967295").unwrap();
        std::fs::write(dir.join(".result.json.tmp99"), "half").unwrap();
        let lock = OutputLock::claim(dir).unwrap();
        assert_eq!(remove_temporaries(dir).unwrap(), 1);
        assert!(dir.join(LOCK_FILE).exists());
        drop(lock);
        assert!(!dir.join(LOCK_FILE).exists());
    }
}
