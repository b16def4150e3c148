//! [`MeshPipeline`]: draws a [`RenderMesh`] into its own colour + depth textures with a device, queue and
//! command encoder given from outside, so that the studio app can call it from an `egui_wgpu` paint
//! callback's `prepare` and the [`OffscreenRenderer`](crate::OffscreenRenderer) from its headless device.

use crate::camera::{Bounds, Camera};
use crate::colormap::{ColorMap, Palette};
use crate::error::RenderError;
use crate::mesh::RenderMesh;

/// What to draw and how. All fields are public; [`Default`] gives the documented defaults.
#[derive(Clone, Debug, PartialEq)]
pub struct RenderOptions {
    /// Image width in pixels (default 800).
    pub width: u32,
    /// Image height in pixels (default 600).
    pub height: u32,
    /// The camera; `None` (the default) frames the mesh's bounding sphere with [`Camera::frame`] from
    /// [`Camera::default_view_direction`] (a three-quarter view from above, +Y up).
    pub camera: Option<Camera>,
    /// Background colour, sRGB with alpha (default light grey `[245, 245, 245, 255]`).
    pub background: [u8; 4],
    /// Colour the surface by the mesh's scalar (default `None`: front faces [`RenderOptions::DEFAULT_FRONT`],
    /// back faces [`RenderOptions::DEFAULT_BACK`]).
    pub color_map: Option<ColorMap>,
    /// Darken triangle edges (default false).
    pub wireframe: bool,
}

impl Default for RenderOptions {
    fn default() -> Self {
        Self {
            width: 800,
            height: 600,
            camera: None,
            background: [245, 245, 245, 255],
            color_map: None,
            wireframe: false,
        }
    }
}

impl RenderOptions {
    /// sRGB colour of front faces without a colour map: a soft sage.
    pub const DEFAULT_FRONT: [u8; 3] = [158, 189, 140];
    /// sRGB colour of back faces without a colour map: a warmer clay, so the two sides are told apart.
    pub const DEFAULT_BACK: [u8; 3] = [196, 160, 128];
    /// Strength of the key light's small specular highlight (without a colour map only, so that mapped colours
    /// stay faithful).
    pub const SPECULAR: f32 = 0.08;

    /// Width / height.
    pub fn aspect(&self) -> f64 {
        f64::from(self.width) / f64::from(self.height.max(1))
    }

    /// The camera to use for a mesh with `bounds`: [`RenderOptions::camera`] or the automatic framing.
    pub fn camera_for(&self, bounds: &Bounds) -> Camera {
        self.camera.unwrap_or_else(|| Camera::frame(bounds, Camera::default_view_direction(), self.aspect()))
    }
}

/// What [`MeshPipeline::draw`] used: the camera (explicit or framed) and the colour map's resolved range.
#[derive(Copy, Clone, Debug, PartialEq)]
pub struct DrawInfo {
    /// The camera the image was drawn with.
    pub camera: Camera,
    /// The colour map's range, when a colour map was drawn.
    pub range: Option<(f64, f64)>,
}

/// Bytes per vertex: position (3 × f32), normal (3 × f32), scalar (f32).
const VERTEX_STRIDE: u64 = 28;
/// Size of the uniform block (see `shader.wgsl`): two 4×4 matrices, four vec4, 16 palette vec4.
const UNIFORM_FLOATS: usize = 16 + 16 + 4 * 4 + 4 * Palette::MAX_KEYS;
/// Depth buffer format.
pub const DEPTH_FORMAT: wgpu::TextureFormat = wgpu::TextureFormat::Depth32Float;

struct Targets {
    size: (u32, u32),
    color: wgpu::Texture,
    color_view: wgpu::TextureView,
    msaa_view: Option<wgpu::TextureView>,
    depth_view: wgpu::TextureView,
}

struct GpuMesh {
    buffer: wgpu::Buffer,
    vertex_count: u32,
    bounds: Bounds,
    scalar_range: Option<(f64, f64)>,
    /// Subtracted from the scalars before the cast to f32.
    scalar_offset: f64,
    has_scalar: bool,
}

