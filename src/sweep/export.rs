//! `sweep export DIR --parquet FILE`: a sweep's runs as one Parquet table for pandas, polars and
//! DuckDB, one row per run, read and written in blocks of [`BLOCK_ROWS`] (one row group each), so
//! the export takes the same memory at any number of runs.
//!
//! Columns, typed as mazerl holds them (u32 as UInt32, f32 as Float32, f64 as Float64, flags as
//! Boolean, text as Utf8; null where a value is absent): `id`, `config`, `case`, `repeat`, `seed`;
//! every setting of the learner under its spec key (the settings struct's fields, in declaration
//! order, typed by what the struct holds); every metric of the learner's records
//! ([`crate::learn::METRICS`], in table order); the timing fields (`backend`, `adapter`,
//! `software_adapter`, `batch_runs`, `batch_seconds` and the outcome's machine-dependent fields);
//! `curve_every` and the curve as lists of Float64 (`curve_steps`; for DQN also `curve_loss`). A
//! metric or timing field named like a setting (Q-learning's `episodes`, the episodes a run
//! completed beside the budget) is prefixed with its part of the record: `metrics.episodes`.
//! A sweep with a `[schedule]` (halving, PBT) adds the record's `schedule` last: `rung` (UInt32),
//! `lineage` (the PBT steps as JSON text), `population_steps` (UInt64), `first_shortest_episode`
//! and `first_shortest_steps`; null where the record has none.
//!
//! The types come from the structs themselves: each field is serialized once through a serializer
//! that records which primitive it is ([`Kind`]), with values chosen by deserializing the
//! default settings with that field set, so no second list of fields exists to drift.

use std::path::Path;
use std::sync::Arc;

use arrow_array::builder::{
    ArrayBuilder, BooleanBuilder, Float32Builder, Float64Builder, ListBuilder, StringBuilder, UInt32Builder,
    UInt64Builder,
};
use arrow_array::{ArrayRef, RecordBatch};
use arrow_schema::{DataType, Field, Schema, SchemaRef};
use parquet::arrow::ArrowWriter;
use parquet::basic::Compression;
use parquet::file::properties::WriterProperties;
use serde::de::DeserializeOwned;
use serde::ser::{Impossible, SerializeMap, SerializeStruct};
use serde::{Serialize, Serializer};

use super::schedule::Schedule;
use super::store::{self, RunRecord, Runs, Timing};
use crate::error::{Error, Result};
use crate::learn::{Algorithm, Metric, Outcome, Place, METRICS};
use crate::settings::{DqnSettings, QSettings};

/// Rows gathered before they are written as one row group.
pub const BLOCK_ROWS: usize = 65_536;

/// What an export wrote.
#[derive(Clone, Debug)]
pub struct ExportReport {
    /// Rows (runs) written.
    pub rows: u64,
    /// Columns of the table.
    pub columns: usize,
    /// The folder's runs.jsonl ended in a torn line (a crash mid-write), left out.
    pub torn: bool,
}

/// The primitive a field serializes as.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Kind {
    /// `bool`.
    Bool,
    /// `u32` (and smaller unsigned integers).
    U32,
    /// `u64` (a PBT population's agent-steps).
    U64,
    /// `f32`.
    F32,
    /// `f64`.
    F64,
    /// Text.
    Str,
    /// A list of `f64` (a curve), items null where a window has no value.
    F64List,
}

impl Kind {
    fn data_type(self) -> DataType {
        match self {
            Kind::Bool => DataType::Boolean,
            Kind::U32 => DataType::UInt32,
            Kind::U64 => DataType::UInt64,
            Kind::F32 => DataType::Float32,
            Kind::F64 => DataType::Float64,
            Kind::Str => DataType::Utf8,
            Kind::F64List => DataType::List(Arc::new(Field::new("item", DataType::Float64, true))),
        }
    }
}

/// A typed column: its name in the table, the key it is read by, its kind, and whether it holds
/// nulls.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Column {
    /// The column's name.
    pub name: String,
    /// The field's key in its struct or object.
    pub key: String,
    /// What it holds.
    pub kind: Kind,
    /// True when the field may be absent (an `Option`).
    pub nullable: bool,
}

