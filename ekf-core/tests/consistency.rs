//! NEES over a Monte Carlo of a near-linear Gaussian case: star tracker at 1 Hz,
//! initial errors drawn from P₀, truth that follows the filter's own noise model.
//! A consistent filter's mean NEES over N runs of the 6-state error lies in
//! `6 · [χ²₀.₀₂₅(6N), χ²₀.₉₇₅(6N)] / (6N)`.

mod common;

use common::truth::{self, Truth};
use common::{chi2_mean_band, nees, q32, start_from_p0, us, v32};
use ekf_core::{FilterConfig, Measurement, StarMeasurement};

const RUNS: usize = 30;
const DURATION_S: f64 = 300.0;
const CHECK_TIMES_S: [f64; 3] = [100.0, 200.0, 300.0];

#[test]
fn mean_nees_is_inside_its_95_percent_band() {
    let sig_att = 1e-3f64; // rad
    let sig_bias = 1e-3f64; // rad/s
    let mut nees_at = vec![vec![0.0f64; RUNS]; CHECK_TIMES_S.len()];
    let mut time_avg = 0.0;
    let mut count = 0usize;
    for run in 0..RUNS {
        let seed = 1000 + run as u64;
        let tc = truth::thesis_like(seed);
        let mut truth = Truth::new(tc.clone(), seed);
        let mut f = start_from_p0(
            &mut truth,
            FilterConfig::thesis_default(),
            sig_att,
            sig_bias,
        );
        let steps = (DURATION_S / tc.dt).round() as usize;
        for k in 1..=steps {
            let s = truth.step();
            f.propagate(v32(&s.gyro), us(s.t)).unwrap();
            if k % 20 == 0 {
                f.update(&[Measurement::Star(StarMeasurement {
                    q_eci_to_tracker: q32(&s.star),
                    t_us: us(s.t),
                })])
                .unwrap();
            }
            let nees = nees(&f, &s);
            time_avg += nees;
            count += 1;
            for (c, &t) in CHECK_TIMES_S.iter().enumerate() {
                if (s.t - t).abs() < 1e-6 {
                    nees_at[c][run] = nees;
                }
            }
        }
    }
    let (lo, hi) = chi2_mean_band((6 * RUNS) as f64);
    let (lo, hi) = (6.0 * lo, 6.0 * hi);
    for (c, t) in CHECK_TIMES_S.iter().enumerate() {
        let mean = nees_at[c].iter().sum::<f64>() / RUNS as f64;
        println!("t = {t} s: mean NEES over {RUNS} runs {mean:.3} (95 % band {lo:.3} – {hi:.3})");
        assert!(
            mean > lo && mean < hi,
            "mean NEES {mean} at t = {t} s outside [{lo}, {hi}]"
        );
    }
    let avg = time_avg / count as f64;
    println!("time- and run-averaged NEES {avg:.3} (6 expected)");
    assert!((avg - 6.0).abs() < 0.6, "time-averaged NEES {avg}");
}
