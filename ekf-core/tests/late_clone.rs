//! A late star fix against stochastic cloning (Roumeliotis & Burdick, ICRA 2002) in
//! f64: a second filter, written here in body-frame error form, that copies the
//! attitude error into the state when the image is taken, fuses every on-time
//! magnetometer reading on the augmented state, and fuses the star solution on the
//! copy when it arrives. Its covariance is the exact one for the linearised problem;
//! the f32 filter, which keeps no copy (docs/filter.md, "Late measurements"), must
//! report the same attitude 1σ after each late fix.

mod common;

use common::truth::{self, Truth, TruthConfig};
use common::{LateStars, M3, Q64, V3, att_error, dcm, q32, qexp, qmul, skew, us, v32};
use ekf_core::{FilterConfig, Measurement, Mekf, SensorId, VectorSensorConfig};
use nalgebra::{SMatrix, SVector};

/// Live error state (body-frame attitude, bias) and the clone of the attitude error.
const N: usize = 9;
type Mat = SMatrix<f64, N, N>;

/// The cloning reference: estimate, the clone's attitude, and P over
/// `[δθ, δβ, δθ_clone]` (the clone's rows zero while there is none).
struct Cloning {
    q: Q64,
    bias: V3,
    q_clone: Option<Q64>,
    p: Mat,
    arw: f64,
    rrw: f64,
}

impl Cloning {
    fn propagate(&mut self, gyro: &V3, dt: f64) {
        let w = gyro - self.bias;
        let step = qexp(&(w * dt));
        self.q = qmul(&step, &self.q).normalize();
        let mut phi = Mat::identity();
        phi.fixed_view_mut::<3, 3>(0, 0).copy_from(&dcm(&step));
        phi.fixed_view_mut::<3, 3>(0, 3)
            .copy_from(&(-M3::identity() * dt));
        let (sv2, su2) = (self.arw * self.arw, self.rrw * self.rrw);
        let mut q = Mat::zeros();
        for i in 0..3 {
            q[(i, i)] = sv2 * dt + su2 * dt * dt * dt / 3.0;
            q[(i, i + 3)] = -0.5 * su2 * dt * dt;
            q[(i + 3, i)] = -0.5 * su2 * dt * dt;
            q[(i + 3, i + 3)] = su2 * dt;
        }
        self.p = phi * self.p * phi.transpose() + q;
    }

    /// Copy the attitude error into the clone's rows.
    fn clone_now(&mut self) {
        let mut t = Mat::zeros();
        for i in 0..6 {
            t[(i, i)] = 1.0;
        }
        for i in 0..3 {
            t[(6 + i, i)] = 1.0;
        }
        self.p = t * self.p * t.transpose();
        self.q_clone = Some(self.q);
    }

    /// Fuse residual `y` with Jacobian `h` and noise `r` (Joseph form) and apply the
    /// correction to the live state and the clone.
    fn fuse(&mut self, y: &V3, h: &SMatrix<f64, 3, N>, r: f64) {
        let s = h * self.p * h.transpose() + M3::identity() * r;
        let k = self.p * h.transpose() * s.try_inverse().expect("S invertible");
        let ikh = Mat::identity() - k * h;
        self.p = ikh * self.p * ikh.transpose() + k * k.transpose() * r;
        let dx: SVector<f64, N> = k * y;
        self.q = qmul(&qexp(&dx.fixed_rows::<3>(0).into()), &self.q).normalize();
        self.bias += V3::from(dx.fixed_rows::<3>(3));
        if let Some(c) = self.q_clone.as_mut() {
            *c = qmul(&qexp(&dx.fixed_rows::<3>(6).into()), c).normalize();
        }
    }

    /// A unit-vector reading `b` (body) of the ECI direction `r`, σ per axis.
    fn vector(&mut self, b: &V3, r: &V3, sigma: f64) {
        let b_hat = dcm(&self.q) * r;
        let mut h = SMatrix::<f64, 3, N>::zeros();
        h.fixed_view_mut::<3, 3>(0, 0).copy_from(&skew(&b_hat));
        self.fuse(&(b - b_hat), &h, sigma * sigma);
    }

    /// The late star solution on the clone, which is then dropped: the innovation
    /// covariance's diagonal and the NIS.
    fn late_star(&mut self, q_meas: &Q64, sigma: f64) -> Option<(V3, f64)> {
        let c = self.q_clone?;
        let mut h = SMatrix::<f64, 3, N>::zeros();
        h.fixed_view_mut::<3, 3>(0, 6).copy_from(&M3::identity());
        let y = att_error(q_meas, &c);
        let s_full = h * self.p * h.transpose() + M3::identity() * (sigma * sigma);
        let nis = (y.transpose() * s_full.try_inverse().expect("S invertible") * y)[(0, 0)];
        self.fuse(&att_error(q_meas, &c), &h, sigma * sigma);
        for i in 0..N {
            for j in 6..N {
                self.p[(i, j)] = 0.0;
                self.p[(j, i)] = 0.0;
            }
        }
        self.q_clone = None;
        Some((s_full.diagonal(), nis))
    }
}

