//! Honest outcomes: a run whose optimised cases did not converge says so
//! first (verdict, report headline) and gives no "design wins" verdict.

mod common;

use slewgear::design::{run_design, DesignOptions};
use slewgear::report::design::report_markdown;

#[test]
fn an_unconverged_run_says_so_first_and_gives_no_verdict() {
    let p = common::one_beam_problem();
    let tmp = common::scratch("slewgear_outcome_");
    let dir = tmp.path().join("out");
    let mut opts = DesignOptions::new(dir.clone());
    // Three iterations cannot reach a KKT point from G₀.
    opts.optimiser.max_iterations = 3;
    let r = run_design(&p, &opts, &mut |_, _| {}).unwrap();
    assert!(!r.verdict.all_converged_and_verified);
    assert!(
        r.verdict
            .problems
            .iter()
            .any(|l| l.starts_with("case 4") && l.contains("did not converge")),
        "{:?}",
        r.verdict.problems
    );
    assert_eq!(r.comparison.noncircular_beats_circular_optimised, None);
    let md = report_markdown(&r);
    let head: Vec<&str> = md.lines().take(6).collect();
    assert!(
        head.iter().any(|l| l.contains("NOT A CONVERGED DESIGN")),
        "{head:?}"
    );
    assert!(md.contains("**no verdict**"));
    assert!(!md.contains("beats the best circular design"));
    // Multipliers of a point that is no optimum price nothing: an
    // unconverged case's line says so instead of listing them.
    for c in r.cases.iter().filter(|c| !c.prices.is_empty()) {
        let converged = c.optimiser.as_ref().unwrap().status.is_converged();
        let line = md
            .lines()
            .find(|l| l.starts_with(&format!("* case {} ({}):", c.id, c.name)))
            .unwrap_or_else(|| panic!("no prices line for case {}", c.id));
        assert_eq!(
            line.contains("none; it is no optimum"),
            !(converged && c.feasible),
            "{line}"
        );
    }
    // The design file says what its run was, and the commands that use it
    // say so first.
    assert_eq!(r.design.unconverged, r.verdict.problems);
    std::fs::create_dir_all(&dir).unwrap();
    slewgear::design::run::write_result(&r, &dir).unwrap();
    let design = dir.join("design.json");
    let text = std::fs::read_to_string(&design).unwrap();
    assert!(text.contains("\"unconverged\""), "{text}");
    for cmd in ["simulate", "gear"] {
        let out = std::process::Command::new(env!("CARGO_BIN_EXE_slewgear"))
            .args([cmd, "problems/one_beam.json", "--design"])
            .arg(&design)
            .output()
            .unwrap();
        let err = String::from_utf8_lossy(&out.stderr);
        assert!(
            err.contains("is from a run that is NOT A CONVERGED DESIGN (")
                && err.contains("case 4 (design) did not converge"),
            "{cmd}: {err}"
        );
    }
    // The verification sentence names what failed, never that all held.
    let mut failed = r.clone();
    failed.verified = false;
    failed.cases[3].feasible = false;
    failed.cases[3].constraints[0].satisfied = false;
    let name = failed.cases[3].constraints[0].name.to_string();
    let md = report_markdown(&failed);
    let line = md.lines().find(|l| l.starts_with("Verified:")).unwrap();
    assert!(
        line.starts_with("Verified: **no** (case 4 fails in the verification run: ")
            && line.contains(&name)
            && !line.contains("every constraint"),
        "{line}"
    );
}

/// A limit no design can meet (a stability margin of 50 1/s on a beam
/// whose slowest pole sits near −0.2): no refinement round follows an
/// optimum the optimiser itself could not make feasible (a back-off moves
/// the limits of a feasible point; eleven rounds had taken an unreachable
/// margin to 875 iterations and the same end), and the verdict names the
/// limit out the most first.
#[test]
fn an_unreachable_limit_is_not_refined_and_is_named_first() {
    let mut p = common::one_beam_problem();
    p.design
        .as_mut()
        .unwrap()
        .constraints
        .min_stability_margin_per_s = 50.0;
    let tmp = common::scratch("slewgear_unreachable_");
    let mut opts = DesignOptions::new(tmp.path().join("out"));
    opts.optimiser.max_iterations = 15;
    let r = run_design(&p, &opts, &mut |_, _| {}).unwrap();
    for c in r.cases.iter().filter(|c| c.optimiser.is_some()) {
        let o = c.optimiser.as_ref().unwrap();
        assert!(!c.feasible, "case {}", c.id);
        assert_eq!(
            o.refinements, 0,
            "case {}: {} refinement rounds",
            c.id, o.refinements
        );
    }
    let line = r
        .verdict
        .problems
        .iter()
        .find(|l| l.starts_with("case 4 (design) failed its verification"))
        .unwrap_or_else(|| panic!("{:?}", r.verdict.problems));
    assert!(line.contains("rtol 1e-10: stability (out by "), "{line}");
}