/// A message-only error of the serializers here.
#[derive(Debug)]
struct Mismatch(String);

impl std::fmt::Display for Mismatch {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(&self.0)
    }
}

impl std::error::Error for Mismatch {}

impl serde::ser::Error for Mismatch {
    fn custom<T: std::fmt::Display>(msg: T) -> Self {
        Mismatch(msg.to_string())
    }
}

/// A cell being written: records the kind of a value (`None` for null), or appends it to a column.
enum Cell<'a> {
    Probe(&'a mut Option<Kind>),
    Append(&'a mut Builder),
}

/// Methods of [`Cell`] that append their primitive to a column of its kind (the [`Builder`]
/// variant of the [`Kind`]'s name), or record that kind.
macro_rules! cells {
    ($($name:ident ( $t:ty ) => $kind:ident;)*) => {
        $(fn $name(self, v: $t) -> std::result::Result<(), Mismatch> {
            self.put(Kind::$kind, |b| match b {
                Builder::$kind(b) => {
                    b.append_value(v);
                    true
                }
                _ => false,
            })
        })*
    };
}

/// The compound serializers of a leaf serializer that refuses them (`Ok` its `Ok` type).
macro_rules! impossible {
    ($ok:ty: $($name:ident),*) => {
        $(type $name = Impossible<$ok, Mismatch>;)*
    };
}

/// The methods of a serializer that look through an `Option`'s `Some` and a newtype struct to
/// the value inside.
macro_rules! transparent {
    ($ok:ty) => {
        fn serialize_some<T: ?Sized + Serialize>(self, v: &T) -> std::result::Result<$ok, Mismatch> {
            v.serialize(self)
        }
        fn serialize_newtype_struct<T: ?Sized + Serialize>(
            self,
            _: &'static str,
            v: &T,
        ) -> std::result::Result<$ok, Mismatch> {
            v.serialize(self)
        }
    };
}

/// Methods of a serializer that are refused: those listed, every method but a cell's values and
/// a struct or map (`@others`), or a cell's values (`@values`); `Ok` is the serializer's.
macro_rules! not_a_cell {
    (@others $ok:ty) => {
        not_a_cell! {
            serialize_i8(i8) -> $ok;
            serialize_i16(i16) -> $ok;
            serialize_i32(i32) -> $ok;
            serialize_i64(i64) -> $ok;
            serialize_u64(u64) -> $ok;
            serialize_char(char) -> $ok;
            serialize_bytes(&[u8]) -> $ok;
            serialize_unit_struct(&'static str) -> $ok;
            serialize_unit_variant(&'static str, u32, &'static str) -> $ok;
            serialize_seq(Option<usize>) -> Self::SerializeSeq;
            serialize_tuple(usize) -> Self::SerializeTuple;
            serialize_tuple_struct(&'static str, usize) -> Self::SerializeTupleStruct;
            serialize_tuple_variant(&'static str, u32, &'static str, usize) -> Self::SerializeTupleVariant;
            serialize_struct_variant(&'static str, u32, &'static str, usize) -> Self::SerializeStructVariant;
        }
    };
    (@values $ok:ty) => {
        not_a_cell! {
            serialize_bool(bool) -> $ok;
            serialize_u8(u8) -> $ok;
            serialize_u16(u16) -> $ok;
            serialize_u32(u32) -> $ok;
            serialize_f32(f32) -> $ok;
            serialize_f64(f64) -> $ok;
            serialize_none() -> $ok;
            serialize_unit() -> $ok;
        }
    };
    ($($name:ident ( $($arg:ty),* ) -> $ret:ty;)*) => {
        $(fn $name(self, $(_: $arg),*) -> std::result::Result<$ret, Mismatch> {
            Err(Mismatch(concat!("a ", stringify!($name), " value is not a table cell").into()))
        })*
    };
}

impl Cell<'_> {
    fn put(self, kind: Kind, append: impl FnOnce(&mut Builder) -> bool) -> std::result::Result<(), Mismatch> {
        match self {
            Cell::Probe(k) => {
                *k = Some(kind);
                Ok(())
            }
            Cell::Append(b) => {
                if append(b) {
                    Ok(())
                } else {
                    Err(Mismatch(format!("a {kind:?} value in a column of another type")))
                }
            }
        }
    }
}

impl Serializer for Cell<'_> {
    type Ok = ();
    type Error = Mismatch;
    impossible!((): SerializeSeq, SerializeTuple, SerializeTupleStruct, SerializeTupleVariant,
        SerializeMap, SerializeStruct, SerializeStructVariant);

    cells! {
        serialize_bool(bool) => Bool;
        serialize_u32(u32) => U32;
        serialize_f32(f32) => F32;
        serialize_f64(f64) => F64;
        serialize_str(&str) => Str;
    }
    fn serialize_u8(self, v: u8) -> std::result::Result<(), Mismatch> {
        self.serialize_u32(v as u32)
    }
    fn serialize_u16(self, v: u16) -> std::result::Result<(), Mismatch> {
        self.serialize_u32(v as u32)
    }
    fn serialize_none(self) -> std::result::Result<(), Mismatch> {
        match self {
            Cell::Probe(k) => {
                *k = None;
                Ok(())
            }
            Cell::Append(b) => {
                b.append_null();
                Ok(())
            }
        }
    }
    transparent!(());
    fn serialize_unit(self) -> std::result::Result<(), Mismatch> {
        self.serialize_none()
    }
    not_a_cell!(@others ());
    not_a_cell! {
        serialize_map(Option<usize>) -> Self::SerializeMap;
        serialize_struct(&'static str, usize) -> Self::SerializeStruct;
    }
    fn serialize_newtype_variant<T: ?Sized + Serialize>(
        self,
        _: &'static str,
        _: u32,
        _: &'static str,
        _: &T,
    ) -> std::result::Result<(), Mismatch> {
        Err(Mismatch("an enum value is not a table cell".into()))
    }
}

/// A struct or map serialized field by field into cells: what each field is ([`Row::Probe`]), or
/// its value appended to the next column ([`Row::Append`]).
enum Row<'a> {
    Probe(&'a mut Vec<(String, Option<Kind>)>),
    Append(std::iter::Zip<std::slice::IterMut<'a, Builder>, std::slice::Iter<'a, Column>>),
}

impl Row<'_> {
    fn field<T: ?Sized + Serialize>(&mut self, key: &str, v: &T) -> std::result::Result<(), Mismatch> {
        match self {
            Row::Probe(fields) => {
                let mut k = None;
                v.serialize(Cell::Probe(&mut k))?;
                fields.push((key.to_string(), k));
                Ok(())
            }
            Row::Append(cols) => {
                let (b, c) = cols.next().ok_or_else(|| Mismatch(format!("no column for {key}")))?;
                if c.key != key {
                    return Err(Mismatch(format!("field {key} where column {} was due", c.name)));
                }
                v.serialize(Cell::Append(b))
            }
        }
    }
}

impl<'a> Serializer for Row<'a> {
    type Ok = ();
    type Error = Mismatch;
    impossible!((): SerializeSeq, SerializeTuple, SerializeTupleStruct, SerializeTupleVariant, SerializeStructVariant);
    type SerializeMap = RowMap<'a>;
    type SerializeStruct = Self;

    fn serialize_struct(self, _: &'static str, _: usize) -> std::result::Result<Self, Mismatch> {
        Ok(self)
    }
    fn serialize_map(self, _: Option<usize>) -> std::result::Result<RowMap<'a>, Mismatch> {
        Ok(RowMap { row: self, key: None })
    }
    fn serialize_newtype_variant<T: ?Sized + Serialize>(
        self,
        _: &'static str,
        _: u32,
        _: &'static str,
        v: &T,
    ) -> std::result::Result<(), Mismatch> {
        v.serialize(self)
    }
    transparent!(());
    not_a_cell!(@others ());
    not_a_cell!(@values ());
    not_a_cell! {
        serialize_str(&str) -> ();
    }
}

