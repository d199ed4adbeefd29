//! Cameras: world space to raster space.
//!
//! Raster space has x to the right and y down, in pixels; pixel (i, j)
//! covers the square [i, i+1] × [j, j+1]. Depth is the distance along the
//! viewing axis, so it is linear along a segment under orthographic
//! projection and its reciprocal is linear under perspective.

use glam::{DVec2, DVec3};

/// The projection and its parameter.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Lens {
    /// Vertical field of view, radians.
    Perspective {
        /// Vertical field of view, radians.
        fov_y: f64,
    },
    /// Width of the view, world units.
    Orthographic {
        /// Width of the view, world units.
        width: f64,
    },
}

#[derive(Clone, Debug)]
/// A pinhole or orthographic camera and its raster.
pub struct Camera {
    /// The eye, world space.
    pub position: DVec3,
    /// Unit viewing direction.
    pub forward: DVec3,
    /// Unit vector to the right of the view.
    pub right: DVec3,
    /// Unit vector up the view, perpendicular to `forward` and `right`.
    pub up: DVec3,
    /// The projection.
    pub lens: Lens,
    /// Raster width, pixels.
    pub width: u32,
    /// Raster height, pixels.
    pub height: u32,
    /// `[open, close]`, in the time units of velocities: moving things
    /// are blurred over it. `[0, 0]` by default.
    pub shutter: [f64; 2],
    /// Pixels per unit of `x/z` (perspective) or per world unit (orthographic).
    scale: f64,
}

/// A point in raster space with its depth.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct RasterPoint {
    /// Raster position, pixels (y down).
    pub xy: DVec2,
    /// Distance along the viewing axis.
    pub depth: f64,
}

/// Why a camera cannot be built.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[non_exhaustive]
pub enum CameraError {
    /// Position and target coincide (or are not finite).
    NoDirection,
    /// `up` is parallel to the viewing direction.
    UpParallel,
    /// The field of view is not strictly between 0 and 180 degrees.
    Fov,
}

impl std::fmt::Display for CameraError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(match self {
            CameraError::NoDirection => "look_at must differ from position",
            CameraError::UpParallel => "up must not be parallel to the viewing direction",
            CameraError::Fov => "fov must lie strictly between 0 and 180 degrees",
        })
    }
}

impl std::error::Error for CameraError {}

/// Points nearer than this (world units along the axis) are not drawn.
pub const NEAR: f64 = 1e-6;

impl Camera {
    /// `up` need not be perpendicular to the view; it must not be parallel.
    pub fn look_at(
        position: DVec3,
        target: DVec3,
        up: DVec3,
        lens: Lens,
        width: u32,
        height: u32,
    ) -> Result<Camera, CameraError> {
        let forward = (target - position).try_normalize().ok_or(CameraError::NoDirection)?;
        let right = forward.cross(up).try_normalize().ok_or(CameraError::UpParallel)?;
        let up = right.cross(forward);
        let scale = match lens {
            Lens::Perspective { fov_y } => {
                if !(fov_y > 0.0 && fov_y < std::f64::consts::PI) {
                    return Err(CameraError::Fov);
                }
                0.5 * height as f64 / (0.5 * fov_y).tan()
            }
            Lens::Orthographic { width: w } => width as f64 / w,
        };
        Ok(Camera {
            position,
            forward,
            right,
            up,
            lens,
            width,
            height,
            shutter: [0.0; 2],
            scale,
        })
    }

    /// Distance of `p` along the viewing axis (negative behind the eye).
    #[inline]
    pub fn depth(&self, p: DVec3) -> f64 {
        (p - self.position).dot(self.forward)
    }

    /// Raster position and depth, or `None` for points behind the near plane.
    pub fn project(&self, p: DVec3) -> Option<RasterPoint> {
        let depth = self.depth(p);
        if depth < NEAR {
            return None;
        }
        Some(self.project_at(p, depth))
    }

