//! PNG plots (plotters, DejaVu Sans embedded through ab_glyph: no system font needed).

use std::path::Path;
use std::sync::Once;

use plotters::prelude::*;

use crate::run::{Logs, Sample};

static FONT: Once = Once::new();

fn register() {
    FONT.call_once(|| {
        // The font is a valid TTF shipped inside the `dejavu` crate.
        let _ = plotters::style::register_font(
            "sans-serif",
            FontStyle::Normal,
            dejavu::sans::regular(),
        );
    });
}

type Res = Result<(), Box<dyn std::error::Error>>;

const AXES: [&str; 3] = ["x", "y", "z"];

/// Three stacked panels sharing time: `series[i]` lines and a ±`env[i]` envelope.
fn three_panel(
    path: &Path,
    title: &str,
    unit: &str,
    t: &[f64],
    lines: &[[Vec<f64>; 3]],
    env: Option<&[Vec<f64>; 3]>,
) -> Res {
    register();
    let root = BitMapBackend::new(path, (1000, 900)).into_drawing_area();
    root.fill(&WHITE)?;
    let (top, rest) = root.split_vertically(40);
    top.draw(&Text::new(title, (20, 10), ("sans-serif", 22).into_font()))?;
    let panels = rest.split_evenly((3, 1));
    let t0 = t.first().copied().unwrap_or(0.0);
    let t1 = t.last().copied().unwrap_or(1.0).max(t0 + 1.0);
    for (i, panel) in panels.iter().enumerate() {
        // Scale to what follows the first 2 % of the run, so the initial transient
        // (P₀ of several degrees) does not flatten the steady state; it is clipped.
        let skip = t
            .iter()
            .position(|x| *x >= t0 + 0.02 * (t1 - t0))
            .unwrap_or(0);
        let mut ymax: f64 = 1e-12;
        for l in lines {
            ymax = l[i]
                .iter()
                .skip(skip)
                .fold(ymax, |m, v| if v.is_finite() { m.max(v.abs()) } else { m });
        }
        if let Some(e) = env {
            ymax = e[i]
                .iter()
                .skip(skip)
                .fold(ymax, |m, v| if v.is_finite() { m.max(*v) } else { m });
        }
        ymax *= 1.1;
        let mut chart = ChartBuilder::on(panel)
            .margin(8)
            .x_label_area_size(35)
            .y_label_area_size(80)
            .build_cartesian_2d(t0..t1, -ymax..ymax)?;
        chart
            .configure_mesh()
            .x_desc("time [s]")
            .y_desc(format!("{} [{unit}]", AXES[i]))
            .label_style(("sans-serif", 14))
            .draw()?;
        for (k, l) in lines.iter().enumerate() {
            let color = if lines.len() == 1 {
                BLUE.mix(1.0)
            } else {
                Palette99::pick(k).mix(0.35)
            };
            chart.draw_series(LineSeries::new(
                t.iter().zip(&l[i]).map(|(a, b)| (*a, b.clamp(-ymax, ymax))),
                color.stroke_width(1),
            ))?;
        }
        if let Some(e) = env {
            for sign in [1.0, -1.0] {
                chart.draw_series(LineSeries::new(
                    t.iter().zip(&e[i]).map(|(a, b)| (*a, sign * b.min(ymax))),
                    RED.stroke_width(2),
                ))?;
            }
        }
    }
    root.present()?;
    Ok(())
}

fn split(samples: &[Sample], f: impl Fn(&Sample) -> [f64; 3], scale: f64) -> [Vec<f64>; 3] {
    [0, 1, 2].map(|i| samples.iter().map(|s| f(s)[i] * scale).collect())
}

/// `attitude_error.png`, `bias_error.png`, `covariance.png`, `residuals.png` for one run.
pub fn plot_run(dir: &Path, name: &str, logs: &Logs) -> Res {
    // Every 20th step (1 Hz) keeps the images light.
    let s: Vec<Sample> = logs.samples.iter().step_by(20).copied().collect();
    plot_errors(dir, name, &s)?;
    plot_residuals(dir, name, &logs.residuals)
}

