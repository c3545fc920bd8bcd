//! Reading text input line by line within fixed bounds (INTERFACE.md
//! "Measured data"): a line longer than [`MAX_LINE`] bytes and a NUL byte ("binary
//! data") are errors at the line where they occur, found before the rest of the file is
//! read, so `/dev/zero`, a sparse file or a file with one enormous line fails at once and
//! in bounded memory (about [`MAX_LINE`] plus one read chunk). Lines end at `\n`, `\r\n`
//! or a lone `\r`; the terminator is not part of the line.
//!
//! Non-regular files (character devices, FIFOs, `/dev/stdin`) are read with the same
//! bounds rather than refused: a pipe of good data reads as a file does, and a device of
//! zeros is refused at line 1. A directory is refused when it is opened.

use std::fs::File;
use std::io::{ErrorKind, Read};
use std::path::Path;

use crate::error::ReadError;

/// The longest line accepted, bytes (1 MiB).
pub const MAX_LINE: usize = 1 << 20;

/// At most this many characters of bad input are quoted in a message.
pub const QUOTE_CHARS: usize = 80;

/// `bytes` quoted for a message: at most [`QUOTE_CHARS`] characters (lossy UTF-8,
/// control characters escaped), with an ellipsis when cut.
pub fn quote(bytes: &[u8]) -> String {
    quote_str(&String::from_utf8_lossy(&bytes[..bytes.len().min(4 * QUOTE_CHARS)]), bytes.len() > 4 * QUOTE_CHARS)
}

/// [`quote`] for text.
pub fn quote_text(s: &str) -> String {
    quote_str(s, false)
}

fn quote_str(s: &str, cut: bool) -> String {
    let mut chars = s.chars();
    let head: String = chars.by_ref().take(QUOTE_CHARS).collect();
    let more = cut || chars.next().is_some();
    let q = format!("{head:?}");
    if more { format!("{}…\"", &q[..q.len() - 1]) } else { q }
}

/// Open `path` for reading; errors name the file. A directory is refused.
pub(crate) fn open(path: &Path, name: &str) -> Result<File, ReadError> {
    let file = File::open(path).map_err(|e| ReadError::Io { path: name.to_owned(), msg: e.to_string() })?;
    if file.metadata().is_ok_and(|m| m.is_dir()) {
        return Err(ReadError::file(name, "is a folder, not a data file"));
    }
    Ok(file)
}

/// A bounded line reader over any byte source.
pub(crate) struct LineReader<'p, R> {
    path: &'p str,
    src: R,
    buf: Vec<u8>,
    /// Unconsumed bytes are `buf[start..end]`.
    start: usize,
    end: usize,
    eof: bool,
    /// Number of the last line returned (1-based).
    line: u64,
    /// Index in `buf` of the first NUL byte not yet reported.
    nul: Option<usize>,
    chunk: usize,
    /// Bytes dropped from the front of `buf` so far.
    dropped: u64,
    lone_cr: bool,
}

impl<'p> LineReader<'p, std::io::Empty> {
    /// A reader of the lines in `bytes`, without copying them.
    pub(crate) fn from_vec(path: &'p str, bytes: Vec<u8>) -> Self {
        let mut r = LineReader::new(path, std::io::empty(), 64);
        r.nul = memchr::memchr(0, &bytes);
        r.end = bytes.len();
        r.buf = bytes;
        r.eof = true;
        r
    }

    /// The bytes back, for reuse.
    pub(crate) fn into_vec(self) -> Vec<u8> {
        self.buf
    }
}

impl<'p, R: Read> LineReader<'p, R> {
    /// `chunk` bytes are read at a time.
    pub(crate) fn new(path: &'p str, src: R, chunk: usize) -> Self {
        LineReader {
            path,
            src,
            buf: Vec::new(),
            start: 0,
            end: 0,
            eof: false,
            line: 0,
            nul: None,
            chunk: chunk.max(64),
            dropped: 0,
            lone_cr: false,
        }
    }

    /// Number of the last line returned.
    pub(crate) fn line_number(&self) -> u64 {
        self.line
    }

    /// Bytes consumed so far (lines returned and their terminators).
    pub(crate) fn consumed(&self) -> u64 {
        self.dropped + self.start as u64
    }

