//! Which renderer draws the window: wgpu with the 3D view as a paint callback ([`crate::gpu`]) where there is a
//! GPU, glow with the 3D view as an image ([`crate::image_view`]) on a software rasteriser.
//!
//! On Mesa's llvmpipe (2 cores, no GPU) the studio's idle frame at 1280 × 800 took 65–99 ms through wgpu and
//! 25 ms through glow, with the same 3D view: the window is mostly egui's pixels, and egui's wgpu shader costs
//! llvmpipe about 2.5× what its GL shader does (README, "Redrawing and frame time"). With a GPU, wgpu is the
//! better path (no readback, the paint callback draws in the window's pass).

use std::fmt;
use std::str::FromStr;

use burgeon_render::{OffscreenRenderer, wgpu};

/// The window's renderer (`burgeon-studio --renderer`).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum Renderer {
    /// wgpu where the best adapter is a GPU, glow where it is a software rasteriser or there is none.
    #[default]
    Auto,
    /// eframe's wgpu renderer and the paint-callback 3D view.
    Wgpu,
    /// eframe's glow (OpenGL) renderer and the image 3D view.
    Glow,
}

impl Renderer {
    /// The renderer to open the window with (`Wgpu` or `Glow`) and why. `Auto` opens a headless wgpu adapter the
    /// way the offscreen renderer does (honouring `WGPU_BACKEND`) and looks at its device type.
    pub fn resolve(self) -> (Renderer, String) {
        match self {
            Self::Wgpu => (Self::Wgpu, "asked for".into()),
            Self::Glow => (Self::Glow, "asked for".into()),
            Self::Auto => match OffscreenRenderer::with_msaa(false) {
                Ok(r) => {
                    let info = r.adapter_info();
                    if info.device_type == wgpu::DeviceType::Cpu {
                        (Self::Glow, format!("the adapter, {}, is a software rasteriser", info.name))
                    } else {
                        (Self::Wgpu, format!("the adapter is {} ({:?})", info.name, info.device_type))
                    }
                }
                Err(e) => (Self::Glow, format!("no wgpu adapter ({e})")),
            },
        }
    }
}

impl fmt::Display for Renderer {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(match self {
            Self::Auto => "auto",
            Self::Wgpu => "wgpu",
            Self::Glow => "glow",
        })
    }
}

impl FromStr for Renderer {
    type Err = String;

    fn from_str(s: &str) -> Result<Self, Self::Err> {
        match s {
            "auto" => Ok(Self::Auto),
            "wgpu" => Ok(Self::Wgpu),
            "glow" | "gl" => Ok(Self::Glow),
            _ => Err(format!("unknown renderer {s:?} (expected auto, wgpu or glow)")),
        }
    }
}
