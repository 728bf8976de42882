//! A run folder read back: `truth.csv` and `estimate.csv` into the samples the plots
//! draw, so `plot DIR` redraws a run without flying it.

use std::collections::HashMap;
use std::path::Path;

use crate::run::record::Sample;
use crate::table;
use crate::truth::math::{Q, V3, att_error};

/// A CSV of numbers: the header's column names and the rows (lines starting `#`
/// skipped; an empty field is NaN). A field that is not a number is an error naming
/// file, line and column; so is a row with more or fewer fields than the header.
pub fn read_numbers(path: &Path) -> Result<(Vec<String>, Vec<Vec<f64>>), String> {
    let mut r = table::open(path)?;
    let header = table::header(path, &mut r)?;
    let mut rows = Vec::new();
    for rec in r.records() {
        let rec = rec.map_err(|e| table::error(path, &e))?;
        let line = rec.position().map_or(0, csv::Position::line);
        let row = header
            .iter()
            .zip(rec.iter())
            .map(|(name, s)| {
                if s.is_empty() {
                    return Ok(f64::NAN);
                }
                s.parse().map_err(|_| {
                    format!(
                        "{}:{line}: column `{name}`: `{s}` is not a number",
                        path.display()
                    )
                })
            })
            .collect::<Result<Vec<f64>, String>>()?;
        rows.push(row);
    }
    Ok((header, rows))
}

fn columns(header: &[String], path: &Path, names: &[&str]) -> Result<Vec<usize>, String> {
    names
        .iter()
        .map(|n| {
            header
                .iter()
                .position(|h| h == n)
                .ok_or_else(|| format!("{}: no column `{n}`", path.display()))
        })
        .collect()
}

/// The 1 Hz samples of a run folder: the attitude error (truth against estimate, body
/// axes), its 1σ, the bias error against the truth's effective bias, and the trace
/// of P from the telemetered 1σ (its diagonal: the off-diagonal terms are not in the
/// files, so the NEES is the diagonal one, Σ (error/σ)²).
pub fn samples(dir: &Path) -> Result<Vec<Sample>, String> {
    samples_from(&dir.join("truth.csv"), &dir.join("estimate.csv"), true)
}

/// [`samples`] from a truth file and an estimate file wherever they are: at 1 Hz when
/// `one_hz`, else every estimate row that has a truth row.
pub fn samples_from(tp: &Path, ep: &Path, one_hz: bool) -> Result<Vec<Sample>, String> {
    let (tp, ep) = (tp.to_path_buf(), ep.to_path_buf());
    let (th, tr) = read_numbers(&tp)?;
    let (eh, er) = read_numbers(&ep)?;
    let ti = columns(&th, &tp, &["t", "q1", "q2", "q3", "q4", "bx", "by", "bz"])?;
    let ei = columns(
        &eh,
        &ep,
        &[
            "t", "q1", "q2", "q3", "q4", "bx", "by", "bz", "s1", "s2", "s3", "s4", "s5", "s6",
        ],
    )?;
    // Truth by millisecond time tag.
    let truth: HashMap<i64, &Vec<f64>> = tr
        .iter()
        .map(|r| ((r[ti[0]] * 1000.0).round() as i64, r))
        .collect();
    let mut out = Vec::new();
    let mut next = f64::NEG_INFINITY;
    for r in &er {
        let t = r[ei[0]];
        if one_hz && t + 1e-9 < next {
            continue;
        }
        let Some(x) = truth.get(&((t * 1000.0).round() as i64)) else {
            continue;
        };
        next = t.floor() + 1.0;
        let q = |row: &Vec<f64>, idx: &[usize]| {
            Q::from([row[idx[1]], row[idx[2]], row[idx[3]], row[idx[4]]])
        };
        let err = att_error(&q(x, &ti), &q(r, &ei));
        let sigma = [r[ei[8]], r[ei[9]], r[ei[10]]];
        let bias_sigma = [r[ei[11]], r[ei[12]], r[ei[13]]];
        let bias_err =
            V3::new(x[ti[5]], x[ti[6]], x[ti[7]]) - V3::new(r[ei[5]], r[ei[6]], r[ei[7]]);
        out.push(Sample {
            t,
            err: err.into(),
            sigma,
            nees_att: (0..3).map(|k| (err[k] / sigma[k]).powi(2)).sum(),
            bias_err: bias_err.into(),
            bias_sigma,
            trace_p: sigma.iter().chain(&bias_sigma).map(|s| s * s).sum(),
        });
    }
    if out.is_empty() {
        return Err(format!(
            "{}: no estimate row matches a row of {}",
            ep.display(),
            tp.display()
        ));
    }
    Ok(out)
}
