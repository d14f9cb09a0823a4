//! History tables as Parquet, with the Arrow schemas of `twinvault_schema::arrow`,
//! for DataFusion, Spark, Trino or DuckDB.

use std::fs::File;
use std::path::{Path, PathBuf};
use std::sync::Arc;

use arrow_array::builder::{
    Date32Builder, Float64Builder, ListBuilder, StringBuilder, StructBuilder,
    TimestampSecondBuilder, UInt32Builder, UInt64Builder,
};
use arrow_array::{ArrayRef, RecordBatch};
use arrow_schema::{DataType, Field, SchemaRef};
use parquet::arrow::ArrowWriter;
use parquet::basic::{Compression, ZstdLevel};
use parquet::file::properties::WriterProperties;
use twinvault_schema::arrow as tables;
use twinvault_schema::record::{
    AuditEntry, DefectSet, DefectTrack, Epoch, Job, Signature, TwinVersion,
};
use twinvault_schema::{ObjectId, decode_record, labels, ref_hex, time};

use crate::keys::{ASSET_ID_LEN, VersionEntry};
use crate::{Result, Store, StoreError};

/// One written table.
#[derive(Debug, Clone, serde::Serialize)]
pub struct ExportedTable {
    pub table: String,
    pub path: PathBuf,
    pub rows: usize,
}

fn ts() -> TimestampSecondBuilder {
    TimestampSecondBuilder::new().with_timezone("UTC")
}

fn days(date: &str) -> Result<i32> {
    let d = time::parse_date(date)?;
    Ok((time::date_to_unix(d) / 86_400) as i32)
}

fn finish(table: &str, schema: SchemaRef, columns: Vec<ArrayRef>) -> Result<RecordBatch> {
    RecordBatch::try_new(schema, columns).map_err(|e| StoreError::Export {
        table: table.to_string(),
        reason: e.to_string(),
    })
}

impl Store {
    fn slug_or_hex(&self, asset: &[u8]) -> String {
        <[u8; ASSET_ID_LEN]>::try_from(asset)
            .ok()
            .and_then(|a| self.slug_of(&a).ok())
            .unwrap_or_else(|| hex::encode(asset))
    }

    fn signed_by(&self, id: &ObjectId) -> Result<Option<String>> {
        Ok(self.trees.signatures.get(id.as_bytes())?.and_then(|b| {
            prost::Message::decode(b.as_ref())
                .ok()
                .map(|s: Signature| s.party)
        }))
    }

    fn versions_batch(&self) -> Result<RecordBatch> {
        let metric_fields = tables::metric_fields();
        let (mut asset, mut id, mut epoch, mut author, mut message) = (
            StringBuilder::new(),
            StringBuilder::new(),
            StringBuilder::new(),
            StringBuilder::new(),
            StringBuilder::new(),
        );
        let (mut job_kind, mut code, mut field, mut mesh, mut defects, mut signed) = (
            StringBuilder::new(),
            StringBuilder::new(),
            StringBuilder::new(),
            StringBuilder::new(),
            StringBuilder::new(),
            StringBuilder::new(),
        );
        let mut parents = ListBuilder::new(StringBuilder::new()).with_field(Arc::new(Field::new(
            "item",
            DataType::Utf8,
            false,
        )));
        let mut metrics =
            ListBuilder::new(StructBuilder::from_fields(metric_fields.clone(), 0)).with_field(
                Arc::new(Field::new("item", DataType::Struct(metric_fields), false)),
            );
        let mut valid = ts();
        for kv in self.trees.versions.iter() {
            let (k, v) = kv?;
            let vid = ObjectId::from_slice(&k)?;
            let Some(entry) = VersionEntry::decode(&v) else {
                continue;
            };
            let version: TwinVersion = self.load_version(&vid)?;
            asset.append_value(self.slug_or_hex(&entry.asset));
            id.append_value(vid.to_hex());
            for p in &version.parents {
                parents.values().append_value(hex::encode(&p.hash));
            }
            parents.append(true);
            epoch.append_option(ref_hex(version.epoch.as_ref()));
            valid.append_value(version.valid_time);
            author.append_value(&version.author);
            message.append_value(&version.message);
            job_kind.append_option(version.job.as_ref().map(|j| j.kind.clone()));
            code.append_option(version.job.as_ref().map(|j| j.code_version.clone()));
            field.append_option(ref_hex(version.field.as_ref()));
            mesh.append_option(ref_hex(version.mesh.as_ref()));
            defects.append_option(ref_hex(version.defects.as_ref()));
            for m in &version.metrics {
                let s = metrics.values();
                if let Some(b) = s.field_builder::<StringBuilder>(0) {
                    b.append_value(&m.name)
                }
                if let Some(b) = s.field_builder::<Float64Builder>(1) {
                    b.append_value(m.value)
                }
                if let Some(b) = s.field_builder::<StringBuilder>(2) {
                    b.append_value(&m.unit)
                }
                s.append(true);
            }
            metrics.append(true);
            signed.append_option(self.signed_by(&vid)?);
        }
        let columns: Vec<ArrayRef> = vec![
            Arc::new(asset.finish()),
            Arc::new(id.finish()),
            Arc::new(parents.finish()),
            Arc::new(epoch.finish()),
            Arc::new(valid.finish()),
            Arc::new(author.finish()),
            Arc::new(message.finish()),
            Arc::new(job_kind.finish()),
            Arc::new(code.finish()),
            Arc::new(field.finish()),
            Arc::new(mesh.finish()),
            Arc::new(defects.finish()),
            Arc::new(metrics.finish()),
            Arc::new(signed.finish()),
        ];
        finish("versions", tables::versions(), columns)
    }

