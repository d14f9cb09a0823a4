//! What `update` keeps of each image's registration, and what the exports read
//! back from it: the registered cameras of a version, and X̂ regenerated at
//! them from the parent twin (X̂ is the parent's surface seen from the refined
//! pose, so rendering it again gives what localization returned).

use twinvault_schema::ObjectId;
use twinvault_schema::camera::{Matrix4, pose_matrix, pose_record};
use twinvault_schema::record::{ChangeMask, ImageRegistration, TwinVersion};
use twinvault_store::Store;

use super::stored::read_field;
use crate::field::{PinholeCamera, RenderSettings, TrainedField};
use crate::inputs::{camera, intrinsics_of};
use crate::localize::{
    Localization, Photograph, PhotographChoice, ReferenceView, nearest_photograph,
};
use crate::reconstruct::{InputView, render_colours, render_geometry, render_view};
use crate::{ComputeError, Result};

/// The twin as localization sees it from `camera`: the parent's render, with a
/// world point where a ray gathered at least `min_opacity`.
pub fn twin_view(parent: &TrainedField, camera: &PinholeCamera, min_opacity: f32) -> ReferenceView {
    ReferenceView::from_rendered(camera, render_view(parent, camera), min_opacity)
}

/// Sample spacing of [`photographed_twin_view`]'s march, voxels: a voxel
/// apart, half the samples of the twin's own views (a median depth is
/// interpolated between samples, so X̂ does not move to a coarser lattice).
/// Synthetic bridge, 8 images an epoch at 3 / 6 / 12 months against half a
/// voxel: the same images register, pose medians 14.4 / 13.4 / 18.4 mm
/// against 16.6 / 13.9 / 22.6, recall@5cm 0.070 / 0.092 / 0.075 against
/// 0.066 / 0.088 / 0.069, in 0.47 / 0.46 / 0.46 s an image against 0.58 /
/// 0.68 / 0.63 (`bench update`, one run each).
pub(crate) const REFERENCE_STEP_VOXELS: f32 = 1.0;

/// [`twin_view`] coloured through the earlier photograph taken nearest
/// `camera` (see [`ReferenceView::through_photograph`]), its samples a voxel
/// apart; the render alone where no photograph is near enough.
pub fn photographed_twin_view(
    parent: &TrainedField,
    photographs: &[InputView],
    choice: &PhotographChoice,
    camera: &PinholeCamera,
    min_opacity: f32,
) -> ReferenceView {
    let cameras: Vec<PinholeCamera> = photographs.iter().map(|p| p.camera).collect();
    let Some(i) = nearest_photograph(&cameras, camera, choice) else {
        return twin_view(parent, camera, min_opacity);
    };
    let photo = Photograph {
        camera: &photographs[i].camera,
        image: &photographs[i].image,
    };
    let settings = RenderSettings {
        step: parent.field.voxel_size() * REFERENCE_STEP_VOXELS,
        ..parent.settings
    };
    // The photograph gives the colours: the field's are marched only where it does not reach.
    let mut rendered = render_geometry(parent, camera, &settings);
    let unreached = photo.unreached(camera, &rendered.depth);
    render_colours(parent, camera, &settings, &mut rendered, &unreached);
    ReferenceView::through_photograph(camera, rendered, photo, min_opacity, choice.edge_margin_px)
}

/// The record of one image's registration: `found` started from `prior`, with
/// X̂ taken where the twin's opacity reached `min_opacity`.
pub fn registration_record(
    image: &ObjectId,
    file_name: &str,
    prior: &PinholeCamera,
    found: &Localization,
    min_opacity: f32,
) -> ImageRegistration {
    let seen: Vec<f64> = found
        .coords
        .iter()
        .zip(&found.confidence)
        .filter(|(x, _)| x.is_some())
        .map(|(_, &c)| f64::from(c))
        .collect();
    ImageRegistration {
        image: Some(image.to_ref()),
        file_name: file_name.to_string(),
        intrinsics: Some(intrinsics_of(&found.camera)),
        prior: Some(pose_record(&prior.c2w)),
        refined_pose: Some(pose_record(&found.camera.c2w)),
        matches: found.matches as u32,
        inliers: found.inliers as u32,
        reprojection_rms_px: found.reprojection_rms_px,
        model_rms_m: found.model_rms_m,
        iterations: found.iterations as u32,
        mean_confidence: seen.iter().sum::<f64>() / seen.len().max(1) as f64,
        coords_min_opacity: min_opacity,
    }
}

