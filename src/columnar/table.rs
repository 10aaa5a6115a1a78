//! Rows of cells as a Parquet file (arrow-rs): column builders filled row by row, handed to
//! the Parquet writer every [`BATCH_ROWS`] rows so a long trip does not sit in memory as
//! cells, Snappy-compressed (what pandas, Polars, DuckDB and Spark read without options).
//! The file is readable only once [`ParquetTable::finish`] has written its footer.
//!
//! The writer needs the `parquet` cargo feature (on by default). Without it (the fuzz targets'
//! build, which never writes Parquet and would otherwise spend minutes compiling arrow-rs with
//! AFL's instrumentation) [`ParquetTable::new`] refuses with [`TableError::NotBuilt`], so every
//! caller compiles unchanged and a user of such a build is told what to do.

use std::io::Write;
#[cfg(feature = "parquet")]
use std::sync::Arc;

#[cfg(feature = "parquet")]
use arrow_array::builder::{
    BooleanBuilder, Float64Builder, Int64Builder, StringBuilder, UInt64Builder, UInt8Builder,
};
#[cfg(feature = "parquet")]
use arrow_array::{ArrayRef, RecordBatch};
#[cfg(feature = "parquet")]
use arrow_schema::{DataType, Field, Schema as ArrowSchema, SchemaRef};
#[cfg(feature = "parquet")]
use parquet::arrow::ArrowWriter;
#[cfg(feature = "parquet")]
use parquet::basic::Compression;
#[cfg(feature = "parquet")]
use parquet::file::properties::WriterProperties;
use serde::de::DeserializeOwned;
use serde::Serialize;

use crate::columnar::flatten::{flatten_named, Cell, Kind};

/// Rows gathered in the builders before they go to the Parquet writer as one batch.
pub const BATCH_ROWS: usize = 8192;

/// A table's columns: names and types, in order.
#[derive(Debug, Clone, PartialEq)]
pub struct Schema {
    pub names: Vec<String>,
    pub kinds: Vec<Kind>,
}

