//! The merged sweep written out: `sweep.json`, `sweep.md` and its figures
//! (the objective of cases 3, 4 and 5 against the varied field — a Pareto
//! front when that field is a limit, a design chart otherwise — the optimal
//! gear parameters, and the gains). Points that did not converge or verify
//! are shown as crosses and flagged in the tables, never dropped or joined
//! into a curve.

use crate::fsutil::write_atomic;
use crate::plot::{chart_svg, Chart, Series};
use crate::problem::LawSpec;
use crate::sweep::{PointOutcome, PointRecord, SweepResult};
use std::fmt::Write as _;
use std::path::Path;

/// The optimised cases a sweep reports, with their short names (case 6
/// only where the problem asks for a robust design).
const CASES: [(u8, &str); 4] = [
    (3, "case 3 best circular"),
    (4, "case 4 design"),
    (5, "case 5 shaped circular"),
    (6, "case 6 robust design"),
];

fn cases_of(r: &SweepResult) -> Vec<(u8, &'static str)> {
    let robust = r.points.iter().any(|p| p.case(6).is_some());
    CASES
        .iter()
        .copied()
        .filter(|&(id, _)| id != 6 || robust)
        .collect()
}

/// A field that is a limit of the design problem: varying it traces a
/// Pareto front (the objective against what the limit allows).
fn is_limit(path: &str) -> bool {
    path.starts_with("design.constraints.") || path == "slew.required_time_s"
}

/// The points grouped by the second axis' value (one group for a 1-D
/// sweep), each group in first-axis order; with the group's legend suffix.
fn groups(r: &SweepResult) -> Vec<(String, Vec<&PointRecord>)> {
    if r.grid.axes.len() < 2 {
        return vec![(String::new(), r.points.iter().collect())];
    }
    let b = &r.grid.axes[1];
    (0..b.n)
        .map(|k| {
            let v = b.value(k);
            (
                format!(" ({} = {v})", b.path),
                r.points.iter().filter(|p| p.values[1] == v).collect(),
            )
        })
        .collect()
}

/// Gear parameters of a case's first law: (c1, c2) or (n0).
fn gear_values(laws: &[LawSpec]) -> Vec<(String, f64)> {
    let mut out = Vec::new();
    for (k, l) in laws.iter().enumerate() {
        let sfx = if laws.len() > 1 {
            format!(" pair {}", k + 1)
        } else {
            String::new()
        };
        match l {
            LawSpec::Hyperbolic { c1, c2 } => {
                out.push((format!("c1{sfx}"), c1.rad()));
                out.push((format!("c2{sfx}"), c2.rad()));
            }
            LawSpec::Constant { ratio } => out.push((format!("n0{sfx}"), *ratio)),
            LawSpec::RatioTable { .. } => {}
        }
    }
    out
}

/// Writes the merged sweep into `dir`.
pub fn write_sweep(r: &SweepResult, dir: &Path) -> std::io::Result<()> {
    let json = serde_json::to_vec_pretty(r).map_err(std::io::Error::other)?;
    write_atomic(&dir.join("sweep.json"), &json)?;
    write_figures(r, dir)?;
    write_atomic(&dir.join("sweep.md"), sweep_markdown(r).as_bytes())
}

/// The figures `write_sweep` draws, in reading order.
pub fn figure_names() -> [&'static str; 3] {
    ["objective.svg", "gears.svg", "gains.svg"]
}

