//! A simulated SS-411 sun sensor: APP-COMMAND `[0x00, 0x4F]` takes a measurement,
//! APP-TELEMETRY channel 0 reads 0 when done, channel 6 returns the sun vector
//! (3 × f32 LE) with fit and geometry quality (i8), channel 14 the temperature (f32).

use std::cell::RefCell;
use std::rc::Rc;

use super::nsp::{Request, Responder};

const APP_TELEMETRY: u8 = 0x07;
const APP_COMMAND: u8 = 0x08;

/// What the sensor would see now.
#[derive(Debug, Clone, Copy, Default)]
pub struct SunScene {
    /// The sensor does not answer (a fault).
    pub dead: bool,
    /// The detector is saturated: it reports its boresight with full quality (a fault).
    pub blind: bool,
    /// True Sun direction in the sensor frame [unit]; the device applies its own errors
    /// when it measures.
    pub sun_s: [f64; 3],
    /// The spacecraft is in Earth's shadow.
    pub eclipse: bool,
    /// Temperature, °C.
    pub temperature_c: f64,
}

/// The device.
#[derive(Debug)]
pub struct Ss411Device {
    /// NSP address.
    pub address: u8,
    /// Field-of-view half angle, degrees.
    pub fov_deg: f64,
    /// The scene, set by the simulator each step.
    pub scene: Rc<RefCell<SunScene>>,
    measured: Option<SunScene>,
    errors: Option<SunErrors>,
}

/// A sensor's own errors, applied at each measurement.
#[derive(Debug)]
pub struct SunErrors {
    /// Fixed spatial error of the detector.
    pub map: crate::noise::SpatialError,
    /// White noise per axis, rad.
    pub white_rad: f64,
    /// The noise source.
    pub rng: rand::rngs::StdRng,
}

impl Ss411Device {
    /// A sensor at `address`.
    pub fn new(address: u8, fov_deg: f64, scene: Rc<RefCell<SunScene>>) -> Self {
        Ss411Device {
            address,
            fov_deg,
            scene,
            measured: None,
            errors: None,
        }
    }

    /// A sensor whose measurements carry `errors`.
    pub fn with_errors(mut self, errors: SunErrors) -> Self {
        self.errors = Some(errors);
        self
    }
}

impl Responder for Ss411Device {
    fn address(&self) -> u8 {
        self.address
    }

    fn respond(&mut self, req: &Request) -> Option<(bool, Vec<u8>)> {
        if self.scene.borrow().dead {
            return None;
        }
        match (req.mcf & 0x1F, req.data.as_slice()) {
            (APP_COMMAND, [0x00, 0x4F]) => {
                let mut m = *self.scene.borrow();
                if let Some(e) = self.errors.as_mut() {
                    let white = crate::noise::randn3(&mut e.rng) * e.white_rad;
                    m.sun_s = e
                        .map
                        .apply(&crate::truth::math::V3::from(m.sun_s), (white.x, white.y))
                        .into();
                }
                self.measured = Some(m);
                Some((true, vec![]))
            }
            (APP_TELEMETRY, [0]) => Some((true, vec![0, 0])),
            (APP_TELEMETRY, [6]) => {
                let m = self.measured.unwrap_or_default();
                let visible = !m.eclipse && m.sun_s[2] >= self.fov_deg.to_radians().cos();
                // No sun: a zero vector and the lowest qualities.
                let (v, fit, geo) = if m.blind {
                    ([0.0, 0.0, 1.0], 100i8, 100i8)
                } else if visible {
                    (m.sun_s, 100i8, 100i8)
                } else {
                    ([0.0; 3], -128, -128)
                };
                let mut d = vec![6u8];
                for c in v {
                    d.extend((c as f32).to_le_bytes());
                }
                d.push(fit as u8);
                d.push(geo as u8);
                Some((true, d))
            }
            (APP_TELEMETRY, [14]) => {
                let mut d = vec![14u8];
                d.extend((self.scene.borrow().temperature_c as f32).to_le_bytes());
                Some((true, d))
            }
            _ => Some((false, vec![])),
        }
    }
}
