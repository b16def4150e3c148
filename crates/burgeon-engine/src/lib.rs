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

/// `e` and its causes as one line, `outer: inner: …`, for a person to read (the CLI's messages, the studio's status
/// line). The typed errors keep the operating system's report in [`std::error::Error::source`] (an unreadable mesh
/// displays as "I/O error on PATH" alone); a cause whose text the message already holds is not repeated.
pub fn error_text(e: &dyn std::error::Error) -> String {
    let mut text = e.to_string();
    let mut cause = e.source();
    while let Some(c) = cause {
        let m = c.to_string();
        if !text.contains(&m) {
            text.push_str(": ");
            text.push_str(&m);
        }
        cause = c.source();
    }
    text
}

#[cfg(test)]
mod error_text_tests {
    #[test]
    fn error_text_adds_the_systems_reason_once() {
        let missing = std::env::temp_dir().join("burgeon-error-text-test-no-such-file.obj");
        let reason = std::fs::read(&missing).expect_err("missing").to_string();
        let e = burgeon_mesh::io::read_mesh_file(&missing).expect_err("missing");
        assert!(!e.to_string().contains(&reason), "the message alone now holds the reason: update the doc");
        let text = super::error_text(&e);
        assert!(text.starts_with(&e.to_string()), "{text}");
        assert_eq!(text.matches(&reason).count(), 1, "{text}");
        // A cause already in the message is not repeated.
        let texture = crate::texture::TextureError::Read {
            path: missing.clone(),
            source: std::fs::read(&missing).expect_err("missing"),
        };
        assert_eq!(super::error_text(&texture).matches(&reason).count(), 1, "{}", super::error_text(&texture));
    }
}
