//! Why a run could not be made: the one error type of the simulator's library.

/// Why a run could not be made.
#[derive(Debug)]
pub enum SimError {
    /// The scenario is inconsistent.
    Scenario(String),
    /// A driver refused the simulated device (a wire-format mismatch).
    Driver(String),
    /// The filter refused an input it should have taken.
    Filter(String),
    /// A field model failed.
    Field(String),
    /// Writing output files failed.
    Io(std::io::Error),
    /// The emulated board (processor in the loop) could not be started or stopped
    /// answering.
    Pil(String),
    /// A device model received something a correct driver never sends
    /// ([`crate::wire::ProtocolLog`]).
    Protocol(String),
}

impl std::fmt::Display for SimError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            SimError::Scenario(s) => write!(f, "scenario: {s}"),
            SimError::Driver(s) => write!(f, "driver: {s}"),
            SimError::Filter(s) => write!(f, "filter: {s}"),
            SimError::Field(s) => write!(f, "field model: {s}"),
            SimError::Io(e) => write!(f, "output: {e}"),
            SimError::Pil(s) => write!(f, "processor in the loop: {s}"),
            SimError::Protocol(s) => write!(f, "protocol violation at the device: {s}"),
        }
    }
}

impl std::error::Error for SimError {}

impl From<std::io::Error> for SimError {
    fn from(e: std::io::Error) -> Self {
        SimError::Io(e)
    }
}