    fn epochs_batch(&self) -> Result<RecordBatch> {
        let (mut asset, mut id, mut source) = (
            StringBuilder::new(),
            StringBuilder::new(),
            StringBuilder::new(),
        );
        let (mut date, mut images, mut ingested) =
            (Date32Builder::new(), UInt32Builder::new(), ts());
        for kv in self.trees.epochs.iter() {
            let eid = ObjectId::from_slice(&kv?.1)?;
            let epoch: Epoch = self.objects().get_record(&eid)?;
            asset.append_value(self.slug_or_hex(&epoch.asset_id));
            id.append_value(eid.to_hex());
            date.append_value(days(&epoch.date)?);
            images.append_value(epoch.images.len() as u32);
            source.append_value(&epoch.source);
            ingested.append_value(epoch.ingested_at);
        }
        let columns: Vec<ArrayRef> = vec![
            Arc::new(asset.finish()),
            Arc::new(id.finish()),
            Arc::new(date.finish()),
            Arc::new(images.finish()),
            Arc::new(source.finish()),
            Arc::new(ingested.finish()),
        ];
        finish("epochs", tables::epochs(), columns)
    }

    fn defects_batch(&self) -> Result<RecordBatch> {
        let (mut asset, mut version, mut class, mut component, mut image, mut mask) = (
            StringBuilder::new(),
            StringBuilder::new(),
            StringBuilder::new(),
            StringBuilder::new(),
            StringBuilder::new(),
            StringBuilder::new(),
        );
        let (mut date, mut track) = (Date32Builder::new(), UInt64Builder::new());
        for kv in self.trees.versions.iter() {
            let vid = ObjectId::from_slice(&kv?.0)?;
            let v: TwinVersion = self.load_version(&vid)?;
            let Some(set_id) = ObjectId::from_ref(v.defects.as_ref())? else {
                continue;
            };
            let set: DefectSet = self.objects().get_record(&set_id)?;
            let slug = self.slug_or_hex(&v.asset_id);
            let day = days(&set.epoch_date)?;
            for d in &set.defects {
                asset.append_value(&slug);
                version.append_value(vid.to_hex());
                date.append_value(day);
                track.append_value(d.track_id);
                class.append_value(labels::defect_class(d.class));
                component.append_value(&d.component_id);
                image.append_value(&d.source_image);
                mask.append_option(ref_hex(d.mask.as_ref()));
            }
        }
        let columns: Vec<ArrayRef> = vec![
            Arc::new(asset.finish()),
            Arc::new(version.finish()),
            Arc::new(date.finish()),
            Arc::new(track.finish()),
            Arc::new(class.finish()),
            Arc::new(component.finish()),
            Arc::new(image.finish()),
            Arc::new(mask.finish()),
        ];
        finish("defects", tables::defects(), columns)
    }

    fn measurements_batch(&self) -> Result<RecordBatch> {
        let mut asset = StringBuilder::new();
        let (mut track, mut date, mut state) = (
            UInt64Builder::new(),
            Date32Builder::new(),
            UInt32Builder::new(),
        );
        let mut f: Vec<Float64Builder> = (0..9).map(|_| Float64Builder::new()).collect();
        let all = self
            .trees
            .tracks
            .iter()
            .map(|kv| -> Result<DefectTrack> { Ok(decode_record(&kv?.1)?) });
        for track_record in all {
            let track_record = track_record?;
            let slug = self.slug_or_hex(&track_record.asset_id);
            for m in &track_record.measurements {
                asset.append_value(&slug);
                track.append_value(m.track_id);
                date.append_value(days(&m.epoch_date)?);
                let p = m.position.unwrap_or_default();
                let values = [
                    m.length_mm,
                    m.max_width_mm,
                    m.mean_width_mm,
                    m.area_m2,
                    m.depth_mm,
                    m.volume_m3,
                    p.x,
                    p.y,
                    p.z,
                ];
                for (b, value) in f.iter_mut().zip(values) {
                    b.append_value(value);
                }
                state.append_value(m.condition_state);
            }
        }
        let mut columns: Vec<ArrayRef> = vec![
            Arc::new(asset.finish()),
            Arc::new(track.finish()),
            Arc::new(date.finish()),
        ];
        let mut floats: Vec<ArrayRef> = f
            .iter_mut()
            .map(|b| Arc::new(b.finish()) as ArrayRef)
            .collect();
        let position = floats.split_off(6);
        columns.extend(floats);
        columns.push(Arc::new(state.finish()));
        columns.extend(position);
        finish("measurements", tables::measurements(), columns)
    }

