//! Star tracker: any READ_RESULT data decodes to a result or a typed error; a solution
//! is a unit quaternion with q4 ≥ 0. The same bytes as a raw reply go through the link.
#![no_main]

mod uart;

use libfuzzer_sys::fuzz_target;
use sensor_drivers::star_tracker::{
    QuaternionOrder, StarTracker, StarTrackerConfig, decode_result,
};

fuzz_target!(|data: &[u8]| {
    for order in [QuaternionOrder::ScalarFirst, QuaternionOrder::ScalarLast] {
        let cfg = StarTrackerConfig {
            order,
            ..StarTrackerConfig::default()
        };
        if let Ok(r) = decode_result::<()>(data, &cfg) {
            if let Some(a) = r.attitude {
                let n: f32 = a.q_eci_to_body.iter().map(|c| c * c).sum();
                assert!((n - 1.0).abs() < 1e-5 && a.q_eci_to_body[3] >= 0.0);
                assert!(a.rate_rad_s.iter().all(|x| x.is_finite()));
            }
        }
    }
    let uart = uart::FuzzUart {
        rx: data,
        chunk: 16,
        armed: false,
    };
    let mut t = StarTracker::new(uart, uart::NoDelay, StarTrackerConfig::default());
    let _ = t.read_result();
});
