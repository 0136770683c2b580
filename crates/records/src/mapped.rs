//! A regular file mapped into memory, read-only: its bytes read where the kernel's page
//! cache holds them, without the copy that `read` makes of every page.
//!
//! A mapping has one hazard that a `read` does not: if another process truncates the file
//! while it is mapped, touching a page past the new end raises `SIGBUS`. Readers map a file
//! only where their caller asks for it ([`crate::OpenOptions::memory_map`]); a caller that
//! does should install [`exit_on_sigbus`], which turns that signal into a one-line error and
//! exit status 2.

use std::fs::File;

/// The bytes of a file, mapped read-only and read front to back: the bytes before
/// [`position`](Self::rest) are handed out, and whole pages of them are given back to the
/// system as the reading goes on ([`release`](Self::release)); the rest is unmapped when
/// dropped.
pub(crate) struct MappedFile {
    start: *const u8,
    len: usize,
    /// The bytes before this have been handed out.
    position: usize,
    /// The bytes before this are unmapped (a multiple of the page size).
    released: usize,
    page: usize,
}

// SAFETY: the mapping is read-only and owned by this value alone: sharing or sending the
// pointer to its bytes is as safe as sharing or sending a `Box<[u8]>`.
unsafe impl Send for MappedFile {}
// SAFETY: as above; nothing writes through the pointer.
unsafe impl Sync for MappedFile {}

impl MappedFile {
    /// The whole of `file` (of `len` bytes, a regular file), mapped; `None` where the mapping
    /// fails (the caller then reads the file instead) or the platform has no mappings.
    #[cfg(unix)]
    pub(crate) fn map(file: &File, len: u64) -> Option<MappedFile> {
        use std::os::fd::AsRawFd;
        let len = usize::try_from(len).ok().filter(|&len| len > 0)?;
        // SAFETY: `sysconf` has no preconditions.
        let page = usize::try_from(unsafe { libc::sysconf(libc::_SC_PAGESIZE) })
            .ok()
            .filter(|page| page.is_power_of_two())?;
        // SAFETY: a fresh private read-only mapping of an open file descriptor, at an address
        // of the kernel's choice; the result is checked before use. The descriptor may be
        // closed afterwards: the mapping keeps its own reference to the file.
        let start = unsafe {
            libc::mmap(
                std::ptr::null_mut(),
                len,
                libc::PROT_READ,
                libc::MAP_PRIVATE,
                file.as_raw_fd(),
                0,
            )
        };
        if start == libc::MAP_FAILED {
            return None;
        }
        // The pages will be wanted soon: the kernel may start reading them in.
        // SAFETY: `start..start + len` is the mapping just made; advice changes no contents,
        // and its failure is harmless.
        unsafe { libc::madvise(start, len, libc::MADV_WILLNEED) };
        Some(MappedFile {
            start: start.cast::<u8>().cast_const(),
            len,
            position: 0,
            released: 0,
            page,
        })
    }

    /// No mappings here: the file is read instead.
    #[cfg(not(unix))]
    pub(crate) fn map(_file: &File, _len: u64) -> Option<MappedFile> {
        None
    }

    /// The bytes not handed out yet.
    pub(crate) fn rest(&self) -> &[u8] {
        // SAFETY: `released ≤ position ≤ len`, and `start + released .. start + len` is a
        // readable mapping that lives as long as `self`, which nothing in this process
        // writes to.
        unsafe {
            std::slice::from_raw_parts(self.start.add(self.position), self.len - self.position)
        }
    }

    /// Hand out the next `count` bytes (at most those of [`rest`](Self::rest)).
    pub(crate) fn advance(&mut self, count: usize) {
        assert!(count <= self.len - self.position, "advanced past the end");
        self.position += count;
    }

    /// Take back the last `count` bytes handed out; false (and nothing taken back) where
    /// some of them are already released.
    pub(crate) fn unread(&mut self, count: usize) -> bool {
        match self.position.checked_sub(count) {
            Some(position) if position >= self.released => {
                self.position = position;
                true
            }
            _ => false,
        }
    }

    /// Unmap the whole pages of the bytes handed out, which no slice of [`rest`](Self::rest)
    /// reaches: a mapping's pages are otherwise torn down at once when it is dropped, on
    /// the thread that drops it.
    pub(crate) fn release(&mut self) {
        let end = self.position & !(self.page - 1);
        if end > self.released {
            #[cfg(unix)]
            // SAFETY: `start + released .. start + end` is page-aligned, inside the mapping
            // and still mapped; the bytes there were handed out, and slices of `rest` taken
            // before borrowed `self`, so none is alive.
            unsafe {
                libc::munmap(
                    self.start.add(self.released).cast_mut().cast(),
                    end - self.released,
                );
            }
            self.released = end;
        }
    }
}

impl Drop for MappedFile {
    fn drop(&mut self) {
        #[cfg(unix)]
        // SAFETY: what is left of the mapping made by `map`, unmapped once; no slice of it
        // outlives `self`.
        unsafe {
            libc::munmap(
                self.start.add(self.released).cast_mut().cast(),
                self.len - self.released,
            );
        }
    }
}

