//! Top-down pictures of worlds: walls in their surface colours, furniture, spawn regions, and
//! overlays (robot poses with the camera's field of view, trajectories, goals).

use crate::SimError;
use nalgebra::{Isometry2, Point2};
use slamnav_world::World;
use std::path::Path;
use tiny_skia::{Color, FillRule, Paint, PathBuilder, Pixmap, Stroke, Transform};

/// Image scale, pixels per metre.
pub const PIXELS_PER_M: f32 = 60.0;
const MARGIN_PX: f32 = 20.0;
/// Length of the drawn field-of-view wedge, metres.
const FOV_RANGE_M: f64 = 1.5;

/// A top-down canvas of one world.
pub struct MapView {
    pixmap: Pixmap,
    origin: Point2<f64>,
    height_px: f32,
}

fn paint(rgba: [u8; 4]) -> Paint<'static> {
    let mut p = Paint::default();
    p.set_color_rgba8(rgba[0], rgba[1], rgba[2], rgba[3]);
    p.anti_alias = true;
    p
}

impl MapView {
    pub fn new(world: &World) -> Result<Self, SimError> {
        let (lo, hi) = world.bounds();
        let w = ((hi.x - lo.x) as f32 * PIXELS_PER_M + 2.0 * MARGIN_PX).ceil() as u32;
        let h = ((hi.y - lo.y) as f32 * PIXELS_PER_M + 2.0 * MARGIN_PX).ceil() as u32;
        let mut pixmap =
            Pixmap::new(w.max(1), h.max(1)).ok_or_else(|| SimError::Invalid("map image too large".into()))?;
        pixmap.fill(Color::from_rgba8(250, 250, 247, 255));
        let mut view = Self { pixmap, origin: lo, height_px: h as f32 };
        view.draw_world(world);
        Ok(view)
    }

    /// World metres → image pixels (y up in the world, down in the image).
    fn px(&self, p: Point2<f64>) -> (f32, f32) {
        let x = (p.x - self.origin.x) as f32 * PIXELS_PER_M + MARGIN_PX;
        let y = self.height_px - ((p.y - self.origin.y) as f32 * PIXELS_PER_M + MARGIN_PX);
        (x, y)
    }

    fn polygon(&mut self, pts: &[Point2<f64>], fill: [u8; 4], outline: Option<([u8; 4], f32)>) {
        let mut pb = PathBuilder::new();
        for (i, p) in pts.iter().enumerate() {
            let (x, y) = self.px(*p);
            if i == 0 { pb.move_to(x, y) } else { pb.line_to(x, y) }
        }
        pb.close();
        if let Some(path) = pb.finish() {
            self.pixmap.fill_path(&path, &paint(fill), FillRule::Winding, Transform::identity(), None);
            if let Some((c, width)) = outline {
                let stroke = Stroke { width, ..Stroke::default() };
                self.pixmap.stroke_path(&path, &paint(c), &stroke, Transform::identity(), None);
            }
        }
    }

    pub fn polyline(&mut self, pts: &[Point2<f64>], rgba: [u8; 4], width: f32) {
        let mut pb = PathBuilder::new();
        for (i, p) in pts.iter().enumerate() {
            let (x, y) = self.px(*p);
            if i == 0 { pb.move_to(x, y) } else { pb.line_to(x, y) }
        }
        if let Some(path) = pb.finish() {
            let stroke = Stroke { width, line_cap: tiny_skia::LineCap::Round, ..Stroke::default() };
            self.pixmap.stroke_path(&path, &paint(rgba), &stroke, Transform::identity(), None);
        }
    }

    pub fn circle(&mut self, c: Point2<f64>, radius_m: f64, fill: [u8; 4], outline: Option<[u8; 4]>) {
        let (x, y) = self.px(c);
        if let Some(path) = PathBuilder::from_circle(x, y, (radius_m as f32 * PIXELS_PER_M).max(1.5)) {
            self.pixmap.fill_path(&path, &paint(fill), FillRule::Winding, Transform::identity(), None);
            if let Some(o) = outline {
                self.pixmap.stroke_path(
                    &path,
                    &paint(o),
                    &Stroke { width: 1.5, ..Stroke::default() },
                    Transform::identity(),
                    None,
                );
            }
        }
    }

    fn draw_world(&mut self, world: &World) {
        for s in &world.spawn {
            let pts = [s.min, Point2::new(s.max.x, s.min.y), s.max, Point2::new(s.min.x, s.max.y)];
            self.polygon(&pts, [120, 170, 230, 40], None);
        }
        for f in &world.furniture {
            let c = world.surfaces[f.side].texture.mean_colour();
            self.polygon(&f.footprint, [c[0], c[1], c[2], 255], Some(([40, 40, 40, 255], 1.0)));
        }
        self.draw_walls(world);
    }

    /// A filled polygon without outline (an overlay under the walls).
    pub fn fill(&mut self, pts: &[Point2<f64>], rgba: [u8; 4]) {
        self.polygon(pts, rgba, None);
    }

    /// The walls, each side in its surface's colour (plain sides light grey): drawn again over
    /// an overlay so that it does not hide them.
    pub fn draw_walls(&mut self, world: &World) {
        for w in &world.walls {
            // Each side drawn in its own surface's colour; plain sides in light grey.
            let n = (w.end - w.start).normalize();
            let off = nalgebra::Vector2::new(-n.y, n.x) * (2.0 / PIXELS_PER_M as f64);
            for (surface, sign) in [(w.left, 1.0), (w.right, -1.0)] {
                let s = &world.surfaces[surface];
                let c = if s.is_plain() {
                    [185, 185, 185, 255]
                } else {
                    let m = s.texture.mean_colour();
                    [m[0], m[1], m[2], 255]
                };
                self.polyline(&[w.start + off * sign, w.end + off * sign], c, 4.0);
            }
            self.polyline(&[w.start, w.end], [30, 30, 30, 255], 1.0);
        }
    }

    /// A robot disk with a heading line and the camera's horizontal field of view.
    pub fn robot(&mut self, pose: &Isometry2<f64>, radius_m: f64, hfov_rad: f64, rgba: [u8; 4]) {
        let c = Point2::from(pose.translation.vector);
        let yaw = pose.rotation.angle();
        let ray = |a: f64| c + nalgebra::Vector2::new((yaw + a).cos(), (yaw + a).sin()) * FOV_RANGE_M;
        let wedge = [c, ray(hfov_rad / 2.0), ray(-hfov_rad / 2.0)];
        self.polygon(&wedge, [rgba[0], rgba[1], rgba[2], 50], Some(([rgba[0], rgba[1], rgba[2], 160], 1.0)));
        self.circle(c, radius_m, [rgba[0], rgba[1], rgba[2], 120], Some(rgba));
        let tip = c + nalgebra::Vector2::new(yaw.cos(), yaw.sin()) * radius_m;
        self.polyline(&[c, tip], [20, 20, 20, 255], 2.0);
    }

    pub fn save(&self, path: &Path) -> Result<(), SimError> {
        self.pixmap.save_png(path).map_err(|e| SimError::Invalid(format!("{}: PNG: {e}", path.display())))
    }
}
