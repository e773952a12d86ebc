//! `--report DIR`: `torque.png` (measured vs predicted joint torque on the held-out rows,
//! and the residuals), `accel.png` (each accelerometer's X axis, measured vs fitted) and
//! `parameters.png` (each identified parameter's deviation from the base with its 95 %
//! interval, in units of the base value), drawn with `plotters` and the embedded font.

use hodo_identify::{Identified, Source};
use plotters::prelude::*;
use std::path::Path;

type R<T> = Result<T, Box<dyn std::error::Error>>;

fn range(v: impl Iterator<Item = f64>) -> (f64, f64) {
    let (mut lo, mut hi) = (f64::INFINITY, f64::NEG_INFINITY);
    for x in v.filter(|x| x.is_finite()) {
        lo = lo.min(x);
        hi = hi.max(x);
    }
    if !lo.is_finite() {
        return (-1.0, 1.0);
    }
    let pad = ((hi - lo) * 0.05).max(1e-9);
    (lo - pad, hi + pad)
}

/// Draw the figures; their file names.
pub fn draw(dir: &Path, id: &Identified) -> R<Vec<String>> {
    crate::cli::report::figures::register_font()?;
    let n = id.residual_rms_nm.len();
    Ok(vec![
        torque_figure(dir, id, n)?,
        accel_figure(dir, id, n)?,
        parameters_figure(dir, id)?,
    ])
}

/// Torque: one row per joint, measured and predicted; residual below. The file's name.
fn torque_figure(dir: &Path, id: &Identified, n: usize) -> R<String> {
    let name = "torque.png".to_string();
    let path = dir.join(&name);
    let root = BitMapBackend::new(&path, (1200, 300 * n as u32 + 100)).into_drawing_area();
    root.fill(&WHITE)?;
    let rows = root.split_evenly((n, 2));
    let v = &id.validation;
    let (t0, t1) = range(v.iter().map(|r| r.0));
    for j in 0..n {
        let (lo, hi) = range(v.iter().flat_map(|r| [r.1[j], r.2[j]]));
        let mut c = ChartBuilder::on(&rows[2 * j])
            .caption(
                format!("joint {}: held-out torque", j + 1),
                ("sans-serif", 18),
            )
            .margin(8)
            .x_label_area_size(30)
            .y_label_area_size(60)
            .build_cartesian_2d(t0..t1, lo..hi)?;
        c.configure_mesh().x_desc("t (s)").y_desc("N·m").draw()?;
        c.draw_series(
            v.iter()
                .map(|r| Circle::new((r.0, r.1[j]), 1, BLACK.filled())),
        )?
        .label("measured")
        .legend(|(x, y)| Circle::new((x, y), 3, BLACK.filled()));
        c.draw_series(
            v.iter()
                .map(|r| Circle::new((r.0, r.2[j]), 1, RED.filled())),
        )?
        .label("predicted")
        .legend(|(x, y)| Circle::new((x, y), 3, RED.filled()));
        c.configure_series_labels()
            .background_style(WHITE.mix(0.85))
            .border_style(BLACK)
            .draw()?;
        let (lo, hi) = range(v.iter().map(|r| r.1[j] - r.2[j]));
        let mut c = ChartBuilder::on(&rows[2 * j + 1])
            .caption(format!("joint {}: residual", j + 1), ("sans-serif", 18))
            .margin(8)
            .x_label_area_size(30)
            .y_label_area_size(60)
            .build_cartesian_2d(t0..t1, lo..hi)?;
        c.configure_mesh().x_desc("t (s)").y_desc("N·m").draw()?;
        c.draw_series(
            v.iter()
                .map(|r| Circle::new((r.0, r.1[j] - r.2[j]), 1, BLUE.filled())),
        )?;
    }
    root.present()?;
    Ok(name)
}

/// The accelerometers' X axis, measured and fitted. The file's name.
fn accel_figure(dir: &Path, id: &Identified, n: usize) -> R<String> {
    let name = "accel.png".to_string();
    let path = dir.join(&name);
    let root = BitMapBackend::new(&path, (1200, 300 * n as u32)).into_drawing_area();
    root.fill(&WHITE)?;
    let rows = root.split_evenly((n, 1));
    for (j, f) in id.accel_fit.iter().enumerate() {
        let (t0, t1) = range(f.iter().map(|r| r.0));
        let (lo, hi) = range(f.iter().flat_map(|r| [r.1, r.2]));
        let mut c = ChartBuilder::on(&rows[j])
            .caption(
                format!("link {} accelerometer X", j + 1),
                ("sans-serif", 18),
            )
            .margin(8)
            .x_label_area_size(30)
            .y_label_area_size(60)
            .build_cartesian_2d(t0..t1, lo..hi)?;
        c.configure_mesh().x_desc("t (s)").y_desc("V").draw()?;
        c.draw_series(LineSeries::new(f.iter().map(|r| (r.0, r.1)), BLACK))?
            .label("measured")
            .legend(|(x, y)| PathElement::new([(x, y), (x + 20, y)], BLACK));
        c.draw_series(LineSeries::new(f.iter().map(|r| (r.0, r.2)), RED))?
            .label("fitted")
            .legend(|(x, y)| PathElement::new([(x, y), (x + 20, y)], RED));
        c.configure_series_labels()
            .background_style(WHITE.mix(0.85))
            .border_style(BLACK)
            .draw()?;
    }
    root.present()?;
    Ok(name)
}

/// Parameters: (value − base)/|base| with ±1.96σ/|base|. The file's name.
fn parameters_figure(dir: &Path, id: &Identified) -> R<String> {
    let name = "parameters.png".to_string();
    let path = dir.join(&name);
    let pts: Vec<(String, f64, f64)> = id
        .params
        .iter()
        .filter_map(|p| match p.source {
            Source::Identified { sigma } if p.base.abs() > 0.0 && sigma.is_finite() => Some((
                format!("{}.{}", p.table.trim_start_matches("estimator."), p.key),
                (p.value - p.base) / p.base.abs(),
                1.96 * sigma / p.base.abs(),
            )),
            _ => None,
        })
        .filter(|p| !p.0.contains("zero_offset"))
        .collect();
    let h = 40 + 22 * pts.len() as u32;
    let root = BitMapBackend::new(&path, (1200, h.max(200))).into_drawing_area();
    root.fill(&WHITE)?;
    let (lo, hi) = range(pts.iter().flat_map(|p| [p.1 - p.2, p.1 + p.2]));
    let (lo, hi) = (lo.min(-0.05), hi.max(0.05));
    let (left, right) = root.split_horizontally(420);
    for (i, p) in pts.iter().enumerate() {
        left.draw(&Text::new(
            p.0.clone(),
            (5, 30 + 22 * i as i32),
            ("sans-serif", 14),
        ))?;
    }
    let mut c = ChartBuilder::on(&right)
        .caption(
            "identified − base, relative to the base (95 % interval)",
            ("sans-serif", 16),
        )
        .margin(8)
        .x_label_area_size(30)
        .build_cartesian_2d(lo..hi, -(pts.len() as f64)..0.5)?;
    c.configure_mesh().disable_y_mesh().y_labels(0).draw()?;
    for (i, p) in pts.iter().enumerate() {
        let y = -(i as f64);
        c.draw_series(std::iter::once(PathElement::new(
            [(p.1 - p.2, y), (p.1 + p.2, y)],
            BLUE.stroke_width(2),
        )))?;
        c.draw_series(std::iter::once(Circle::new((p.1, y), 3, BLUE.filled())))?;
    }
    root.present()?;
    Ok(name)
}
