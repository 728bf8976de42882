//! A UART whose receive side is the fuzzer's bytes, delivered after each request.

#[derive(Debug)]
pub struct FuzzUart<'a> {
    pub rx: &'a [u8],
    pub chunk: usize,
    pub armed: bool,
}

#[derive(Debug)]
pub struct Never;

impl embedded_io::Error for Never {
    fn kind(&self) -> embedded_io::ErrorKind {
        embedded_io::ErrorKind::Other
    }
}

impl embedded_io::ErrorType for FuzzUart<'_> {
    type Error = Never;
}

impl embedded_io::Read for FuzzUart<'_> {
    fn read(&mut self, buf: &mut [u8]) -> Result<usize, Never> {
        if !self.armed {
            return Ok(0);
        }
        let n = self.chunk.max(1).min(buf.len()).min(self.rx.len());
        buf[..n].copy_from_slice(&self.rx[..n]);
        self.rx = &self.rx[n..];
        Ok(n)
    }
}

impl embedded_io::ReadReady for FuzzUart<'_> {
    fn read_ready(&mut self) -> Result<bool, Never> {
        Ok(self.armed && !self.rx.is_empty())
    }
}

impl embedded_io::Write for FuzzUart<'_> {
    fn write(&mut self, buf: &[u8]) -> Result<usize, Never> {
        Ok(buf.len())
    }

    fn flush(&mut self) -> Result<(), Never> {
        self.armed = true;
        Ok(())
    }
}

pub struct NoDelay;

impl embedded_hal::delay::DelayNs for NoDelay {
    fn delay_ns(&mut self, _ns: u32) {}
}
