//! [`OffscreenRenderer`]: a headless wgpu device that renders [`RenderMesh`]es to [`RgbaImage`]s.

use std::sync::mpsc;

use image::RgbaImage;

use crate::error::RenderError;
use crate::legend::draw_legend;
use crate::mesh::RenderMesh;
use crate::pipeline::{DrawInfo, MeshPipeline, RenderOptions};

/// Colour format of offscreen images (sRGB, so that the bytes read back are the sRGB values PNG expects).
pub const OFFSCREEN_FORMAT: wgpu::TextureFormat = wgpu::TextureFormat::Rgba8UnormSrgb;

/// A headless renderer: owns a wgpu instance, adapter, device and queue and a [`MeshPipeline`] with 4× MSAA
/// where the adapter supports it.
pub struct OffscreenRenderer {
    adapter: wgpu::Adapter,
    device: wgpu::Device,
    queue: wgpu::Queue,
    pipeline: MeshPipeline,
    readback: Option<wgpu::Buffer>,
    last: Option<DrawInfo>,
}

impl OffscreenRenderer {
    /// Opens a headless device on the Vulkan, GL (EGL), Metal or DX12 backend (or those named by the
    /// `WGPU_BACKEND` environment variable): first a hardware adapter (`force_fallback_adapter: false`), then
    /// a software fallback.
    ///
    /// # Errors
    /// [`RenderError::NoAdapter`] when neither exists (the message lists the adapters the system reports);
    /// [`RenderError::Device`] when the adapter refuses a device.
    pub fn new() -> Result<Self, RenderError> {
        Self::with_msaa(true)
    }

    /// As [`OffscreenRenderer::new`], with 4× MSAA where the adapter supports it (`msaa`) or none. The studio's
    /// live view on a software rasteriser draws without it: four samples a pixel cost llvmpipe about that much
    /// more per frame, and a view redrawn while the user orbits matters more than its edges.
    ///
    /// # Errors
    /// As [`OffscreenRenderer::new`].
    pub fn with_msaa(msaa: bool) -> Result<Self, RenderError> {
        let desc = wgpu::InstanceDescriptor {
            backends: wgpu::Backends::PRIMARY | wgpu::Backends::GL,
            ..wgpu::InstanceDescriptor::new_without_display_handle()
        }
        .with_env();
        let backends = desc.backends;
        let instance = wgpu::Instance::new(desc);
        let mut failures = Vec::new();
        let mut adapter = None;
        for force_fallback_adapter in [false, true] {
            let options = wgpu::RequestAdapterOptions {
                power_preference: wgpu::PowerPreference::HighPerformance,
                force_fallback_adapter,
                compatible_surface: None,
                apply_limit_buckets: false,
            };
            match pollster::block_on(instance.request_adapter(&options)) {
                Ok(a) => {
                    adapter = Some(a);
                    break;
                }
                Err(e) => failures.push(format!("force_fallback_adapter = {force_fallback_adapter}: {e}")),
            }
        }
        let Some(adapter) = adapter else {
            let found = pollster::block_on(instance.enumerate_adapters(backends));
            let names: Vec<String> =
                found.iter().map(|a| format!("{} ({:?})", a.get_info().name, a.get_info().backend)).collect();
            return Err(RenderError::NoAdapter {
                tried: format!(
                    "backends {backends:?}; {}; adapters listed: {}",
                    failures.join("; "),
                    if names.is_empty() { "none".to_string() } else { names.join(", ") }
                ),
            });
        };
        let info = adapter.get_info();
        let (device, queue) = pollster::block_on(adapter.request_device(&wgpu::DeviceDescriptor {
            label: Some("burgeon offscreen"),
            required_features: wgpu::Features::empty(),
            required_limits: adapter.limits(),
            ..Default::default()
        }))
        .map_err(|e| RenderError::Device {
            adapter: format!("{} ({:?})", info.name, info.backend),
            message: e.to_string(),
        })?;
        let samples = if msaa { MeshPipeline::supported_sample_count(&adapter, OFFSCREEN_FORMAT) } else { 1 };
        let pipeline = MeshPipeline::new(&device, OFFSCREEN_FORMAT, samples);
        Ok(Self { adapter, device, queue, pipeline, readback: None, last: None })
    }

    /// The adapter in use (name, backend, device type).
    pub fn adapter_info(&self) -> wgpu::AdapterInfo {
        self.adapter.get_info()
    }

    /// The MSAA sample count in use (4 or 1).
    pub fn sample_count(&self) -> u32 {
        self.pipeline.sample_count()
    }

    /// The device (e.g. to share with other GPU work).
    pub fn device(&self) -> &wgpu::Device {
        &self.device
    }

