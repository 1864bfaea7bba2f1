//! Figure 2 of the paper: evaluation return against environment steps, one
//! mean line and one shaded band per algorithm, one panel per task.
//!
//! PNG through plotters' bitmap backend, SVG through its SVG backend. Text is
//! drawn with the system's sans-serif font, found through fontconfig
//! (Debian: `fonts-dejavu-core`, which `scripts/setup.sh` installs where
//! missing); no font file is shipped.

use std::error::Error;
use std::path::{Path, PathBuf};

use plotters::coord::Shift;
use plotters::element::DashedPathElement;
use plotters::prelude::*;
use rpsa_core::Algo;

use crate::curves::{Band, EnvCurves};
use crate::error::{Result, ResultsError};

const FONT: &str = "sans-serif";
const PANEL: (u32, u32) = (560, 420);
const SINGLE: (u32, u32) = (860, 600);
const TITLE_H: u32 = 56;

/// The colour of an algorithm's line (fixed for the presets).
fn color(algo: &str, k: usize) -> RGBColor {
    match Algo::parse(algo) {
        Ok(Algo::RpsaRl) => RGBColor(214, 39, 40),
        Ok(Algo::R1esRl) => RGBColor(31, 119, 180),
        Ok(Algo::R1es) => RGBColor(44, 160, 44),
        Ok(Algo::Sac) => RGBColor(255, 127, 14),
        Ok(Algo::Td3) => RGBColor(23, 190, 207),
        Ok(Algo::RpsaTd3) => RGBColor(188, 189, 34),
        Ok(Algo::CemRl) => RGBColor(148, 103, 189),
        Err(_) => [
            RGBColor(148, 103, 189),
            RGBColor(140, 86, 75),
            RGBColor(227, 119, 194),
            RGBColor(127, 127, 127),
        ][k % 4],
    }
}

/// R1-ES-RL (the same loop as RPSA-RL with λ fixed) and reference rows are
/// dashed lines.
fn dashed(algo: &str) -> bool {
    !matches!(
        Algo::parse(algo),
        Ok(Algo::RpsaRl)
            | Ok(Algo::R1es)
            | Ok(Algo::Sac)
            | Ok(Algo::Td3)
            | Ok(Algo::RpsaTd3)
            | Ok(Algo::CemRl)
    )
}

/// Axis label of a step count: 0, 500, 10k, 1.5M.
fn fmt_steps(x: f64) -> String {
    let a = x.abs();
    if a >= 1e6 {
        format!("{}M", trim(x / 1e6))
    } else if a >= 1e4 {
        format!("{}k", trim(x / 1e3))
    } else {
        format!("{x:.0}")
    }
}

fn trim(v: f64) -> String {
    let s = format!("{v:.2}");
    s.trim_end_matches('0').trim_end_matches('.').to_string()
}

/// The seeds count(s) of an environment's curves, e.g. "3" or "2-3".
fn seeds_text(envs: &[EnvCurves]) -> String {
    let ns: Vec<usize> = envs
        .iter()
        .flat_map(|e| e.curves.iter().map(|c| c.seeds.len()))
        .collect();
    let (lo, hi) = (
        ns.iter().copied().min().unwrap_or(0),
        ns.iter().copied().max().unwrap_or(0),
    );
    if lo == hi {
        lo.to_string()
    } else {
        format!("{lo}-{hi}")
    }
}

fn band_text(band: Band, n: &str) -> String {
    match band {
        Band::Std => format!("line: mean over {n} seeds; band: ± 1 sample std"),
        Band::Ci95 { .. } => {
            format!("line: mean over {n} seeds; band: bootstrap 95% CI of the mean")
        }
    }
}

/// The place of the panel (a corner or the middle of a side; 40% of the
/// width, about a third of the height)
/// holds the fewest points of the lines and bands, for the legend.
fn legend_corner(e: &EnvCurves, (x0, x1): (f64, f64), (y0, y1): (f64, f64)) -> SeriesLabelPosition {
    let (w, h) = ((x1 - x0).max(1e-12), (y1 - y0).max(1e-12));
    let pts: Vec<(f64, f64)> = e
        .curves
        .iter()
        .flat_map(|c| {
            c.grid
                .iter()
                .enumerate()
                .flat_map(move |(i, &x)| [(x, c.mean[i]), (x, c.lo[i]), (x, c.hi[i])])
        })
        .map(|(x, y)| ((x - x0) / w, (y - y0) / h))
        .collect();
    // Horizontal side: 0 left, 1 right; vertical band: 0 bottom, 1 middle, 2 top.
    let count = |side: u8, band: u8| {
        pts.iter()
            .filter(|(u, v)| {
                let in_side = if side == 1 { *u > 0.6 } else { *u < 0.4 };
                let in_band = match band {
                    0 => *v < 0.35,
                    1 => *v > 0.3 && *v < 0.7,
                    _ => *v > 0.65,
                };
                in_side && in_band
            })
            .count()
    };
    [
        (SeriesLabelPosition::LowerRight, count(1, 0)),
        (SeriesLabelPosition::UpperRight, count(1, 2)),
        (SeriesLabelPosition::MiddleRight, count(1, 1)),
        (SeriesLabelPosition::LowerLeft, count(0, 0)),
        (SeriesLabelPosition::UpperLeft, count(0, 2)),
        (SeriesLabelPosition::MiddleLeft, count(0, 1)),
    ]
    .into_iter()
    .min_by_key(|(_, n)| *n)
    .map(|(p, _)| p)
    .unwrap_or(SeriesLabelPosition::LowerRight)
}

