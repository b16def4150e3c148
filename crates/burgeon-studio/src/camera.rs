//! The viewport's orbit camera: plain code (no GUI types), so orbit, pan, zoom, frame-all and picking rays are
//! unit-tested.
//!
//! The camera looks at `target` from `distance` away, in the direction given by `azimuth` (degrees from +Z
//! towards +X) and `elevation` (degrees above the ground plane), +Y up — the conventions of
//! [`burgeon_render::view_direction`], so the default view is the one `burgeon render` draws.

use burgeon_render::{Bounds, Camera, view_direction};
use glam::DVec3;

/// An orbit camera around a target point.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct OrbitCamera {
    /// The point looked at (the centre of the view and of the orbit).
    pub target: DVec3,
    /// Distance from the eye to the target (> 0).
    pub distance: f64,
    /// Azimuth in degrees, from +Z towards +X.
    pub azimuth: f64,
    /// Elevation in degrees, clamped to ±89.
    pub elevation: f64,
    /// Vertical field of view in degrees.
    pub fov_y_deg: f64,
}

impl Default for OrbitCamera {
    fn default() -> Self {
        Self {
            target: DVec3::ZERO,
            distance: 4.0,
            azimuth: Camera::DEFAULT_AZIMUTH_DEG,
            elevation: Camera::DEFAULT_ELEVATION_DEG,
            fov_y_deg: Camera::DEFAULT_FOV_Y_DEG,
        }
    }
}

impl OrbitCamera {
    /// Degrees of orbit per pixel of drag.
    pub const ORBIT_DEG_PER_PX: f64 = 0.4;
    /// Largest elevation (degrees), short of the poles where "up" degenerates.
    pub const MAX_ELEVATION: f64 = 89.0;

    /// The eye position.
    pub fn eye(&self) -> DVec3 {
        self.target + self.distance * view_direction(self.azimuth, self.elevation)
    }

    /// The renderer's camera for this orbit.
    pub fn camera(&self) -> Camera {
        Camera { eye: self.eye(), target: self.target, up: DVec3::Y, fov_y_deg: self.fov_y_deg }
    }

    /// The orbit whose [`OrbitCamera::camera`] is `c` (up +Y): the inverse of `camera`, to rounding. The overlay
    /// of the image view projects with it the camera an image was drawn with.
    pub fn from_camera(c: &Camera) -> Self {
        let offset = c.eye - c.target;
        let distance = offset.length().max(1e-4);
        let dir = offset / distance;
        Self {
            target: c.target,
            distance,
            // view_direction(az, el) = (cos el sin az, sin el, cos el cos az).
            azimuth: dir.x.atan2(dir.z).to_degrees().rem_euclid(360.0),
            elevation: dir.y.clamp(-1.0, 1.0).asin().to_degrees().clamp(-Self::MAX_ELEVATION, Self::MAX_ELEVATION),
            fov_y_deg: c.fov_y_deg,
        }
    }

    /// Orbits by a drag of `(dx, dy)` pixels: right turns the view to the right around the target, down tilts
    /// it to look from higher up.
    pub fn orbit(&mut self, dx: f64, dy: f64) {
        self.azimuth = (self.azimuth - dx * Self::ORBIT_DEG_PER_PX).rem_euclid(360.0);
        self.elevation =
            (self.elevation + dy * Self::ORBIT_DEG_PER_PX).clamp(-Self::MAX_ELEVATION, Self::MAX_ELEVATION);
    }

    /// Pans by a drag of `(dx, dy)` pixels in a viewport `height` pixels tall: the point under the cursor at the
    /// target's depth follows the cursor.
    pub fn pan(&mut self, dx: f64, dy: f64, height: f64) {
        let (right, up) = self.screen_axes();
        let per_px = 2.0 * self.distance * (0.5 * self.fov_y_deg.to_radians()).tan() / height.max(1.0);
        self.target += (-dx * right + dy * up) * per_px;
    }

    /// Zooms by `factor` (> 1 moves closer), keeping the target.
    pub fn zoom(&mut self, factor: f64) {
        if factor.is_finite() && factor > 0.0 {
            self.distance = (self.distance / factor).clamp(1e-4, 1e6);
        }
    }

    /// Frames `bounds` (the bounding sphere fills the view as in `burgeon render`), keeping the direction of
    /// view.
    pub fn frame_all(&mut self, bounds: &Bounds, aspect: f64) {
        let c = Camera::frame(bounds, view_direction(self.azimuth, self.elevation), aspect);
        self.target = c.target;
        self.distance = (c.eye - c.target).length().max(1e-4);
        self.fov_y_deg = c.fov_y_deg;
    }

    /// Unit vectors of the screen's right and up directions in world space.
    pub fn screen_axes(&self) -> (DVec3, DVec3) {
        let forward = (self.target - self.eye()).normalize_or(DVec3::NEG_Z);
        let right = forward.cross(DVec3::Y).normalize_or(DVec3::X);
        let up = right.cross(forward);
        (right, up)
    }

    /// The picking ray through the pixel `(x, y)` (from the top-left corner) of a `width × height` viewport:
    /// `(origin, unit direction)`, origin at the eye.
    pub fn ray(&self, x: f64, y: f64, width: f64, height: f64) -> (DVec3, DVec3) {
        let (w, h) = (width.max(1.0), height.max(1.0));
        let ndc_x = 2.0 * x / w - 1.0;
        let ndc_y = 1.0 - 2.0 * y / h;
        let tan = (0.5 * self.fov_y_deg.to_radians()).tan();
        let forward = (self.target - self.eye()).normalize_or(DVec3::NEG_Z);
        let (right, up) = self.screen_axes();
        let dir = forward + right * (ndc_x * tan * w / h) + up * (ndc_y * tan);
        (self.eye(), dir.normalize())
    }

