//! GC against an independent model of reachability: random commits on `main` and a
//! side branch, tags, named versions that move, a side branch deleted, orphan
//! objects; then GC with no grace and no retention keeps exactly what the refs
//! reach and collects everything else.

use std::collections::{BTreeMap, BTreeSet};
use std::time::Duration;

use proptest::prelude::*;
use twinvault_schema::record::{AssetKind, FieldConfig, TwinVersion};
use twinvault_schema::{Grid, ObjectId};
use twinvault_store::{GcPolicy, NewVersion, RefEntry, RefKind, Store, StoreError, bricks};

const SLUG: &str = "tunnel-3";
const DIMS: [usize; 3] = [16, 16, 16];
const NAMES: [&str; 3] = ["accepted", "baseline", "handback"];

#[derive(Debug, Clone)]
enum Op {
    /// Commit on `main` with these voxels set.
    Main(Vec<(usize, f32)>),
    /// Commit on `scratch`, forking it from `main`'s head when it does not exist.
    Scratch(Vec<(usize, f32)>),
    /// Tag `main`'s head with a fresh name.
    Tag,
    /// Set (or move, when already set) the named version `NAMES[slot]` to the
    /// committed version picked by `pick`.
    Name {
        slot: usize,
        pick: usize,
    },
    DeleteScratch,
    Orphan(Vec<u8>),
}

fn op() -> impl Strategy<Value = Op> {
    let voxels = || prop::collection::vec((0..DIMS.iter().product::<usize>(), -2i8..3), 0..4);
    let voxels =
        move || voxels().prop_map(|v| v.into_iter().map(|(i, x)| (i, f32::from(x))).collect());
    prop_oneof![
        4 => voxels().prop_map(Op::Main),
        3 => voxels().prop_map(Op::Scratch),
        1 => Just(Op::Tag),
        2 => (0..NAMES.len(), any::<usize>()).prop_map(|(slot, pick)| Op::Name { slot, pick }),
        1 => Just(Op::DeleteScratch),
        2 => prop::collection::vec(any::<u8>(), 1..48).prop_map(Op::Orphan),
    ]
}

/// What the test believes the store holds.
#[derive(Default)]
struct Model {
    /// Every committed version: (first parent, field tree, grid).
    versions: BTreeMap<ObjectId, (Option<ObjectId>, ObjectId, Grid)>,
    order: Vec<ObjectId>,
    main: Option<ObjectId>,
    scratch: Option<ObjectId>,
    tags: BTreeMap<String, ObjectId>,
    names: BTreeMap<String, ObjectId>,
    orphans: BTreeSet<ObjectId>,
    clock: i64,
}

impl Model {
    fn grid_of(&self, head: Option<ObjectId>) -> Grid {
        head.map_or_else(
            || Grid::zeros(DIMS, 1, [0.0; 3], 0.25),
            |v| self.versions[&v].2.clone(),
        )
    }

    fn commit(
        &mut self,
        store: &Store,
        branch: &str,
        parent: Option<ObjectId>,
        voxels: &[(usize, f32)],
    ) -> ObjectId {
        let mut grid = self.grid_of(parent);
        for &(i, x) in voxels {
            grid.data[i] = x;
        }
        let (field, _) =
            bricks::write_grid(store.objects(), &grid, 8, FieldConfig::default()).unwrap();
        self.clock += 1;
        let version = TwinVersion {
            parents: parent.iter().map(ObjectId::to_ref).collect(),
            field: Some(field.to_ref()),
            valid_time: 1_800_000_000 + self.clock,
            message: format!("{branch} {}", self.clock),
            ..Default::default()
        };
        let c = store
            .commit(NewVersion {
                asset: SLUG,
                version,
                branch: Some(branch),
                defects: None,
                actor: "model",
            })
            .unwrap();
        assert!(c.created);
        self.versions.insert(c.id, (parent, field, grid));
        self.order.push(c.id);
        c.id
    }

