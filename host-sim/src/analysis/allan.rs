//! Sensor characterisation: the overlapping Allan deviation of a rate log (IEEE Std
//! 952-1997, Annex C) and the noise terms read off it, as the thesis's chapter III
//! does for the ADIS16405; and the plain statistics of a magnetometer log.
//!
//! For samples `ω_k` at interval `τ₀` the angle is `θ_k = τ₀ Σ_{j<k} ω_j`, and at cluster
//! time `τ = m τ₀`
//! `σ²(τ) = Σ_{k=0}^{N−2m} (θ_{k+2m} − 2θ_{k+m} + θ_k)² / (2 τ² (N − 2m + 1))`
//! (every overlapping cluster, `N + 1` angles). Cluster sizes are octave-spaced
//! (`m = 1, 2, 4, …` up to `(N+1)/9`, so at least ~8 independent clusters remain). The
//! interval given with each point is `σ (1 ± 1/√(2 (K − 1)))`, `K = ⌊N/m⌋`
//! the number of independent clusters (the non-overlapping estimate's 1σ, a
//! conservative bound for the overlapping one).
//!
//! The terms: `σ²(τ) = 3Q²/τ² + N²/τ + (2 ln 2/π) B² + K² τ/3` — quantisation Q
//! (slope −1), angle random walk N (slope −½, σ(1 s) = N), bias instability B (flat,
//! σ = 0.664 B), rate random walk K (slope +½, σ(3 s) = K). Q, N and K are fitted to
//! every point at once by non-negative least squares on σ² (a flat term beside them),
//! each point weighted by its variance's relative uncertainty; B is read where the
//! curve is flattest, its minimum, as `σ_min / 0.664` — when the minimum lies inside
//! the curve (a log too short to turn up at long τ has none to read). A first-order
//! Gauss–Markov hump is none of these slopes: where one dominates, N, K and the flat
//! term share it.

/// One point of the Allan deviation.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct AdevPoint {
    /// Cluster time, s.
    pub tau_s: f64,
    /// Allan deviation, the log's unit.
    pub adev: f64,
    /// Independent clusters at this τ.
    pub clusters: usize,
    /// 1σ relative uncertainty of `adev`.
    pub rel_err: f64,
}

/// The overlapping Allan deviation of `rate` sampled every `tau0_s`, at octave-spaced
/// cluster times. Empty for fewer than 9 samples.
pub fn overlapping_adev(rate: &[f64], tau0_s: f64) -> Vec<AdevPoint> {
    let n = rate.len();
    let mut theta = Vec::with_capacity(n + 1);
    theta.push(0.0);
    let mut acc = 0.0;
    for w in rate {
        acc += w * tau0_s;
        theta.push(acc);
    }
    let mut out = Vec::new();
    let mut m = 1usize;
    while 9 * m <= n {
        let tau = m as f64 * tau0_s;
        let terms = n + 1 - 2 * m;
        let mut s = 0.0;
        for k in 0..terms {
            let d = theta[k + 2 * m] - 2.0 * theta[k + m] + theta[k];
            s += d * d;
        }
        let avar = s / (2.0 * tau * tau * terms as f64);
        let clusters = n / m;
        out.push(AdevPoint {
            tau_s: tau,
            adev: avar.sqrt(),
            clusters,
            rel_err: 1.0 / (2.0 * (clusters as f64 - 1.0)).sqrt(),
        });
        m *= 2;
    }
    out
}

/// The noise terms fitted to an Allan deviation, in the log's unit (rate unit for B,
/// rate·√s for N, rate/√s for K, rate·s for Q).
#[derive(Debug, Clone, Copy, PartialEq, Default, serde::Serialize)]
pub struct NoiseTerms {
    /// Quantisation noise Q (slope −1).
    pub quantization: f64,
    /// Angle random walk N (slope −½, read at τ = 1 s).
    pub arw: f64,
    /// Bias instability B (σ_min / 0.664), when the curve has an inner minimum.
    pub bias_instability: Option<f64>,
    /// Cluster time of that minimum, s.
    pub bias_instability_tau_s: Option<f64>,
    /// The flat term of the least-squares fit, as a B (what the fitted curve draws).
    pub fit_flat: f64,
    /// Rate random walk K (slope +½, read at τ = 3 s).
    pub rrw: f64,
}

