//! World files (`configs/worlds/*.toml`) and the validated world they describe.

use crate::WorldError;
use crate::config::parse_toml;
use crate::texture::{DEFAULT_PLAIN_NOISE, Texture, TextureKind, TextureParams};
use nalgebra::{Point2, Vector2};
use parry2d_f64::math::Vector as PVec;
use parry2d_f64::query::PointQuery;
use parry2d_f64::shape::{ConvexPolygon, Segment};
use serde::Deserialize;
use std::collections::BTreeMap;
use std::path::Path;

/// Shortest wall or box edge we accept, metres; anything shorter is a typo, not geometry.
pub const MIN_EDGE_M: f64 = 0.01;
/// How far from the origin a floor-plan coordinate may lie, metres: a building, not a city.
/// The occupancy grid and the hazard map are allocated over the plan's extent (a 200 m square
/// is 16 M cells at 5 cm), so a coordinate of 1000 m would be a 1.6 G-cell allocation.
pub const MAX_COORD_M: f64 = 100.0;

// ---------------------------------------------------------------- file schema

/// A world file as written by people. See `docs/worlds.md` for the format.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct WorldSpec {
    pub name: String,
    /// Version of the world's content: bumped on every change that can change what a camera
    /// sees or where a robot can drive, so that evaluation sets, run records and result pages
    /// can say which world they measured. 1 when absent.
    #[serde(default = "default_version")]
    pub version: u32,
    #[serde(default)]
    pub description: String,
    /// Ceiling height, metres (also the default wall height).
    pub ceiling_height_m: f64,
    /// Height of the camera's optical centre above the floor, metres.
    pub camera_height_m: f64,
    /// Illumination in (0, 1]: scales every surface's brightness.
    #[serde(default = "default_light")]
    pub light: f64,
    /// Surface names (keys of `surfaces`) for the floor and the ceiling.
    pub floor: String,
    pub ceiling: String,
    pub surfaces: BTreeMap<String, SurfaceSpec>,
    #[serde(default)]
    pub walls: Vec<WallSpec>,
    #[serde(default)]
    pub boxes: Vec<BoxSpec>,
    pub spawn: Vec<SpawnSpec>,
    #[serde(default)]
    pub tour: Option<TourSpec>,
}

fn default_light() -> f64 {
    1.0
}

#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SurfaceSpec {
    /// `plain` or a procedural texture kind.
    pub kind: TextureKind,
    #[serde(default)]
    pub seed: u64,
    /// Base colour, 8-bit sRGB; the kind's default when absent.
    pub colour: Option<[u8; 3]>,
    /// Tile period, metres.
    pub scale_m: Option<f64>,
    /// Amplitude of a plain surface's shading variation, grey levels.
    pub noise: Option<f64>,
}

#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct WallSpec {
    pub start: [f64; 2],
    pub end: [f64; 2],
    /// Defaults to the ceiling height.
    pub height_m: Option<f64>,
    /// Surface seen from the left of start → end.
    pub surface: String,
    /// Surface seen from the right of start → end; `surface` when absent.
    pub back_surface: Option<String>,
}

#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RectSpec {
    pub centre: [f64; 2],
    pub size: [f64; 2],
    #[serde(default)]
    pub yaw_deg: f64,
}

#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct BoxSpec {
    #[serde(default)]
    pub name: String,
    /// A rotated rectangle footprint, or
    pub rect: Option<RectSpec>,
    /// a convex polygon footprint (either winding).
    pub polygon: Option<Vec<[f64; 2]>>,
    pub height_m: f64,
    pub surface: String,
    /// Surface of the top face; `surface` when absent.
    pub top_surface: Option<String>,
}

#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SpawnSpec {
    pub name: String,
    pub min: [f64; 2],
    pub max: [f64; 2],
}

#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TourSpec {
    /// Waypoints of a collision-free drive through the world, used by `record --path loop`.
    pub points: Vec<[f64; 2]>,
    #[serde(default = "default_true")]
    pub closed: bool,
}

fn default_true() -> bool {
    true
}

// ---------------------------------------------------------------- validated world

/// A named surface with its generated texture.
#[derive(Debug, Clone)]
pub struct Surface {
    pub name: String,
    pub texture: Texture,
}

impl Surface {
    pub fn is_plain(&self) -> bool {
        self.texture.params().kind.is_plain()
    }
}

#[derive(Debug, Clone)]
pub struct Wall {
    pub start: Point2<f64>,
    pub end: Point2<f64>,
    pub height_m: f64,
    /// Surface index seen from the left of start → end.
    pub left: usize,
    /// Surface index seen from the right.
    pub right: usize,
}

impl Wall {
    pub fn length(&self) -> f64 {
        (self.end - self.start).norm()
    }
}

