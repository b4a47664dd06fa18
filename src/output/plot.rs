//! Line plots as PNG (plotters' bitmap backend with an embedded DejaVu Sans font, so nothing
//! depends on the fonts of the machine).

#[cfg(feature = "plots")]
use std::path::Path;
#[cfg(feature = "plots")]
use std::sync::Once;

#[cfg(feature = "plots")]
use plotters::prelude::*;

#[cfg(feature = "plots")]
use crate::scenario::Scenario;
#[cfg(feature = "plots")]
use crate::sim::SpeedRun;
#[cfg(feature = "plots")]
use plotters::style::FontStyle;

#[cfg(feature = "plots")]
static FONT: &[u8] = include_bytes!("../../assets/fonts/DejaVuSans.ttf");
#[cfg(feature = "plots")]
static REGISTER: Once = Once::new();

/// One curve: a legend label and `(x, y)` points.
#[derive(Debug, Clone)]
pub struct Series {
    /// Legend text.
    pub label: String,
    /// Points.
    pub points: Vec<(f64, f64)>,
}

#[cfg(feature = "plots")]
const COLORS: [RGBColor; 6] = [
    RGBColor(31, 119, 180),
    RGBColor(255, 127, 14),
    RGBColor(44, 160, 44),
    RGBColor(214, 39, 40),
    RGBColor(148, 103, 189),
    RGBColor(140, 86, 75),
];

#[cfg(feature = "plots")]
/// Draws the series into a 1000 × 600 PNG at `path`.
///
/// # Errors
/// Font registration or drawing/encoding errors, as text.
pub fn line_plot(
    path: &Path,
    title: &str,
    x_label: &str,
    y_label: &str,
    series: &[Series],
) -> Result<(), String> {
    let mut font_err = None;
    REGISTER.call_once(|| {
        if plotters::style::register_font("sans-serif", FontStyle::Normal, FONT).is_err() {
            font_err = Some("cannot load the embedded font".to_string());
        }
    });
    if let Some(e) = font_err {
        return Err(e);
    }
    let (mut x0, mut x1, mut y0, mut y1) = (f64::MAX, f64::MIN, f64::MAX, f64::MIN);
    for s in series {
        for &(x, y) in &s.points {
            x0 = x0.min(x);
            x1 = x1.max(x);
            y0 = y0.min(y);
            y1 = y1.max(y);
        }
    }
    if x0 > x1 {
        return Err("nothing to plot".to_string());
    }
    if x1 <= x0 {
        x1 = x0 + 1.0;
    }
    if y1 <= y0 {
        let h = y0.abs().max(1.0) * 1e-3;
        y0 -= h;
        y1 += h;
    }
    let pad = 0.05 * (y1 - y0);
    let (y0, y1) = (y0 - pad, y1 + pad);
    let root = BitMapBackend::new(path, (1000, 600)).into_drawing_area();
    root.fill(&WHITE).map_err(|e| e.to_string())?;
    let mut chart = ChartBuilder::on(&root)
        .caption(title, ("sans-serif", 26))
        .margin(15)
        .x_label_area_size(45)
        .y_label_area_size(90)
        .build_cartesian_2d(x0..x1, y0..y1)
        .map_err(|e| e.to_string())?;
    chart
        .configure_mesh()
        .x_desc(x_label)
        .y_desc(y_label)
        .label_style(("sans-serif", 16))
        .axis_desc_style(("sans-serif", 18))
        .y_label_formatter(&|v| format_tick(*v))
        .draw()
        .map_err(|e| e.to_string())?;
    for (i, s) in series.iter().enumerate() {
        let color = COLORS[i % COLORS.len()];
        chart
            .draw_series(LineSeries::new(
                s.points.iter().copied(),
                color.stroke_width(2),
            ))
            .map_err(|e| e.to_string())?
            .label(s.label.clone())
            .legend(move |(x, y)| {
                PathElement::new(vec![(x, y), (x + 20, y)], color.stroke_width(3))
            });
    }
    chart
        .configure_series_labels()
        .background_style(WHITE.mix(0.85))
        .border_style(BLACK)
        .label_font(("sans-serif", 16))
        .draw()
        .map_err(|e| e.to_string())?;
    root.present().map_err(|e| e.to_string())?;
    Ok(())
}

#[cfg(feature = "plots")]
fn format_tick(v: f64) -> String {
    let a = v.abs();
    if a == 0.0 {
        "0".to_string()
    } else if !(1e-2..1e4).contains(&a) {
        format!("{v:.2e}")
    } else {
        format!("{v:.3}")
            .trim_end_matches('0')
            .trim_end_matches('.')
            .to_string()
    }
}

