//! `export -o OUT.parquet`: one row per period, as `dump --csv --period` (the grid is
//! `hodo_inspect::dump::PeriodGrid`, shared with it), in typed columns.
//!
//! Columns: `time` (INT64, TIMESTAMP(NANOS, UTC): the start of the period), then per selected
//! message its selected signals (`Message.Signal`, cantools' order, as the CSV) typed by
//! [`Kind`] (BOOLEAN, INT64, FLOAT, DOUBLE), then `Message:fresh` (BOOLEAN: a frame of the
//! message came in this period; false when its values are held from an earlier one). `time`
//! and the `:fresh` columns are REQUIRED; the signal columns are OPTIONAL: null until a frame
//! of their message has come (since the start, or since the last silence). Rows start at the
//! first period by which any signal has a value (after a silence, again at the first one since):
//! unlike the CSV, a message that never comes (no operator panel, no truth) leaves its columns
//! null, not the table empty. The schema is the selection's, whatever the log holds, so every
//! export of one config and filter has the same columns (a folder of them is one table to
//! DuckDB). Units and comments are key-value metadata of the file: `unit:Message.Signal`,
//! `comment:Message.Signal`. Pages are Snappy-compressed; row groups hold [`ROW_GROUP`] rows.

use super::decode::{Decoded, Kind, Selection, Value};
use hodo_can::frame::TimedFrame;
use hodo_inspect::dump::{GridStep, PeriodGrid};
use parquet::basic::{Compression, LogicalType, Repetition, TimeUnit, Type as Physical};
use parquet::data_type::{BoolType, DoubleType, FloatType, Int64Type};
use parquet::file::metadata::KeyValue;
use parquet::file::properties::WriterProperties;
use parquet::file::writer::SerializedFileWriter;
use parquet::schema::types::{ColumnPath, Type};
use std::io::Write;
use std::sync::Arc;

/// Rows per row group: about a minute of 1 kHz rows, some 80 MB of buffered columns for the
/// builtin catalogue.
pub const ROW_GROUP: usize = 65_536;

/// The buffered values of one column of a row group.
#[derive(Debug)]
enum Buf {
    Bool(Vec<bool>),
    Int(Vec<i64>),
    F32(Vec<f32>),
    F64(Vec<f64>),
}

impl Buf {
    fn new(kind: Kind) -> Self {
        match kind {
            Kind::Bool => Buf::Bool(Vec::with_capacity(ROW_GROUP)),
            Kind::Int => Buf::Int(Vec::with_capacity(ROW_GROUP)),
            Kind::Float32 => Buf::F32(Vec::with_capacity(ROW_GROUP)),
            Kind::Float64 => Buf::F64(Vec::with_capacity(ROW_GROUP)),
        }
    }

    #[inline]
    fn push(&mut self, v: Value) {
        match (self, v) {
            (Buf::Bool(b), Value::Bool(x)) => b.push(x),
            (Buf::Int(b), Value::Int(x)) => b.push(x),
            (Buf::F32(b), Value::F32(x)) => b.push(x),
            (Buf::F64(b), Value::F64(x)) => b.push(x),
            // A column's values are all of its kind (`Sig::value`).
            _ => {}
        }
    }

    fn clear(&mut self) {
        match self {
            Buf::Bool(b) => b.clear(),
            Buf::Int(b) => b.clear(),
            Buf::F32(b) => b.clear(),
            Buf::F64(b) => b.clear(),
        }
    }
}

/// The Parquet table being written: the grid, the held values, the buffered row group.
pub struct ParquetOut<'a, W: Write + Send> {
    sel: &'a Selection<'a>,
    grid: PeriodGrid,
    writer: SerializedFileWriter<W>,
    /// Per signal column (messages in order, their signals in order): the held value.
    held: Vec<Option<Value>>,
    /// First column of each message in `held`.
    first_col: Vec<usize>,
    /// Signal columns with a value (since the last silence): a row is written when not 0.
    filled: usize,
    /// Per signal column: a value has come at all.
    ever: Vec<bool>,
    /// Per message: a frame came in the current period.
    fresh: Vec<bool>,
    times: Vec<i64>,
    cols: Vec<Buf>,
    /// Per signal column, per buffered row: its definition level (1 a value, 0 null).
    defs: Vec<Vec<i16>>,
    fresh_cols: Vec<Vec<bool>>,
    /// Rows written.
    pub rows: u64,
    /// Silences that ended the grid.
    pub silences: u64,
    /// Frames earlier than their grid's current period (counted in it).
    pub backward: u64,
}