    fn apply(&mut self, store: &Store, op: &Op) {
        match op {
            Op::Main(voxels) => self.main = Some(self.commit(store, "main", self.main, voxels)),
            Op::Scratch(voxels) => {
                let parent = self.scratch.or(self.main);
                self.scratch = Some(self.commit(store, "scratch", parent, voxels));
            }
            Op::Tag => {
                let Some(head) = self.main else { return };
                let name = format!("t{}", self.tags.len());
                assert_eq!(
                    store
                        .set_ref(SLUG, RefKind::Tag, &name, "main", "model")
                        .unwrap(),
                    head
                );
                self.tags.insert(name, head);
            }
            Op::Name { slot, pick } => {
                if self.order.is_empty() {
                    return;
                }
                let target = self.order[pick % self.order.len()];
                let name = NAMES[*slot];
                store
                    .set_ref(SLUG, RefKind::Name, name, &target.to_hex(), "model")
                    .unwrap();
                self.names.insert(name.to_string(), target);
            }
            Op::DeleteScratch => match self.scratch.take() {
                Some(_) => store
                    .delete_ref(SLUG, RefKind::Branch, "scratch", "model")
                    .unwrap(),
                None => {
                    let err = store
                        .delete_ref(SLUG, RefKind::Branch, "scratch", "model")
                        .unwrap_err();
                    assert!(matches!(err, StoreError::UnknownRev { .. }), "{err}");
                }
            },
            Op::Orphan(bytes) => {
                self.orphans.insert(store.objects().put(bytes).unwrap());
            }
        }
    }

    fn refs(&self) -> Vec<RefEntry> {
        let entry = |kind, name: &str, id: &ObjectId| RefEntry {
            kind,
            name: name.to_string(),
            target: id.to_hex(),
        };
        // Sorted as the index keys sort: branches, names, tags, each by name.
        let mut out: Vec<RefEntry> = [("main", self.main), ("scratch", self.scratch)]
            .into_iter()
            .filter_map(|(name, id)| id.map(|id| entry(RefKind::Branch, name, &id)))
            .collect();
        out.extend(self.names.iter().map(|(n, id)| entry(RefKind::Name, n, id)));
        out.extend(self.tags.iter().map(|(n, id)| entry(RefKind::Tag, n, id)));
        out
    }

    /// The versions the refs reach, with every ancestor.
    fn reachable(&self) -> BTreeSet<ObjectId> {
        let mut stack: Vec<ObjectId> = self
            .refs()
            .iter()
            .map(|r| r.target.parse().unwrap())
            .collect();
        let mut seen = BTreeSet::new();
        while let Some(id) = stack.pop() {
            if seen.insert(id) {
                stack.extend(self.versions[&id].0);
            }
        }
        seen
    }

    /// The backend objects of the reachable versions: field trees and bricks (the
    /// version records themselves live in the index).
    fn reachable_objects(&self, store: &Store) -> BTreeSet<ObjectId> {
        let mut out = BTreeSet::new();
        for id in self.reachable() {
            let field = self.versions[&id].1;
            let tree = store.objects().get_record(&field).unwrap();
            out.insert(field);
            out.extend(bricks::brick_ids(&tree).unwrap());
        }
        out
    }
}

fn listed(store: &Store) -> BTreeSet<ObjectId> {
    store
        .objects()
        .backend()
        .list()
        .unwrap()
        .into_iter()
        .collect()
}

fn hexes<'a>(ids: impl IntoIterator<Item = &'a ObjectId>) -> Vec<String> {
    ids.into_iter().map(ObjectId::to_hex).collect()
}

