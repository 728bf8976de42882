//! SLIP framing as NSP uses it: every frame starts and ends with FEND (0xC0); inside,
//! 0xC0 is sent as `0xDB 0xDC` and 0xDB as `0xDB 0xDD`.

/// Frame delimiter.
pub const FEND: u8 = 0xC0;
/// Escape byte.
pub const FESC: u8 = 0xDB;
/// Escaped FEND (follows FESC).
pub const TFEND: u8 = 0xDC;
/// Escaped FESC (follows FESC).
pub const TFESC: u8 = 0xDD;

/// The output buffer is too small for the encoded frame.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub struct BufferTooSmall;

/// Writes escaped bytes into a slice.
#[derive(Debug)]
pub struct Encoder<'a> {
    out: &'a mut [u8],
    len: usize,
}

impl<'a> Encoder<'a> {
    /// Start a frame in `out` (writes the opening FEND).
    pub fn new(out: &'a mut [u8]) -> Result<Encoder<'a>, BufferTooSmall> {
        let mut e = Encoder { out, len: 0 };
        e.raw(FEND)?;
        Ok(e)
    }

    fn raw(&mut self, b: u8) -> Result<(), BufferTooSmall> {
        let slot = self.out.get_mut(self.len).ok_or(BufferTooSmall)?;
        *slot = b;
        self.len += 1;
        Ok(())
    }

    /// Append one body byte, escaped.
    pub fn byte(&mut self, b: u8) -> Result<(), BufferTooSmall> {
        match b {
            FEND => {
                self.raw(FESC)?;
                self.raw(TFEND)
            }
            FESC => {
                self.raw(FESC)?;
                self.raw(TFESC)
            }
            _ => self.raw(b),
        }
    }

    /// Append body bytes, escaped.
    pub fn bytes(&mut self, bs: &[u8]) -> Result<(), BufferTooSmall> {
        bs.iter().try_for_each(|&b| self.byte(b))
    }

    /// Close the frame (writes the closing FEND); returns the encoded length.
    pub fn finish(mut self) -> Result<usize, BufferTooSmall> {
        self.raw(FEND)?;
        Ok(self.len)
    }
}
