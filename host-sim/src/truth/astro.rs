//! Time, Earth orientation, the Sun and Earth's shadow.
//!
//! Frames: ECI is the mean equator and equinox of J2000. Earth rotation uses GMST
//! (IAU 1982) applied after IAU 1976 precession from J2000 to date; nutation (< 0.005°)
//! and polar motion are ignored. Time scales: UTC is used throughout (UTC − TT ≈ 69 s
//! moves the Sun by 0.003°).

use crate::truth::math::{M3, V3, r2, r3};

/// Seconds per day.
pub const DAY_S: f64 = 86_400.0;
/// Julian date of J2000.0.
pub const JD_J2000: f64 = 2_451_545.0;
/// Astronomical unit, m.
pub const AU_M: f64 = 1.495_978_707e11;
/// Earth's rotation rate, rad/s (docs/simulator-defaults.md).
pub const EARTH_RATE: f64 = 7.292_115_855_3e-5;

/// A UTC instant as a Julian date split for precision.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Epoch {
    /// Julian date at 0h of the day (ends in .5).
    pub jd0: f64,
    /// Seconds since `jd0`.
    pub sec: f64,
}

/// An ISO 8601 timestamp that could not be read.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct BadTimestamp(pub String);

impl std::fmt::Display for BadTimestamp {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(
            f,
            "not a UTC timestamp of the form YYYY-MM-DDTHH:MM:SS[.s]Z: {:?}",
            self.0
        )
    }
}

impl std::error::Error for BadTimestamp {}

impl Epoch {
    /// Parse `YYYY-MM-DDTHH:MM:SS[.fff]Z`.
    pub fn parse(s: &str) -> Result<Epoch, BadTimestamp> {
        let bad = || BadTimestamp(s.to_string());
        let t = s.strip_suffix('Z').ok_or_else(bad)?;
        let (date, time) = t.split_once('T').ok_or_else(bad)?;
        let d: Vec<&str> = date.split('-').collect();
        let h: Vec<&str> = time.split(':').collect();
        if d.len() != 3 || h.len() != 3 {
            return Err(bad());
        }
        let y: i32 = d[0].parse().map_err(|_| bad())?;
        let mo: u32 = d[1].parse().map_err(|_| bad())?;
        let da: u32 = d[2].parse().map_err(|_| bad())?;
        let hh: u32 = h[0].parse().map_err(|_| bad())?;
        let mm: u32 = h[1].parse().map_err(|_| bad())?;
        let ss: f64 = h[2].parse().map_err(|_| bad())?;
        if !(1..=12).contains(&mo)
            || !(1..=days_in_month(y, mo)).contains(&da)
            || hh > 23
            || mm > 59
            || !(0.0..61.0).contains(&ss)
        {
            return Err(bad());
        }
        Ok(Epoch {
            jd0: julian_day(y, mo, da),
            sec: f64::from(hh * 3600 + mm * 60) + ss,
        })
    }

    /// ISO 8601 to the millisecond, `YYYY-MM-DDTHH:MM:SS.sssZ` (what [`Epoch::parse`]
    /// reads back).
    pub fn to_iso(&self) -> String {
        let ms_total = (self.sec * 1000.0).round() as i64;
        let days = ms_total.div_euclid(86_400_000);
        let ms = ms_total.rem_euclid(86_400_000);
        let (y, mo, d) = calendar(self.jd0 + days as f64);
        let (h, m, s) = (ms / 3_600_000, ms / 60_000 % 60, ms % 60_000);
        format!(
            "{y:04}-{mo:02}-{d:02}T{h:02}:{m:02}:{:02}.{:03}Z",
            s / 1000,
            s % 1000
        )
    }

    /// This instant plus `dt` seconds.
    pub fn plus(&self, dt: f64) -> Epoch {
        Epoch {
            jd0: self.jd0,
            sec: self.sec + dt,
        }
    }

    /// Julian date (UTC).
    pub fn jd(&self) -> f64 {
        self.jd0 + self.sec / DAY_S
    }

    /// Julian centuries since J2000.
    pub fn centuries(&self) -> f64 {
        (self.jd() - JD_J2000) / 36_525.0
    }

    /// Calendar year and day of year (1-based) at this instant.
    pub fn year_and_day(&self) -> (i32, u16) {
        let (y, m, d) = calendar(self.jd());
        let jan1 = julian_day(y, 1, 1);
        let doy = (julian_day(y, m, d) - jan1) as u16 + 1;
        (y, doy)
    }
}

