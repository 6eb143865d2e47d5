//! Buffered standard output over a fixed array (no allocation).

use core::fmt;

use crate::rt;

/// A 4 KiB write buffer in front of a file descriptor.
pub struct Out {
    fd: usize,
    buf: [u8; 4096],
    len: usize,
}

/// Writing to the descriptor failed.
#[derive(Debug)]
pub struct WriteError;

impl Out {
    /// Buffered standard output.
    pub const fn stdout() -> Out {
        Out {
            fd: 1,
            buf: [0; 4096],
            len: 0,
        }
    }

    /// Appends bytes, flushing whenever the buffer fills.
    pub fn push(&mut self, mut bytes: &[u8]) -> Result<(), WriteError> {
        while !bytes.is_empty() {
            if self.len == self.buf.len() {
                self.flush()?;
            }
            let n = bytes.len().min(self.buf.len() - self.len);
            self.buf[self.len..self.len + n].copy_from_slice(&bytes[..n]);
            self.len += n;
            bytes = &bytes[n..];
        }
        Ok(())
    }

    /// Writes out what is buffered.
    pub fn flush(&mut self) -> Result<(), WriteError> {
        let ok = rt::write_all(self.fd, &self.buf[..self.len]);
        self.len = 0;
        if ok {
            Ok(())
        } else {
            Err(WriteError)
        }
    }
}

impl fmt::Write for Out {
    fn write_str(&mut self, s: &str) -> fmt::Result {
        self.push(s.as_bytes()).map_err(|_| fmt::Error)
    }
}

/// `fmt::Write` into a byte slice; fails (without writing) when full.
pub struct SliceWriter<'a> {
    buf: &'a mut [u8],
    len: usize,
}

impl<'a> SliceWriter<'a> {
    /// A writer at the start of `buf`.
    pub fn new(buf: &'a mut [u8]) -> SliceWriter<'a> {
        SliceWriter { buf, len: 0 }
    }

    /// Bytes written.
    pub fn len(&self) -> usize {
        self.len
    }
}

impl fmt::Write for SliceWriter<'_> {
    fn write_str(&mut self, s: &str) -> fmt::Result {
        let end = self.len + s.len();
        if end > self.buf.len() {
            return Err(fmt::Error);
        }
        self.buf[self.len..end].copy_from_slice(s.as_bytes());
        self.len = end;
        Ok(())
    }
}