/// A render pipeline for [`RenderMesh`]es with its uniform buffer, the uploaded mesh and its own output
/// textures (colour `format`, resolved from `sample_count`× MSAA when above 1, and a depth buffer).
///
/// Use: [`MeshPipeline::new`] once; [`MeshPipeline::set_mesh`] when the mesh changes; [`MeshPipeline::draw`]
/// each frame (it records one render pass into the caller's encoder); then sample or copy
/// [`MeshPipeline::output_texture`] (usages `RENDER_ATTACHMENT | TEXTURE_BINDING | COPY_SRC`).
pub struct MeshPipeline {
    format: wgpu::TextureFormat,
    sample_count: u32,
    pipeline: wgpu::RenderPipeline,
    uniforms: wgpu::Buffer,
    bind_group: wgpu::BindGroup,
    mesh: Option<GpuMesh>,
    targets: Option<Targets>,
}

impl MeshPipeline {
    /// The MSAA sample count to use on `adapter` for colour `format`: 4 when both it and the depth format
    /// support 4 samples, else 1.
    pub fn supported_sample_count(adapter: &wgpu::Adapter, format: wgpu::TextureFormat) -> u32 {
        let ok = |f| adapter.get_texture_format_features(f).flags.sample_count_supported(4);
        if ok(format) && ok(DEPTH_FORMAT) { 4 } else { 1 }
    }

    /// Creates the pipeline for colour `format` (sRGB or not: the shader encodes sRGB itself for a linear
    /// format) with `sample_count` MSAA samples (1 for none; see [`MeshPipeline::supported_sample_count`]).
    pub fn new(device: &wgpu::Device, format: wgpu::TextureFormat, sample_count: u32) -> Self {
        let sample_count = sample_count.max(1);
        let shader = device.create_shader_module(wgpu::ShaderModuleDescriptor {
            label: Some("burgeon mesh shader"),
            source: wgpu::ShaderSource::Wgsl(include_str!("shader.wgsl").into()),
        });
        let bind_group_layout = device.create_bind_group_layout(&wgpu::BindGroupLayoutDescriptor {
            label: Some("burgeon mesh uniforms"),
            entries: &[wgpu::BindGroupLayoutEntry {
                binding: 0,
                visibility: wgpu::ShaderStages::VERTEX_FRAGMENT,
                ty: wgpu::BindingType::Buffer {
                    ty: wgpu::BufferBindingType::Uniform,
                    has_dynamic_offset: false,
                    min_binding_size: None,
                },
                count: None,
            }],
        });
        let layout = device.create_pipeline_layout(&wgpu::PipelineLayoutDescriptor {
            label: Some("burgeon mesh layout"),
            bind_group_layouts: &[Some(&bind_group_layout)],
            immediate_size: 0,
        });
        let attributes = [
            wgpu::VertexAttribute { format: wgpu::VertexFormat::Float32x3, offset: 0, shader_location: 0 },
            wgpu::VertexAttribute { format: wgpu::VertexFormat::Float32x3, offset: 12, shader_location: 1 },
            wgpu::VertexAttribute { format: wgpu::VertexFormat::Float32, offset: 24, shader_location: 2 },
        ];
        let pipeline = device.create_render_pipeline(&wgpu::RenderPipelineDescriptor {
            label: Some("burgeon mesh pipeline"),
            layout: Some(&layout),
            vertex: wgpu::VertexState {
                module: &shader,
                entry_point: Some("vs_main"),
                compilation_options: Default::default(),
                buffers: &[Some(wgpu::VertexBufferLayout {
                    array_stride: VERTEX_STRIDE,
                    step_mode: wgpu::VertexStepMode::Vertex,
                    attributes: &attributes,
                })],
            },
            primitive: wgpu::PrimitiveState {
                topology: wgpu::PrimitiveTopology::TriangleList,
                front_face: wgpu::FrontFace::Ccw,
                cull_mode: None,
                ..Default::default()
            },
            depth_stencil: Some(wgpu::DepthStencilState {
                format: DEPTH_FORMAT,
                depth_write_enabled: Some(true),
                depth_compare: Some(wgpu::CompareFunction::Less),
                stencil: Default::default(),
                bias: Default::default(),
            }),
            multisample: wgpu::MultisampleState { count: sample_count, mask: !0, alpha_to_coverage_enabled: false },
            fragment: Some(wgpu::FragmentState {
                module: &shader,
                entry_point: Some("fs_main"),
                compilation_options: Default::default(),
                targets: &[Some(wgpu::ColorTargetState { format, blend: None, write_mask: wgpu::ColorWrites::ALL })],
            }),
            multiview_mask: None,
            cache: None,
        });
        let uniforms = device.create_buffer(&wgpu::BufferDescriptor {
            label: Some("burgeon mesh uniforms"),
            size: (UNIFORM_FLOATS * 4) as u64,
            usage: wgpu::BufferUsages::UNIFORM | wgpu::BufferUsages::COPY_DST,
            mapped_at_creation: false,
        });
        let bind_group = device.create_bind_group(&wgpu::BindGroupDescriptor {
            label: Some("burgeon mesh uniforms"),
            layout: &bind_group_layout,
            entries: &[wgpu::BindGroupEntry { binding: 0, resource: uniforms.as_entire_binding() }],
        });
        Self { format, sample_count, pipeline, uniforms, bind_group, mesh: None, targets: None }
    }