impl SerializeStruct for Row<'_> {
    type Ok = ();
    type Error = Mismatch;
    fn serialize_field<T: ?Sized + Serialize>(
        &mut self,
        key: &'static str,
        v: &T,
    ) -> std::result::Result<(), Mismatch> {
        self.field(key, v)
    }
    fn end(self) -> std::result::Result<(), Mismatch> {
        Ok(())
    }
}

/// Whether a map key is the text `.0` (a key that is no text is not).
struct KeyIs<'a>(&'a str);

impl Serializer for KeyIs<'_> {
    type Ok = bool;
    type Error = Mismatch;
    impossible!(bool: SerializeSeq, SerializeTuple, SerializeTupleStruct, SerializeTupleVariant,
        SerializeMap, SerializeStruct, SerializeStructVariant);

    fn serialize_str(self, v: &str) -> std::result::Result<bool, Mismatch> {
        Ok(v == self.0)
    }
    transparent!(bool);
    fn serialize_newtype_variant<T: ?Sized + Serialize>(
        self,
        _: &'static str,
        _: u32,
        _: &'static str,
        _: &T,
    ) -> std::result::Result<bool, Mismatch> {
        Ok(false)
    }
    not_a_cell!(@others bool);
    not_a_cell!(@values bool);
    not_a_cell! {
        serialize_map(Option<usize>) -> Self::SerializeMap;
        serialize_struct(&'static str, usize) -> Self::SerializeStruct;
    }
}

