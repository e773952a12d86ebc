//! `report`'s PNG figures, drawn with `plotters` and the embedded DejaVu Sans
//! (`assets/fonts/`, no system fonts):
//!
//! | file | size (px) | what |
//! |---|---|---|
//! | `joint<N>_timeseries.png` | 1200 × 600 | a window of the reference, every estimate (and the truth) over time (paper 1, Fig. 6b/7b) |
//! | `joint<N>_spectra.png` | 1200 × 900 | amplitude spectra 0–8 Hz of reference and estimates (Fig. 6c/7c), and of each error (Fig. 9) |
//! | `joint<N>_rms.png` | 1200 × 600 | RMS error per estimate: total and per band |
//! | `joint<N>_torque.png` | 1200 × 700 | `Torque` and `ExtTorque` over the time series' window, against the truth when present |
//! | `force.png` | 1200 × 700 | force estimates against the truth, x and y (paper 2, Fig. 9–10), when truth is present |
//!
//! The time series shows the middle 2 s (`--window`) of the longest segment's interior; the
//! spectra use the middle of that interior, at most 60 s (resolution 1/60 Hz or better), and
//! where an estimate is invalid there its value is replaced by the reference's (the error by 0).

use hodo_report::analysis::{JointData, Report, Window, BANDS_HZ};
use hodo_report::collect::Recording;
use hodo_report::spectrum::amplitude_spectrum;
use plotters::coord::types::RangedCoordf64;
use plotters::prelude::*;
use std::path::Path;

/// Time-series figure size.
pub const TIMESERIES_PX: (u32, u32) = (1200, 600);
/// Spectra figure size.
pub const SPECTRA_PX: (u32, u32) = (1200, 900);
/// RMS bar chart size.
pub const RMS_PX: (u32, u32) = (1200, 600);
/// Force figure size.
pub const FORCE_PX: (u32, u32) = (1200, 700);
/// Torque figure size.
pub const TORQUE_PX: (u32, u32) = (1200, 700);

/// Highest frequency of the spectra (Hz): 0–8 Hz as in the paper, with room for the 8 Hz line.
const SPECTRUM_MAX_HZ: f64 = 8.5;

static FONT: &[u8] = include_bytes!("../../../assets/fonts/DejaVuSans.ttf");

type DrawResult<T> = Result<T, Box<dyn std::error::Error>>;

/// Estimate colours (tab10), in estimate order; the reference is black, the truth grey.
const COLORS: [RGBColor; 8] = [
    RGBColor(31, 119, 180),
    RGBColor(255, 127, 14),
    RGBColor(44, 160, 44),
    RGBColor(214, 39, 40),
    RGBColor(148, 103, 189),
    RGBColor(140, 86, 75),
    RGBColor(227, 119, 194),
    RGBColor(23, 190, 207),
];

fn color(i: usize) -> RGBColor {
    COLORS[i % COLORS.len()]
}

/// Width of the legend column at the right of every panel (px): the legend never covers data.
const LEGEND_PX: u32 = 250;

/// One legend entry: label, colour, and whether its mark is a bar (else a line).
type Entry = (String, RGBColor, bool);

/// Split `area` into the plot (left) and the legend column (right).
fn with_legend<'a>(
    area: &DrawingArea<BitMapBackend<'a>, plotters::coord::Shift>,
) -> (
    DrawingArea<BitMapBackend<'a>, plotters::coord::Shift>,
    DrawingArea<BitMapBackend<'a>, plotters::coord::Shift>,
) {
    let w = area.dim_in_pixel().0;
    area.split_horizontally(w.saturating_sub(LEGEND_PX))
}

/// Draw the legend entries top-down in the legend column.
fn draw_legend(
    area: &DrawingArea<BitMapBackend<'_>, plotters::coord::Shift>,
    entries: &[Entry],
    font_px: u32,
) -> DrawResult<()> {
    let step = font_px as i32 + 8;
    let top = 50;
    for (k, (label, c, bar)) in entries.iter().enumerate() {
        let y = top + k as i32 * step;
        if *bar {
            area.draw(&Rectangle::new([(8, y - 6), (22, y + 6)], c.filled()))?;
        } else {
            area.draw(&PathElement::new([(4, y), (26, y)], c.stroke_width(3)))?;
        }
        area.draw(&Text::new(
            label.clone(),
            (32, y - font_px as i32 / 2),
            ("sans-serif", font_px),
        ))?;
    }
    Ok(())
}