/// Days in month `m` (1–12) of year `y`, Gregorian calendar.
pub fn days_in_month(y: i32, m: u32) -> u32 {
    let leap = (y % 4 == 0 && y % 100 != 0) || y % 400 == 0;
    match m {
        2 if leap => 29,
        2 => 28,
        4 | 6 | 9 | 11 => 30,
        _ => 31,
    }
}

/// Julian day number at 0h UTC (Meeus, *Astronomical Algorithms*, ch. 7).
pub fn julian_day(y: i32, m: u32, d: u32) -> f64 {
    let (y, m) = if m <= 2 { (y - 1, m + 12) } else { (y, m) };
    let a = (f64::from(y) / 100.0).floor();
    let b = 2.0 - a + (a / 4.0).floor();
    (365.25 * (f64::from(y) + 4716.0)).floor()
        + (30.6001 * f64::from(m + 1)).floor()
        + f64::from(d)
        + b
        - 1524.5
}

/// Calendar date of a Julian date (Meeus ch. 7), day truncated.
pub fn calendar(jd: f64) -> (i32, u32, u32) {
    let z = (jd + 0.5).floor();
    let alpha = ((z - 1_867_216.25) / 36_524.25).floor();
    let a = z + 1.0 + alpha - (alpha / 4.0).floor();
    let b = a + 1524.0;
    let c = ((b - 122.1) / 365.25).floor();
    let d = (365.25 * c).floor();
    let e = ((b - d) / 30.6001).floor();
    let day = (b - d - (30.6001 * e).floor()) as u32;
    let month = if e < 14.0 { e - 1.0 } else { e - 13.0 } as u32;
    let year = if month > 2 { c - 4716.0 } else { c - 4715.0 } as i32;
    (year, month, day)
}

/// IAU 1976 precession matrix `P`, J2000 → mean of date: `v_date = P v_J2000`.
pub fn precession(t: f64) -> M3 {
    let as2r = std::f64::consts::PI / (180.0 * 3600.0);
    let zeta = (2306.2181 * t + 0.30188 * t * t + 0.017998 * t * t * t) * as2r;
    let z = (2306.2181 * t + 1.09468 * t * t + 0.018203 * t * t * t) * as2r;
    let theta = (2004.3109 * t - 0.42665 * t * t - 0.041833 * t * t * t) * as2r;
    r3(-z) * r2(theta) * r3(-zeta)
}

/// Greenwich mean sidereal time, rad (IAU 1982, with UT1 ≈ UTC).
pub fn gmst(e: &Epoch) -> f64 {
    let d = e.jd() - JD_J2000;
    let t = d / 36_525.0;
    let deg =
        280.460_618_37 + 360.985_647_366_29 * d + 0.000_387_933 * t * t - t * t * t / 38_710_000.0;
    deg.rem_euclid(360.0).to_radians()
}

/// ECI (J2000) → ECEF rotation.
pub fn eci_to_ecef(e: &Epoch) -> M3 {
    r3(gmst(e)) * precession(e.centuries())
}

/// ECI → ECEF with a precession matrix computed once for the run: precession moves
/// 50″ a year, 0.14″ a day, far below every sensor here.
pub fn eci_to_ecef_with(p: &M3, e: &Epoch) -> M3 {
    r3(gmst(e)) * p
}

/// Sun right ascension and declination of date (rad) and distance (AU), from the
/// Astronomical Almanac's low-precision formulae (about 0.01° for 1950–2050).
pub fn sun_ra_dec_of_date(e: &Epoch) -> (f64, f64, f64) {
    let n = e.jd() - JD_J2000;
    let l = (280.460 + 0.985_647_4 * n).rem_euclid(360.0);
    let g = (357.528 + 0.985_600_3 * n).rem_euclid(360.0).to_radians();
    let lambda = (l + 1.915 * g.sin() + 0.020 * (2.0 * g).sin()).to_radians();
    let eps = (23.439 - 0.000_000_4 * n).to_radians();
    let ra = (eps.cos() * lambda.sin()).atan2(lambda.cos());
    let dec = (eps.sin() * lambda.sin()).asin();
    let r = 1.000_14 - 0.016_71 * g.cos() - 0.000_14 * (2.0 * g).cos();
    (ra.rem_euclid(std::f64::consts::TAU), dec, r)
}

