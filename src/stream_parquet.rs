//! The estimate stream as Parquet: the columns of the CSV stream, derived from the one record
//! ([`StreamJson`]) through serde ([`crate::columnar`]), so a field added to the record is a
//! Parquet column without a list to keep in step. Columns come in the CSV's order (those the CSV
//! has; any other field of the record after them), so `pandas.read_csv` and
//! `pandas.read_parquet` of the same trip give the same frame. Values are the record's full
//! `f64`s (the CSV rounds each column to fixed decimals); a non-finite or absent value is a
//! null where the CSV has an empty cell. Gears are UInt8, everything else Float64.

use std::io::Write;

use crate::columnar::table::TableError;
use crate::columnar::{flatten, Cell, ParquetTable, Schema};
use crate::stream::{StreamJson, StreamRecord};

/// The stream's Parquet columns, and for each the position of its cell in a flattened record.
pub fn schema() -> Result<(Schema, Vec<usize>), TableError> {
    let own = Schema::of::<StreamJson>()?;
    Ok(own.reordered(&StreamJson::csv_columns()))
}

/// Writes the estimate stream as a Parquet file.
pub struct ParquetStream<W: Write + Send> {
    /// Boxed: the Parquet writer's state is about 500 bytes, and a value that holds either
    /// this or the (small) CSV stream, as `replay --out-dir` does, should not be that size.
    table: Box<ParquetTable<W>>,
    perm: Vec<usize>,
    /// The cells of the record being written, kept from row to row.
    cells: Vec<Cell>,
}

impl<W: Write + Send> ParquetStream<W> {
    /// A new stream on `out`.
    pub fn new(out: W) -> Result<Self, TableError> {
        let (schema, perm) = schema()?;
        Ok(ParquetStream {
            table: Box::new(ParquetTable::new(out, schema)?),
            perm,
            cells: Vec::new(),
        })
    }

    /// Appends one record.
    pub fn write(&mut self, r: &StreamRecord) -> Result<(), TableError> {
        self.write_json(&r.to_json())
    }

    /// Appends one published record.
    pub fn write_json(&mut self, j: &StreamJson) -> Result<(), TableError> {
        flatten(j, &mut self.cells)?;
        let perm = &self.perm;
        self.table.push_by(&self.cells, |i| perm[i])
    }

    /// Closes the open row group (its bytes reach the writer below; the file is readable only
    /// after [`ParquetStream::finish`]).
    pub fn flush(&mut self) -> Result<(), TableError> {
        self.table.flush()
    }

    /// Writes the footer and returns the writer below.
    pub fn finish(self) -> Result<W, TableError> {
        self.table.finish()
    }
}

#[cfg(all(test, feature = "parquet"))]
mod tests {
    use super::*;
    use crate::columnar::Kind;

    #[test]
    fn the_columns_are_the_csvs_in_its_order_with_gears_as_integers() {
        let (s, _) = schema().unwrap();
        assert_eq!(s.names, StreamJson::csv_columns());
        for (n, k) in s.names.iter().zip(&s.kinds) {
            let want = if n.starts_with("gear_") {
                Kind::U8
            } else {
                Kind::F64
            };
            assert_eq!(*k, want, "{n}");
        }
    }
}
