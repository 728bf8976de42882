//! The gyro scale-factor and misalignment states: on a tumbling spacecraft whose gyro
//! reads `ω̃ = M ω + β + η` (1 % scale errors, 0.05 % misalignments), the f32 filter
//! against the f64 reference with the same nine states, against the truth, and as
//! consider states.

mod common;

use common::reference::{N_CAL, RefMeas, RefMekf};
use common::truth::{self, Truth, TruthConfig};
use common::{M3, V3, att_error, q32, q64, us, v32};
use ekf_core::{
    FilterConfig, GYRO_CAL_TERMS, GyroCalibrationConfig, Measurement, Mekf, StarMeasurement,
};

/// A tumble of about 20 °/s whose axis wanders, so every term of `N` shows.
fn tumble(t: f64) -> V3 {
    V3::new(
        0.25 * (0.011 * t).sin() + 0.1,
        0.2 * (0.017 * t + 1.0).cos(),
        0.22 * (0.007 * t + 2.0).sin() - 0.05,
    )
}

/// The gyro: 1 % scale factors and 0.05 % misalignments (the ADIS16405's datasheet
/// bounds are ±1 % and ±0.06 %, docs/simulator-defaults.md).
fn gyro_matrix() -> M3 {
    M3::new(
        1.01, 0.0005, -0.0004, //
        -0.0003, 0.992, 0.0005, //
        0.0004, -0.0005, 1.008,
    )
}

/// `N = I − M⁻¹` by `GYRO_CAL_TERMS`: what the filter should find.
fn true_terms() -> [f64; 9] {
    let n = M3::identity() - gyro_matrix().try_inverse().unwrap();
    std::array::from_fn(|j| {
        let (r, c) = GYRO_CAL_TERMS[j];
        n[(r, c)]
    })
}

fn config(consider: bool) -> FilterConfig {
    let mut cfg = FilterConfig::thesis_default();
    cfg.initial_sigma.attitude_rad = 1e-3;
    cfg.gyro_calibration = Some(GyroCalibrationConfig {
        scale_sigma: 0.01,
        misalignment_sigma_rad: 0.0006,
        consider,
    });
    cfg
}

struct Flown {
    f: Mekf,
    r: RefMekf<N_CAL>,
    /// RMS attitude error after 300 s, rad: f32 filter, reference.
    rms: (f64, f64),
    /// Largest f32–f64 attitude difference over the reference's 1σ after 300 s.
    max_ratio: f64,
}

/// One hour at 20 Hz: star tracker at 1 Hz, magnetometer every step; `uplink` set
/// as the filter's gyro correction right after initialisation.
fn fly_with(cfg: FilterConfig, seed: u64, uplink: Option<[f32; 9]>) -> Flown {
    let tc = TruthConfig {
        omega: tumble,
        gyro_sf: gyro_matrix(),
        ..truth::thesis_like(seed)
    };
    let mut truth = Truth::new(tc.clone(), seed);
    let mut f = Mekf::new(cfg).unwrap();
    let s0 = truth.step();
    f.init(q32(&s0.star), v32(&tc.bias0), us(s0.t)).unwrap();
    let mut r = RefMekf::<N_CAL>::new(s0.star, tc.bias0, &cfg);
    if let Some(terms) = uplink {
        f.set_gyro_calibration(terms).unwrap();
        r.n = terms.map(f64::from);
    }
    let (mut se, mut sr, mut n, mut max_ratio) = (0.0, 0.0, 0usize, 0.0f64);
    for k in 1..72_000 {
        let s = truth.step();
        f.propagate(v32(&s.gyro), us(s.t)).unwrap();
        r.propagate(&s.gyro, tc.dt);
        let mag = s.mag_measurement();
        let mut set = vec![Measurement::Vector(mag)];
        let mut rset = vec![RefMeas::Vector(
            s.mag,
            s.mag_ref,
            M3::identity(),
            f64::from(cfg.vector_sensors[2].unwrap().sigma_rad),
            2,
        )];
        if k % 20 == 0 {
            set.push(Measurement::Star(StarMeasurement {
                q_eci_to_tracker: q32(&s.star),
                t_us: us(s.t),
            }));
            rset.push(RefMeas::Star(s.star));
        }
        f.update(&set).unwrap();
        r.update(&rset);
        if s.t > 300.0 {
            let q = q64(f.estimate().unwrap().q_eci_to_body);
            se += att_error(&s.q, &q).norm_squared();
            sr += att_error(&s.q, &r.q).norm_squared();
            n += 1;
            let d = att_error(&r.q, &q);
            let sig = r.sigma_att();
            for i in 0..3 {
                max_ratio = max_ratio.max(d[i].abs() / sig[i]);
            }
        }
    }
    Flown {
        f,
        r,
        rms: ((se / n as f64).sqrt(), (sr / n as f64).sqrt()),
        max_ratio,
    }
}

