//! The bytes the shaders read: uniform blocks and per-ray records, laid out
//! field for field as the WGSL structs of the same names.

use bytemuck::{Pod, Zeroable};

use crate::field::{Background, Occupancy, Ray, RenderSettings, VoxelField};

/// `MarchParams` of march.wgsl: the grid, the march and the loss weights.
#[repr(C)]
#[derive(Clone, Copy, Debug, Default, Pod, Zeroable)]
pub(crate) struct MarchParams {
    pub dims: [u32; 3],
    pub ray_count: u32,
    pub origin: [f32; 3],
    pub inv_voxel: f32,
    pub density_shift: f32,
    pub step: f32,
    pub near: f32,
    pub min_transmittance: f32,
    pub box_lo: [f32; 3],
    pub box_hi: [f32; 3],
    pub bg_width: u32,
    pub bg_height: u32,
    pub occupancy_enabled: u32,
    pub occupancy_dims: [u32; 3],
    pub occupancy_origin: [f32; 3],
    pub occupancy_inv_block: f32,
    /// 1 / rays in the batch, as the CPU stage scales its gradients.
    pub loss_scale: f32,
    pub aux_weight: f32,
    pub sparsity: f32,
    pub near_penalty: f32,
    pub near_penalty_reach: f32,
    pub pad: [u32; 3],
}

impl MarchParams {
    pub fn new(
        field: &VoxelField,
        background: &Background,
        occupancy: Option<&Occupancy>,
        settings: &RenderSettings,
    ) -> Self {
        let v = field.voxel_size();
        let dims = field.dims();
        // The box between the first and last voxel centres, as `VoxelField::ray_box` computes it.
        let box_lo: [f32; 3] = [0, 1, 2].map(|k| field.grid.origin[k] as f32 + 0.5 * v);
        let box_hi: [f32; 3] = [0, 1, 2].map(|k| box_lo[k] + (dims[k] - 1) as f32 * v);
        let mut p = Self {
            dims: dims.map(|n| n as u32),
            origin: field.grid.origin.map(|o| o as f32),
            inv_voxel: 1.0 / v,
            density_shift: field.density_shift,
            step: settings.step,
            near: settings.near,
            min_transmittance: settings.min_transmittance,
            box_lo,
            box_hi,
            bg_width: background.width as u32,
            bg_height: background.height as u32,
            ..Self::default()
        };
        if let Some(o) = occupancy {
            p.occupancy_enabled = 1;
            p.occupancy_dims = o.dims.map(|n| n as u32);
            p.occupancy_origin = o.origin;
            p.occupancy_inv_block = o.inv_block_size;
        }
        p
    }
}

/// `AdamParams` of adam.wgsl.
#[repr(C)]
#[derive(Clone, Copy, Debug, Default, Pod, Zeroable)]
pub(crate) struct AdamParams {
    pub voxel_count: u32,
    pub background_count: u32,
    pub lr_density: f32,
    pub lr_colour: f32,
    pub beta1: f32,
    pub beta2: f32,
    pub correction1: f32,
    pub correction2: f32,
    pub epsilon: f32,
    pub pad: [u32; 3],
}

/// `GpuRay` of march.wgsl.
#[repr(C)]
#[derive(Clone, Copy, Debug, Default, Pod, Zeroable)]
pub(crate) struct GpuRay {
    pub origin: [f32; 3],
    pub offset: f32,
    pub dir: [f32; 3],
    pub pad: f32,
    pub bg_cell: [u32; 4],
    pub bg_weight: [f32; 4],
}

impl GpuRay {
    /// The ray with its background lookup, taken by the CPU's own `Background::taps`.
    pub fn new(ray: &Ray, offset: f32, background: &Background) -> Self {
        let taps = background.taps(ray.dir);
        Self {
            origin: ray.origin,
            offset,
            dir: ray.dir,
            pad: 0.0,
            bg_cell: taps.cell,
            bg_weight: taps.weight,
        }
    }
}

/// `RayResult` of render.wgsl.
#[repr(C)]
#[derive(Clone, Copy, Debug, Default, Pod, Zeroable)]
pub(crate) struct GpuRayResult {
    pub colour: [f32; 4],
    pub depth: f32,
    pub opacity: f32,
    pub samples: u32,
    pub pad: u32,
}

/// The occupancy blocks as one word each (WGSL has no bool buffers).
pub(crate) fn occupancy_words(occupancy: Option<&Occupancy>) -> Vec<u32> {
    occupancy.map_or_else(Vec::new, |o| o.bits.iter().map(|&b| u32::from(b)).collect())
}
