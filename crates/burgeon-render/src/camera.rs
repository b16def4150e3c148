//! Cameras and bounds: a look-at camera with a vertical field of view, framed automatically on a bounding
//! sphere when the scene sets none.
//!
//! The world's vertical is +Y, as in the engine (built-in disks and sheets lie in the XZ plane, cylinders
//! stand along +Y).

use glam::{DMat4, DVec3, Mat4};

/// An axis-aligned box, in `f64`.
#[derive(Copy, Clone, Debug, PartialEq)]
pub struct Bounds {
    /// Smallest corner.
    pub min: DVec3,
    /// Largest corner.
    pub max: DVec3,
}

impl Bounds {
    /// The box around `points`; a unit box around the origin when there are none.
    pub fn from_points(points: impl IntoIterator<Item = DVec3>) -> Self {
        let mut it = points.into_iter();
        let Some(first) = it.next() else {
            return Self { min: DVec3::splat(-1.0), max: DVec3::splat(1.0) };
        };
        it.fold(Self { min: first, max: first }, |b, p| Self { min: b.min.min(p), max: b.max.max(p) })
    }

    /// The smallest box holding both.
    pub fn union(&self, other: &Bounds) -> Bounds {
        Bounds { min: self.min.min(other.min), max: self.max.max(other.max) }
    }

    /// Centre of the box (and of its bounding sphere).
    pub fn center(&self) -> DVec3 {
        0.5 * (self.min + self.max)
    }

    /// Radius of the bounding sphere about [`Bounds::center`]: half the diagonal, at least `1e-9`.
    pub fn radius(&self) -> f64 {
        (0.5 * (self.max - self.min).length()).max(1e-9)
    }
}

/// The unit direction from the target to the eye for an azimuth and an elevation in degrees: azimuth from +Z
/// towards +X about the vertical +Y, elevation above the XZ plane:
/// `d = (cos el · sin az, sin el, cos el · cos az)`.
pub fn view_direction(azimuth_deg: f64, elevation_deg: f64) -> DVec3 {
    let (az, el) = (azimuth_deg.to_radians(), elevation_deg.to_radians());
    DVec3::new(el.cos() * az.sin(), el.sin(), el.cos() * az.cos())
}

/// A perspective look-at camera.
#[derive(Copy, Clone, Debug, PartialEq)]
pub struct Camera {
    /// Eye position.
    pub eye: DVec3,
    /// The point looked at (the image centre).
    pub target: DVec3,
    /// Up direction (need not be orthogonal to the view direction; +Y by default).
    pub up: DVec3,
    /// Vertical field of view in degrees (default 30).
    pub fov_y_deg: f64,
}

impl Default for Camera {
    /// Looking at the origin from `view_direction(DEFAULT_AZIMUTH_DEG, DEFAULT_ELEVATION_DEG) · 4`, +Y up,
    /// 30° vertical field of view.
    fn default() -> Self {
        Self {
            eye: 4.0 * view_direction(Self::DEFAULT_AZIMUTH_DEG, Self::DEFAULT_ELEVATION_DEG),
            target: DVec3::ZERO,
            up: DVec3::Y,
            fov_y_deg: Self::DEFAULT_FOV_Y_DEG,
        }
    }
}

impl Camera {
    /// Default azimuth of automatic framing: a three-quarter view (degrees from +Z towards +X).
    pub const DEFAULT_AZIMUTH_DEG: f64 = 35.0;
    /// Default elevation of automatic framing: from above (degrees).
    pub const DEFAULT_ELEVATION_DEG: f64 = 30.0;
    /// Default vertical field of view (degrees).
    pub const DEFAULT_FOV_Y_DEG: f64 = 30.0;
    /// Fraction of the smaller half-angle of view that the framed bounding sphere fills.
    pub const FRAME_FILL: f64 = 0.9;

