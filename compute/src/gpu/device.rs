//! The headless GPU device: adapter acquisition (any backend wgpu finds,
//! `WGPU_BACKEND` honoured), and the buffer, pipeline and read-back plumbing
//! the renderer and trainer share.

use std::sync::mpsc;

use wgpu::util::DeviceExt;

use crate::{ComputeError, Result};

/// Threads per workgroup of every shader (`WORKGROUP` in the WGSL).
pub(crate) const WORKGROUP: u32 = 64;
/// Workgroups along one dispatch dimension (WebGPU's guaranteed minimum).
const MAX_GROUPS_PER_DIMENSION: u32 = 65_535;

/// A device and its queue, with what the adapter said about itself.
#[derive(Clone, Debug)]
pub struct Gpu {
    pub(crate) device: wgpu::Device,
    pub(crate) queue: wgpu::Queue,
    info: wgpu::AdapterInfo,
}

impl Gpu {
    /// The first adapter wgpu finds on the backends `WGPU_BACKEND` names (all
    /// by default), preferring a discrete GPU; a CPU driver such as Mesa's
    /// lavapipe is taken when it is the only one.
    pub fn new() -> Result<Self> {
        // What `WGPU_BACKEND` names (all by default), of what this build has.
        let backends =
            wgpu::Backends::all().with_env() & wgpu::Instance::enabled_backend_features();
        let instance = wgpu::Instance::new(wgpu::InstanceDescriptor {
            backends,
            ..wgpu::InstanceDescriptor::new_without_display_handle()
        });
        let options = wgpu::RequestAdapterOptions {
            power_preference: wgpu::PowerPreference::HighPerformance,
            ..Default::default()
        };
        let adapter = pollster::block_on(instance.request_adapter(&options)).map_err(|e| {
            ComputeError::NoGpuAdapter {
                tried: format!(
                    "wgpu backends {backends:?} (WGPU_BACKEND={}): {e}",
                    std::env::var("WGPU_BACKEND").unwrap_or_else(|_| "unset".into())
                ),
            }
        })?;
        let info = adapter.get_info();
        // The adapter's own limits: a 160³ field is larger than WebGPU's defaults.
        let limits = adapter.limits();
        let (device, queue) = pollster::block_on(adapter.request_device(&wgpu::DeviceDescriptor {
            label: Some("twinvault-field"),
            required_limits: limits,
            ..Default::default()
        }))
        .map_err(|e| ComputeError::Gpu(format!("requesting a device of {}: {e}", info.name)))?;
        Ok(Self {
            device,
            queue,
            info,
        })
    }

    /// The adapter's name, e.g. "llvmpipe (LLVM 15.0.6, 256 bits)".
    pub fn adapter_name(&self) -> &str {
        &self.info.name
    }

    /// "vulkan", "gl", …
    pub fn backend(&self) -> String {
        self.info.backend.to_string()
    }

    /// Whether the adapter is a CPU implementation (lavapipe, llvmpipe).
    pub fn is_cpu(&self) -> bool {
        self.info.device_type == wgpu::DeviceType::Cpu
    }

    /// A storage buffer holding `data`, readable back and rewritable.
    pub(crate) fn storage<T: bytemuck::Pod>(&self, label: &str, data: &[T]) -> wgpu::Buffer {
        // wgpu refuses zero-sized bindings: an empty array still gets one word.
        let bytes: &[u8] = if data.is_empty() {
            &[0; 4]
        } else {
            bytemuck::cast_slice(data)
        };
        self.device
            .create_buffer_init(&wgpu::util::BufferInitDescriptor {
                label: Some(label),
                contents: bytes,
                usage: wgpu::BufferUsages::STORAGE
                    | wgpu::BufferUsages::COPY_DST
                    | wgpu::BufferUsages::COPY_SRC,
            })
    }

    /// A zeroed storage buffer of `words` 32-bit words.
    pub(crate) fn zeroed(&self, label: &str, words: usize) -> wgpu::Buffer {
        self.device.create_buffer(&wgpu::BufferDescriptor {
            label: Some(label),
            size: 4 * words.max(1) as u64,
            usage: wgpu::BufferUsages::STORAGE
                | wgpu::BufferUsages::COPY_DST
                | wgpu::BufferUsages::COPY_SRC,
            mapped_at_creation: false,
        })
    }

