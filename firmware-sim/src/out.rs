//! Output without allocation: buffered standard output over a fixed array,
//! and a counter, so that a record's length can be written before its
//! payload without holding the payload anywhere (each payload is produced
//! twice, deterministically: once counted, once sent).

use core::fmt;

use crate::rt;

/// A 1 KiB write buffer in front of a file descriptor.
pub struct Out {
    fd: usize,
    buf: [u8; 1024],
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
            buf: [0; 1024],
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

/// Postcard serialises straight into the output.
impl postcard::ser_flavors::Flavor for &mut Out {
    type Output = ();

    fn try_push(&mut self, data: u8) -> postcard::Result<()> {
        self.push(&[data]).map_err(|_| postcard::Error::SerializeBufferFull)
    }

    fn try_extend(&mut self, data: &[u8]) -> postcard::Result<()> {
        self.push(data).map_err(|_| postcard::Error::SerializeBufferFull)
    }

    fn finalize(self) -> postcard::Result<()> {
        Ok(())
    }
}

/// Counts the bytes written to it (text or postcard) and keeps none.
#[derive(Default)]
pub struct Counter {
    /// Bytes so far.
    pub bytes: usize,
}

impl fmt::Write for Counter {
    fn write_str(&mut self, s: &str) -> fmt::Result {
        self.bytes += s.len();
        Ok(())
    }
}

impl postcard::ser_flavors::Flavor for &mut Counter {
    type Output = ();

    fn try_push(&mut self, _: u8) -> postcard::Result<()> {
        self.bytes += 1;
        Ok(())
    }

    fn try_extend(&mut self, data: &[u8]) -> postcard::Result<()> {
        self.bytes += data.len();
        Ok(())
    }

    fn finalize(self) -> postcard::Result<()> {
        Ok(())
    }
}
