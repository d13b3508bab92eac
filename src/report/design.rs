//! The design report: `report.md` with the five cases' tables and what the
//! gears and the gains buy, and the SVG figures of a design run.

use super::{write_slew_figures, Trace};
use crate::design::{CaseResult, ConstraintKind, DesignResult, StartEnd};
use crate::fsutil::write_atomic;
use crate::gear::export::mesh_svg;
use crate::plot::{chart_svg, line_chart_svg, Chart, Series};
use std::fmt::Write as _;
use std::path::Path;

/// Case styles: circular dashed, noncircular solid.
fn style(c: &CaseResult) -> (bool, usize) {
    match c.id {
        1 => (true, 5),
        2 => (false, 2),
        3 => (true, 1),
        5 => (true, 3),
        _ => (false, 0),
    }
}

fn fmt_opt(v: Option<f64>, unit: &str) -> String {
    v.map_or("never".into(), |t| format!("{t:.3} {unit}"))
}

/// report.md text.
pub fn report_markdown(r: &DesignResult) -> String {
    let mut s = String::new();
    outcome_section(&mut s, r);
    design_section(&mut s, r);
    cases_section(&mut s, r);
    buys_section(&mut s, r);
    s.push_str(&prices_section(r));
    optimiser_section(&mut s, r);
    files_section(&mut s, r);
    s
}

/// The title, the outcome first (what did not converge or verify), and
/// where the numbers come from.
fn outcome_section(s: &mut String, r: &DesignResult) {
    let _ = writeln!(s, "# slewgear design report — {}\n", r.problem);
    if r.verdict.all_converged_and_verified {
        let _ = writeln!(
            s,
            "**Outcome: every optimised case converged and verified.**\n"
        );
    } else {
        let _ = writeln!(s, "**Outcome: NOT A CONVERGED DESIGN.**\n");
        for p in &r.verdict.problems {
            let _ = writeln!(s, "* {p}");
        }
        let _ = writeln!(
            s,
            "\nThe numbers below are what the optimiser reached; they are not an optimum.\n"
        );
    }
    let v = &r.settings.verification;
    let _ = writeln!(
        s,
        "Problem hash `{}`, slewgear {}. Every number below is from the verification run \
         ({}, rtol {:.0e}) of each case, not from the optimiser's evaluations.\n",
        r.problem_hash,
        r.crate_version,
        v.integrator.name(),
        v.rtol
    );
    let _ = writeln!(
        s,
        "{}\n",
        integrator_line(&r.settings.integrator, &r.settings.simulation)
    );
}

/// The design: each pair's law, the gains, the gear checks, the
/// verification and the shapers.
fn design_section(s: &mut String, r: &DesignResult) {
    let c = &r.cases;
    let _ = writeln!(s, "## The design\n");
    for (k, law) in r.design.laws.iter().enumerate() {
        if let crate::problem::LawSpec::Hyperbolic { c1, c2 } = law {
            let _ = writeln!(
                s,
                "Pair {}: hyperbolic n(θ) = c2/(c1 + θ) with **c1 = {:.5} rad ({:.2}°)**, **c2 = {:.5} rad ({:.2}°)**.",
                k + 1,
                c1.rad(),
                c1.rad().to_degrees(),
                c2.rad(),
                c2.rad().to_degrees()
            );
        }
    }
    let _ = writeln!(s, "\n{}", gains_table(r));
    for (k, gr) in c[3].gears.iter().enumerate() {
        let band = c[3]
            .constraints
            .iter()
            .filter(|q| q.name.kind == ConstraintKind::CamExtent)
            .nth(k)
            .map_or(f64::NAN, |q| q.limit.to_degrees());
        let _ = write!(s, "Pair {}: ", k + 1);
        let _ = writeln!(
        s,
        "Gear checks: driver travel {:.1}°, cam extent {:.1}° (band limit {:.0}°), convexity margins {:.4} / {:.4}, \
         minimum radii {:.1} % / {:.1} % of C, max transmission angle {:.1}° / {:.1}°, arc-length mismatch {:.1e}: {}.\n",
        gr.driver_travel.to_degrees(),
        gr.cam_extent.to_degrees(),
        band,
        gr.convexity_margin.driving,
        gr.convexity_margin.driven,
        100.0 * gr.min_radius_fraction.driving,
        100.0 * gr.min_radius_fraction.driven,
        gr.max_transmission_angle.driving.to_degrees(),
        gr.max_transmission_angle.driven.to_degrees(),
        gr.arc_length_mismatch,
        if gr.feasible { "buildable".to_string() } else { format!("NOT buildable: {}", gr.violations.join("; ")) }
    );
    }
    let _ = if r.verified {
        writeln!(
            s,
            "Verified: **yes** (every constraint of case 4 holds in the verification run).\n"
        )
    } else {
        let failed: Vec<String> = r.cases[3]
            .constraints
            .iter()
            .filter(|k| !k.satisfied)
            .map(|k| k.name.to_string())
            .collect();
        writeln!(
            s,
            "Verified: **no** (case 4 fails in the verification run: {}).\n",
            if failed.is_empty() {
                "its gear checks or gear range".to_string()
            } else {
                failed.join(", ")
            }
        )
    };
    for k in c {
        if let Some(sh) = &k.shaper {
            let imp: Vec<String> = sh
                .impulses
                .iter()
                .map(|i| format!("{:.4} at {:.4} s", i.amplitude, i.t))
                .collect();
            let mode = sh.mode.map_or(String::new(), |m| {
                format!(
                    " for the closed-loop mode ω = {:.3} rad/s ({:.3} Hz), ζ = {:.4}",
                    m.omega,
                    m.omega / std::f64::consts::TAU,
                    m.zeta
                )
            });
            let _ = writeln!(
                s,
                "Case {} follows a ZVD-shaped reference{mode}: impulses {}.\n",
                k.id,
                imp.join(", ")
            );
        }
    }
}

