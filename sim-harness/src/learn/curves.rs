//! Learning curves as PNG line charts (tiny-skia, with an 8×8 bitmap font so that no system
//! fonts are needed): one run's evaluation rates, or several runs' success rates on one plot.

use crate::SimError;
use std::path::Path;
use tiny_skia::{Color, Paint, PathBuilder, Pixmap, Rect, Stroke, StrokeDash, Transform};

const WIDTH_PX: u32 = 760;
const HEIGHT_PX: u32 = 440;
const MARGIN_LEFT_PX: f32 = 70.0;
const MARGIN_RIGHT_PX: f32 = 170.0;
const MARGIN_TOP_PX: f32 = 40.0;
const MARGIN_BOTTOM_PX: f32 = 56.0;
const GLYPH_PX: f32 = 8.0;
/// Dash and gap of the lines that reuse a colour (series beyond the palette's length), pixels.
const DASH_PX: [f32; 2] = [7.0, 4.0];
/// Colour-blind-safe palette (Okabe–Ito).
const PALETTE: [[u8; 3]; 8] = [
    [0, 114, 178],
    [213, 94, 0],
    [0, 158, 115],
    [204, 121, 167],
    [230, 159, 0],
    [86, 180, 233],
    [120, 120, 120],
    [240, 228, 66],
];

pub struct Series {
    pub name: String,
    pub points: Vec<(f64, f64)>,
}

pub struct Chart {
    pub title: String,
    pub x_label: String,
    pub y_label: String,
    /// Fixed y range (rates use 0–1); None fits the data.
    pub y_range: Option<(f64, f64)>,
    pub series: Vec<Series>,
}

fn paint(rgb: [u8; 3]) -> Paint<'static> {
    let mut p = Paint::default();
    p.set_color(Color::from_rgba8(rgb[0], rgb[1], rgb[2], 255));
    p.anti_alias = true;
    p
}

/// Draws `text` with its top-left corner at (x, y), `scale` pixels per font pixel.
fn text(pix: &mut Pixmap, s: &str, x: f32, y: f32, scale: f32, rgb: [u8; 3]) {
    use font8x8::UnicodeFonts;
    let p = paint(rgb);
    for (i, ch) in s.chars().enumerate() {
        let Some(glyph) = font8x8::BASIC_FONTS.get(ch) else { continue };
        for (row, bits) in glyph.iter().enumerate() {
            for col in 0..8 {
                if bits & (1 << col) != 0 {
                    let px = x + (i as f32 * GLYPH_PX + col as f32) * scale;
                    let py = y + row as f32 * scale;
                    if let Some(r) = Rect::from_xywh(px, py, scale, scale) {
                        pix.fill_rect(r, &p, Transform::identity(), None);
                    }
                }
            }
        }
    }
}

fn text_width(s: &str, scale: f32) -> f32 {
    s.chars().count() as f32 * GLYPH_PX * scale
}

fn nice_step(span: f64, ticks: f64) -> f64 {
    let raw = (span / ticks).max(f64::MIN_POSITIVE);
    let mag = 10f64.powf(raw.log10().floor());
    let f = raw / mag;
    mag * if f <= 1.0 {
        1.0
    } else if f <= 2.0 {
        2.0
    } else if f <= 5.0 {
        5.0
    } else {
        10.0
    }
}

fn tick_label(v: f64, step: f64) -> String {
    if v.abs() >= 1e6 {
        format!("{:.1}M", v / 1e6)
    } else if v.abs() >= 1e3 && step >= 100.0 {
        format!("{}k", (v / 1e3 * 10.0).round() / 10.0)
    } else if step >= 1.0 {
        format!("{v:.0}")
    } else {
        format!("{v:.2}")
    }
}

