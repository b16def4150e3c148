//! The error type of rendering.

/// Why rendering failed.
#[derive(Debug, thiserror::Error)]
pub enum RenderError {
    /// No graphics adapter could be found, neither a hardware one nor a software fallback.
    #[error(
        "no graphics adapter found ({tried}); install a Vulkan or OpenGL (EGL) driver, e.g. Mesa's llvmpipe, \
         or choose backends with WGPU_BACKEND=vulkan|gl"
    )]
    NoAdapter {
        /// What was tried and what the system reported.
        tried: String,
    },
    /// The adapter refused to create a device.
    #[error("cannot create a device on {adapter}: {message}")]
    Device {
        /// The adapter's name and backend.
        adapter: String,
        /// What wgpu reported.
        message: String,
    },
    /// The GPU reported an error while drawing or reading back (validation, out of memory, lost device).
    #[error("GPU error: {0}")]
    Gpu(String),
    /// The image size is zero or larger than the device allows.
    #[error("image size {width}×{height} is not supported (each side must be 1..={max})")]
    Size {
        /// Requested width in pixels.
        width: u32,
        /// Requested height in pixels.
        height: u32,
        /// The device's largest 2D texture side.
        max: u32,
    },
    /// The mesh cannot be drawn: no triangles, an index out of range, a non-finite coordinate, or a per-vertex
    /// property of the wrong length.
    #[error("cannot render mesh: {0}")]
    Mesh(String),
    /// A colour map setting is unusable (an empty or non-finite range).
    #[error("colour map: {0}")]
    ColorMap(String),
    /// Writing an image file failed; the target was left as it was.
    #[error("cannot write image {path}: {message}")]
    Write {
        /// The image file.
        path: std::path::PathBuf,
        /// What went wrong.
        message: String,
    },
}
