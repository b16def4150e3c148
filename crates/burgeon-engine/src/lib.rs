//! # burgeon-engine
//!
//! The growth engine of Burgeon, after Combaz & Neyret, *Semi-interactive morphogenesis* (SMI 2006), "the paper".
//! A triangle mesh carries a virtual **reference state** (rest edge lengths `l̄_e`, rest mean curvatures `κ̄_v`,
//! §2); growth sources expand it over time through expansion tensors `(D1, D2, θ)` (§3.1); a quasi-static solver
//! minimises membrane + bending + pressure energy (§3.2, §3.3) so the real surface follows; the mesh is remeshed
//! as it grows.
//!
//! Modules:
//! * [`material`]: physical constants `E, ν, h` and the stiffnesses they give;
//! * [`energy`]: the three energy terms (small per-element kernels), attachments, and their assembler;
//! * [`attachments`]: held vertices (point, line, plane; hard or soft; moving targets) as scenes give them;
//! * [`growth`]: expansion tensors, activation `I(t)`, edge growth, rest curvature, plasticity;
//! * [`kernel`]: influence kernels `w(x)` of the growing tools;
//! * [`paint`]: hot surfaces (§4.3): the per-vertex painted layer and brush strokes (with eraser, orientation);
//! * [`texture`]: expansion textures (§4.3): PNG images through planar / cylindrical / spherical projections;
//! * [`interpolate`]: cotangent Laplacian, Laplace interpolation, implicit diffusion and tensor interpolation (§4.3);
//! * [`remesh`]: split / collapse / flip keeping edges within `[l_min, l_max]`;
//! * [`tools`]: surface anchors, hot spots (§4.1) and hot curves (§4.2);
//! * [`sim`]: the clock and the growth → plasticity → remesh → solve loop;
//! * [`scene`]: the TOML scene format; [`run`]: batch runs that write frames, final meshes and a summary;
//! * [`session`]: modelling sessions (the studio's GUI-free command layer): edits, undo/redo, timeline, saving.

pub mod attachments;
pub mod contact;
pub mod energy;
pub mod growth;
pub mod interpolate;
pub mod kernel;
pub mod material;
pub mod paint;
pub mod remesh;
pub mod run;
pub mod scene;
pub mod session;
pub mod sim;
pub mod texture;
pub mod tools;

pub use scene::Scene;
pub use sim::{EngineError, SimConfig, Simulation};