/// The part of the segment `a`–`b` with `lo ≤ y ≤ hi` (None when it is all outside).
fn clip_y(a: (f64, f64), b: (f64, f64), lo: f64, hi: f64) -> Option<((f64, f64), (f64, f64))> {
    let (mut t0, mut t1) = (0.0f64, 1.0f64);
    let dy = b.1 - a.1;
    for (p, q) in [(-dy, a.1 - lo), (dy, hi - a.1)] {
        if p == 0.0 {
            if q < 0.0 {
                return None;
            }
        } else {
            let r = q / p;
            if p < 0.0 {
                t0 = t0.max(r);
            } else {
                t1 = t1.min(r);
            }
        }
    }
    if t0 > t1 {
        return None;
    }
    let at = |t: f64| (a.0 + t * (b.0 - a.0), a.1 + t * dy);
    Some((at(t0), at(t1)))
}

/// Draw a series as separate straight segments between consecutive finite points (a NaN
/// breaks the line; a finite point between two breaks is a dot), each clipped to `lo..=hi`.
/// Separate segments have no joins: a polyline of thick segments drawn as one path gets
/// mitred joins that overshoot at sharp corners, drawing values that are not in the data. So
/// every pixel column of the line lies within the data's range over that column, plus the
/// stroke width. Returns whether anything was drawn.
pub fn draw_line<DB: DrawingBackend>(
    chart: &mut ChartContext<'_, DB, Cartesian2d<RangedCoordf64, RangedCoordf64>>,
    pts: &[(f64, f64)],
    (lo, hi): (f64, f64),
    style: ShapeStyle,
) -> DrawResult<bool>
where
    DB::ErrorType: 'static,
{
    let ok = |p: &(f64, f64)| p.0.is_finite() && p.1.is_finite();
    let mut segs = Vec::new();
    let mut dots = Vec::new();
    for (k, p) in pts.iter().enumerate() {
        if !ok(p) {
            continue;
        }
        let prev = k > 0 && ok(&pts[k - 1]);
        let next = pts.get(k + 1).is_some_and(ok);
        if next {
            if let Some(s) = clip_y(*p, pts[k + 1], lo, hi) {
                segs.push(s);
            }
        } else if !prev && (lo..=hi).contains(&p.1) {
            dots.push(*p);
        }
    }
    let drawn = !segs.is_empty() || !dots.is_empty();
    chart.draw_series(
        segs.into_iter()
            .map(|(a, b)| PathElement::new(vec![a, b], style)),
    )?;
    let r = style.stroke_width.max(1);
    chart.draw_series(
        dots.into_iter()
            .map(|p| Circle::new(p, r, style.color.filled())),
    )?;
    Ok(drawn)
}

/// Register the embedded font as `sans-serif` (once per process): every figure's text.
pub(crate) fn register_font() -> DrawResult<()> {
    static ONCE: std::sync::Once = std::sync::Once::new();
    let mut res = Ok(());
    ONCE.call_once(|| {
        res = plotters::style::register_font("sans-serif", FontStyle::Normal, FONT)
            .map_err(|_| "the embedded font is not a valid TTF".to_string());
    });
    res.map_err(Into::into)
}

fn range_of<'a>(vals: impl Iterator<Item = &'a f64>) -> (f64, f64) {
    let (mut lo, mut hi) = (f64::INFINITY, f64::NEG_INFINITY);
    for v in vals.filter(|v| v.is_finite()) {
        lo = lo.min(*v);
        hi = hi.max(*v);
    }
    if !lo.is_finite() {
        return (-1.0, 1.0);
    }
    let pad = ((hi - lo) * 0.05).max(1e-9);
    (lo - pad, hi + pad)
}