impl Chart {
    pub fn render(&self) -> Result<Pixmap, SimError> {
        let mut pix = Pixmap::new(WIDTH_PX, HEIGHT_PX).ok_or_else(|| SimError::Invalid("chart size".into()))?;
        pix.fill(Color::WHITE);
        let all: Vec<(f64, f64)> = self.series.iter().flat_map(|s| s.points.iter().copied()).collect();
        let (mut x0, mut x1) =
            all.iter().fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), p| (a.min(p.0), b.max(p.0)));
        if !x0.is_finite() {
            (x0, x1) = (0.0, 1.0);
        }
        if x1 <= x0 {
            x1 = x0 + 1.0;
        }
        let (y0, y1) = self.y_range.unwrap_or_else(|| {
            let (a, b) = all.iter().fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), p| (a.min(p.1), b.max(p.1)));
            if a.is_finite() && b > a { (a, b) } else { (0.0, 1.0) }
        });
        let (pl, pr) = (MARGIN_LEFT_PX, WIDTH_PX as f32 - MARGIN_RIGHT_PX);
        let (pt, pb) = (MARGIN_TOP_PX, HEIGHT_PX as f32 - MARGIN_BOTTOM_PX);
        let sx = |x: f64| pl + ((x - x0) / (x1 - x0)) as f32 * (pr - pl);
        let sy = |y: f64| pb - ((y - y0) / (y1 - y0)) as f32 * (pb - pt);
        let grey = [200, 200, 200];
        let dark = [40, 40, 40];
        let thin = Stroke { width: 1.0, ..Stroke::default() };
        let line = |pix: &mut Pixmap, a: (f32, f32), b: (f32, f32), rgb: [u8; 3], stroke: &Stroke| {
            let mut pb = PathBuilder::new();
            pb.move_to(a.0, a.1);
            pb.line_to(b.0, b.1);
            if let Some(path) = pb.finish() {
                pix.stroke_path(&path, &paint(rgb), stroke, Transform::identity(), None);
            }
        };
        // Grid and ticks.
        let ystep = nice_step(y1 - y0, 5.0);
        let mut y = (y0 / ystep).ceil() * ystep;
        while y <= y1 + 1e-9 {
            line(&mut pix, (pl, sy(y)), (pr, sy(y)), grey, &thin);
            let label = tick_label(y, ystep);
            text(&mut pix, &label, pl - 6.0 - text_width(&label, 1.0), sy(y) - 4.0, 1.0, dark);
            y += ystep;
        }
        let xstep = nice_step(x1 - x0, 6.0);
        let mut x = (x0 / xstep).ceil() * xstep;
        while x <= x1 + 1e-9 {
            line(&mut pix, (sx(x), pt), (sx(x), pb), grey, &thin);
            let label = tick_label(x, xstep);
            text(&mut pix, &label, sx(x) - text_width(&label, 1.0) / 2.0, pb + 8.0, 1.0, dark);
            x += xstep;
        }
        line(&mut pix, (pl, pb), (pr, pb), dark, &thin);
        line(&mut pix, (pl, pt), (pl, pb), dark, &thin);
        text(&mut pix, &self.title, (WIDTH_PX as f32 - text_width(&self.title, 2.0)) / 2.0, 10.0, 2.0, dark);
        text(&mut pix, &self.x_label, (pl + pr - text_width(&self.x_label, 1.0)) / 2.0, pb + 30.0, 1.0, dark);
        text(&mut pix, &self.y_label, 8.0, pt - 16.0, 1.0, dark);
        // Series and legend.
        let solid = Stroke { width: 2.0, ..Stroke::default() };
        let dashed = Stroke { dash: StrokeDash::new(DASH_PX.to_vec(), 0.0), ..solid.clone() };
        for (k, s) in self.series.iter().enumerate() {
            let rgb = PALETTE[k % PALETTE.len()];
            // A colour's second use is dashed, so that every series stays distinguishable.
            let wide = if k < PALETTE.len() { &solid } else { &dashed };
            let mut path = PathBuilder::new();
            for (i, &(x, y)) in s.points.iter().enumerate() {
                let (px, py) = (sx(x), sy(y.clamp(y0, y1)));
                if i == 0 {
                    path.move_to(px, py)
                } else {
                    path.line_to(px, py)
                }
                if let Some(r) = Rect::from_xywh(px - 2.0, py - 2.0, 4.0, 4.0) {
                    pix.fill_rect(r, &paint(rgb), Transform::identity(), None);
                }
            }
            if let Some(p) = path.finish() {
                pix.stroke_path(&p, &paint(rgb), wide, Transform::identity(), None);
            }
            let ly = pt + 8.0 + k as f32 * 18.0;
            line(&mut pix, (pr + 12.0, ly + 4.0), (pr + 32.0, ly + 4.0), rgb, wide);
            text(&mut pix, &s.name, pr + 38.0, ly, 1.0, dark);
        }
        Ok(pix)
    }

    pub fn save(&self, path: &Path) -> Result<(), SimError> {
        let pix = self.render()?;
        pix.save_png(path).map_err(|e| SimError::Invalid(format!("{}: {e}", path.display())))
    }
}

/// Columns of a CSV written by the trainer, by header name (empty cells are skipped).
pub fn read_csv_columns(path: &Path, x: &str, ys: &[&str]) -> Result<Vec<Vec<(f64, f64)>>, SimError> {
    let text =
        std::fs::read_to_string(path).map_err(|source| SimError::Io { path: path.display().to_string(), source })?;
    let mut lines = text.lines();
    let header: Vec<&str> = lines.next().unwrap_or_default().split(',').collect();
    let col = |name: &str| {
        header
            .iter()
            .position(|h| *h == name)
            .ok_or_else(|| SimError::Invalid(format!("{}: no column {name}", path.display())))
    };
    let xi = col(x)?;
    let yis = ys.iter().map(|y| col(y)).collect::<Result<Vec<_>, _>>()?;
    let mut out = vec![Vec::new(); ys.len()];
    for line in lines {
        let cells: Vec<&str> = line.split(',').collect();
        let Some(xv) = cells.get(xi).and_then(|c| c.parse::<f64>().ok()) else { continue };
        for (k, &yi) in yis.iter().enumerate() {
            if let Some(yv) = cells.get(yi).and_then(|c| c.parse::<f64>().ok()) {
                out[k].push((xv, yv));
            }
        }
    }
    Ok(out)
}

