//! Learning curves as PNG line charts (tiny-skia, with an 8×8 bitmap font so that no system
//! fonts are needed): one run's evaluation rates, several runs' success rates on one plot, or
//! the seeds of each setting as a mean with the range of its seeds shaded.

use crate::SimError;
use std::path::Path;
use tiny_skia::{Color, Paint, PathBuilder, Pixmap, Rect, Stroke, StrokeDash, Transform};

const WIDTH_PX: u32 = 760;
const HEIGHT_PX: u32 = 440;
const MARGIN_LEFT_PX: f32 = 70.0;
/// Room for the legend; the chart grows wider where a name needs more.
const MARGIN_RIGHT_PX: f32 = 170.0;
/// The legend's line sample and the gaps around it, pixels.
const LEGEND_SAMPLE_PX: f32 = 50.0;
const MARGIN_TOP_PX: f32 = 40.0;
const MARGIN_BOTTOM_PX: f32 = 56.0;
const GLYPH_PX: f32 = 8.0;
/// The title's top (it is two glyphs, 16 px, tall) and the y axis label's height above the
/// plot: far enough apart that a long title does not run into the label.
const TITLE_TOP_PX: f32 = 4.0;
const Y_LABEL_ABOVE_PX: f32 = 12.0;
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
    /// Lowest and highest value at each point (the range over seeds), shaded; empty for none.
    pub range: Vec<(f64, f64)>,
}

/// Opacity of a shaded range (0–255): light enough that the lines over it stay readable.
const BAND_ALPHA: u8 = 56;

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
        let legend_px =
            self.series.iter().map(|s| text_width(&s.name, 1.0) + LEGEND_SAMPLE_PX).fold(MARGIN_RIGHT_PX, f32::max);
        let width = WIDTH_PX + (legend_px - MARGIN_RIGHT_PX).ceil() as u32;
        let mut pix = Pixmap::new(width, HEIGHT_PX).ok_or_else(|| SimError::Invalid("chart size".into()))?;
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
        text(&mut pix, &self.title, (pl + pr - text_width(&self.title, 2.0)) / 2.0, TITLE_TOP_PX, 2.0, dark);
        text(&mut pix, &self.x_label, (pl + pr - text_width(&self.x_label, 1.0)) / 2.0, pb + 30.0, 1.0, dark);
        text(&mut pix, &self.y_label, 8.0, pt - Y_LABEL_ABOVE_PX, 1.0, dark);
        // Shaded ranges first, so that every line is drawn over them.
        for (k, s) in self.series.iter().enumerate() {
            if s.range.len() != s.points.len() || s.points.is_empty() {
                continue;
            }
            let [r, g, b] = PALETTE[k % PALETTE.len()];
            let mut shade = Paint::default();
            shade.set_color(Color::from_rgba8(r, g, b, BAND_ALPHA));
            shade.anti_alias = true;
            let mut path = PathBuilder::new();
            for (i, (&(x, _), &(_, high))) in s.points.iter().zip(&s.range).enumerate() {
                let (px, py) = (sx(x), sy(high.clamp(y0, y1)));
                if i == 0 { path.move_to(px, py) } else { path.line_to(px, py) }
            }
            for (&(x, _), &(low, _)) in s.points.iter().zip(&s.range).rev() {
                path.line_to(sx(x), sy(low.clamp(y0, y1)));
            }
            path.close();
            if let Some(p) = path.finish() {
                pix.fill_path(&p, &shade, tiny_skia::FillRule::Winding, Transform::identity(), None);
            }
        }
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
    let method = crate::experiment::run::Run::open(dir).map(|r| r.method.method).unwrap_or_else(|_| "run".into());
    let series = cols
        .iter()
        .zip(data)
        .map(|(name, points)| Series {
            name: name.trim_end_matches("_rate").replace('_', " "),
            points,
            range: Vec::new(),
        })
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

/// Success rate of several runs on one plot (the paper's Figure 5), each curve cut at `until`
/// environment steps when given (a comparison at one budget should not show what some runs
/// learned after it).
pub fn draw_runs_until(dirs: &[&Path], until: Option<u64>, out: &Path, title: &str) -> Result<(), SimError> {
    let folder = |dir: &Path| dir.file_name().map(|f| f.to_string_lossy().into_owned()).unwrap_or_default();
    let methods: Vec<String> = dirs
        .iter()
        .map(|d| crate::experiment::run::Run::open(d).map(|r| r.method.method).unwrap_or_else(|_| folder(d)))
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
        series.push(Series { name, points, range: Vec::new() });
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

/// One evaluation of a run: its step, the wall time before it, and its success rate.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct EvalPoint {
    pub step: f64,
    pub wall_s: f64,
    pub success: f64,
}

