//! The 3D view as an `egui_wgpu` paint callback: in `prepare` the mesh is drawn by
//! [`burgeon_render::MeshPipeline`] into its own colour + depth textures (egui's render pass has no depth
//! buffer); in `paint` a small blit pipeline copies that texture into the callback's viewport. The same code
//! runs in the window and in the headless `egui_kittest` tests.

use std::sync::Arc;

use burgeon_render::wgpu;
use burgeon_render::{MeshPipeline, RenderMesh, RenderOptions};

/// GPU state kept in egui-wgpu's callback resources.
pub struct ViewportGpu {
    pipeline: MeshPipeline,
    uploaded: Option<u64>,
    /// What the output texture holds (the mesh version and options it was drawn with): an unchanged frame is not
    /// drawn again, only blitted.
    drawn: Option<(u64, RenderOptions)>,
    blit: wgpu::RenderPipeline,
    layout: wgpu::BindGroupLayout,
    sampler: wgpu::Sampler,
    bind_group: Option<wgpu::BindGroup>,
}

const BLIT: &str = r#"
struct Out { @builtin(position) pos: vec4<f32>, @location(0) uv: vec2<f32> };
@vertex fn vs(@builtin(vertex_index) i: u32) -> Out {
    var p = array<vec2<f32>, 3>(vec2(-1.0, -1.0), vec2(3.0, -1.0), vec2(-1.0, 3.0));
    var o: Out;
    o.pos = vec4(p[i], 0.0, 1.0);
    o.uv = vec2(0.5 * (p[i].x + 1.0), 0.5 * (1.0 - p[i].y));
    return o;
}
@group(0) @binding(0) var tex: texture_2d<f32>;
@group(0) @binding(1) var smp: sampler;
@fragment fn fs(i: Out) -> @location(0) vec4<f32> { return textureSample(tex, smp, i.uv); }
"#;

impl ViewportGpu {
    /// Creates the pipelines for a framebuffer of `target_format` (the mesh is drawn in that format too, so the
    /// blit copies values as they are).
    pub fn new(device: &wgpu::Device, target_format: wgpu::TextureFormat) -> Self {
        let pipeline = MeshPipeline::new(device, target_format, 1);
        let shader = device.create_shader_module(wgpu::ShaderModuleDescriptor {
            label: Some("studio blit"),
            source: wgpu::ShaderSource::Wgsl(BLIT.into()),
        });
        let layout = device.create_bind_group_layout(&wgpu::BindGroupLayoutDescriptor {
            label: Some("studio blit"),
            entries: &[
                wgpu::BindGroupLayoutEntry {
                    binding: 0,
                    visibility: wgpu::ShaderStages::FRAGMENT,
                    ty: wgpu::BindingType::Texture {
                        sample_type: wgpu::TextureSampleType::Float { filterable: true },
                        view_dimension: wgpu::TextureViewDimension::D2,
                        multisampled: false,
                    },
                    count: None,
                },
                wgpu::BindGroupLayoutEntry {
                    binding: 1,
                    visibility: wgpu::ShaderStages::FRAGMENT,
                    ty: wgpu::BindingType::Sampler(wgpu::SamplerBindingType::Filtering),
                    count: None,
                },
            ],
        });
        let pl = device.create_pipeline_layout(&wgpu::PipelineLayoutDescriptor {
            label: Some("studio blit"),
            bind_group_layouts: &[Some(&layout)],
            immediate_size: 0,
        });
        let blit = device.create_render_pipeline(&wgpu::RenderPipelineDescriptor {
            label: Some("studio blit"),
            layout: Some(&pl),
            vertex: wgpu::VertexState {
                module: &shader,
                entry_point: Some("vs"),
                compilation_options: Default::default(),
                buffers: &[],
            },
            fragment: Some(wgpu::FragmentState {
                module: &shader,
                entry_point: Some("fs"),
                compilation_options: Default::default(),
                targets: &[Some(wgpu::ColorTargetState {
                    format: target_format,
                    blend: None,
                    write_mask: wgpu::ColorWrites::ALL,
                })],
            }),
            primitive: wgpu::PrimitiveState::default(),
            depth_stencil: None,
            multisample: wgpu::MultisampleState::default(),
            multiview_mask: None,
            cache: None,
        });
        let sampler = device.create_sampler(&wgpu::SamplerDescriptor {
            label: Some("studio blit"),
            mag_filter: wgpu::FilterMode::Nearest,
            min_filter: wgpu::FilterMode::Nearest,
            ..Default::default()
        });
        Self { pipeline, uploaded: None, drawn: None, blit, layout, sampler, bind_group: None }
    }
}

/// One frame's drawing of the 3D view.
pub struct ViewportCallback {
    /// The mesh (shared with the UI; uploaded again only when `version` changes).
    pub mesh: Arc<RenderMesh>,
    /// Version of `mesh`.
    pub version: u64,
    /// Camera, size in pixels, colour map, wireframe.
    pub options: RenderOptions,
}

impl egui_wgpu::CallbackTrait for ViewportCallback {
    fn prepare(
        &self,
        device: &wgpu::Device,
        queue: &wgpu::Queue,
        _screen: &egui_wgpu::ScreenDescriptor,
        encoder: &mut wgpu::CommandEncoder,
        resources: &mut egui_wgpu::CallbackResources,
    ) -> Vec<wgpu::CommandBuffer> {
        let Some(gpu) = resources.get_mut::<ViewportGpu>() else { return Vec::new() };
        if gpu.uploaded != Some(self.version) {
            gpu.pipeline.set_mesh(device, queue, &self.mesh);
            gpu.uploaded = Some(self.version);
        }
        let key = (self.version, self.options.clone());
        if gpu.bind_group.is_some() && gpu.drawn.as_ref() == Some(&key) {
            return Vec::new();
        }
        gpu.bind_group = None;
        gpu.drawn = Some(key);
        if gpu.pipeline.draw(device, queue, encoder, &self.options).is_ok()
            && let Some(view) = gpu.pipeline.output_view()
        {
            gpu.bind_group = Some(device.create_bind_group(&wgpu::BindGroupDescriptor {
                label: Some("studio blit"),
                layout: &gpu.layout,
                entries: &[
                    wgpu::BindGroupEntry { binding: 0, resource: wgpu::BindingResource::TextureView(view) },
                    wgpu::BindGroupEntry { binding: 1, resource: wgpu::BindingResource::Sampler(&gpu.sampler) },
                ],
            }));
        }
        Vec::new()
    }

    fn paint(
        &self,
        _info: egui::PaintCallbackInfo,
        pass: &mut wgpu::RenderPass<'static>,
        resources: &egui_wgpu::CallbackResources,
    ) {
        let Some(gpu) = resources.get::<ViewportGpu>() else { return };
        let Some(bg) = &gpu.bind_group else { return };
        pass.set_pipeline(&gpu.blit);
        pass.set_bind_group(0, bg, &[]);
        pass.draw(0..3, 0..1);
    }
}

/// Installs the viewport's GPU state into an eframe render state (at start-up); false without wgpu.
pub fn install(render_state: Option<&egui_wgpu::RenderState>) -> bool {
    let Some(rs) = render_state else { return false };
    let gpu = ViewportGpu::new(&rs.device, rs.target_format);
    rs.renderer.write().callback_resources.insert(gpu);
    true
}
