//! Every CSV table the program writes, from serde row structs through the `csv` crate: one
//! quoting rule (RFC 4180, as Python's `csv` writes it: a field is quoted only when it holds a
//! comma, a double quote or a line break, and a quote inside is doubled) and a header that is
//! the row struct's field names, so that it cannot drift from the rows.
//!
//! The `csv` crate writes an `f64` with ryu (`4.187799114581023e-6`, `-0.0`); the tables print
//! numbers as Rust's formatting does (`0.000004187799114581023`, `-0`), so a number column is one
//! of the wrappers below, which says its format in its type. Integers, bools and strings go in
//! as they are (integers and bools print as `{}` prints them); `None` is an empty field.

use std::fmt;

use serde::{Serialize, Serializer};

/// The table of `rows` as CSV: a header line of the row struct's field names (also when there
/// are no rows, taken from `R::default()`), then one line per row, each ended by `\n`.
///
/// A row is a struct of scalars, or a tuple of such structs (their fields side by side, as for
/// a diagnosis appended to a trial). `#[serde(rename = "…")]` names a column that is not a
/// Rust identifier.
pub fn to_string<R: Serialize + Default>(rows: &[R]) -> String {
    let mut out = csv::WriterBuilder::new()
        .quote_style(csv::QuoteStyle::Necessary)
        .from_writer(Vec::new());
    let empty = [R::default()];
    let (written, header_only) = if rows.is_empty() {
        (&empty[..], true)
    } else {
        (rows, false)
    };
    for row in written {
        out.serialize(row)
            .unwrap_or_else(|e| panic!("a CSV row is a struct of scalars: {e}"));
    }
    let mut bytes = out.into_inner().expect("writing to a Vec<u8> cannot fail");
    if header_only {
        // Field names hold no line break, so the header is the first line.
        let end = bytes.iter().position(|&b| b == b'\n').map_or(0, |k| k + 1);
        bytes.truncate(end);
    }
    String::from_utf8(bytes).expect("UTF-8 fields make UTF-8 CSV")
}

/// [`to_string`], or None without rows: for a table written only when it has some.
pub fn unless_empty<R: Serialize + Default>(rows: &[R]) -> Option<String> {
    (!rows.is_empty()).then(|| to_string(rows))
}

/// A number as `{}` prints it: the shortest decimal that reads back to the same `f64`, without
/// an exponent (`0.000004187799114581023`, `212.77899713541893`, `0.5`, `3`), and `NaN`, `inf`,
/// `-inf`, `-0`.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Num(pub f64);

/// A number as `{:e}` prints it: the shortest round-trip mantissa with an exponent
/// (`6.09313177138554e-4`, `1e0`).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Exp(pub f64);

/// A number with `N` digits after the point, as `{:.N}` prints it (wall times: `0.199`).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Fixed<const N: usize>(pub f64);

/// A number with `N` digits after the point and an exponent, as `{:.Ne}` prints it
/// (`1.657849e-14`).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Sci<const N: usize>(pub f64);

impl fmt::Display for Num {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{}", self.0)
    }
}

impl fmt::Display for Exp {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{:e}", self.0)
    }
}

impl<const N: usize> fmt::Display for Fixed<N> {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{:.*}", N, self.0)
    }
}

impl<const N: usize> fmt::Display for Sci<N> {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{:.*e}", N, self.0)
    }
}

/// A number column serialises as its text: the format its type names, not ryu's.
macro_rules! serialize_as_text {
    ($($t:ty $(, const $n:ident)?);+) => {$(
        impl<$(const $n: usize)?> Serialize for $t {
            fn serialize<S: Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
                s.collect_str(self)
            }
        }
    )+};
}

serialize_as_text!(Num; Exp; Fixed<N>, const N; Sci<N>, const N);

#[cfg(test)]
mod tests {
    use super::*;

    #[derive(Default, Serialize)]
    struct Row<'a> {
        name: &'a str,
        #[serde(rename = "E_mpa")]
        e: Num,
        count: u64,
        ok: bool,
        missing: Option<Num>,
    }

    fn row(name: &str, e: f64) -> Row<'_> {
        Row {
            name,
            e: Num(e),
            count: 7,
            ok: true,
            missing: None,
        }
    }

    #[test]
    fn a_field_is_quoted_only_when_it_needs_it() {
        let rows = [
            row("plain", 1.0),
            row("a, b", 2.0),
            row("say \"hi\"", 3.0),
            row("two\nlines", 4.0),
            row("", 5.0),
            row("carriage\rreturn", 6.0),
        ];
        assert_eq!(
            to_string(&rows),
            "name,E_mpa,count,ok,missing\n\
             plain,1,7,true,\n\
             \"a, b\",2,7,true,\n\
             \"say \"\"hi\"\"\",3,7,true,\n\
             \"two\nlines\",4,7,true,\n\
             ,5,7,true,\n\
             \"carriage\rreturn\",6,7,true,\n"
        );
    }

    #[test]
    fn numbers_print_as_rust_formats_them() {
        let rows = [
            row("nan", f64::NAN),
            row("neg_zero", -0.0),
            row("inf", f64::INFINITY),
            row("neg_inf", f64::NEG_INFINITY),
            row("small", 4.187799114581023e-6),
            row("tiny", 9.957407304343023e-23),
        ];
        assert_eq!(
            to_string(&rows),
            "name,E_mpa,count,ok,missing\n\
             nan,NaN,7,true,\n\
             neg_zero,-0,7,true,\n\
             inf,inf,7,true,\n\
             neg_inf,-inf,7,true,\n\
             small,0.000004187799114581023,7,true,\n\
             tiny,0.00000000000000000000009957407304343023,7,true,\n"
        );
        let cells = |x: f64| {
            [
                Exp(x).to_string(),
                Fixed::<3>(x).to_string(),
                Sci::<6>(x).to_string(),
            ]
        };
        assert_eq!(cells(6.09313177138554e-4)[0], "6.09313177138554e-4");
        assert_eq!(cells(0.19949)[1], "0.199");
        assert_eq!(cells(1.657849e-14)[2], "1.657849e-14");
        assert_eq!(cells(-0.0), ["-0e0", "-0.000", "-0.000000e0"]);
        assert_eq!(cells(f64::NAN), ["NaN", "NaN", "NaN"]);
        assert_eq!(cells(f64::INFINITY), ["inf", "inf", "inf"]);
    }

    #[test]
    fn an_empty_table_is_its_header() {
        assert_eq!(to_string::<Row>(&[]), "name,E_mpa,count,ok,missing\n");
    }

    #[test]
    fn a_tuple_row_puts_its_structs_side_by_side() {
        #[derive(Default, Serialize)]
        struct Tail {
            note: Option<String>,
            rate: Option<Exp>,
        }
        let rows = [
            (
                row("a", 1.0),
                Tail {
                    note: Some("x, y".into()),
                    rate: Some(Exp(0.5)),
                },
            ),
            (row("b", 2.0), Tail::default()),
        ];
        assert_eq!(
            to_string(&rows),
            "name,E_mpa,count,ok,missing,note,rate\n\
             a,1,7,true,,\"x, y\",5e-1\n\
             b,2,7,true,,,\n"
        );
    }
}
