//! Reading BENCHMARKS.md back: the machine-readable counts block that `bench --check`
//! compares against, and the flight-image section that `qemu-flight --write` owns.

use std::collections::BTreeMap;

/// Parse the `<!-- counts … -->` block of a BENCHMARKS.md.
pub(crate) fn committed(text: &str) -> BTreeMap<String, u64> {
    let mut m = BTreeMap::new();
    let mut inside = false;
    for line in text.lines() {
        if line.starts_with("<!-- counts") {
            inside = true;
        } else if line.starts_with("-->") {
            inside = false;
        } else if inside
            && let Some((k, v)) = line.split_once(' ')
            && let Ok(v) = v.parse()
        {
            m.insert(k.to_string(), v);
        }
    }
    m
}

pub(crate) const BEGIN: &str = "<!-- flight-image -->";
pub(crate) const END: &str = "<!-- /flight-image -->";

/// The flight image's section of a BENCHMARKS.md, markers included.
pub fn section_of(text: &str) -> Option<&str> {
    let a = text.find(BEGIN)?;
    let b = text[a..].find(END)? + a + END.len();
    Some(&text[a..b])
}
