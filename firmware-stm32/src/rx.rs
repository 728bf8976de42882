//! The receive side of the board's USARTs, shared by the flight and the
//! processor-in-the-loop builds: the interrupt's drain of the data register into a
//! ring, and the tick's drain of a ring into a buffer.

use heapless::spsc::Consumer;
use sensor_drivers::uart::RxFeeder;
use stm32f4xx_hal::serial::{self, Rx};

/// Move every byte the USART holds into its ring (the receive interrupt).
pub fn take_bytes<U: serial::Instance>(rx: &mut Rx<U>, feed: &mut RxFeeder<'static>) {
    loop {
        match embedded_hal_nb::serial::Read::read(rx) {
            Ok(b) => feed.byte(b),
            Err(nb::Error::WouldBlock) => break,
            Err(nb::Error::Other(serial::Error::Overrun)) => feed.overrun(),
            // Framing, noise or parity: the byte is bad; the frame's CRC refuses it.
            Err(nb::Error::Other(_)) => {}
        }
    }
}

/// Move up to `buf.len()` bytes from the ring into `buf`; how many.
pub fn dequeue_into(q: &mut Consumer<'static, u8>, buf: &mut [u8]) -> usize {
    let mut n = 0;
    while n < buf.len() {
        match q.dequeue() {
            Some(b) => {
                buf[n] = b;
                n += 1;
            }
            None => break,
        }
    }
    n
}
