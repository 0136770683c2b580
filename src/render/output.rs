//! Output files that are either complete or absent, and the checks made before any work.
//!
//! A regular output file is written unnamed (`O_TMPFILE`) in its target directory and given
//! its name only once it is complete, so neither a failure nor any signal, SIGKILL included,
//! can leave a partial or temporary file behind. An existing file of that name is removed
//! just before the new one is linked in (see [`write_atomically`]): the output is complete
//! or absent at every moment. Where the filesystem has no `O_TMPFILE`, a named temporary
//! file is used instead and removed on failure and on SIGINT, SIGTERM and SIGHUP
//! ([`crate::render::cleanup`]); only SIGKILL can leave it.
//!
//! A path that exists and is not a regular file (`/dev/null`, `/dev/full`, a FIFO, a
//! terminal, `/dev/stdout`) is written through: opened and written, never replaced.

use crate::render::cleanup;
use crate::render::sink::{self, Tracked, WriteError};
use anyhow::{anyhow, bail, Context, Result};
use std::ffi::CString;
use std::fs::{File, OpenOptions};
use std::io::{self, BufWriter, Write};
use std::os::fd::{AsFd, AsRawFd};
use std::os::unix::ffi::OsStrExt;
use std::os::unix::fs::{MetadataExt, OpenOptionsExt, PermissionsExt};
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::Mutex;

/// Size of the buffer in front of every output.
const BUFFER: usize = 1 << 16;

/// The staging directory of [`write_directory`] being filled, if any, with the files written
/// into it so far, registered for removal on a signal.
static STAGING: Mutex<Option<(PathBuf, Vec<cleanup::Registered>)>> = Mutex::new(None);

/// Write through `fill` to `path` (or stdout for `-`).
///
/// A regular file is complete or absent: it is written to an unnamed file in the target
/// directory and linked to `path` only when `fill` succeeded. An existing `path` is removed
/// just before: ext4 (`auto_da_alloc`) starts writing a file back to disk at once when
/// another replaces it by rename, which costs several milliseconds for a few MB. A symbolic
/// link to a regular file is kept and the file it points to is replaced. Anything else that
/// exists (a device, a FIFO, `/dev/stdout`) is written through.
///
/// A failed write is reported as `<path>: cannot write: <reason>` (`<stdout>` for `-`),
/// whatever context `fill` adds to it.
pub fn write_atomically<F>(path: &Path, fill: F) -> Result<()>
where
    F: FnOnce(&mut dyn Write) -> Result<()>,
{
    if path == Path::new("-") {
        let mut writer = BufWriter::with_capacity(BUFFER, Tracked::new(io::stdout().lock()));
        return finish(sink::STDOUT, &mut writer, fill);
    }
    check_output_path(path)?;
    match destination(path)? {
        Destination::Through { append } => {
            let file = OpenOptions::new()
                .write(true)
                .append(append)
                .open(path)
                .map_err(|err| {
                    anyhow!(
                        "{}: cannot open for writing: {}",
                        path.display(),
                        sink::describe(&err)
                    )
                })?;
            let mut writer = BufWriter::with_capacity(BUFFER, Tracked::new(&file));
            finish(&path.display().to_string(), &mut writer, fill)
        }
        Destination::Replace(real) => replace(path, &real, fill),
    }
}

/// Run `fill` on `writer` and flush it; a write error is named after `target`.
fn finish<W, F>(target: &str, writer: &mut BufWriter<Tracked<W>>, fill: F) -> Result<()>
where
    W: Write,
    F: FnOnce(&mut dyn Write) -> Result<()>,
{
    let result = fill(writer).and_then(|()| writer.flush().map_err(anyhow::Error::from));
    match result {
        Ok(()) => Ok(()),
        Err(err) => match writer.get_ref().failure() {
            Some(failure) => Err(WriteError::new(target, failure).into()),
            None => Err(err),
        },
    }
}

/// How an output path is written.
enum Destination {
    /// Opened and written in place (`append` for a regular file behind `/dev/stdout` or
    /// `/proc/self/fd/N`, which is the shell's redirection).
    Through { append: bool },
    /// Written unnamed and linked to this path (the target of a symbolic link) at the end.
    Replace(PathBuf),
}