    /// Raster position of `p`, taken to lie at `depth` (≥ [`NEAR`]): for a
    /// point that clipping put on the near plane, where rounding may leave
    /// its own depth a hair short of it.
    pub fn project_at(&self, p: DVec3, depth: f64) -> RasterPoint {
        let d = p - self.position;
        let depth = depth.max(NEAR);
        let (x, y) = (d.dot(self.right), d.dot(self.up));
        let s = self.pixels_per_unit(depth);
        RasterPoint {
            xy: DVec2::new(0.5 * self.width as f64 + x * s, 0.5 * self.height as f64 - y * s),
            depth,
        }
    }

    /// How many pixels one world unit spans at this depth, across the view.
    pub fn pixels_per_unit(&self, depth: f64) -> f64 {
        match self.lens {
            Lens::Perspective { .. } => self.scale / depth,
            Lens::Orthographic { .. } => self.scale,
        }
    }

    /// Unit vector from `p` toward the eye.
    pub fn to_eye(&self, p: DVec3) -> DVec3 {
        match self.lens {
            Lens::Perspective { .. } => (self.position - p).try_normalize().unwrap_or(-self.forward),
            Lens::Orthographic { .. } => -self.forward,
        }
    }

    /// Where a point at `mid` (its position at the middle of the shutter)
    /// moving with `velocity` projects when the shutter opens and when it
    /// closes; `None` when it does not move, or either end is behind the
    /// near plane.
    pub fn shutter_ends(&self, mid: DVec3, velocity: DVec3) -> Option<(RasterPoint, RasterPoint)> {
        let half = velocity * (0.5 * (self.shutter[1] - self.shutter[0]));
        if half == DVec3::ZERO {
            return None;
        }
        Some((self.project(mid - half)?, self.project(mid + half)?))
    }

    /// Raster displacement over the shutter of a point at `mid` moving with
    /// `velocity`: `close − open`, or zero where [`Camera::shutter_ends`]
    /// has none.
    pub fn motion(&self, mid: DVec3, velocity: DVec3) -> DVec2 {
        self.shutter_ends(mid, velocity)
            .map_or(DVec2::ZERO, |(a, b)| b.xy - a.xy)
    }

    /// The middle of the shutter.
    pub fn mid_shutter(&self) -> f64 {
        0.5 * (self.shutter[0] + self.shutter[1])
    }

    /// Whether depth must be interpolated as 1/z in raster space.
    pub fn is_perspective(&self) -> bool {
        matches!(self.lens, Lens::Perspective { .. })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn centre_projects_to_image_centre() {
        let c = Camera::look_at(
            DVec3::new(0.0, 0.0, 5.0),
            DVec3::ZERO,
            DVec3::Y,
            Lens::Perspective {
                fov_y: 90f64.to_radians(),
            },
            200,
            100,
        )
        .unwrap();
        let p = c.project(DVec3::ZERO).unwrap();
        assert_eq!(p.xy, DVec2::new(100.0, 50.0));
        assert_eq!(p.depth, 5.0);
        // At 90° vertical fov the top of the view at depth 5 is y = 5.
        let top = c.project(DVec3::new(0.0, 5.0, 0.0)).unwrap();
        assert!((top.xy.y - 0.0).abs() < 1e-9);
        let right = c.project(DVec3::new(1.0, 0.0, 0.0)).unwrap();
        assert!(right.xy.x > 100.0);
        assert!(c.project(DVec3::new(0.0, 0.0, 6.0)).is_none());
    }

    #[test]
    fn orthographic_scale_is_width() {
        let c = Camera::look_at(
            DVec3::new(0.0, 0.0, 5.0),
            DVec3::ZERO,
            DVec3::Y,
            Lens::Orthographic { width: 4.0 },
            400,
            200,
        )
        .unwrap();
        assert_eq!(c.pixels_per_unit(1.0), 100.0);
        let p = c.project(DVec3::new(2.0, -1.0, 1.0)).unwrap();
        assert_eq!(p.xy, DVec2::new(400.0, 200.0));
    }
}