fn write_figures(r: &SweepResult, dir: &Path) -> std::io::Result<()> {
    let x_label = &r.grid.axes[0].path;
    let groups = groups(r);
    let svg = |c: Chart<'_>| chart_svg(&c).map_err(std::io::Error::other);
    // The objective of each case: converged and verified points joined,
    // the others as crosses.
    let (mut lines, mut crosses) = (Vec::new(), Vec::new());
    for (g, (sfx, pts)) in groups.iter().enumerate() {
        for (c, (id, name)) in cases_of(r).iter().enumerate() {
            let color = if groups.len() > 1 { g } else { c };
            let of = |ok: bool| {
                pts.iter()
                    .filter_map(|p| {
                        let k = p.case(*id)?;
                        (k.counts() == ok).then_some((p.values[0], k.objective))
                    })
                    .collect::<Vec<_>>()
            };
            lines.push(Series {
                label: format!("{name}{sfx}"),
                points: of(true),
                color,
                dashed: *id != 4,
            });
            let bad = of(false);
            if !bad.is_empty() {
                crosses.push(Series {
                    label: format!("{name}{sfx}: not converged or not verified"),
                    points: bad,
                    color,
                    dashed: false,
                });
            }
        }
    }
    let kind = if is_limit(x_label) {
        "Pareto front"
    } else {
        "design chart"
    };
    write_atomic(
        &dir.join("objective.svg"),
        svg(Chart {
            title: &format!(
                "{} — {kind}: optimal objective against {x_label}",
                r.problem
            ),
            x_label,
            y_label: "objective (weighted metrics of design.objective)",
            series: &lines,
            scatter: &crosses,
            markers: true,
            ..Chart::default()
        })?
        .as_bytes(),
    )?;
    // Gear parameters: case 4's c1, c2 and case 3's n0.
    let mut gear = Vec::new();
    let mut gear_bad = Vec::new();
    for (g, (sfx, pts)) in groups.iter().enumerate() {
        for id in [4u8, 3] {
            let names: Vec<String> = pts
                .iter()
                .find_map(|p| p.case(id))
                .map(|k| gear_values(&k.laws).into_iter().map(|v| v.0).collect())
                .unwrap_or_default();
            for (j, n) in names.iter().enumerate() {
                let of = |ok: bool| {
                    pts.iter()
                        .filter_map(|p| {
                            let k = p.case(id)?;
                            let v = gear_values(&k.laws).get(j)?.1;
                            (k.counts() == ok).then_some((p.values[0], v))
                        })
                        .collect::<Vec<_>>()
                };
                let color = if groups.len() > 1 { g } else { gear.len() };
                let label = format!("case {id} {n}{sfx}");
                let bad = of(false);
                if !bad.is_empty() {
                    gear_bad.push(Series {
                        label: format!("{label}: not converged or not verified"),
                        points: bad,
                        color,
                        dashed: false,
                    });
                }
                gear.push(Series {
                    label,
                    points: of(true),
                    color,
                    dashed: id == 3,
                });
            }
        }
    }
    write_atomic(
        &dir.join("gears.svg"),
        svg(Chart {
            title: &format!("{} — optimal gear parameters against {x_label}", r.problem),
            x_label,
            y_label: "c1, c2 (rad); n0 (ratio)",
            series: &gear,
            scatter: &gear_bad,
            markers: true,
            ..Chart::default()
        })?
        .as_bytes(),
    )?;
    // Case 4's gains, each over its largest magnitude along the sweep (the
    // outputs differ in units by orders of magnitude).
    let labels = gain_labels(r, true);
    let mut gains = Vec::new();
    for (g, (sfx, pts)) in groups.iter().enumerate() {
        let flat = |p: &PointRecord| -> Option<Vec<f64>> {
            let k = p.case(4).filter(|k| k.counts())?;
            Some(k.gains.iter().flatten().copied().collect())
        };
        let n = pts.iter().find_map(|p| flat(p)).map_or(0, |v| v.len());
        for i in 0..n {
            let pts_i: Vec<(f64, f64)> = pts
                .iter()
                .filter_map(|p| Some((p.values[0], *flat(p)?.get(i)?)))
                .collect();
            let scale = pts_i.iter().map(|p| p.1.abs()).fold(0.0, f64::max);
            let label = labels
                .get(i)
                .cloned()
                .unwrap_or_else(|| format!("G{}", i + 1));
            gains.push(Series {
                label: format!("{label}{sfx}"),
                points: pts_i
                    .iter()
                    .map(|&(x, y)| (x, if scale > 0.0 { y / scale } else { 0.0 }))
                    .collect(),
                color: if groups.len() > 1 { g } else { i },
                dashed: groups.len() > 1 && i % 2 == 1,
            });
        }
    }
    write_atomic(
        &dir.join("gains.svg"),
        svg(Chart {
            title: &format!(
                "{} — case 4 gains, normalised, against {x_label}",
                r.problem
            ),
            x_label,
            y_label: "Gᵢ / max over the sweep of |Gᵢ|",
            series: &gains,
            markers: true,
            ..Chart::default()
        })?
        .as_bytes(),
    )?;
    Ok(())
}

