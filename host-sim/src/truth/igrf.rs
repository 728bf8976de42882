//! The International Geomagnetic Reference Field, 14th generation (IGRF-14), to degree
//! 13, with its secular variation: a truth field of higher fidelity than the on-board
//! models (WMM2025 to degree 12, or the dipole), so that the on-board model's error is
//! part of a run.
//!
//! Coefficients: `data/IGRF14.shc`, IAGA Working Group V-MOD, IGRF-14 (Alken et al.,
//! 2025; <https://doi.org/10.5281/zenodo.14012302>), Schmidt semi-normalised, nT, at
//! 5-year epochs 1900.0–2025.0; its 2030.0 column is the 2025.0 model carried forward
//! by the 2025–2030 secular variation (degrees 1–8). Between epochs the coefficients are
//! interpolated linearly, as the IGRF prescribes.

use std::sync::OnceLock;

use crate::truth::math::V3;

/// The IGRF reference radius, m.
pub const A_M: f64 = 6_371_200.0;
/// Highest degree.
pub const N_MAX: usize = 13;
const N_COEF: usize = (N_MAX + 1) * (N_MAX + 1);

const SHC: &str = include_str!("../../data/IGRF14.shc");

/// The coefficient table: epochs (decimal years) and, per epoch, `g[n][m]` and `h[n][m]`
/// flattened as `n * (N_MAX + 1) + m`, nT.
#[derive(Debug)]
pub struct Igrf {
    epochs: Vec<f64>,
    g: Vec<[f64; N_COEF]>,
    h: Vec<[f64; N_COEF]>,
}

/// Why the field could not be computed.
#[derive(Debug, Clone, PartialEq)]
pub enum IgrfError {
    /// The date lies outside the table (decimal year).
    OutsideEpochs(f64),
    /// The position is at the Earth's centre or not finite.
    BadPosition,
}

impl std::fmt::Display for IgrfError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            IgrfError::OutsideEpochs(y) => {
                write!(f, "IGRF-14 covers 1900.0 to 2030.0; the date is {y:.3}")
            }
            IgrfError::BadPosition => write!(f, "IGRF-14: position not finite or at the centre"),
        }
    }
}