    /// The queue.
    pub fn queue(&self) -> &wgpu::Queue {
        &self.queue
    }

    /// What the last successful [`OffscreenRenderer::render`] used (camera, colour-map range).
    pub fn last_draw(&self) -> Option<DrawInfo> {
        self.last
    }

    /// Renders `mesh` with `opts` and reads the image back (`opts.width × opts.height`, sRGB with alpha), with
    /// the legend composited on the CPU when `opts.color_map` asks for one.
    ///
    /// # Errors
    /// As [`MeshPipeline::draw`], and [`RenderError::Gpu`] when the GPU reports an error or the readback fails.
    pub fn render(&mut self, mesh: &RenderMesh, opts: &RenderOptions) -> Result<RgbaImage, RenderError> {
        let scope = self.device.push_error_scope(wgpu::ErrorFilter::Validation);
        let result = self.render_inner(mesh, opts);
        let gpu_error = pollster::block_on(scope.pop());
        if let Some(e) = gpu_error {
            return Err(RenderError::Gpu(e.to_string()));
        }
        let (mut image, info) = result?;
        if let (Some(map), Some(range)) = (&opts.color_map, info.range)
            && map.legend
        {
            draw_legend(&mut image, map.palette, range, map.label.as_deref(), opts.background);
        }
        self.last = Some(info);
        Ok(image)
    }

    fn render_inner(&mut self, mesh: &RenderMesh, opts: &RenderOptions) -> Result<(RgbaImage, DrawInfo), RenderError> {
        self.pipeline.set_mesh(&self.device, &self.queue, mesh);
        let mut encoder = self
            .device
            .create_command_encoder(&wgpu::CommandEncoderDescriptor { label: Some("burgeon offscreen render") });
        let info = self.pipeline.draw(&self.device, &self.queue, &mut encoder, opts)?;
        let texture = self.pipeline.output_texture().ok_or_else(|| RenderError::Gpu("no output texture".into()))?;
        let (width, height) = (opts.width, opts.height);
        // Rows of a texture-to-buffer copy must be a multiple of 256 bytes apart.
        let row = width * 4;
        let padded = row.div_ceil(wgpu::COPY_BYTES_PER_ROW_ALIGNMENT) * wgpu::COPY_BYTES_PER_ROW_ALIGNMENT;
        let size = u64::from(padded) * u64::from(height);
        if self.readback.as_ref().is_none_or(|b| b.size() < size) {
            self.readback = Some(self.device.create_buffer(&wgpu::BufferDescriptor {
                label: Some("burgeon readback"),
                size,
                usage: wgpu::BufferUsages::MAP_READ | wgpu::BufferUsages::COPY_DST,
                mapped_at_creation: false,
            }));
        }
        let buffer = self.readback.as_ref().ok_or_else(|| RenderError::Gpu("no readback buffer".into()))?;
        encoder.copy_texture_to_buffer(
            wgpu::TexelCopyTextureInfo {
                texture,
                mip_level: 0,
                origin: wgpu::Origin3d::ZERO,
                aspect: wgpu::TextureAspect::All,
            },
            wgpu::TexelCopyBufferInfo {
                buffer,
                layout: wgpu::TexelCopyBufferLayout {
                    offset: 0,
                    bytes_per_row: Some(padded),
                    rows_per_image: Some(height),
                },
            },
            wgpu::Extent3d { width, height, depth_or_array_layers: 1 },
        );
        self.queue.submit([encoder.finish()]);
        let slice = buffer.slice(..size);
        let (tx, rx) = mpsc::channel();
        slice.map_async(wgpu::MapMode::Read, move |r| {
            let _ = tx.send(r);
        });
        self.device
            .poll(wgpu::PollType::wait_indefinitely())
            .map_err(|e| RenderError::Gpu(format!("waiting for the GPU: {e}")))?;
        match rx.recv() {
            Ok(Ok(())) => {}
            Ok(Err(e)) => return Err(RenderError::Gpu(format!("mapping the readback buffer: {e}"))),
            Err(_) => return Err(RenderError::Gpu("the readback buffer was never mapped".into())),
        }
        let mut pixels = Vec::with_capacity((row * height) as usize);
        {
            let view = slice.get_mapped_range().map_err(|e| RenderError::Gpu(format!("reading back: {e}")))?;
            for r in 0..height as usize {
                let start = r * padded as usize;
                pixels.extend_from_slice(&view[start..start + row as usize]);
            }
        }
        buffer.unmap();
        let image = RgbaImage::from_raw(width, height, pixels)
            .ok_or_else(|| RenderError::Gpu("readback has the wrong size".into()))?;
        Ok((image, info))
    }
}
