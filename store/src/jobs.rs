//! Job records: what was asked to run on an asset, by whom, and how it ended.
//! Keys are the asset id then a time-ordered suffix, so an asset's jobs list in
//! submission order with one prefix scan; every state change enters the audit
//! chain in the same transaction.

use std::sync::atomic::{AtomicBool, Ordering};

use rand::RngCore;
use sled::Transactional;
use twinvault_schema::record::{Job, JobSpec, JobState};
use twinvault_schema::{ObjectId, decode_record, encode_record};

use crate::audit::{AuditNote, append_audit};
use crate::graph::Node;
use crate::keys::{ASSET_ID_LEN, AssetId, concat, time_key};
use crate::store::now;
use crate::{Result, Store, StoreError};

/// Asset id, submission time, 4 random bytes (two jobs in one microsecond).
pub const JOB_ID_LEN: usize = ASSET_ID_LEN + 8 + 4;

/// Whether a job in `state` has ended for good.
pub fn job_is_final(state: JobState) -> bool {
    matches!(
        state,
        JobState::Succeeded | JobState::Failed | JobState::Cancelled
    )
}

/// What [`Store::verify_asset`] found.
#[derive(Debug, Default, Clone, PartialEq, Eq, serde::Serialize)]
pub struct AssetCheck {
    pub versions: u64,
    pub objects_verified: u64,
    pub problems: Vec<String>,
}

impl Store {
    /// Records a queued job of `spec` on asset `slug`, submitted by `actor`.
    pub fn submit_job(&self, slug: &str, spec: JobSpec, actor: &str) -> Result<Job> {
        let asset = self.asset_key(slug)?;
        let submitted_at = now();
        let micros = chrono::Utc::now().timestamp_micros();
        let mut salt = [0u8; 4];
        rand::thread_rng().fill_bytes(&mut salt);
        let id = concat(&[&asset, &time_key(micros), &salt]);
        let job = Job {
            id: id.clone(),
            asset_id: asset.to_vec(),
            state: JobState::Queued as i32,
            submitted_at,
            submitted_by: actor.to_string(),
            spec: Some(spec),
            ..Default::default()
        };
        let detail = job
            .spec
            .as_ref()
            .map_or("", |s| s.kind.as_str())
            .to_string();
        self.put_job(
            &job,
            AuditNote::new(actor, "job.submit", &hex::encode(&id), &detail),
        )?;
        Ok(job)
    }

    /// Moves job `id` to `state` (with its output version or error); refused once
    /// the job has ended, so a cancel racing a finish cannot rewrite history.
    pub fn set_job_state(
        &self,
        id: &[u8],
        state: JobState,
        output: Option<ObjectId>,
        error: &str,
        actor: &str,
    ) -> Result<Job> {
        let mut job = self.job(id)?;
        let was = job.state();
        if job_is_final(was) {
            return Err(StoreError::JobEnded {
                job: hex::encode(id),
                state: format!("{was:?}").to_lowercase(),
            });
        }
        job.state = state as i32;
        if job_is_final(state) {
            job.finished_at = now();
        }
        job.output_version = output.map(|o| o.to_ref());
        job.error = error.to_string();
        let action = format!("job.{}", format!("{state:?}").to_lowercase());
        self.put_job(
            &job,
            AuditNote::new(actor, &action, &hex::encode(id), error),
        )?;
        Ok(job)
    }

    fn put_job(&self, job: &Job, note: AuditNote) -> Result<()> {
        let bytes = encode_record(job);
        let t = &self.trees;
        [t.jobs.clone(), t.meta.clone(), t.audit.clone()].transaction(|tx| {
            tx[0].insert(job.id.as_slice(), bytes.as_slice())?;
            append_audit(&tx[1], &tx[2], note.clone())?;
            Ok(())
        })?;
        self.flush()
    }

    /// Job `id`.
    pub fn job(&self, id: &[u8]) -> Result<Job> {
        let unknown = || StoreError::UnknownJob(hex::encode(id));
        if id.len() != JOB_ID_LEN {
            return Err(unknown());
        }
        let bytes = self.trees.jobs.get(id)?.ok_or_else(unknown)?;
        Ok(decode_record(&bytes)?)
    }

    /// The slug of the asset job `id` belongs to (its id's prefix).
    pub fn job_asset(&self, id: &[u8]) -> Result<String> {
        let asset: AssetId = id
            .get(..ASSET_ID_LEN)
            .and_then(|p| p.try_into().ok())
            .ok_or_else(|| StoreError::UnknownJob(hex::encode(id)))?;
        self.slug_of(&asset)
            .map_err(|_| StoreError::UnknownJob(hex::encode(id)))
    }