/// `(2 ln 2 / π)`: the flat level of σ² per B² (σ = 0.664 B).
pub const B_FACTOR: f64 = 2.0 * std::f64::consts::LN_2 / std::f64::consts::PI;

impl NoiseTerms {
    /// The fitted curve's Allan deviation at τ (Q, N, K and the fit's flat term).
    pub fn adev(&self, tau: f64) -> f64 {
        (3.0 * self.quantization.powi(2) / (tau * tau)
            + self.arw.powi(2) / tau
            + B_FACTOR * self.fit_flat.powi(2)
            + self.rrw.powi(2) * tau / 3.0)
            .sqrt()
    }
}

/// Fit Q, N, B and K to `points` (non-negative least squares on σ², weights
/// 1/(2 rel_err σ²)²: every subset of the four terms is solved and the best one with
/// no negative coefficient kept).
pub fn fit(points: &[AdevPoint]) -> NoiseTerms {
    let basis = |tau: f64| [3.0 / (tau * tau), 1.0 / tau, B_FACTOR, tau / 3.0];
    let mut best: Option<(f64, [f64; 4])> = None;
    for mask in 1u32..16 {
        let idx: Vec<usize> = (0..4).filter(|i| mask & (1 << i) != 0).collect();
        let k = idx.len();
        // Normal equations AᵀWA x = AᵀW y, y = σ².
        let mut ata = vec![vec![0.0; k]; k];
        let mut aty = vec![0.0; k];
        for p in points {
            let y = p.adev * p.adev;
            let sd = (2.0 * p.rel_err * y).max(f64::MIN_POSITIVE);
            let w = 1.0 / (sd * sd);
            let b = basis(p.tau_s);
            for (r, &i) in idx.iter().enumerate() {
                aty[r] += w * b[i] * y;
                for (c, &j) in idx.iter().enumerate() {
                    ata[r][c] += w * b[i] * b[j];
                }
            }
        }
        let Some(x) = solve(ata, aty) else { continue };
        if x.iter().any(|v| *v < 0.0 || !v.is_finite()) {
            continue;
        }
        let mut coef = [0.0; 4];
        for (r, &i) in idx.iter().enumerate() {
            coef[i] = x[r];
        }
        let cost: f64 = points
            .iter()
            .map(|p| {
                let y = p.adev * p.adev;
                let sd = (2.0 * p.rel_err * y).max(f64::MIN_POSITIVE);
                let b = basis(p.tau_s);
                let model: f64 = (0..4).map(|i| coef[i] * b[i]).sum();
                ((model - y) / sd).powi(2)
            })
            .sum();
        if best.as_ref().is_none_or(|(c, _)| cost < *c) {
            best = Some((cost, coef));
        }
    }
    let c = best.map_or([0.0; 4], |b| b.1);
    let min = points
        .iter()
        .enumerate()
        .min_by(|a, b| a.1.adev.total_cmp(&b.1.adev));
    let inner = min.filter(|(i, _)| *i > 0 && *i + 1 < points.len());
    NoiseTerms {
        quantization: c[0].sqrt(),
        arw: c[1].sqrt(),
        bias_instability: inner.map(|(_, p)| p.adev / B_FACTOR.sqrt()),
        bias_instability_tau_s: inner.map(|(_, p)| p.tau_s),
        fit_flat: c[2].sqrt(),
        rrw: c[3].sqrt(),
    }
}