    fn jobs_batch(&self) -> Result<RecordBatch> {
        let mut s: Vec<StringBuilder> = (0..8).map(|_| StringBuilder::new()).collect();
        let (mut submitted, mut finished, mut seed) = (ts(), ts(), UInt64Builder::new());
        for kv in self.trees.jobs.iter() {
            let job: Job = decode_record(&kv?.1)?;
            let spec = job.spec.clone().unwrap_or_default();
            let state = labels::job_state(job.state);
            s[0].append_value(hex::encode(&job.id));
            s[1].append_value(self.slug_or_hex(&job.asset_id));
            s[2].append_value(&spec.kind);
            s[3].append_value(state);
            submitted.append_value(job.submitted_at);
            finished.append_option((job.finished_at != 0).then_some(job.finished_at));
            s[4].append_option(ref_hex(job.output_version.as_ref()));
            s[5].append_option((!job.error.is_empty()).then_some(&job.error));
            s[6].append_value(&job.submitted_by);
            s[7].append_value(&spec.code_version);
            seed.append_value(spec.seed);
        }
        let mut cols: Vec<ArrayRef> = s
            .iter_mut()
            .map(|b| Arc::new(b.finish()) as ArrayRef)
            .collect();
        let tail = cols.split_off(4);
        let mut columns = cols;
        columns.push(Arc::new(submitted.finish()));
        columns.push(Arc::new(finished.finish()));
        columns.extend(tail);
        columns.push(Arc::new(seed.finish()));
        finish("jobs", tables::jobs(), columns)
    }

    fn audit_batch(&self) -> Result<RecordBatch> {
        let mut seq = UInt64Builder::new();
        let mut at = ts();
        let mut s: Vec<StringBuilder> = (0..7).map(|_| StringBuilder::new()).collect();
        for kv in self.trees.audit.iter() {
            let bytes = kv?.1;
            let e: AuditEntry = decode_record(&bytes)?;
            seq.append_value(e.seq);
            at.append_value(e.recorded_at);
            s[0].append_value(&e.actor);
            s[1].append_value(&e.action);
            s[2].append_value(&e.subject);
            s[3].append_value(&e.detail);
            s[4].append_value(hex::encode(&e.prev_hash));
            s[5].append_value(ObjectId::of(&bytes).to_hex());
            s[6].append_option(e.signature.as_ref().map(|sig| sig.party.clone()));
        }
        let mut columns: Vec<ArrayRef> = vec![Arc::new(seq.finish()), Arc::new(at.finish())];
        columns.extend(s.iter_mut().map(|b| Arc::new(b.finish()) as ArrayRef));
        finish("audit", tables::audit(), columns)
    }

    /// The table `name` (one of `twinvault_schema::arrow::TABLES`) as one batch.
    pub fn table(&self, name: &str) -> Result<RecordBatch> {
        match name {
            "versions" => self.versions_batch(),
            "epochs" => self.epochs_batch(),
            "defects" => self.defects_batch(),
            "measurements" => self.measurements_batch(),
            "jobs" => self.jobs_batch(),
            "audit" => self.audit_batch(),
            _ => Err(StoreError::invalid(
                "table",
                format!("{name:?} is not an exported table"),
            )),
        }
    }

    /// Writes every history table to `dir/<table>.parquet`.
    pub fn export_parquet(&self, dir: &Path) -> Result<Vec<ExportedTable>> {
        std::fs::create_dir_all(dir).map_err(|e| StoreError::io(dir, e))?;
        let mut out = Vec::new();
        for name in tables::TABLES {
            let batch = self.table(name)?;
            let path = dir.join(format!("{name}.parquet"));
            write_parquet(&path, &batch).map_err(|reason| StoreError::Export {
                table: name.to_string(),
                reason: format!("{}: {reason}", path.display()),
            })?;
            out.push(ExportedTable {
                table: name.to_string(),
                path,
                rows: batch.num_rows(),
            });
        }
        Ok(out)
    }
}

fn write_parquet(path: &Path, batch: &RecordBatch) -> std::result::Result<(), String> {
    let tmp = path.with_extension("parquet.tmp");
    let file = File::create(&tmp).map_err(|e| e.to_string())?;
    let props = WriterProperties::builder()
        .set_compression(Compression::ZSTD(ZstdLevel::default()))
        .build();
    let mut writer =
        ArrowWriter::try_new(file, batch.schema(), Some(props)).map_err(|e| e.to_string())?;
    writer.write(batch).map_err(|e| e.to_string())?;
    writer.close().map_err(|e| e.to_string())?;
    std::fs::rename(&tmp, path).map_err(|e| e.to_string())
}