/// What one run found at the late star fixes (after 60 s): the largest relative
/// difference of an attitude 1σ after a fix, and the mean star NIS of each filter.
struct Found {
    worst_sigma: f64,
    nis: f64,
    nis_clone: f64,
    gated: u32,
}

/// A run of 150 s with star fixes 0.2 s late at 1 Hz and a magnetometer of `mag_deg`
/// per axis at 20 Hz, flown by both filters on the same data.
fn fly(mag_deg: f64, seed: u64) -> Found {
    let mag_sigma = mag_deg.to_radians();
    let tc = TruthConfig {
        mag_sigma,
        ..truth::thesis_like(seed)
    };
    let mut truth = Truth::new(tc.clone(), seed);
    let mut cfg = FilterConfig::thesis_default();
    cfg.vector_sensors = [None; ekf_core::MAX_VECTOR_SENSORS];
    cfg.vector_sensors[2] = Some(VectorSensorConfig::body_aligned(mag_sigma as f32));
    let (sig_att, sig_bias) = (1e-3, 1e-4);
    cfg.initial_sigma.attitude_rad = sig_att as f32;
    cfg.initial_sigma.bias_rad_s = sig_bias as f32;
    let mut f = Mekf::new(cfg).unwrap();
    f.init(q32(&truth.q()), v32(&tc.bias0), 0).unwrap();
    let mut p0 = Mat::zeros();
    for i in 0..3 {
        p0[(i, i)] = sig_att * sig_att;
        p0[(i + 3, i + 3)] = sig_bias * sig_bias;
    }
    let mut reference = Cloning {
        q: truth.q(),
        bias: tc.bias0,
        q_clone: None,
        p: p0,
        arw: f64::from(cfg.gyro.arw_rad_sqrt_s),
        rrw: f64::from(cfg.gyro.rrw_rad_s_sqrt_s),
    };
    let mut stars = LateStars::new(20, 4);
    let mut found = Found {
        worst_sigma: 0.0,
        nis: 0.0,
        nis_clone: 0.0,
        gated: 0,
    };
    let mut n = 0;
    for k in 1..=3000 {
        let s = truth.step();
        f.propagate(v32(&s.gyro), us(s.t)).unwrap();
        reference.propagate(&s.gyro, tc.dt);
        let late = stars.step(k, &s);
        let mut set = vec![Measurement::Vector(s.mag_measurement())];
        set.extend(late.iter().map(|m| Measurement::Star(*m)));
        let star = f
            .update(&set)
            .unwrap()
            .statuses()
            .iter()
            .find(|st| st.sensor == SensorId::Star)
            .copied();
        reference.vector(&s.mag, &s.mag_ref, mag_sigma);
        let (Some(m), Some(star)) = (late.first(), star) else {
            // An image now, after this step's fusions: the clone is taken here.
            if k % 20 == 0 {
                reference.clone_now();
            }
            continue;
        };
        let q = Q64::from(m.q_eci_to_tracker.map(f64::from));
        let Some((_, nis_clone)) = reference.late_star(&q, tc.star_sigma) else {
            continue;
        };
        if s.t <= 60.0 {
            continue;
        }
        n += 1;
        found.nis += f64::from(star.nis);
        found.nis_clone += nis_clone;
        if !star.is_fused() {
            found.gated += 1;
            continue;
        }
        let p = f.covariance().unwrap();
        for i in 0..3 {
            let d = (f64::from(p[i][i]) / reference.p[(i, i)]).sqrt() - 1.0;
            found.worst_sigma = found.worst_sigma.max(d.abs());
        }
    }
    found.nis /= f64::from(n);
    found.nis_clone /= f64::from(n);
    found
}

#[test]
fn after_a_late_fix_the_attitude_sigma_is_the_cloning_filters() {
    for (mag_deg, seed) in [(2.0, 41), (0.2, 44), (0.05, 42), (0.01, 43)] {
        let r = fly(mag_deg, seed);
        println!(
            "{mag_deg}° magnetometer: largest |σ / σ_clone − 1| after a fix {:.4}; mean star \
             NIS {:.3} (cloning filter {:.3}), {} gated",
            r.worst_sigma, r.nis, r.nis_clone, r.gated
        );
        assert!(
            r.worst_sigma < 0.03,
            "{mag_deg}°: σ off by {}",
            r.worst_sigma
        );
        // 90 fixes a run: the mean NIS of a consistent filter is within ±0.6 of 3
        // (χ²(270)/90 at 99.9 %).
        assert!((2.4..3.6).contains(&r.nis), "{mag_deg}°: NIS {}", r.nis);
        assert!(r.gated <= 1, "{mag_deg}°: {} fixes gated", r.gated);
    }
}
