//! Reports: time-history CSV and SVG figures of slews (circular dashed,
//! noncircular solid), and (for design runs) `report.md`. Reports read
//! results; they never run simulations.

pub mod design;

use crate::fsutil::write_atomic;
use crate::plot::{line_chart_svg, Series};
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

/// Writes `angle.svg`, `rate.svg`, `tip.svg`, `voltage.svg`, `torque.svg`
/// with one curve per trace into `dir` (names prefixed by `prefix`).
pub fn write_slew_figures(
    traces: &[Trace<'_>],
    dir: &Path,
    prefix: &str,
    title: &str,
) -> std::io::Result<()> {
    type Signal = fn(&HistoryRow) -> f64;
    let figs: [(&str, &str, &str, Signal); 5] = [
        ("angle", "joint angle θ (deg)", "angle", |r| {
            r.theta.to_degrees()
        }),
        ("rate", "joint rate θ̇ (deg/s)", "rate", |r| {
            r.rate.to_degrees()
        }),
        ("tip", "tip deflection w(L) (mm)", "tip deflection", |r| {
            1e3 * r.tip
        }),
        ("voltage", "applied voltage ea (V)", "voltage", |r| r.ea),
        ("torque", "joint torque τs (N·m)", "torque", |r| r.torque),
    ];
    for (name, ylabel, what, f) in figs {
        let series: Vec<Series> = traces
            .iter()
            .map(|t| Series {
                label: t.label.clone(),
                points: decimate(t.rows, f, 2500),
                color: t.color,
                dashed: t.dashed,
            })
            .collect();
        let svg = line_chart_svg(&format!("{title} — {what}"), "time t (s)", ylabel, &series)
            .map_err(std::io::Error::other)?;
        write_atomic(&dir.join(format!("{prefix}{name}.svg")), svg.as_bytes())?;
    }
    Ok(())
}
