//! The object graph: which objects a record refers to, by type. fsck walks it to
//! find dangling references and GC walks it to mark what is reachable.

use std::collections::BTreeSet;

use twinvault_schema::record::{
    ChangeMask, DefectSet, Epoch, FieldTree, Image, MeshTree, TwinVersion,
};
use twinvault_schema::{ObjectId, StoredRecord};

use crate::bricks::brick_ids;
use crate::tiles::tile_ids;
use crate::{Result, Store, StoreError};

/// What a node of the graph is, known from the reference that leads to it.
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord)]
pub(crate) enum Node {
    Version,
    Epoch,
    Image,
    FieldTree,
    MeshTree,
    DefectSet,
    ChangeMask,
    Concession,
    /// Bytes without references: bricks, tiles, image files, mask PNGs.
    Leaf(&'static str),
}

impl Node {
    pub(crate) fn name(self) -> &'static str {
        match self {
            Node::Version => "version",
            Node::Epoch => "epoch",
            Node::Image => "image record",
            Node::FieldTree => "field tree",
            Node::MeshTree => "mesh tree",
            Node::DefectSet => "defect set",
            Node::ChangeMask => "change mask",
            Node::Concession => "concession",
            Node::Leaf(name) => name,
        }
    }
}

fn push(
    out: &mut Vec<(Node, ObjectId)>,
    node: Node,
    r: Option<&twinvault_schema::record::ObjectRef>,
) -> Result<()> {
    if let Some(id) = ObjectId::from_ref(r)? {
        out.push((node, id));
    }
    Ok(())
}

impl Store {
    fn record<R: StoredRecord>(&self, id: &ObjectId) -> Result<R> {
        self.objects().get_record(id)
    }

    /// The references out of object `id`, which is a `node`.
    pub(crate) fn references(&self, node: Node, id: &ObjectId) -> Result<Vec<(Node, ObjectId)>> {
        let mut out = Vec::new();
        match node {
            Node::Version => {
                let v: TwinVersion = self.load_version(id)?;
                for p in &v.parents {
                    push(&mut out, Node::Version, Some(p))?;
                }
                push(&mut out, Node::Epoch, v.epoch.as_ref())?;
                push(&mut out, Node::FieldTree, v.field.as_ref())?;
                push(&mut out, Node::MeshTree, v.mesh.as_ref())?;
                push(&mut out, Node::DefectSet, v.defects.as_ref())?;
                push(&mut out, Node::Leaf("point set"), v.points.as_ref())?;
                for m in &v.change_masks {
                    push(&mut out, Node::ChangeMask, Some(m))?;
                }
                for r in &v.registrations {
                    push(&mut out, Node::Image, r.image.as_ref())?;
                }
            }
            Node::Epoch => {
                let e: Epoch = self.record(id)?;
                for i in &e.images {
                    push(&mut out, Node::Image, Some(i))?;
                }
            }
            Node::Image => {
                let i: Image = self.record(id)?;
                push(&mut out, Node::Leaf("image file"), i.blob.as_ref())?;
            }
            Node::FieldTree => {
                let t: FieldTree = self.record(id)?;
                let unique: BTreeSet<ObjectId> = brick_ids(&t)?.into_iter().collect();
                out.extend(unique.into_iter().map(|b| (Node::Leaf("brick"), b)));
            }
            Node::MeshTree => {
                let t: MeshTree = self.record(id)?;
                out.extend(
                    tile_ids(&t)?
                        .into_iter()
                        .map(|t| (Node::Leaf("mesh tile"), t)),
                );
            }
            Node::DefectSet => {
                let s: DefectSet = self.record(id)?;
                for d in &s.defects {
                    push(&mut out, Node::Leaf("defect mask"), d.mask.as_ref())?;
                }
            }
            Node::ChangeMask => {
                let m: ChangeMask = self.record(id)?;
                push(&mut out, Node::Leaf("mask image"), m.png.as_ref())?;
            }
            Node::Concession | Node::Leaf(_) => {}
        }
        Ok(out)
    }

    /// Walks from `roots`, calling `missing` for each reference whose object is
    /// absent or unreadable; returns every object reached.
    pub(crate) fn walk(
        &self,
        roots: impl IntoIterator<Item = (Node, ObjectId)>,
        mut missing: impl FnMut(Node, ObjectId, String),
    ) -> Result<BTreeSet<ObjectId>> {
        let mut seen = BTreeSet::new();
        let mut stack: Vec<(Node, ObjectId)> = roots.into_iter().collect();
        while let Some((node, id)) = stack.pop() {
            if !seen.insert(id) {
                continue;
            }
            if let Node::Leaf(_) = node {
                if !self.objects().contains(&id)? {
                    missing(node, id, "absent".into());
                }
                continue;
            }
            match self.references(node, &id) {
                Ok(children) => {
                    stack.extend(children.into_iter().filter(|(_, c)| !seen.contains(c)))
                }
                Err(StoreError::MissingObject(_)) => missing(node, id, "absent".into()),
                Err(e) => missing(node, id, e.to_string()),
            }
        }
        Ok(seen)
    }
}
