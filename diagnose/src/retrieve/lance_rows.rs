//! The knowledge table's Arrow rows: one knowledge document with all its metadata
//! (kind, standard, clause, title, text, `applies_to` tags, thresholds) and its
//! 384-float MiniLM embedding, so a row read back is the document it came from.

use std::sync::Arc;

use arrow_array::builder::{ListBuilder, OffsetBufferBuilder, StringBuilder};
use arrow_array::types::Float32Type;
use arrow_array::{
    Array, ArrayRef, FixedSizeListArray, Float32Array, Float64Array, ListArray, RecordBatch,
    StringArray, StructArray, UInt32Array,
};
use arrow_schema::{DataType, Field, Fields, Schema, SchemaRef};
use twinvault_schema::record::{KnowledgeDoc, Threshold};

use super::Hit;
use super::lance_runtime::lance_error;
use crate::{Error, Result};

/// Floats per vector: all-MiniLM-L6-v2's sentence embedding.
pub const EMBEDDING_DIM: usize = 384;
/// The vector column's name.
pub(crate) const VECTOR: &str = "vector";

fn threshold_fields() -> Fields {
    Fields::from(vec![
        Field::new("quantity", DataType::Utf8, false),
        Field::new("comparator", DataType::Utf8, false),
        Field::new("value", DataType::Float64, false),
        Field::new("unit", DataType::Utf8, false),
        Field::new("condition_state", DataType::UInt32, false),
    ])
}

fn list_of(item: DataType) -> DataType {
    DataType::List(Arc::new(Field::new("item", item, true)))
}

/// The knowledge table's schema.
pub fn knowledge_schema() -> SchemaRef {
    let text = |name: &str| Field::new(name, DataType::Utf8, false);
    Arc::new(Schema::new(vec![
        text("id"),
        text("kind"),
        text("standard"),
        text("clause"),
        text("title"),
        text("text"),
        Field::new("applies_to", list_of(DataType::Utf8), false),
        Field::new(
            "thresholds",
            list_of(DataType::Struct(threshold_fields())),
            false,
        ),
        Field::new(
            VECTOR,
            DataType::FixedSizeList(
                Arc::new(Field::new("item", DataType::Float32, true)),
                EMBEDDING_DIM as i32,
            ),
            false,
        ),
    ]))
}

/// Refuses a vector the index cannot hold: `input: vector of "id": reason`.
pub(crate) fn check_vector(input: &str, id: &str, vector: &[f32]) -> Result<()> {
    let field = format!("vector of {id:?}");
    if vector.len() != EMBEDDING_DIM {
        let reason = format!(
            "has {} values; the index holds {EMBEDDING_DIM}",
            vector.len()
        );
        return Err(Error::invalid(input, field, reason));
    }
    if let Some(i) = vector.iter().position(|x| !x.is_finite()) {
        return Err(Error::invalid(
            input,
            field,
            format!("value {i} is not finite"),
        ));
    }
    Ok(())
}

fn strings<'a>(values: impl Iterator<Item = &'a str>) -> ArrayRef {
    Arc::new(StringArray::from_iter_values(values))
}

fn thresholds_column(docs: &[KnowledgeDoc]) -> Result<ArrayRef> {
    let all: Vec<&Threshold> = docs.iter().flat_map(|d| &d.thresholds).collect();
    let columns: Vec<ArrayRef> = vec![
        strings(all.iter().map(|t| t.quantity.as_str())),
        strings(all.iter().map(|t| t.comparator.as_str())),
        Arc::new(Float64Array::from_iter_values(all.iter().map(|t| t.value))),
        strings(all.iter().map(|t| t.unit.as_str())),
        Arc::new(UInt32Array::from_iter_values(
            all.iter().map(|t| t.condition_state),
        )),
    ];
    let items = StructArray::try_new(threshold_fields(), columns, None).map_err(lance_error)?;
    let item = Arc::new(Field::new(
        "item",
        DataType::Struct(threshold_fields()),
        true,
    ));
    let mut offsets = OffsetBufferBuilder::new(docs.len());
    docs.iter()
        .for_each(|d| offsets.push_length(d.thresholds.len()));
    let list = ListArray::try_new(item, offsets.finish(), Arc::new(items), None);
    Ok(Arc::new(list.map_err(lance_error)?))
}

