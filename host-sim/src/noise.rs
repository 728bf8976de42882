//! Truth-side sensor error models, drawn once per run from the scenario's figures, and
//! the run's seeded random streams.

use rand::Rng;
use rand::rngs::StdRng;
use rand_distr::StandardNormal;

use rand::SeedableRng;

use crate::truth::math::{M3, V3, dcm, qexp};

/// One source of randomness in a run. Each has its own stream, seeded from the run's
/// seed and the source's tag, so that drawing more from one source never moves the
/// numbers of another (a scenario without mounting errors draws the same gyro noise
/// as one with them). The tags are part of every run's reproducibility: changing one
/// changes the runs of every seed.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Stream {
    /// The gyro's white and random-walk noise, sample by sample.
    Gyro,
    /// The magnetometer's white noise.
    Magnetometer,
    /// Sun sensor `i`'s white noise (0 or 1).
    SunSensor(usize),
    /// The star tracker's noise.
    StarTracker,
    /// The instruments' per-run draws: biases, scale factors, misalignments.
    InstrumentDraw,
    /// The filter's initial attitude and bias errors.
    InitialEstimate,
    /// The GPS receiver's position and velocity noise.
    Gps,
    /// Random fault events.
    Faults,
    /// Bit flips and drops on the NSP bus.
    NspBus,
    /// The ADIS16405 device model.
    ImuDevice,
    /// Sensor mounting errors.
    Mounting,
    /// Gauss–Markov error processes.
    GaussMarkov,
    /// The scenario's Monte Carlo dispersion.
    Dispersion,
    /// The external (unmodelled) magnetic field.
    ExternalField,
    /// The board clock's drift.
    Clock,
}

impl Stream {
    /// The stream's tag in the seed.
    pub fn tag(self) -> u64 {
        match self {
            Stream::Gyro => 1,
            Stream::Magnetometer => 2,
            Stream::SunSensor(i) => 3 + 100 * i as u64,
            Stream::StarTracker => 4,
            Stream::InstrumentDraw => 5,
            Stream::InitialEstimate => 6,
            Stream::Gps => 7,
            Stream::Faults => 8,
            Stream::NspBus => 9,
            Stream::ImuDevice => 10,
            Stream::Mounting => 11,
            Stream::GaussMarkov => 12,
            Stream::Dispersion => 13,
            Stream::ExternalField => 14,
            Stream::Clock => 15,
        }
    }
}

/// The random stream of `source` for master seed `seed`.
pub fn rng_for(seed: u64, source: Stream) -> StdRng {
    let tag = source.tag();
    StdRng::seed_from_u64(
        seed.wrapping_mul(0x9E37_79B9_7F4A_7C15) ^ tag.wrapping_mul(0xD1B5_4A32_D192_ED03),
    )
}

/// A standard-normal 3-vector.
pub fn randn3(rng: &mut StdRng) -> V3 {
    V3::new(
        rng.sample(StandardNormal),
        rng.sample(StandardNormal),
        rng.sample(StandardNormal),
    )
}

/// A first-order Gauss–Markov process per axis: `x[k+1] = φ x[k] + w[k]`,
/// `φ = exp(−Δt/τ)`, `w ~ N(0, σ²(1 − φ²))`, started in its stationary distribution
/// (variance σ², autocorrelation `exp(−|lag|/τ)`).
#[derive(Debug, Clone)]
pub struct GaussMarkov {
    /// The current value.
    pub x: V3,
    phi: f64,
    drive: f64,
}

impl GaussMarkov {
    /// A process of stationary 1σ `sigma` and correlation time `tau_s` sampled every
    /// `dt_s`; all zero when `sigma` is 0.
    pub fn new(rng: &mut StdRng, sigma: f64, tau_s: f64, dt_s: f64) -> GaussMarkov {
        let phi = if tau_s > 0.0 {
            (-dt_s / tau_s).exp()
        } else {
            0.0
        };
        GaussMarkov {
            x: randn3(rng) * sigma,
            phi,
            drive: sigma * (1.0 - phi * phi).sqrt(),
        }
    }

    /// Advance one step; the new value.
    pub fn step(&mut self, rng: &mut StdRng) -> V3 {
        self.x = self.x * self.phi + randn3(rng) * self.drive;
        self.x
    }
}

/// A standard-normal 4-vector (a uniformly random quaternion once normalised).
pub fn randn4(rng: &mut StdRng) -> nalgebra::Vector4<f64> {
    nalgebra::Vector4::new(
        rng.sample(StandardNormal),
        rng.sample(StandardNormal),
        rng.sample(StandardNormal),
        rng.sample(StandardNormal),
    )
}

/// `I + E` with scale errors on the diagonal and misalignments off it, each uniform.
pub fn scale_misalignment(rng: &mut StdRng, scale: f64, misalignment: f64) -> M3 {
    let mut m = M3::identity();
    for i in 0..3 {
        for j in 0..3 {
            let (lim, add) = if i == j {
                (scale, 1.0)
            } else {
                (misalignment, 0.0)
            };
            m[(i, j)] = add
                + if lim > 0.0 {
                    rng.gen_range(-lim..=lim)
                } else {
                    0.0
                };
        }
    }
    m
}

/// Uniform vector in ±`lim` per axis.
pub fn uniform3(rng: &mut StdRng, lim: f64) -> V3 {
    if lim <= 0.0 {
        return V3::zeros();
    }
    V3::new(
        rng.gen_range(-lim..=lim),
        rng.gen_range(-lim..=lim),
        rng.gen_range(-lim..=lim),
    )
}

