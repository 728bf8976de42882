//! `cargo xtask layers`: the workspace's import structure.
//!
//! - No crate has an import circle between its source files: an arrow from file A to
//!   file B is every `crate::…`/`super::…` path in A (comments and string literals
//!   left out) that names B's module or an item inside it, and a circle is a strongly
//!   connected set of two or more files.
//! - `host-sim`'s modules are layers: `src/lib.rs` declares its `pub mod`s from the
//!   bottom up, and a module may import only itself and the modules declared before
//!   it. The binary's own modules (`main.rs`, `cli/`) sit above every layer.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

/// The crates whose `src/` is checked for circles.
const CRATES: &[&str] = &[
    "ekf-core",
    "sensor-drivers",
    "flight",
    "pil-protocol",
    "host-sim",
    "firmware-stm32",
    "ekf-bench",
    "tests",
    "xtask",
];

/// The crates whose `lib.rs` module order is a layer order.
const LAYERED: &[&str] = &["host-sim"];

/// One source file: its module path under `src/` and its text.
#[derive(Debug, Clone)]
pub struct Source {
    /// `["run", "metrics"]` for `src/run/metrics.rs`; `[]` for `lib.rs`/`main.rs`.
    pub module: Vec<String>,
    /// The file, for messages.
    pub path: String,
    /// The file's text.
    pub text: String,
}

/// Check every crate; `Ok` with a line per crate, or every problem found.
pub fn layers() -> Result<(), String> {
    let mut problems = Vec::new();
    for krate in CRATES {
        let src = crate::root().join(krate).join("src");
        if !src.is_dir() {
            continue;
        }
        let sources =
            read_sources(&src, &crate::root()).map_err(|e| format!("{}: {e}", src.display()))?;
        for circle in circles(&sources) {
            problems.push(format!("{krate}: import circle: {}", circle.join(" → ")));
        }
        if LAYERED.contains(krate) {
            let order = declared_order(&src.join("lib.rs"))?;
            let back = back_imports(&order, &sources);
            println!(
                "{krate}: {} layers, {} files, {} back-imports",
                order.len(),
                sources.len(),
                back.len()
            );
            problems.extend(back.into_iter().map(|b| format!("{krate}: {b}")));
        }
    }
    if problems.is_empty() {
        println!("no import circle in {} crates", CRATES.len());
        Ok(())
    } else {
        Err(problems.join("\n"))
    }
}

/// Every `.rs` file under `src`, with its module path (`bin/` targets left out).
fn read_sources(src: &Path, root: &Path) -> std::io::Result<Vec<Source>> {
    let mut files = Vec::new();
    walk(src, &mut files)?;
    let mut out = Vec::new();
    for p in files {
        let rel = p.strip_prefix(src).unwrap_or(&p).with_extension("");
        let mut module: Vec<String> = rel
            .components()
            .map(|c| c.as_os_str().to_string_lossy().into_owned())
            .collect();
        if module.first().is_some_and(|m| m == "bin") {
            continue;
        }
        if module
            .last()
            .is_some_and(|m| matches!(m.as_str(), "lib" | "main" | "mod"))
        {
            module.pop();
        }
        let text = std::fs::read_to_string(&p)?;
        out.push(Source {
            module,
            path: p.strip_prefix(root).unwrap_or(&p).display().to_string(),
            text,
        });
    }
    Ok(out)
}

fn walk(dir: &Path, out: &mut Vec<PathBuf>) -> std::io::Result<()> {
    for entry in std::fs::read_dir(dir)? {
        let p = entry?.path();
        if p.is_dir() {
            walk(&p, out)?;
        } else if p.extension().is_some_and(|e| e == "rs") {
            out.push(p);
        }
    }
    out.sort();
    Ok(())
}

/// The `pub mod` names of a `lib.rs`, in the order written.
fn declared_order(lib: &Path) -> Result<Vec<String>, String> {
    let text = std::fs::read_to_string(lib).map_err(|e| format!("{}: {e}", lib.display()))?;
    Ok(text
        .lines()
        .filter_map(|l| l.trim().strip_prefix("pub mod "))
        .map(|m| m.trim_end_matches(';').trim().to_string())
        .collect())
}

