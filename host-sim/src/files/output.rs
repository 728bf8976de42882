//! The files a run writes (SPEC §4): `truth.csv`, `measurements.csv`,
//! `estimate.csv`, `summary.json`.

use std::fs::{self, File};
use std::io::{BufWriter, Write};
use std::path::Path;

use crate::run::record::EstRow;
use crate::run::{Logs, Summary};

/// Write the four files into `dir` (created if missing).
pub fn write_run(dir: &Path, summary: &Summary, logs: &Logs) -> std::io::Result<()> {
    fs::create_dir_all(dir)?;
    let epoch = format!("t: s since epoch_utc {}", summary.epoch_utc);
    let mut w = BufWriter::new(File::create(dir.join("truth.csv"))?);
    writeln!(
        w,
        "# truth.csv: {epoch}; q1..q4: true attitude quaternion ECI (J2000) → body, scalar last; wx..wz: body rate, body axes, rad/s; bx..bz: effective gyro bias (bias + scale/misalignment error × rate), body axes, rad/s; rx..rz: position, ECI (J2000), m; eclipse: 1 in the Earth's shadow; sun1_visible, sun2_visible: 1 with the Sun inside the sensor's field of view and not eclipsed; star_valid: 1 when the tracker's latest image gave a valid solution"
    )?;
    writeln!(
        w,
        "t,q1,q2,q3,q4,wx,wy,wz,bx,by,bz,rx,ry,rz,eclipse,sun1_visible,sun2_visible,star_valid"
    )?;
    for r in &logs.truth {
        write!(
            w,
            "{:.3},{:.10},{:.10},{:.10},{:.10},{:.9e},{:.9e},{:.9e},{:.9e},{:.9e},{:.9e},{:.3},{:.3},{:.3}",
            r.t,
            r.q[0],
            r.q[1],
            r.q[2],
            r.q[3],
            r.w.x,
            r.w.y,
            r.w.z,
            r.bias.x,
            r.bias.y,
            r.bias.z,
            r.r.x,
            r.r.y,
            r.r.z
        )?;
        let b = |x: bool| u8::from(x);
        writeln!(
            w,
            ",{},{},{},{}",
            b(r.eclipse),
            b(r.sun_visible[0]),
            b(r.sun_visible[1]),
            b(r.star_valid)
        )?;
    }
    w.flush()?;
    let mut w = BufWriter::new(File::create(dir.join("measurements.csv"))?);
    writeln!(
        w,
        "# measurements.csv: {epoch}; every measurement as the driver decoded it, m1..m4 by sensor: gyro rate (bias included), body axes, rad/s; star quaternion ECI (J2000) → body from the tracker, scalar last; sun1, sun2 unit Sun vector, sensor frame; mag field, body axes, T; r1..r3: the ECI (J2000) reference the filter was given (unit Sun vector; field, T)"
    )?;
    writeln!(w, "t,sensor,m1,m2,m3,m4,r1,r2,r3")?;
    for m in &logs.meas {
        write!(
            w,
            "{:.6},{},{:.9e},{:.9e},{:.9e},",
            m.t, m.sensor, m.m[0], m.m[1], m.m[2]
        )?;
        if m.n == 4 {
            write!(w, "{:.9e}", m.m[3])?;
        }
        match m.r {
            Some(r) => writeln!(w, ",{:.9e},{:.9e},{:.9e}", r[0], r[1], r[2])?,
            None => writeln!(w, ",,,")?,
        }
    }
    w.flush()?;
    write_estimate(dir, &summary.epoch_utc, &logs.est)?;
    let json = serde_json::to_string_pretty(summary).map_err(std::io::Error::other)?;
    fs::write(dir.join("summary.json"), json + "\n")
}

/// Write `estimate.csv` into `dir`: one row per estimate, times in s since `epoch_utc`.
pub fn write_estimate(dir: &Path, epoch_utc: &str, est: &[EstRow]) -> std::io::Result<()> {
    let mut w = BufWriter::new(File::create(dir.join("estimate.csv"))?);
    writeln!(
        w,
        "# estimate.csv: t: s since epoch_utc {epoch_utc}; the attitude telemetry as the ground decoded it: q1..q4 estimated quaternion ECI (J2000) → body, scalar last; bx..bz gyro bias estimate, body axes, rad/s; s1..s3 attitude error 1σ, rad, s4..s6 bias 1σ, rad/s"
    )?;
    writeln!(w, "t,q1,q2,q3,q4,bx,by,bz,s1,s2,s3,s4,s5,s6")?;
    for e in est {
        write!(w, "{:.3}", e.t)?;
        for x in e.q {
            write!(w, ",{x:.9}")?;
        }
        for x in e.bias.iter().chain(e.sigma.iter()) {
            write!(w, ",{x:.6e}")?;
        }
        writeln!(w)?;
    }
    w.flush()
}