/// Why a table could not be made or written.
#[derive(Debug, thiserror::Error)]
pub enum TableError {
    #[error(transparent)]
    Flatten(#[from] crate::columnar::flatten::FlattenError),
    #[error(transparent)]
    Probe(#[from] crate::columnar::probe::ProbeError),
    #[error("a row of {got} cells for a table of {want} columns")]
    Width { got: usize, want: usize },
    #[error("column {column}: a {got:?} value in a {want:?} column")]
    Type {
        column: String,
        got: Kind,
        want: Kind,
    },
    #[cfg(feature = "parquet")]
    #[error("parquet: {0}")]
    Parquet(#[from] parquet::errors::ParquetError),
    #[cfg(feature = "parquet")]
    #[error("arrow: {0}")]
    Arrow(#[from] arrow_schema::ArrowError),
    /// This build left out the Parquet writer (the `parquet` cargo feature).
    #[cfg(not(feature = "parquet"))]
    #[error("this fueltwin was built without Parquet support (the cargo feature `parquet`, on by default): rebuild it with the default features, or write CSV")]
    NotBuilt,
}

impl From<TableError> for std::io::Error {
    fn from(e: TableError) -> Self {
        match e {
            #[cfg(feature = "parquet")]
            TableError::Parquet(parquet::errors::ParquetError::External(x)) => {
                match x.downcast::<std::io::Error>() {
                    Ok(io) => *io,
                    Err(x) => std::io::Error::other(x),
                }
            }
            e => std::io::Error::other(e),
        }
    }
}

impl Schema {
    /// The columns of record type `T`, from a probe with every optional field present: names as
    /// `T` serialises them, types as its fields are typed. A column the probe leaves null (an
    /// optional value inside a map) is Float64.
    pub fn of<T: Serialize + DeserializeOwned>() -> Result<Schema, TableError> {
        let probe: T = crate::columnar::probe::probe()?;
        let (names, cells) = flatten_named(&probe)?;
        let kinds = cells
            .iter()
            .map(|c| c.kind().unwrap_or(Kind::F64))
            .collect();
        Ok(Schema { names, kinds })
    }

    /// The columns of rows already made (a summary table, written at once): each column's type
    /// is that of its first non-null cell, Float64 if every cell is null.
    pub fn infer(names: Vec<String>, rows: &[Vec<Cell>]) -> Schema {
        let kinds = (0..names.len())
            .map(|i| {
                rows.iter()
                    .find_map(|r| r.get(i).and_then(Cell::kind))
                    .unwrap_or(Kind::F64)
            })
            .collect();
        Schema { names, kinds }
    }

    /// The same columns in the order of `order` (names not in it keep their order, after
    /// those that are); `perm[i]` is the position in `self` of the new column `i`.
    pub fn reordered(&self, order: &[String]) -> (Schema, Vec<usize>) {
        let mut perm: Vec<usize> = order
            .iter()
            .filter_map(|n| self.names.iter().position(|m| m == n))
            .collect();
        for i in 0..self.names.len() {
            if !perm.contains(&i) {
                perm.push(i);
            }
        }
        let s = Schema {
            names: perm.iter().map(|&i| self.names[i].clone()).collect(),
            kinds: perm.iter().map(|&i| self.kinds[i]).collect(),
        };
        (s, perm)
    }

    /// The Arrow schema: every column nullable.
    #[cfg(feature = "parquet")]
    pub fn arrow(&self) -> SchemaRef {
        let fields: Vec<Field> = self
            .names
            .iter()
            .zip(&self.kinds)
            .map(|(n, k)| Field::new(n, data_type(*k), true))
            .collect();
        Arc::new(ArrowSchema::new(fields))
    }
}

#[cfg(feature = "parquet")]
fn data_type(k: Kind) -> DataType {
    match k {
        Kind::F64 => DataType::Float64,
        Kind::U8 => DataType::UInt8,
        Kind::U64 => DataType::UInt64,
        Kind::I64 => DataType::Int64,
        Kind::Bool => DataType::Boolean,
        Kind::Str => DataType::Utf8,
    }
}

#[cfg(feature = "parquet")]
/// One column being filled.
enum Builder {
    F64(Float64Builder),
    U8(UInt8Builder),
    U64(UInt64Builder),
    I64(Int64Builder),
    Bool(BooleanBuilder),
    Str(StringBuilder),
}

#[cfg(feature = "parquet")]
impl Builder {
    fn new(k: Kind) -> Builder {
        match k {
            Kind::F64 => Builder::F64(Float64Builder::new()),
            Kind::U8 => Builder::U8(UInt8Builder::new()),
            Kind::U64 => Builder::U64(UInt64Builder::new()),
            Kind::I64 => Builder::I64(Int64Builder::new()),
            Kind::Bool => Builder::Bool(BooleanBuilder::new()),
            Kind::Str => Builder::Str(StringBuilder::new()),
        }
    }

    /// Appends `c`; `false` if its type is not the column's.
    fn append(&mut self, c: &Cell) -> bool {
        match (self, c) {
            (Builder::F64(b), Cell::F64(v)) => b.append_value(*v),
            (Builder::U8(b), Cell::U8(v)) => b.append_value(*v),
            (Builder::U64(b), Cell::U64(v)) => b.append_value(*v),
            (Builder::I64(b), Cell::I64(v)) => b.append_value(*v),
            (Builder::Bool(b), Cell::Bool(v)) => b.append_value(*v),
            (Builder::Str(b), Cell::Str(v)) => b.append_value(v),
            (Builder::F64(b), Cell::Null) => b.append_null(),
            (Builder::U8(b), Cell::Null) => b.append_null(),
            (Builder::U64(b), Cell::Null) => b.append_null(),
            (Builder::I64(b), Cell::Null) => b.append_null(),
            (Builder::Bool(b), Cell::Null) => b.append_null(),
            (Builder::Str(b), Cell::Null) => b.append_null(),
            _ => return false,
        }
        true
    }

    fn finish(&mut self) -> ArrayRef {
        match self {
            Builder::F64(b) => Arc::new(b.finish()),
            Builder::U8(b) => Arc::new(b.finish()),
            Builder::U64(b) => Arc::new(b.finish()),
            Builder::I64(b) => Arc::new(b.finish()),
            Builder::Bool(b) => Arc::new(b.finish()),
            Builder::Str(b) => Arc::new(b.finish()),
        }
    }
}

#[cfg(feature = "parquet")]
/// A Parquet file being written row by row.
pub struct ParquetTable<W: Write + Send> {
    writer: ArrowWriter<W>,
    schema: Schema,
    arrow: SchemaRef,
    builders: Vec<Builder>,
    /// Rows in the builders, not yet handed to the writer.
    held: usize,
}

#[cfg(feature = "parquet")]
impl<W: Write + Send> ParquetTable<W> {
    /// A new file on `out` with `schema`'s columns.
    pub fn new(out: W, schema: Schema) -> Result<Self, TableError> {
        let arrow = schema.arrow();
        let props = WriterProperties::builder()
            .set_compression(Compression::SNAPPY)
            .set_created_by(format!("fueltwin {}", env!("CARGO_PKG_VERSION")))
            .build();
        let writer = ArrowWriter::try_new(out, Arc::clone(&arrow), Some(props))?;
        let builders = schema.kinds.iter().map(|k| Builder::new(*k)).collect();
        Ok(ParquetTable {
            writer,
            schema,
            arrow,
            builders,
            held: 0,
        })
    }

    /// Appends a row whose cells are in the schema's order.
    pub fn push(&mut self, row: &[Cell]) -> Result<(), TableError> {
        self.push_by(row, |i| i)
    }

    /// Appends a row whose cell for column `i` is `row[at(i)]` (a record flattened in its own
    /// order, written in the table's: [`Schema::reordered`]).
    pub fn push_by(&mut self, row: &[Cell], at: impl Fn(usize) -> usize) -> Result<(), TableError> {
        let want = self.builders.len();
        if row.len() != want {
            return Err(TableError::Width {
                got: row.len(),
                want,
            });
        }
        // Every cell checked before any is appended: a refused row leaves the columns even.
        for (i, want) in self.schema.kinds.iter().enumerate() {
            let c = &row[at(i)];
            if let Some(got) = c.kind().filter(|k| k != want) {
                return Err(TableError::Type {
                    column: self.schema.names[i].clone(),
                    got,
                    want: *want,
                });
            }
        }
        for (i, b) in self.builders.iter_mut().enumerate() {
            let appended = b.append(&row[at(i)]);
            debug_assert!(appended, "checked above");
        }
        self.held += 1;
        if self.held >= BATCH_ROWS {
            self.write_batch()?;
        }
        Ok(())
    }

    /// Hands the rows held in the builders to the Parquet writer (which keeps them in its open
    /// row group until [`ParquetTable::flush`] or the group is full).
    fn write_batch(&mut self) -> Result<(), TableError> {
        if self.held == 0 {
            return Ok(());
        }
        let arrays: Vec<ArrayRef> = self.builders.iter_mut().map(Builder::finish).collect();
        let batch = RecordBatch::try_new(Arc::clone(&self.arrow), arrays)?;
        self.held = 0;
        self.writer.write(&batch)?;
        Ok(())
    }

    /// Closes the open row group: its bytes go to the writer below (the file still has no
    /// footer: it is readable only after [`ParquetTable::finish`]).
    pub fn flush(&mut self) -> Result<(), TableError> {
        self.write_batch()?;
        self.writer.flush()?;
        Ok(())
    }

    /// The columns.
    pub fn schema(&self) -> &Schema {
        &self.schema
    }

    /// Writes the last rows and the footer and returns the writer below.
    pub fn finish(mut self) -> Result<W, TableError> {
        self.write_batch()?;
        Ok(self.writer.into_inner()?)
    }
}

/// Without the `parquet` feature: a table that cannot be made, so the methods below are never
/// reached (the [`Infallible`](std::convert::Infallible) field has no value).
#[cfg(not(feature = "parquet"))]
pub struct ParquetTable<W: Write + Send> {
    never: std::convert::Infallible,
    _out: std::marker::PhantomData<W>,
}

#[cfg(not(feature = "parquet"))]
impl<W: Write + Send> ParquetTable<W> {
    /// Refuses: this build has no Parquet writer.
    pub fn new(_out: W, _schema: Schema) -> Result<Self, TableError> {
        Err(TableError::NotBuilt)
    }

    /// Never reached (no table can be made).
    pub fn push(&mut self, _row: &[Cell]) -> Result<(), TableError> {
        match self.never {}
    }

    /// Never reached (no table can be made).
    pub fn push_by(
        &mut self,
        _row: &[Cell],
        _at: impl Fn(usize) -> usize,
    ) -> Result<(), TableError> {
        match self.never {}
    }

    /// Never reached (no table can be made).
    pub fn flush(&mut self) -> Result<(), TableError> {
        match self.never {}
    }

    /// Never reached (no table can be made).
    pub fn schema(&self) -> &Schema {
        match self.never {}
    }

    /// Never reached (no table can be made).
    pub fn finish(self) -> Result<W, TableError> {
        match self.never {}
    }
}

#[cfg(all(test, feature = "parquet"))]
mod tests {
    use super::*;
    use arrow_array::{Array, Float64Array, StringArray, UInt8Array};
    use parquet::arrow::arrow_reader::ParquetRecordBatchReaderBuilder;

    #[derive(Serialize, serde::Deserialize)]
    struct R {
        file: String,
        x_g: f64,
        gear: Option<u8>,
    }

    #[test]
    fn rows_read_back_with_names_types_and_nulls() {
        let schema = Schema::of::<R>().unwrap();
        assert_eq!(schema.kinds, [Kind::Str, Kind::F64, Kind::U8]);
        let mut t = ParquetTable::new(Vec::new(), schema).unwrap();
        let mut cells = Vec::new();
        for i in 0..(BATCH_ROWS + 10) {
            let r = R {
                file: format!("t{i}"),
                x_g: if i == 3 { f64::NAN } else { i as f64 * 0.5 },
                gear: (i % 2 == 0).then_some((i % 7) as u8),
            };
            crate::columnar::flatten(&r, &mut cells).unwrap();
            t.push(&cells).unwrap();
        }
        let bytes = bytes::Bytes::from(t.finish().unwrap());
        let reader = ParquetRecordBatchReaderBuilder::try_new(bytes)
            .unwrap()
            .build()
            .unwrap();
        let batches: Vec<RecordBatch> = reader.map(|b| b.unwrap()).collect();
        let rows: usize = batches.iter().map(|b| b.num_rows()).sum();
        assert_eq!(rows, BATCH_ROWS + 10);
        let b = &batches[0];
        assert_eq!(b.schema().field(2).data_type(), &DataType::UInt8);
        let x = b.column(1).as_any().downcast_ref::<Float64Array>().unwrap();
        assert!(x.is_null(3) && x.value(4) == 2.0);
        let g = b.column(2).as_any().downcast_ref::<UInt8Array>().unwrap();
        assert!(g.is_null(1) && g.value(6) == 6);
        let f = b.column(0).as_any().downcast_ref::<StringArray>().unwrap();
        assert_eq!(f.value(5), "t5");
    }

    #[test]
    fn a_wrong_row_is_an_error() {
        let schema = Schema::of::<R>().unwrap();
        let mut t = ParquetTable::new(Vec::new(), schema).unwrap();
        assert!(matches!(
            t.push(&[Cell::Null]),
            Err(TableError::Width { got: 1, want: 3 })
        ));
        let e = t
            .push(&[Cell::Str("a".into()), Cell::U8(1), Cell::Null])
            .unwrap_err();
        assert!(e.to_string().contains("x_g"), "{e}");
    }

    #[test]
    fn reordering_puts_named_columns_first() {
        let s = Schema::of::<R>().unwrap();
        let (r, perm) = s.reordered(&["gear".into(), "nope".into(), "file".into()]);
        assert_eq!(r.names, ["gear", "file", "x_g"]);
        assert_eq!(perm, [2, 0, 1]);
    }
}