/// A map's entries into cells, keys as text.
struct RowMap<'a> {
    row: Row<'a>,
    key: Option<String>,
}

impl SerializeMap for RowMap<'_> {
    type Ok = ();
    type Error = Mismatch;
    fn serialize_key<T: ?Sized + Serialize>(&mut self, key: &T) -> std::result::Result<(), Mismatch> {
        let k = serde_json::to_value(key).map_err(|e| Mismatch(e.to_string()))?;
        self.key = Some(k.as_str().unwrap_or_default().to_string());
        Ok(())
    }
    fn serialize_value<T: ?Sized + Serialize>(&mut self, v: &T) -> std::result::Result<(), Mismatch> {
        let key = self.key.take().unwrap_or_default();
        self.row.field(&key, v)
    }
    fn serialize_entry<K: ?Sized + Serialize, V: ?Sized + Serialize>(
        &mut self,
        k: &K,
        v: &V,
    ) -> std::result::Result<(), Mismatch> {
        match &mut self.row {
            Row::Probe(_) => {
                self.serialize_key(k)?;
                self.serialize_value(v)
            }
            // The key is only compared with the column's (no text made per cell).
            Row::Append(cols) => {
                let (b, c) = cols.next().ok_or_else(|| Mismatch("more fields than columns".into()))?;
                if !k.serialize(KeyIs(&c.key))? {
                    return Err(Mismatch(format!("another field where column {} was due", c.name)));
                }
                v.serialize(Cell::Append(b))
            }
        }
    }
    fn end(self) -> std::result::Result<(), Mismatch> {
        Ok(())
    }
}

/// The fields of `value` (a struct or a map) with the kind of each (`None`: it was null).
fn probe<T: ?Sized + Serialize>(value: &T) -> Vec<(String, Option<Kind>)> {
    let mut fields = Vec::new();
    let _ = value.serialize(Row::Probe(&mut fields));
    fields
}

/// Values a field of unknown kind is tried with, in order.
fn samples() -> [serde_json::Value; 4] {
    [serde_json::json!(0.5), serde_json::json!(1), serde_json::json!(true), serde_json::json!("x")]
}

/// The settings columns of struct `S`: each key, what it holds and whether it may be off.
fn setting_columns<S: Serialize + DeserializeOwned + Default>() -> Vec<Column> {
    let base = serde_json::to_value(S::default()).unwrap_or_default();
    crate::settings::keys::<S>()
        .iter()
        .map(|&key| {
            let with = |v: serde_json::Value| {
                let mut o = base.clone();
                o[key] = v;
                serde_json::from_value::<S>(o).ok()
            };
            let nullable = with(serde_json::Value::Null).is_some();
            let kind = std::iter::once(base[key].clone())
                .chain(samples())
                .filter(|v| !v.is_null())
                .filter_map(with)
                .find_map(|s| probe(&s).into_iter().find(|(k, _)| k == key).and_then(|(_, kind)| kind))
                .unwrap_or(Kind::F64);
            Column { name: key.to_string(), key: key.to_string(), kind, nullable }
        })
        .collect()
}

