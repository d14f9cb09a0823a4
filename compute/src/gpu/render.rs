//! A field, its background and its occupancy uploaded to the GPU, and
//! rendering batches of rays through them (render.wgsl).

use crate::Result;
use crate::field::{Background, Occupancy, Ray, RayOutput, RenderSettings, VoxelField};

use super::device::{Gpu, dispatch};
use super::layout::{GpuRay, GpuRayResult, MarchParams, occupancy_words};

const RENDER_WGSL: &str = concat!(
    include_str!("shaders/march.wgsl"),
    include_str!("shaders/render.wgsl")
);

/// The scene as the shaders read it: what `render_ray` reads on the CPU.
#[derive(Debug)]
pub struct GpuField {
    pub(crate) gpu: Gpu,
    pub(crate) params: MarchParams,
    pub(crate) params_buffer: wgpu::Buffer,
    pub(crate) field: wgpu::Buffer,
    pub(crate) occupancy: wgpu::Buffer,
    pub(crate) background: wgpu::Buffer,
    /// Kept to read the field back.
    pub(crate) dims: [usize; 3],
    pub(crate) origin: [f64; 3],
    pub(crate) voxel_size: f64,
    /// The background's shape (its values live on the GPU), for the rays'
    /// lookups and reading it back.
    pub(crate) background_shape: Background,
    render: wgpu::ComputePipeline,
}

impl GpuField {
    /// Uploads `field`, `background` and (for empty-space skipping) `occupancy`.
    pub fn upload(
        gpu: &Gpu,
        field: &VoxelField,
        background: &Background,
        occupancy: Option<&Occupancy>,
        settings: &RenderSettings,
    ) -> Result<Self> {
        check_size(gpu, field)?;
        let params = MarchParams::new(field, background, occupancy, settings);
        Ok(Self {
            gpu: gpu.clone(),
            params,
            params_buffer: gpu.uniform("march-params", &params),
            field: gpu.storage("field", &field.grid.data),
            occupancy: gpu.storage("occupancy", &occupancy_words(occupancy)),
            background: gpu.storage("background", &background.data),
            dims: field.dims(),
            origin: field.grid.origin,
            voxel_size: field.grid.voxel_size,
            background_shape: Background::new(background.width, background.height),
            render: gpu.pipeline("render", RENDER_WGSL, "render"),
        })
    }

    /// Renders `rays`, ray `i` shifted by `offsets[i]` steps as `render_ray` is.
    pub fn render(&mut self, rays: &[Ray], offsets: &[f32]) -> Result<Vec<RayOutput>> {
        let gpu = self.gpu.clone();
        let ray_buffer = gpu.storage("rays", &self.gpu_rays(rays, offsets)?);
        let results = gpu.zeroed(
            "ray-results",
            rays.len() * std::mem::size_of::<GpuRayResult>() / 4,
        );
        self.set_ray_count(rays.len(), None);
        let bind_group = gpu.bind_group(
            &self.render,
            &[
                (0, &self.params_buffer),
                (1, &self.field),
                (2, &self.occupancy),
                (3, &self.background),
                (4, &ray_buffer),
                (5, &results),
            ],
        );
        let mut encoder = gpu.device.create_command_encoder(&Default::default());
        dispatch(&mut encoder, &self.render, &bind_group, rays.len());
        gpu.queue.submit([encoder.finish()]);
        let out: Vec<GpuRayResult> = gpu.read(&results, rays.len())?;
        Ok(out
            .iter()
            .map(|r| RayOutput {
                rgb: [r.colour[0], r.colour[1], r.colour[2]],
                aux: r.colour[3],
                depth: r.depth,
                opacity: r.opacity,
                samples: r.samples,
            })
            .collect())
    }

    /// Sets the batch's ray count (and the loss scale that follows from it) for the next dispatch.
    pub(crate) fn set_ray_count(&mut self, rays: usize, loss_scale: Option<f32>) {
        self.params.ray_count = rays as u32;
        if let Some(s) = loss_scale {
            self.params.loss_scale = s;
        }
        self.gpu
            .queue
            .write_buffer(&self.params_buffer, 0, bytemuck::bytes_of(&self.params));
    }

    /// `rays` with their offsets and background lookups, as the shaders read them.
    pub(crate) fn gpu_rays(&self, rays: &[Ray], offsets: &[f32]) -> Result<Vec<GpuRay>> {
        if rays.len() != offsets.len() {
            return Err(crate::ComputeError::invalid(
                "GPU ray batch",
                format!("{} rays but {} offsets", rays.len(), offsets.len()),
            ));
        }
        Ok(rays
            .iter()
            .zip(offsets)
            .map(|(r, &o)| GpuRay::new(r, o, &self.background_shape))
            .collect())
    }
}

/// Refuses a field larger than one storage binding of this adapter.
fn check_size(gpu: &Gpu, field: &VoxelField) -> Result<()> {
    let bytes = (field.grid.data.len() * 4) as u64;
    let limits = gpu.device.limits();
    let limit = limits
        .max_storage_buffer_binding_size
        .min(limits.max_buffer_size);
    if bytes > limit {
        return Err(crate::ComputeError::Gpu(format!(
            "a field of {:?} voxels ({bytes} bytes) exceeds the adapter's {limit}-byte storage binding",
            field.dims()
        )));
    }
    Ok(())
}