    /// The default view direction of automatic framing: three-quarters from above.
    pub fn default_view_direction() -> DVec3 {
        view_direction(Self::DEFAULT_AZIMUTH_DEG, Self::DEFAULT_ELEVATION_DEG)
    }

    /// Frames the bounding sphere of `bounds` (centre `c`, radius `r`) seen from `view_dir` (target to eye; the
    /// default is [`Camera::default_view_direction`]) in an image of width/height `aspect`: target `c`, eye
    /// `c + d · view_dir` at the distance `d = r / sin(α · FRAME_FILL)` where the sphere fills the smaller half
    /// angle `α = min(fov_y, fov_x) / 2`; +Y up, 30° vertical field of view.
    pub fn frame(bounds: &Bounds, view_dir: DVec3, aspect: f64) -> Camera {
        let dir = view_dir.try_normalize().unwrap_or_else(Self::default_view_direction);
        let fov_y = Self::DEFAULT_FOV_Y_DEG.to_radians();
        let aspect = if aspect.is_finite() && aspect > 0.0 { aspect } else { 1.0 };
        let fov_x = 2.0 * ((0.5 * fov_y).tan() * aspect).atan();
        let half = 0.5 * fov_y.min(fov_x) * Self::FRAME_FILL;
        let dist = bounds.radius() / half.sin();
        let c = bounds.center();
        Camera { eye: c + dist * dir, target: c, up: DVec3::Y, fov_y_deg: Self::DEFAULT_FOV_Y_DEG }
    }

    /// The right-handed view matrix (world to camera, camera looking down −Z). When `up` is (nearly) parallel
    /// to the view direction, −Z and then +X are tried as up instead.
    pub fn view_matrix(&self) -> DMat4 {
        let forward = (self.target - self.eye).try_normalize().unwrap_or(DVec3::NEG_Z);
        let up = [self.up, DVec3::NEG_Z, DVec3::X]
            .into_iter()
            .find(|u| u.try_normalize().is_some_and(|u| u.cross(forward).length() > 1e-6))
            .unwrap_or(DVec3::Y);
        glam::dcamera::rh::view::look_to_mat4(self.eye, forward, up)
    }

    /// The perspective projection (depth 0..1, as wgpu wants) for an image of width/height `aspect`, with near
    /// and far planes that hold a sphere of `radius` about the target: `near = max(d − 1.5 r, d / 1000)`,
    /// `far = d + 1.5 r` with `d = |eye − target|`.
    pub fn projection_matrix(&self, aspect: f64, radius: f64) -> DMat4 {
        let d = (self.eye - self.target).length().max(1e-9);
        let r = radius.max(1e-9);
        let near = (d - 1.5 * r).max(d / 1000.0).max(1e-6);
        let far = (d + 1.5 * r).max(near * 2.0);
        let fov = self.fov_y_deg.clamp(1.0, 170.0).to_radians();
        glam::dcamera::rh::proj::directx::perspective(fov, aspect.max(1e-6), near, far)
    }

    /// `projection · view` in `f32` for the GPU.
    pub fn view_projection(&self, aspect: f64, radius: f64) -> Mat4 {
        (self.projection_matrix(aspect, radius) * self.view_matrix()).as_mat4()
    }

    /// Where the world point `p` lands in an image of `width × height` pixels: `(x, y)` from the top-left
    /// corner, in pixels, or `None` behind the eye.
    pub fn project(&self, p: DVec3, width: u32, height: u32, radius: f64) -> Option<(f64, f64)> {
        let aspect = f64::from(width) / f64::from(height.max(1));
        let clip = self.projection_matrix(aspect, radius) * self.view_matrix() * p.extend(1.0);
        if clip.w <= 0.0 {
            return None;
        }
        let ndc = clip.truncate() / clip.w;
        Some(((ndc.x + 1.0) * 0.5 * f64::from(width), (1.0 - ndc.y) * 0.5 * f64::from(height)))
    }
}