    /// The next line without its terminator, with its 1-based number; `None` at the end.
    pub(crate) fn next_line(&mut self) -> Result<Option<(u64, &[u8])>, ReadError> {
        // Bytes after `start` already searched for a terminator.
        let mut searched = 0;
        loop {
            let at = self.start + searched;
            if let Some(i) = memchr::memchr2(b'\n', b'\r', &self.buf[at..self.end]) {
                let term = at + i;
                let next = if self.buf[term] == b'\r' {
                    if term + 1 < self.end {
                        if self.buf[term + 1] == b'\n' {
                            term + 2
                        } else {
                            self.lone_cr = true;
                            term + 1
                        }
                    } else if self.eof {
                        self.lone_cr = true;
                        term + 1
                    } else {
                        // A `\r` at the end of the buffer: is a `\n` next?
                        searched = term - self.start;
                        self.fill()?;
                        continue;
                    }
                } else {
                    term + 1
                };
                let s = self.start;
                self.check(s, term)?;
                self.start = next;
                self.line += 1;
                return Ok(Some((self.line, &self.buf[s..term])));
            }
            searched = self.end - self.start;
            if self.eof {
                if self.start == self.end {
                    return Ok(None);
                }
                let (s, e) = (self.start, self.end);
                self.check(s, e)?;
                self.start = e;
                self.line += 1;
                return Ok(Some((self.line, &self.buf[s..e])));
            }
            // Fail fast on a partial line: binary data or already too long.
            let (s, e) = (self.start, self.end);
            self.check(s, e)?;
            self.fill()?;
        }
    }

    /// The next block of whole lines, unchecked, into `block` (false at the end of the
    /// input): the unconsumed bytes up to and
    /// including the last `\n` among the first `max` of them, or, when there is none, up
    /// to the end of the line that runs past them (everything left at the end of the
    /// input). A line over [`MAX_LINE`] bytes is cut after that many, for the caller's own
    /// reader of the block to report. Lines are not counted: the caller reads each block
    /// with a reader of its own, and must not mix this with [`LineReader::next_line`].
    /// Memory: about `max` plus [`MAX_LINE`] plus one chunk.
    pub(crate) fn take_block(&mut self, max: usize, block: &mut Vec<u8>) -> Result<bool, ReadError> {
        // Whole blocks at a time from here on.
        self.chunk = self.chunk.max(max);
        while self.end - self.start < max && !self.eof {
            self.fill()?;
        }
        if self.start == self.end {
            return Ok(false);
        }
        let window = (self.end - self.start).min(max);
        let cut = if self.eof && self.end - self.start <= max {
            window
        } else if let Some(i) = memchr::memrchr(b'\n', &self.buf[self.start..self.start + window]) {
            i + 1
        } else {
            // One line longer than the window: on to its end.
            let mut from = window;
            loop {
                if let Some(i) = memchr::memchr2(b'\n', b'\r', &self.buf[self.start + from..self.end]) {
                    let at = self.start + from + i;
                    if self.buf[at] == b'\n' {
                        break at + 1 - self.start;
                    }
                    // A lone `\r` ends a line too; `\r\n` ends at the `\n`.
                    if at + 1 < self.end {
                        if self.buf[at + 1] != b'\n' {
                            break at + 1 - self.start;
                        }
                        from = at + 1 - self.start;
                        continue;
                    }
                }
                if self.eof || self.end - self.start > max + MAX_LINE {
                    break self.end - self.start;
                }
                from = (self.end - self.start).saturating_sub(1);
                self.fill()?;
            }
        };
        block.clear();
        block.extend_from_slice(&self.buf[self.start..self.start + cut]);
        self.start += cut;
        Ok(true)
    }

    /// The bytes read but not yet consumed, for a caller that parses whole lines straight
    /// from the buffer ([`LineReader::skip`] consumes them). Only the caller's own checks
    /// apply to what it takes: it must take no NUL byte, no line over [`MAX_LINE`] bytes,
    /// and only lines ended by `\n` or `\r\n`.
    pub(crate) fn buffered(&self) -> &[u8] {
        &self.buf[self.start..self.end]
    }

