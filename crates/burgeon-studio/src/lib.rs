//! # burgeon-studio
//!
//! The interactive growth modeller of Burgeon: the paper's modelling session in which the user places hot
//! spots, draws hot curves and paints growth on a surface *while it grows* (Combaz & Neyret 2006, abstract and
//! §4). The window is an `eframe` app drawn with wgpu (glow on a software rasteriser); every gesture becomes a command of the GUI-free session
//! layer ([`burgeon_engine::session`]), the one scene files use, so behaviour is tested without a window.
//!
//! * [`app`]: the window ([`StudioApp`], one struct rebuilt every frame), tools, panels, bindings;
//! * [`camera`]: the orbit camera and picking rays (plain code, unit-tested);
//! * [`gpu`]: the 3D view as an `egui_wgpu` paint callback on [`burgeon_render::MeshPipeline`] (wgpu window);
//! * [`image_view`]: the 3D view as an image from a render thread (glow window, on a software rasteriser);
//! * [`renderer`]: which of the two the window uses ([`Renderer`], `--renderer`);
//! * [`worker`]: the simulation thread and the snapshots ([`worker::View`]) it sends the UI.

pub mod app;
pub mod camera;
pub mod gpu;
pub mod image_view;
pub mod renderer;
pub mod worker;

pub use app::{Options, StudioApp, Tool, View3d};
pub use camera::OrbitCamera;
pub use renderer::Renderer;
pub use worker::{Request, View, Worker};
