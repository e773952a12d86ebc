//! `report.md` (tables, links to the figures) and `report.json` (every number; the schema is
//! docs/report-schema.md).

use super::super::{ExitError, EXIT_IO};
use hodo_report::analysis::{JointReport, Summary};
use hodo_report::compare::Comparison;
use hodo_report::Report;
use serde::Serialize;
use std::fmt::Write as _;
use std::path::Path;

/// `report.json`'s schema identifier.
pub const SCHEMA: &str = "hodo-gateway-report/1";

/// What was read.
#[derive(Debug, Clone, Serialize)]
pub struct Meta {
    /// The logs, as given.
    pub logs: Vec<String>,
    /// The config's path, or `<embedded default>`.
    pub config: String,
    /// `recorded` or `replayed`.
    pub mode: &'static str,
    /// Frames read (after the interface rule).
    pub frames: u64,
    /// Sensor frames of the config's joints.
    pub sensor_frames: u64,
    /// Estimate frames (recorded or produced by the core).
    pub estimate_frames: u64,
    /// Truth frames in the logs.
    pub truth_frames: u64,
    /// The truth CSV, if given.
    pub truth_csv: Option<String>,
    /// Its data rows.
    pub truth_csv_rows: usize,
    /// Estimate frames that found no sample.
    pub unplaced_estimate_frames: u64,
    /// Frames too far behind the newest sample (dropped).
    pub dropped_old_frames: u64,
    /// Sensor frames identical to one already read for their sample (ignored).
    pub duplicate_frames: u64,
    /// Sensor frames that differ from one already read for their sample (sample excluded).
    pub conflicting_frames: u64,
    /// The sessions (a silence longer than `cycle.max_silence_ms` begins one).
    pub sessions: Vec<hodo_report::collect::SessionInfo>,
    /// What the report warns about (also on stderr).
    pub warnings: Vec<String>,
}

#[derive(Serialize)]
struct Json<'a> {
    schema: &'static str,
    version: &'static str,
    input: &'a Meta,
    figures: &'a [String],
    report: &'a Report,
}

fn io_err(path: &Path, e: std::io::Error) -> anyhow::Error {
    ExitError::new(EXIT_IO, format!("{}: {e}", path.display())).into()
}

/// Write both files into `dir`.
pub fn write_all(dir: &Path, meta: &Meta, r: &Report, figures: &[String]) -> anyhow::Result<()> {
    let json = serde_json::to_string_pretty(&Json {
        schema: SCHEMA,
        version: env!("CARGO_PKG_VERSION"),
        input: meta,
        figures,
        report: r,
    })?;
    let p = dir.join("report.json");
    std::fs::write(&p, json + "\n").map_err(|e| io_err(&p, e))?;
    let p = dir.join("report.md");
    std::fs::write(&p, markdown(meta, r, figures)).map_err(|e| io_err(&p, e))?;
    Ok(())
}

fn num(v: Option<f64>, digits: usize) -> String {
    match v {
        Some(v) => format!("{v:.digits$}"),
        None => "—".into(),
    }
}

fn band_label(b: &[Option<f64>; 2]) -> String {
    match b {
        [Some(lo), Some(hi)] => format!("{lo}–{hi} Hz"),
        [Some(lo), None] => format!("> {lo} Hz"),
        _ => "?".into(),
    }
}

/// The Markdown summary.
pub fn markdown(meta: &Meta, r: &Report, figures: &[String]) -> String {
    let mut s = String::new();
    let _ = writeln!(s, "# Estimator report\n");
    for w in &meta.warnings {
        let _ = writeln!(s, "> **Warning:** {w}\n");
    }
    let _ = writeln!(
        s,
        "- Logs: {}",
        meta.logs
            .iter()
            .map(|l| format!("`{l}`"))
            .collect::<Vec<_>>()
            .join(", ")
    );
    let _ = writeln!(s, "- Config: `{}`", meta.config);
    let _ = writeln!(
        s,
        "- Estimates: {}",
        if meta.mode == "recorded" {
            "as recorded in the logs (the gateway's `Joint*_Estimates` frames)"
        } else {
            "computed by running the gateway core over the logs' sensor frames (as `replay`), with this config"
        }
    );
    let truth = match (&meta.truth_csv, meta.truth_frames) {
        (Some(t), _) => format!("`{t}` ({} rows)", meta.truth_csv_rows),
        (None, n) if n > 0 => format!("truth frames in the log ({n})"),
        _ => "none".into(),
    };
    let _ = writeln!(s, "- Truth: {truth}");
    let _ = writeln!(
        s,
        "- Frames: {} read, {} sensor frames of the config's joints, {} estimate frames{}",
        meta.frames,
        meta.sensor_frames,
        meta.estimate_frames,
        if meta.unplaced_estimate_frames + meta.dropped_old_frames > 0 {
            format!(
                " ({} estimate frames without a sample, {} frames too late to place)",
                meta.unplaced_estimate_frames, meta.dropped_old_frames
            )
        } else {
            String::new()
        }
    );
    let _ = writeln!(
        s,
        "- Window: {:.3}–{:.3} s since the first sample; margin {} s at both ends of every segment; lag searched over {}…{} ms\n",
        r.window_s[0], r.window_s[1], r.margin_s, r.lag_range_ms[0], r.lag_range_ms[1]
    );
    let _ = writeln!(
        s,
        "Reference `q̈_ref`: the link encoder angle, central second difference, `sosfiltfilt` with the \
         configured Butterworth (order {}, {} Hz at {} Hz). `Baseline` is the report's own: backward \
         second difference through the same Butterworth run causally. Error = estimate − reference, \
         in rad/s²; band errors from the amplitude spectra of estimate and reference.\n",
        r.filter_order, r.cutoff_hz, r.fs_hz
    );
    let bands: Vec<String> = r.bands_hz.iter().take(3).map(band_label).collect();
    for j in &r.joints {
        joint_section(&mut s, j, &bands);
    }
    if !r.force.is_empty() {
        let _ = writeln!(s, "## Interaction force\n");
        let _ = writeln!(s, "| estimate | axis | samples | mean (N) | RMS (N) | RMS error vs truth (N) | max error (N) | mean error (N) |");
        let _ = writeln!(s, "|---|---|---|---|---|---|---|---|");
        for f in &r.force {
            for (axis, v) in [("x", &f.x), ("y", &f.y)] {
                let _ = writeln!(
                    s,
                    "| {} | {axis} | {} | {:.3} | {:.3} | {} | {} | {} |",
                    f.name,
                    v.samples,
                    v.mean,
                    v.rms,
                    num(v.rms_vs_truth, 3),
                    num(v.max_abs_vs_truth, 3),
                    num(v.mean_vs_truth, 3)
                );
            }
        }
        let _ = writeln!(s);
    }
    if !figures.is_empty() {
        let _ = writeln!(s, "## Figures\n");
        for f in figures {
            let _ = writeln!(s, "![{f}]({f})\n");
        }
    }
    s
}