/// `learning-curve.png` of one run folder: evaluation outcome rates against steps.
pub fn draw_run(dir: &Path) -> Result<(), SimError> {
    let cols = ["success_rate", "collision_rate", "slam_lost_rate", "pose_diverged_rate", "timeout_rate"];
    let data = read_csv_columns(&dir.join("eval.csv"), "step", &cols)?;
    let method = crate::learn::run::Run::open(dir).map(|r| r.method.method).unwrap_or_else(|_| "run".into());
    let series = cols
        .iter()
        .zip(data)
        .map(|(name, points)| Series { name: name.trim_end_matches("_rate").replace('_', " "), points })
        .collect();
    Chart {
        title: format!("{method}: validation set during training"),
        x_label: "environment steps".into(),
        y_label: "rate".into(),
        y_range: Some((0.0, 1.0)),
        series,
    }
    .save(&dir.join("learning-curve.png"))
}

/// Success rate of several runs on one plot (the paper's Figure 5).
pub fn draw_runs(dirs: &[&Path], out: &Path, title: &str) -> Result<(), SimError> {
    draw_runs_until(dirs, None, out, title)
}

/// As [`draw_runs`], with each curve cut at `until` environment steps when given (a comparison at
/// one budget should not show what some runs learned after it).
pub fn draw_runs_until(dirs: &[&Path], until: Option<u64>, out: &Path, title: &str) -> Result<(), SimError> {
    let folder = |dir: &Path| dir.file_name().map(|f| f.to_string_lossy().into_owned()).unwrap_or_default();
    let methods: Vec<String> = dirs
        .iter()
        .map(|d| crate::learn::run::Run::open(d).map(|r| r.method.method).unwrap_or_else(|_| folder(d)))
        .collect();
    let mut series = Vec::new();
    for (dir, method) in dirs.iter().zip(&methods) {
        let data = read_csv_columns(&dir.join("eval.csv"), "step", &["success_rate"])?;
        // Runs of the same method are told apart by their folder.
        let name = if methods.iter().filter(|m| *m == method).count() > 1 { folder(dir) } else { method.clone() };
        let mut points = data.into_iter().next().unwrap_or_default();
        if let Some(cap) = until {
            points.retain(|&(step, _)| step <= cap as f64);
        }
        series.push(Series { name, points });
    }
    Chart {
        title: title.into(),
        x_label: "environment steps".into(),
        y_label: "success rate".into(),
        y_range: Some((0.0, 1.0)),
        series,
    }
    .save(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn draws_series_in_their_colours() {
        let chart = Chart {
            title: "t".into(),
            x_label: "x".into(),
            y_label: "y".into(),
            y_range: Some((0.0, 1.0)),
            series: vec![Series { name: "a".into(), points: vec![(0.0, 0.0), (10.0, 1.0)] }],
        };
        let pix = chart.render().unwrap();
        let [r, g, b] = PALETTE[0];
        let coloured = pix.pixels().iter().filter(|p| p.red() == r && p.green() == g && p.blue() == b).count();
        assert!(coloured > 200, "the line is drawn ({coloured} px)");
    }

    #[test]
    fn a_reused_colour_is_dashed() {
        // The same diagonal drawn as the first series and as the first reuse of its colour.
        let pixels_of = |k: usize| {
            let series = (0..=k)
                .map(|i| Series {
                    name: format!("s{i}"),
                    points: if i == k { vec![(0.0, 0.0), (10.0, 1.0)] } else { vec![] },
                })
                .collect();
            let chart = Chart {
                title: "t".into(),
                x_label: "x".into(),
                y_label: "y".into(),
                y_range: Some((0.0, 1.0)),
                series,
            };
            let pix = chart.render().unwrap();
            let [r, g, b] = PALETTE[0];
            pix.pixels().iter().filter(|p| p.red() == r && p.green() == g && p.blue() == b).count()
        };
        let (solid, dashed) = (pixels_of(0), pixels_of(PALETTE.len()));
        assert!(dashed > 100 && (dashed as f64) < 0.8 * solid as f64, "solid {solid} px, dashed {dashed} px");
    }

    #[test]
    fn reads_trainer_csv() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("eval.csv");
        std::fs::write(&p, "step,success_rate,x\n0,0.1,\n100,0.5,3\n").unwrap();
        let cols = read_csv_columns(&p, "step", &["success_rate", "x"]).unwrap();
        assert_eq!(cols[0], vec![(0.0, 0.1), (100.0, 0.5)]);
        assert_eq!(cols[1], vec![(100.0, 3.0)]);
        assert!(read_csv_columns(&p, "step", &["nope"]).is_err());
    }
}