/// Every import of a later layer by an earlier one, as a sentence.
pub fn back_imports(order: &[String], sources: &[Source]) -> Vec<String> {
    let layer = |m: &[String]| {
        m.first()
            .and_then(|top| order.iter().position(|o| o == top))
    };
    let mut out = Vec::new();
    for (from, to) in edges(sources) {
        let (a, b) = (&sources[from], &sources[to]);
        if let (Some(la), Some(lb)) = (layer(&a.module), layer(&b.module))
            && lb > la
        {
            out.push(format!(
                "{} (layer {} `{}`) imports crate::{} (layer {} `{}`, above it)",
                a.path,
                la,
                order[la],
                b.module.join("::"),
                lb,
                order[lb]
            ));
        }
    }
    out
}

/// The strongly connected sets of two or more files, each as its files' paths.
pub fn circles(sources: &[Source]) -> Vec<Vec<String>> {
    let mut next: Vec<Vec<usize>> = vec![Vec::new(); sources.len()];
    for (a, b) in edges(sources) {
        next[a].push(b);
    }
    // Reachability by repeated search: the crates are a few dozen files.
    let reach = |start: usize| {
        let mut seen = vec![false; sources.len()];
        let mut stack = vec![start];
        while let Some(n) = stack.pop() {
            for &m in &next[n] {
                if !seen[m] {
                    seen[m] = true;
                    stack.push(m);
                }
            }
        }
        seen
    };
    let reaches: Vec<Vec<bool>> = (0..sources.len()).map(reach).collect();
    let mut done = vec![false; sources.len()];
    let mut out = Vec::new();
    for i in 0..sources.len() {
        if done[i] {
            continue;
        }
        let set: Vec<usize> = (0..sources.len())
            .filter(|&j| j != i && reaches[i][j] && reaches[j][i])
            .chain([i])
            .collect();
        for &j in &set {
            done[j] = true;
        }
        if set.len() > 1 {
            let mut paths: Vec<String> = set.iter().map(|&j| sources[j].path.clone()).collect();
            paths.sort();
            out.push(paths);
        }
    }
    out
}

/// The file-to-file arrows: (importing file, imported file), indices into `sources`.
fn edges(sources: &[Source]) -> Vec<(usize, usize)> {
    let index: BTreeMap<&[String], usize> = sources
        .iter()
        .enumerate()
        .map(|(i, s)| (s.module.as_slice(), i))
        .collect();
    let mut out = Vec::new();
    for (i, s) in sources.iter().enumerate() {
        for path in paths(&s.module, &s.text) {
            // The deepest module the path names.
            let target = (1..=path.len())
                .rev()
                .find_map(|n| index.get(&path[..n]).copied());
            if let Some(t) = target
                && t != i
                && !sources[t].module.is_empty()
                && !out.contains(&(i, t))
            {
                out.push((i, t));
            }
        }
    }
    out
}

/// Every module path a file names through `crate::` or `super::`.
fn paths(module: &[String], text: &str) -> Vec<Vec<String>> {
    let code = strip(text);
    let bytes = code.as_bytes();
    let mut out = Vec::new();
    for (kw, base) in [
        ("crate::", Vec::new()),
        ("super::", module[..module.len().saturating_sub(1)].to_vec()),
    ] {
        let mut from = 0;
        while let Some(k) = code[from..].find(kw) {
            let at = from + k;
            from = at + kw.len();
            let boundary =
                at == 0 || !(bytes[at - 1].is_ascii_alphanumeric() || bytes[at - 1] == b'_');
            if boundary {
                for p in tree(&code[from..]) {
                    out.push(base.iter().cloned().chain(p).collect());
                }
            }
        }
    }
    out
}

/// The paths of one `use` tree at the start of `s`: `a::b`, or `{a::b, c::{d, e}}`.
fn tree(s: &str) -> Vec<Vec<String>> {
    let s = s.trim_start();
    if let Some(rest) = s.strip_prefix('{') {
        let mut depth = 0;
        let mut end = rest.len();
        for (i, c) in rest.char_indices() {
            match c {
                '{' => depth += 1,
                '}' if depth == 0 => {
                    end = i;
                    break;
                }
                '}' => depth -= 1,
                _ => {}
            }
        }
        return split_top(&rest[..end])
            .iter()
            .flat_map(|item| tree(item))
            .collect();
    }
    let mut segs = Vec::new();
    let mut rest = s;
    loop {
        let n = rest
            .find(|c: char| !(c.is_ascii_alphanumeric() || c == '_'))
            .unwrap_or(rest.len());
        if n == 0 {
            break;
        }
        segs.push(rest[..n].to_string());
        rest = &rest[n..];
        match rest.strip_prefix("::") {
            Some(r) if r.starts_with('{') => {
                return tree(r)
                    .into_iter()
                    .map(|t| segs.iter().cloned().chain(t).collect())
                    .collect();
            }
            Some(r) => rest = r,
            None => break,
        }
    }
    vec![segs]
}

