//! The training step on the GPU: forward and backward per ray for the
//! photometric loss (train.wgsl), gradients accumulated in grid-sized buffers,
//! then Adam on the touched voxels and the background (adam.wgsl), as the CPU
//! stage's `render_ray` + `backward_ray` + `SparseAdam::step`.

use crate::Result;
use crate::field::{
    ADAM_BETA1, ADAM_BETA2, ADAM_EPSILON, Background, CHANNELS, GradBuf, Occupancy, Ray,
    RayGradient, RayOutput, RayScratch, RenderSettings, VoxelField, backward_ray, render_ray,
};

use super::device::{Gpu, dispatch};
use super::layout::{AdamParams, GpuRay};
use super::render::GpuField;

const TRAIN_WGSL: &str = concat!(
    include_str!("shaders/march.wgsl"),
    include_str!("shaders/train.wgsl")
);
const ADAM_WGSL: &str = include_str!("shaders/adam.wgsl");

/// The loss each ray adds: ‖ΔRGB‖² + `aux_weight`·Δaux², and per sample
/// `sparsity`·σ (γ_sparse of equation 8) and `near_penalty`·σ within
/// `near_penalty_reach` metres of the camera, all averaged over the batch as
/// the CPU stage does.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct RayLoss {
    pub aux_weight: f32,
    pub sparsity: f32,
    pub near_penalty: f32,
    pub near_penalty_reach: f32,
}

impl RayLoss {
    /// RGB and auxiliary L2 only.
    pub fn photometric(aux_weight: f32) -> Self {
        Self {
            aux_weight,
            sparsity: 0.0,
            near_penalty: 0.0,
            near_penalty_reach: 0.0,
        }
    }

    /// The CPU path this loss mirrors on the GPU, for one ray: `render_ray`, then
    /// `backward_ray` of this loss times `scale` (1 / batch size) into `grads`.
    /// Returns the ray's unscaled photometric loss.
    #[allow(clippy::too_many_arguments)]
    pub fn cpu_backward(
        &self,
        field: &VoxelField,
        background: &Background,
        occupancy: Option<&Occupancy>,
        settings: &RenderSettings,
        ray: &TrainRay,
        scale: f32,
        scratch: &mut RayScratch,
        grads: &mut GradBuf,
    ) -> f32 {
        let out = render_ray(
            field, background, occupancy, &ray.ray, settings, ray.offset, scratch,
        );
        let d: [f32; 3] = [0, 1, 2].map(|c| out.rgb[c] - ray.rgb[c]);
        let da = out.aux - ray.aux;
        let g = RayGradient {
            rgb: d.map(|x| 2.0 * x * scale),
            aux: 2.0 * self.aux_weight * da * scale,
            sparsity: self.sparsity * scale,
            near_penalty: self.near_penalty * scale,
            near_penalty_reach: self.near_penalty_reach,
            ..RayGradient::default()
        };
        backward_ray(field, settings, scratch, &g, grads);
        d.iter().map(|x| x * x).sum::<f32>() + self.aux_weight * da * da
    }
}

/// Adam's learning rates and decays; the defaults of [`crate::field::SparseAdam`].
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct AdamConfig {
    pub lr_density: f32,
    pub lr_colour: f32,
    pub beta1: f32,
    pub beta2: f32,
}

impl AdamConfig {
    pub fn new(lr_density: f32, lr_colour: f32) -> Self {
        Self {
            lr_density,
            lr_colour,
            beta1: ADAM_BETA1,
            beta2: ADAM_BETA2,
        }
    }
}

/// One training ray: the ray, its stratified offset in [0, 1) and its target.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct TrainRay {
    pub ray: Ray,
    pub offset: f32,
    pub rgb: [f32; 3],
    pub aux: f32,
}

/// A batch's loss, before the step that follows from it.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct BatchLoss {
    /// Mean over rays of ‖ΔRGB‖² + aux_weight·Δaux²: what the gradient descends.
    pub photometric: f32,
    /// Mean squared RGB error per channel, as the CPU stage reports it.
    pub mse: f32,
}

/// Gradients of the last accumulated batch, as a [`crate::field::GradBuf`] holds them.
#[derive(Clone, Debug, PartialEq)]
pub struct Gradients {
    /// `voxel * CHANNELS + channel`.
    pub grid: Vec<f32>,
    pub background: Vec<f32>,
    /// Voxels some sample's corner reached with a non-zero weight, ascending.
    pub touched: Vec<u32>,
}

/// A batch's buffers, kept between steps of the same or a smaller size.
#[derive(Debug)]
struct BatchBuffers {
    capacity: usize,
    rays: wgpu::Buffer,
    targets: wgpu::Buffer,
    ray_loss: wgpu::Buffer,
    bind_group: wgpu::BindGroup,
}