    /// Consume the first `bytes` of [`LineReader::buffered`], which hold `lines` whole
    /// lines with their terminators.
    pub(crate) fn skip(&mut self, bytes: usize, lines: u64) {
        debug_assert!(self.start + bytes <= self.end);
        debug_assert!(self.nul.is_none_or(|p| p >= self.start + bytes));
        self.start += bytes;
        self.line += lines;
    }

    /// Whether a line so far ended in a lone `\r` (old Mac files).
    pub(crate) fn saw_lone_cr(&self) -> bool {
        self.lone_cr
    }

    /// The line `buf[s..e]` (the next one, number `line + 1`) is text within bounds.
    fn check(&mut self, s: usize, e: usize) -> Result<(), ReadError> {
        let n = self.line + 1;
        if self.nul.is_some_and(|p| p >= s && p < e) {
            return Err(ReadError::line(
                self.path,
                n,
                "binary data (a NUL byte): not a text file (expected a CSV or .ddf text file)",
            ));
        }
        if e - s > MAX_LINE {
            return Err(ReadError::line(
                self.path,
                n,
                format!(
                    "line is longer than {} bytes (1 MiB), the limit; it starts {}",
                    MAX_LINE,
                    quote(&self.buf[s..s + 4 * QUOTE_CHARS])
                ),
            ));
        }
        Ok(())
    }

    /// Read one more chunk, keeping the unconsumed bytes.
    fn fill(&mut self) -> Result<(), ReadError> {
        if self.start > 0 {
            self.dropped += self.start as u64;
            self.buf.copy_within(self.start..self.end, 0);
            self.nul = self.nul.and_then(|p| p.checked_sub(self.start));
            self.end -= self.start;
            self.start = 0;
        }
        if self.buf.len() < self.end + self.chunk {
            self.buf.resize(self.end + self.chunk, 0);
        }
        let n = loop {
            match self.src.read(&mut self.buf[self.end..]) {
                Ok(n) => break n,
                Err(e) if e.kind() == ErrorKind::Interrupted => continue,
                Err(e) => {
                    return Err(ReadError::Io {
                        path: self.path.to_owned(),
                        msg: format!("read error after line {}: {e}", self.line),
                    });
                }
            }
        };
        if n == 0 {
            self.eof = true;
        } else {
            if self.nul.is_none() {
                self.nul = memchr::memchr(0, &self.buf[self.end..self.end + n]).map(|i| self.end + i);
            }
            self.end += n;
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn lines(text: &[u8], chunk: usize) -> Result<Vec<(u64, Vec<u8>)>, ReadError> {
        let mut r = LineReader::new("x", text, chunk);
        let mut out = Vec::new();
        while let Some((n, l)) = r.next_line()? {
            out.push((n, l.to_vec()));
        }
        Ok(out)
    }

    #[test]
    fn terminators_and_chunk_boundaries() {
        let text = b"a,b\r\nc\rd\n\ne";
        for chunk in [64, 65, 100, 4096] {
            let got = lines(text, chunk).unwrap();
            let want: Vec<(u64, Vec<u8>)> =
                vec![(1, b"a,b".to_vec()), (2, b"c".to_vec()), (3, b"d".to_vec()), (4, vec![]), (5, b"e".to_vec())];
            assert_eq!(got, want, "chunk {chunk}");
        }
        // `\r\n` split across two reads.
        let mut t = vec![b'x'; 63];
        t.extend_from_slice(b"\r\ny");
        assert_eq!(lines(&t, 64).unwrap().len(), 2);
    }

    #[test]
    fn nul_and_long_lines_are_errors_at_their_line() {
        let e = lines(b"ok\nbad\0line\n", 64).unwrap_err().to_string();
        assert!(e.contains("line 2") && e.contains("binary"), "{e}");
        let long = vec![b'7'; MAX_LINE + 10];
        let e = lines(&long, 1 << 16).unwrap_err().to_string();
        assert!(e.contains("line 1") && e.contains("longer") && e.len() < 300, "{e}");
    }

    #[test]
    fn quotes_are_short() {
        assert_eq!(quote(b"abc"), "\"abc\"");
        let q = quote(&[b'z'; 10_000]);
        assert!(q.ends_with("…\"") && q.chars().count() == QUOTE_CHARS + 3, "{q}");
        assert_eq!(quote_text("a\tb"), "\"a\\tb\"");
    }
}