    /// The colour format of the output texture.
    pub fn format(&self) -> wgpu::TextureFormat {
        self.format
    }

    /// The MSAA sample count.
    pub fn sample_count(&self) -> u32 {
        self.sample_count
    }

    /// Uploads `mesh` (unindexed, three vertices per triangle, for the wireframe's barycentric coordinates),
    /// replacing the previous one; the vertex buffer is reused when it is large enough.
    pub fn set_mesh(&mut self, device: &wgpu::Device, queue: &wgpu::Queue, mesh: &RenderMesh) {
        // Scalars go up relative to their minimum so that f32 keeps their differences (e.g. 1000.001 … 1000.002).
        let scalar_range = mesh.scalar_range();
        let offset = scalar_range.map_or(0.0, |(lo, _)| lo);
        let mut data: Vec<u8> = Vec::with_capacity(mesh.indices.len() * 3 * VERTEX_STRIDE as usize);
        for t in &mesh.indices {
            for &v in t {
                let v = v as usize;
                let (p, n) = (mesh.positions[v], mesh.normals[v]);
                let s = mesh.scalar.as_ref().map_or(0.0, |s| (s[v] - offset) as f32);
                for f in [p.x, p.y, p.z, n.x, n.y, n.z, s] {
                    data.extend_from_slice(&f.to_le_bytes());
                }
            }
        }
        let size = (data.len() as u64).max(VERTEX_STRIDE);
        let reuse = self.mesh.take().map(|m| m.buffer).filter(|b| b.size() >= size);
        let buffer = reuse.unwrap_or_else(|| {
            device.create_buffer(&wgpu::BufferDescriptor {
                label: Some("burgeon mesh vertices"),
                size,
                usage: wgpu::BufferUsages::VERTEX | wgpu::BufferUsages::COPY_DST,
                mapped_at_creation: false,
            })
        });
        queue.write_buffer(&buffer, 0, &data);
        self.mesh = Some(GpuMesh {
            buffer,
            vertex_count: (mesh.indices.len() * 3) as u32,
            bounds: mesh.bounds,
            scalar_range,
            scalar_offset: offset,
            has_scalar: mesh.scalar.is_some(),
        });
    }

    /// The output texture of the last [`MeshPipeline::draw`] (single-sampled, the pipeline's format).
    pub fn output_texture(&self) -> Option<&wgpu::Texture> {
        self.targets.as_ref().map(|t| &t.color)
    }

