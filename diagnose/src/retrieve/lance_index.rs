//! The knowledge base stored in LanceDB: one table `knowledge` in the store's
//! LanceDB folder (`<store>/lance/knowledge.lance`, beside the sled index and the
//! object folder), one row per document with its metadata and MiniLM vector.
//! Writes are one Lance commit each, so a refused or failed write leaves the
//! previous version. Search is cosine top-k, exact (flat) or through an IVF_FLAT
//! index once the table is large enough to need one: IVF_PQ was measured first
//! and its 24-byte codes could not tell the near-duplicate blends of the 10 000-row
//! bench apart (recall@5 0.84 at refine factor 10, 0.93 at 20).

use std::path::{Path, PathBuf};

use arrow_array::{RecordBatch, RecordBatchIterator};
use futures::TryStreamExt;
use lancedb::index::Index;
use lancedb::index::vector::IvfFlatIndexBuilder;
use lancedb::query::{ExecutableQuery, QueryBase, Select};
use lancedb::{DistanceType, Table};
use twinvault_schema::record::KnowledgeDoc;

use super::Hit;
use super::lance_rows::{VECTOR, check_vector, from_batch, hits, knowledge_schema, to_batch};
use super::lance_runtime::{lance_error, run};
use crate::Result;

/// The store's subfolder LanceDB owns.
pub const LANCE_DIR: &str = "lance";
/// The knowledge table's name (its folder is `knowledge.lance`).
pub const KNOWLEDGE_TABLE: &str = "knowledge";

/// The LanceDB folder of the store rooted at `store_root`.
pub fn lance_dir(store_root: &Path) -> PathBuf {
    store_root.join(LANCE_DIR)
}

/// How a search reads the table.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum SearchMode {
    /// Every vector compared (flat scan): the exact top-k.
    Exact,
    /// Through the ANN index when there is one: the `nprobes` IVF partitions
    /// nearest the query are scanned exactly.
    Ann { nprobes: usize },
}

/// Rows LanceDB's k-means samples per IVF partition: it trains no more partitions
/// than rows / this.
const ROWS_PER_PARTITION_SAMPLE: usize = 256;

/// The IVF_FLAT index's shape.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize)]
pub struct AnnParams {
    /// IVF partitions (k-means centroids).
    pub partitions: u32,
}

impl AnnParams {
    /// The usual shape for `rows` vectors: √rows partitions, at most as many as
    /// LanceDB trains from its sample (39 for 10 000 rows).
    pub fn for_rows(rows: usize) -> Self {
        let sqrt = (rows as f64).sqrt().round() as usize;
        AnnParams {
            partitions: sqrt.min(rows / ROWS_PER_PARTITION_SAMPLE).max(1) as u32,
        }
    }
}

/// The knowledge table of one LanceDB folder.
#[derive(Clone, Debug)]
pub struct KnowledgeTable {
    table: Table,
    dir: PathBuf,
}

fn uri(dir: &Path) -> Result<String> {
    dir.to_str()
        .map(str::to_string)
        .ok_or_else(|| lance_error(format!("{}: the path is not UTF-8", dir.display())))
}

impl KnowledgeTable {
    /// The table in `dir`, `None` when the folder holds none yet.
    pub fn open(dir: &Path) -> Result<Option<Self>> {
        let at = uri(dir)?;
        let table = run(async move {
            let db = lancedb::connect(&at).execute().await.map_err(lance_error)?;
            match db.open_table(KNOWLEDGE_TABLE).execute().await {
                Ok(t) => Ok(Some(t)),
                Err(lancedb::Error::TableNotFound { .. }) => Ok(None),
                Err(e) => Err(lance_error(e)),
            }
        })?;
        let Some(table) = table else { return Ok(None) };
        let opened = KnowledgeTable {
            table,
            dir: dir.to_path_buf(),
        };
        opened.check_schema()?;
        Ok(Some(opened))
    }

    /// The table in `dir`, created empty (folder included) when missing.
    pub fn open_or_create(dir: &Path) -> Result<Self> {
        if let Some(t) = Self::open(dir)? {
            return Ok(t);
        }
        let at = uri(dir)?;
        let table = run(async move {
            let db = lancedb::connect(&at).execute().await.map_err(lance_error)?;
            let created = db.create_empty_table(KNOWLEDGE_TABLE, knowledge_schema());
            created.execute().await.map_err(lance_error)
        })?;
        Ok(KnowledgeTable {
            table,
            dir: dir.to_path_buf(),
        })
    }