/// Every case's metrics and constraints.
fn cases_section(s: &mut String, r: &DesignResult) {
    let c = &r.cases;
    let _ = writeln!(s, "## The cases\n");
    let _ = writeln!(
        s,
        "| case | gears | gains | tip_ise (m²·s) | residual_tip (m) | tip_peak (m) | settling_time | undershoot | overshoot | peak_voltage (V) | peak_torque (N·m) | electrical_energy (J) | feasible |"
    );
    let _ = writeln!(s, "|---|---|---|---|---|---|---|---|---|---|---|---|---|");
    let nj = c[0].metrics.joints.len();
    for k in c {
        for (jn, m) in k.metrics.joints.iter().enumerate() {
            let label = if nj > 1 {
                format!("{} {} (joint {})", k.id, k.name, jn + 1)
            } else {
                format!("{} {}", k.id, k.name)
            };
            let _ = writeln!(
            s,
            "| {} | {} | {} | {:.4e} | {:.3e} | {:.3e} | {} | {:.4} | {:.4} | {:.2} | {:.3} | {:.3} | {} |",
            label,
            if k.circular { "circular" } else { "noncircular" },
            if k.optimiser.is_some() { "optimised" } else { "G₀" },
            m.tip_ise,
            m.residual_tip,
            m.tip_peak,
            fmt_opt(m.settling_time, "s"),
            m.undershoot,
            m.overshoot,
            m.peak_voltage,
            m.peak_torque,
            m.electrical_energy,
            if k.feasible { "yes" } else { "**no**" }
        );
        }
    }
    if nj > 1 {
        let _ = writeln!(s, "\n(feasible refers to the whole case; tip_ise is summed over the links in the objective.)");
    }
    let _ = writeln!(s, "\n### Constraints (g ≤ 0 scaled; value against limit)\n");
    let mut head = String::from("| constraint | limit |");
    let mut rule = String::from("|---|---|");
    for k in c {
        let _ = write!(head, " case {} |", k.id);
        rule.push_str("---|");
    }
    let _ = writeln!(s, "{head}\n{rule}");
    for (i, con) in c[0].constraints.iter().enumerate() {
        let _ = write!(
            s,
            "| {} | {} {:.4e} |",
            con.name,
            con.kind.symbol(),
            con.limit
        );
        for k in c {
            let v = &k.constraints[i];
            let _ = write!(
                s,
                " {:.4e}{}{} |",
                v.value,
                if v.satisfied { "" } else { " ✗" },
                if v.active && k.optimiser.is_some() {
                    " ●"
                } else {
                    ""
                }
            );
        }
        let _ = writeln!(s);
    }
}

