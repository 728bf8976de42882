//! CCSDS Attitude Ephemeris Messages (CCSDS 504.0-B, version 1.0, KVN form) from a run
//! folder's `estimate.csv` (and `truth.csv`, a second segment, when present).
//!
//! Frames and convention, stated in each file's COMMENT lines too: `REF_FRAME_A =
//! EME2000` (the simulator's J2000 ECI), `REF_FRAME_B = SC_BODY_1`, `ATTITUDE_DIR =
//! A2B`, `QUATERNION_TYPE = LAST` (q1 q2 q3 vector part, q4 scalar): the quaternion
//! maps EME2000 vector components to body components, `v_B = A(q) v_A`,
//! `A(q) = (q4² − |q₁₂₃|²) I + 2 q₁₂₃ q₁₂₃ᵀ − 2 q4 [q₁₂₃ ×]`. Times are UTC, ISO 8601 to
//! the millisecond.

use std::path::Path;

use crate::table;
use crate::truth::astro::Epoch;

/// Attitude rows: seconds since the run's epoch, quaternion scalar last.
pub type Rows = Vec<(f64, [f64; 4])>;

/// A segment's keywords.
pub type Keywords = Vec<(String, String)>;

/// Parsed data lines: epoch and quaternion.
pub type DataRows = Vec<(Epoch, [f64; 4])>;

/// One attitude segment: a name and `(t since epoch s, q)` rows.
#[derive(Debug, Clone, PartialEq)]
pub struct Segment {
    /// OBJECT_NAME.
    pub object: String,
    /// Rows.
    pub rows: Rows,
}

/// Read `t, q1..q4` from a run CSV (`estimate.csv` or `truth.csv`): the epoch from its
/// first `#` line (`… since epoch_utc <ISO> …`), the rows after the header.
pub fn read_run_csv(path: &Path) -> Result<(Epoch, Rows), String> {
    let text = std::fs::read_to_string(path).map_err(|e| format!("{}: {e}", path.display()))?;
    let first = text.lines().next().unwrap_or("");
    let epoch = first
        .split("epoch_utc ")
        .nth(1)
        .and_then(|r| r.split([';', ' ']).next())
        .ok_or_else(|| format!("{}:1: no `epoch_utc` in the header line", path.display()))
        .and_then(|s| {
            Epoch::parse(s).map_err(|e| format!("{}:1: epoch_utc: {e}", path.display()))
        })?;
    let mut reader = table::open(path)?;
    let header = table::header(path, &mut reader)?;
    if header.get(..5) != Some(&["t", "q1", "q2", "q3", "q4"].map(String::from)[..]) {
        return Err(format!(
            "{}: header `{}`: expected t,q1,q2,q3,q4,…",
            path.display(),
            header.join(",")
        ));
    }
    let mut rows = Vec::new();
    for row in reader.records() {
        let row = row.map_err(|e| table::error(path, &e))?;
        let line = row.position().map_or(0, csv::Position::line);
        let num = |k: usize| -> Result<f64, String> {
            row[k]
                .parse::<f64>()
                .ok()
                .filter(|v| v.is_finite())
                .ok_or_else(|| {
                    format!(
                        "{}:{line}: field `{}` not a number",
                        path.display(),
                        header[k]
                    )
                })
        };
        rows.push((num(0)?, [num(1)?, num(2)?, num(3)?, num(4)?]));
    }
    if rows.is_empty() {
        return Err(format!("{}: no rows", path.display()));
    }
    Ok((epoch, rows))
}

/// The AEM text: one segment per entry of `segments`.
pub fn write(epoch: &Epoch, segments: &[Segment], creation: &str) -> String {
    let mut s = String::new();
    s += "CCSDS_AEM_VERS = 1.0\n";
    s += "COMMENT Written by host-sim export --aem.\n";
    s += &format!("CREATION_DATE = {}\n", strip_z(creation));
    s += "ORIGINATOR = host-sim\n";
    for seg in segments {
        let (Some(first), Some(last)) = (seg.rows.first(), seg.rows.last()) else {
            continue;
        };
        let (t0, t1) = (iso(epoch, first.0), iso(epoch, last.0));
        s += "\nMETA_START\n";
        s += "COMMENT Quaternion scalar last: v_B = A(q) v_A, A(q) = (q4^2 - |q123|^2) I + 2 q123 q123' - 2 q4 [q123 x]\n";
        s += "COMMENT Frame A EME2000 is the simulator's J2000 ECI; frame B the spacecraft body axes\n";
        s += &format!("OBJECT_NAME = {}\n", seg.object);
        s += "OBJECT_ID = UNKNOWN\n";
        s += "CENTER_NAME = EARTH\n";
        s += "REF_FRAME_A = EME2000\n";
        s += "REF_FRAME_B = SC_BODY_1\n";
        s += "ATTITUDE_DIR = A2B\n";
        s += "TIME_SYSTEM = UTC\n";
        s += &format!(
            "START_TIME = {t0}\nUSEABLE_START_TIME = {t0}\nUSEABLE_STOP_TIME = {t1}\nSTOP_TIME = {t1}\n"
        );
        s += "ATTITUDE_TYPE = QUATERNION\n";
        s += "QUATERNION_TYPE = LAST\n";
        s += "INTERPOLATION_METHOD = LINEAR\n";
        s += "INTERPOLATION_DEGREE = 1\n";
        s += "META_STOP\n\nDATA_START\n";
        for (t, q) in &seg.rows {
            s += &format!(
                "{} {:.9} {:.9} {:.9} {:.9}\n",
                iso(epoch, *t),
                q[0],
                q[1],
                q[2],
                q[3]
            );
        }
        s += "DATA_STOP\n";
    }
    s
}

