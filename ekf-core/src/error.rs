//! Typed errors. Every public entry point returns one of these instead of panicking.

/// A configuration figure is out of range.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
#[non_exhaustive]
pub enum ConfigError {
    /// σv or σu is negative or not finite.
    GyroNoise,
    /// A star-tracker σ is not positive and finite.
    StarSigma,
    /// The star-tracker mounting is not a proper rotation (orthonormal, det +1, to 1e-4).
    StarMounting,
    /// A vector sensor's σ is not positive and finite.
    VectorSigma {
        /// The sensor slot.
        slot: u8,
    },
    /// A mounting matrix is not a proper rotation (orthonormal, det +1, to 1e-4).
    Mounting {
        /// The sensor slot.
        slot: u8,
    },
    /// A vector sensor's correlated-error σ or correlation time is not positive and
    /// finite.
    Correlated {
        /// The sensor slot.
        slot: u8,
    },
    /// More than [`crate::MAX_CORRELATED`] vector sensors have a correlated error.
    TooManyCorrelated,
    /// The vector-sensor slot is not configured (or does not exist).
    UnconfiguredSlot {
        /// The sensor slot.
        slot: u8,
    },
    /// An initial 1σ is not positive and finite.
    InitialSigma,
    /// The gate probability is not in (0, 1], or the divergence count is zero.
    Gate,
    /// Latency, rate or step limit out of range (latency and step at most 60 s).
    Limits,
    /// A covariance floor or ceiling is not positive and finite, or a floor is above
    /// its ceiling.
    Floor,
}

/// Why an input was refused. When a call returns an error the filter state is exactly
/// what it was before the call.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
#[non_exhaustive]
pub enum FilterError {
    /// The filter has not been initialised yet.
    NotInitialised,
    /// An input held NaN or ±Inf.
    NonFinite,
    /// A vector or quaternion input had zero length.
    ZeroLength,
    /// The gyro rate exceeds the configured maximum.
    RateOutOfRange,
    /// The sample's time stamp is not after the filter's clock.
    BadTimeStep,
    /// A per-measurement σ is not positive and finite.
    BadSigma,
    /// A measurement names a vector-sensor slot that is not configured.
    UnknownSensor {
        /// The slot named.
        slot: u8,
    },
    /// A measurement is time-tagged after the filter's current time.
    FromTheFuture,
    /// A measurement is older than the latency limit or the attitude history.
    TooOld,
    /// The two vectors given for initialisation are (nearly) parallel.
    DegenerateGeometry,
    /// Fewer measurements than the operation needs.
    TooFewMeasurements,
    /// A computation produced a non-finite or non-positive-definite result; the
    /// measurement was not applied.
    Numerical,
    /// The residual is too large to linearise (a star solution more than ~174° or a
    /// direction more than ~174° from its prediction).
    Unlinearisable,
    /// More measurements in one set than [`crate::MAX_SET`].
    SetTooLarge,
}