/// `attitude_error.png`, `bias_error.png` and `covariance.png` from samples.
pub fn plot_errors(dir: &Path, name: &str, s: &[Sample]) -> Res {
    let t: Vec<f64> = s.iter().map(|x| x.t).collect();
    let deg = 180.0 / std::f64::consts::PI;
    three_panel(
        &dir.join("attitude_error.png"),
        &format!("{name}: attitude error per body axis and the filter's ±3σ"),
        "deg",
        &t,
        &[split(s, |x| x.err, deg)],
        Some(&split(s, |x| x.sigma, 3.0 * deg)),
    )?;
    three_panel(
        &dir.join("bias_error.png"),
        &format!("{name}: gyro bias error and ±3σ"),
        "deg/s",
        &t,
        &[split(s, |x| x.bias_err, deg)],
        Some(&split(s, |x| x.bias_sigma, 3.0 * deg)),
    )?;
    simple(
        &dir.join("covariance.png"),
        &format!("{name}: covariance size"),
        "time [s]",
        "trace P [rad² + (rad/s)²] (log10)",
        &[(
            "trace P",
            t.iter()
                .copied()
                .zip(s.iter().map(|x| x.trace_p.log10()))
                .collect(),
        )],
        None,
    )
}

/// `residuals.png`: each measurement's angle from its prediction, `(t, sensor, deg)`.
pub fn plot_residuals(dir: &Path, name: &str, residuals: &[(f64, &'static str, f64)]) -> Res {
    let mut by_sensor: Vec<(&str, Vec<(f64, f64)>)> = Vec::new();
    for sensor in ["star", "sun1", "sun2", "mag"] {
        // The 20 Hz magnetometer is thinned to 1 Hz to keep the points apart.
        let every = if sensor == "mag" { 20 } else { 1 };
        let pts: Vec<(f64, f64)> = residuals
            .iter()
            .filter(|r| r.1 == sensor)
            .step_by(every)
            .map(|r| (r.0, r.2))
            .collect();
        if !pts.is_empty() {
            by_sensor.push((sensor, pts));
        }
    }
    simple(
        &dir.join("residuals.png"),
        &format!("{name}: angle between each measurement and its prediction before the update"),
        "time [s]",
        "residual [deg]",
        &by_sensor,
        None,
    )
}

/// One panel of named point sets, optionally with a horizontal band.
pub fn simple(
    path: &Path,
    title: &str,
    xdesc: &str,
    ydesc: &str,
    sets: &[(&str, Vec<(f64, f64)>)],
    band: Option<(f64, f64)>,
) -> Res {
    register();
    let root = BitMapBackend::new(path, (1000, 500)).into_drawing_area();
    root.fill(&WHITE)?;
    let all = sets
        .iter()
        .flat_map(|s| s.1.iter())
        .filter(|p| p.1.is_finite());
    let (mut x0, mut x1, mut y0, mut y1) = (f64::MAX, f64::MIN, f64::MAX, f64::MIN);
    for p in all {
        x0 = x0.min(p.0);
        x1 = x1.max(p.0);
        y0 = y0.min(p.1);
        y1 = y1.max(p.1);
    }
    if let Some(b) = band {
        y0 = y0.min(b.0);
        y1 = y1.max(b.1);
    }
    if x0 > x1 {
        (x0, x1, y0, y1) = (0.0, 1.0, 0.0, 1.0);
    }
    let pad = (y1 - y0).abs().max(1e-9) * 0.05;
    let mut chart = ChartBuilder::on(&root)
        .caption(title, ("sans-serif", 20))
        .margin(10)
        .x_label_area_size(40)
        .y_label_area_size(80)
        .build_cartesian_2d(x0..x1.max(x0 + 1e-9), (y0 - pad)..(y1 + pad))?;
    chart
        .configure_mesh()
        .x_desc(xdesc)
        .y_desc(ydesc)
        .label_style(("sans-serif", 14))
        .draw()?;
    for (k, (name, pts)) in sets.iter().enumerate() {
        let c = Palette99::pick(k).mix(0.8);
        chart
            .draw_series(pts.iter().map(|p| Circle::new(*p, 1, c.filled())))?
            .label(*name)
            .legend(move |(x, y)| Circle::new((x, y), 4, c.filled()));
    }
    if let Some((lo, hi)) = band {
        for v in [lo, hi] {
            chart
                .draw_series(LineSeries::new([(x0, v), (x1, v)], RED.stroke_width(2)))?
                .label("95 % χ² band")
                .legend(|(x, y)| PathElement::new([(x, y), (x + 15, y)], RED));
        }
    }
    chart
        .configure_series_labels()
        .background_style(WHITE.mix(0.8))
        .border_style(BLACK)
        .label_font(("sans-serif", 14))
        .draw()?;
    root.present()?;
    Ok(())
}

/// `mc_errors.png` (every run's error overlaid, with the mean ±3σ) and `mc_nees.png`.
pub fn plot_mc(dir: &Path, mc: &crate::campaigns::montecarlo::MonteCarlo) -> Res {
    let deg = 180.0 / std::f64::consts::PI;
    let aligned = crate::campaigns::montecarlo::align(&mc.series);
    let len = aligned.first().map_or(0, |s| s.len());
    let step = (len / 600).max(1);
    let t: Vec<f64> = aligned
        .first()
        .map(|s| s.iter().step_by(step).map(|x| x.t).collect())
        .unwrap_or_default();
    let lines: Vec<[Vec<f64>; 3]> = aligned
        .iter()
        .map(|s| {
            let s: Vec<Sample> = s.iter().step_by(step).copied().collect();
            split(&s, |x| x.err, deg)
        })
        .collect();
    let n = aligned.len().max(1) as f64;
    let env: [Vec<f64>; 3] = [0, 1, 2].map(|i| {
        (0..t.len())
            .map(|k| {
                3.0 * deg
                    * (aligned
                        .iter()
                        .map(|s| s[k * step].sigma[i].powi(2))
                        .sum::<f64>()
                        / n)
                        .sqrt()
            })
            .collect()
    });
    three_panel(
        &dir.join("mc_errors.png"),
        &format!(
            "{}: attitude error of {} runs and the mean filter ±3σ",
            mc.aggregate.scenario,
            mc.series.len()
        ),
        "deg",
        &t,
        &lines,
        Some(&env),
    )?;
    simple(
        &dir.join("mc_nees.png"),
        &format!(
            "{}: attitude NEES averaged over {} runs (3 expected)",
            mc.aggregate.scenario,
            mc.series.len()
        ),
        "time [s]",
        "mean NEES",
        &[("run-averaged NEES", mc.nees_series.clone())],
        Some(mc.nees_band),
    )
}

/// A named set of `(x, y, relative 1σ of y)` points.
pub type ErrorPoints = (String, Vec<(f64, f64, f64)>);

/// A log–log panel: point sets with relative ±1σ error bars, and fitted curves.
pub fn loglog(
    path: &Path,
    title: &str,
    xdesc: &str,
    ydesc: &str,
    points: &[ErrorPoints],
    curves: &[(String, Vec<(f64, f64)>)],
) -> Res {
    register();
    let root = BitMapBackend::new(path, (1000, 700)).into_drawing_area();
    root.fill(&WHITE)?;
    let (mut x0, mut x1, mut y0, mut y1) = (f64::MAX, f64::MIN, f64::MAX, f64::MIN);
    for (x, y, r) in points.iter().flat_map(|s| s.1.iter()) {
        if *x > 0.0 && *y > 0.0 {
            x0 = x0.min(*x);
            x1 = x1.max(*x);
            y0 = y0.min(y * (1.0 - r).max(0.1));
            y1 = y1.max(y * (1.0 + r));
        }
    }
    if x0 > x1 {
        (x0, x1, y0, y1) = (1.0, 10.0, 1.0, 10.0);
    }
    let mut chart = ChartBuilder::on(&root)
        .caption(title, ("sans-serif", 20))
        .margin(10)
        .x_label_area_size(40)
        .y_label_area_size(90)
        .build_cartesian_2d(
            (x0 / 1.5..x1 * 1.5).log_scale(),
            (y0 / 1.5..y1 * 1.5).log_scale(),
        )?;
    chart
        .configure_mesh()
        .x_desc(xdesc)
        .y_desc(ydesc)
        .y_label_formatter(&|v| format!("{v:.1e}"))
        .label_style(("sans-serif", 14))
        .draw()?;
    for (k, (name, pts)) in points.iter().enumerate() {
        let c = Palette99::pick(k).mix(0.9);
        chart.draw_series(pts.iter().map(|p| {
            PathElement::new(
                [(p.0, p.1 * (1.0 - p.2).max(0.1)), (p.0, p.1 * (1.0 + p.2))],
                c.stroke_width(1),
            )
        }))?;
        chart
            .draw_series(pts.iter().map(|p| Circle::new((p.0, p.1), 3, c.filled())))?
            .label(name.as_str())
            .legend(move |(x, y)| Circle::new((x, y), 4, c.filled()));
    }
    for (k, (name, pts)) in curves.iter().enumerate() {
        let c = Palette99::pick(k).mix(0.6);
        chart
            .draw_series(LineSeries::new(pts.iter().copied(), c.stroke_width(2)))?
            .label(name.as_str())
            .legend(move |(x, y)| PathElement::new([(x, y), (x + 15, y)], c.stroke_width(2)));
    }
    chart
        .configure_series_labels()
        .position(SeriesLabelPosition::UpperRight)
        .background_style(WHITE.mix(0.8))
        .border_style(BLACK)
        .label_font(("sans-serif", 14))
        .draw()?;
    root.present()?;
    Ok(())
}