fn draw_panel<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    e: &EnvCurves,
    font_scale: f64,
    y_label: &str,
) -> Result<(), Box<dyn Error>>
where
    DB::ErrorType: 'static,
{
    let px = |p: f64| (p * font_scale).round() as u32;
    let x0 = e
        .curves
        .iter()
        .filter_map(|c| c.grid.first())
        .copied()
        .fold(f64::INFINITY, f64::min);
    let x1 = e
        .curves
        .iter()
        .filter_map(|c| c.grid.last())
        .copied()
        .fold(f64::NEG_INFINITY, f64::max);
    let (x0, mut x1) = if x0.is_finite() { (x0, x1) } else { (0.0, 1.0) };
    if x1 <= x0 {
        x1 = x0 + 1.0;
    }
    let vals = e
        .curves
        .iter()
        .flat_map(|c| c.lo.iter().chain(&c.hi).chain(&c.mean))
        .copied()
        .filter(|v| v.is_finite());
    let (mut y0, mut y1) = vals.fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), v| {
        (a.min(v), b.max(v))
    });
    if !y0.is_finite() {
        (y0, y1) = (0.0, 1.0);
    }
    // A flat curve (λ of R1-ES, fixed at 10) gets a range of ±5% of its
    // value, so that its tick labels stay distinct.
    let (span, mag) = (y1 - y0, y0.abs().max(y1.abs()));
    let pad = if span < 1e-2 * mag || span == 0.0 {
        0.05 * mag.max(1.0)
    } else {
        span * 0.06
    };
    let (y0, y1) = (y0 - pad, y1 + pad);
    let mut chart = ChartBuilder::on(area)
        .caption(&e.env, (FONT, px(22.0)))
        .margin(px(10.0))
        .x_label_area_size(px(44.0))
        .y_label_area_size(px(64.0))
        .build_cartesian_2d(x0..x1, y0..y1)?;
    chart
        .configure_mesh()
        .x_desc("environment steps")
        .y_desc(y_label)
        .x_labels(6)
        .y_labels(6)
        .x_label_formatter(&|x| fmt_steps(*x))
        .y_label_formatter(&|y| {
            if y.abs() >= 1000.0 {
                format!("{y:.0}")
            } else {
                trim(*y)
            }
        })
        .label_style((FONT, px(14.0)))
        .axis_desc_style((FONT, px(15.0)))
        .light_line_style(RGBColor(235, 235, 235))
        .draw()?;
    for (k, c) in e.curves.iter().enumerate() {
        let col = color(&c.algo, k);
        let mut poly: Vec<(f64, f64)> = c.grid.iter().copied().zip(c.hi.iter().copied()).collect();
        poly.extend(c.grid.iter().copied().zip(c.lo.iter().copied()).rev());
        if c.grid.len() > 1 {
            chart.draw_series(std::iter::once(Polygon::new(poly, col.mix(0.18).filled())))?;
        }
    }
    for (k, c) in e.curves.iter().enumerate() {
        let col = color(&c.algo, k);
        let style = col.stroke_width(2);
        let line: Vec<(f64, f64)> = c.grid.iter().copied().zip(c.mean.iter().copied()).collect();
        let label = format!("{} (n={})", c.algo, c.seeds.len());
        if dashed(&c.algo) {
            // Drawn over RPSA-RL's solid line, whose red shows in the gaps
            // where the two are the same (λ never moved).
            chart
                .draw_series(DashedLineSeries::new(line.clone(), 7, 5, style))?
                .label(label)
                .legend(move |(x, y)| {
                    DashedPathElement::new(vec![(x, y), (x + 22, y)], 7, 5, style)
                });
        } else {
            chart
                .draw_series(LineSeries::new(line.clone(), style))?
                .label(label)
                .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 22, y)], style));
        }
        if line.len() == 1 {
            chart.draw_series(line.iter().map(|&p| Circle::new(p, 3, col.filled())))?;
        }
    }
    chart
        .configure_series_labels()
        .position(legend_corner(e, (x0, x1), (y0, y1)))
        .background_style(WHITE.mix(0.85))
        .border_style(RGBColor(160, 160, 160))
        .label_font((FONT, px(13.0)))
        .draw()?;
    Ok(())
}