/// Draw every figure; returns their file names (relative to `dir`).
pub fn draw_all(
    dir: &Path,
    r: &Report,
    data: &[JointData],
    rec: &Recording,
    stop: impl Fn() -> bool,
) -> DrawResult<Vec<String>> {
    register_font()?;
    let mut files = Vec::new();
    let mut force_window = None;
    for (jr, d) in r.joints.iter().zip(data) {
        if jr.status != "ok" || stop() {
            continue;
        }
        if let Some(w) = d.timeseries.as_ref().filter(|w| w.reference.len() > 1) {
            let name = format!("joint{}_timeseries.png", d.joint);
            timeseries(&dir.join(&name), r.fs_hz, d, w)?;
            files.push(name);
            force_window.get_or_insert((w.row0, w.t0_s, w.reference.len()));
            if let Some(js) = rec.joints.get(d.joint - 1) {
                let name = format!("joint{}_torque.png", d.joint);
                torque(
                    &dir.join(&name),
                    r.fs_hz,
                    d.joint,
                    js,
                    w.row0,
                    w.t0_s,
                    w.reference.len(),
                )?;
                files.push(name);
            }
        }
        if let Some(w) = d.spectrum.as_ref().filter(|w| w.reference.len() > 1) {
            let name = format!("joint{}_spectra.png", d.joint);
            spectra(&dir.join(&name), r.fs_hz, d, w)?;
            files.push(name);
        }
        let name = format!("joint{}_rms.png", d.joint);
        rms_bars(&dir.join(&name), r, jr)?;
        files.push(name);
    }
    if let Some((row0, t0, len)) = force_window {
        if rec.force.truth_fx.iter().any(|v| v.is_finite()) && !rec.force.estimates.is_empty() {
            let name = "force.png".to_string();
            force(&dir.join(&name), r.fs_hz, rec, row0, t0, len)?;
            files.push(name);
        }
    }
    Ok(files)
}

fn timeseries(path: &Path, fs: f64, d: &JointData, w: &Window) -> DrawResult<()> {
    let t = |i: usize| w.t0_s + i as f64 / fs;
    let range = 0..w.reference.len();
    let root = BitMapBackend::new(path, TIMESERIES_PX).into_drawing_area();
    root.fill(&WHITE)?;
    let (plot, legend) = with_legend(&root);
    let mut entries: Vec<Entry> = Vec::new();
    // The vertical range follows the reference, the truth and the filtered estimates: an
    // unfiltered one (`…Raw`) is noise of tens of rad/s² and is drawn clipped, thin and light.
    let scaled: Vec<usize> = (0..d.names.len())
        .filter(|&n| !d.names[n].ends_with("Raw"))
        .collect();
    let all = range.clone().flat_map(|i| {
        std::iter::once(&w.reference[i])
            .chain(std::iter::once(&w.truth[i]))
            .chain(scaled.iter().map(move |&n| &w.estimates[n][i]))
    });
    let (lo, hi) = range_of(all);
    let (lo, hi) = (lo - 0.15 * (hi - lo), hi + 0.15 * (hi - lo));
    let mut chart = ChartBuilder::on(&plot)
        .caption(
            format!(
                "Joint {}: acceleration estimates and the zero-phase reference",
                d.joint
            ),
            ("sans-serif", 24),
        )
        .margin(12)
        .x_label_area_size(45)
        .y_label_area_size(70)
        .build_cartesian_2d(t(range.start)..t(range.end - 1), lo..hi)?;
    chart
        .configure_mesh()
        .x_desc("time since the first sample (s)")
        .y_desc("joint acceleration (rad/s²)")
        .label_style(("sans-serif", 16))
        .axis_desc_style(("sans-serif", 18))
        .light_line_style(RGBColor(235, 235, 235))
        .draw()?;
    for (n, (name, e)) in d.names.iter().zip(&w.estimates).enumerate() {
        let raw = name.ends_with("Raw");
        let c = color(n);
        let style = if raw {
            c.mix(0.2).stroke_width(1)
        } else {
            c.stroke_width(2)
        };
        let pts: Vec<(f64, f64)> = range.clone().map(|i| (t(i), e[i])).collect();
        if draw_line(&mut chart, &pts, (lo, hi), style)? {
            let label = if raw {
                format!("{name} (clipped)")
            } else {
                name.clone()
            };
            entries.push((label, c, false));
        }
    }
    let g = RGBColor(120, 120, 120);
    let pts: Vec<(f64, f64)> = range.clone().map(|i| (t(i), w.truth[i])).collect();
    if draw_line(&mut chart, &pts, (lo, hi), g.stroke_width(2))? {
        entries.push(("truth".into(), g, false));
    }
    let pts: Vec<(f64, f64)> = range.clone().map(|i| (t(i), w.reference[i])).collect();
    if draw_line(&mut chart, &pts, (lo, hi), BLACK.stroke_width(2))? {
        entries.push(("reference (zero-phase)".into(), BLACK, false));
    }
    draw_legend(&legend, &entries, 15)?;
    root.present()?;
    Ok(())
}