/// A sun sensor's fixed spatial error: smooth functions of where the sun falls on the
/// detector, `(u, v) = (x/z, y/z)` of the sensor-frame sun vector, as a sum of plane
/// waves with random directions, wavelengths (0.3–1.5 detector units) and phases,
/// scaled to the given RMS per axis.
#[derive(Debug, Clone)]
pub struct SpatialError {
    waves: Vec<[f64; 5]>,
}

impl SpatialError {
    /// Draw a map with `rms_rad` per axis.
    pub fn draw(rng: &mut StdRng, rms_rad: f64) -> SpatialError {
        let n = 6;
        // Each sinusoid has RMS amplitude/√2; n of them with random phases add in power.
        let amp = rms_rad * (2.0 / n as f64).sqrt();
        let waves = (0..n)
            .map(|_| {
                let dir: f64 = rng.gen_range(0.0..std::f64::consts::TAU);
                let k = std::f64::consts::TAU / rng.gen_range(0.3..1.5);
                [
                    k * dir.cos(),
                    k * dir.sin(),
                    rng.gen_range(0.0..std::f64::consts::TAU),
                    rng.gen_range(0.0..std::f64::consts::TAU),
                    amp,
                ]
            })
            .collect();
        SpatialError { waves }
    }

    /// Error rotation angles about the sensor x and y axes at detector point `(u, v)`, rad.
    pub fn at(&self, u: f64, v: f64) -> (f64, f64) {
        self.waves.iter().fold((0.0, 0.0), |(ex, ey), w| {
            let arg = w[0] * u + w[1] * v;
            (
                ex + w[4] * (arg + w[2]).sin(),
                ey + w[4] * (arg + w[3]).sin(),
            )
        })
    }

    /// The measured direction: the true sensor-frame sun vector turned by the map's
    /// error at its detector point and by white noise `white` (rad, two axes).
    pub fn apply(&self, s: &V3, white: (f64, f64)) -> V3 {
        let (u, v) = if s.z > 1e-6 {
            (s.x / s.z, s.y / s.z)
        } else {
            (0.0, 0.0)
        };
        let (ex, ey) = self.at(u, v);
        (dcm(&qexp(&V3::new(ex + white.0, ey + white.1, 0.0))) * s).normalize()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;

    #[test]
    fn spatial_map_has_the_requested_rms_and_is_smooth() {
        let mut rng = StdRng::seed_from_u64(3);
        let rms = 0.1f64.to_radians();
        // Average over many maps and a grid of the ±70° field of view.
        let (mut sum, mut n) = (0.0, 0usize);
        let (mut step_diff, mut m) = (0.0, 0usize);
        for _ in 0..50 {
            let map = SpatialError::draw(&mut rng, rms);
            for i in -20..=20 {
                for j in -20..=20 {
                    let (u, v) = (i as f64 * 0.1, j as f64 * 0.1);
                    let (ex, ey) = map.at(u, v);
                    sum += ex * ex + ey * ey;
                    n += 2;
                    // Smooth: a 0.01 step on the detector (≈ 0.5° near the boresight)
                    // changes the error by a small fraction of its RMS, where an
                    // uncorrelated error would change by √2 × RMS.
                    step_diff += (map.at(u + 0.01, v).0 - ex).abs();
                    m += 1;
                }
            }
        }
        assert!(
            step_diff / (m as f64) < 0.2 * rms,
            "mean change over 0.01: {}",
            step_diff / m as f64 / rms
        );
        let got = (sum / n as f64).sqrt();
        assert!(
            (got / rms - 1.0).abs() < 0.1,
            "rms {} deg",
            got.to_degrees()
        );
    }
}

#[cfg(test)]
mod gauss_markov_tests {
    use super::*;
    use rand::SeedableRng;

    #[test]
    fn gauss_markov_has_its_variance_and_correlation() {
        // σ = 2, τ = 10 s at 0.1 s: over 400 000 steps (4000 τ) the sample variance
        // and the lag-1 and lag-τ autocorrelations match σ², e^(−0.01) and e^(−1).
        let mut rng = StdRng::seed_from_u64(3);
        let (sigma, tau, dt) = (2.0, 10.0, 0.1);
        let mut g = GaussMarkov::new(&mut rng, sigma, tau, dt);
        let xs: Vec<f64> = (0..400_000).map(|_| g.step(&mut rng).x).collect();
        let n = xs.len() as f64;
        let mean = xs.iter().sum::<f64>() / n;
        let var = xs.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / n;
        let acf = |lag: usize| {
            xs.windows(lag + 1)
                .map(|w| (w[0] - mean) * (w[lag] - mean))
                .sum::<f64>()
                / (n - lag as f64)
                / var
        };
        // Standard error of the variance of a process with 4000 correlation times:
        // about σ²·√(2/2000) ≈ 3 %; allow 10 %.
        assert!((var / (sigma * sigma) - 1.0).abs() < 0.1, "variance {var}");
        assert!(
            (acf(1) - (-0.01f64).exp()).abs() < 0.005,
            "lag 1: {}",
            acf(1)
        );
        assert!(
            (acf(100) - (-1.0f64).exp()).abs() < 0.05,
            "lag τ: {}",
            acf(100)
        );
    }
}