/// A field trained on the GPU; [`GpuTrainer::download`] brings it back.
#[derive(Debug)]
pub struct GpuTrainer {
    scene: GpuField,
    loss: RayLoss,
    adam: AdamConfig,
    steps: i32,
    grid_grad: wgpu::Buffer,
    touched: wgpu::Buffer,
    background_grad: wgpu::Buffer,
    adam_params: wgpu::Buffer,
    train: wgpu::ComputePipeline,
    adam_grid: wgpu::ComputePipeline,
    adam_background: wgpu::ComputePipeline,
    adam_grid_group: wgpu::BindGroup,
    adam_background_group: wgpu::BindGroup,
    batch: Option<BatchBuffers>,
}

impl GpuTrainer {
    pub fn new(
        gpu: &Gpu,
        field: &VoxelField,
        background: &Background,
        occupancy: Option<&Occupancy>,
        settings: &RenderSettings,
        loss: RayLoss,
        adam: AdamConfig,
    ) -> Result<Self> {
        let mut scene = GpuField::upload(gpu, field, background, occupancy, settings)?;
        scene.params.aux_weight = loss.aux_weight;
        let params = field.grid.data.len();
        let bg_params = background.data.len();
        let grid_grad = gpu.zeroed("grid-grad", params);
        let touched = gpu.zeroed("touched", field.grid.voxel_count());
        let background_grad = gpu.zeroed("background-grad", bg_params);
        let (grid_m, grid_v) = (gpu.zeroed("grid-m", params), gpu.zeroed("grid-v", params));
        let (bg_m, bg_v) = (gpu.zeroed("bg-m", bg_params), gpu.zeroed("bg-v", bg_params));
        let adam_params = gpu.uniform("adam-params", &AdamParams::default());
        let train = gpu.pipeline("train", TRAIN_WGSL, "train");
        let adam_grid = gpu.pipeline("adam-grid", ADAM_WGSL, "adam_grid");
        let adam_background = gpu.pipeline("adam-background", ADAM_WGSL, "adam_background");
        let adam_grid_group = gpu.bind_group(
            &adam_grid,
            &[
                (0, &adam_params),
                (1, &scene.field),
                (2, &grid_grad),
                (3, &touched),
                (4, &grid_m),
                (5, &grid_v),
            ],
        );
        let adam_background_group = gpu.bind_group(
            &adam_background,
            &[
                (0, &adam_params),
                (6, &scene.background),
                (7, &background_grad),
                (8, &bg_m),
                (9, &bg_v),
            ],
        );
        scene.set_ray_count(0, None);
        Ok(Self {
            scene,
            loss,
            adam,
            steps: 0,
            grid_grad,
            touched,
            background_grad,
            adam_params,
            train,
            adam_grid,
            adam_background,
            adam_grid_group,
            adam_background_group,
            batch: None,
        })
    }

    /// The adapter this trainer runs on.
    pub fn gpu(&self) -> &Gpu {
        &self.scene.gpu
    }

    /// Forward, backward and one Adam step on `rays`; the loss is the batch's
    /// before the step.
    pub fn step(&mut self, rays: &[TrainRay]) -> Result<BatchLoss> {
        let mut encoder = self
            .scene
            .gpu
            .device
            .create_command_encoder(&Default::default());
        self.encode_accumulate(&mut encoder, rays);
        self.encode_apply(&mut encoder);
        self.scene.gpu.queue.submit([encoder.finish()]);
        self.batch_loss(rays.len())
    }

    /// Forward and backward on `rays`, adding their gradients to what the
    /// buffers hold; [`Self::apply`] consumes them.
    pub fn accumulate(&mut self, rays: &[TrainRay]) -> Result<BatchLoss> {
        let mut encoder = self
            .scene
            .gpu
            .device
            .create_command_encoder(&Default::default());
        self.encode_accumulate(&mut encoder, rays);
        self.scene.gpu.queue.submit([encoder.finish()]);
        self.batch_loss(rays.len())
    }

    /// One Adam step with the accumulated gradients, which it clears.
    pub fn apply(&mut self) {
        let mut encoder = self
            .scene
            .gpu
            .device
            .create_command_encoder(&Default::default());
        self.encode_apply(&mut encoder);
        self.scene.gpu.queue.submit([encoder.finish()]);
    }

    /// The accumulated gradients, left in place.
    pub fn gradients(&self) -> Result<Gradients> {
        let gpu = &self.scene.gpu;
        let voxels = self.scene.dims.iter().product::<usize>();
        let grid: Vec<f32> = gpu.read(&self.grid_grad, voxels * CHANNELS)?;
        let background: Vec<f32> = gpu.read(&self.background_grad, self.background_params())?;
        let flags: Vec<u32> = gpu.read(&self.touched, voxels)?;
        let touched = (0..voxels as u32)
            .filter(|&v| flags[v as usize] != 0)
            .collect();
        Ok(Gradients {
            grid,
            background,
            touched,
        })
    }

    /// Renders the field as it stands (see [`GpuField::render`]).
    pub fn render(&mut self, rays: &[Ray], offsets: &[f32]) -> Result<Vec<RayOutput>> {
        // Rendering rewrites the ray count; the next batch sets its own.
        self.scene.render(rays, offsets)
    }

