//! Named temporary paths removed when SIGINT, SIGTERM or SIGHUP ends the process.
//!
//! Output files are normally unnamed until they are complete (`O_TMPFILE`, see
//! [`crate::render::output`]), so no signal can leave one behind. Two things still have a name while
//! they are being written: a temporary file on a filesystem without `O_TMPFILE`, and the
//! staging directory of `spectral reproduce`. They are registered here; the signal handler
//! unlinks every registered path, removes the registered directories (once emptied), and
//! then lets the signal end the process as it would have. SIGKILL cannot be caught: what is
//! registered here is exactly what SIGKILL can leave.
//!
//! The handler only calls `unlink`, `rmdir` and `raise` (async-signal-safe) on strings that
//! are never freed: a registration leaks its path (a few dozen bytes, a handful per run) so
//! that a handler running on another thread can never read freed memory.

use std::ffi::{c_char, c_int, CString};
use std::os::unix::ffi::OsStrExt;
use std::path::Path;
use std::sync::atomic::{AtomicPtr, Ordering};
use std::sync::Once;

/// How many paths can be registered at once (`spectral reproduce` writes about twenty files).
const SLOTS: usize = 64;

static PATHS: [AtomicPtr<c_char>; SLOTS] = [const { AtomicPtr::new(std::ptr::null_mut()) }; SLOTS];

static INSTALL: Once = Once::new();

/// The signals whose default action ends the process and that are worth cleaning up after.
const SIGNALS: [c_int; 3] = [libc::SIGINT, libc::SIGTERM, libc::SIGHUP];

/// A registered path; dropping it unregisters the path (without removing it).
#[derive(Debug)]
pub struct Registered(usize);

impl Drop for Registered {
    fn drop(&mut self) {
        // The string stays allocated on purpose (see the module documentation).
        PATHS[self.0].store(std::ptr::null_mut(), Ordering::SeqCst);
    }
}

/// Remove `path` (a file, or a directory once its registered files are gone) if a signal
/// ends the process before the returned guard is dropped. `None` when every slot is taken or
/// the path has a NUL byte: the path is then simply not cleaned up on a signal.
pub fn register(path: &Path) -> Option<Registered> {
    INSTALL.call_once(install);
    let text = CString::new(path.as_os_str().as_bytes()).ok()?;
    let pointer = text.into_raw();
    for (index, slot) in PATHS.iter().enumerate() {
        if slot
            .compare_exchange(
                std::ptr::null_mut(),
                pointer,
                Ordering::SeqCst,
                Ordering::SeqCst,
            )
            .is_ok()
        {
            return Some(Registered(index));
        }
    }
    // SAFETY: `pointer` came from `CString::into_raw` above and was stored nowhere.
    drop(unsafe { CString::from_raw(pointer) });
    None
}

/// Install the handler for each signal whose action is still the default one (a signal that
/// the parent set to be ignored, as `nohup` does, stays ignored).
fn install() {
    for signal in SIGNALS {
        // SAFETY: a zeroed `sigaction` is a valid value of the C struct; `sigaction` with a
        // null new action only reads the current one into `current`.
        unsafe {
            let mut current: libc::sigaction = std::mem::zeroed();
            if libc::sigaction(signal, std::ptr::null(), &mut current) != 0
                || current.sa_sigaction != libc::SIG_DFL
            {
                continue;
            }
            let mut action: libc::sigaction = std::mem::zeroed();
            action.sa_sigaction = on_signal as extern "C" fn(c_int) as libc::sighandler_t;
            // Back to the default action on entry, so that raising the signal again ends
            // the process once the handler returns.
            action.sa_flags = libc::SA_RESETHAND;
            libc::sigemptyset(&mut action.sa_mask);
            libc::sigaction(signal, &action, std::ptr::null_mut());
        }
    }
}

extern "C" fn on_signal(signal: c_int) {
    remove_registered();
    // SAFETY: `raise` is async-signal-safe. The signal is blocked while its handler runs, so
    // it is delivered, with the default action restored by SA_RESETHAND, when this returns.
    unsafe {
        libc::raise(signal);
    }
}

/// Unlink every registered path, then remove the registered directories (now empty of the
/// registered files). Async-signal-safe.
///
/// The signal may run this on one thread while another is still giving a file its name in a
/// registered directory (files are registered before they are named): a directory that is
/// not empty yet is tried again, after another pass over the files, a few times 1 ms apart.
fn remove_registered() {
    for attempt in 0..5 {
        if attempt > 0 {
            let pause = libc::timespec {
                tv_sec: 0,
                tv_nsec: 1_000_000,
            };
            // SAFETY: nanosleep is async-signal-safe; `pause` outlives the call.
            unsafe {
                libc::nanosleep(&pause, std::ptr::null_mut());
            }
        }
        for slot in &PATHS {
            let path = slot.load(Ordering::SeqCst);
            if !path.is_null() {
                // SAFETY: a non-null slot holds a NUL-terminated string that is never freed.
                unsafe {
                    libc::unlink(path);
                }
            }
        }
        let mut left = false;
        for slot in &PATHS {
            let path = slot.load(Ordering::SeqCst);
            if !path.is_null() {
                // SAFETY: as above; reading errno right after the failed call is safe here.
                unsafe {
                    if libc::rmdir(path) != 0 && *libc::__errno_location() == libc::ENOTEMPTY {
                        left = true;
                    }
                }
            }
        }
        if !left {
            return;
        }
    }
}

/// Held by unit tests that register paths, since [`remove_registered`] removes them all.
#[cfg(test)]
pub static TEST_LOCK: std::sync::Mutex<()> = std::sync::Mutex::new(());

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn registered_files_and_directories_are_removed_and_unregistered_ones_kept() {
        let _lock = TEST_LOCK.lock().unwrap_or_else(|e| e.into_inner());
        let dir = tempfile::tempdir().unwrap();
        let staging = dir.path().join("staging");
        std::fs::create_dir(&staging).unwrap();
        let inner = staging.join("a.csv");
        std::fs::write(&inner, "x").unwrap();
        let kept = dir.path().join("kept.csv");
        std::fs::write(&kept, "x").unwrap();
        let _dir_guard = register(&staging).unwrap();
        let _file_guard = register(&inner).unwrap();
        drop(register(&kept).unwrap());
        remove_registered();
        assert!(!staging.exists());
        assert!(kept.exists());
    }
}
