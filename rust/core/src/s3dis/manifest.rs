//! Writing `manifest.parquet` from Rust (for the CLI; the Python API writes
//! the same table with polars). Feature `parquet`: the `parquet` crate
//! without its default features (no arrow, no codecs), so it costs about a
//! minute of compile time, not five; the file is uncompressed, which for a
//! table of a few hundred thousand small rows does not matter.

use std::path::Path;
use std::sync::Arc;

use parquet::data_type::{ByteArray, ByteArrayType, DoubleType, Int64Type};
use parquet::file::properties::WriterProperties;
use parquet::file::writer::SerializedFileWriter;
use parquet::schema::parser::parse_message_type;

use super::prepare::Manifest;
use super::store;
use crate::error::{Error, Result};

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

fn parquet_error(path: &Path, error: parquet::errors::ParquetError) -> std::io::Error {
    std::io::Error::other(format!("writing Parquet {}: {error}", path.display()))
}

/// Writes the manifest as Parquet (one row group), atomically.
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