fn destination(path: &Path) -> Result<Destination> {
    let metadata = match std::fs::metadata(path) {
        Ok(metadata) => metadata,
        Err(err) if err.kind() == io::ErrorKind::NotFound => {
            return Ok(Destination::Replace(path.to_path_buf()))
        }
        Err(err) => bail!(
            "{}: cannot write output: {}",
            path.display(),
            sink::describe(&err)
        ),
    };
    if !metadata.is_file() {
        return Ok(Destination::Through { append: false });
    }
    if through_descriptor(path) {
        return Ok(Destination::Through { append: true });
    }
    let is_link = std::fs::symlink_metadata(path).is_ok_and(|m| m.file_type().is_symlink());
    if is_link {
        let real = std::fs::canonicalize(path).map_err(|err| {
            anyhow!(
                "{}: cannot write output: {}",
                path.display(),
                sink::describe(&err)
            )
        })?;
        return Ok(Destination::Replace(real));
    }
    Ok(Destination::Replace(path.to_path_buf()))
}

/// Whether `path` is, or links through, an open descriptor (`/dev/stdout`, `/dev/fd/N`,
/// `/proc/self/fd/N`).
fn through_descriptor(path: &Path) -> bool {
    let is_descriptor = |path: &Path| {
        let text = path.as_os_str().as_bytes();
        text.starts_with(b"/dev/fd/")
            || (text.starts_with(b"/proc/") && text.windows(4).any(|w| w == b"/fd/"))
    };
    let mut current = path.to_path_buf();
    for _ in 0..40 {
        if is_descriptor(&current) {
            return true;
        }
        match std::fs::read_link(&current) {
            Ok(next) => current = output_directory(&current).join(next),
            Err(_) => return false,
        }
    }
    false
}

/// Write `fill` unnamed in `real`'s directory and link it to `real` (`shown` in messages).
fn replace<F>(shown: &Path, real: &Path, fill: F) -> Result<()>
where
    F: FnOnce(&mut dyn Write) -> Result<()>,
{
    let name = shown.display().to_string();
    let directory = output_directory(real);
    let file = match open_unnamed(directory) {
        Ok(file) => file,
        Err(err) if unnamed_unsupported(&err) => return replace_named(shown, real, fill),
        Err(err) => bail!(
            "{name}: cannot create output file: {}",
            sink::describe(&err)
        ),
    };
    {
        let mut writer = BufWriter::with_capacity(BUFFER, Tracked::new(&file));
        finish(&name, &mut writer, fill)?;
    }
    if real.is_file() {
        // If this fails, the link reports the problem.
        let _ = std::fs::remove_file(real);
    }
    // Registered before it has its name, so that no signal finds it named and unregistered.
    note_staged(real);
    match link_unnamed(&file, real) {
        Ok(()) => {}
        // The name was taken again meanwhile (or is a dangling link): link under a fresh
        // name and rename over it.
        Err(err) if err.kind() == io::ErrorKind::AlreadyExists => {
            let (temporary, _guard) = link_fresh(&file, directory).map_err(|err| {
                anyhow!("{name}: cannot write output file: {}", sink::describe(&err))
            })?;
            if let Err(err) = std::fs::rename(&temporary, real) {
                let _ = std::fs::remove_file(&temporary);
                bail!("{name}: cannot write output file: {}", sink::describe(&err));
            }
        }
        Err(err) => bail!("{name}: cannot write output file: {}", sink::describe(&err)),
    }
    Ok(())
}

/// An unnamed regular file in `directory`, mode 0666 less the umask.
fn open_unnamed(directory: &Path) -> io::Result<File> {
    OpenOptions::new()
        .write(true)
        .mode(0o666)
        .custom_flags(libc::O_TMPFILE)
        .open(directory)
}

/// Whether `error` from [`open_unnamed`] means the filesystem (or kernel) has no
/// `O_TMPFILE`, rather than that the directory cannot be written.
fn unnamed_unsupported(error: &io::Error) -> bool {
    matches!(
        error.raw_os_error(),
        Some(libc::EOPNOTSUPP | libc::EISDIR | libc::EINVAL | libc::ENOSYS)
    )
}