/// A furniture box: convex footprint (counter-clockwise) extruded to a height.
#[derive(Debug, Clone)]
pub struct Furniture {
    pub name: String,
    pub footprint: Vec<Point2<f64>>,
    pub height_m: f64,
    pub side: usize,
    pub top: usize,
}

#[derive(Debug, Clone)]
pub struct SpawnRegion {
    pub name: String,
    pub min: Point2<f64>,
    pub max: Point2<f64>,
}

impl SpawnRegion {
    pub fn area(&self) -> f64 {
        (self.max.x - self.min.x) * (self.max.y - self.min.y)
    }

    pub fn contains(&self, p: &Point2<f64>) -> bool {
        p.x >= self.min.x && p.x <= self.max.x && p.y >= self.min.y && p.y <= self.max.y
    }
}

/// Collision geometry: walls as segments, furniture as convex polygons.
#[derive(Debug, Clone)]
struct Obstacles {
    segments: Vec<Segment>,
    polygons: Vec<ConvexPolygon>,
}

/// A loaded, validated world.
#[derive(Debug, Clone)]
pub struct World {
    pub name: String,
    /// See [`WorldSpec::version`].
    pub version: u32,
    pub description: String,
    pub ceiling_height_m: f64,
    pub camera_height_m: f64,
    pub light: f64,
    pub surfaces: Vec<Surface>,
    pub floor: usize,
    pub ceiling: usize,
    pub walls: Vec<Wall>,
    pub furniture: Vec<Furniture>,
    pub spawn: Vec<SpawnRegion>,
    pub tour: Option<(Vec<Point2<f64>>, bool)>,
    obstacles: Obstacles,
}

fn default_version() -> u32 {
    1
}

fn v2(p: [f64; 2]) -> Point2<f64> {
    Point2::new(p[0], p[1])
}

fn pv(p: &Point2<f64>) -> PVec {
    PVec::new(p.x, p.y)
}

struct Ctx<'a> {
    file: &'a str,
}

impl Ctx<'_> {
    fn err(&self, item: impl Into<String>, field: &str, reason: impl Into<String>) -> WorldError {
        WorldError::Invalid {
            file: self.file.to_string(),
            item: item.into(),
            field: field.to_string(),
            reason: reason.into(),
        }
    }

    /// A coordinate on the floor plan: finite and within [`MAX_COORD_M`] of the origin.
    fn finite(&self, item: &str, field: &str, values: &[f64]) -> Result<(), WorldError> {
        if !values.iter().all(|v| v.is_finite()) {
            Err(self.err(item, field, format!("must be finite numbers, got {values:?}")))
        } else if values.iter().any(|v| v.abs() > MAX_COORD_M) {
            Err(self.err(item, field, format!("{values:?} lies more than {MAX_COORD_M} m from the origin")))
        } else {
            Ok(())
        }
    }

    fn positive(&self, item: &str, field: &str, v: f64) -> Result<(), WorldError> {
        if v.is_finite() && v > 0.0 { Ok(()) } else { Err(self.err(item, field, format!("must be > 0, got {v}"))) }
    }
}

impl World {
    /// Loads and validates a world file.
    pub fn load(path: &Path) -> Result<Self, WorldError> {
        let text = std::fs::read_to_string(path)
            .map_err(|source| WorldError::Io { file: path.display().to_string(), source })?;
        Self::from_toml(&text, &path.display().to_string())
    }

    /// Parses and validates world-file text; `file` names it in errors.
    pub fn from_toml(text: &str, file: &str) -> Result<Self, WorldError> {
        let spec: WorldSpec = parse_toml(text, file)?;
        Self::from_spec(spec, file)
    }

