//! On-board time: GPS seconds (what the receiver gives) to UTC days from J2000.
//!
//! GPS time counts from 1980-01-06T00:00:00 without leap seconds; UTC = GPS − leap
//! seconds (18 s since 2017-01-01, a configuration value uploaded by command). J2000.0
//! here is 2000-01-01T12:00:00 UTC, 630 763 213 s of GPS time (7 300.5 days plus the 13
//! leap seconds of 2000). An f64 of seconds resolves 0.1 µs over the mission.

/// GPS seconds at 2000-01-01T12:00:00 UTC, before leap seconds: 7 300.5 × 86 400.
pub const GPS_S_AT_J2000_NO_LEAP: f64 = 630_763_200.0;
/// GPS − UTC since 2017-01-01, s.
pub const LEAP_S_2017: f64 = 18.0;
/// Seconds per day.
pub const DAY_S: f64 = 86_400.0;

/// UTC seconds since J2000 of a GPS time with `leap_s` leap seconds.
#[must_use]
pub fn utc_s_since_j2000(gps_s: f64, leap_s: f64) -> f64 {
    gps_s - leap_s - GPS_S_AT_J2000_NO_LEAP
}

/// UTC days since J2000 (the `n` of the Almanac's formulas).
#[must_use]
pub fn utc_days_since_j2000(gps_s: f64, leap_s: f64) -> f64 {
    utc_s_since_j2000(gps_s, leap_s) / DAY_S
}

/// GPS seconds of a UTC calendar instant (proleptic Gregorian, valid 1980–2100), for
/// commands and tests: `year, month, day, hour, minute, second`, `leap_s` in force.
#[must_use]
pub fn gps_s_from_utc(ymd: (i32, u32, u32), hms: (u32, u32, f64), leap_s: f64) -> f64 {
    let days = days_from_civil(ymd.0, ymd.1, ymd.2) - days_from_civil(1980, 1, 6);
    let (h, m, s) = hms;
    days as f64 * DAY_S + f64::from(h * 3600 + m * 60) + s + leap_s
}

/// Days from 1970-01-01 of a Gregorian date (Hinnant's algorithm).
fn days_from_civil(y: i32, m: u32, d: u32) -> i64 {
    let y = i64::from(if m <= 2 { y - 1 } else { y });
    let era = y.div_euclid(400);
    let yoe = y - era * 400;
    let m = i64::from(m);
    let doy = (153 * (if m > 2 { m - 3 } else { m + 9 }) + 2) / 5 + i64::from(d) - 1;
    let doe = yoe * 365 + yoe / 4 - yoe / 100 + doy;
    era * 146_097 + doe - 719_468
}

/// Decimal year of a UTC day count from J2000 (for the field model's date).
#[must_use]
pub fn decimal_year(days_since_j2000: f64) -> f64 {
    2000.0 + (days_since_j2000 + 0.5) / 365.25
}