/// The seeds of one setting: at each evaluation (the i-th of every seed), the mean step, the
/// mean wall time, and the mean, lowest and highest success.
#[derive(Debug, Clone, PartialEq)]
pub struct SeedGroup {
    pub name: String,
    pub seeds: usize,
    pub step: Vec<f64>,
    pub wall_s: Vec<f64>,
    pub mean: Vec<f64>,
    pub low: Vec<f64>,
    pub high: Vec<f64>,
}

/// The setting a run folder belongs to: its name without a trailing `-s<seed>`.
pub fn setting_of(folder: &str) -> &str {
    match folder.rsplit_once("-s") {
        Some((setting, seed))
            if !setting.is_empty() && !seed.is_empty() && seed.bytes().all(|b| b.is_ascii_digit()) =>
        {
            setting
        }
        _ => folder,
    }
}

/// Groups runs (folder name, evaluations) into settings, in order of first appearance. Seeds
/// are matched by evaluation index (their steps differ by the few periods of the decision that
/// crosses an evaluation boundary), up to the evaluations every seed has.
pub fn seed_groups(runs: &[(String, Vec<EvalPoint>)]) -> Vec<SeedGroup> {
    let mut order: Vec<&str> = Vec::new();
    for (folder, _) in runs {
        let s = setting_of(folder);
        if !order.contains(&s) {
            order.push(s);
        }
    }
    order
        .into_iter()
        .map(|name| {
            let members: Vec<&Vec<EvalPoint>> =
                runs.iter().filter(|(f, _)| setting_of(f) == name).map(|(_, points)| points).collect();
            let len = members.iter().map(|p| p.len()).min().unwrap_or(0);
            let n = members.len() as f64;
            let column = |i: usize, f: fn(&EvalPoint) -> f64| members.iter().map(move |p| f(&p[i]));
            let mut g = SeedGroup {
                name: name.to_string(),
                seeds: members.len(),
                step: Vec::new(),
                wall_s: Vec::new(),
                mean: Vec::new(),
                low: Vec::new(),
                high: Vec::new(),
            };
            for i in 0..len {
                g.step.push(column(i, |p| p.step).sum::<f64>() / n);
                g.wall_s.push(column(i, |p| p.wall_s).sum::<f64>() / n);
                g.mean.push(column(i, |p| p.success).sum::<f64>() / n);
                g.low.push(column(i, |p| p.success).fold(f64::INFINITY, f64::min));
                g.high.push(column(i, |p| p.success).fold(f64::NEG_INFINITY, f64::max));
            }
            g
        })
        .collect()
}

const SECONDS_PER_HOUR: f64 = 3600.0;