fn spectra(path: &Path, fs: f64, d: &JointData, w: &Window) -> DrawResult<()> {
    let reference = &w.reference;
    let (f, ref_amp) = amplitude_spectrum(reference, fs, SPECTRUM_MAX_HZ);
    let mut est_amp = Vec::new();
    let mut err_amp = Vec::new();
    for e in &w.estimates {
        let x: Vec<f64> = e
            .iter()
            .zip(reference)
            .map(|(v, r)| if v.is_finite() { *v } else { *r })
            .collect();
        let err: Vec<f64> = x.iter().zip(reference).map(|(a, b)| a - b).collect();
        est_amp.push(amplitude_spectrum(&x, fs, SPECTRUM_MAX_HZ).1);
        err_amp.push(amplitude_spectrum(&err, fs, SPECTRUM_MAX_HZ).1);
    }
    let root = BitMapBackend::new(path, SPECTRA_PX).into_drawing_area();
    root.fill(&WHITE)?;
    let (top, bottom) = root.split_vertically(SPECTRA_PX.1 / 2);
    let secs = reference.len() as f64 / fs;
    let panels = [
        (
            top,
            format!("Joint {}: amplitude spectra, {secs:.1} s window", d.joint),
            "amplitude (rad/s²)",
            est_amp,
            true,
        ),
        (
            bottom,
            format!(
                "Joint {}: amplitude spectra of the error (estimate − reference)",
                d.joint
            ),
            "error amplitude (rad/s²)",
            err_amp,
            false,
        ),
    ];
    for (panel, title, ylab, amps, with_ref) in panels {
        let (area, legend) = with_legend(&panel);
        let mut entries: Vec<Entry> = Vec::new();
        let hi = amps
            .iter()
            .flatten()
            .chain(if with_ref { ref_amp.iter() } else { [].iter() })
            .fold(0.0f64, |m, v| m.max(*v))
            .max(1e-9)
            * 1.08;
        let mut chart = ChartBuilder::on(&area)
            .caption(title, ("sans-serif", 22))
            .margin(12)
            .x_label_area_size(42)
            .y_label_area_size(70)
            .build_cartesian_2d(0.0..SPECTRUM_MAX_HZ, 0.0..hi)?;
        chart
            .configure_mesh()
            .x_desc("frequency (Hz)")
            .y_desc(ylab)
            .x_labels(18)
            .label_style(("sans-serif", 15))
            .axis_desc_style(("sans-serif", 17))
            .light_line_style(RGBColor(235, 235, 235))
            .draw()?;
        for (n, (name, a)) in d.names.iter().zip(&amps).enumerate() {
            // An estimate without a valid sample in the window has no spectrum of its own.
            if !w.estimates[n].iter().any(|v| v.is_finite()) {
                continue;
            }
            let c = color(n);
            let pts: Vec<(f64, f64)> = f.iter().copied().zip(a.iter().copied()).collect();
            if draw_line(&mut chart, &pts, (0.0, hi), c.stroke_width(2))? {
                entries.push((name.clone(), c, false));
            }
        }
        if with_ref {
            let pts: Vec<(f64, f64)> = f.iter().copied().zip(ref_amp.iter().copied()).collect();
            if draw_line(&mut chart, &pts, (0.0, hi), BLACK.stroke_width(2))? {
                entries.push(("reference".into(), BLACK, false));
            }
        }
        draw_legend(&legend, &entries, 14)?;
    }
    root.present()?;
    Ok(())
}