/// What the gears and the gains buy: the comparisons and their verdicts.
fn buys_section(s: &mut String, r: &DesignResult) {
    let c = &r.cases;
    let cmp = &r.comparison;
    let _ = writeln!(s, "\n## What the gears buy, what the gains buy\n");
    let pct = |x: f64| 100.0 * (1.0 - x);
    let _ = writeln!(
        s,
        "* **Gears alone** (case 2 vs 1, both with G₀): tip_ise {:.4e} → {:.4e}, {:+.1} % change.",
        c[0].objective,
        c[1].objective,
        -pct(cmp.gears_with_lqr_gains)
    );
    let _ = writeln!(
        s,
        "* **Gains alone** (case 3 vs 1, circular gears): {:.4e} → {:.4e}, {:+.1} % change.",
        c[0].objective,
        c[2].objective,
        -pct(cmp.gains_with_circular_gears)
    );
    let _ = writeln!(
        s,
        "* **Gains on top of the noncircular pair** (case 4 vs 2): {:.4e} → {:.4e}, {:+.1} % change.",
        c[1].objective,
        c[3].objective,
        -pct(cmp.gains_with_noncircular_gears)
    );
    match cmp.noncircular_beats_circular_optimised {
        Some(wins) => {
            let _ = writeln!(
                s,
                "* **The design against the best circular design** (case 4 vs 3): {:.4e} vs {:.4e} — the noncircular design \
                 {} the best circular design on the objective ({:+.1} %).",
                c[3].objective,
                c[2].objective,
                if wins { "beats" } else { "does not beat" },
                -pct(cmp.design_over_circular_optimised)
            );
        }
        None => {
            let _ = writeln!(
                s,
                "* **The design against the best circular design** (case 4 vs 3): {:.4e} vs {:.4e} ({:+.1} %) — \
                 **no verdict**: case 3 or case 4 did not converge or did not verify.",
                c[3].objective,
                c[2].objective,
                -pct(cmp.design_over_circular_optimised)
            );
        }
    }
    if c.len() > 4 {
        let line = match cmp.noncircular_beats_shaped {
            Some(wins) => format!(
                "the noncircular design {} the input-shaped circular design ({:+.1} %).",
                if wins { "beats" } else { "does not beat" },
                -pct(cmp.design_over_shaped)
            ),
            None => format!(
                "({:+.1} %) — **no verdict**: case 4 or case 5 did not converge or did not verify.",
                -pct(cmp.design_over_shaped)
            ),
        };
        let _ = writeln!(
            s,
            "* **Input shaping on the best circular design** (case 5 vs 3): {:.4e} → {:.4e}, {:+.1} % change.",
            c[2].objective,
            c[4].objective,
            -pct(cmp.shaped_over_circular_optimised)
        );
        let _ = writeln!(
            s,
            "* **The design against input shaping** (case 4 vs 5): {:.4e} vs {:.4e} — {line}",
            c[3].objective, c[4].objective
        );
    }
    let _ = writeln!(
        s,
        "\n● active: within 0.1 % of its limit at an optimised case's optimum; ✗ violated."
    );
}

/// The optimiser's account of each optimised case, and the variables at a
/// bound.
fn optimiser_section(s: &mut String, r: &DesignResult) {
    let c = &r.cases;
    let _ = writeln!(s, "\n## Optimiser\n");
    let _ = writeln!(s, "| case | status | time maxima | starts (at the best) | iterations (phase 1) | evaluations | KKT residual | max violation (scaled) |");
    let _ = writeln!(s, "|---|---|---|---|---|---|---|---|");
    for k in c.iter().filter(|k| k.optimiser.is_some()) {
        if let Some(o) = &k.optimiser {
            let _ = writeln!(
                s,
                "| {} {} | {} | {} | {} ({}) | {} ({}) | {} | {} | {} |",
                k.id,
                k.name,
                o.status.describe(),
                o.time_maxima.describe(),
                o.starts,
                o.starts_at_best,
                o.iterations,
                o.phase1_iterations,
                o.evaluations,
                crate::num::sci(o.kkt_residual),
                crate::num::sci(o.max_violation)
            );
        }
    }
    let _ = writeln!(
        s,
        "\nTime maxima: the smooth form of the max-over-time constraints the result was found in (with \
         `time_maxima: peaks_then_ks`, the default, KS only where the candidate peaks did not converge \
         and verify; with `both`, the better of the two). Starts: the case's deterministic starting points \
         (the problem's start, then Halton points); at the best: how many of them ended converged \
         within 0.1 % of the best objective."
    );
    for k in c.iter() {
        if let Some(o) = &k.optimiser {
            if o.starts > 1 && o.starts_at_best == 0 {
                let _ = writeln!(
                    s,
                    "\nCase {}: none of its {} starts ended converged at the best objective; it was reached by going on \
                     from the best of them (restarts and refinement rounds).",
                    k.id, o.starts
                );
            } else if o.starts > 1 && o.starts_at_best < o.starts {
                let _ = writeln!(
                    s,
                    "\nCase {}: {} of {} starts reached the best objective; {}.",
                    k.id,
                    o.starts_at_best,
                    o.starts,
                    if o.start_ends.is_empty() {
                        "the others ended at other local optima or did not converge"
                    } else {
                        "the table below gives where each ended"
                    }
                );
            }
        }
    }
    start_ends_table(s, c);
    for k in c.iter() {
        if let Some(o) = &k.optimiser {
            if !o.at_bounds.is_empty() {
                let list: Vec<String> = o
                    .at_bounds
                    .iter()
                    .map(|(n, v, side)| format!("{n} = {v:.4} ({side})"))
                    .collect();
                let _ = writeln!(
                    s,
                    "\nCase {} variables at a bound (the optimiser's: a gain G[i][j] in multiples \
                     of |G₀ᵢⱼ|, c1, c2 in rad): {}.",
                    k.id,
                    list.join(", ")
                );
            }
        }
    }
}