/// The schema: `time`, then per message its signals and `Message:fresh`.
fn schema(sel: &Selection<'_>) -> parquet::errors::Result<Type> {
    let mut fields = vec![Arc::new(
        Type::primitive_type_builder("time", Physical::INT64)
            .with_repetition(Repetition::REQUIRED)
            .with_logical_type(Some(LogicalType::Timestamp {
                is_adjusted_to_u_t_c: true,
                unit: TimeUnit::NANOS,
            }))
            .build()?,
    )];
    for m in &sel.msgs {
        for s in &m.sigs {
            let name = format!("{}.{}", m.message.name, s.signal.name);
            let physical = match s.kind {
                Kind::Bool => Physical::BOOLEAN,
                Kind::Int => Physical::INT64,
                Kind::Float32 => Physical::FLOAT,
                Kind::Float64 => Physical::DOUBLE,
            };
            fields.push(Arc::new(
                Type::primitive_type_builder(&name, physical)
                    .with_repetition(Repetition::OPTIONAL)
                    .build()?,
            ));
        }
        fields.push(Arc::new(
            Type::primitive_type_builder(&format!("{}:fresh", m.message.name), Physical::BOOLEAN)
                .with_repetition(Repetition::REQUIRED)
                .build()?,
        ));
    }
    Type::group_type_builder("hodo_export")
        .with_fields(fields)
        .build()
}

/// The file's key-value metadata: units and comments per column, and `meta` (the export's own).
fn key_values(sel: &Selection<'_>, meta: &[(String, String)]) -> Vec<KeyValue> {
    let mut kv: Vec<KeyValue> = meta
        .iter()
        .map(|(k, v)| KeyValue::new(k.clone(), v.clone()))
        .collect();
    for m in &sel.msgs {
        for s in &m.sigs {
            let name = format!("{}.{}", m.message.name, s.signal.name);
            if !s.signal.unit.is_empty() {
                kv.push(KeyValue::new(format!("unit:{name}"), s.signal.unit.clone()));
            }
            if let Some(c) = &s.signal.comment {
                kv.push(KeyValue::new(format!("comment:{name}"), c.clone()));
            }
        }
    }
    kv
}

impl<'a, W: Write + Send> ParquetOut<'a, W> {
    /// A table of the selected signals of `sel` on `grid`, written to `out`; `meta`: key-value
    /// pairs for the file's metadata.
    pub fn new(
        sel: &'a Selection<'a>,
        grid: PeriodGrid,
        out: W,
        meta: &[(String, String)],
    ) -> parquet::errors::Result<Self> {
        let mut props = WriterProperties::builder()
            .set_compression(Compression::SNAPPY)
            .set_max_row_group_size(ROW_GROUP)
            .set_created_by(format!("hodo-gateway {}", env!("CARGO_PKG_VERSION")))
            .set_key_value_metadata(Some(key_values(sel, meta)));
        let mut first_col = Vec::with_capacity(sel.msgs.len());
        let mut cols = Vec::new();
        for m in &sel.msgs {
            first_col.push(cols.len());
            for s in &m.sigs {
                // Measured values rarely repeat: a dictionary would only cost time.
                if matches!(s.kind, Kind::Float32 | Kind::Float64) {
                    props = props.set_column_dictionary_enabled(
                        ColumnPath::from(format!("{}.{}", m.message.name, s.signal.name)),
                        false,
                    );
                }
                cols.push(Buf::new(s.kind));
            }
        }
        props = props.set_column_dictionary_enabled(ColumnPath::from("time"), false);
        let writer =
            SerializedFileWriter::new(out, Arc::new(schema(sel)?), Arc::new(props.build()))?;
        Ok(Self {
            sel,
            grid,
            writer,
            held: vec![None; cols.len()],
            first_col,
            filled: 0,
            defs: vec![Vec::with_capacity(ROW_GROUP); cols.len()],
            ever: vec![false; cols.len()],
            fresh: vec![false; sel.msgs.len()],
            times: Vec::with_capacity(ROW_GROUP),
            fresh_cols: vec![Vec::with_capacity(ROW_GROUP); sel.msgs.len()],
            cols,
            rows: 0,
            silences: 0,
            backward: 0,
        })
    }