    pub(crate) fn uniform<T: bytemuck::Pod>(&self, label: &str, value: &T) -> wgpu::Buffer {
        self.device
            .create_buffer_init(&wgpu::util::BufferInitDescriptor {
                label: Some(label),
                contents: bytemuck::bytes_of(value),
                usage: wgpu::BufferUsages::UNIFORM | wgpu::BufferUsages::COPY_DST,
            })
    }

    /// A compute pipeline for `entry` of `source`, its layout derived from the shader.
    pub(crate) fn pipeline(&self, label: &str, source: &str, entry: &str) -> wgpu::ComputePipeline {
        let module = self
            .device
            .create_shader_module(wgpu::ShaderModuleDescriptor {
                label: Some(label),
                source: wgpu::ShaderSource::Wgsl(source.into()),
            });
        self.device
            .create_compute_pipeline(&wgpu::ComputePipelineDescriptor {
                label: Some(label),
                layout: None,
                module: &module,
                entry_point: Some(entry),
                compilation_options: Default::default(),
                cache: None,
            })
    }

    /// A bind group for group 0 of `pipeline`, binding `buffers` as (binding, buffer).
    pub(crate) fn bind_group(
        &self,
        pipeline: &wgpu::ComputePipeline,
        buffers: &[(u32, &wgpu::Buffer)],
    ) -> wgpu::BindGroup {
        let entries: Vec<wgpu::BindGroupEntry<'_>> = buffers
            .iter()
            .map(|(binding, buffer)| wgpu::BindGroupEntry {
                binding: *binding,
                resource: buffer.as_entire_binding(),
            })
            .collect();
        self.device.create_bind_group(&wgpu::BindGroupDescriptor {
            label: None,
            layout: &pipeline.get_bind_group_layout(0),
            entries: &entries,
        })
    }

    /// Copies the first `len` elements of `buffer` back to the host, after
    /// everything submitted so far.
    pub(crate) fn read<T: bytemuck::Pod>(
        &self,
        buffer: &wgpu::Buffer,
        len: usize,
    ) -> Result<Vec<T>> {
        let bytes = (len * std::mem::size_of::<T>()) as u64;
        if bytes == 0 {
            return Ok(Vec::new());
        }
        let staging = self.device.create_buffer(&wgpu::BufferDescriptor {
            label: Some("read-back"),
            size: bytes,
            usage: wgpu::BufferUsages::MAP_READ | wgpu::BufferUsages::COPY_DST,
            mapped_at_creation: false,
        });
        let mut encoder = self.device.create_command_encoder(&Default::default());
        encoder.copy_buffer_to_buffer(buffer, 0, &staging, 0, bytes);
        self.queue.submit([encoder.finish()]);
        let (sender, receiver) = mpsc::channel();
        staging.slice(..).map_async(wgpu::MapMode::Read, move |r| {
            // The receiver waits below; a send cannot fail before it returns.
            let _ = sender.send(r);
        });
        self.device
            .poll(wgpu::PollType::wait_indefinitely())
            .map_err(|e| ComputeError::Gpu(format!("waiting for the device: {e}")))?;
        receiver
            .recv()
            .map_err(|e| ComputeError::Gpu(format!("read-back never completed: {e}")))?
            .map_err(|e| ComputeError::Gpu(format!("mapping a read-back buffer: {e}")))?;
        let view = staging
            .slice(..)
            .get_mapped_range()
            .map_err(|e| ComputeError::Gpu(format!("reading a mapped buffer: {e}")))?;
        let out = bytemuck::cast_slice(&view).to_vec();
        drop(view);
        staging.unmap();
        Ok(out)
    }
}

/// Records one dispatch of `threads` threads (2-D when one dimension is not enough).
pub(crate) fn dispatch(
    encoder: &mut wgpu::CommandEncoder,
    pipeline: &wgpu::ComputePipeline,
    bind_group: &wgpu::BindGroup,
    threads: usize,
) {
    if threads == 0 {
        return;
    }
    let groups = (threads as u64).div_ceil(u64::from(WORKGROUP));
    let x = groups.min(u64::from(MAX_GROUPS_PER_DIMENSION));
    let y = groups.div_ceil(x);
    let mut pass = encoder.begin_compute_pass(&wgpu::ComputePassDescriptor {
        label: None,
        timestamp_writes: None,
    });
    pass.set_pipeline(pipeline);
    pass.set_bind_group(0, bind_group, &[]);
    pass.dispatch_workgroups(x as u32, y as u32, 1);
}