/// The outcome columns of `a`'s records at `place`, in table order.
fn outcome_columns(a: Algorithm, place: Place) -> Vec<Column> {
    METRICS
        .iter()
        .filter(|m| m.recorded(a, place))
        .map(|m| {
            let with = |v: serde_json::Value| {
                serde_json::from_value::<Outcome>(serde_json::json!({ m.key: v })).ok()
            };
            let nullable = with(serde_json::Value::Null).is_some();
            let kind = samples()
                .into_iter()
                .filter_map(with)
                .find_map(|o| {
                    let only = |x: &Metric| x.key == m.key;
                    probe(&o.fields(&only)).into_iter().next().and_then(|(_, k)| k)
                })
                .unwrap_or(Kind::F64);
            Column { name: m.key.to_string(), key: m.key.to_string(), kind, nullable }
        })
        .collect()
}

/// The columns of [`Timing`] (a sample's fields: none of them is optional).
fn timing_columns() -> Vec<Column> {
    let sample = Timing {
        backend: String::new(),
        adapter: String::new(),
        software_adapter: false,
        batch_runs: 0,
        batch_seconds: 0.0,
    };
    probe(&sample)
        .into_iter()
        .map(|(key, kind)| Column {
            name: key.clone(),
            key,
            kind: kind.unwrap_or(Kind::F64),
            nullable: false,
        })
        .collect()
}

/// The table's columns for runs of `a`, in order, each named once (see the module docs);
/// `scheduled`: the sweep has a `[schedule]` (halving or PBT), whose columns close the table.
pub fn columns(a: Algorithm, scheduled: bool) -> Vec<Column> {
    Parts::of(a, scheduled).all()
}

/// The columns of each part of a record.
struct Parts {
    run: Vec<Column>,
    settings: Vec<Column>,
    metrics: Vec<Column>,
    timing: Vec<Column>,
    timed: Vec<Column>,
    curve: Vec<Column>,
    schedule: Vec<Column>,
}

impl Parts {
    fn of(a: Algorithm, scheduled: bool) -> Self {
        let col = |name: &str, kind, nullable| Column { name: name.into(), key: name.into(), kind, nullable };
        let run = vec![
            col("id", Kind::U32, false),
            col("config", Kind::U32, false),
            col("case", Kind::U32, true),
            col("repeat", Kind::U32, false),
            col("seed", Kind::U32, false),
        ];
        let settings = match a {
            Algorithm::Q => setting_columns::<QSettings>(),
            Algorithm::Dqn => setting_columns::<DqnSettings>(),
        };
        let taken: Vec<String> = run.iter().chain(&settings).map(|c| c.name.clone()).collect();
        let rename = |cols: Vec<Column>, part: &str| -> Vec<Column> {
            cols.into_iter()
                .map(|c| {
                    if taken.contains(&c.name) {
                        Column { name: format!("{part}.{}", c.name), ..c }
                    } else {
                        c
                    }
                })
                .collect()
        };
        let metrics = rename(outcome_columns(a, Place::Metrics), "metrics");
        let timing = rename(timing_columns(), "timing");
        let timed = rename(outcome_columns(a, Place::Timing), "timing");
        let mut curve = vec![col("curve_every", Kind::U32, false), col("curve_steps", Kind::F64List, false)];
        if a == Algorithm::Dqn {
            curve.push(col("curve_loss", Kind::F64List, true));
        }
        let schedule = if scheduled {
            vec![
                col("rung", Kind::U32, true),
                col("lineage", Kind::Str, true),
                col("population_steps", Kind::U64, true),
                col("first_shortest_episode", Kind::U32, true),
                col("first_shortest_steps", Kind::U64, true),
            ]
        } else {
            Vec::new()
        };
        Self { run, settings, metrics, timing, timed, curve, schedule }
    }

    fn all(&self) -> Vec<Column> {
        [&self.run, &self.settings, &self.metrics, &self.timing, &self.timed, &self.curve, &self.schedule]
            .into_iter()
            .flatten()
            .cloned()
            .collect()
    }
}