/// Labels of the flattened gains (row-major G) for the table: `G[output]`,
/// with the motor's row in front when there are several motors; for the
/// figure, a single motor's are the outputs' names alone.
fn gain_labels(r: &SweepResult, figure: bool) -> Vec<String> {
    let outputs = outputs(r);
    let n = r
        .points
        .iter()
        .find_map(|p| p.case(4))
        .map_or(0, |k| k.gains.iter().map(Vec::len).sum::<usize>());
    let cols = outputs.len().max(1);
    (0..n)
        .map(|i| {
            let out = outputs
                .get(i % cols)
                .cloned()
                .unwrap_or_else(|| format!("output {}", i % cols + 1));
            match (n > cols, figure) {
                (true, _) => format!("G[{}][{out}]", i / cols),
                (false, true) => out,
                (false, false) => format!("G[{out}]"),
            }
        })
        .collect()
}

fn outputs(r: &SweepResult) -> Vec<String> {
    r.points
        .iter()
        .find_map(|p| match &p.outcome {
            PointOutcome::Designed { outputs, .. } => Some(outputs.clone()),
            PointOutcome::Failed { .. } => None,
        })
        .unwrap_or_default()
}

/// A case's cell: the objective, flagged when it is not a converged,
/// verified design.
fn cell(p: &PointRecord, id: u8) -> String {
    match p.case(id) {
        None => "—".into(),
        Some(k) if k.counts() => format!("{:.4e}", k.objective),
        Some(k) if !k.status.is_converged() => {
            format!("{:.4e} ({})", k.objective, k.status.describe())
        }
        Some(k) => format!("{:.4e} (fails verification)", k.objective),
    }
}

