//! The manifest of a split, one row per block (area, room, x0, y0,
//! n_points, shard, row), and `manifest.parquet`, written for both front
//! ends (polars reads it back). Feature `parquet`: the `parquet` crate
//! without its default features (no arrow, no codecs), so it costs about a
//! minute of compile time, not five; the file is uncompressed, which for a
//! table of a few hundred thousand small rows does not matter.

#[cfg(feature = "parquet")]
use std::path::Path;
#[cfg(feature = "parquet")]
use std::sync::Arc;

#[cfg(feature = "parquet")]
use parquet::data_type::{ByteArray, ByteArrayType, DoubleType, Int64Type};
#[cfg(feature = "parquet")]
use parquet::file::properties::WriterProperties;
#[cfg(feature = "parquet")]
use parquet::file::writer::SerializedFileWriter;
#[cfg(feature = "parquet")]
use parquet::schema::parser::parse_message_type;

use super::RoomDone;
#[cfg(feature = "parquet")]
use crate::error::{Error, Result};
#[cfg(feature = "parquet")]
use crate::s3dis::store;

/// The manifest: one row per block.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Manifest {
    pub area: Vec<String>,
    pub room: Vec<String>,
    pub x0: Vec<f64>,
    pub y0: Vec<f64>,
    pub n_points: Vec<i64>,
    /// The shard file, relative to the output folder.
    pub shard: Vec<String>,
    /// The block's row in its shard.
    pub row: Vec<i64>,
}

impl Manifest {
    pub fn len(&self) -> usize {
        self.row.len()
    }

    pub fn is_empty(&self) -> bool {
        self.row.is_empty()
    }
}

/// The manifest of a split, rooms in the order given.
pub fn manifest(rooms: &[RoomDone]) -> Manifest {
    let mut m = Manifest::default();
    for room in rooms {
        let shard = room.output.to_string_lossy().replace('\\', "/");
        for (row, (origin, &count)) in room.origins.iter().zip(&room.counts).enumerate() {
            m.area.push(room.area.clone());
            m.room.push(room.name.clone());
            m.x0.push(origin[0]);
            m.y0.push(origin[1]);
            m.n_points.push(count);
            m.shard.push(shard.clone());
            m.row.push(row as i64);
        }
    }
    m
}

#[cfg(feature = "parquet")]
const SCHEMA: &str = "
message manifest {
    REQUIRED BYTE_ARRAY area (UTF8);
    REQUIRED BYTE_ARRAY room (UTF8);
    REQUIRED DOUBLE x0;
    REQUIRED DOUBLE y0;
    REQUIRED INT64 n_points;
    REQUIRED BYTE_ARRAY shard (UTF8);
    REQUIRED INT64 row;
}";

#[cfg(feature = "parquet")]
fn parquet_error(path: &Path, error: parquet::errors::ParquetError) -> std::io::Error {
    std::io::Error::other(format!("writing Parquet {}: {error}", path.display()))
}

/// Writes the manifest as Parquet (one row group), atomically.
#[cfg(feature = "parquet")]
pub fn write_manifest(path: &Path, manifest: &Manifest) -> Result<()> {
    let schema = Arc::new(parse_message_type(SCHEMA).map_err(|e| Error::invalid(e.to_string()))?);
    let properties = Arc::new(WriterProperties::builder().build());
    let strings = |values: &[String]| values.iter().map(|s| ByteArray::from(s.as_bytes().to_vec())).collect::<Vec<_>>();
    let text_columns = [strings(&manifest.area), strings(&manifest.room), strings(&manifest.shard)];
    store::write_atomically(path, |out| {
        let mut buffer = Vec::new();
        {
            let mut writer = SerializedFileWriter::new(&mut buffer, schema, properties)
                .map_err(|e| parquet_error(path, e))?;
            let mut group = writer.next_row_group().map_err(|e| parquet_error(path, e))?;
            let mut index = 0;
            while let Some(mut column) = group.next_column().map_err(|e| parquet_error(path, e))? {
                let written = match index {
                    0 | 1 | 5 => {
                        let values = &text_columns[match index { 0 => 0, 1 => 1, _ => 2 }];
                        column.typed::<ByteArrayType>().write_batch(values, None, None)
                    }
                    2 => column.typed::<DoubleType>().write_batch(&manifest.x0, None, None),
                    3 => column.typed::<DoubleType>().write_batch(&manifest.y0, None, None),
                    4 => column.typed::<Int64Type>().write_batch(&manifest.n_points, None, None),
                    _ => column.typed::<Int64Type>().write_batch(&manifest.row, None, None),
                };
                written.map_err(|e| parquet_error(path, e))?;
                column.close().map_err(|e| parquet_error(path, e))?;
                index += 1;
            }
            group.close().map_err(|e| parquet_error(path, e))?;
            writer.close().map_err(|e| parquet_error(path, e))?;
        }
        out.write_all(&buffer)
    })
}
