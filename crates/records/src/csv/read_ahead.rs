//! The input read ahead on a thread of its own, in chunks that end at line ends.

use std::io::Read;

/// Bytes per read of [`ReadAhead`].
pub(super) const READ_AHEAD_BYTES: usize = 1 << 20;

/// A reader that reads ahead, on a thread of its own, into a chunk or two of
/// [`READ_AHEAD_BYTES`]: the copy out of the kernel (or the wait on a pipe) overlaps the
/// parsing of the text before it. Chunks go back to the thread to be filled again.
///
/// A chunk ends at a line end where it can: the partial line after the chunk's last line
/// end starts the next chunk instead (a line longer than a chunk is sent as it is). A reader
/// that has used up its text can then take a whole chunk as its text, without a copy
/// ([`take_chunk`](Self::take_chunk)).
///
/// Dropped, it disconnects from the thread, which then stops at its next read or send; with
/// `wait` it also waits for the thread to end (for a reader whose reads return: a file, bytes
/// in memory), so that no thread outlives the stream. Without, the thread is left to end on
/// its own, as it must be on a pipe that may never deliver another byte.
pub(super) struct ReadAhead {
    chunks: std::sync::mpsc::Receiver<std::io::Result<Vec<u8>>>,
    spare: std::sync::mpsc::Sender<Vec<u8>>,
    current: Vec<u8>,
    position: usize,
    ended: bool,
    thread: Option<std::thread::JoinHandle<()>>,
    wait: bool,
}

impl Drop for ReadAhead {
    fn drop(&mut self) {
        if !self.wait {
            return;
        }
        // Disconnect first: a send the thread is blocked in fails, and it stops.
        let (_, disconnected) = std::sync::mpsc::sync_channel(0);
        drop(std::mem::replace(&mut self.chunks, disconnected));
        if let Some(thread) = self.thread.take() {
            // A panic of the reader's own code has nothing left to report to.
            let _ = thread.join();
        }
    }
}

impl ReadAhead {
    pub(super) fn new(mut reader: Box<dyn Read + Send>, wait: bool) -> Self {
        let (sender, chunks) = std::sync::mpsc::sync_channel(1);
        let (spare, returned) = std::sync::mpsc::channel::<Vec<u8>>();
        // The thread ends at the end of the input, at an error, or when the stream is
        // dropped (its next send fails); on an endless pipe it waits in `read` until the
        // process exits.
        let thread = std::thread::spawn(move || {
            // The partial line at the end of the last chunk read.
            let mut carry: Vec<u8> = Vec::new();
            loop {
                let mut chunk = returned
                    .try_recv()
                    .unwrap_or_else(|_| Vec::with_capacity(READ_AHEAD_BYTES + (1 << 16)));
                chunk.clear();
                chunk.append(&mut carry);
                let read = (&mut reader)
                    .take(READ_AHEAD_BYTES as u64)
                    .read_to_end(&mut chunk);
                let last = match read {
                    // The end of the input: what was carried goes first, on its own, then
                    // an empty chunk says that this was all.
                    Ok(0) => chunk.is_empty(),
                    Ok(_) => {
                        if let Some(end) = chunk.iter().rposition(|&b| b == b'\n') {
                            carry.extend_from_slice(&chunk[end + 1..]);
                            chunk.truncate(end + 1);
                        }
                        false
                    }
                    Err(_) => true,
                };
                if sender.send(read.map(|_| chunk)).is_err() || last {
                    break;
                }
            }
        });
        ReadAhead {
            chunks,
            spare,
            current: Vec::new(),
            position: 0,
            ended: false,
            thread: Some(thread),
            wait,
        }
    }

    /// Whether the chunk [`append_to`](Self::append_to) reads from is used up, so that the
    /// next one can be taken whole.
    pub(super) fn between_chunks(&self) -> bool {
        self.position == self.current.len()
    }

    /// Make the next chunk `text` (which must be empty), without copying it; its length, 0
    /// only at the end of the input. The old buffer of `text` goes back to the thread.
    pub(super) fn take_chunk(&mut self, text: &mut Vec<u8>) -> std::io::Result<usize> {
        debug_assert!(text.is_empty() && self.between_chunks());
        if self.ended {
            return Ok(0);
        }
        match self.chunks.recv() {
            Ok(Ok(chunk)) => {
                self.ended = chunk.is_empty();
                let used = std::mem::replace(text, chunk);
                // The thread may have ended already; the buffer is then dropped.
                let _ = self.spare.send(used);
                Ok(text.len())
            }
            Ok(Err(error)) => {
                self.ended = true;
                Err(error)
            }
            Err(_) => {
                self.ended = true;
                Err(std::io::Error::other("the reading thread stopped"))
            }
        }
    }

    /// Append up to `max` bytes to `text`; 0 only at the end of the input.
    pub(super) fn append_to(&mut self, text: &mut Vec<u8>, max: usize) -> std::io::Result<usize> {
        while self.position == self.current.len() {
            if self.ended {
                return Ok(0);
            }
            match self.chunks.recv() {
                Ok(Ok(chunk)) => {
                    self.ended = chunk.is_empty();
                    let used = std::mem::replace(&mut self.current, chunk);
                    // The thread may have ended already; the chunk is then dropped.
                    let _ = self.spare.send(used);
                    self.position = 0;
                }
                Ok(Err(error)) => {
                    self.ended = true;
                    return Err(error);
                }
                Err(_) => {
                    self.ended = true;
                    return Err(std::io::Error::other("the reading thread stopped"));
                }
            }
        }
        let available = &self.current[self.position..];
        let count = available.len().min(max.max(1));
        text.extend_from_slice(&available[..count]);
        self.position += count;
        Ok(count)
    }
}