/// The files the run wrote beside the report.
fn files_section(s: &mut String, r: &DesignResult) {
    let joints = r.cases[0].metrics.joints.len();
    let (jp, pp) = if joints > 1 {
        ("joint<j>_", "pair<k>_")
    } else {
        ("", "")
    };
    let _ = writeln!(
        s,
        "\nThe design as a file: `design.json` (read by `simulate --design` and `gear --design`). \
         Pitch curves of the design pair(s), each cam in its body frame: `{pp}pitch_driving.csv`, \
         `{pp}pitch_driven.csv` (θ, r, x, y in rad and m) and `{pp}pitch_driving.dxf`, \
         `{pp}pitch_driven.dxf` (closed cam outline over the design range, the pitch curve the slew \
         uses, the pivot; mm)."
    );
    let _ = writeln!(
        s,
        "\nThis report with every figure inline: `report.html` (one file, no network needed).\n\nFigures: `{pp}ratio.svg`, `{pp}pitch_mesh.svg`, `{jp}angle.svg`, `{jp}rate.svg`, `{jp}tip.svg`, \
         `{jp}residual.svg` (the tip after T_req against the ±limit band), `{jp}voltage.svg`, `{jp}torque.svg` \
         (circular dashed, noncircular solid; T_req, the target and ±e_max drawn in), \
         `convergence_objective.svg`, `convergence_violation.svg`."
    );
}

/// The robust design's section (case 6, MODEL.md §9): its scenario set,
/// and the Monte Carlo check of cases 4 and 6 on fresh samples; empty
/// without case 6.
pub fn robust_markdown(r: &DesignResult, check: Option<&crate::robust::RobustResult>) -> String {
    let mut s = String::new();
    let Some(c6) = r.cases.iter().find(|c| c.id == 6) else {
        return s;
    };
    let _ = writeln!(s, "\n## Robust design (case 6)\n");
    if let Some(sc) = &c6.scenarios {
        let _ = writeln!(
            s,
            "Case 6 minimised mean + κ·std of the objective over {} scenarios (the nominal plant and {} \
             samples of `uncertainty`), κ = {}, with every constraint held on every scenario: on that set \
             mean {:.4e}, std {:.4e}, mean + κ·std {:.4e}. Its design file is `design_robust.json` \
             (`slewgear gear PROBLEM --design design_robust.json --out DIR` draws its cams).\n",
            sc.count,
            sc.count - 1,
            sc.kappa,
            sc.objective_mean,
            sc.objective_std,
            sc.robust_objective
        );
    }
    let Some(m) = check else {
        return s;
    };
    let _ = writeln!(
        s,
        "Checked on {} fresh samples (Sobol seed {}, not the scenario set's), both designs on the same \
         samples (`robust_check/robust.md`):\n",
        m.samples, m.seed
    );
    let _ = writeln!(
        s,
        "| design | objective mean | objective 95 % | tip_ise 95 % (m²·s) | residual_tip holds | all constraints hold | failed samples |"
    );
    let _ = writeln!(s, "|---|---|---|---|---|---|---|");
    for d in &m.designs {
        let tip = d
            .metrics
            .iter()
            .filter(|(k, _)| k.starts_with("tip_ise"))
            .map(|(_, v)| format!("{:.4e}", v.q95))
            .collect::<Vec<_>>()
            .join(", ");
        let res: Vec<String> = d
            .constraint_probability
            .iter()
            .filter(|(k, _)| k.starts_with("residual_tip"))
            .map(|(_, p)| format!("{:.1} %", 100.0 * p))
            .collect();
        let _ = writeln!(
            s,
            "| {} | {:.4e} | {:.4e} | {tip} | {} | {:.1} % | {} |",
            d.name,
            d.objective.mean,
            d.objective.q95,
            res.join(", "),
            100.0 * d.all_constraints_probability,
            d.failed_samples
        );
    }
    s
}

/// Writes report.md, every figure of a design run and report.html (the
/// same text with every figure inline) into `dir`.
pub fn write_design_report(
    r: &DesignResult,
    check: Option<&crate::robust::RobustResult>,
    dir: &Path,
) -> std::io::Result<()> {
    let mut md = report_markdown(r);
    md.push_str(&robust_markdown(r, check));
    write_atomic(&dir.join("report.md"), md.as_bytes())?;
    write_figures(r, dir)?;
    write_atomic(
        &dir.join("report.html"),
        report_html(r, &md, dir)?.as_bytes(),
    )
}

