//! The one CSV writer of every table hillfit writes (INTERFACE.md "CSV outputs"): the
//! `csv` crate's [`csv::Writer`], quoting a field only when it holds a comma, a double
//! quote, a carriage return or a newline (RFC 4180: the field in double quotes, a quote
//! inside doubled), rows ending in `\n`. Fields are the strings the caller formatted, so
//! numbers keep their exact text and a table of plain values is byte for byte what a
//! `join(",")` gives; a file or trial name with a comma or a quote stays one field.
//!
//! Reading stays with the fast hand-written reader of [`crate::table`].

use std::io::Write;

/// A CSV table written row by row into `W` (a file behind a buffer, or a `Vec<u8>`).
pub struct CsvWriter<W: Write> {
    inner: csv::Writer<W>,
    /// Where [`CsvWriter::row_of`] formats each field.
    scratch: String,
}

/// A CSV table built in memory, for outputs written whole ([`Table::finish`] gives its
/// text).
pub type Table = CsvWriter<Vec<u8>>;

/// The writer's error as the `io::Error` it is (a flexible writer fails only on I/O).
fn to_io(e: csv::Error) -> std::io::Error {
    if !e.is_io_error() {
        return std::io::Error::other(e.to_string());
    }
    match e.into_kind() {
        csv::ErrorKind::Io(e) => e,
        _ => std::io::Error::other("CSV writer failed"),
    }
}

impl<W: Write> CsvWriter<W> {
    /// A writer into `w`, starting with the `header` row.
    pub fn with_header<I, T>(w: W, header: I) -> std::io::Result<Self>
    where
        I: IntoIterator<Item = T>,
        T: AsRef<[u8]>,
    {
        let mut out = Self::new(w);
        out.row(header)?;
        Ok(out)
    }

    /// A writer into `w` with no row yet.
    pub fn new(w: W) -> Self {
        let inner = csv::WriterBuilder::new()
            .has_headers(false)
            .flexible(true)
            .terminator(csv::Terminator::Any(b'\n'))
            .quote_style(csv::QuoteStyle::Necessary)
            .from_writer(w);
        CsvWriter { inner, scratch: String::new() }
    }

    /// Write one row of already formatted fields, quoting those that need it.
    pub fn row<I, T>(&mut self, fields: I) -> std::io::Result<()>
    where
        I: IntoIterator<Item = T>,
        T: AsRef<[u8]>,
    {
        self.inner.write_record(fields).map_err(to_io)
    }

    /// Write one row of values formatted by `Display` (`{}`: numbers exactly as
    /// `to_string` gives them), without a `String` per field: for long numeric tables.
    pub fn row_of<I, D>(&mut self, fields: I) -> std::io::Result<()>
    where
        I: IntoIterator<Item = D>,
        D: std::fmt::Display,
    {
        use std::fmt::Write as _;
        for d in fields {
            self.scratch.clear();
            let _ = write!(self.scratch, "{d}");
            self.inner.write_field(self.scratch.as_bytes()).map_err(to_io)?;
        }
        self.inner.write_record(None::<&[u8]>).map_err(to_io)
    }

    /// Flush and hand back the underlying writer.
    pub fn into_inner(self) -> std::io::Result<W> {
        self.inner.into_inner().map_err(|e| e.into_error())
    }
}

impl Table {
    /// A table in memory starting with the `header` row.
    pub fn header<I, T>(header: I) -> Self
    where
        I: IntoIterator<Item = T>,
        T: AsRef<[u8]>,
    {
        let mut t = Self::new(Vec::new());
        t.push(header);
        t
    }

    /// Add one row (writing into memory cannot fail).
    pub fn push<I, T>(&mut self, fields: I)
    where
        I: IntoIterator<Item = T>,
        T: AsRef<[u8]>,
    {
        let _ = self.row(fields);
    }

    /// The table's text. Every field came in as UTF-8 and quoting adds only ASCII, so
    /// the bytes are UTF-8.
    pub fn finish(self) -> String {
        let bytes = self.into_inner().unwrap_or_default();
        String::from_utf8(bytes).unwrap_or_else(|e| String::from_utf8_lossy(e.as_bytes()).into_owned())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn plain_fields_are_joined_as_they_are() {
        let mut t = Table::header(["a", "b", "c"]);
        t.push(["1", "2.5e-7", ""]);
        t.push(["-0", "NaN", "true"]);
        assert_eq!(t.finish(), "a,b,c\n1,2.5e-7,\n-0,NaN,true\n");
    }

    #[test]
    fn names_with_separators_stay_one_field() {
        let mut t = Table::header(["file_id", "x"]);
        t.push(["tr,1.csv", "1"]);
        t.push(["say \"hi\"", "2"]);
        t.push(["two\nlines\r", "3"]);
        assert_eq!(t.finish(), "file_id,x\n\"tr,1.csv\",1\n\"say \"\"hi\"\"\",2\n\"two\nlines\r\",3\n");
    }

    #[test]
    fn a_streamed_table_is_the_table_in_memory() {
        let mut w = CsvWriter::with_header(Vec::new(), ["x", "name"]).unwrap();
        w.row(["1", "a;b"]).unwrap();
        w.row(["2", "c,d"]).unwrap();
        w.row_of([0.1, f64::NAN, -3.0]).unwrap();
        let mut t = Table::header(["x", "name"]);
        t.push(["1", "a;b"]);
        t.push(["2", "c,d"]);
        t.push(["0.1", "NaN", "-3"]);
        assert_eq!(String::from_utf8(w.into_inner().unwrap()).unwrap(), t.finish());
    }
}