fn strip_z(s: &str) -> &str {
    s.strip_suffix('Z').unwrap_or(s)
}

/// AEM times carry no zone letter (TIME_SYSTEM says UTC).
fn iso(epoch: &Epoch, t: f64) -> String {
    strip_z(&epoch.plus(t).to_iso()).to_string()
}

/// A parsed AEM: each segment's keywords and `(epoch, q)` rows.
#[derive(Debug, Clone, PartialEq)]
pub struct Parsed {
    /// Header keywords.
    pub header: Keywords,
    /// Per segment: metadata keywords and rows.
    pub segments: Vec<(Keywords, DataRows)>,
}

/// Parse an AEM in KVN form (quaternion segments), refusing what is malformed.
pub fn parse(text: &str) -> Result<Parsed, String> {
    let mut out = Parsed {
        header: Vec::new(),
        segments: Vec::new(),
    };
    #[derive(PartialEq)]
    enum At {
        Header,
        Meta,
        Between,
        Data,
    }
    let mut at = At::Header;
    for (i, raw) in text.lines().enumerate() {
        let line = raw.trim();
        let n = i + 1;
        if line.is_empty() || line.starts_with("COMMENT") {
            continue;
        }
        match (line, &at) {
            ("META_START", At::Header | At::Between) => {
                out.segments.push((Vec::new(), Vec::new()));
                at = At::Meta;
            }
            ("META_STOP", At::Meta) => at = At::Between,
            ("DATA_START", At::Between) => at = At::Data,
            ("DATA_STOP", At::Data) => at = At::Between,
            (_, At::Header | At::Meta) => {
                let (k, v) = line
                    .split_once('=')
                    .ok_or_else(|| format!("line {n}: `{line}` is not KEY = value"))?;
                let kv = (k.trim().to_string(), v.trim().to_string());
                match at {
                    At::Header => out.header.push(kv),
                    _ => out.segments.last_mut().ok_or("no segment")?.0.push(kv),
                }
            }
            (_, At::Data) => {
                let f: Vec<&str> = line.split_whitespace().collect();
                if f.len() != 5 {
                    return Err(format!("line {n}: {} fields, 5 expected", f.len()));
                }
                let e = Epoch::parse(&format!("{}Z", f[0]))
                    .map_err(|e| format!("line {n}: epoch `{}`: {e}", f[0]))?;
                let mut q = [0.0; 4];
                for k in 0..4 {
                    q[k] = f[k + 1]
                        .parse()
                        .map_err(|_| format!("line {n}: `{}` is not a number", f[k + 1]))?;
                }
                out.segments.last_mut().ok_or("no segment")?.1.push((e, q));
            }
            (_, At::Between) => return Err(format!("line {n}: `{line}` outside a block")),
        }
    }
    if at != At::Between || out.segments.is_empty() {
        return Err("the message ends inside a block or has no segment".into());
    }
    Ok(out)
}

/// Write `OUT` from the run folder `dir`: the estimate, and the truth when
/// `truth.csv` is there.
pub fn export(dir: &Path, out: &Path, creation: &str) -> Result<usize, String> {
    let (epoch, est) = read_run_csv(&dir.join("estimate.csv"))?;
    let mut segs = vec![Segment {
        object: "ESTIMATE".into(),
        rows: est,
    }];
    let truth = dir.join("truth.csv");
    if truth.exists() {
        let (e2, rows) = read_run_csv(&truth)?;
        if e2 != epoch {
            return Err("truth.csv and estimate.csv name different epochs".into());
        }
        segs.push(Segment {
            object: "TRUTH".into(),
            rows,
        });
    }
    std::fs::write(out, write(&epoch, &segs, creation))
        .map_err(|e| format!("{}: {e}", out.display()))?;
    Ok(segs.len())
}