/// Make `SIGBUS` (a mapped file truncated by another process while it was read) end the
/// process with the one line `message` on standard error and exit status 2, instead of
/// the signal's core dump. For a program, not a library: the handler is process-wide.
#[cfg(unix)]
pub fn exit_on_sigbus(message: &'static str) {
    use std::sync::atomic::{AtomicPtr, AtomicUsize, Ordering};
    static MESSAGE: AtomicPtr<u8> = AtomicPtr::new(std::ptr::null_mut());
    static LENGTH: AtomicUsize = AtomicUsize::new(0);
    extern "C" fn handler(_signal: libc::c_int) {
        let message = MESSAGE.load(Ordering::Acquire);
        let length = LENGTH.load(Ordering::Acquire);
        // SAFETY: `write` and `_exit` are async-signal-safe; `message` is null or the start
        // of the `'static` string of `length` bytes stored before the handler was installed.
        unsafe {
            if !message.is_null() {
                libc::write(2, message.cast_const().cast(), length);
            }
            libc::_exit(2);
        }
    }
    LENGTH.store(message.len(), Ordering::Release);
    MESSAGE.store(message.as_ptr().cast_mut(), Ordering::Release);
    // SAFETY: a zeroed `sigaction` is a valid empty one; the handler above is installed for
    // SIGBUS alone, with an empty mask.
    unsafe {
        let mut action: libc::sigaction = std::mem::zeroed();
        action.sa_sigaction = handler as extern "C" fn(libc::c_int) as libc::sighandler_t;
        libc::sigemptyset(&mut action.sa_mask);
        libc::sigaction(libc::SIGBUS, &action, std::ptr::null_mut());
    }
}

/// No signals here.
#[cfg(not(unix))]
pub fn exit_on_sigbus(_message: &'static str) {}

#[cfg(test)]
#[cfg(unix)]
mod tests {
    use super::*;

    /// A file of `len` bytes `i % 251`, mapped.
    fn mapped(dir: &tempfile::TempDir, len: usize) -> (std::path::PathBuf, MappedFile) {
        let path = dir.path().join("mapped.bin");
        let bytes: Vec<u8> = (0..len).map(|i| (i % 251) as u8).collect();
        std::fs::write(&path, bytes).unwrap();
        let file = File::open(&path).unwrap();
        let mapped = MappedFile::map(&file, len as u64).expect("mapped");
        (path, mapped)
    }

    #[test]
    fn pages_handed_out_are_released_and_cannot_be_taken_back() {
        let dir = tempfile::tempdir().unwrap();
        // Five pages and a bit of the largest page size in use (64 KiB).
        let len = 5 * 65536 + 17;
        let (_, mut file) = mapped(&dir, len);
        let page = file.page;
        file.advance(page + 10);
        assert_eq!(file.rest()[0], ((page + 10) % 251) as u8);
        file.release();
        assert_eq!(file.released, page);
        // The bytes after the released page are still there; those before are not.
        assert!(!file.unread(11));
        assert!(file.unread(10));
        assert_eq!(file.rest()[0], (page % 251) as u8);
        assert_eq!(file.rest().len(), len - page);
        // Releasing again gives back nothing that is not a whole page handed out.
        file.release();
        assert_eq!(file.released, page);
        file.advance(file.rest().len());
        file.release();
        assert!(file.rest().is_empty());
        assert!(file.released <= len && file.released % page == 0);
    }

    /// The environment variable that makes the test below the process that truncates its
    /// own mapped file.
    const TRUNCATING_CHILD: &str = "MISO_MAPPED_TRUNCATING_CHILD";

    #[test]
    fn a_mapped_file_truncated_while_read_ends_the_process_with_status_2() {
        if std::env::var_os(TRUNCATING_CHILD).is_some() {
            exit_on_sigbus("error: the file was truncated while it was read\n");
            let dir = tempfile::tempdir().unwrap();
            let (path, file) = mapped(&dir, 3 << 16);
            std::fs::OpenOptions::new()
                .write(true)
                .open(&path)
                .unwrap()
                .set_len(0)
                .unwrap();
            let byte = std::hint::black_box(file.rest())[2 << 16];
            panic!("read {byte} past the end of a truncated file");
        }
        let output = std::process::Command::new(std::env::current_exe().unwrap())
            .args([
                "--exact",
                "mapped::tests::a_mapped_file_truncated_while_read_ends_the_process_with_status_2",
                "--test-threads=1",
            ])
            .env(TRUNCATING_CHILD, "1")
            .output()
            .unwrap();
        let stderr = String::from_utf8_lossy(&output.stderr);
        assert_eq!(output.status.code(), Some(2), "{stderr}");
        assert!(
            stderr.ends_with("error: the file was truncated while it was read\n"),
            "{stderr}"
        );
    }
}
