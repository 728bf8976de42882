//! `cargo xtask readme [--check]`: the README's figures, rendered from the counts block
//! of BENCHMARKS.md (which `cargo xtask bench` writes), so the README cannot quote a
//! figure the benchmarks no longer give. `--check` fails when the README's section is
//! not what the committed BENCHMARKS.md renders.

use std::collections::BTreeMap;
use std::fs;

use crate::root;

const BEGIN: &str = "<!-- figures: written by `cargo xtask readme` from BENCHMARKS.md's counts; `.ci/run` checks it -->";
const END: &str = "<!-- /figures -->";

/// Write the README's figures section, or with `check` compare it.
pub fn readme(check: bool) -> Result<(), String> {
    let bench = root().join("BENCHMARKS.md");
    let text = fs::read_to_string(&bench).map_err(|e| format!("{}: {e}", bench.display()))?;
    let counts = crate::benchmarks_md::committed(&text);
    let table = render(&counts)?;
    let path = root().join("README.md");
    let readme = fs::read_to_string(&path).map_err(|e| format!("{}: {e}", path.display()))?;
    let new = replace_section(&readme, &table)?;
    if check {
        if new != readme {
            return Err(
                "README.md's figures differ from BENCHMARKS.md's counts; run `cargo xtask readme`"
                    .into(),
            );
        }
        println!("README.md's figures match BENCHMARKS.md");
        return Ok(());
    }
    if new != readme {
        fs::write(&path, new).map_err(|e| format!("{}: {e}", path.display()))?;
        println!("wrote the figures of {}", path.display());
    }
    Ok(())
}

/// `readme` with its figures section's body replaced by `table`.
fn replace_section(readme: &str, table: &str) -> Result<String, String> {
    let a = readme
        .find(BEGIN)
        .ok_or("README.md has no figures section marker")?
        + BEGIN.len();
    let b = readme[a..]
        .find(END)
        .ok_or("README.md's figures section is not closed")?
        + a;
    Ok(format!("{}\n{table}{}", &readme[..a], &readme[b..]))
}

/// A count with thin-space thousands, as the README writes figures.
fn grouped(n: u64) -> String {
    let s = n.to_string();
    let mut out = String::new();
    for (i, c) in s.chars().enumerate() {
        if i > 0 && (s.len() - i).is_multiple_of(3) {
            out.push(' ');
        }
        out.push(c);
    }
    out
}

/// The figures table from the counts.
fn render(m: &BTreeMap<String, u64>) -> Result<String, String> {
    let g = |k: &str| {
        m.get(k)
            .copied()
            .ok_or_else(|| format!("BENCHMARKS.md has no count `{k}`"))
    };
    let both = |k: &str| -> Result<String, String> {
        Ok(format!(
            "{} | {}",
            grouped(g(&format!("m4.{k}"))?),
            grouped(g(&format!("m0.{k}"))?)
        ))
    };
    let kb = |k: &str| -> Result<String, String> { Ok(format!("{:.1}", g(k)? as f64 / 1000.0)) };
    let mut s = String::new();
    s += "| figure (instructions unless stated; [BENCHMARKS.md](BENCHMARKS.md) has the method) | Cortex-M4F | Cortex-M0 |\n";
    s += "|---|---|---|\n";
    s += &format!(
        "| average `thesis-4` 20 Hz step: propagate, magnetometer, sun sensor at 5 Hz, star tracker at 1 Hz | {} |\n",
        both("flight.step_mean")?
    );
    s += &format!(
        "| the same step, dense textbook MEKF | {} |\n",
        both("dense.step_mean")?
    );
    s += &format!("| worst step | {} |\n", both("flight.step_worst")?);
    s += &format!("| propagate | {} |\n", both("flight.propagate")?);
    s += &format!(
        "| star / sun / magnetometer update | {} / {} / {} | {} / {} / {} |\n",
        grouped(g("m4.flight.update_star")?),
        grouped(g("m4.flight.update_sun")?),
        grouped(g("m4.flight.update_mag")?),
        grouped(g("m0.flight.update_star")?),
        grouped(g("m0.flight.update_sun")?),
        grouped(g("m0.flight.update_mag")?)
    );
    s += &format!("| worst stack of a step, B | {} |\n", both("stack_step")?);
    s += &format!("| `size_of::<Mekf>()`, B | {} |\n", both("size_of_mekf")?);
    s += &format!(
        "| `ekf-core` object code, kB (msp430-none-elf: {} kB) | {} | {} |\n",
        kb("msp430.ekf_core_text")?,
        kb("m4.ekf_core_text")?,
        kb("m0.ekf_core_text")?
    );
    Ok(s)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_committed_readme_matches_the_committed_benchmarks() {
        readme(true).unwrap();
    }

    #[test]
    fn a_stale_figure_is_found() {
        let readme = format!("# R\n{BEGIN}\n| old | 1 |\n{END}\nrest\n");
        let new = replace_section(&readme, "| new | 2 |\n").unwrap();
        assert_eq!(new, format!("# R\n{BEGIN}\n| new | 2 |\n{END}\nrest\n"));
        assert_ne!(new, readme);
        assert_eq!(grouped(97280), "97 280");
        assert_eq!(grouped(708), "708");
        assert_eq!(grouped(1297236), "1 297 236");
    }
}