/// `a, b::{c, d}, e` split at its top-level commas.
fn split_top(s: &str) -> Vec<&str> {
    let (mut out, mut depth, mut start) = (Vec::new(), 0, 0);
    for (i, c) in s.char_indices() {
        match c {
            '{' => depth += 1,
            '}' => depth -= 1,
            ',' if depth == 0 => {
                out.push(&s[start..i]);
                start = i + 1;
            }
            _ => {}
        }
    }
    out.push(&s[start..]);
    out
}

/// `text` with comments, string literals and character literals blanked.
fn strip(text: &str) -> String {
    let b: Vec<char> = text.chars().collect();
    let mut out = String::with_capacity(text.len());
    let mut i = 0;
    while i < b.len() {
        let c = b[i];
        let next = b.get(i + 1).copied();
        if c == '/' && next == Some('/') {
            while i < b.len() && b[i] != '\n' {
                i += 1;
            }
        } else if c == '/' && next == Some('*') {
            i += 2;
            while i + 1 < b.len() && !(b[i] == '*' && b[i + 1] == '/') {
                i += 1;
            }
            i += 2;
        } else if c == '"' {
            i += 1;
            while i < b.len() && b[i] != '"' {
                i += if b[i] == '\\' { 2 } else { 1 };
            }
            i += 1;
            out.push_str("\"\"");
        } else if c == '\'' && next == Some('\\') {
            i += 2;
            while i < b.len() && b[i] != '\'' {
                i += 1;
            }
            i += 1;
        } else if c == '\'' && b.get(i + 2) == Some(&'\'') {
            i += 3;
        } else {
            out.push(c);
            i += 1;
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    fn src(module: &str, text: &str) -> Source {
        Source {
            module: module
                .split("::")
                .filter(|m| !m.is_empty())
                .map(String::from)
                .collect(),
            path: format!("src/{}.rs", module.replace("::", "/")),
            text: text.into(),
        }
    }

    fn order() -> Vec<String> {
        ["truth", "scenario", "run"].map(String::from).to_vec()
    }

    #[test]
    fn imports_downwards_pass() {
        let s = [
            src("truth", "pub fn g() {}"),
            src("truth::orbit", "use super::g; use crate::truth::g as h;"),
            src("scenario", "use crate::truth::orbit::{self, Elements};"),
            src("run", "use crate::{scenario::S, truth::orbit};"),
        ];
        assert!(back_imports(&order(), &s).is_empty());
        assert!(circles(&s).is_empty());
    }

    #[test]
    fn a_back_import_fails_and_names_both_layers() {
        let s = [
            src(
                "truth::orbit",
                "fn f() { let x = crate::run::Summary::default(); }",
            ),
            src("run", "use crate::truth::orbit;"),
        ];
        let back = back_imports(&order(), &s);
        assert_eq!(back.len(), 1, "{back:?}");
        assert!(back[0].contains("src/truth/orbit.rs (layer 0 `truth`) imports crate::run"));
        assert_eq!(circles(&s).len(), 1);
    }

    #[test]
    fn a_back_import_inside_a_group_is_found() {
        let s = [
            src("scenario", "use crate::{truth::x, run::{metrics::A, B}};"),
            src("run::metrics", ""),
            src("truth", ""),
        ];
        let back = back_imports(&order(), &s);
        assert_eq!(back.len(), 1, "{back:?}");
        assert!(back[0].contains("imports crate::run::metrics"));
    }

    #[test]
    fn comments_strings_and_chars_are_not_imports() {
        let s = [
            src(
                "truth",
                "// crate::run\n/* crate::run */ const S: &str = \"crate::run\"; const Q: char = '\"'; \
                 fn f<'a>(x: &'a u8) {} const T: char = '\\''; // crate::run",
            ),
            src("run", ""),
        ];
        assert!(back_imports(&order(), &s).is_empty());
    }

    #[test]
    fn a_circle_through_super_is_found() {
        let s = [
            src("wire", "use crate::wire::adis::Dev;"),
            src("wire::adis", "use super::Log;"),
        ];
        assert_eq!(circles(&s), vec![vec!["src/wire.rs", "src/wire/adis.rs"]]);
    }

    #[test]
    fn the_workspace_has_no_circle_and_no_back_import() {
        layers().unwrap();
    }
}