#[cfg(feature = "plots")]
/// The run plots of `railtrack run`: probe responses and contact force around the flat impact
/// (the seed's Figs. 4–6), one curve per speed, as `rail_acceleration.png`,
/// `rail_velocity.png`, `rail_displacement.png` and `contact_force.png` in `out`; for a vehicle
/// on several wheels also `contact_force_wheels.png` (every wheel at the highest speed).
///
/// # Errors
/// A PNG that cannot be written.
pub fn write_run_plots(scenario: &Scenario, runs: &[SpeedRun], out: &Path) -> Result<(), String> {
    type Pick = fn(&crate::sim::HistoryRow) -> f64;
    let impact = scenario.flat_impact_x_m();
    // (file, title, y label, column, scale, half window in s)
    let plots: [(&str, &str, &str, Pick, f64, f64); 4] = [
        (
            "rail_acceleration.png",
            "Rail acceleration at the probe",
            "acceleration (m/s²)",
            |r| r.rail_acc_probe_m_s2,
            1.0,
            0.006,
        ),
        (
            "rail_velocity.png",
            "Rail velocity at the probe",
            "velocity (m/s)",
            |r| r.rail_vel_probe_m_s,
            1.0,
            0.006,
        ),
        (
            "rail_displacement.png",
            "Rail displacement at the probe",
            "displacement (mm)",
            |r| r.rail_disp_probe_m,
            1e3,
            0.03,
        ),
        (
            "contact_force.png",
            "Wheel–rail contact force",
            "contact force (kN)",
            |r| r.contact_force_n,
            1e-3,
            0.006,
        ),
    ];
    for (file, title, ylabel, pick, scale, half) in plots {
        let window = |run: &SpeedRun| {
            let t_imp = (impact - scenario.run.start_x_m) / (run.summary.speed_kmh / 3.6);
            let pts: Vec<(f64, f64)> = run
                .history
                .iter()
                .filter(|r| (r.t_s - t_imp).abs() <= half)
                .map(|r| ((r.t_s - t_imp) * 1e3, pick(r) * scale))
                .collect();
            (pts.len() >= 2).then_some(pts)
        };
        // Around the flat impact when every run reaches it, else the whole runs.
        let windows: Option<Vec<_>> = runs.iter().map(window).collect();
        let (points, x_label, what): (Vec<Vec<(f64, f64)>>, &str, String) = match windows {
            Some(w) => (
                w,
                "time from impact (ms)",
                format!("{title} — time from the flat impact at x = {impact} m"),
            ),
            None => (
                runs.iter()
                    .map(|run| {
                        run.history
                            .iter()
                            .map(|r| (r.t_s, pick(r) * scale))
                            .collect()
                    })
                    .collect(),
                "time (s)",
                title.to_string(),
            ),
        };
        let series: Vec<Series> = runs
            .iter()
            .zip(points)
            .map(|(run, points)| Series {
                label: format!("{} km/h", run.summary.speed_kmh),
                points,
            })
            .collect();
        let path = out.join(file);
        line_plot(&path, &what, x_label, ylabel, &series)
            .map_err(|e| format!("cannot write {}: {e}", path.display()))?;
    }
    write_wheel_forces_plot(runs, out)
}

/// `contact_force_wheels.png`: a vehicle on several wheels, every wheel's contact force over
/// the run at the highest speed (nothing for one wheel).
#[cfg(feature = "plots")]
fn write_wheel_forces_plot(runs: &[SpeedRun], out: &Path) -> Result<(), String> {
    if let Some(run) = runs
        .iter()
        .filter(|r| r.n_wheels > 1)
        .max_by(|a, b| a.summary.speed_kmh.total_cmp(&b.summary.speed_kmh))
    {
        let m = run.n_wheels;
        let series: Vec<Series> = (0..m)
            .map(|j| Series {
                label: format!("wheel {j}"),
                points: run
                    .history
                    .iter()
                    .enumerate()
                    .map(|(i, r)| (r.t_s, run.wheel_forces_n[i * m + j] * 1e-3))
                    .collect(),
            })
            .collect();
        let path = out.join("contact_force_wheels.png");
        line_plot(
            &path,
            &format!(
                "Contact force of every wheel at {} km/h",
                run.summary.speed_kmh
            ),
            "time (s)",
            "contact force (kN)",
            &series,
        )
        .map_err(|e| format!("cannot write {}: {e}", path.display()))?;
    }
    Ok(())
}

#[cfg(feature = "plots")]
/// The log–log receptance plot of `railtrack receptance`.
///
/// # Errors
/// The PNG cannot be written.
pub fn write_receptance_plot(
    path: &Path,
    rows: &[crate::analysis::receptance::ReceptanceRow],
) -> Result<(), String> {
    type Pick = fn(&crate::analysis::receptance::ReceptanceRow) -> f64;
    let series = |label: &str, f: Pick| Series {
        label: label.to_string(),
        points: rows
            .iter()
            .map(|r| (r.frequency_hz.log10(), f(r).log10()))
            .collect(),
    };
    line_plot(
        path,
        "Track point receptance",
        "log10 frequency (Hz)",
        "log10 receptance (m/N)",
        &[
            series("rail, mid-span", |r| r.rail_mid_span_m_n),
            series("rail, over sleeper", |r| r.rail_over_sleeper_m_n),
            series("sleeper", |r| r.sleeper_m_n),
        ],
    )
}
