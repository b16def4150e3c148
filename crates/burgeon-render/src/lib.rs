//! # burgeon-render
//!
//! Offscreen rendering of Burgeon meshes with [`wgpu`], with no window: it runs on Mesa's llvmpipe (GL/EGL or
//! Vulkan lavapipe) on a machine without a GPU and on a real GPU elsewhere. The studio app shares the drawing
//! code through [`MeshPipeline`], which takes the device, queue and command encoder from outside (an
//! `egui_wgpu` paint callback's `prepare`).
//!
//! * Device-independent data: [`RenderMesh`] (f32 positions, area-weighted normals, indices, an optional
//!   per-vertex scalar), [`Bounds`], [`Camera`] (set explicitly or framed with [`Camera::frame`]),
//!   [`ColorMap`] and [`Palette`], [`RenderOptions`].
//! * GPU: [`MeshPipeline`] (upload with [`MeshPipeline::set_mesh`], record with [`MeshPipeline::draw`] into its
//!   own colour + depth textures) and [`OffscreenRenderer`], which owns a headless device and returns an
//!   [`image::RgbaImage`].
//! * CPU compositing: [`legend::draw_legend`] (a colour bar with value labels in a built-in bitmap [`font`]),
//!   [`contact_sheet`] (a grid of labelled frames like the paper's framed sequences) and [`write_png`]
//!   (atomic, through [`burgeon_mesh::io::write_atomic`]).
//!
//! Shading (linear light, then sRGB): a key light from the upper left with wrapped Lambert
//! `max(0, (n·l + ¼) / (1 + ¼))`, a fill light from the lower right with half-Lambert `((n·l)/2 + ½)²`, both fixed
//! to the camera, and a hemisphere ambient `mix(0.6, 1, (n_y + 1)/2)` on the world's +Y (the engine's vertical):
//! `L = 0.85 key + 0.22 fill + 0.16 sky`, never black. Faces are two-sided: back faces are shaded with the flipped
//! normal and a different tint (a warmer clay instead of the front's sage; 85 % of the mapped colour under a
//! colour map). Without a colour map the key adds a faint specular highlight.
//!

pub mod camera;
pub mod colormap;
pub mod error;
pub mod font;
pub mod legend;
pub mod mesh;
pub mod offscreen;
pub mod pipeline;
pub mod sheet;

pub use camera::{Bounds, Camera, view_direction};
pub use colormap::{ColorMap, Palette};
pub use error::RenderError;
pub use mesh::RenderMesh;
pub use offscreen::OffscreenRenderer;
pub use pipeline::{MeshPipeline, RenderOptions};
pub use sheet::{contact_sheet, write_png};

/// Re-export of the `wgpu` this crate is built against (the one `egui-wgpu` 0.37 uses).
pub use wgpu;