fn draw_figure<DB: DrawingBackend>(
    root: DrawingArea<DB, Shift>,
    envs: &[EnvCurves],
    band: Band,
    single: bool,
    y_label: &str,
) -> Result<(), Box<dyn Error>>
where
    DB::ErrorType: 'static,
{
    root.fill(&WHITE)?;
    let n = seeds_text(envs);
    let what = if y_label == RETURN_LABEL {
        if single {
            "Learning curve"
        } else {
            "Learning curves"
        }
        .to_string()
    } else {
        y_label.to_string()
    };
    let title = format!("{what} ({})", band_text(band, &n));
    // A title that fits the width (DejaVu Sans averages ~0.55 em a character).
    let width = root.dim_in_pixel().0 as f64;
    let size = (width / (title.chars().count() as f64 * 0.56))
        .clamp(10.0, if single { 18.0 } else { 24.0 });
    let body = root.titled(&title, (FONT, size))?;
    if single {
        draw_panel(&body, &envs[0], 1.15, y_label)?;
    } else {
        let cols = envs.len().clamp(1, 3);
        let rows = envs.len().div_ceil(cols);
        for (area, e) in body.split_evenly((rows, cols)).iter().zip(envs) {
            draw_panel(area, e, 1.0, y_label)?;
        }
    }
    root.present()?;
    Ok(())
}

fn render(
    path: &Path,
    size: (u32, u32),
    envs: &[EnvCurves],
    band: Band,
    single: bool,
    y_label: &str,
) -> Result<()> {
    let svg = path.extension().is_some_and(|x| x == "svg");
    let res = if svg {
        draw_figure(
            SVGBackend::new(path, size).into_drawing_area(),
            envs,
            band,
            single,
            y_label,
        )
    } else {
        draw_figure(
            BitMapBackend::new(path, size).into_drawing_area(),
            envs,
            band,
            single,
            y_label,
        )
    };
    res.map_err(|e| {
        let mut msg = e.to_string();
        if msg.to_lowercase().contains("font") {
            msg.push_str(
                " (text is drawn with the system's sans-serif font through fontconfig: \
                 install one, e.g. `apt-get install fonts-dejavu-core`, which scripts/setup.sh does)",
            );
        }
        ResultsError::Plot { path: path.to_path_buf(), msg }
    })?;
    match std::fs::metadata(path) {
        Ok(m) if m.len() > 0 => Ok(()),
        Ok(_) => Err(ResultsError::Plot {
            path: path.to_path_buf(),
            msg: "the file is empty".into(),
        }),
        Err(e) => Err(ResultsError::io(path, e)),
    }
}

/// A file name for an environment ID.
fn file_stem(env: &str) -> String {
    env.chars()
        .map(|c| {
            if c.is_ascii_alphanumeric() || c == '-' || c == '_' || c == '.' {
                c
            } else {
                '_'
            }
        })
        .collect()
}

/// The y axis of the learning curves.
const RETURN_LABEL: &str = "evaluation return";

/// Writes `figure2.png`/`.svg` (all tasks, 3 panels a row) and
/// `<env>.png`/`.svg` per task into `out`; returns the paths written.
pub fn figure2(envs: &[EnvCurves], band: Band, out: &Path) -> Result<Vec<PathBuf>> {
    figure_of(envs, band, out, RETURN_LABEL)
}

/// [`figure2`] with another quantity on the y axis (and in the title), e.g.
/// a metric of `metrics.jsonl` such as `es/lambda`.
pub fn figure_of(
    envs: &[EnvCurves],
    band: Band,
    out: &Path,
    y_label: &str,
) -> Result<Vec<PathBuf>> {
    if envs.is_empty() {
        return Err(ResultsError::Empty("nothing to plot".into()));
    }
    std::fs::create_dir_all(out).map_err(|e| ResultsError::io(out, e))?;
    let cols = envs.len().clamp(1, 3) as u32;
    let rows = envs.len().div_ceil(cols as usize) as u32;
    let size = (PANEL.0 * cols, PANEL.1 * rows + TITLE_H);
    let mut written = Vec::new();
    for ext in ["png", "svg"] {
        let p = out.join(format!("figure2.{ext}"));
        render(&p, size, envs, band, false, y_label)?;
        written.push(p);
    }
    for e in envs {
        for ext in ["png", "svg"] {
            let p = out.join(format!("{}.{ext}", file_stem(&e.env)));
            render(&p, SINGLE, std::slice::from_ref(e), band, true, y_label)?;
            written.push(p);
        }
    }
    Ok(written)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn step_labels() {
        assert_eq!(fmt_steps(0.0), "0");
        assert_eq!(fmt_steps(5000.0), "5000");
        assert_eq!(fmt_steps(25_000.0), "25k");
        assert_eq!(fmt_steps(1_500_000.0), "1.5M");
        assert_eq!(file_stem("Hopper-v5"), "Hopper-v5");
        assert_eq!(file_stem("a/b c"), "a_b_c");
    }
}
