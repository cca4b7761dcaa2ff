//! Typed CSV records: a job's record type is declared once with [`csv_record!`](crate::csv_record),
//! which derives serde's `Serialize`/`Deserialize`, the CSV header (the field names,
//! in declaration order) and the CSV line of a record and its parse back. No header
//! is kept as a separate list, and no field is read back by column number.
//!
//! Field values are written with [`Field`]: integers and strings as they are,
//! [`Fixed`] floats with a fixed number of decimals, [`Spaced`] lists joined by
//! spaces. Whole files are written and read by the `csv` crate ([`csv_string`],
//! [`read_csv`]): a field holding a comma, a quote or a line break is quoted, so any
//! text round-trips; [`check_name`] refuses the class names that would not survive the
//! other places a name is shown (empty, surrounding spaces, control characters).

use std::fmt::Write as _;

/// A value of one CSV field.
pub trait Field: Sized {
    /// Appends the field's text to `out`.
    fn write(&self, out: &mut String);
    /// Parses the field's text; `None` when it is not a value of this type.
    fn parse(s: &str) -> Option<Self>;
}

macro_rules! plain_field {
    ($($t:ty),*) => {$(
        impl Field for $t {
            fn write(&self, out: &mut String) {
                let _ = write!(out, "{self}");
            }
            fn parse(s: &str) -> Option<Self> {
                s.parse().ok()
            }
        }
    )*};
}
plain_field!(u8, u16, u32, u64, usize, i64, String);

/// A float written with `D` decimals.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(transparent)]
pub struct Fixed<const D: usize>(pub f64);

impl<const D: usize> Field for Fixed<D> {
    fn write(&self, out: &mut String) {
        let _ = write!(out, "{:.*}", D, self.0);
    }
    fn parse(s: &str) -> Option<Self> {
        s.parse().ok().map(Fixed)
    }
}

/// A list of fields joined by single spaces.
#[derive(Clone, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(transparent)]
pub struct Spaced<T>(pub Vec<T>);

impl<T: Field> Field for Spaced<T> {
    fn write(&self, out: &mut String) {
        for (i, v) in self.0.iter().enumerate() {
            if i > 0 {
                out.push(' ');
            }
            v.write(out);
        }
    }
    fn parse(s: &str) -> Option<Self> {
        if s.is_empty() {
            return Some(Spaced(Vec::new()));
        }
        s.split(' ').map(T::parse).collect::<Option<Vec<T>>>().map(Spaced)
    }
}

/// A registration shift written `dr:dc` (atr-core's [`atr_core::Shift`] as a field).
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
pub struct Shift {
    /// Rows.
    pub dr: i8,
    /// Columns.
    pub dc: i8,
}

impl From<atr_core::Shift> for Shift {
    fn from(s: atr_core::Shift) -> Self {
        Shift { dr: s.dr, dc: s.dc }
    }
}

impl Field for Shift {
    fn write(&self, out: &mut String) {
        let _ = write!(out, "{}:{}", self.dr, self.dc);
    }
    fn parse(s: &str) -> Option<Self> {
        let (r, c) = s.split_once(':')?;
        Some(Shift {
            dr: r.parse().ok()?,
            dc: c.parse().ok()?,
        })
    }
}

/// Why a CSV line is not a record.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum FieldError {
    /// The line has the wrong number of fields.
    Count {
        /// Fields found.
        got: usize,
        /// Fields of the record type.
        expected: usize,
    },
    /// A field's text is not a value of its type.
    Value {
        /// The field's name.
        field: &'static str,
        /// Its text.
        text: String,
    },
    /// The text is not CSV (the csv crate's reason, with the line where it knows it).
    Csv(String),
}

impl std::fmt::Display for FieldError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            FieldError::Count { got, expected } => write!(f, "{got} fields, expected {expected}"),
            FieldError::Value { field, text } => write!(f, "{field}: bad value {text:?}"),
            FieldError::Csv(why) => write!(f, "not CSV: {why}"),
        }
    }
}