fn cmp_cells(c: Option<&Comparison>, nbands: usize) -> String {
    let Some(c) = c else {
        // RMS, max, mean, lag, RMS aligned, and the bands: as many cells as a comparison.
        return std::iter::repeat_n(" — |", 5 + nbands).collect();
    };
    let mut s = format!(
        " {:.4} | {:.4} | {:+.4} | {} | {} |",
        c.rms,
        c.max_abs,
        c.mean,
        num(c.lag_ms, 0),
        num(c.rms_aligned, 4)
    );
    for b in 0..nbands {
        let _ = write!(s, " {} |", num(c.bands_rms.get(b).copied(), 4));
    }
    s
}

fn joint_section(s: &mut String, j: &JointReport, bands: &[String]) {
    let _ = writeln!(s, "## Joint {}\n", j.joint);
    let used = j.segments.iter().filter(|g| g.used).count();
    let _ = writeln!(
        s,
        "{} samples in the window, {} without a link encoder frame, {} invalid; {} segment(s), {} used, {} interior samples.\n",
        j.samples, j.link_missing, j.link_invalid, j.segments.len(), used, j.interior_samples
    );
    if j.status != "ok" {
        let _ = writeln!(s, "**No numbers for this joint: {}.**\n", j.status);
        return;
    }
    let has_truth = j.estimates.iter().any(|e| e.vs_truth.is_some());
    let _ = write!(
        s,
        "| estimate | valid | invalid | RMS | max | mean | lag (ms) | RMS aligned |"
    );
    for b in bands {
        let _ = write!(s, " {b} |");
    }
    if has_truth {
        let _ = write!(s, " RMS vs truth |");
    }
    let _ = writeln!(s);
    let cols = 8 + bands.len() + usize::from(has_truth);
    let _ = writeln!(s, "{}", "|---".repeat(cols) + "|");
    for e in &j.estimates {
        let _ = write!(
            s,
            "| {}{} | {} | {} |{}",
            e.name,
            if e.computed { " (report)" } else { "" },
            e.valid_samples,
            e.invalid_samples + e.missing_samples,
            cmp_cells(e.vs_reference.as_ref(), bands.len())
        );
        if has_truth {
            let _ = write!(s, " {} |", num(e.vs_truth.as_ref().map(|c| c.rms), 4));
        }
        let _ = writeln!(s);
    }
    let _ = writeln!(s, "\nErrors against `q̈_ref` in rad/s² (RMS, max |e|, mean e, band RMS); `invalid` counts interior samples flagged invalid or missing, which are excluded.\n");
    if let Some(f) = &j.reference_vs_truth {
        let _ = writeln!(
            s,
            "Reference against the truth (the floor of the comparison): RMS {:.4} rad/s² in the interior ({} samples), {:.4} with the segment ends kept; bands {}.\n",
            f.interior.rms,
            f.interior.samples,
            f.rms_ends_kept,
            f.interior
                .bands_rms
                .iter()
                .zip(bands)
                .map(|(v, b)| format!("{b}: {v:.4}"))
                .collect::<Vec<_>>()
                .join(", ")
        );
    }
    let rows: Vec<&Summary> = [j.torque.as_ref(), j.ext_torque.as_ref()]
        .into_iter()
        .flatten()
        .collect();
    if !rows.is_empty() {
        let _ = writeln!(
            s,
            "| signal | samples | invalid | mean (N·m) | RMS | min | max | RMS error vs truth |"
        );
        let _ = writeln!(s, "|---|---|---|---|---|---|---|---|");
        for t in rows {
            let _ = writeln!(
                s,
                "| {} | {} | {} | {:.4} | {:.4} | {:.4} | {:.4} | {} |",
                t.name,
                t.samples,
                t.invalid_samples,
                t.mean,
                t.rms,
                t.min,
                t.max,
                num(t.rms_vs_truth, 4)
            );
        }
        let _ = writeln!(s);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_row_without_a_comparison_has_as_many_cells_as_one_with() {
        let c = Comparison {
            samples: 1,
            rms: 1.0,
            max_abs: 1.0,
            mean: 0.0,
            lag_ms: None,
            rms_aligned: None,
            bands_rms: vec![1.0; 3],
            band_samples: 1,
        };
        let cells = |s: &str| s.matches('|').count();
        assert_eq!(cells(&cmp_cells(None, 3)), cells(&cmp_cells(Some(&c), 3)));
        assert_eq!(cells(&cmp_cells(Some(&c), 3)), 5 + 3);
    }
}