/// A column being filled.
enum Builder {
    Bool(BooleanBuilder),
    U32(UInt32Builder),
    U64(UInt64Builder),
    F32(Float32Builder),
    F64(Float64Builder),
    Str(StringBuilder),
    List(ListBuilder<Float64Builder>),
}

impl Builder {
    fn new(c: &Column) -> Self {
        match c.kind {
            Kind::Bool => Builder::Bool(BooleanBuilder::new()),
            Kind::U32 => Builder::U32(UInt32Builder::new()),
            Kind::U64 => Builder::U64(UInt64Builder::new()),
            Kind::F32 => Builder::F32(Float32Builder::new()),
            Kind::F64 => Builder::F64(Float64Builder::new()),
            Kind::Str => Builder::Str(StringBuilder::new()),
            Kind::F64List => Builder::List(ListBuilder::new(Float64Builder::new())),
        }
    }

    fn append_null(&mut self) {
        match self {
            Builder::Bool(b) => b.append_null(),
            Builder::U32(b) => b.append_null(),
            Builder::U64(b) => b.append_null(),
            Builder::F32(b) => b.append_null(),
            Builder::F64(b) => b.append_null(),
            Builder::Str(b) => b.append_null(),
            Builder::List(b) => b.append_null(),
        }
    }

    fn u32(&mut self, v: Option<u32>) {
        if let Builder::U32(b) = self {
            b.append_option(v);
        }
    }

    fn u64(&mut self, v: Option<u64>) {
        if let Builder::U64(b) = self {
            b.append_option(v);
        }
    }

    fn str(&mut self, v: Option<&str>) {
        if let Builder::Str(b) = self {
            b.append_option(v);
        }
    }

    fn list(&mut self, v: Option<&[Option<f64>]>) {
        if let Builder::List(b) = self {
            match v {
                Some(values) => {
                    b.values().extend(values.iter().copied());
                    b.append(true);
                }
                None => b.append_null(),
            }
        }
    }

    fn finish(&mut self) -> ArrayRef {
        match self {
            Builder::Bool(b) => Arc::new(b.finish()),
            Builder::U32(b) => Arc::new(b.finish()),
            Builder::U64(b) => Arc::new(b.finish()),
            Builder::F32(b) => Arc::new(b.finish()),
            Builder::F64(b) => Arc::new(b.finish()),
            Builder::Str(b) => Arc::new(b.finish()),
            Builder::List(b) => Arc::new(b.finish()),
        }
    }

    fn len(&self) -> usize {
        match self {
            Builder::Bool(b) => b.len(),
            Builder::U32(b) => b.len(),
            Builder::U64(b) => b.len(),
            Builder::F32(b) => b.len(),
            Builder::F64(b) => b.len(),
            Builder::Str(b) => b.len(),
            Builder::List(b) => b.len(),
        }
    }
}

/// The Arrow schema of `parts`.
fn schema(parts: &Parts) -> SchemaRef {
    let fields: Vec<Field> =
        parts.all().iter().map(|c| Field::new(&c.name, c.kind.data_type(), c.nullable)).collect();
    Arc::new(Schema::new(fields))
}

/// The table's builders, one per column.
struct Table {
    parts: Parts,
    columns: Vec<Column>,
    builders: Vec<Builder>,
    algorithm: Algorithm,
}

impl Table {
    fn new(a: Algorithm, scheduled: bool) -> Self {
        let parts = Parts::of(a, scheduled);
        let columns = parts.all();
        let builders = columns.iter().map(Builder::new).collect();
        Self { parts, columns, builders, algorithm: a }
    }

    fn rows(&self) -> usize {
        self.builders.first().map_or(0, Builder::len)
    }