fn fly(cfg: FilterConfig, seed: u64) -> Flown {
    fly_with(cfg, seed, None)
}

#[test]
fn a_ground_calibration_uplinked_to_the_six_state_filter_corrects_every_rate() {
    let mut six = config(false);
    six.gyro_calibration = None;
    let want = true_terms().map(|t| t as f32);
    let corrected = fly_with(six, 14, Some(want));
    let with = fly(config(false), 14);
    println!(
        "RMS six states with the uplinked terms {:.5}°, nine states estimated {:.5}°",
        corrected.rms.0.to_degrees(),
        with.rms.0.to_degrees()
    );
    assert_eq!(corrected.f.gyro_calibration().unwrap().terms, want);
    assert!(corrected.rms.0 < 1.1 * with.rms.0);
    // Out of range or not finite: refused, nothing changed.
    let mut f = Mekf::new(FilterConfig::thesis_default()).unwrap();
    f.init([0.0, 0.0, 0.0, 1.0], [0.0; 3], 0).unwrap();
    let mut bad = want;
    bad[0] = 0.06;
    assert!(f.set_gyro_calibration(bad).is_err());
    bad[0] = f32::NAN;
    assert!(f.set_gyro_calibration(bad).is_err());
    assert!(f.gyro_calibration().is_none());
}

#[test]
fn the_f32_filter_follows_the_f64_reference_and_finds_the_gyro_calibration() {
    let run = fly(config(false), 11);
    let cal = run.f.gyro_calibration().unwrap();
    let want = true_terms();
    println!(
        "RMS f32 {:.5}°, f64 {:.5}°; max |f32 − f64| / σ {:.3}",
        run.rms.0.to_degrees(),
        run.rms.1.to_degrees(),
        run.max_ratio
    );
    for j in 0..9 {
        let (est, sig, r) = (f64::from(cal.terms[j]), f64::from(cal.sigma[j]), run.r.n[j]);
        let r_sig = run.r.p[(10 + j, 10 + j)].sqrt();
        println!(
            "term {j}: true {:+.6}, f32 {est:+.6} ± {sig:.1e}, f64 {r:+.6} ± {r_sig:.1e}",
            want[j]
        );
        // The two filters agree to a tenth of the reference's 1σ, in value and in 1σ.
        assert!((est - r).abs() < 0.1 * r_sig, "term {j}: {est} vs {r}");
        assert!(
            (sig / r_sig - 1.0).abs() < 0.05,
            "term {j}: 1σ {sig} vs {r_sig}"
        );
        // And the estimate holds the truth inside 4σ (36 draws over the tests below
        // and above stay inside with a wide margin for a consistent filter).
        assert!(
            (est - want[j]).abs() < 4.0 * sig,
            "term {j}: {est} vs {}",
            want[j]
        );
    }
    // An hour of tumbling under a 1 Hz tracker pins every term below 1e-4 (measured:
    // 54–72 ppm and µrad).
    assert!(cal.sigma.iter().all(|&s| s < 1e-4), "{:?}", cal.sigma);
    assert!(run.max_ratio < 0.2, "f32 − f64: {} σ", run.max_ratio);
    assert!(run.rms.0 < 1.05 * run.rms.1);
}

#[test]
fn without_the_states_the_same_tumble_costs_accuracy() {
    // The six-state filter on the same gyro: the 1 % error at 20 °/s is a rate error
    // of 0.2 °/s, which it must track as a bias that keeps changing.
    let mut six = config(false);
    six.gyro_calibration = None;
    let without = fly(six, 12);
    let with = fly(config(false), 12);
    println!(
        "RMS without {:.5}°, with {:.5}°",
        without.rms.0.to_degrees(),
        with.rms.0.to_degrees()
    );
    assert!(without.f.gyro_calibration().is_none());
    assert!(with.rms.0 * 2.0 < without.rms.0);
}

#[test]
fn consider_states_widen_the_covariance_and_are_never_corrected() {
    let run = fly(config(true), 13);
    let cal = run.f.gyro_calibration().unwrap();
    assert!(cal.terms.iter().all(|&t| t == 0.0));
    assert_eq!(cal.sigma[0], 0.01);
    assert_eq!(cal.sigma[3], 0.0006);
    // The reference, Schmidt in the same states, agrees.
    assert!(run.r.n.iter().all(|&t| t == 0.0));
    assert!(run.max_ratio < 0.2, "f32 − f64: {} σ", run.max_ratio);
}