/// Which version an export reads.
#[derive(Clone, Copy, Debug)]
pub enum VersionChoice<'a> {
    /// A branch, tag, named version or version id.
    Rev(&'a str),
    /// The newest update on `main` that absorbed the epoch of this date.
    Epoch(&'a str),
}

/// A version made by `update`, with at least one registration.
#[derive(Clone, Debug)]
pub struct RegisteredVersion {
    pub asset: String,
    pub id: ObjectId,
    pub version: TwinVersion,
}

impl RegisteredVersion {
    /// `asset`'s version chosen by `choice`; refused unless `update` made it.
    pub fn load(store: &Store, asset: &str, choice: VersionChoice<'_>) -> Result<Self> {
        let id = match choice {
            VersionChoice::Rev(rev) => store.resolve(asset, rev)?,
            VersionChoice::Epoch(date) => update_of_epoch(store, asset, date)?,
        };
        let version = store.version(&id)?;
        if version.registrations.is_empty() {
            let made_by = version
                .job
                .as_ref()
                .map_or("no job (a reference or imported version)", |j| {
                    j.kind.as_str()
                });
            return Err(ComputeError::invalid(
                format!("version {} of {asset:?}", id.short()),
                format!(
                    "holds no image registrations: only versions made by `update` have them (made by {made_by})"
                ),
            ));
        }
        if version.change_masks.len() != version.registrations.len() {
            return Err(ComputeError::invalid(
                format!("version {} of {asset:?}", id.short()),
                format!(
                    "holds {} change masks for {} registered images",
                    version.change_masks.len(),
                    version.registrations.len()
                ),
            ));
        }
        Ok(Self {
            asset: asset.to_string(),
            id,
            version,
        })
    }

    fn what(&self, r: &ImageRegistration) -> String {
        format!(
            "version {} of {:?}, registration of {}",
            self.id.short(),
            self.asset,
            r.file_name
        )
    }

    /// The camera registration found for each image, in order.
    pub fn cameras(&self) -> Result<Vec<PinholeCamera>> {
        self.version
            .registrations
            .iter()
            .map(|r| {
                let pose = self.pose(r, r.refined_pose.as_ref(), "refined_pose")?;
                let k = r.intrinsics.unwrap_or_default();
                camera(&k, &pose).map_err(|e| ComputeError::invalid(self.what(r), e))
            })
            .collect()
    }

    /// The pose each image's registration started from, in order.
    pub fn priors(&self) -> Result<Vec<Matrix4>> {
        self.version
            .registrations
            .iter()
            .map(|r| self.pose(r, r.prior.as_ref(), "prior"))
            .collect()
    }

    fn pose(
        &self,
        r: &ImageRegistration,
        pose: Option<&twinvault_schema::record::Pose>,
        field: &str,
    ) -> Result<Matrix4> {
        pose.and_then(pose_matrix).ok_or_else(|| {
            ComputeError::invalid(
                format!("{} {field}", self.what(r)),
                "is missing or not 16 values",
            )
        })
    }

    /// The change-mask PNG of each image, in order.
    pub fn masks(&self, store: &Store) -> Result<Vec<Vec<u8>>> {
        self.version
            .change_masks
            .iter()
            .zip(&self.version.registrations)
            .map(|(m, r)| {
                let what = || format!("{}: its change mask", self.what(r));
                let empty = || ComputeError::invalid(what(), "has an empty hash");
                let id = ObjectId::from_ref(Some(m))?.ok_or_else(empty)?;
                let mask: ChangeMask = store.objects().get_record(&id)?;
                if mask.image_file != r.file_name {
                    return Err(ComputeError::invalid(
                        what(),
                        format!("is of image {:?}", mask.image_file),
                    ));
                }
                let png = ObjectId::from_ref(mask.png.as_ref())?.ok_or_else(empty)?;
                Ok(store.objects().get(&png)?)
            })
            .collect()
    }

    /// X̂ of each image, regenerated from the parent twin at the refined
    /// camera; `progress(done, total)` after each.
    pub fn scene_coordinates(
        &self,
        store: &Store,
        progress: &mut dyn FnMut(usize, usize),
    ) -> Result<Vec<ReferenceView>> {
        let parent = self.version.parents.first().ok_or_else(|| {
            ComputeError::invalid(
                format!("version {} of {:?}", self.id.short(), self.asset),
                "has no parent: the twin it was registered against is unknown",
            )
        })?;
        let parent_id = ObjectId::from_slice(&parent.hash)?;
        let tree =
            ObjectId::from_ref(store.version(&parent_id)?.field.as_ref())?.ok_or_else(|| {
                ComputeError::invalid(
                    format!("parent version {} of {:?}", parent_id.short(), self.asset),
                    "has no field to render X̂ from",
                )
            })?;
        let field = read_field(store.objects(), &tree)?;
        let cameras = self.cameras()?;
        let mut out = Vec::with_capacity(cameras.len());
        for (camera, r) in cameras.iter().zip(&self.version.registrations) {
            out.push(twin_view(&field, camera, r.coords_min_opacity));
            progress(out.len(), cameras.len());
        }
        Ok(out)
    }
}

/// The newest version on `asset`'s `main` that `update` made from epoch `date`.
fn update_of_epoch(store: &Store, asset: &str, date: &str) -> Result<ObjectId> {
    let (epoch_id, _) = store.epoch(asset, date)?;
    let wanted = Some(epoch_id.to_ref());
    store
        .log(asset, "main", usize::MAX)?
        .into_iter()
        .find(|(_, v)| v.epoch == wanted && v.job.as_ref().is_some_and(|j| j.kind == "update"))
        .map(|(id, _)| id)
        .ok_or_else(|| {
            ComputeError::invalid(
                format!("epoch {date} of {asset:?}"),
                "no version on main was made by `update` from it: run `twinvault update` first",
            )
        })
}
