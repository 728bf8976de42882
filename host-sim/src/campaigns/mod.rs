//! Many runs at once: the Monte Carlo, the fault campaign, the multi-day soak, and the
//! processor-in-the-loop run compared with the host build.

pub mod fault_campaign;
pub mod montecarlo;
pub mod pil;
pub mod soak;