/// The figures of a report, in reading order (names in `dir`).
fn figure_names(r: &DesignResult) -> Vec<String> {
    let joints = r.cases[0].metrics.joints.len();
    let pairs = r.design_gears.len();
    let mut names = Vec::new();
    for k in 0..pairs {
        let p = if pairs > 1 {
            format!("pair{}_", k + 1)
        } else {
            String::new()
        };
        names.extend([format!("{p}pitch_mesh.svg"), format!("{p}ratio.svg")]);
    }
    for j in 0..joints {
        let p = if joints > 1 {
            format!("joint{}_", j + 1)
        } else {
            String::new()
        };
        for f in ["angle", "rate", "tip", "residual", "voltage", "torque"] {
            names.push(format!("{p}{f}.svg"));
        }
    }
    names.extend([
        "convergence_objective.svg".into(),
        "convergence_violation.svg".into(),
    ]);
    names
}

/// The report's markdown as HTML. Raw HTML in it (a problem's name or
/// description is the user's text) is shown as text, never passed into
/// the page.
fn markdown_html(md: &str) -> String {
    use pulldown_cmark::{Event, Tag, TagEnd};
    let mut body = String::new();
    let opts = pulldown_cmark::Options::ENABLE_TABLES;
    // Links and images keep their text only: the report has none of its
    // own, and a user's `[x](javascript:…)` or `![](http://…)` would run
    // or fetch.
    let events = pulldown_cmark::Parser::new_ext(md, opts)
        .filter(|e| {
            !matches!(
                e,
                Event::Start(Tag::Link { .. } | Tag::Image { .. })
                    | Event::End(TagEnd::Link | TagEnd::Image)
            )
        })
        .map(|e| match e {
            Event::Html(t) | Event::InlineHtml(t) => Event::Text(t),
            other => other,
        });
    pulldown_cmark::html::push_html(&mut body, events);
    body
}

/// Text for an HTML element or attribute.
fn escape_html(t: &str) -> String {
    t.replace('&', "&amp;")
        .replace('<', "&lt;")
        .replace('>', "&gt;")
        .replace('"', "&quot;")
}

/// report.html: report.md rendered, then every figure inline (the SVG
/// text itself: one file, no network, nothing to fetch).
fn report_html(r: &DesignResult, md: &str, dir: &Path) -> std::io::Result<String> {
    let body = markdown_html(md);
    let mut figs = String::new();
    for name in figure_names(r) {
        let svg = std::fs::read_to_string(dir.join(&name))
            .map_err(|e| std::io::Error::new(e.kind(), format!("{name}: {e}")))?;
        // Drop an XML prolog: inline SVG is an element, not a document.
        let svg = svg.find("<svg").map_or(svg.as_str(), |i| &svg[i..]);
        figs.push_str(&format!(
            "<figure id=\"{name}\">{svg}<figcaption>{name}</figcaption></figure>\n"
        ));
    }
    Ok(format!(
        "<!DOCTYPE html>\n<html lang=\"en\"><head><meta charset=\"utf-8\">\
         <title>slewgear — {}</title><style>\
         body{{font-family:sans-serif;max-width:1100px;margin:2em auto;line-height:1.4}}\
         table{{border-collapse:collapse;font-size:0.85em}}td,th{{border:1px solid #bbb;padding:2px 6px}}\
         figure{{margin:1.5em 0}}figure svg{{max-width:100%;height:auto}}\
         figcaption{{color:#555;font-size:0.85em}}</style></head><body>\n{body}\n\
         <h2>Figures</h2>\n{figs}</body></html>\n",
        escape_html(&r.problem)
    ))
}