    pub fn from_spec(spec: WorldSpec, file: &str) -> Result<Self, WorldError> {
        let cx = Ctx { file };
        cx.positive("world", "ceiling_height_m", spec.ceiling_height_m)?;
        cx.positive("world", "camera_height_m", spec.camera_height_m)?;
        if spec.camera_height_m >= spec.ceiling_height_m {
            return Err(cx.err("world", "camera_height_m", "must be below the ceiling"));
        }
        if !(spec.light > 0.0 && spec.light <= 1.0) {
            return Err(cx.err("world", "light", format!("must be in (0, 1], got {}", spec.light)));
        }

        // Surfaces, in name order so that indices are stable.
        let mut surfaces = Vec::new();
        let mut index = BTreeMap::new();
        for (name, s) in &spec.surfaces {
            let item = format!("surfaces.{name}");
            let mut params = TextureParams::new(s.kind, s.seed);
            if let Some(c) = s.colour {
                params.colour = c;
            }
            if let Some(scale) = s.scale_m {
                cx.positive(&item, "scale_m", scale)?;
                params.scale_m = scale;
            }
            params.noise = s.noise.unwrap_or(DEFAULT_PLAIN_NOISE);
            if !(params.noise.is_finite() && params.noise >= 0.0 && params.noise <= 64.0) {
                return Err(cx.err(&item, "noise", format!("must be in [0, 64] grey levels, got {}", params.noise)));
            }
            index.insert(name.clone(), surfaces.len());
            surfaces.push(Surface { name: name.clone(), texture: Texture::generate(params) });
        }
        let known = spec.surfaces.keys().cloned().collect::<Vec<_>>().join(", ");
        let lookup = |item: &str, field: &str, name: &str| -> Result<usize, WorldError> {
            index
                .get(name)
                .copied()
                .ok_or_else(|| cx.err(item, field, format!("unknown surface '{name}' (defined: {known})")))
        };
        let floor = lookup("world", "floor", &spec.floor)?;
        let ceiling = lookup("world", "ceiling", &spec.ceiling)?;

        let mut walls = Vec::new();
        for (i, w) in spec.walls.iter().enumerate() {
            let item = format!("walls[{i}]");
            cx.finite(&item, "start", &w.start)?;
            cx.finite(&item, "end", &w.end)?;
            let (a, b) = (v2(w.start), v2(w.end));
            if (b - a).norm() < MIN_EDGE_M {
                return Err(cx.err(
                    &item,
                    "end",
                    format!(
                        "degenerate wall: start {:?} and end {:?} are less than {MIN_EDGE_M} m apart",
                        w.start, w.end
                    ),
                ));
            }
            let height_m = w.height_m.unwrap_or(spec.ceiling_height_m);
            cx.positive(&item, "height_m", height_m)?;
            let left = lookup(&item, "surface", &w.surface)?;
            let right = match &w.back_surface {
                Some(n) => lookup(&item, "back_surface", n)?,
                None => left,
            };
            walls.push(Wall { start: a, end: b, height_m: height_m.min(spec.ceiling_height_m), left, right });
        }

        let mut furniture = Vec::new();
        for (i, b) in spec.boxes.iter().enumerate() {
            let item = if b.name.is_empty() { format!("boxes[{i}]") } else { format!("boxes[{i}] ('{}')", b.name) };
            let mut pts: Vec<Point2<f64>> = match (&b.rect, &b.polygon) {
                (Some(r), None) => {
                    cx.finite(&item, "rect.centre", &r.centre)?;
                    cx.finite(&item, "rect.size", &r.size)?;
                    cx.positive(&item, "rect.size[0]", r.size[0])?;
                    cx.positive(&item, "rect.size[1]", r.size[1])?;
                    let (s, c) = r.yaw_deg.to_radians().sin_cos();
                    let (hx, hy) = (r.size[0] / 2.0, r.size[1] / 2.0);
                    [(-hx, -hy), (hx, -hy), (hx, hy), (-hx, hy)]
                        .iter()
                        .map(|&(x, y)| Point2::new(r.centre[0] + c * x - s * y, r.centre[1] + s * x + c * y))
                        .collect()
                }
                (None, Some(poly)) => {
                    for (k, p) in poly.iter().enumerate() {
                        cx.finite(&item, &format!("polygon[{k}]"), p)?;
                    }
                    poly.iter().map(|&p| v2(p)).collect()
                }
                (Some(_), Some(_)) => return Err(cx.err(&item, "rect", "give either rect or polygon, not both")),
                (None, None) => return Err(cx.err(&item, "rect", "missing footprint: give rect or polygon")),
            };
            validate_convex(&cx, &item, &mut pts)?;
            cx.positive(&item, "height_m", b.height_m)?;
            let side = lookup(&item, "surface", &b.surface)?;
            let top = match &b.top_surface {
                Some(n) => lookup(&item, "top_surface", n)?,
                None => side,
            };
            furniture.push(Furniture {
                name: b.name.clone(),
                footprint: pts,
                height_m: b.height_m.min(spec.ceiling_height_m),
                side,
                top,
            });
        }

        if spec.spawn.is_empty() {
            return Err(cx.err("world", "spawn", "at least one spawn region is required"));
        }
        let mut spawn = Vec::new();
        for (i, s) in spec.spawn.iter().enumerate() {
            let item = format!("spawn[{i}] ('{}')", s.name);
            cx.finite(&item, "min", &s.min)?;
            cx.finite(&item, "max", &s.max)?;
            if !(s.max[0] > s.min[0] && s.max[1] > s.min[1]) {
                return Err(cx.err(&item, "max", format!("max {:?} must exceed min {:?} on both axes", s.max, s.min)));
            }
            spawn.push(SpawnRegion { name: s.name.clone(), min: v2(s.min), max: v2(s.max) });
        }

        let tour = match &spec.tour {
            Some(t) => {
                if t.points.len() < 2 {
                    return Err(cx.err("tour", "points", "needs at least two waypoints"));
                }
                for (k, p) in t.points.iter().enumerate() {
                    cx.finite("tour", &format!("points[{k}]"), p)?;
                }
                Some((t.points.iter().map(|&p| v2(p)).collect(), t.closed))
            }
            None => None,
        };

        let obstacles = Obstacles {
            segments: walls.iter().map(|w| Segment::new(pv(&w.start), pv(&w.end))).collect(),
            polygons: furniture
                .iter()
                .map(|f| {
                    let pts: Vec<PVec> = f.footprint.iter().map(pv).collect();
                    ConvexPolygon::from_convex_polyline(pts)
                        .ok_or_else(|| cx.err(&f.name, "polygon", "footprint is not a valid convex polygon"))
                })
                .collect::<Result<_, _>>()?,
        };

        Ok(Self {
            name: spec.name,
            version: spec.version,
            description: spec.description,
            ceiling_height_m: spec.ceiling_height_m,
            camera_height_m: spec.camera_height_m,
            light: spec.light,
            surfaces,
            floor,
            ceiling,
            walls,
            furniture,
            spawn,
            tour,
            obstacles,
        })
    }