    /// Up to `limit` jobs of `slug` in submission order, after job `after`.
    pub fn jobs(&self, slug: &str, after: Option<&[u8]>, limit: usize) -> Result<Vec<Job>> {
        let asset = self.asset_key(slug)?;
        let mut start = asset.to_vec();
        if let Some(after) = after {
            // The smallest key above `after`.
            start = concat(&[after, &[0]]);
        }
        self.trees
            .jobs
            .range(start..)
            .take_while(|kv| kv.as_ref().map_or(true, |(k, _)| k.starts_with(&asset)))
            .take(limit)
            .map(|kv| Ok(decode_record(&kv?.1)?))
            .collect()
    }

    /// Marks every job a previous process left queued or running as failed: no
    /// one is running it any more. Returns how many.
    pub fn abandon_unfinished_jobs(&self, actor: &str) -> Result<usize> {
        let mut open = Vec::new();
        for kv in self.trees.jobs.iter() {
            let job: Job = decode_record(&kv?.1)?;
            if !job_is_final(job.state()) {
                open.push(job.id);
            }
        }
        for id in &open {
            self.set_job_state(id, JobState::Failed, None, "the server stopped", actor)?;
        }
        Ok(open.len())
    }

    /// Re-reads every object of every version of `slug` (hash-checked on read):
    /// an fsck of one asset. `None` when `cancel` was set before it finished.
    pub fn verify_asset(&self, slug: &str, cancel: &AtomicBool) -> Result<Option<AssetCheck>> {
        let versions = self.version_ids(slug)?;
        let mut check = AssetCheck {
            versions: versions.len() as u64,
            ..Default::default()
        };
        let roots = versions.into_iter().map(|v| (Node::Version, v));
        let mut problems = Vec::new();
        let reached = self.walk(roots, |node, id, why| {
            problems.push(format!("{} {id}: {why}", node.name()));
        })?;
        for id in reached {
            if cancel.load(Ordering::Relaxed) {
                return Ok(None);
            }
            match self.objects().get(&id) {
                Ok(_) => check.objects_verified += 1,
                Err(StoreError::MissingObject(_)) => {}
                Err(e) => problems.push(e.to_string()),
            }
        }
        check.problems = problems;
        Ok(Some(check))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use twinvault_schema::record::AssetKind;

    fn spec() -> JobSpec {
        JobSpec {
            kind: "verify".into(),
            ..Default::default()
        }
    }

    #[test]
    fn jobs_list_per_asset_end_once_and_enter_the_audit_chain() {
        let dir = tempfile::tempdir().unwrap();
        let store = Store::init(dir.path()).unwrap();
        for slug in ["a", "b"] {
            store
                .create_asset(slug, AssetKind::Bridge, slug, "t")
                .unwrap();
        }
        let ids: Vec<Vec<u8>> = (0..3)
            .map(|_| store.submit_job("a", spec(), "alice").unwrap().id)
            .collect();
        let other = store.submit_job("b", spec(), "bob").unwrap();
        assert_eq!(store.job_asset(&ids[0]).unwrap(), "a");
        let page = store.jobs("a", None, 2).unwrap();
        let rest = store.jobs("a", Some(&page[1].id), 10).unwrap();
        let listed: Vec<&Vec<u8>> = page.iter().chain(&rest).map(|j| &j.id).collect();
        assert_eq!(listed, ids.iter().collect::<Vec<_>>());

        let done = store
            .set_job_state(&ids[0], JobState::Succeeded, None, "", "alice")
            .unwrap();
        assert!(done.finished_at > 0);
        let again = store.set_job_state(&ids[0], JobState::Cancelled, None, "", "alice");
        assert!(
            matches!(again, Err(StoreError::JobEnded { .. })),
            "{again:?}"
        );
        assert!(matches!(
            store.job(&[0; JOB_ID_LEN]),
            Err(StoreError::UnknownJob(_))
        ));
        assert!(matches!(
            store.job(b"short"),
            Err(StoreError::UnknownJob(_))
        ));

        // Two of a and b's one were left open.
        assert_eq!(store.abandon_unfinished_jobs("server").unwrap(), 3);
        assert_eq!(store.job(&other.id).unwrap().state(), JobState::Failed);
        let audit = store.audit_entries(0, 100).unwrap();
        let count = |action: &str| audit.iter().filter(|(e, _)| e.action == action).count();
        assert_eq!((count("job.submit"), count("job.failed")), (4, 3));
        assert_eq!(store.verify_audit_chain().unwrap(), audit.len() as u64);

        let never = AtomicBool::new(false);
        let check = store.verify_asset("a", &never).unwrap().unwrap();
        assert_eq!((check.versions, check.problems.len()), (0, 0));
    }
}
