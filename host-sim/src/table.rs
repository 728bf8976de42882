//! The CSV files the simulator writes and reads, through the `csv` crate: RFC 4180
//! fields (a field holding a comma or a quote is quoted), `\n` line ends, an optional
//! `#` line of units before the header, every row the header's number of fields.
//! Each file's rows are one `serde` struct whose field names are its header; numbers
//! are written with the precision the file's units line states ([`Fixed`], [`Sci`]).

use std::fs::File;
use std::io::{BufWriter, Write};
use std::path::Path;

use serde::{Serialize, Serializer};

/// A number written with `N` decimals (`{:.N}`).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Fixed<const N: usize>(pub f64);

impl<const N: usize> Serialize for Fixed<N> {
    fn serialize<S: Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        s.collect_str(&format_args!("{:.*}", N, self.0))
    }
}

/// A number in scientific notation with `N` decimals (`{:.Ne}`).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Sci<const N: usize>(pub f64);

impl<const N: usize> Serialize for Sci<N> {
    fn serialize<S: Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        s.collect_str(&format_args!("{:.*e}", N, self.0))
    }
}

/// A CSV file being written.
pub type TableWriter = csv::Writer<BufWriter<File>>;

/// Create `path`: the `# units` line when given, then rows (the header comes from the
/// first row's field names).
pub fn create(path: &Path, units: Option<&str>) -> std::io::Result<TableWriter> {
    let mut f = BufWriter::new(File::create(path)?);
    if let Some(u) = units {
        writeln!(f, "# {u}")?;
    }
    Ok(csv::WriterBuilder::new()
        .terminator(csv::Terminator::Any(b'\n'))
        .from_writer(f))
}

/// Write every row of `rows` to `path` and flush it.
pub fn write_all<R: Serialize>(
    path: &Path,
    units: Option<&str>,
    rows: impl IntoIterator<Item = R>,
) -> std::io::Result<()> {
    let mut w = create(path, units)?;
    for r in rows {
        w.serialize(r).map_err(std::io::Error::other)?;
    }
    w.flush()
}

/// Open a CSV file for reading: `#` lines skipped, fields trimmed, a row with more or
/// fewer fields than the header an error.
pub fn open(path: &Path) -> Result<csv::Reader<File>, String> {
    csv::ReaderBuilder::new()
        .comment(Some(b'#'))
        .trim(csv::Trim::All)
        .from_path(path)
        .map_err(|e| format!("{}: {e}", path.display()))
}

/// A reading error as `file:line: what`.
pub fn error(path: &Path, e: &csv::Error) -> String {
    match e.position() {
        Some(p) => format!("{}:{}: {e}", path.display(), p.line()),
        None => format!("{}: {e}", path.display()),
    }
}

/// The header of an open file, as strings.
pub fn header(path: &Path, r: &mut csv::Reader<File>) -> Result<Vec<String>, String> {
    Ok(r.headers()
        .map_err(|e| error(path, &e))?
        .iter()
        .map(str::to_string)
        .collect())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[derive(Serialize)]
    struct Row<'a> {
        name: &'a str,
        t: Fixed<3>,
        x: Sci<2>,
        y: Option<Sci<2>>,
    }

    #[test]
    fn a_field_with_a_comma_is_quoted_and_reads_back_whole() {
        let dir = std::env::temp_dir().join(format!("table-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join("t.csv");
        let rows = [
            Row {
                name: "IMU reset, 0.2 s silent",
                t: Fixed(1.23456),
                x: Sci(12345.0),
                y: None,
            },
            Row {
                name: "plain",
                t: Fixed(-0.5),
                x: Sci(-0.000125),
                y: Some(Sci(1.0)),
            },
        ];
        write_all(&path, Some("t.csv: t s; x, y m"), rows).unwrap();
        let text = std::fs::read_to_string(&path).unwrap();
        assert_eq!(
            text,
            "# t.csv: t s; x, y m\nname,t,x,y\n\"IMU reset, 0.2 s silent\",1.235,1.23e4,\nplain,-0.500,-1.25e-4,1.00e0\n"
        );
        let mut r = open(&path).unwrap();
        assert_eq!(header(&path, &mut r).unwrap(), ["name", "t", "x", "y"]);
        let recs: Vec<csv::StringRecord> = r.records().map(Result::unwrap).collect();
        assert_eq!(&recs[0][0], "IMU reset, 0.2 s silent");
        assert!(recs.iter().all(|r| r.len() == 4));
        std::fs::remove_dir_all(&dir).ok();
    }

    #[test]
    fn a_row_with_a_field_too_many_is_an_error_naming_its_line() {
        let dir = std::env::temp_dir().join(format!("table-bad-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join("bad.csv");
        std::fs::write(&path, "# units\na,b\n1,2\n1,2,3\n").unwrap();
        let mut r = open(&path).unwrap();
        let e = r.records().find_map(Result::err).expect("an error");
        let msg = error(&path, &e);
        assert!(msg.contains("bad.csv:4:"), "{msg}");
        std::fs::remove_dir_all(&dir).ok();
    }
}