impl Igrf {
    /// The IGRF-14 table, parsed once.
    pub fn get() -> &'static Igrf {
        static T: OnceLock<Igrf> = OnceLock::new();
        T.get_or_init(|| Igrf::parse(SHC).expect("the bundled IGRF-14 table parses"))
    }

    /// Parse a table in the SHC format (comment lines `#`; a line `nmin nmax ntimes
    /// order step start end`; the epochs; rows `n m value…`, negative `m` for `h`).
    pub fn parse(text: &str) -> Result<Igrf, String> {
        let mut lines = text
            .lines()
            .map(str::trim)
            .filter(|l| !l.is_empty() && !l.starts_with('#'));
        let head = lines.next().ok_or("no header line")?;
        let ntimes: usize = head
            .split_whitespace()
            .nth(2)
            .and_then(|s| s.parse().ok())
            .ok_or("header: no epoch count")?;
        let epochs: Vec<f64> = lines
            .next()
            .ok_or("no epoch line")?
            .split_whitespace()
            .map(|s| s.parse::<f64>().map_err(|e| format!("epoch {s}: {e}")))
            .collect::<Result<_, _>>()?;
        if epochs.len() != ntimes || epochs.windows(2).any(|w| w[1] <= w[0]) {
            return Err(format!("{} epochs, header says {ntimes}", epochs.len()));
        }
        let mut g = vec![[0.0; N_COEF]; ntimes];
        let mut h = vec![[0.0; N_COEF]; ntimes];
        let mut rows = 0;
        for line in lines {
            let f: Vec<&str> = line.split_whitespace().collect();
            if f.len() != ntimes + 2 {
                return Err(format!("row `{line}`: {} fields", f.len()));
            }
            let n: usize = f[0].parse().map_err(|_| format!("row `{line}`: n"))?;
            let m: i64 = f[1].parse().map_err(|_| format!("row `{line}`: m"))?;
            let ma = m.unsigned_abs() as usize;
            if n == 0 || n > N_MAX || ma > n {
                return Err(format!("row `{line}`: degree/order out of range"));
            }
            for (k, v) in f[2..].iter().enumerate() {
                let v: f64 = v.parse().map_err(|_| format!("row `{line}`: value {v}"))?;
                let t = if m < 0 { &mut h[k] } else { &mut g[k] };
                t[n * (N_MAX + 1) + ma] = v;
            }
            rows += 1;
        }
        // Degree 13: 13·15 = 195 Gauss coefficients.
        if rows != N_MAX * (N_MAX + 2) {
            return Err(format!("{rows} coefficient rows, expected 195"));
        }
        Ok(Igrf { epochs, g, h })
    }

    /// The coefficients at decimal year `year`, interpolated linearly between epochs.
    fn at(&self, year: f64) -> Result<([f64; N_COEF], [f64; N_COEF]), IgrfError> {
        let (first, last) = (self.epochs[0], self.epochs[self.epochs.len() - 1]);
        if !(first..=last).contains(&year) {
            return Err(IgrfError::OutsideEpochs(year));
        }
        let i = self
            .epochs
            .windows(2)
            .position(|w| year <= w[1])
            .unwrap_or(self.epochs.len() - 2);
        let f = (year - self.epochs[i]) / (self.epochs[i + 1] - self.epochs[i]);
        let mix = |t: &[[f64; N_COEF]]| -> [f64; N_COEF] {
            core::array::from_fn(|k| t[i][k] + f * (t[i + 1][k] - t[i][k]))
        };
        Ok((mix(&self.g), mix(&self.h)))
    }

    /// Field at an ECEF position (m) at decimal year `year`, in ECEF, T.
    pub fn field_ecef(&self, r_ecef: &V3, year: f64) -> Result<V3, IgrfError> {
        let r = r_ecef.norm();
        if !r.is_finite() || r < 1.0 {
            return Err(IgrfError::BadPosition);
        }
        let theta = (r_ecef.z / r).clamp(-1.0, 1.0).acos();
        let phi = r_ecef.y.atan2(r_ecef.x);
        let [br, bt, bp] = self.field_spherical(r, theta, phi, year)?;
        let (st, ct) = theta.sin_cos();
        let (sp, cp) = phi.sin_cos();
        let r_hat = V3::new(st * cp, st * sp, ct);
        let t_hat = V3::new(ct * cp, ct * sp, -st);
        let p_hat = V3::new(-sp, cp, 0.0);
        Ok((r_hat * br + t_hat * bt + p_hat * bp) * 1e-9)
    }

    /// Field components `[B_r, B_θ, B_φ]`, nT, at geocentric radius `r` (m),
    /// colatitude `theta` and east longitude `phi` (rad).
    pub fn field_spherical(
        &self,
        r: f64,
        theta: f64,
        phi: f64,
        year: f64,
    ) -> Result<[f64; 3], IgrfError> {
        self.field_degrees(r, theta, phi, year, 1)
    }

    /// [`Igrf::field_spherical`] summed over degrees `n_min..=13` only.
    pub fn field_degrees(
        &self,
        r: f64,
        theta: f64,
        phi: f64,
        year: f64,
        n_min: usize,
    ) -> Result<[f64; 3], IgrfError> {
        let (g, h) = self.at(year)?;
        let (p, dp) = schmidt_legendre(theta);
        // sin θ is 0 only at the poles; there B_φ's limit is finite and the
        // tiny floor keeps the sum finite too.
        let st = theta.sin().abs().max(1e-12);
        let (mut br, mut bt, mut bp) = (0.0, 0.0, 0.0);
        let ar = A_M / r;
        let mut arn = ar * ar; // (a/r)^(n+2) for n = 0
        for n in 1..=N_MAX {
            arn *= ar;
            if n < n_min {
                continue;
            }
            let (mut sr, mut stt, mut sp) = (0.0, 0.0, 0.0);
            for m in 0..=n {
                let k = n * (N_MAX + 1) + m;
                let (sm, cm) = (m as f64 * phi).sin_cos();
                let c = g[k] * cm + h[k] * sm;
                sr += c * p[k];
                stt += c * dp[k];
                sp += m as f64 * (g[k] * sm - h[k] * cm) * p[k];
            }
            br += (n as f64 + 1.0) * arn * sr;
            bt -= arn * stt;
            bp += arn * sp / st;
        }
        Ok([br, bt, bp])
    }
}