    /// The trained field and background.
    pub fn download(&self) -> Result<(VoxelField, Background)> {
        let gpu = &self.scene.gpu;
        let voxels = self.scene.dims.iter().product::<usize>();
        let data: Vec<f32> = gpu.read(&self.scene.field, voxels * CHANNELS)?;
        let bg: Vec<f32> = gpu.read(&self.scene.background, self.background_params())?;
        let mut grid = twinvault_schema::Grid::zeros(
            self.scene.dims,
            CHANNELS,
            self.scene.origin,
            self.scene.voxel_size,
        );
        grid.data = data;
        let field = VoxelField {
            grid,
            density_shift: self.scene.params.density_shift,
        };
        let background = Background {
            data: bg,
            ..self.scene.background_shape.clone()
        };
        Ok((field, background))
    }

    fn encode_accumulate(&mut self, encoder: &mut wgpu::CommandEncoder, rays: &[TrainRay]) {
        let scale = 1.0 / rays.len().max(1) as f32;
        self.scene.params.sparsity = self.loss.sparsity * scale;
        self.scene.params.near_penalty = self.loss.near_penalty * scale;
        self.scene.params.near_penalty_reach = self.loss.near_penalty_reach;
        self.scene.set_ray_count(rays.len(), Some(scale));
        self.upload_batch(rays);
        let batch = self.batch.as_ref().expect("upload_batch made it");
        dispatch(encoder, &self.train, &batch.bind_group, rays.len());
    }

    fn encode_apply(&mut self, encoder: &mut wgpu::CommandEncoder) {
        self.steps += 1;
        let a = &self.adam;
        let voxels = self.scene.dims.iter().product::<usize>();
        let background_params = self.background_params();
        let params = AdamParams {
            voxel_count: voxels as u32,
            background_count: background_params as u32,
            lr_density: a.lr_density,
            lr_colour: a.lr_colour,
            beta1: a.beta1,
            beta2: a.beta2,
            // As SparseAdam computes them, in f32.
            correction1: 1.0 - a.beta1.powi(self.steps),
            correction2: 1.0 - a.beta2.powi(self.steps),
            epsilon: ADAM_EPSILON,
            pad: [0; 3],
        };
        self.scene
            .gpu
            .queue
            .write_buffer(&self.adam_params, 0, bytemuck::bytes_of(&params));
        dispatch(encoder, &self.adam_grid, &self.adam_grid_group, voxels);
        dispatch(
            encoder,
            &self.adam_background,
            &self.adam_background_group,
            background_params,
        );
    }

    fn background_params(&self) -> usize {
        self.scene.background_shape.data.len()
    }

    /// Writes `rays` into the batch buffers, growing them when too small.
    fn upload_batch(&mut self, rays: &[TrainRay]) {
        let gpu = self.scene.gpu.clone();
        if self.batch.as_ref().is_none_or(|b| b.capacity < rays.len()) {
            let capacity = rays.len().max(1);
            let ray_buffer = gpu.zeroed("train-rays", capacity * std::mem::size_of::<GpuRay>() / 4);
            let targets = gpu.zeroed("train-targets", capacity * 4);
            let ray_loss = gpu.zeroed("ray-loss", capacity * 2);
            let bind_group = gpu.bind_group(
                &self.train,
                &[
                    (0, &self.scene.params_buffer),
                    (1, &self.scene.field),
                    (2, &self.scene.occupancy),
                    (3, &self.scene.background),
                    (4, &ray_buffer),
                    (5, &targets),
                    (6, &self.grid_grad),
                    (7, &self.touched),
                    (8, &self.background_grad),
                    (9, &ray_loss),
                ],
            );
            self.batch = Some(BatchBuffers {
                capacity,
                rays: ray_buffer,
                targets,
                ray_loss,
                bind_group,
            });
        }
        let batch = self.batch.as_ref().expect("made above");
        let shape = &self.scene.background_shape;
        let gpu_rays: Vec<GpuRay> = rays
            .iter()
            .map(|r| GpuRay::new(&r.ray, r.offset, shape))
            .collect();
        let targets: Vec<[f32; 4]> = rays
            .iter()
            .map(|r| [r.rgb[0], r.rgb[1], r.rgb[2], r.aux])
            .collect();
        if !rays.is_empty() {
            gpu.queue
                .write_buffer(&batch.rays, 0, bytemuck::cast_slice(&gpu_rays));
            gpu.queue
                .write_buffer(&batch.targets, 0, bytemuck::cast_slice(&targets));
        }
    }

    /// The loss of the last accumulated batch of `rays` rays, summed in f64.
    fn batch_loss(&self, rays: usize) -> Result<BatchLoss> {
        let Some(batch) = &self.batch else {
            return Ok(BatchLoss {
                photometric: 0.0,
                mse: 0.0,
            });
        };
        let per_ray: Vec<[f32; 2]> = self.scene.gpu.read(&batch.ray_loss, rays)?;
        let (rgb, aux) = per_ray.iter().fold((0f64, 0f64), |(a, b), l| {
            (a + f64::from(l[0]), b + f64::from(l[1]))
        });
        let n = rays.max(1) as f64;
        Ok(BatchLoss {
            photometric: ((rgb + f64::from(self.loss.aux_weight) * aux) / n) as f32,
            mse: (rgb / (3.0 * n)) as f32,
        })
    }
}