/// Gaussian elimination with partial pivoting; `None` when singular.
fn solve(mut a: Vec<Vec<f64>>, mut b: Vec<f64>) -> Option<Vec<f64>> {
    let n = b.len();
    for col in 0..n {
        let piv = (col..n).max_by(|&i, &j| a[i][col].abs().total_cmp(&a[j][col].abs()))?;
        if a[piv][col].abs() < 1e-300 {
            return None;
        }
        a.swap(col, piv);
        b.swap(col, piv);
        for row in col + 1..n {
            let f = a[row][col] / a[col][col];
            for c in col..n {
                a[row][c] -= f * a[col][c];
            }
            b[row] -= f * b[col];
        }
    }
    let mut x = vec![0.0; n];
    for row in (0..n).rev() {
        let s: f64 = (row + 1..n).map(|c| a[row][c] * x[c]).sum();
        x[row] = (b[row] - s) / a[row][row];
    }
    Some(x)
}

/// Mean, standard deviation and a histogram (`bins` equal bins over min..max) of one
/// axis.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct AxisStats {
    /// Mean.
    pub mean: f64,
    /// Standard deviation (N − 1).
    pub std: f64,
    /// Lower edge of the first bin.
    pub min: f64,
    /// Upper edge of the last bin.
    pub max: f64,
    /// Counts per bin.
    pub histogram: Vec<u64>,
}