/// Schmidt semi-normalised associated Legendre functions `P_n^m(cos θ)` and their
/// θ-derivatives, indexed `n * (N_MAX + 1) + m`.
fn schmidt_legendre(theta: f64) -> ([f64; N_COEF], [f64; N_COEF]) {
    let (s, c) = theta.sin_cos();
    let mut p = [0.0; N_COEF];
    let mut d = [0.0; N_COEF];
    let ix = |n: usize, m: usize| n * (N_MAX + 1) + m;
    p[0] = 1.0;
    for n in 1..=N_MAX {
        // The diagonal: P_1^1 = sin θ, P_n^n = √((2n−1)/2n) sin θ P_{n−1}^{n−1}.
        let k = if n == 1 {
            1.0
        } else {
            ((2 * n - 1) as f64 / (2 * n) as f64).sqrt()
        };
        p[ix(n, n)] = k * s * p[ix(n - 1, n - 1)];
        d[ix(n, n)] = k * (c * p[ix(n - 1, n - 1)] + s * d[ix(n - 1, n - 1)]);
        // Below it: √(n²−m²) P_n^m = (2n−1) cos θ P_{n−1}^m − √((n−1)²−m²) P_{n−2}^m.
        for m in 0..n {
            let nm = ((n * n - m * m) as f64).sqrt();
            let a = (2 * n - 1) as f64;
            let (p2, d2, b) = if n >= 2 && m < n - 1 {
                (
                    p[ix(n - 2, m)],
                    d[ix(n - 2, m)],
                    (((n - 1) * (n - 1) - m * m) as f64).sqrt(),
                )
            } else {
                (0.0, 0.0, 0.0)
            };
            p[ix(n, m)] = (a * c * p[ix(n - 1, m)] - b * p2) / nm;
            d[ix(n, m)] = (a * (c * d[ix(n - 1, m)] - s * p[ix(n - 1, m)]) - b * d2) / nm;
        }
    }
    (p, d)
}