    /// A view of [`MeshPipeline::output_texture`] (e.g. to register with `egui_wgpu::Renderer`).
    pub fn output_view(&self) -> Option<&wgpu::TextureView> {
        self.targets.as_ref().map(|t| &t.color_view)
    }

    /// Records a render pass that clears to `opts.background` and draws the mesh given to
    /// [`MeshPipeline::set_mesh`] into the output texture of `opts.width × opts.height` (recreated when the size
    /// changes), with `opts`' camera (or the automatic framing), colour map and wireframe. The caller submits
    /// `encoder`.
    ///
    /// # Errors
    /// [`RenderError::Size`] for a zero size or one over the device's limit; [`RenderError::Mesh`] when no mesh
    /// was set; [`RenderError::ColorMap`] for a colour map on a mesh without a scalar or with a bad range.
    pub fn draw(
        &mut self,
        device: &wgpu::Device,
        queue: &wgpu::Queue,
        encoder: &mut wgpu::CommandEncoder,
        opts: &RenderOptions,
    ) -> Result<DrawInfo, RenderError> {
        let max = device.limits().max_texture_dimension_2d;
        let (width, height) = (opts.width, opts.height);
        if width == 0 || height == 0 || width > max || height > max {
            return Err(RenderError::Size { width, height, max });
        }
        let mesh = self.mesh.as_ref().ok_or_else(|| RenderError::Mesh("no mesh was uploaded".into()))?;
        let camera = opts.camera_for(&mesh.bounds);
        let range = match &opts.color_map {
            Some(_) if !mesh.has_scalar => {
                return Err(RenderError::ColorMap("the mesh has no per-vertex property to map".into()));
            }
            Some(map) => Some((map.resolve_range(mesh.scalar_range)?, map.palette)),
            None => None,
        };
        let radius = mesh.bounds.radius() + (mesh.bounds.center() - camera.target).length();
        let shifted = range.map(|((lo, hi), p)| ((lo - mesh.scalar_offset, hi - mesh.scalar_offset), p));
        let uniforms = uniform_bytes(&camera, opts, radius, shifted, self.format.is_srgb());
        queue.write_buffer(&self.uniforms, 0, &uniforms);
        self.ensure_targets(device, width, height);
        let (mesh, targets) = match (&self.mesh, &self.targets) {
            (Some(m), Some(t)) => (m, t),
            _ => return Err(RenderError::Mesh("no mesh was uploaded".into())),
        };
        let clear = background_color(opts.background, self.format.is_srgb());
        let (view, resolve) = match &targets.msaa_view {
            Some(msaa) => (msaa, Some(&targets.color_view)),
            None => (&targets.color_view, None),
        };
        {
            let mut pass = encoder.begin_render_pass(&wgpu::RenderPassDescriptor {
                label: Some("burgeon mesh pass"),
                color_attachments: &[Some(wgpu::RenderPassColorAttachment {
                    view,
                    depth_slice: None,
                    resolve_target: resolve,
                    ops: wgpu::Operations {
                        load: wgpu::LoadOp::Clear(clear),
                        store: if resolve.is_some() { wgpu::StoreOp::Discard } else { wgpu::StoreOp::Store },
                    },
                })],
                depth_stencil_attachment: Some(wgpu::RenderPassDepthStencilAttachment {
                    view: &targets.depth_view,
                    depth_ops: Some(wgpu::Operations { load: wgpu::LoadOp::Clear(1.0), store: wgpu::StoreOp::Discard }),
                    stencil_ops: None,
                }),
                timestamp_writes: None,
                occlusion_query_set: None,
                multiview_mask: None,
            });
            pass.set_pipeline(&self.pipeline);
            pass.set_bind_group(0, &self.bind_group, &[]);
            pass.set_vertex_buffer(0, mesh.buffer.slice(..));
            pass.draw(0..mesh.vertex_count, 0..1);
        }
        Ok(DrawInfo { camera, range: range.map(|(r, _)| r) })
    }