/// [`AxisStats`] of `x`.
pub fn axis_stats(x: &[f64], bins: usize) -> AxisStats {
    let n = x.len().max(1) as f64;
    let mean = x.iter().sum::<f64>() / n;
    let var = x.iter().map(|v| (v - mean).powi(2)).sum::<f64>() / (n - 1.0).max(1.0);
    let (min, max) = x
        .iter()
        .fold((f64::MAX, f64::MIN), |(a, b), v| (a.min(*v), b.max(*v)));
    let bins = bins.max(1);
    let mut histogram = vec![0u64; bins];
    let width = (max - min).max(f64::MIN_POSITIVE);
    for v in x {
        let i = (((v - min) / width) * bins as f64) as usize;
        histogram[i.min(bins - 1)] += 1;
    }
    AxisStats {
        mean,
        std: var.sqrt(),
        min,
        max,
        histogram,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;
    use rand_distr::{Distribution, StandardNormal};

    fn normal(rng: &mut rand::rngs::StdRng) -> f64 {
        StandardNormal.sample(rng)
    }

    /// White rate noise of density N sampled at f: σ_k = N √f, Allan deviation N/√τ.
    /// Rate random walk K: the rate steps by K √τ₀ per sample, deviation K √(τ/3).
    #[test]
    fn white_noise_and_random_walk_are_read_back() {
        let mut rng = rand::rngs::StdRng::seed_from_u64(1);
        let (f, n_s) = (100.0, 400_000);
        let arw = 0.028;
        let x: Vec<f64> = (0..n_s)
            .map(|_| normal(&mut rng) * arw * f64::sqrt(f))
            .collect();
        let pts = overlapping_adev(&x, 1.0 / f);
        for p in &pts {
            let want = arw / p.tau_s.sqrt();
            assert!(
                (p.adev / want - 1.0).abs() < 4.0 * p.rel_err,
                "τ {}: {} vs {want}",
                p.tau_s,
                p.adev
            );
        }
        let t = fit(&pts);
        assert!((t.arw / arw - 1.0).abs() < 0.02, "N {}", t.arw);
        assert!(t.rrw < 1e-4 && t.bias_instability.is_none(), "{t:?}");

        // A random walk alone.
        let k = 0.001;
        let mut w = 0.0;
        let x: Vec<f64> = (0..n_s)
            .map(|_| {
                w += normal(&mut rng) * k * (1.0 / f).sqrt();
                w
            })
            .collect();
        let pts = overlapping_adev(&x, 1.0 / f);
        let t = fit(&pts);
        // The random walk's estimate rests on the longest clusters: ±25 % (3σ).
        assert!((t.rrw / k - 1.0).abs() < 0.25, "K {}", t.rrw);
    }

    /// A first-order Gauss–Markov rate (stationary variance σ², correlation time T)
    /// has the closed form σ²(τ) = (2σ²T²/τ²)[τ/T − 3/2 + 2e^(−τ/T) − ½e^(−2τ/T)]
    /// (IEEE 952 Annex C's Markov term, its q_c = 2σ²/T); the estimate follows it
    /// within its intervals.
    #[test]
    fn a_gauss_markov_rate_follows_its_closed_form() {
        let mut rng = rand::rngs::StdRng::seed_from_u64(2);
        let (f, n_s) = (10.0f64, 400_000);
        let (sigma, tc) = (0.01f64, 100.0f64);
        let dt = 1.0 / f;
        let phi = (-dt / tc).exp();
        let q = sigma * (1.0 - phi * phi).sqrt();
        let mut b = normal(&mut rng) * sigma;
        let x: Vec<f64> = (0..n_s)
            .map(|_| {
                b = phi * b + q * normal(&mut rng);
                b
            })
            .collect();
        let pts = overlapping_adev(&x, dt);
        let closed = |tau: f64| {
            let r = tau / tc;
            (2.0 * sigma * sigma * tc * tc / (tau * tau)
                * (r - 1.5 + 2.0 * (-r).exp() - 0.5 * (-2.0 * r).exp()))
            .sqrt()
        };
        for p in pts.iter().filter(|p| p.tau_s >= 1.0) {
            let want = closed(p.tau_s);
            assert!(
                (p.adev / want - 1.0).abs() < 4.0 * p.rel_err + 0.02,
                "τ {}: {} vs {want}",
                p.tau_s,
                p.adev
            );
        }
    }

    /// The thesis's gyro (Table 11: N = 0.028 °/√s, K = 0.00018 °/s/√s) as the
    /// simulator flies it (white rate noise and a rate random walk), logged like the
    /// thesis's 4.8-hour captures: 2 million samples at 100 Hz. One log reads N to
    /// 0.1 % but K only to ±15 % (1σ, ten logs: 0.73–1.23 of K), the random walk
    /// resting on the few longest clusters; so four logs are read and their mean
    /// asserted: N within 1 %, K within 25 % (3σ of a four-log mean), B within 15 %
    /// of the same read on the closed form (the minimum of N²/τ + K²τ/3 is 2NK/√3,
    /// at τ = √3 N/K).
    #[test]
    fn the_thesis_gyro_is_read_back_from_long_logs() {
        let (f, n_s) = (100.0f64, 2_000_000);
        let (arw, rrw) = (0.028f64, 0.00018f64);
        let dt = 1.0 / f;
        let want_b = (2.0 * arw * rrw / 3f64.sqrt()).sqrt() / B_FACTOR.sqrt();
        let logs = 4;
        let (mut n_sum, mut k_sum, mut b_sum) = (0.0, 0.0, 0.0);
        for seed in 0..logs {
            let mut rng = rand::rngs::StdRng::seed_from_u64(30 + seed);
            let mut rw = 0.0;
            let x: Vec<f64> = (0..n_s)
                .map(|_| {
                    rw += normal(&mut rng) * rrw * dt.sqrt();
                    normal(&mut rng) * arw * f.sqrt() + rw
                })
                .collect();
            let t = fit(&overlapping_adev(&x, dt));
            n_sum += t.arw / arw;
            k_sum += t.rrw / rrw;
            b_sum += t.bias_instability.expect("an inner minimum") / want_b;
        }
        let n = logs as f64;
        assert!((n_sum / n - 1.0).abs() < 0.01, "N ratio {}", n_sum / n);
        assert!((k_sum / n - 1.0).abs() < 0.25, "K ratio {}", k_sum / n);
        assert!((b_sum / n - 1.0).abs() < 0.15, "B ratio {}", b_sum / n);
    }

    #[test]
    fn statistics_of_an_axis() {
        let s = axis_stats(&[1.0, 2.0, 3.0, 4.0], 2);
        assert_eq!(s.mean, 2.5);
        assert!((s.std - 1.2909944).abs() < 1e-6);
        assert_eq!(s.histogram, vec![2, 2]);
        assert!(overlapping_adev(&[1.0; 8], 0.1).is_empty());
    }
}
