//! The canonical camera (DESIGN §2), shared by the host renderer and the
//! core's silhouette rasterizer so that a graph and its picture always agree.
//!
//! A pinhole with a 40° vertical field of view and a square image, looking
//! at the origin from elevation 15° on the +Z side, Y up. Objects vary by
//! yaw; the camera never moves. The distance is chosen so that a flat object
//! at the origin spanning [-HALF_EXTENT, HALF_EXTENT] fills 90% of the image,
//! which is the target of image-aligned normalisation. The margin below 1
//! keeps normalised coordinates inside the token range [-1, 1]³ even where
//! perspective and the 15° elevation stretch an object's front and bottom.

use glam::Vec3;

/// Vertical field of view, degrees.
pub const FOV_Y_DEG: f32 = 40.0;
/// Elevation of the camera above the horizon, degrees.
pub const ELEVATION_DEG: f32 = 15.0;
/// Fraction of the image the normalised object's bounding square spans.
pub const FILL: f32 = 0.9;
/// World half-extent, at the origin, of the 90% square the normalisation fills.
pub const HALF_EXTENT: f32 = 0.9;
/// Nearest depth that projects; anything closer is behind the camera.
pub const NEAR: f32 = 0.05;

/// A pinhole camera: eye, orthonormal basis and focal length in normalised
/// device units (`ndc = focal · lateral / depth`, ndc ∈ [-1, 1] across the
/// image).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Camera {
    /// Eye position.
    pub eye: Vec3,
    /// Image right.
    pub right: Vec3,
    /// Image up.
    pub up: Vec3,
    /// Viewing direction.
    pub forward: Vec3,
    /// `1 / tan(fov_y / 2)`.
    pub focal: f32,
}

/// A projected point: normalised device coordinates (x right, y up, both in
/// [-1, 1] inside the image) and depth along the view axis.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Projected {
    /// Horizontal NDC.
    pub x: f32,
    /// Vertical NDC.
    pub y: f32,
    /// Depth in front of the eye.
    pub depth: f32,
}

impl Camera {
    /// The canonical camera.
    pub fn canonical() -> Camera {
        let half = (FOV_Y_DEG * 0.5).to_radians();
        let focal = 1.0 / libm::tanf(half);
        // A flat object spanning ±HALF_EXTENT at the origin fills FILL of the image.
        let distance = focal * HALF_EXTENT / FILL;
        let el = ELEVATION_DEG.to_radians();
        let eye = Vec3::new(0.0, libm::sinf(el), libm::cosf(el)) * distance;
        let forward = (-eye).normalize();
        let right = forward.cross(Vec3::Y).normalize();
        let up = right.cross(forward);
        Camera {
            eye,
            right,
            up,
            forward,
            focal,
        }
    }

    /// Distance from the eye to the origin.
    pub fn distance(&self) -> f32 {
        self.eye.length()
    }

    /// Projects `p`; `None` when it is not in front of the near plane.
    pub fn project(&self, p: Vec3) -> Option<Projected> {
        let d = p - self.eye;
        let depth = d.dot(self.forward);
        // NaN depths fail this test too.
        if depth.is_nan() || depth < NEAR {
            return None;
        }
        Some(Projected {
            x: self.focal * d.dot(self.right) / depth,
            y: self.focal * d.dot(self.up) / depth,
            depth,
        })
    }

    /// Pixel coordinates (x right, y down, pixel centres at +0.5) of an NDC
    /// point in a `size`×`size` image.
    pub fn ndc_to_pixel(x: f32, y: f32, size: u32) -> (f32, f32) {
        let s = size as f32;
        ((x + 1.0) * 0.5 * s, (1.0 - y) * 0.5 * s)
    }

    /// Radius in NDC of a sphere of radius `r` at depth `depth` (small-angle).
    pub fn ndc_radius(&self, r: f32, depth: f32) -> f32 {
        self.focal * r / depth
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn origin_projects_to_the_centre_and_unit_square_fills_ninety_percent() {
        let cam = Camera::canonical();
        let o = cam.project(Vec3::ZERO).unwrap();
        assert!(o.x.abs() < 1e-6 && o.y.abs() < 1e-6);
        // A point HALF_EXTENT to the right at the origin's depth lands at FILL.
        let r = cam.project(cam.right * HALF_EXTENT).unwrap();
        assert!((r.x - FILL).abs() < 1e-5, "{}", r.x);
        assert!(cam.project(cam.eye - cam.forward).is_none());
        assert!(cam.up.y > 0.9 && cam.forward.z < 0.0);
    }
}