fn check_gc(ops: &[Op]) {
    let dir = tempfile::tempdir().unwrap();
    let store = Store::init(dir.path()).unwrap();
    store
        .create_asset(SLUG, AssetKind::Tunnel, "Tunnel 3", "model")
        .unwrap();
    let mut model = Model::default();
    for op in ops {
        model.apply(&store, op);
    }
    assert_eq!(store.refs(SLUG).unwrap(), model.refs());

    let policy = |dry_run| GcPolicy {
        grace: Duration::ZERO,
        keep_unreferenced_versions: Duration::ZERO,
        dry_run,
    };
    let before = listed(&store);
    let versions_before: BTreeSet<ObjectId> =
        store.version_ids(SLUG).unwrap().into_iter().collect();
    let dry = store.gc(policy(true), "test").unwrap();
    assert_eq!(listed(&store), before, "a dry run deletes nothing");
    assert_eq!(
        store
            .version_ids(SLUG)
            .unwrap()
            .into_iter()
            .collect::<BTreeSet<_>>(),
        versions_before
    );

    let keep = model.reachable_objects(&store);
    let reachable = model.reachable();
    let unreachable: BTreeSet<ObjectId> = model
        .versions
        .keys()
        .filter(|v| !reachable.contains(v))
        .copied()
        .collect();
    assert_eq!(dry.versions_dropped, hexes(&unreachable));
    assert_eq!(dry.freed, hexes(before.difference(&keep)));

    let report = store.gc(policy(false), "test").unwrap();
    assert_eq!(report.freed, dry.freed);
    assert_eq!(report.versions_dropped, dry.versions_dropped);
    assert_eq!(listed(&store), keep, "exactly the reachable objects remain");
    let versions_after: BTreeSet<ObjectId> = store.version_ids(SLUG).unwrap().into_iter().collect();
    assert_eq!(
        versions_after, reachable,
        "exactly the reachable versions remain"
    );
    assert!(
        model
            .orphans
            .iter()
            .all(|o| !store.objects().contains(o).unwrap())
    );
    let left: BTreeSet<ObjectId> = store.version_ids(SLUG).unwrap().into_iter().collect();
    assert_eq!(left, reachable);
    for id in &reachable {
        let version = store.version(id).unwrap();
        let field = ObjectId::from_ref(version.field.as_ref()).unwrap().unwrap();
        let (_, tree, grid) = &model.versions[id];
        assert_eq!(field, *tree);
        assert_eq!(&bricks::read_grid(store.objects(), &field).unwrap(), grid);
    }
    for r in model.refs() {
        let name = format!("{}/{}", r.kind.prefix(), r.name);
        assert_eq!(store.resolve(SLUG, &name).unwrap().to_hex(), r.target);
    }
    let fsck = store.fsck().unwrap();
    assert!(fsck.is_clean(), "{:?}", fsck.problems);
    assert_eq!(fsck.objects_checked as usize, keep.len());
    assert_eq!(store.refs(SLUG).unwrap(), model.refs(), "GC moves no ref");
    let latest = store.as_of(SLUG, i64::MAX / 2).unwrap().map(|(id, _)| id);
    assert_eq!(latest, model.main, "main's timeline survives GC");
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 24, ..ProptestConfig::default() })]

    #[test]
    fn gc_keeps_exactly_what_refs_reach(ops in prop::collection::vec(op(), 1..20)) {
        check_gc(&ops);
    }
}

#[test]
fn gc_collects_a_deleted_branch_but_not_its_named_version() {
    use Op::*;
    let ops = [
        Main(vec![(0, 1.0)]),
        Scratch(vec![(9, 2.0)]),
        Scratch(vec![(4095, 3.0)]),
    ];
    let mut ops = ops.to_vec();
    // Name the first scratch version, then drop the branch and add another orphan.
    ops.extend([
        Name { slot: 0, pick: 1 },
        DeleteScratch,
        Orphan(vec![1, 2, 3]),
        Main(vec![]),
    ]);
    check_gc(&ops);
}

#[test]
fn default_policy_keeps_a_fresh_orphan() {
    let dir = tempfile::tempdir().unwrap();
    let store = Store::init(dir.path()).unwrap();
    store
        .create_asset(SLUG, AssetKind::Tunnel, "Tunnel 3", "model")
        .unwrap();
    let mut model = Model::default();
    model.apply(&store, &Op::Main(vec![(5, 1.0)]));
    let orphan = store
        .objects()
        .put(b"written by a commit still in flight")
        .unwrap();
    let before = listed(&store);
    let report = store.gc(GcPolicy::default(), "test").unwrap();
    assert!(report.freed.is_empty(), "{:?}", report.freed);
    assert!(store.objects().contains(&orphan).unwrap());
    assert_eq!(listed(&store), before);
    assert!(store.fsck().unwrap().is_clean());
}

#[test]
fn main_cannot_be_deleted_so_as_of_never_dangles() {
    let dir = tempfile::tempdir().unwrap();
    let store = Store::init(dir.path()).unwrap();
    store
        .create_asset(SLUG, AssetKind::Tunnel, "Tunnel 3", "model")
        .unwrap();
    let mut model = Model::default();
    model.apply(&store, &Op::Main(vec![(5, 1.0)]));
    model.apply(&store, &Op::Main(vec![(6, 1.0)]));
    let v2 = model.order[1];
    let err = store
        .delete_ref(SLUG, RefKind::Branch, "main", "model")
        .unwrap_err();
    assert!(err.to_string().contains("main"), "{err}");
    let policy = GcPolicy {
        grace: Duration::ZERO,
        keep_unreferenced_versions: Duration::ZERO,
        dry_run: false,
    };
    let report = store.gc(policy, "test").unwrap();
    assert!(report.versions_dropped.is_empty());
    let late = store.as_of(SLUG, i64::MAX / 2).unwrap().map(|(id, _)| id);
    assert_eq!(late, Some(v2));
    assert!(store.fsck().unwrap().is_clean());
}