    /// Appends run `r`.
    fn push(&mut self, r: &RunRecord) -> std::result::Result<(), Mismatch> {
        let want = self.rows() + 1;
        let p = &self.parts;
        let sizes = [p.run.len(), p.settings.len(), p.metrics.len(), p.timing.len(), p.timed.len()];
        let mut builders = self.builders.as_mut_slice();
        let mut columns = self.columns.as_slice();
        let mut part = |n: usize| {
            let (b, rest) = std::mem::take(&mut builders).split_at_mut(n);
            builders = rest;
            let (c, rest) = columns.split_at(n);
            columns = rest;
            b.iter_mut().zip(c.iter())
        };
        let [run, settings, metrics, timing, timed] = sizes.map(&mut part);
        for ((b, _), v) in run.zip([Some(r.id), Some(r.config), r.case, Some(r.repeat), Some(r.seed)]) {
            b.u32(v);
        }
        r.settings.serialize(Row::Append(settings))?;
        let a = self.algorithm;
        let keep = |m: &Metric| m.recorded(a, Place::Metrics);
        r.outcome.fields(&keep).serialize(Row::Append(metrics))?;
        r.timing.serialize(Row::Append(timing))?;
        let keep = |m: &Metric| m.recorded(a, Place::Timing);
        r.outcome.fields(&keep).serialize(Row::Append(timed))?;
        let (curve, schedule) = std::mem::take(&mut builders).split_at_mut(self.parts.curve.len());
        curve[0].u32(Some(r.curve.every));
        curve[1].list(Some(&r.curve.steps));
        if let Some(b) = curve.get_mut(2) {
            b.list(r.curve.loss.as_deref());
        }
        if let [rung, lineage, population_steps, first_episode, first_steps] = schedule {
            let s = r.schedule.as_ref();
            rung.u32(s.and_then(|s| s.rung));
            let steps = s.map(|s| &s.lineage).filter(|l| !l.is_empty());
            let text =
                steps.map(|l| serde_json::to_string(l).map_err(|e| Mismatch(e.to_string()))).transpose()?;
            lineage.str(text.as_deref());
            population_steps.u64(s.and_then(|s| s.population_steps));
            first_episode.u32(s.and_then(|s| s.first_shortest).map(|f| f.0));
            first_steps.u64(s.and_then(|s| s.first_shortest).map(|f| f.1));
        }
        // Every column took one value: a field missing from the record, or one of another
        // type, would otherwise shift the rest of the row.
        match self.builders.iter().zip(&self.columns).find(|(b, _)| b.len() != want) {
            Some((_, c)) => Err(Mismatch(format!("no value of type {:?} for column {}", c.kind, c.name))),
            None => Ok(()),
        }
    }

    fn batch(&mut self, schema: &SchemaRef) -> Result<RecordBatch> {
        let columns: Vec<ArrayRef> = self.builders.iter_mut().map(Builder::finish).collect();
        RecordBatch::try_new(schema.clone(), columns).map_err(|e| Error::invalid("parquet", e.to_string()))
    }
}

/// Exports the runs of sweep folder `dir` to the Parquet file `file` (written whole or not at
/// all; an existing file is replaced only when the export succeeds). `file` must be a regular
/// file whose folder exists: a FIFO or a device is refused (a Parquet reader starts at the end of
/// the file, where its footer is).
pub fn export_parquet(dir: &Path, file: &Path) -> Result<ExportReport> {
    export_parquet_with(dir, file, BLOCK_ROWS)
}

