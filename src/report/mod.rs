//! Reports: time-history CSV and SVG figures of slews (circular dashed,
//! noncircular solid), and (for design runs) `report.md`. Reports read
//! results; they never run simulations.

pub mod design;
pub mod sweep;

use crate::fsutil::write_atomic;
use crate::plot::{chart_svg, Chart, Series};
use crate::sim::slew::HistoryRow;
use std::path::Path;

/// A labelled time history for the figures.
pub struct Trace<'a> {
    pub label: String,
    /// Circular cases are drawn dashed.
    pub dashed: bool,
    pub color: usize,
    pub rows: &'a [HistoryRow],
}

/// CSV of a time history: t, θ, θ̇, q…, tip deflection, ea, i, τs; every
/// `stride`-th dense sample (the step ends when stride = samples per step).
pub fn history_csv(rows: &[HistoryRow], stride: usize) -> String {
    let nq = rows.first().map_or(0, |r| r.q.len());
    let mut s = String::from("t_s,theta_rad,rate_rad_s");
    for i in 1..=nq {
        s.push_str(&format!(",q{i}_m"));
    }
    s.push_str(",tip_m,ea_v,current_a,torque_n_m\n");
    let last = rows.len().saturating_sub(1);
    for (k, r) in rows.iter().enumerate() {
        if k % stride.max(1) != 0 && k != last {
            continue;
        }
        s.push_str(&format!("{:.9e},{:.12e},{:.12e}", r.t, r.theta, r.rate));
        for q in &r.q {
            s.push_str(&format!(",{q:.12e}"));
        }
        s.push_str(&format!(
            ",{:.12e},{:.12e},{:.12e},{:.12e}\n",
            r.tip, r.ea, r.current, r.torque
        ));
    }
    s
}

/// At most `max` evenly strided points of a signal, for figures.
fn decimate(rows: &[HistoryRow], f: impl Fn(&HistoryRow) -> f64, max: usize) -> Vec<(f64, f64)> {
    let stride = rows.len().div_ceil(max.max(1)).max(1);
    let mut v: Vec<(f64, f64)> = rows.iter().step_by(stride).map(|r| (r.t, f(r))).collect();
    if let Some(l) = rows.last() {
        v.push((l.t, f(l)));
    }
    v
}

/// The limits and events drawn on a slew's figures (those known).
#[derive(Clone, Copy, Debug, Default)]
pub struct Marks {
    /// T_req (s): where the late windows start.
    pub required_time: Option<f64>,
    /// The target θd (rad).
    pub target: Option<f64>,
    /// The voltage limit e_max (V).
    pub max_voltage: Option<f64>,
    /// The residual-vibration limit (m) after T_req.
    pub max_residual_tip: Option<f64>,
}

/// Writes `angle.svg`, `rate.svg`, `tip.svg`, `voltage.svg`, `torque.svg`
/// with one curve per trace, the limits of `marks` drawn in, and
/// `residual.svg` (the tip after T_req, zoomed to the residual band) into
/// `dir` (names prefixed by `prefix`).
pub fn write_slew_figures(
    traces: &[Trace<'_>],
    dir: &Path,
    prefix: &str,
    title: &str,
    marks: &Marks,
) -> std::io::Result<()> {
    type Signal = fn(&HistoryRow) -> f64;
    /// (file stem, y label, title, signal, limit lines).
    type Figure = (
        &'static str,
        &'static str,
        &'static str,
        Signal,
        Vec<(f64, String)>,
    );
    let treq: Vec<(f64, String)> = marks
        .required_time
        .map(|t| (t, format!("T_req = {t} s")))
        .into_iter()
        .collect();
    let figs: [Figure; 5] = [
        (
            "angle",
            "joint angle θ (deg)",
            "angle",
            |r| r.theta.to_degrees(),
            marks
                .target
                .map(|t| (t.to_degrees(), format!("target {:.1}°", t.to_degrees())))
                .into_iter()
                .collect(),
        ),
        (
            "rate",
            "joint rate θ̇ (deg/s)",
            "rate",
            |r| r.rate.to_degrees(),
            Vec::new(),
        ),
        (
            "tip",
            "tip deflection w(L) (mm)",
            "tip deflection",
            |r| 1e3 * r.tip,
            Vec::new(),
        ),
        (
            "voltage",
            "applied voltage ea (V)",
            "voltage",
            |r| r.ea,
            marks
                .max_voltage
                .map(|e| {
                    vec![
                        (e, format!("+e_max = {e} V")),
                        (-e, format!("−e_max = {e} V")),
                    ]
                })
                .unwrap_or_default(),
        ),
        (
            "torque",
            "joint torque τs (N·m)",
            "torque",
            |r| r.torque,
            Vec::new(),
        ),
    ];
    let series_of = |f: Signal, from: f64| -> Vec<Series> {
        traces
            .iter()
            .map(|t| {
                let start = t.rows.partition_point(|r| r.t < from);
                Series {
                    label: t.label.clone(),
                    points: decimate(&t.rows[start..], f, 2500),
                    color: t.color,
                    dashed: t.dashed,
                }
            })
            .collect()
    };
    for (name, ylabel, what, f, hlines) in figs {
        let series = series_of(f, f64::NEG_INFINITY);
        let svg = chart_svg(&Chart {
            title: &format!("{title} — {what}"),
            x_label: "time t (s)",
            y_label: ylabel,
            series: &series,
            hlines,
            vlines: treq.clone(),
            ..Chart::default()
        })
        .map_err(std::io::Error::other)?;
        write_atomic(&dir.join(format!("{prefix}{name}.svg")), svg.as_bytes())?;
    }
    if let Some(t_req) = marks.required_time {
        // The residual vibration after T_req, at the scale of its limit.
        let series = series_of(|r| 1e3 * r.tip, t_req);
        let peak = series
            .iter()
            .flat_map(|s| s.points.iter().map(|p| p.1.abs()))
            .fold(0.0f64, f64::max);
        let lim = marks.max_residual_tip.map(|m| 1e3 * m);
        let half = 1.15 * peak.max(lim.unwrap_or(0.0)).max(1e-9);
        let hlines = lim
            .map(|l| {
                vec![
                    (l, format!("+{l} mm limit")),
                    (-l, format!("−{l} mm limit")),
                ]
            })
            .unwrap_or_default();
        let svg = chart_svg(&Chart {
            title: &format!("{title} — residual vibration after T_req"),
            x_label: "time t (s)",
            y_label: "tip deflection w(L) (mm)",
            series: &series,
            hlines,
            y_range: Some((-half, half)),
            ..Chart::default()
        })
        .map_err(std::io::Error::other)?;
        write_atomic(&dir.join(format!("{prefix}residual.svg")), svg.as_bytes())?;
    }
    Ok(())
}