    /// A table written by another build must hold the vectors this one embeds.
    fn check_schema(&self) -> Result<()> {
        let table = self.table.clone();
        let schema = run(async move { table.schema().await.map_err(lance_error) })?;
        let want = knowledge_schema();
        for field in want.fields() {
            let found = schema.field_with_name(field.name()).ok();
            if found.is_none_or(|f| f.data_type() != field.data_type()) {
                return Err(lance_error(format!(
                    "{}: column {:?} is {:?}, this build needs {:?}; rebuild it with \
                     `twinvault ingest kb`",
                    self.dir.display(),
                    field.name(),
                    found.map(|f| f.data_type().clone()),
                    field.data_type()
                )));
            }
        }
        Ok(())
    }

    /// The LanceDB folder the table lives in.
    pub fn dir(&self) -> &Path {
        &self.dir
    }

    /// Inserts `docs` with their `vectors`, replacing rows of the same id, in one
    /// commit; `input` names the source in errors. Bad vectors refuse the whole write.
    pub fn upsert(&self, input: &str, docs: &[KnowledgeDoc], vectors: &[Vec<f32>]) -> Result<u64> {
        let batch = to_batch(input, docs, vectors)?;
        if batch.num_rows() == 0 {
            return self.version();
        }
        let table = self.table.clone();
        run(async move {
            let reader = RecordBatchIterator::new([Ok(batch)], knowledge_schema());
            let mut merge = table.merge_insert(&["id"]);
            merge
                .when_matched_update_all(None)
                .when_not_matched_insert_all();
            let done = merge.execute(Box::new(reader)).await.map_err(lance_error)?;
            Ok(done.version)
        })
    }

    /// The table's current version (one per commit).
    pub fn version(&self) -> Result<u64> {
        let table = self.table.clone();
        run(async move { table.version().await.map_err(lance_error) })
    }

    /// Rows in the table.
    pub fn len(&self) -> Result<usize> {
        let table = self.table.clone();
        run(async move { table.count_rows(None).await.map_err(lance_error) })
    }

    pub fn is_empty(&self) -> Result<bool> {
        Ok(self.len()? == 0)
    }

    /// Every document with its vector, sorted by id.
    pub fn documents(&self) -> Result<Vec<(KnowledgeDoc, Vec<f32>)>> {
        let table = self.table.clone();
        let batches: Vec<RecordBatch> = run(async move {
            let stream = table.query().execute().await.map_err(lance_error)?;
            stream.try_collect().await.map_err(lance_error)
        })?;
        let mut rows = Vec::new();
        for batch in &batches {
            rows.extend(from_batch(batch)?);
        }
        rows.sort_by(|a, b| a.0.id.cmp(&b.0.id));
        Ok(rows)
    }

    /// Builds (or rebuilds) the cosine IVF_FLAT index over the vectors.
    pub fn build_ann_index(&self, params: AnnParams) -> Result<()> {
        let table = self.table.clone();
        run(async move {
            let ivf_flat = IvfFlatIndexBuilder::default()
                .distance_type(DistanceType::Cosine)
                .num_partitions(params.partitions);
            let build = table.create_index(&[VECTOR], Index::IvfFlat(ivf_flat));
            build.replace(true).execute().await.map_err(lance_error)
        })
    }

    /// Whether the vector column has an ANN index.
    pub fn has_ann_index(&self) -> Result<bool> {
        let table = self.table.clone();
        let indices = run(async move { table.list_indices().await.map_err(lance_error) })?;
        Ok(indices
            .iter()
            .any(|i| i.columns.iter().any(|c| c == VECTOR)))
    }

    /// The `k` rows nearest `vector` by cosine (of `kind` only when given), best
    /// first, scored by cosine similarity; ties broken by id.
    pub fn search(
        &self,
        vector: &[f32],
        k: usize,
        kind: Option<&str>,
        mode: SearchMode,
    ) -> Result<Vec<Hit>> {
        check_vector("query", "query", vector)?;
        if k == 0 {
            return Ok(Vec::new());
        }
        let (table, vector) = (self.table.clone(), vector.to_vec());
        // Kinds are plain words; quotes are doubled so no value can end the literal.
        let filter = kind.map(|k| format!("kind = '{}'", k.replace('\'', "''")));
        let batches: Vec<RecordBatch> = run(async move {
            let mut query = table
                .query()
                .nearest_to(vector)
                .map_err(lance_error)?
                .distance_type(DistanceType::Cosine)
                .select(Select::columns(&["id", "_distance"]))
                .limit(k);
            if let Some(filter) = filter {
                query = query.only_if(filter);
            }
            query = match mode {
                SearchMode::Exact => query.bypass_vector_index(),
                SearchMode::Ann { nprobes } => query.nprobes(nprobes).map_err(lance_error)?,
            };
            let stream = query.execute().await.map_err(lance_error)?;
            stream.try_collect().await.map_err(lance_error)
        })?;
        let mut hits = hits(&batches)?;
        hits.sort_by(|a, b| b.score.total_cmp(&a.score).then_with(|| a.id.cmp(&b.id)));
        Ok(hits)
    }
}