/// Give the unnamed `file` the name `target` (fails if `target` exists).
fn link_unnamed(file: &File, target: &Path) -> io::Result<()> {
    let target = c_path(target)?;
    let through_proc = c_path(Path::new(&format!(
        "/proc/self/fd/{}",
        file.as_fd().as_raw_fd()
    )))?;
    // SAFETY: both strings are NUL-terminated and outlive the call; linkat only reads them.
    let linked = unsafe {
        libc::linkat(
            libc::AT_FDCWD,
            through_proc.as_ptr(),
            libc::AT_FDCWD,
            target.as_ptr(),
            libc::AT_SYMLINK_FOLLOW,
        )
    };
    if linked == 0 {
        return Ok(());
    }
    let error = io::Error::last_os_error();
    if error.kind() != io::ErrorKind::NotFound || Path::new("/proc/self/fd").is_dir() {
        return Err(error);
    }
    // No /proc: link the descriptor itself (needs CAP_DAC_READ_SEARCH).
    let empty = CString::default();
    // SAFETY: `file`'s descriptor is open for the whole call; the strings are as above.
    let linked = unsafe {
        libc::linkat(
            file.as_raw_fd(),
            empty.as_ptr(),
            libc::AT_FDCWD,
            target.as_ptr(),
            libc::AT_EMPTY_PATH,
        )
    };
    if linked == 0 {
        Ok(())
    } else {
        Err(io::Error::last_os_error())
    }
}

/// Link the unnamed `file` under a fresh hidden name in `directory`, registered for removal
/// on a signal until the guard is dropped.
fn link_fresh(file: &File, directory: &Path) -> io::Result<(PathBuf, Option<cleanup::Registered>)> {
    loop {
        let candidate = directory.join(fresh_name("tmp"));
        let guard = cleanup::register(&candidate);
        match link_unnamed(file, &candidate) {
            Ok(()) => return Ok((candidate, guard)),
            Err(err) if err.kind() == io::ErrorKind::AlreadyExists => continue,
            Err(err) => return Err(err),
        }
    }
}

/// A hidden name unlikely to be taken: `.spectral-<pid>-<counter>-<nanoseconds>.<suffix>`.
fn fresh_name(suffix: &str) -> String {
    static COUNTER: AtomicU64 = AtomicU64::new(0);
    let nanos = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map_or(0, |d| d.subsec_nanos());
    format!(
        ".spectral-{}-{}-{nanos}.{suffix}",
        std::process::id(),
        COUNTER.fetch_add(1, Ordering::Relaxed)
    )
}

fn c_path(path: &Path) -> io::Result<CString> {
    CString::new(path.as_os_str().as_bytes())
        .map_err(|_| io::Error::new(io::ErrorKind::InvalidInput, "path contains a NUL byte"))
}

/// [`replace`] where the filesystem has no `O_TMPFILE`: a named temporary file, removed on
/// failure (when dropped) and on SIGINT, SIGTERM and SIGHUP.
fn replace_named<F>(shown: &Path, real: &Path, fill: F) -> Result<()>
where
    F: FnOnce(&mut dyn Write) -> Result<()>,
{
    let name = shown.display().to_string();
    let temporary = tempfile::Builder::new()
        .prefix(".spectral-")
        .suffix(".tmp")
        .permissions(std::fs::Permissions::from_mode(0o666))
        .tempfile_in(output_directory(real))
        .map_err(|err| {
            anyhow!(
                "{name}: cannot create output file: {}",
                sink::describe(&err)
            )
        })?;
    let _guard = cleanup::register(temporary.path());
    {
        let mut writer = BufWriter::with_capacity(BUFFER, Tracked::new(temporary.as_file()));
        finish(&name, &mut writer, fill)?;
    }
    if real.is_file() {
        let _ = std::fs::remove_file(real);
    }
    // As in `replace`: registered before the rename gives it its name.
    note_staged(real);
    temporary.persist(real).map_err(|err| {
        anyhow!(
            "{name}: cannot write output file: {}",
            sink::describe(&err.error)
        )
    })?;
    Ok(())
}

/// The directory an output file goes into.
fn output_directory(path: &Path) -> &Path {
    match path.parent() {
        Some(parent) if !parent.as_os_str().is_empty() => parent,
        _ => Path::new("."),
    }
}