fn rms_bars(path: &Path, r: &Report, jr: &hodo_report::analysis::JointReport) -> DrawResult<()> {
    let groups: Vec<(String, Vec<f64>)> = jr
        .estimates
        .iter()
        .filter_map(|e| {
            let c = e.vs_reference.as_ref()?;
            let mut v = vec![c.rms];
            v.extend((0..3).map(|b| c.bands_rms.get(b).copied().unwrap_or(0.0)));
            Some((e.name.clone(), v))
        })
        .collect();
    let labels = ["total".to_string()]
        .into_iter()
        .chain(
            BANDS_HZ
                .iter()
                .take(3)
                .map(|[lo, hi]| format!("{lo}–{hi} Hz")),
        )
        .collect::<Vec<_>>();
    let hi = groups
        .iter()
        .flat_map(|(_, v)| v)
        .fold(0.0f64, |m, v| m.max(*v))
        .max(1e-9)
        * 1.1;
    let root = BitMapBackend::new(path, RMS_PX).into_drawing_area();
    root.fill(&WHITE)?;
    let (plot, legend) = with_legend(&root);
    let mut entries: Vec<Entry> = Vec::new();
    let n = groups.len().max(1);
    let mut chart = ChartBuilder::on(&plot)
        .caption(
            format!(
                "Joint {}: RMS error against the reference, total and per band",
                jr.joint
            ),
            ("sans-serif", 24),
        )
        .margin(12)
        .x_label_area_size(45)
        .y_label_area_size(70)
        .build_cartesian_2d(0.0..n as f64, 0.0..hi)?;
    let names: Vec<String> = groups.iter().map(|(g, _)| g.clone()).collect();
    chart
        .configure_mesh()
        .disable_x_mesh()
        .x_labels(n * 2 + 1)
        .x_label_formatter(&|x| {
            let i = x.floor() as usize;
            if (x - x.floor() - 0.5).abs() < 1e-6 {
                names.get(i).cloned().unwrap_or_default()
            } else {
                String::new()
            }
        })
        .y_desc("RMS error (rad/s²)")
        .label_style(("sans-serif", 15))
        .axis_desc_style(("sans-serif", 17))
        .light_line_style(RGBColor(235, 235, 235))
        .draw()?;
    let w = 0.8 / labels.len() as f64;
    for (b, label) in labels.iter().enumerate() {
        let c = color(b);
        chart.draw_series(groups.iter().enumerate().map(|(g, (_, v))| {
            let x0 = g as f64 + 0.1 + b as f64 * w;
            Rectangle::new([(x0, 0.0), (x0 + w * 0.9, v[b])], c.filled())
        }))?;
        if !groups.is_empty() {
            entries.push((label.clone(), c, true));
        }
    }
    draw_legend(&legend, &entries, 15)?;
    let _ = r;
    root.present()?;
    Ok(())
}

/// A panel of a quantity over time (the torque and force figures): caption, axes and mesh.
fn time_panel<'a, 'b>(
    area: &'a DrawingArea<BitMapBackend<'b>, plotters::coord::Shift>,
    caption: &str,
    y_desc: &str,
    t: std::ops::Range<f64>,
    (lo, hi): (f64, f64),
) -> DrawResult<ChartContext<'a, BitMapBackend<'b>, Cartesian2d<RangedCoordf64, RangedCoordf64>>> {
    let mut chart = ChartBuilder::on(area)
        .caption(caption, ("sans-serif", 22))
        .margin(12)
        .x_label_area_size(40)
        .y_label_area_size(70)
        .build_cartesian_2d(t, lo..hi)?;
    chart
        .configure_mesh()
        .x_desc("time since the first sample (s)")
        .y_desc(y_desc)
        .label_style(("sans-serif", 15))
        .axis_desc_style(("sans-serif", 17))
        .light_line_style(RGBColor(235, 235, 235))
        .draw()?;
    Ok(chart)
}