/// Decimal year of a Julian day (the fraction of its calendar year elapsed).
pub fn decimal_year(jd: f64) -> f64 {
    let (y, _, _) = crate::truth::astro::calendar(jd);
    let j0 = crate::truth::astro::julian_day(y, 1, 1);
    let j1 = crate::truth::astro::julian_day(y + 1, 1, 1);
    y as f64 + (jd - j0) / (j1 - j0)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Witness values from an independent implementation (ppigrf 2.1.0, `igrf_gc`, the
    /// same IGRF-14 table): geocentric radius km, colatitude, longitude, date, and
    /// `B_r, B_θ, B_φ` nT.
    #[test]
    fn matches_an_independent_synthesis() {
        let jd = |y, m, d| crate::truth::astro::julian_day(y, m, d);
        let rows: [(f64, f64, f64, f64, [f64; 3]); 5] = [
            (
                6871.2,
                30.0,
                45.0,
                jd(2026, 3, 20),
                [-42367.90, -11336.62, 2608.68],
            ),
            (
                6871.2,
                100.0,
                -120.0,
                jd(2026, 3, 20),
                [3684.88, -22904.39, 4019.20],
            ),
            (
                6778.0,
                150.0,
                200.0,
                jd(2027, 7, 1),
                [45251.59, -9201.46, 9485.66],
            ),
            (
                6371.2,
                56.0,
                -3.0,
                jd(2025, 1, 1),
                [-30971.05, -28982.16, 266.68],
            ),
            (
                6900.0,
                89.0,
                10.0,
                jd(2012, 6, 1),
                [9733.48, -22590.12, -1203.71],
            ),
        ];
        let m = Igrf::get();
        for (r, th, ph, jd, want) in rows {
            let got = m
                .field_spherical(
                    r * 1e3,
                    f64::to_radians(th),
                    f64::to_radians(ph),
                    decimal_year(jd),
                )
                .unwrap();
            // Dates agree to the day; the secular variation is ≤ 30 nT/yr (0.1 nT/day).
            for k in 0..3 {
                assert!(
                    (got[k] - want[k]).abs() < 0.5,
                    "{r} {th} {ph}: {got:?} vs {want:?}"
                );
            }
        }
    }

    /// The published IGRF-14 2025.0 dipole term g₁⁰ = −29350.0 nT is read as such; the
    /// ECEF vector's radial part is the spherical B_r; dates past 2030.0 and the
    /// Earth's centre are refused.
    #[test]
    fn degree_one_and_the_ecef_rotation() {
        let m = Igrf::get();
        let (g, _) = m.at(2025.0).unwrap();
        assert_eq!(g[N_MAX + 1], -29350.0);
        let year = 2026.0;
        let p = V3::new(3.0e6, -4.0e6, 5.5e6);
        let b = m.field_ecef(&p, year).unwrap() * 1e9;
        let r = p.norm();
        let th = (p.z / r).acos();
        let ph = p.y.atan2(p.x);
        let [br, _, _] = m.field_spherical(r, th, ph, year).unwrap();
        assert!((b.dot(&(p / r)) - br).abs() < 1e-6);
        assert!(m.field_ecef(&p, 2031.0).is_err());
        assert!(m.field_ecef(&V3::zeros(), 2026.0).is_err());
    }

    /// Parseval on the sphere (the Lowes–Mauersberger spectrum): the mean of |B|² over
    /// a sphere of radius r is Σₙ (n+1)(a/r)^(2n+4) Σₘ (gₙᵐ² + hₙᵐ²). Checked for the
    /// non-dipole part (degrees 2–13) at 500 km, by quadrature on an equal-area grid:
    /// every degree's normalisation and the derivatives enter it.
    #[test]
    fn the_mean_square_field_is_the_lowes_spectrum() {
        let m = Igrf::get();
        let year = 2026.5;
        let r = A_M + 500e3;
        let (g, h) = m.at(year).unwrap();
        let mut want = 0.0;
        for n in 2..=N_MAX {
            let s: f64 = (0..=n)
                .map(|k| g[n * (N_MAX + 1) + k].powi(2) + h[n * (N_MAX + 1) + k].powi(2))
                .sum();
            want += (n as f64 + 1.0) * (A_M / r).powi(2 * n as i32 + 4) * s;
        }
        // Equal-area grid: uniform in cos θ and φ, midpoints.
        let (nt, np) = (200, 400);
        let mut sum = 0.0;
        for i in 0..nt {
            let ct = -1.0 + (2.0 * i as f64 + 1.0) / nt as f64;
            for j in 0..np {
                let ph = (j as f64 + 0.5) / np as f64 * std::f64::consts::TAU;
                let b = m.field_degrees(r, ct.acos(), ph, year, 2).unwrap();
                sum += b.iter().map(|x| x * x).sum::<f64>();
            }
        }
        let got = sum / (nt * np) as f64;
        assert!((got / want - 1.0).abs() < 1e-4, "{got} vs {want}");
        // 8.4 µT RMS of non-dipole field at 500 km: what a centred dipole on board misses.
        assert!((7.0e3..10.0e3).contains(&want.sqrt()), "{}", want.sqrt());
    }

    #[test]
    fn refuses_a_broken_table() {
        assert!(Igrf::parse("").is_err());
        assert!(Igrf::parse("1 13 2 2 1 2020 2025\n2020.0 2025.0\n1 0 1.0\n").is_err());
        assert!(Igrf::parse("1 13 2 2 1 2020 2025\n2020.0 2025.0\n14 0 1 2\n").is_err());
    }
}