/// Every figure of a design run.
fn write_figures(r: &DesignResult, dir: &Path) -> std::io::Result<()> {
    let io = std::io::Error::other;
    let joints = r.histories.first().map_or(0, |h| h.len());
    for j in 0..joints {
        let traces: Vec<Trace> = r
            .cases
            .iter()
            .zip(&r.histories)
            .map(|(c, h)| {
                let (dashed, color) = style(c);
                Trace {
                    label: format!("{} {}", c.id, c.name),
                    dashed,
                    color,
                    rows: &h[j],
                }
            })
            .collect();
        let (prefix, title) = if joints > 1 {
            (
                format!("joint{}_", j + 1),
                format!("{} joint {}", r.problem, j + 1),
            )
        } else {
            (String::new(), r.problem.clone())
        };
        let marks = r.marks.get(j).copied().unwrap_or_default();
        write_slew_figures(&traces, dir, &prefix, &title, &marks)?;
    }
    let pairs = r.design_gears.len();
    for (k, (circ, nonc)) in r.circular_gears.iter().zip(&r.design_gears).enumerate() {
        let prefix = if pairs > 1 {
            format!("pair{}_", k + 1)
        } else {
            String::new()
        };
        let samples = |g: &crate::gear::SlewGear| {
            let (lo, hi) = (-g.margin, g.span() + g.margin);
            (0..=400)
                .map(|i| {
                    let s = lo + (hi - lo) * i as f64 / 400.0;
                    (s.to_degrees(), g.pair.point(s).n)
                })
                .collect::<Vec<_>>()
        };
        let svg = line_chart_svg(
            &format!("{} — speed ratio of pair {}", r.problem, k + 1),
            "driven angle θ (deg)",
            "n_g = dθ2/dθ1",
            &[
                Series {
                    label: "circular".into(),
                    points: samples(circ),
                    color: 5,
                    dashed: true,
                },
                Series {
                    label: "design (noncircular)".into(),
                    points: samples(nonc),
                    color: 0,
                    dashed: false,
                },
            ],
        )
        .map_err(io)?;
        write_atomic(&dir.join(format!("{prefix}ratio.svg")), svg.as_bytes())?;
        crate::gear::export::write_pitch_files(nonc, dir, &prefix)?;
        let mesh = mesh_svg(
            nonc,
            &format!("{} design pair {}", r.problem, k + 1),
            &[0.0, 0.5, 1.0],
        )
        .map_err(io)?;
        write_atomic(
            &dir.join(format!("{prefix}pitch_mesh.svg")),
            mesh.as_bytes(),
        )?;
    }
    let conv = |f: fn(&crate::opt::IterRecord) -> f64| -> Vec<Series> {
        r.cases
            .iter()
            .filter_map(|c| c.optimiser.as_ref().map(|o| (c, o)))
            .map(|(c, o)| {
                let (dashed, color) = style(c);
                Series {
                    label: format!("{} {}", c.id, c.name),
                    points: o
                        .history
                        .iter()
                        .map(|h| (h.iteration as f64, f(h)))
                        .collect(),
                    color,
                    dashed,
                }
            })
            .collect()
    };
    // A cross where a restart or a refinement round went on from the run
    // before (the histories hold the whole path to each optimum).
    let rounds = |f: &dyn Fn(&crate::opt::IterRecord) -> f64| -> Vec<Series> {
        let mut first = true;
        r.cases
            .iter()
            .filter_map(|c| c.optimiser.as_ref().map(|o| (c, o)))
            .filter(|(_, o)| !o.continuations.is_empty())
            .map(|(c, o)| {
                let label = if std::mem::take(&mut first) {
                    "restart / refinement round begins".to_string()
                } else {
                    String::new()
                };
                let points = o
                    .continuations
                    .iter()
                    .filter_map(|&(i, _)| o.history.iter().find(|h| h.iteration == i))
                    .map(|h| (h.iteration as f64, f(h)))
                    .filter(|p| p.1.is_finite())
                    .collect();
                Series {
                    label,
                    points,
                    color: style(c).1,
                    dashed: false,
                }
            })
            .collect()
    };
    let objective = |h: &crate::opt::IterRecord| if h.phase == 2 { h.f } else { f64::NAN };
    let violation = |h: &crate::opt::IterRecord| h.max_violation.max(0.0);
    let svg = chart_svg(&Chart {
        title: &format!("{} — objective per iteration (1 = case 1)", r.problem),
        x_label: "iteration (restarts and refinement rounds numbered on)",
        y_label: "normalised objective",
        series: &conv(objective),
        scatter: &rounds(&objective),
        integer_x: true,
        ..Chart::default()
    })
    .map_err(io)?;
    write_atomic(&dir.join("convergence_objective.svg"), svg.as_bytes())?;
    // Linear, from 0 to ten times the feasibility tolerance: what matters is
    // when each case got under the tolerance line, not how far above it the
    // first iterations were (those are clipped at the top).
    let tol = r.settings.optimiser.feasibility_tolerance;
    let svg = chart_svg(&Chart {
        title: &format!("{} — worst constraint violation per iteration", r.problem),
        x_label: "iteration (restarts and refinement rounds numbered on)",
        y_label: "max(g⁺), scaled (clipped at 10× tolerance)",
        series: &conv(violation),
        scatter: &rounds(&|h| h.max_violation.max(0.0).min(10.0 * tol)),
        hlines: vec![(tol, format!("feasibility tolerance {tol:.0e}"))],
        y_range: Some((0.0, 10.0 * tol)),
        integer_x: true,
        ..Chart::default()
    })
    .map_err(io)?;
    write_atomic(&dir.join("convergence_violation.svg"), svg.as_bytes())
}

