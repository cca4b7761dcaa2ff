//! Typed CSV records: a job's record type is declared once with [`csv_record!`](crate::csv_record),
//! which derives serde's `Serialize`/`Deserialize`, the CSV header (the field names,
//! in declaration order) and the CSV line of a record and its parse back. No header
//! is kept as a separate list, and no field is read back by column number.
//!
//! Field values are written with [`Field`]: integers and strings as they are,
//! [`Fixed`] floats with a fixed number of decimals, [`Spaced`] lists joined by
//! spaces. No field may contain a comma (class names and labels do not).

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
}

impl std::fmt::Display for FieldError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            FieldError::Count { got, expected } => write!(f, "{got} fields, expected {expected}"),
            FieldError::Value { field, text } => write!(f, "{field}: bad value {text:?}"),
        }
    }
}

impl std::error::Error for FieldError {}

/// A CSV record type (declare it with [`csv_record!`](crate::csv_record)).
pub trait Record: Sized + Send {
    /// The field names, in column order: the CSV header.
    const FIELDS: &'static [&'static str];
    /// Appends the record's fields, comma-separated, to `out`.
    fn write_fields(&self, out: &mut String);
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
            fn write_fields(&self, out: &mut String) {
                let mut first = true;
                $(
                    if !first {
                        out.push(',');
                    }
                    first = false;
                    $crate::record::Field::write(&self.$f, out);
                )*
                let _ = first;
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
        let mut s = String::new();
        r.write_fields(&mut s);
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
}