/// `Torque` (Hooke's law) and `ExtTorque` (the momentum observer) of one joint over `len`
/// rows from `row0`, each against its truth column when the recording has one.
#[allow(clippy::too_many_arguments)]
fn torque(
    path: &Path,
    fs: f64,
    joint: usize,
    js: &hodo_report::collect::JointSeries,
    row0: usize,
    t0: f64,
    len: usize,
) -> DrawResult<()> {
    let rows = row0..(row0 + len).min(js.torque.values.len());
    let t = |i: usize| t0 + (i - row0) as f64 / fs;
    let root = BitMapBackend::new(path, TORQUE_PX).into_drawing_area();
    root.fill(&WHITE)?;
    let (top, bottom) = root.split_vertically(TORQUE_PX.1 / 2);
    for (panel, col, truth, what) in [
        (top, &js.torque, &js.truth_tau, "joint torque (Hooke's law)"),
        (bottom, &js.ext_torque, &js.truth_tau_ext, "external torque"),
    ] {
        let (area, legend) = with_legend(&panel);
        let truth_at = |i: usize| truth.get(i).copied().unwrap_or(f64::NAN);
        let vals: Vec<f64> = rows
            .clone()
            .flat_map(|i| col.get(i).into_iter().chain(Some(truth_at(i))))
            .collect();
        let (lo, hi) = range_of(vals.iter());
        let mut chart = time_panel(
            &area,
            &format!("Joint {joint}: {} against the truth", col.name),
            &format!("{what} (N·m)"),
            t(rows.start)..t(rows.end.saturating_sub(1)),
            (lo, hi),
        )?;
        let mut entries: Vec<Entry> = Vec::new();
        let pts: Vec<(f64, f64)> = rows
            .clone()
            .map(|i| (t(i), col.get(i).unwrap_or(f64::NAN)))
            .collect();
        if draw_line(&mut chart, &pts, (lo, hi), color(0).stroke_width(2))? {
            entries.push((col.name.clone(), color(0), false));
        }
        let pts: Vec<(f64, f64)> = rows.clone().map(|i| (t(i), truth_at(i))).collect();
        if draw_line(&mut chart, &pts, (lo, hi), BLACK.stroke_width(2))? {
            entries.push(("truth".into(), BLACK, false));
        }
        draw_legend(&legend, &entries, 14)?;
    }
    root.present()?;
    Ok(())
}

fn force(
    path: &Path,
    fs: f64,
    rec: &Recording,
    row0: usize,
    t0: f64,
    len: usize,
) -> DrawResult<()> {
    let rows = row0..(row0 + len).min(rec.len());
    let t = |i: usize| t0 + (i - row0) as f64 / fs;
    let root = BitMapBackend::new(path, FORCE_PX).into_drawing_area();
    root.fill(&WHITE)?;
    let (top, bottom) = root.split_vertically(FORCE_PX.1 / 2);
    for (axis, panel, truth) in [
        ("x", top, &rec.force.truth_fx),
        ("y", bottom, &rec.force.truth_fy),
    ] {
        let (area, legend) = with_legend(&panel);
        let mut entries: Vec<Entry> = Vec::new();
        let cols: Vec<(&str, &hodo_report::collect::Column)> = rec
            .force
            .estimates
            .iter()
            .map(|(n, x, y)| (n.as_str(), if axis == "x" { x } else { y }))
            .collect();
        let vals: Vec<f64> = rows
            .clone()
            .flat_map(|i| {
                cols.iter()
                    .filter_map(move |(_, c)| c.get(i))
                    .chain(truth.get(i).copied())
            })
            .collect();
        let (lo, hi) = range_of(vals.iter());
        let mut chart = time_panel(
            &area,
            &format!("Interaction force F{axis}: estimates against the truth"),
            &format!("F{axis} (N)"),
            t(rows.start)..t(rows.end.saturating_sub(1)),
            (lo, hi),
        )?;
        for (n, (name, c)) in cols.iter().enumerate() {
            let col = color(n);
            let pts: Vec<(f64, f64)> = rows
                .clone()
                .map(|i| (t(i), c.get(i).unwrap_or(f64::NAN)))
                .collect();
            if draw_line(&mut chart, &pts, (lo, hi), col.stroke_width(2))? {
                entries.push(((*name).to_string(), col, false));
            }
        }
        let pts: Vec<(f64, f64)> = rows
            .clone()
            .map(|i| (t(i), truth.get(i).copied().unwrap_or(f64::NAN)))
            .collect();
        if draw_line(&mut chart, &pts, (lo, hi), BLACK.stroke_width(2))? {
            entries.push(("truth".into(), BLACK, false));
        }
        draw_legend(&legend, &entries, 14)?;
    }
    root.present()?;
    Ok(())
}

#[cfg(test)]
mod tests;