    /// Distance from `p` to the nearest obstacle (0 inside furniture), metres.
    pub fn clearance(&self, p: &Point2<f64>) -> f64 {
        let q = pv(p);
        let seg = self.obstacles.segments.iter().map(|s| s.distance_to_local_point(q, true));
        let poly = self.obstacles.polygons.iter().map(|s| s.distance_to_local_point(q, true));
        seg.chain(poly).fold(f64::INFINITY, f64::min)
    }

    /// Axis-aligned bounds of all geometry and spawn regions.
    pub fn bounds(&self) -> (Point2<f64>, Point2<f64>) {
        let mut lo = Point2::new(f64::INFINITY, f64::INFINITY);
        let mut hi = Point2::new(f64::NEG_INFINITY, f64::NEG_INFINITY);
        let pts = self
            .walls
            .iter()
            .flat_map(|w| [w.start, w.end])
            .chain(self.furniture.iter().flat_map(|f| f.footprint.iter().copied()))
            .chain(self.spawn.iter().flat_map(|s| [s.min, s.max]));
        for p in pts {
            lo = Point2::new(lo.x.min(p.x), lo.y.min(p.y));
            hi = Point2::new(hi.x.max(p.x), hi.y.max(p.y));
        }
        (lo, hi)
    }

    /// Share of vertical surface area (both sides of walls, furniture sides) that is plain.
    pub fn plain_fraction(&self) -> f64 {
        let mut plain = 0.0;
        let mut total = 0.0;
        let mut add = |surface: usize, area: f64| {
            total += area;
            if self.surfaces[surface].is_plain() {
                plain += area;
            }
        };
        for w in &self.walls {
            let a = w.length() * w.height_m;
            add(w.left, a);
            add(w.right, a);
        }
        for f in &self.furniture {
            let n = f.footprint.len();
            for k in 0..n {
                add(f.side, (f.footprint[(k + 1) % n] - f.footprint[k]).norm() * f.height_m);
            }
        }
        if total > 0.0 { plain / total } else { 0.0 }
    }

    pub fn surface_by_name(&self, name: &str) -> Option<&Surface> {
        self.surfaces.iter().find(|s| s.name == name)
    }
}

/// Checks a footprint is a simple convex polygon and makes it counter-clockwise.
fn validate_convex(cx: &Ctx, item: &str, pts: &mut [Point2<f64>]) -> Result<(), WorldError> {
    if pts.len() < 3 {
        return Err(cx.err(item, "polygon", format!("needs at least 3 corners, got {}", pts.len())));
    }
    let n = pts.len();
    let area2: f64 = (0..n).map(|k| pts[k].coords.perp(&pts[(k + 1) % n].coords)).sum();
    if area2.abs() < MIN_EDGE_M * MIN_EDGE_M {
        return Err(cx.err(item, "polygon", "footprint has no area"));
    }
    if area2 < 0.0 {
        pts.reverse();
    }
    for k in 0..n {
        let (a, b, c) = (pts[k], pts[(k + 1) % n], pts[(k + 2) % n]);
        let e: Vector2<f64> = b - a;
        if e.norm() < MIN_EDGE_M {
            return Err(cx.err(item, "polygon", format!("corner {k} and {} coincide", (k + 1) % n)));
        }
        if e.perp(&(c - b)) < -1e-9 {
            return Err(cx.err(item, "polygon", "footprint must be convex (split concave furniture into boxes)"));
        }
    }
    Ok(())
}
