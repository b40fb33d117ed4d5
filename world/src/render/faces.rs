//! Which faces each image column sees: one 2-D ray per column against every wall and box
//! side in view, nearest hits kept.

use super::*;

impl Renderer {
    pub(super) fn push_hit(&mut self, u: usize, hit: Hit) {
        let base = u * MAX_HITS;
        let n = self.hit_count[u] as usize;
        let list = &mut self.hits[base..base + MAX_HITS];
        // Sorted insertion by depth; when full, the farthest falls off.
        let mut i = n.min(MAX_HITS - 1);
        if n == MAX_HITS && hit.z >= list[MAX_HITS - 1].z {
            return;
        }
        while i > 0 && list[i - 1].z > hit.z {
            list[i] = list[i - 1];
            i -= 1;
        }
        list[i] = hit;
        if n < MAX_HITS {
            self.hit_count[u] += 1;
        }
    }

    /// Intersects the face a → b (world xy) with every column ray it spans.
    #[allow(clippy::too_many_arguments)]
    pub(super) fn cast_face(
        &mut self,
        cam: &Frame2,
        a: [f64; 2],
        b: [f64; 2],
        s0: f64,
        top: f64,
        surface: usize,
        mult: u16,
        kind: HitKind,
        world: &World,
    ) {
        let k = self.camera.intrinsics;
        let to_cam = |p: [f64; 2]| {
            let (dx, dy) = (p[0] - cam.ox, p[1] - cam.oy);
            (dx * cam.right[0] + dy * cam.right[1], dx * cam.fwd[0] + dy * cam.fwd[1])
        };
        let (mut xa, mut za) = to_cam(a);
        let (mut xb, mut zb) = to_cam(b);
        let len = ((b[0] - a[0]).powi(2) + (b[1] - a[1]).powi(2)).sqrt();
        let (mut ta, mut tb) = (0.0, 1.0);
        // Clip against the near plane.
        if za < NEAR_M && zb < NEAR_M {
            return;
        }
        if za < NEAR_M {
            let t = (NEAR_M - za) / (zb - za);
            xa += t * (xb - xa);
            za = NEAR_M;
            ta = t;
        } else if zb < NEAR_M {
            let t = (NEAR_M - zb) / (za - zb);
            xb += t * (xa - xb);
            zb = NEAR_M;
            tb = 1.0 - t;
        }
        let ua = k.cx + k.fx * xa / za;
        let ub = k.cx + k.fx * xb / zb;
        let (lo, hi) = if ua < ub { (ua, ub) } else { (ub, ua) };
        let u0 = lo.ceil().max(0.0) as i64;
        let u1 = hi.floor().min(k.width as f64 - 1.0) as i64;
        if u1 < u0 {
            return;
        }
        // Face normal in camera coordinates, for the texture footprint at grazing angles.
        let (ex, ez) = (xb - xa, zb - za);
        let elen = (ex * ex + ez * ez).sqrt().max(1e-12);
        let (nx, nz) = (-ez / elen, ex / elen);
        let tex = &world.surfaces[surface].texture;
        for u in u0..=u1 {
            let xn = self.col_xn[u as usize] as f64;
            let denom = ex - xn * ez;
            if denom.abs() < 1e-12 {
                continue;
            }
            let t = ((xn * za - xa) / denom).clamp(0.0, 1.0);
            let z = za + t * ez;
            if z < NEAR_M {
                continue;
            }
            let dlen = (1.0 + xn * xn).sqrt();
            let cos = ((nx * xn + nz) / dlen).abs().max(MIN_INCIDENCE_COS);
            let footprint = (z / k.fx * dlen / cos).max(z / k.fy);
            let s = s0 + (ta + t * (tb - ta)) * len;
            let hit = Hit {
                z: z as f32,
                s: s as f32,
                top: top as f32,
                surface: surface as u16,
                level: tex.level_for(footprint as f32) as u8,
                mult,
                kind,
            };
            self.push_hit(u as usize, hit);
        }
    }

    pub(super) fn collect_walls(&mut self, world: &World, cam: &Frame2) {
        for (i, w) in world.walls.iter().enumerate() {
            let (a, b) = ([w.start.x, w.start.y], [w.end.x, w.end.y]);
            let side = (b[0] - a[0]) * (cam.oy - a[1]) - (b[1] - a[1]) * (cam.ox - a[0]);
            // The visible side's surface; its texture runs left to right as seen.
            let (surface, p, q) = if side >= 0.0 { (w.left, b, a) } else { (w.right, a, b) };
            let mult = face_mult(world, p, q);
            let s0 = texture_offset_m(i as u64, side >= 0.0);
            self.cast_face(cam, p, q, s0, w.height_m, surface, mult, HitKind::Wall, world);
        }
    }

    pub(super) fn collect_boxes(&mut self, world: &World, cam: &Frame2) {
        for (i, f) in world.furniture.iter().enumerate() {
            let n = f.footprint.len();
            let top_visible = cam.h > f.height_m;
            let mut s0 = texture_offset_m(0x_B0C5 + i as u64, true);
            for e in 0..n {
                let (pa, pb) = (f.footprint[e], f.footprint[(e + 1) % n]);
                let (a, b) = ([pa.x, pa.y], [pb.x, pb.y]);
                let len = (pb - pa).norm();
                // Counter-clockwise footprint: outside is to the right of a → b.
                let side = (b[0] - a[0]) * (cam.oy - a[1]) - (b[1] - a[1]) * (cam.ox - a[0]);
                if side < 0.0 {
                    let mult = face_mult(world, a, b);
                    self.cast_face(cam, a, b, s0, f.height_m, f.side, mult, HitKind::BoxFront(i as u16), world);
                } else if top_visible {
                    self.cast_face(cam, a, b, s0, f.height_m, f.side, 0, HitKind::BoxBack(i as u16), world);
                }
                s0 += len;
            }
        }
    }
}