/// Refuse an output path whose directory does not exist, or that is a directory itself,
/// before any work is done (`-` is stdout and always fine).
pub fn check_output_path(path: &Path) -> Result<()> {
    if path == Path::new("-") {
        return Ok(());
    }
    let directory = output_directory(path);
    if directory.exists() && !directory.is_dir() {
        bail!(
            "{}: cannot write output: {} is not a directory",
            path.display(),
            directory.display()
        );
    }
    if !directory.is_dir() {
        bail!(
            "{}: cannot write output: directory {} does not exist",
            path.display(),
            directory.display()
        );
    }
    if path.is_dir() {
        bail!("{}: cannot write output: it is a directory", path.display());
    }
    Ok(())
}

/// Refuse an output directory (one file per output goes into it) that exists but is not a
/// directory, before any work is done. An existing directory is fine: the files written
/// into it replace those of the same names, each atomically, and nothing else in it is
/// touched; a missing one is made when the files are written.
pub fn check_output_directory(path: &Path) -> Result<()> {
    if path.exists() && !path.is_dir() {
        bail!(
            "{}: cannot write outputs: it is not a directory",
            path.display()
        );
    }
    Ok(())
}

/// Whether output to `path` ends up on this process's stdout: `-`, or a path such as
/// `/dev/stdout` naming the same pipe, socket or regular file as stdout. The summary then
/// goes to stderr. (A terminal or `/dev/null` on both is left as it is.)
pub fn is_stdout(path: &Path) -> bool {
    if path == Path::new("-") {
        return true;
    }
    let Ok(output) = std::fs::metadata(path) else {
        return false;
    };
    let Some(stdout) = stream_metadata(io::stdout().as_fd()) else {
        return false;
    };
    let kind = output.file_type();
    use std::os::unix::fs::FileTypeExt;
    (kind.is_file() || kind.is_fifo() || kind.is_socket())
        && (output.dev(), output.ino()) == (stdout.dev(), stdout.ino())
}

fn stream_metadata(fd: std::os::fd::BorrowedFd<'_>) -> Option<std::fs::Metadata> {
    File::from(fd.try_clone_to_owned().ok()?).metadata().ok()
}

/// What a path refers to, for [`check_distinct`].
#[derive(PartialEq, Eq)]
enum Identity {
    /// A standard stream (`-`).
    Stream,
    /// An existing regular file.
    File(u64, u64),
    /// A file not there yet: its canonical directory and name.
    Name(PathBuf),
}

fn identity(path: &Path, input: bool) -> Option<Identity> {
    if path == Path::new("-") {
        if input {
            // Standard input redirected from a regular file is that file.
            let stdin = stream_metadata(io::stdin().as_fd())?;
            return stdin
                .is_file()
                .then(|| Identity::File(stdin.dev(), stdin.ino()));
        }
        return Some(Identity::Stream);
    }
    match std::fs::metadata(path) {
        // Devices and FIFOs can be written twice (`/dev/null`); directories are refused
        // elsewhere.
        Ok(metadata) => metadata
            .is_file()
            .then(|| Identity::File(metadata.dev(), metadata.ino())),
        Err(err) if err.kind() == io::ErrorKind::NotFound => {
            let directory = std::fs::canonicalize(output_directory(path)).ok()?;
            Some(Identity::Name(directory.join(path.file_name()?)))
        }
        Err(_) => None,
    }
}

/// Refuse, before any work, an output that is one of the inputs or the same file as another
/// output (also through `./`, `..` or a symbolic link: same device and inode), and two
/// outputs to stdout. Each path comes with the option that named it (`-o`, `--json`, ...).
pub fn check_distinct(inputs: &[(&str, &Path)], outputs: &[(&str, &Path)]) -> Result<()> {
    let inputs: Vec<_> = inputs
        .iter()
        .filter_map(|&(option, path)| Some((option, path, identity(path, true)?)))
        .collect();
    let outputs: Vec<_> = outputs
        .iter()
        .filter_map(|&(option, path)| Some((option, path, identity(path, false)?)))
        .collect();
    for (position, (option, path, id)) in outputs.iter().enumerate() {
        for (input_option, input, input_id) in &inputs {
            if id == input_id {
                let input = if *input == Path::new("-") {
                    "standard input".to_string()
                } else {
                    format!("{input_option} {}", input.display())
                };
                bail!(
                    "{option} {} is the same file as the {input}: write the output elsewhere",
                    path.display()
                );
            }
        }
        for (other_option, other, other_id) in &outputs[..position] {
            if id == other_id {
                if *id == Identity::Stream {
                    bail!("{other_option} and {option} both write to stdout (-): only one can");
                }
                bail!(
                    "{other_option} {} and {option} {} are the same file",
                    other.display(),
                    path.display()
                );
            }
        }
    }
    Ok(())
}