/// The rows of `docs` with their `vectors` (same order); `input` names the
/// source in errors. Every vector is checked before anything is built.
pub(crate) fn to_batch(
    input: &str,
    docs: &[KnowledgeDoc],
    vectors: &[Vec<f32>],
) -> Result<RecordBatch> {
    if docs.len() != vectors.len() {
        let reason = format!("{} vectors for {} documents", vectors.len(), docs.len());
        return Err(Error::invalid(input, "vectors", reason));
    }
    for (doc, vector) in docs.iter().zip(vectors) {
        check_vector(input, &doc.id, vector)?;
    }
    let text = |f: fn(&KnowledgeDoc) -> &str| strings(docs.iter().map(f));
    let mut tags = ListBuilder::new(StringBuilder::new());
    for doc in docs {
        tags.append_value(doc.applies_to.iter().map(Some));
    }
    let vectors = FixedSizeListArray::from_iter_primitive::<Float32Type, _, _>(
        vectors.iter().map(|v| Some(v.iter().copied().map(Some))),
        EMBEDDING_DIM as i32,
    );
    let columns: Vec<ArrayRef> = vec![
        text(|d| &d.id),
        text(|d| &d.kind),
        text(|d| &d.standard),
        text(|d| &d.clause),
        text(|d| &d.title),
        text(|d| &d.text),
        Arc::new(tags.finish()),
        thresholds_column(docs)?,
        Arc::new(vectors),
    ];
    // The builders mark list items nullable as the schema does; the rows are checked against it.
    RecordBatch::try_new(knowledge_schema(), columns).map_err(lance_error)
}

fn column<'a, T: 'static>(batch: &'a RecordBatch, name: &str) -> Result<&'a T> {
    batch
        .column_by_name(name)
        .and_then(|c| c.as_any().downcast_ref::<T>())
        .ok_or_else(|| {
            lance_error(format!(
                "the table has no column {name:?} of the expected type"
            ))
        })
}

fn string_list(list: &ListArray, row: usize) -> Result<Vec<String>> {
    let values = list.value(row);
    let values = values
        .as_any()
        .downcast_ref::<StringArray>()
        .ok_or_else(|| lance_error("applies_to holds no strings"))?;
    Ok(values
        .iter()
        .map(|v| v.unwrap_or_default().to_string())
        .collect())
}

fn thresholds_at(list: &ListArray, row: usize) -> Result<Vec<Threshold>> {
    let items = list.value(row);
    let items = items
        .as_any()
        .downcast_ref::<StructArray>()
        .ok_or_else(|| lance_error("thresholds hold no structs"))?;
    let batch = RecordBatch::from(items.clone());
    let (quantity, comparator, unit) = (
        column::<StringArray>(&batch, "quantity")?,
        column::<StringArray>(&batch, "comparator")?,
        column::<StringArray>(&batch, "unit")?,
    );
    let value = column::<Float64Array>(&batch, "value")?;
    let state = column::<UInt32Array>(&batch, "condition_state")?;
    Ok((0..batch.num_rows())
        .map(|i| Threshold {
            quantity: quantity.value(i).to_string(),
            comparator: comparator.value(i).to_string(),
            value: value.value(i),
            unit: unit.value(i).to_string(),
            condition_state: state.value(i),
        })
        .collect())
}

/// The documents and vectors of `batch`, in row order.
pub(crate) fn from_batch(batch: &RecordBatch) -> Result<Vec<(KnowledgeDoc, Vec<f32>)>> {
    let text = |name: &str| column::<StringArray>(batch, name);
    let (id, kind, standard) = (text("id")?, text("kind")?, text("standard")?);
    let (clause, title, body) = (text("clause")?, text("title")?, text("text")?);
    let tags = column::<ListArray>(batch, "applies_to")?;
    let thresholds = column::<ListArray>(batch, "thresholds")?;
    let vectors = column::<FixedSizeListArray>(batch, VECTOR)?;
    (0..batch.num_rows())
        .map(|i| {
            let vector = vectors.value(i);
            let floats = vector
                .as_any()
                .downcast_ref::<Float32Array>()
                .ok_or_else(|| lance_error("the vector column holds no f32"))?;
            let doc = KnowledgeDoc {
                id: id.value(i).to_string(),
                kind: kind.value(i).to_string(),
                standard: standard.value(i).to_string(),
                clause: clause.value(i).to_string(),
                title: title.value(i).to_string(),
                text: body.value(i).to_string(),
                applies_to: string_list(tags, i)?,
                thresholds: thresholds_at(thresholds, i)?,
            };
            Ok((doc, floats.values().to_vec()))
        })
        .collect()
}

/// The hits of a vector search's `batches`: ids scored by cosine similarity
/// (LanceDB's cosine distance is 1 − cos).
pub(crate) fn hits(batches: &[RecordBatch]) -> Result<Vec<Hit>> {
    let mut out = Vec::new();
    for batch in batches {
        let id = column::<StringArray>(batch, "id")?;
        let distance = column::<Float32Array>(batch, "_distance")?;
        out.extend((0..batch.num_rows()).map(|i| Hit {
            id: id.value(i).to_string(),
            score: 1.0 - f64::from(distance.value(i)),
        }));
    }
    Ok(out)
}