    fn ensure_targets(&mut self, device: &wgpu::Device, width: u32, height: u32) {
        if self.targets.as_ref().is_some_and(|t| t.size == (width, height)) {
            return;
        }
        let size = wgpu::Extent3d { width, height, depth_or_array_layers: 1 };
        let texture = |label, format, samples, usage| {
            device.create_texture(&wgpu::TextureDescriptor {
                label: Some(label),
                size,
                mip_level_count: 1,
                sample_count: samples,
                dimension: wgpu::TextureDimension::D2,
                format,
                usage,
                view_formats: &[],
            })
        };
        let color = texture(
            "burgeon mesh colour",
            self.format,
            1,
            wgpu::TextureUsages::RENDER_ATTACHMENT
                | wgpu::TextureUsages::TEXTURE_BINDING
                | wgpu::TextureUsages::COPY_SRC,
        );
        let msaa_view = (self.sample_count > 1).then(|| {
            texture("burgeon mesh msaa", self.format, self.sample_count, wgpu::TextureUsages::RENDER_ATTACHMENT)
                .create_view(&Default::default())
        });
        let depth_view =
            texture("burgeon mesh depth", DEPTH_FORMAT, self.sample_count, wgpu::TextureUsages::RENDER_ATTACHMENT)
                .create_view(&Default::default());
        let color_view = color.create_view(&Default::default());
        self.targets = Some(Targets { size: (width, height), color, color_view, msaa_view, depth_view });
    }
}

/// sRGB 8-bit to linear: `((c + 0.055)/1.055)^2.4`, or `c/12.92` below 0.04045.
pub fn srgb_to_linear(c: u8) -> f64 {
    let c = f64::from(c) / 255.0;
    if c <= 0.04045 { c / 12.92 } else { ((c + 0.055) / 1.055).powf(2.4) }
}

/// The clear colour for `background` in a target whose format is sRGB (`srgb`: the clear value is linear) or
/// not (the value is stored as given).
fn background_color(background: [u8; 4], srgb: bool) -> wgpu::Color {
    let ch = |c: u8| if srgb { srgb_to_linear(c) } else { f64::from(c) / 255.0 };
    wgpu::Color {
        r: ch(background[0]),
        g: ch(background[1]),
        b: ch(background[2]),
        a: f64::from(background[3]) / 255.0,
    }
}

fn uniform_bytes(
    camera: &Camera,
    opts: &RenderOptions,
    radius: f64,
    color_map: Option<((f64, f64), Palette)>,
    srgb_target: bool,
) -> Vec<u8> {
    let mut f: Vec<f32> = Vec::with_capacity(UNIFORM_FLOATS);
    f.extend_from_slice(&camera.view_projection(opts.aspect(), radius).to_cols_array());
    f.extend_from_slice(&camera.view_matrix().as_mat4().to_cols_array());
    let rgb = |c: [u8; 3]| [f32::from(c[0]) / 255.0, f32::from(c[1]) / 255.0, f32::from(c[2]) / 255.0, 1.0];
    f.extend_from_slice(&rgb(RenderOptions::DEFAULT_FRONT));
    f.extend_from_slice(&rgb(RenderOptions::DEFAULT_BACK));
    let (lo, inv, on, palette) = match color_map {
        Some(((lo, hi), p)) => (lo as f32, (1.0 / (hi - lo)) as f32, 1.0, p),
        None => (0.0, 1.0, 0.0, Palette::Viridis),
    };
    f.extend_from_slice(&[lo, inv, on, if srgb_target { 0.0 } else { 1.0 }]);
    let keys = palette.keys();
    f.extend_from_slice(&[if opts.wireframe { 1.0 } else { 0.0 }, keys.len() as f32, RenderOptions::SPECULAR, 0.0]);
    for i in 0..Palette::MAX_KEYS {
        let k = keys.get(i).copied().unwrap_or([0, 0, 0]);
        f.extend_from_slice(&rgb(k));
    }
    debug_assert_eq!(f.len(), UNIFORM_FLOATS);
    f.iter().flat_map(|x| x.to_le_bytes()).collect()
}