/// How the scoring slews' integrator was chosen, in one sentence.
fn integrator_line(
    c: &crate::design::accuracy::IntegratorChoice,
    sim: &crate::sim::SimSettings,
) -> String {
    if !c.measured {
        return format!(
            "Scoring slews: {} at rtol {:.0e}, as the problem file asks.",
            c.chosen.name(),
            sim.rtol
        );
    }
    let trials: Vec<String> = c
        .trials
        .iter()
        .map(|t| {
            if t.failed() {
                format!(
                    "{} could not run a probe slew ({})",
                    t.method.name(),
                    t.reason.as_deref().unwrap_or("no reason kept")
                )
            } else if t.samples == 0 {
                format!(
                    "{} {} evaluations, off by {:.1e}",
                    t.method.name(),
                    t.evaluations,
                    t.objective_error.max(t.constraint_error)
                )
            } else {
                format!(
                    "{} {} evaluations and {} samples (work {}), off by {:.1e}",
                    t.method.name(),
                    t.evaluations,
                    t.samples,
                    crate::num::show(t.work() as f64 / 2.0),
                    t.objective_error.max(t.constraint_error)
                )
            }
        })
        .collect();
    let peaks_why = if c.peaks_form == c.chosen {
        "the same"
    } else {
        "in place of DOP853: that form reads its maxima at the candidate samples of a frozen \
         step sequence, and on DOP853's longer steps the optimiser crawled"
    };
    let rule = if !c.trials.iter().any(|t| t.meets_accuracy) {
        format!(
            "none was within {:.0e}, so the most accurate that ran is kept",
            c.accuracy
        )
    } else if c.trials.iter().all(|t| t.samples == 0 && !t.failed()) {
        // (A result written before lawson5 was a candidate.)
        format!(
            "the cheaper one within {:.0e} by evaluations is kept",
            c.accuracy
        )
    } else {
        format!(
            "the least work within {:.0e} is kept, lawson5's evaluations and samples \
             counting 2.5 of the pairs'",
            c.accuracy
        )
    };
    format!(
        "Scoring slews at rtol {:.0e}: **{}** in the KS form, chosen by measurement against a \
         tight reference ({}; {rule}); the candidate-peak form (the `form` of each case below) \
         scores with **{}** ({peaks_why}). The verification slews (DOP853, below) judge every \
         case.",
        sim.rtol,
        c.chosen.name(),
        trials.join("; "),
        c.peaks_form.name()
    )
}

/// The design's gains as a table: one row per output (its sensor), one
/// column per motor, with the gains that sit on their ±factor·|G₀| box
/// marked, and those whose box is empty — G₀ is 0 there (a sensor the
/// LQR's output map gives no weight, say one with a vanishing gain) — said
/// to be held at 0: the optimiser cannot use them.
fn gains_table(r: &DesignResult) -> String {
    let at_bound = |i: usize, j: usize| {
        r.cases[3].optimiser.as_ref().and_then(|o| {
            o.at_bounds
                .iter()
                .find(|(n, _, _)| *n == format!("G[{i}][{j}]"))
                .map(|(_, _, side)| *side)
        })
    };
    let motors = r.design.gains.len();
    let mut t = String::from(
        "Output-feedback gains G (ea = −G·(y − y_ref), V per output volt):\n\n| output |",
    );
    for i in 0..motors {
        t.push_str(&format!(" motor {} |", i + 1));
    }
    t.push_str("\n|---|");
    t.push_str(&"---|".repeat(motors));
    t.push('\n');
    let outputs = r.design.gains.first().map_or(0, |row| row.len());
    for j in 0..outputs {
        let label = r
            .outputs
            .get(j)
            .cloned()
            .unwrap_or_else(|| format!("output {}", j + 1));
        t.push_str(&format!("| {label} |"));
        for (i, row) in r.design.gains.iter().enumerate() {
            let g0 = r.cases[0].gains.get(i).and_then(|g| g.get(j)).copied();
            let mark = match at_bound(i, j) {
                _ if g0 == Some(0.0) => " (held at 0: G₀ is 0 there)".to_string(),
                Some(side) => format!(" (at its {side} bound)"),
                None => String::new(),
            };
            t.push_str(&format!(" {:.5}{mark} |", row[j]));
        }
        t.push('\n');
    }
    t
}