    /// One frame, in time order: the rows of the periods it closes, then its values.
    pub fn frame(&mut self, tf: &TimedFrame) -> parquet::errors::Result<()> {
        let mut grid = self.grid;
        let early = grid.advance(tf.time.as_nanos(), |step| match step {
            GridStep::Row(start) => self.row(start),
            GridStep::Silence { .. } => {
                self.silences += 1;
                self.held.iter_mut().for_each(|v| *v = None);
                self.filled = 0;
                Ok(())
            }
        })?;
        self.grid = grid;
        if early.is_some() {
            self.backward += 1;
        }
        if let Decoded::Values(at, p) = self.sel.decode(&tf.frame) {
            let first = self.first_col.get(at).copied().unwrap_or(0);
            if let Some(m) = self.sel.msgs.get(at) {
                for (k, s) in m.sigs.iter().enumerate() {
                    let Some(v) = s.value(&p) else { continue };
                    if let Some(h) = self.held.get_mut(first + k) {
                        if h.is_none() {
                            self.filled += 1;
                        }
                        *h = Some(v);
                    }
                    if let Some(e) = self.ever.get_mut(first + k) {
                        *e = true;
                    }
                }
            }
            if let Some(f) = self.fresh.get_mut(at) {
                *f = true;
            }
        }
        Ok(())
    }

    /// The row of the period starting at `start` (ns), when any column has a value.
    fn row(&mut self, start: u64) -> parquet::errors::Result<()> {
        if self.filled > 0 {
            self.times.push(start as i64);
            for ((c, d), v) in self.cols.iter_mut().zip(&mut self.defs).zip(&self.held) {
                match v {
                    Some(v) => {
                        c.push(*v);
                        d.push(1);
                    }
                    None => d.push(0),
                }
            }
            for (c, f) in self.fresh_cols.iter_mut().zip(&self.fresh) {
                c.push(*f);
            }
            self.rows += 1;
            if self.times.len() >= ROW_GROUP {
                self.write_group()?;
            }
        }
        self.fresh.iter_mut().for_each(|f| *f = false);
        Ok(())
    }

    /// Write the buffered rows as a row group.
    fn write_group(&mut self) -> parquet::errors::Result<()> {
        if self.times.is_empty() {
            return Ok(());
        }
        let mut rg = self.writer.next_row_group()?;
        let mut col = |f: &mut dyn FnMut(
            &mut parquet::file::writer::SerializedColumnWriter<'_>,
        ) -> parquet::errors::Result<usize>|
         -> parquet::errors::Result<()> {
            if let Some(mut c) = rg.next_column()? {
                f(&mut c)?;
                c.close()?;
            }
            Ok(())
        };
        col(&mut |c| c.typed::<Int64Type>().write_batch(&self.times, None, None))?;
        let mut k = 0;
        for (mi, m) in self.sel.msgs.iter().enumerate() {
            for _ in &m.sigs {
                let (b, d) = (&self.cols[k], Some(self.defs[k].as_slice()));
                col(&mut |c| match b {
                    Buf::Bool(v) => c.typed::<BoolType>().write_batch(v, d, None),
                    Buf::Int(v) => c.typed::<Int64Type>().write_batch(v, d, None),
                    Buf::F32(v) => c.typed::<FloatType>().write_batch(v, d, None),
                    Buf::F64(v) => c.typed::<DoubleType>().write_batch(v, d, None),
                })?;
                k += 1;
            }
            let f = &self.fresh_cols[mi];
            col(&mut |c| c.typed::<BoolType>().write_batch(f, None, None))?;
        }
        rg.close()?;
        self.times.clear();
        self.cols.iter_mut().for_each(Buf::clear);
        self.defs.iter_mut().for_each(Vec::clear);
        self.fresh_cols.iter_mut().for_each(Vec::clear);
        Ok(())
    }

    /// The last period's row, the last row group, `meta` added to the key-value metadata and
    /// the footer; returns the rows and the columns that never had a value (`Message.Signal`:
    /// null in every row).
    pub fn finish(
        mut self,
        meta: &[(String, String)],
    ) -> parquet::errors::Result<(u64, Vec<String>)> {
        for (k, v) in meta {
            self.writer
                .append_key_value_metadata(KeyValue::new(k.clone(), v.clone()));
        }
        if let Some(start) = self.grid.current() {
            self.row(start)?;
            self.grid.close();
        }
        self.write_group()?;
        let mut never = Vec::new();
        for (mi, m) in self.sel.msgs.iter().enumerate() {
            for (k, s) in m.sigs.iter().enumerate() {
                if !self
                    .ever
                    .get(self.first_col[mi] + k)
                    .copied()
                    .unwrap_or(true)
                {
                    never.push(format!("{}.{}", m.message.name, s.signal.name));
                }
            }
        }
        let rows = self.rows;
        self.writer.close()?;
        Ok((rows, never))
    }
}
