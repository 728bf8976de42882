//! The spacecraft as the closed loop sees it: GPS and command bytes in, one tick per
//! step, telemetry out, and what the simulator scores besides the telemetry (the
//! filter's full covariance, the NIS of each fused measurement, the measurements the
//! drivers decoded). Two implementations fly the same application: [`OnHost`], the
//! application compiled for this machine on the simulated devices, and
//! [`crate::pil::Pil`], the release firmware inside QEMU.
//!
//! Both hand the application its inputs in the flight firmware's order: the GPS bytes,
//! then the command bytes, then the tick.

use ekf_core::{Measurement, SensorId};
use flight::app::TickSummary;
use flight::pil::Counts;

use crate::onboard::{SimApp, SimHardware};
use crate::record::SimError;

/// The filter's attitude estimate and covariance at the end of a tick.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct FilterView {
    /// Filter time, µs.
    pub t_us: u64,
    /// Attitude ECI → body, scalar last.
    pub q: [f32; 4],
    /// Error-state covariance (attitude about the body axes, bias).
    pub p: [[f32; 6]; 6],
}

/// A spacecraft the loop can fly.
pub trait Spacecraft {
    /// Bytes from the GPS receiver, handed over at the next tick.
    fn gps(&mut self, bytes: &[u8]);
    /// Telecommand bytes from the ground, handed over at the next tick.
    fn uplink(&mut self, bytes: &[u8]);
    /// One tick at board time `now_us`; the telemetry it sent is appended to
    /// `downlink`.
    fn tick(&mut self, now_us: u64, downlink: &mut Vec<u8>) -> Result<TickSummary, SimError>;
    /// Re-initialise the filter (a start further off than the first fix).
    fn init_attitude(&mut self, q: [f32; 4], bias: [f32; 3], t_us: u64) -> Result<(), SimError>;
    /// The filter after the last tick, once initialised.
    fn filter(&self) -> Option<FilterView>;
    /// NIS of each measurement the last tick fused.
    fn fused_nis(&self) -> Vec<(SensorId, f32)>;
    /// The measurements the last tick offered the filter.
    fn measurements(&self) -> Vec<Measurement>;
    /// The last gyro sample as the driver decoded it, where the loop can see it.
    fn gyro(&self) -> Option<[f32; 3]> {
        None
    }
    /// Fused and gated counts so far: star tracker, vector slots 0, 1, 2.
    fn counts(&self) -> [Counts; 4];
    /// Instructions the last tick took, where they are counted (under QEMU).
    fn instructions(&self) -> Option<u32> {
        None
    }
}

/// The application compiled for the host, on the simulated devices.
pub struct OnHost<'a> {
    app: SimApp,
    hw: SimHardware<'a>,
    gps: Vec<u8>,
    uplink: Vec<u8>,
    updated: bool,
    tap: Option<crate::raw::Tap>,
}

impl std::fmt::Debug for OnHost<'_> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("OnHost")
            .field("mode", &self.app.mode())
            .finish_non_exhaustive()
    }
}

impl<'a> OnHost<'a> {
    /// `app` on `hw`.
    pub fn new(app: SimApp, hw: SimHardware<'a>) -> OnHost<'a> {
        OnHost {
            app,
            hw,
            gps: Vec::new(),
            uplink: Vec::new(),
            updated: false,
            tap: None,
        }
    }

    /// Record the bytes handed over and each tick into `tap` (with the devices'
    /// traffic, which their [`crate::raw::Tapped`] wrappers record).
    #[must_use]
    pub fn recording(mut self, tap: crate::raw::Tap) -> OnHost<'a> {
        self.tap = Some(tap);
        self
    }
}

impl Spacecraft for OnHost<'_> {
    fn gps(&mut self, bytes: &[u8]) {
        self.gps.extend_from_slice(bytes);
    }

    fn uplink(&mut self, bytes: &[u8]) {
        self.uplink.extend_from_slice(bytes);
    }

    fn tick(&mut self, now_us: u64, downlink: &mut Vec<u8>) -> Result<TickSummary, SimError> {
        if let Some(tap) = &self.tap {
            use crate::raw::Stream;
            let mut log = tap.borrow_mut();
            log.now_us = now_us;
            if !self.gps.is_empty() {
                log.push(Stream::Gps, &[], &self.gps);
            }
            if !self.uplink.is_empty() {
                log.push(Stream::Uplink, &[], &self.uplink);
            }
            log.push(Stream::Tick, &[], &[]);
        }
        if !self.gps.is_empty() {
            self.app.gps_rx(now_us, &self.gps);
            self.gps.clear();
        }
        if !self.uplink.is_empty() {
            self.app.uplink_rx(now_us, &self.uplink, downlink);
            self.uplink.clear();
        }
        let s = self.app.tick(now_us, &mut self.hw, downlink);
        self.updated = s.updated;
        Ok(s)
    }

    fn init_attitude(&mut self, q: [f32; 4], bias: [f32; 3], t_us: u64) -> Result<(), SimError> {
        self.app
            .init_attitude(q, bias, t_us)
            .map_err(|e| SimError::Filter(format!("init: {e:?}")))
    }

    fn filter(&self) -> Option<FilterView> {
        let f = self.app.filter();
        let e = f.estimate()?;
        Some(FilterView {
            t_us: e.t_us,
            q: e.q_eci_to_body,
            p: f.covariance()?,
        })
    }

    fn fused_nis(&self) -> Vec<(SensorId, f32)> {
        if !self.updated {
            return Vec::new();
        }
        self.app
            .last_report()
            .statuses()
            .iter()
            .filter(|s| s.is_fused())
            .map(|s| (s.sensor, s.nis))
            .collect()
    }

    fn measurements(&self) -> Vec<Measurement> {
        self.app.last_measurements().to_vec()
    }

    fn gyro(&self) -> Option<[f32; 3]> {
        Some(self.app.last_gyro())
    }

    fn counts(&self) -> [Counts; 4] {
        let h = self.app.filter().health();
        let c = |s: &ekf_core::SensorHealth| Counts {
            fused: s.fused,
            gated: s.gated,
        };
        [
            c(&h.star),
            c(&h.vector[0]),
            c(&h.vector[1]),
            c(&h.vector[2]),
        ]
    }
}