/// [`export_parquet`] with row groups of `block_rows` rows (at least 1), for tests of the
/// memory an export takes.
pub fn export_parquet_with(dir: &Path, file: &Path, block_rows: usize) -> Result<ExportReport> {
    let block_rows = block_rows.max(1);
    if std::fs::metadata(file).is_ok_and(|m| !m.is_file() && !m.is_dir()) {
        return Err(Error::invalid(
            file.display().to_string(),
            "is not a regular file (a FIFO or a device); a Parquet reader starts at the end of the file, \
             where its footer is, so export to a regular file and read that",
        ));
    }
    crate::io::check_output(file)?;
    let (manifest, spec) = store::open_folder(dir)?;
    let mut table = Table::new(spec.algorithm, spec.schedule != Schedule::Full);
    let schema = schema(&table.parts);
    let columns = schema.fields().len();
    let props = WriterProperties::builder()
        .set_compression(Compression::SNAPPY)
        .set_max_row_group_row_count(Some(block_rows))
        .set_created_by(format!("mazerl {}", env!("CARGO_PKG_VERSION")))
        .build();
    let staged = crate::io::staged::Staged::create(file)?;
    let parquet_err =
        |e: parquet::errors::ParquetError| Error::invalid(file.display().to_string(), e.to_string());
    let mut writer = ArrowWriter::try_new(staged, schema.clone(), Some(props)).map_err(parquet_err)?;
    let mut runs = Runs::open(dir, &manifest, &spec)?;
    let mut rows = 0u64;
    while let Some(r) = runs.read()? {
        table
            .push(&r)
            .map_err(|e| Error::invalid(dir.display().to_string(), format!("run {}: {e}", r.id)))?;
        rows += 1;
        if table.rows() == block_rows {
            writer.write(&table.batch(&schema)?).map_err(parquet_err)?;
            writer.flush().map_err(parquet_err)?;
        }
    }
    if table.rows() > 0 || rows == 0 {
        writer.write(&table.batch(&schema)?).map_err(parquet_err)?;
    }
    let torn = runs.lines().is_some_and(|l| l.torn());
    let staged = writer.into_inner().map_err(parquet_err)?;
    staged.commit()?;
    Ok(ExportReport { rows, columns, torn })
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The kind a JSON value of a settings struct has (settings hold `f32`, never `f64`).
    fn json_kind(v: &serde_json::Value) -> Option<Kind> {
        match v {
            serde_json::Value::Bool(_) => Some(Kind::Bool),
            serde_json::Value::String(_) => Some(Kind::Str),
            serde_json::Value::Number(n) if n.is_u64() => Some(Kind::U32),
            serde_json::Value::Number(_) => Some(Kind::F32),
            _ => None,
        }
    }

    #[test]
    fn settings_columns_take_each_fields_type_and_every_name_is_once() {
        for a in Algorithm::ALL {
            let defaults = match a {
                Algorithm::Q => serde_json::to_value(QSettings::default()).unwrap(),
                Algorithm::Dqn => serde_json::to_value(DqnSettings::default()).unwrap(),
            };
            let parts = Parts::of(a, false);
            assert_eq!(parts.settings.len(), defaults.as_object().unwrap().len(), "{a:?}");
            for c in &parts.settings {
                let v = &defaults[&c.key];
                if let Some(k) = json_kind(v) {
                    assert_eq!(c.kind, k, "{a:?} {}", c.key);
                } else {
                    assert!(c.nullable, "{a:?} {} is off by default but not nullable", c.key);
                }
            }
            let mut names: Vec<String> = parts.all().into_iter().map(|c| c.name).collect();
            let n = names.len();
            names.sort();
            names.dedup();
            assert_eq!(names.len(), n, "{a:?}: a column name twice");
        }
        let q = columns(Algorithm::Q, false);
        let kind = |name: &str| q.iter().find(|c| c.name == name).map(|c| (c.kind, c.nullable));
        assert_eq!(kind("epsilon_decay"), Some((Kind::F32, true)));
        assert_eq!(kind("epsilon_linear"), Some((Kind::U32, true)));
        assert_eq!(kind("metrics.episodes"), Some((Kind::U32, false)));
        assert_eq!(kind("converged_episode"), Some((Kind::U32, true)));
        assert_eq!(kind("mean_steps"), Some((Kind::F64, true)));
        assert_eq!(kind("converged_seconds"), Some((Kind::F64, true)));
        assert_eq!(kind("curve_steps"), Some((Kind::F64List, false)));
        assert_eq!(kind("curve_loss"), None);
        let dqn = columns(Algorithm::Dqn, true);
        assert!(dqn.iter().any(|c| c.name == "curve_loss" && c.kind == Kind::F64List && c.nullable));
        assert!(dqn.iter().any(|c| c.name == "updates" && c.kind == Kind::U32));
        let last: Vec<&str> = dqn[dqn.len() - 5..].iter().map(|c| c.name.as_str()).collect();
        assert_eq!(
            last,
            ["rung", "lineage", "population_steps", "first_shortest_episode", "first_shortest_steps"]
        );
        assert!(!q.iter().any(|c| c.name == "rung"));
    }
}