impl std::error::Error for FieldError {}

/// A CSV record type (declare it with [`csv_record!`](crate::csv_record)).
pub trait Record: Sized + Send {
    /// The field names, in column order: the CSV header.
    const FIELDS: &'static [&'static str];
    /// The record's fields as text, one per column (quoting is the writer's job).
    fn fields(&self) -> Vec<String>;
    /// Parses the record from its fields; `Err` names the bad field.
    fn parse_fields(fields: &[&str]) -> Result<Self, FieldError>;
}

/// Declares a CSV record struct: the struct (with serde derives) and its
/// [`Record`] impl, the header being the field names.
#[macro_export]
macro_rules! csv_record {
    ($(#[$m:meta])* pub struct $name:ident { $($(#[$fm:meta])* pub $f:ident : $t:ty,)* }) => {
        $(#[$m])*
        #[derive(Clone, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
        pub struct $name { $($(#[$fm])* pub $f: $t,)* }

        impl $crate::record::Record for $name {
            const FIELDS: &'static [&'static str] = &[$(stringify!($f)),*];
            fn fields(&self) -> Vec<String> {
                vec![$({
                    let mut s = String::new();
                    $crate::record::Field::write(&self.$f, &mut s);
                    s
                }),*]
            }
            fn parse_fields(fields: &[&str]) -> Result<Self, $crate::record::FieldError> {
                if fields.len() != Self::FIELDS.len() {
                    return Err($crate::record::FieldError::Count { got: fields.len(), expected: Self::FIELDS.len() });
                }
                let mut it = fields.iter();
                Ok(Self {
                    $($f: {
                        let s = it.next().copied().unwrap_or_default();
                        <$t as $crate::record::Field>::parse(s)
                            .ok_or_else(|| $crate::record::FieldError::Value { field: stringify!($f), text: s.to_string() })?
                    },)*
                })
            }
        }
    };
}

/// CSV text of `header` and `rows` (one `Vec` of fields per row), written by the
/// `csv` crate: `\n` line ends, a field quoted only when it holds a comma, a
/// quote or a line break, so plain files are byte for byte as before.
pub fn csv_string<H: AsRef<str>>(header: &[H], rows: &[Vec<String>]) -> Result<String, FieldError> {
    let mut w = csv::WriterBuilder::new()
        .terminator(csv::Terminator::Any(b'\n'))
        .from_writer(Vec::new());
    let bad = |e: csv::Error| FieldError::Csv(e.to_string());
    w.write_record(header.iter().map(AsRef::as_ref)).map_err(bad)?;
    for r in rows {
        w.write_record(r).map_err(bad)?;
    }
    let bytes = w.into_inner().map_err(|e| FieldError::Csv(e.to_string()))?;
    String::from_utf8(bytes).map_err(|e| FieldError::Csv(e.to_string()))
}

/// One row of CSV text read back: its 1-based line and its fields.
pub type CsvRow = (usize, Vec<String>);

/// Reads CSV text into its header and rows (rows may have any number of fields;
/// the caller checks them). `Err` holds the 1-based line and the reason.
pub fn read_csv(text: &str) -> Result<(Vec<String>, Vec<CsvRow>), (usize, FieldError)> {
    let mut r = csv::ReaderBuilder::new()
        .has_headers(false)
        .flexible(true)
        .from_reader(text.as_bytes());
    let mut header = None;
    let mut rows = Vec::new();
    for rec in r.records() {
        let rec = rec.map_err(|e| {
            let line = e.position().map_or(0, |p| p.line() as usize);
            (line, FieldError::Csv(e.to_string()))
        })?;
        let line = rec.position().map_or(0, |p| p.line() as usize);
        let fields: Vec<String> = rec.iter().map(str::to_string).collect();
        if header.is_none() {
            header = Some(fields);
        } else {
            rows.push((line, fields));
        }
    }
    Ok((header.unwrap_or_default(), rows))
}

/// Checks that `name` (a class name) can be written in results.csv, job.json,
/// report tables and plot labels and read back as itself: the rules of
/// [`host_gen::mesh::spec::check_class_name`] (not empty, no spaces at either end, no
/// control characters, no `|`), and a CSV round trip. `Err` says why.
///
/// ```
/// use firmware_sim::record::check_name;
/// assert!(check_name("Avalon, 2004 \"XLE\"").is_ok());
/// assert!(check_name(" avalon").unwrap_err().contains("space"));
/// assert!(check_name("a|b").unwrap_err().contains("markdown"));
/// assert!(check_name("a\nb").is_err() && check_name("").is_err());
/// ```
pub fn check_name(name: &str) -> Result<(), String> {
    host_gen::mesh::spec::check_class_name(name)?;
    // What the rules above promise: the name comes back from a CSV file as itself.
    let text = csv_string(&[name], &[]).map_err(|e| e.to_string())?;
    match read_csv(&text) {
        Ok((h, _)) if h == [name] => Ok(()),
        _ => Err(format!("class name {name:?} does not read back from CSV as itself")),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    csv_record! {
        /// A test record.
        pub struct Rec {
            /// a
            pub a: usize,
            /// b
            pub b: Fixed<3>,
            /// c
            pub c: Spaced<i64>,
            /// d
            pub d: Spaced<Shift>,
        }
    }

    #[test]
    fn header_line_and_parse_round_trip() {
        assert_eq!(Rec::FIELDS, ["a", "b", "c", "d"]);
        let r = Rec {
            a: 7,
            b: Fixed(-0.2604),
            c: Spaced(vec![-3, 12]),
            d: Spaced(vec![Shift { dr: -1, dc: 2 }]),
        };
        let s = r.fields().join(",");
        assert_eq!(s, "7,-0.260,-3 12,-1:2");
        let fields: Vec<&str> = s.split(',').collect();
        let back = Rec::parse_fields(&fields).unwrap();
        assert_eq!(back.c, r.c);
        assert_eq!(back.b, Fixed(-0.26));
        assert!(
            Rec::parse_fields(&["x", "1", "", ""])
                .unwrap_err()
                .to_string()
                .contains("a: bad value")
        );
        assert!(Rec::parse_fields(&["1"]).is_err());
    }

    #[test]
    fn csv_quotes_what_needs_it_and_reads_it_back() {
        let awkward = [
            "plain",
            "with,comma",
            "with \"quotes\"",
            "multi\nline",
            " padded ",
            "",
            "Ünïcødé 東京",
        ];
        let rows: Vec<Vec<String>> = awkward.iter().map(|a| vec![a.to_string(), "1".into()]).collect();
        let text = csv_string(&["name", "n"], &rows).unwrap();
        assert!(
            text.starts_with("name,n\nplain,1\n\"with,comma\",1\n\"with \"\"quotes\"\"\",1\n"),
            "{text}"
        );
        let (h, back) = read_csv(&text).unwrap();
        assert_eq!(h, ["name", "n"]);
        let names: Vec<&str> = back.iter().map(|(_, f)| f[0].as_str()).collect();
        assert_eq!(names, awkward);
        // Line numbers count the physical lines (the quoted line break takes two).
        assert_eq!(back.iter().map(|r| r.0).collect::<Vec<_>>(), [2, 3, 4, 5, 7, 8, 9]);
    }

    #[test]
    fn class_names_that_would_not_round_trip_are_refused() {
        for good in ["avalon", "T-72 (1985)", "a,b", "say \"hi\"", "東京"] {
            assert_eq!(check_name(good), Ok(()), "{good}");
        }
        for (bad, why) in [
            ("", "empty"),
            ("tank ", "space"),
            (" tank", "space"),
            ("\ttank", "control"),
            ("a\nb", "control"),
            ("a\rb", "control"),
            ("a\u{7}b", "control"),
            ("a|b", "'|'"),
            ("|", "markdown"),
        ] {
            let e = check_name(bad).unwrap_err();
            assert!(e.contains(why), "{bad:?}: {e}");
        }
    }
}