/// The success rate of each setting's seeds (mean line, range shaded) against environment
/// steps and, below it, against wall-clock hours: one PNG. Runs are grouped by folder name
/// (`ours-24-s0`, `ours-24-s1`, … form `ours-24`); curves are cut at `until` steps if given.
pub fn draw_seed_bands(dirs: &[&Path], until: Option<u64>, out: &Path, title: &str) -> Result<(), SimError> {
    let mut runs = Vec::new();
    for dir in dirs {
        let folder = dir.file_name().map(|f| f.to_string_lossy().into_owned()).unwrap_or_default();
        let cols = read_csv_columns(&dir.join("eval.csv"), "step", &["wall_s", "success_rate"])?;
        let [walls, successes] = <[Vec<(f64, f64)>; 2]>::try_from(cols)
            .map_err(|_| SimError::Invalid(format!("{}: eval.csv columns", dir.display())))?;
        let points: Vec<EvalPoint> = walls
            .iter()
            .zip(&successes)
            .map(|(&(step, wall_s), &(_, success))| EvalPoint { step, wall_s, success })
            .filter(|p| until.is_none_or(|cap| p.step <= cap as f64))
            .collect();
        runs.push((folder, points));
    }
    let groups = seed_groups(&runs);
    let chart = |x_label: &str, x: &dyn Fn(&SeedGroup, usize) -> f64, title: String| Chart {
        title,
        x_label: x_label.into(),
        y_label: "success rate".into(),
        y_range: Some((0.0, 1.0)),
        series: groups
            .iter()
            .map(|g| Series {
                name: format!("{} ({})", g.name, g.seeds),
                points: (0..g.mean.len()).map(|i| (x(g, i), g.mean[i])).collect(),
                range: g.low.iter().copied().zip(g.high.iter().copied()).collect(),
            })
            .collect(),
    };
    let by_steps = chart("environment steps", &|g, i| g.step[i], title.to_string()).render()?;
    let by_hours = chart(
        "wall-clock hours (mean over seeds, evaluations included)",
        &|g, i| g.wall_s[i] / SECONDS_PER_HOUR,
        "the same against wall-clock time".into(),
    )
    .render()?;
    let mut pix = Pixmap::new(by_steps.width().max(by_hours.width()), by_steps.height() + by_hours.height())
        .ok_or_else(|| SimError::Invalid("chart size".into()))?;
    let paint = tiny_skia::PixmapPaint::default();
    pix.draw_pixmap(0, 0, by_steps.as_ref(), &paint, Transform::identity(), None);
    let below = i32::try_from(by_steps.height()).unwrap_or(i32::MAX);
    pix.draw_pixmap(0, below, by_hours.as_ref(), &paint, Transform::identity(), None);
    pix.save_png(out).map_err(|e| SimError::Invalid(format!("{}: {e}", out.display())))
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
            series: vec![Series { name: "a".into(), points: vec![(0.0, 0.0), (10.0, 1.0)], range: Vec::new() }],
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
                    range: Vec::new(),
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

    #[test]
    fn seeds_group_by_folder_and_match_by_evaluation() {
        let p = |step, wall_s, success| EvalPoint { step, wall_s, success };
        let runs = vec![
            ("a-s0".to_string(), vec![p(0.0, 0.0, 0.1), p(100.0, 10.0, 0.5), p(200.0, 20.0, 0.7)]),
            ("b".to_string(), vec![p(0.0, 0.0, 0.0)]),
            ("a-s1".to_string(), vec![p(0.0, 0.0, 0.3), p(102.0, 14.0, 0.9)]),
        ];
        let g = seed_groups(&runs);
        assert_eq!(g.len(), 2);
        assert_eq!((g[0].name.as_str(), g[0].seeds, g[1].name.as_str(), g[1].seeds), ("a", 2, "b", 1));
        // Up to the evaluations both seeds have; steps and walls averaged.
        assert_eq!(g[0].step, vec![0.0, 101.0]);
        assert_eq!(g[0].wall_s, vec![0.0, 12.0]);
        assert!((g[0].mean[0] - 0.2).abs() < 1e-12 && (g[0].mean[1] - 0.7).abs() < 1e-12);
        assert_eq!((g[0].low.clone(), g[0].high.clone()), (vec![0.1, 0.5], vec![0.3, 0.9]));
        assert_eq!(setting_of("her-small-ln-s12"), "her-small-ln");
        assert_eq!(setting_of("small-ln"), "small-ln");
        assert_eq!(setting_of("run-sx"), "run-sx");
        assert_eq!(setting_of("-s1"), "-s1");
    }

    #[test]
    fn a_range_is_shaded_between_its_bounds() {
        let chart = |range: Vec<(f64, f64)>| Chart {
            title: "t".into(),
            x_label: "x".into(),
            y_label: "y".into(),
            y_range: Some((0.0, 1.0)),
            series: vec![Series { name: "a".into(), points: vec![(0.0, 0.5), (10.0, 0.5)], range }],
        };
        let white = |pix: &Pixmap| {
            pix.pixels().iter().filter(|p| p.red() == 255 && p.green() == 255 && p.blue() == 255).count()
        };
        let plain = white(&chart(Vec::new()).render().unwrap());
        let shaded = white(&chart(vec![(0.2, 0.8), (0.2, 0.8)]).render().unwrap());
        // The shaded band covers about 60 % of the plot's height over its whole width.
        let plot_px = (WIDTH_PX as f32 - MARGIN_LEFT_PX - MARGIN_RIGHT_PX)
            * (HEIGHT_PX as f32 - MARGIN_TOP_PX - MARGIN_BOTTOM_PX);
        let lost = (plain - shaded) as f32;
        assert!(lost > 0.4 * plot_px && lost < 0.7 * plot_px, "{lost} of {plot_px} px shaded");
    }

    #[test]
    fn seed_bands_draw_from_run_folders() {
        let dir = tempfile::tempdir().unwrap();
        for (seed, rates) in [(0, ["0.1", "0.6"]), (1, ["0.3", "0.8"])] {
            let run = dir.path().join(format!("x-s{seed}"));
            std::fs::create_dir_all(&run).unwrap();
            std::fs::write(
                run.join("eval.csv"),
                format!("step,wall_s,success_rate\n0,0,{}\n1000,3600,{}\n", rates[0], rates[1]),
            )
            .unwrap();
        }
        let runs = [dir.path().join("x-s0"), dir.path().join("x-s1")];
        let out = dir.path().join("bands.png");
        draw_seed_bands(&[runs[0].as_path(), runs[1].as_path()], None, &out, "t").unwrap();
        let pix = Pixmap::load_png(&out).unwrap();
        assert_eq!((pix.width(), pix.height()), (WIDTH_PX, 2 * HEIGHT_PX));
    }
}