/// Register a file about to be named in the staging directory of [`write_directory`] (a
/// path registered before it exists is simply not there to unlink).
fn note_staged(path: &Path) {
    let mut staging = STAGING.lock().unwrap_or_else(|e| e.into_inner());
    if let Some((directory, files)) = staging.as_mut() {
        if directory == output_directory(path) {
            files.extend(cleanup::register(path));
        }
    }
}

/// Refuse, before any work, a directory target that exists and holds anything besides
/// `names` (what [`write_directory`] would replace), or that is not a directory.
pub fn check_directory_target(target: &Path, names: &[String]) -> Result<()> {
    let metadata = match std::fs::symlink_metadata(target) {
        Ok(metadata) => metadata,
        Err(err) if err.kind() == io::ErrorKind::NotFound => return Ok(()),
        Err(err) => bail!(
            "{}: cannot use --out: {}",
            target.display(),
            sink::describe(&err)
        ),
    };
    if !metadata.is_dir() {
        bail!("{}: --out exists and is not a directory", target.display());
    }
    let entries = std::fs::read_dir(target)
        .with_context(|| format!("{}: cannot read the output directory", target.display()))?;
    for entry in entries {
        let entry = entry
            .with_context(|| format!("{}: cannot read the output directory", target.display()))?;
        let name = entry.file_name();
        let known = name.to_str().is_some_and(|n| names.iter().any(|k| k == n));
        if !known || !entry.file_type().is_ok_and(|t| t.is_file()) {
            bail!(
                "{}: --out exists and holds {}, which this command does not write: it would be replaced with the directory; remove it or choose another --out",
                target.display(),
                Path::new(&name).display()
            );
        }
    }
    Ok(())
}

/// Write a set of files as one directory `target`, complete or absent.
///
/// `fill` writes into a fresh staging directory next to `target` (created with its missing
/// parents). On success the staging directory takes `target`'s place: renamed to it, or, if
/// `target` exists (see [`check_directory_target`]), exchanged with it atomically
/// (`RENAME_EXCHANGE`; where the filesystem lacks it, the old directory is renamed aside
/// first) and the old one removed. On failure the staging directory is removed, and messages
/// name `target` rather than it. A signal other than SIGKILL removes it too.
pub fn write_directory<F>(target: &Path, fill: F) -> Result<()>
where
    F: FnOnce(&Path) -> Result<()>,
{
    let parent = output_directory(target);
    std::fs::create_dir_all(parent)
        .with_context(|| format!("{}: cannot create the output directory", target.display()))?;
    let (staging, guard) = loop {
        let name = fresh_name("dir");
        let candidate = match target.parent() {
            Some(parent) if !parent.as_os_str().is_empty() => parent.join(name),
            _ => PathBuf::from(name),
        };
        let guard = cleanup::register(&candidate);
        match std::fs::create_dir(&candidate) {
            Ok(()) => break (candidate, guard),
            Err(err) if err.kind() == io::ErrorKind::AlreadyExists => continue,
            Err(err) => bail!(
                "{}: cannot create the output directory: {}",
                target.display(),
                sink::describe(&err)
            ),
        }
    };
    *STAGING.lock().unwrap_or_else(|e| e.into_inner()) = Some((staging.clone(), Vec::new()));
    let result = fill(&staging).and_then(|()| put_in_place(&staging, target));
    if result.is_err() {
        let _ = std::fs::remove_dir_all(&staging);
    }
    // Unregister the files, then the directory.
    *STAGING.lock().unwrap_or_else(|e| e.into_inner()) = None;
    drop(guard);
    if let Err(err) = result {
        let message = format!("{err:#}").replace(
            &staging.display().to_string(),
            &target.display().to_string(),
        );
        return Err(anyhow!(message));
    }
    Ok(())
}