/// Hold, then a 90° slew about x, y, z in turn every 200 s (2 °/s, 0.2 °/s²: 55 s).
fn slews(t: f64) -> V3 {
    let k = (t / 200.0).floor() as usize;
    let tt = t - k as f64 * 200.0;
    if k < 1 || tt > 55.0 {
        return V3::zeros();
    }
    let (a, w) = (0.2f64.to_radians(), 2f64.to_radians());
    let rate = if tt < 10.0 {
        a * tt
    } else if tt < 45.0 {
        w
    } else {
        a * (55.0 - tt)
    };
    let mut v = V3::zeros();
    v[(k - 1) % 3] = rate;
    v
}

#[test]
fn slews_without_the_tracker_teach_a_scale_factor_only_to_the_random_walk_over_the_gap() {
    // The tracker solves only below 1 °/s, so each slew is a 45 s gap, and the fix
    // after it sees the scale error (1 % × 90° = 0.9°) through the gyro's angle random
    // walk over the gap, σv √45 s = 0.19°. One slew pins a scale factor to about
    // 0.19° / 90° ≈ 2.1e-3, two per axis to about 1.5e-3; a misalignment, which turns
    // the slew axis, hardly at all.
    let tc = TruthConfig {
        omega: slews,
        gyro_sf: gyro_matrix(),
        ..truth::thesis_like(15)
    };
    let mut truth = Truth::new(tc.clone(), 15);
    let mut cfg = config(false);
    if let Some(g) = cfg.gyro_calibration.as_mut() {
        g.scale_sigma = 0.0058;
        g.misalignment_sigma_rad = 0.000_35;
    }
    let mut f = Mekf::new(cfg).unwrap();
    let s0 = truth.step();
    f.init(q32(&s0.star), v32(&tc.bias0), us(s0.t)).unwrap();
    for k in 1..(1400 * 20) {
        let s = truth.step();
        f.propagate(v32(&s.gyro), us(s.t)).unwrap();
        if k % 20 == 0 && slews(s.t).norm() < 1f64.to_radians() {
            let star = Measurement::Star(StarMeasurement {
                q_eci_to_tracker: q32(&s.star),
                t_us: us(s.t),
            });
            f.update(&[star]).unwrap();
        }
    }
    let c = f.gyro_calibration().unwrap();
    println!("after six slews: 1σ {:?}, terms {:?}", c.sigma, c.terms);
    // Each scale factor within 3σ of the truth.
    let truth = true_terms();
    for j in 0..3 {
        let e = f64::from(c.terms[j]) - truth[j];
        assert!(
            e.abs() < 3.0 * f64::from(c.sigma[j]),
            "term {j}: error {e}, 1σ {}",
            c.sigma[j]
        );
    }
    let one_slew = 0.028f64.to_radians() * 45f64.sqrt() / 90f64.to_radians();
    for s in &c.sigma[..3] {
        let ratio = f64::from(*s) / (one_slew / 2f64.sqrt());
        assert!(
            (0.7..1.5).contains(&ratio),
            "scale 1σ {s}: {ratio} of the closed form"
        );
    }
    assert!(
        c.sigma[3..].iter().all(|&s| s > 0.9 * 0.000_35),
        "{:?}",
        c.sigma
    );
}

#[test]
fn at_rest_the_gyro_noise_does_not_move_the_terms() {
    // Ten minutes at rest with the tracker at 1 Hz: nothing turns, so nothing can be
    // learnt about N, and the terms must stay at their prior. Built from the noisy
    // rate itself, U(ω̂) correlates with the noise the attitude error integrates, and
    // the three scale factors drifted by +0.006 (their prior 1σ) in 200 s.
    let tc = TruthConfig {
        omega: |_| V3::zeros(),
        gyro_sf: gyro_matrix(),
        ..truth::thesis_like(21)
    };
    let mut truth = Truth::new(tc.clone(), 21);
    let mut f = Mekf::new(config(false)).unwrap();
    let s0 = truth.step();
    f.init(q32(&s0.star), v32(&tc.bias0), us(s0.t)).unwrap();
    for k in 1..(600 * 20) {
        let s = truth.step();
        f.propagate(v32(&s.gyro), us(s.t)).unwrap();
        if k % 20 == 0 {
            let star = Measurement::Star(StarMeasurement {
                q_eci_to_tracker: q32(&s.star),
                t_us: us(s.t),
            });
            f.update(&[star]).unwrap();
        }
    }
    let c = f.gyro_calibration().unwrap();
    for j in 0..9 {
        let prior = if j < 3 { 0.01 } else { 0.0006 };
        assert!(
            c.terms[j].abs() < 0.01 * prior && c.sigma[j] > 0.99 * prior,
            "term {j}: {} (1σ {})",
            c.terms[j],
            c.sigma[j]
        );
    }
}