    /// Where the world point `p` lands in a `width × height` viewport, in pixels from the top-left corner, or
    /// `None` behind the eye.
    pub fn project(&self, p: DVec3, width: f64, height: f64) -> Option<(f64, f64)> {
        let forward = (self.target - self.eye()).normalize_or(DVec3::NEG_Z);
        let (right, up) = self.screen_axes();
        let d = p - self.eye();
        let z = d.dot(forward);
        if z <= 1e-9 {
            return None;
        }
        let tan = (0.5 * self.fov_y_deg.to_radians()).tan();
        let (w, h) = (width.max(1.0), height.max(1.0));
        let ndc_x = d.dot(right) / (z * tan * w / h);
        let ndc_y = d.dot(up) / (z * tan);
        Some(((ndc_x + 1.0) * 0.5 * w, (1.0 - ndc_y) * 0.5 * h))
    }

    /// The world-space length of one pixel at the depth of point `p` (for drawing radii on screen).
    pub fn pixel_size_at(&self, p: DVec3, height: f64) -> f64 {
        let forward = (self.target - self.eye()).normalize_or(DVec3::NEG_Z);
        let z = (p - self.eye()).dot(forward).max(1e-9);
        2.0 * z * (0.5 * self.fov_y_deg.to_radians()).tan() / height.max(1.0)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn close(a: DVec3, b: DVec3, tol: f64) -> bool {
        (a - b).length() < tol
    }

    #[test]
    fn from_camera_inverts_camera() {
        for (azimuth, elevation) in [(0.0, 0.0), (35.0, 20.0), (200.0, -60.0), (359.0, 89.0)] {
            let c =
                OrbitCamera { target: DVec3::new(0.3, -1.0, 2.0), distance: 3.5, azimuth, elevation, fov_y_deg: 40.0 };
            let back = OrbitCamera::from_camera(&c.camera());
            assert!(close(back.eye(), c.eye(), 1e-12) && back.target == c.target, "{c:?} -> {back:?}");
            assert!((back.distance - c.distance).abs() < 1e-12 && back.fov_y_deg == c.fov_y_deg, "{back:?}");
            let p = DVec3::new(1.0, 0.5, -0.25);
            let (a, b) = (c.project(p, 800.0, 600.0).unwrap(), back.project(p, 800.0, 600.0).unwrap());
            assert!((a.0 - b.0).abs() < 1e-9 && (a.1 - b.1).abs() < 1e-9, "{a:?} against {b:?}");
        }
    }

    #[test]
    fn the_centre_ray_points_at_the_target() {
        let c = OrbitCamera { target: DVec3::new(0.3, -0.2, 0.1), ..OrbitCamera::default() };
        let (o, d) = c.ray(400.0, 300.0, 800.0, 600.0);
        assert!(close(o, c.eye(), 1e-12));
        assert!(close(o + d * c.distance, c.target, 1e-9));
    }

    #[test]
    fn rays_and_projection_agree_with_the_renderer() {
        let c = OrbitCamera { azimuth: 70.0, elevation: -20.0, distance: 3.0, ..OrbitCamera::default() };
        let cam = c.camera();
        for p in [DVec3::new(0.2, 0.5, -0.3), DVec3::new(-0.6, 0.1, 0.4), DVec3::ZERO] {
            let (x, y) = c.project(p, 640.0, 480.0).expect("in front");
            let (rx, ry) = cam.project(p, 640, 480, 1.0).expect("in front");
            assert!((x - rx).abs() < 1e-6 && (y - ry).abs() < 1e-6, "({x}, {y}) vs the renderer's ({rx}, {ry})");
            let (o, d) = c.ray(x, y, 640.0, 480.0);
            let t = (p - o).dot(d);
            assert!(close(o + t * d, p, 1e-9), "the ray through the projection passes through the point");
        }
    }

    #[test]
    fn orbit_keeps_the_distance_and_clamps_the_elevation() {
        let mut c = OrbitCamera::default();
        c.orbit(100.0, 0.0);
        assert!((c.azimuth - (35.0 - 40.0_f64).rem_euclid(360.0)).abs() < 1e-12);
        assert!(((c.eye() - c.target).length() - c.distance).abs() < 1e-12);
        c.orbit(0.0, 1e6);
        assert_eq!(c.elevation, OrbitCamera::MAX_ELEVATION);
    }

    #[test]
    fn pan_moves_the_point_under_the_cursor_with_it() {
        let mut c = OrbitCamera::default();
        let before = c.project(c.target, 800.0, 600.0).expect("front");
        let p = c.target;
        c.pan(50.0, -20.0, 600.0);
        let (x, y) = c.project(p, 800.0, 600.0).expect("front");
        assert!((x - (before.0 + 50.0)).abs() < 1e-6 && (y - (before.1 - 20.0)).abs() < 1e-6, "({x}, {y})");
    }

    #[test]
    fn zoom_and_frame_all() {
        let mut c = OrbitCamera::default();
        c.zoom(2.0);
        assert!((c.distance - 2.0).abs() < 1e-12);
        c.zoom(0.0);
        assert!((c.distance - 2.0).abs() < 1e-12, "a bad factor is ignored");
        let b = Bounds { min: DVec3::new(9.0, 9.0, 9.0), max: DVec3::new(11.0, 11.0, 11.0) };
        c.frame_all(&b, 1.5);
        assert!(close(c.target, DVec3::splat(10.0), 1e-12));
        let framed = Camera::frame(&b, view_direction(c.azimuth, c.elevation), 1.5);
        assert!(close(c.eye(), framed.eye, 1e-9), "the same framing as burgeon render");
    }
}