/// `sweep.md`: the verdict first, then the table along the sweep.
pub fn sweep_markdown(r: &SweepResult) -> String {
    let mut s = String::new();
    let axes: Vec<String> = r
        .grid
        .axes
        .iter()
        .map(|a| match a.n {
            1 => format!("`{}` at {} (1 point)", a.path, a.lo),
            n => format!("`{}` from {} to {} ({n} points)", a.path, a.lo, a.hi),
        })
        .collect();
    let _ = writeln!(s, "# Sweep of {} over {}\n", r.problem, axes.join(" × "));
    let bad: Vec<&PointRecord> = r.points.iter().filter(|p| !p.ok()).collect();
    let describe = |p: &PointRecord| {
        r.grid
            .axes
            .iter()
            .zip(&p.values)
            .map(|(a, v)| format!("{} = {v}", a.path))
            .collect::<Vec<_>>()
            .join(", ")
    };
    if bad.is_empty() {
        let _ = match r.points.len() {
            1 => writeln!(
                s,
                "**The point converged and verified**: cases 3, 4 and 5.\n"
            ),
            n => writeln!(
                s,
                "**Every point converged and verified**: cases 3, 4 and 5 at all {n} points.\n"
            ),
        };
    } else {
        let _ = writeln!(
            s,
            "**NOT EVERY POINT IS A CONVERGED DESIGN: {} of {} points have a case that did not \
             converge or verify.** They are listed here and flagged in the table; the figures \
             show them as crosses, not on the curves.\n",
            bad.len(),
            r.points.len()
        );
        for p in &bad {
            match &p.outcome {
                PointOutcome::Failed { reason } => {
                    let _ = writeln!(
                        s,
                        "* point {} ({}): no design — {reason}",
                        p.index,
                        describe(p)
                    );
                }
                PointOutcome::Designed { problems, .. } => {
                    let _ = writeln!(
                        s,
                        "* point {} ({}): {}",
                        p.index,
                        describe(p),
                        problems.join("; ")
                    );
                }
            }
        }
        s.push('\n');
    }
    let kind = if is_limit(&r.grid.axes[0].path) {
        "a Pareto front: the best objective each value of the limit allows"
    } else {
        "a design chart: how the optimum moves with the parameter"
    };
    let _ = writeln!(
        s,
        "Each point is a full design run (MODEL.md §7) of the base problem with the \
         field(s) set, started from the base problem's optimum{} and, where that start does \
         not converge and verify, again from the problem's own start (MODEL.md §9). This is {kind}. \
         Base problem hash `{}`, sweep `{}`.\n",
        if r.warm_start.is_some() {
            ""
        } else {
            " (the base run failed: here from the problem's own start)"
        },
        r.base_problem_hash,
        r.sweep_hash
    );
    let head: Vec<String> = r
        .grid
        .axes
        .iter()
        .map(|a| format!("`{}`", a.path))
        .collect();
    let _ = writeln!(s, "## Objective\n");
    let robust = cases_of(r).len() > 3;
    let _ =
        writeln!(
        s,
        "| {} | case 3 best circular | case 4 design | case 5 shaped circular | 4 / 3 | 4 / 5 |{}",
        head.join(" | "),
        if robust { " case 6 robust design |" } else { "" }
    );
    let _ = writeln!(
        s,
        "|{}",
        "---|".repeat(head.len() + 5 + usize::from(robust))
    );
    for p in &r.points {
        let vals: Vec<String> = p.values.iter().map(|v| format!("{v}")).collect();
        let ratio = |a: u8, b: u8| match (p.case(a), p.case(b)) {
            (Some(x), Some(y)) if x.counts() && y.counts() => {
                format!("{:.3}", x.objective / y.objective)
            }
            _ => "no verdict".into(),
        };
        let _ = writeln!(
            s,
            "| {} | {} | {} | {} | {} | {} |{}",
            vals.join(" | "),
            cell(p, 3),
            cell(p, 4),
            cell(p, 5),
            ratio(4, 3),
            ratio(4, 5),
            if robust {
                format!(" {} |", cell(p, 6))
            } else {
                String::new()
            }
        );
    }
    let _ = writeln!(s, "\n![objective](objective.svg)\n");
    let _ = writeln!(s, "## The design along the sweep (case 4; n0 of case 3)\n");
    let _ = writeln!(
        s,
        "Angles in degrees (rad in sweep.json). Active: within 0.1 % of its limit. \
         At a bound: a variable on its box.\n"
    );
    let _ = writeln!(
        s,
        "| {} | gears (case 4) | n0 (case 3) | active constraints (case 4) | at a bound (case 4) |",
        head.join(" | ")
    );
    let _ = writeln!(s, "|{}", "---|".repeat(head.len() + 4));
    for p in &r.points {
        let vals: Vec<String> = p.values.iter().map(|v| format!("{v}")).collect();
        let gears = p.case(4).map_or("—".into(), |k| {
            gear_values(&k.laws)
                .iter()
                .map(|(n, v)| format!("{n} = {:.2}°", v.to_degrees()))
                .collect::<Vec<_>>()
                .join(", ")
        });
        let n0 = p.case(3).map_or("—".into(), |k| {
            gear_values(&k.laws)
                .iter()
                .map(|(name, v)| {
                    let at = k
                        .at_bounds
                        .iter()
                        .any(|b| *b == name.replace(" pair ", "_"));
                    format!("{v:.4}{}", if at { " (at its bound)" } else { "" })
                })
                .collect::<Vec<_>>()
                .join(", ")
        });
        let list = |v: Vec<String>| {
            if v.is_empty() {
                "none".to_string()
            } else {
                v.join(", ")
            }
        };
        let active = p.case(4).map_or("—".into(), |k| {
            list(k.active().iter().map(ToString::to_string).collect())
        });
        let bounds = p.case(4).map_or("—".into(), |k| list(k.at_bounds.clone()));
        let _ = writeln!(
            s,
            "| {} | {gears} | {n0} | {active} | {bounds} |",
            vals.join(" | ")
        );
    }
    let _ = writeln!(s, "\n![gears](gears.svg)\n");
    let labels = gain_labels(r, false);
    let _ = writeln!(s, "## Gains of case 4\n");
    let _ = writeln!(s, "| {} | {} |", head.join(" | "), labels.join(" | "));
    let _ = writeln!(s, "|{}", "---|".repeat(head.len() + labels.len().max(1)));
    for p in &r.points {
        let vals: Vec<String> = p.values.iter().map(|v| format!("{v}")).collect();
        let g = p.case(4).map_or("—".into(), |k| {
            k.gains
                .iter()
                .flatten()
                .map(|g| format!("{g:.4}"))
                .collect::<Vec<_>>()
                .join(" | ")
        });
        let _ = writeln!(s, "| {} | {g} |", vals.join(" | "));
    }
    let _ = writeln!(s, "\n![gains](gains.svg)\n");
    let _ = writeln!(
        s,
        "Every point's full result (result.json, design.json, its problem.json) is in \
         `points/pNNNN/` of the shard folder that ran it."
    );
    s
}