/// The prices of the binding limits of the optimised cases.
fn prices_section(r: &DesignResult) -> String {
    let mut t = String::new();
    for c in r.cases.iter().filter(|c| !c.prices.is_empty()) {
        // Multipliers price limits only at an optimum: a case that did not
        // converge and verify has none to give (a stall's divided by an
        // objective near 0 read as 1e22 %).
        let converged = c
            .optimiser
            .as_ref()
            .is_some_and(|o| o.status.is_converged());
        if !(converged && c.feasible) {
            t.push_str(&format!(
                "* case {} ({}): none; it is no optimum (it did not converge, or failed its verification), \
                 and multipliers price limits only there\n",
                c.id, c.name
            ));
            continue;
        }
        let items: Vec<String> = c
            .prices
            .iter()
            .map(|p| {
                // A limit of 0 (a convexity margin) has no 1 % to relax:
                // its price is the per-unit one alone.
                let limit = c
                    .constraints
                    .iter()
                    .find(|k| k.name == p.constraint)
                    .map(|k| k.limit);
                let pct = if limit == Some(0.0) {
                    "per unit only, its limit being 0".to_string()
                } else if p.percent_per_percent.abs() < 1e6 {
                    format!("{:.3} % per 1 % of its limit", p.percent_per_percent)
                } else {
                    format!("{:.3e} % per 1 % of its limit", p.percent_per_percent)
                };
                format!(
                    "`{}` {pct} ({:.3e} per unit; λ = {:.3e})",
                    p.constraint, p.per_unit, p.multiplier
                )
            })
            .collect();
        t.push_str(&format!(
            "* case {} ({}): {}\n",
            c.id,
            c.name,
            items.join("; ")
        ));
    }
    if t.is_empty() {
        return t;
    }
    format!(
        "\n## What the limits cost\n\nFirst-order prices from the optimiser's multipliers: how much the \
         objective would fall if a binding limit were relaxed (a maximum raised, a minimum lowered).\n\n{t}"
    )
}

/// Each multistart start's end (cases with several starts), against the
/// best converged start: the evidence for one optimum or several.
fn start_ends_table(s: &mut String, c: &[CaseResult]) {
    let many: Vec<_> = c
        .iter()
        .filter_map(|k| k.optimiser.as_ref().map(|o| (k, o)))
        .filter(|(_, o)| o.start_ends.len() > 1)
        .collect();
    if many.is_empty() {
        return;
    }
    let _ = writeln!(
        s,
        "\nHow each start ended (before the kept one went on to its restarts and refinement rounds; \
         a case 4 with one start more than the problem asks for also ran from case 3's ratio — its last \
         start, after its own rounds — because its first optimum did not converge or did not beat case 3; objectives \
         normalised, 1 = case 1; against the start kept, the best by status and then objective):\n"
    );
    let _ = writeln!(s, "| case | start | status | objective | against the kept start | max violation (scaled) | evaluations |");
    let _ = writeln!(s, "|---|---|---|---|---|---|---|");
    for (k, o) in many {
        let best = StartEnd::kept_objective(&o.start_ends);
        for (i, e) in o.start_ends.iter().enumerate() {
            let _ = writeln!(
                s,
                "| {} {} | {} | {} | {:.6e} | {} | {} | {} |",
                k.id,
                k.name,
                i + 1,
                e.status.describe(),
                e.objective,
                e.against(best),
                crate::num::sci(e.max_violation),
                e.evaluations
            );
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A problem named `<script>…` (its name heads report.md) must not put
    /// a script into report.html.
    #[test]
    fn user_text_in_the_report_is_not_html() {
        let md = "# slewgear design report — <script>alert(1)</script>\n\n\
                  A <img src=x onerror=alert(2)> line, `pair<k>_` in code.\n";
        let html = markdown_html(md);
        assert!(!html.contains("<script"), "{html}");
        assert!(!html.contains("<img"), "{html}");
        assert!(
            html.contains("&lt;script&gt;alert(1)&lt;/script&gt;"),
            "{html}"
        );
        assert!(html.contains("<code>pair&lt;k&gt;_</code>"), "{html}");
        let html = markdown_html("[click](javascript:alert(3)) ![](http://x/y.png) <http://z>\n");
        assert!(!html.contains("href") && !html.contains("<img"), "{html}");
        assert!(html.contains("click"), "{html}");
        assert_eq!(escape_html("a<b>&\"c\""), "a&lt;b&gt;&amp;&quot;c&quot;");
    }

    /// A gain whose G₀ entry is 0 has an empty box: the table says it is
    /// held there rather than showing a 0 like any other.
    #[test]
    fn a_gain_with_an_empty_box_is_said_to_be_held_at_0() {
        let mut r =
            crate::design::load_result(std::path::Path::new("results/one_beam/result.json"))
                .unwrap();
        let t = gains_table(&r);
        assert!(!t.contains("held at 0"), "{t}");
        r.cases[0].gains[0][1] = 0.0;
        r.design.gains[0][1] = 0.0;
        let t = gains_table(&r);
        assert_eq!(t.matches("held at 0: G₀ is 0 there").count(), 1, "{t}");
    }
}