/// Move the complete `staging` directory to `target`; an existing `target` ends up removed.
fn put_in_place(staging: &Path, target: &Path) -> Result<()> {
    let failed = |err: io::Error| {
        anyhow!(
            "{}: cannot put the output directory in place: {}",
            target.display(),
            sink::describe(&err)
        )
    };
    if std::fs::symlink_metadata(target).is_err() {
        return std::fs::rename(staging, target).map_err(failed);
    }
    match exchange(staging, target) {
        Ok(()) => {
            // `staging` now holds the previous output.
            let _ = std::fs::remove_dir_all(staging);
            Ok(())
        }
        Err(err)
            if matches!(
                err.raw_os_error(),
                Some(libc::EINVAL | libc::ENOSYS | libc::EOPNOTSUPP)
            ) =>
        {
            let aside = output_directory(staging).join(fresh_name("old"));
            std::fs::rename(target, &aside).map_err(failed)?;
            if let Err(err) = std::fs::rename(staging, target) {
                let _ = std::fs::rename(&aside, target);
                return Err(failed(err));
            }
            let _ = std::fs::remove_dir_all(&aside);
            Ok(())
        }
        Err(err) => Err(failed(err)),
    }
}

/// Swap the names `a` and `b` atomically (`renameat2` with `RENAME_EXCHANGE`).
fn exchange(a: &Path, b: &Path) -> io::Result<()> {
    let (a, b) = (c_path(a)?, c_path(b)?);
    // SAFETY: both strings are NUL-terminated and outlive the call.
    let swapped = unsafe {
        libc::renameat2(
            libc::AT_FDCWD,
            a.as_ptr(),
            libc::AT_FDCWD,
            b.as_ptr(),
            libc::RENAME_EXCHANGE,
        )
    };
    if swapped == 0 {
        Ok(())
    } else {
        Err(io::Error::last_os_error())
    }
}

/// `value` in the shortest form that parses back to the same `f64` (zmij, formatted in
/// `buffer`): `0.1`, `123.0`, `1e-7`, `1.5e+21`.
///
/// Non-finite values are written as `NaN`, `inf` and `-inf`, which pandas and numpy read.
pub fn float_text(buffer: &mut zmij::Buffer, value: f64) -> &str {
    if value.is_finite() {
        buffer.format_finite(value)
    } else if value.is_nan() {
        "NaN"
    } else if value > 0.0 {
        "inf"
    } else {
        "-inf"
    }
}

/// Append `value` to `line` as [`float_text`] writes it.
pub fn push_float(line: &mut String, value: f64) {
    line.push_str(float_text(&mut zmij::Buffer::new(), value));
}

#[cfg(test)]
mod tests {
    use super::*;

    fn listing(dir: &Path) -> Vec<String> {
        let mut names: Vec<String> = std::fs::read_dir(dir)
            .unwrap()
            .map(|e| e.unwrap().file_name().into_string().unwrap())
            .collect();
        names.sort();
        names
    }

    /// The path taken where the filesystem has no `O_TMPFILE` (none here to test it on).
    #[test]
    fn the_named_fallback_replaces_whole_or_leaves_alone_and_no_temporary_stays() {
        let _lock = cleanup::TEST_LOCK.lock().unwrap_or_else(|e| e.into_inner());
        let dir = tempfile::tempdir().unwrap();
        let target = dir.path().join("out.csv");
        std::fs::write(&target, "old\n").unwrap();
        replace_named(&target, &target, |w| Ok(w.write_all(b"new\n")?)).unwrap();
        assert_eq!(std::fs::read_to_string(&target).unwrap(), "new\n");
        let failed = replace_named(&target, &target, |w| {
            w.write_all(b"partial")?;
            bail!("stopped")
        });
        assert!(failed.is_err());
        assert_eq!(std::fs::read_to_string(&target).unwrap(), "new\n");
        assert_eq!(listing(dir.path()), ["out.csv"]);
    }

    #[test]
    fn an_unnamed_file_is_linked_in_place_of_an_existing_one() {
        let dir = tempfile::tempdir().unwrap();
        let target = dir.path().join("out.csv");
        std::fs::write(&target, "old\n").unwrap();
        write_atomically(&target, |w| Ok(w.write_all(b"new\n")?)).unwrap();
        assert_eq!(std::fs::read_to_string(&target).unwrap(), "new\n");
        assert_eq!(listing(dir.path()), ["out.csv"]);
    }
}