/// Sun position in ECI (J2000), m.
pub fn sun_eci(e: &Epoch) -> V3 {
    sun_eci_with(&precession(e.centuries()), e)
}

/// [`sun_eci`] with a precomputed precession matrix (see [`eci_to_ecef_with`]).
pub fn sun_eci_with(p: &M3, e: &Epoch) -> V3 {
    let (ra, dec, r) = sun_ra_dec_of_date(e);
    let v_date = V3::new(dec.cos() * ra.cos(), dec.cos() * ra.sin(), dec.sin()) * (r * AU_M);
    p.transpose() * v_date
}

/// Cylindrical Earth shadow: behind Earth relative to the Sun and within one Earth
/// radius of the Earth–Sun line.
pub fn in_shadow(r_eci: &V3, sun_dir: &V3, earth_radius: f64) -> bool {
    let along = r_eci.dot(sun_dir);
    along < 0.0 && (r_eci - sun_dir * along).norm() < earth_radius
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn sun_matches_meeus_example_25a() {
        // Meeus, Astronomical Algorithms (2nd ed.), Example 25.a: 1992 October 13.0 TD,
        // apparent RA 13h13m31.4s = 198.38083°, Dec −7°47′06″ = −7.78507°, R 0.99766 AU.
        // The almanac formula's stated accuracy is 0.01°.
        let e = Epoch {
            jd0: julian_day(1992, 10, 13),
            sec: 0.0,
        };
        let (ra, dec, r) = sun_ra_dec_of_date(&e);
        assert!(
            (ra.to_degrees() - 198.38083).abs() < 0.01,
            "RA {}",
            ra.to_degrees()
        );
        assert!(
            (dec.to_degrees() - -7.78507).abs() < 0.01,
            "Dec {}",
            dec.to_degrees()
        );
        assert!((r - 0.99766).abs() < 1e-4, "R {r}");
    }

    #[test]
    fn sun_is_on_the_equator_at_the_2026_march_equinox() {
        // The 2026 March equinox is 2026-03-20 14:46 UTC (published almanac value):
        // the Sun's declination of date crosses zero and its RA is 0h.
        let e = Epoch::parse("2026-03-20T14:46:00Z").unwrap();
        let (ra, dec, _) = sun_ra_dec_of_date(&e);
        let ra_deg = if ra > std::f64::consts::PI {
            ra - std::f64::consts::TAU
        } else {
            ra
        }
        .to_degrees();
        // 0.01° formula accuracy plus up to half a minute of rounding in the published
        // equinox time (the Sun moves 0.0007° per minute).
        assert!(dec.to_degrees().abs() < 0.015, "Dec {}", dec.to_degrees());
        assert!(ra_deg.abs() < 0.035, "RA {ra_deg}");
        // In J2000 coordinates the equinox of date sits at RA −(ζ + z) ≈ −0.336°.
        let s = sun_eci(&e).normalize();
        let ra2000 = s.y.atan2(s.x).to_degrees();
        assert!((ra2000 + 0.336).abs() < 0.04, "J2000 RA {ra2000}");
    }

    #[test]
    fn julian_dates_and_calendar() {
        // Meeus Example 7.a: 1957 October 4.81 → JD 2436116.31.
        assert!((julian_day(1957, 10, 4) + 0.81 - 2_436_116.31).abs() < 1e-9);
        assert_eq!(calendar(2_436_116.31), (1957, 10, 4));
        let e = Epoch::parse("2026-03-20T14:46:00Z").unwrap();
        assert_eq!(e.year_and_day(), (2026, 79));
        assert!(Epoch::parse("2026-13-01T00:00:00Z").is_err());
        assert!(Epoch::parse("2026-03-20 14:46:00").is_err());
    }

    #[test]
    fn gmst_matches_meeus_example_12a() {
        // Meeus Example 12.a: 1987 April 10, 0h UT → GMST 13h10m46.3668s.
        let e = Epoch {
            jd0: julian_day(1987, 4, 10),
            sec: 0.0,
        };
        let want = (13.0 + 10.0 / 60.0 + 46.3668 / 3600.0) * 15.0;
        assert!((gmst(&e).to_degrees() - want).abs() < 1e-5);
    }
}
