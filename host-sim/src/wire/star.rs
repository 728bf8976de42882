//! A simulated ST-16-class star tracker: READ_RESULT returns sequence (u32), return
//! code (u32), attitude (4 × f64, scalar first), rate (3 × f64, rad/s) and the image
//! epoch (f64, s), little-endian.

use std::cell::RefCell;
use std::rc::Rc;

use super::nsp::{Request, Responder};

const READ_RESULT: u8 = 0x0D;

/// The latest solution the tracker holds.
#[derive(Debug, Clone, Copy)]
pub struct StarSolution {
    /// ECI → tracker quaternion, scalar last, errors included.
    pub q: [f64; 4],
    /// Rate in tracker axes, rad/s.
    pub rate_rad_s: [f64; 3],
    /// When the image was taken, s.
    pub epoch_s: f64,
    /// The solution is valid.
    pub valid: bool,
    /// The image's sequence number (one per image, as the tracker counts them).
    pub sequence: u32,
}

/// The device.
#[derive(Debug)]
pub struct StarDevice {
    /// NSP address.
    pub address: u8,
    /// Send the scalar part first (the configured wire order).
    pub scalar_first: bool,
    /// The solution, set by the simulator.
    pub solution: Rc<RefCell<Option<StarSolution>>>,
}

impl StarDevice {
    /// A tracker at `address`.
    pub fn new(
        address: u8,
        scalar_first: bool,
        solution: Rc<RefCell<Option<StarSolution>>>,
    ) -> Self {
        StarDevice {
            address,
            scalar_first,
            solution,
        }
    }
}

impl Responder for StarDevice {
    fn address(&self) -> u8 {
        self.address
    }

    fn respond(&mut self, req: &Request) -> Option<(bool, Vec<u8>)> {
        if req.mcf & 0x1F != READ_RESULT {
            return Some((false, vec![]));
        }
        let s = (*self.solution.borrow())?;
        // 0x40 consistent solution, 0x10 full processing, 0x0C image success.
        let code: u32 = if s.valid { 0x5C } else { 0x0C };
        let q = if self.scalar_first {
            [s.q[3], s.q[0], s.q[1], s.q[2]]
        } else {
            s.q
        };
        let mut d = Vec::with_capacity(0x48);
        d.extend(s.sequence.to_le_bytes());
        d.extend(code.to_le_bytes());
        for c in q {
            d.extend(c.to_le_bytes());
        }
        for c in s.rate_rad_s {
            d.extend(c.to_le_bytes());
        }
        d.extend(s.epoch_s.to_le_bytes());
        Some((true, d))
    }
}
