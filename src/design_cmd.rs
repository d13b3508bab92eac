//! `slewgear design`: the design run with a progress bar and a summary.

use crate::Failure;
use indicatif::{ProgressBar, ProgressStyle};
use slewgear::design::run::{problem_hash, write_result};
use slewgear::design::{load_result, restore_report_data, run_design, DesignError, DesignOptions};
use slewgear::fsutil::{remove_temporaries, LockError, OutputLock};
use slewgear::problem;
use slewgear::report::design::write_design_report;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;

/// `--threads` accepts at most this many workers per core: more buy
/// nothing (the difference columns are the parallel work) and only
/// exhaust the machine.
const THREADS_PER_CORE: usize = 4;

/// The largest `--threads` this machine accepts.
pub fn max_threads() -> usize {
    let cores = std::thread::available_parallelism().map_or(1, |n| n.get());
    THREADS_PER_CORE * cores
}

/// SIGINT and SIGTERM raise the returned flag: the run stops at the next
/// iteration, after writing its checkpoint, and exits 3. A second signal
/// ends the process at once (the last checkpoint stays valid: it is
/// written atomically).
pub(crate) fn interrupt_on_signals() -> Result<Arc<AtomicBool>, Failure> {
    let flag = Arc::new(AtomicBool::new(false));
    let f = flag.clone();
    ctrlc::set_handler(move || {
        if f.swap(true, Ordering::SeqCst) {
            std::process::exit(130);
        }
        eprintln!(
            "\ninterrupted: stopping after the current iteration (the checkpoint is written first)"
        );
    })
    .map_err(|e| Failure {
        code: 1,
        msg: format!("signal handler: {e}"),
    })?;
    Ok(flag)
}

/// The worker pool of `--threads` (default: all cores), checked.
pub(crate) fn set_threads(threads: Option<usize>) -> Result<(), Failure> {
    let Some(n) = threads else { return Ok(()) };
    let max = max_threads();
    if n == 0 || n > max {
        return Err(Failure {
            code: 2,
            msg: format!(
                "--threads {n}: give 1 to {max} ({THREADS_PER_CORE} per core of this machine's {})",
                max / THREADS_PER_CORE
            ),
        });
    }
    rayon::ThreadPoolBuilder::new()
        .num_threads(n)
        .build_global()
        .map_err(|e| Failure {
            code: 1,
            msg: format!("threads: {e}"),
        })
}

/// A problem without a design section given to a design run (bad input).
fn no_design(path: &Path) -> Failure {
    Failure {
        code: 2,
        msg: format!(
            "{}: design: missing: a design run needs a design section",
            path.display()
        ),
    }
}

/// Whether an I/O error is the path's (what the user gave) rather than
/// the machine's.
fn user_path_error(kind: std::io::ErrorKind) -> bool {
    use std::io::ErrorKind::*;
    matches!(
        kind,
        IsADirectory | NotADirectory | PermissionDenied | ReadOnlyFilesystem | InvalidFilename
    )
}

/// One run per output folder: its lock (a folder held by a live run is
/// refused, exit 2), and what a killed run left there cleared.
pub(crate) fn claim_output(dir: &Path) -> Result<OutputLock, Failure> {
    let lock = OutputLock::claim(dir).map_err(|e| Failure {
        code: match e {
            LockError::Held { .. } => 2,
            // A folder that cannot hold the lock as given (the lock's
            // name taken by a folder, no permission) is the --out the
            // user chose; a failing disk is not.
            LockError::Io(ref e) if user_path_error(e.kind()) => 2,
            LockError::Io(_) => 1,
        },
        msg: format!("cannot use the output folder: {e}"),
    })?;
    remove_temporaries(dir).map_err(|e| Failure {
        code: 1,
        msg: e.to_string(),
    })?;
    Ok(lock)
}

pub fn run(
    path: &Path,
    out: Option<PathBuf>,
    resume: bool,
    threads: Option<usize>,
    stop_after: Option<usize>,
    quiet: bool,
    force: bool,
) -> Result<(), Failure> {
    let p = problem::load(path)?;
    let Some(design) = p.design.as_ref() else {
        // Before any folder is made for it.
        return Err(no_design(path));
    };
    // Case 4 starts from the problem's laws, moved into the bounds.
    for (k, pair) in p.pairs.iter().enumerate() {
        if let problem::LawSpec::Hyperbolic { c1, c2 } = pair.law {
            for (name, v, b) in [
                ("c1", c1.rad(), &design.c1_bounds),
                ("c2", c2.rad(), &design.c2_bounds),
            ] {
                if !(b.lo..=b.hi).contains(&v) {
                    eprintln!(
                        "note: pairs[{k}].law.hyperbolic.{name} = {} rad lies outside \
                         design.{name}_bounds [{}, {}] rad: case 4 starts from {} rad",
                        slewgear::num::show(v),
                        slewgear::num::show(b.lo),
                        slewgear::num::show(b.hi),
                        slewgear::num::show(v.clamp(b.lo, b.hi))
                    );
                }
            }
        }
    }
    set_threads(threads)?;
    let dir = match out {
        Some(d) => d,
        None => default_dir(path, &p)?,
    };
    let mut opts = DesignOptions::new(dir.clone());
    opts.resume = resume;
    opts.stop_after = stop_after;
    opts.interrupt = Some(interrupt_on_signals()?);
    let bar = if quiet {
        ProgressBar::hidden()
    } else {
        ProgressBar::new_spinner()
    };
    bar.set_style(
        ProgressStyle::with_template("{spinner} [{elapsed_precise}] {msg}")
            .unwrap_or_else(|_| ProgressStyle::default_spinner()),
    );
    let mut observer = |case: &str, r: &slewgear::opt::IterRecord| {
        bar.set_message(format!(
            "{case}: iteration {:>3} (phase {}), objective {:.5}, worst constraint {:.2e}, KKT {:.1e}, {} evaluations",
            r.iteration, r.phase, r.f, r.max_violation, r.kkt, r.evaluations
        ));
        bar.tick();
    };
    let _lock = claim_output(&dir)?;
    let io_fail = |e: std::io::Error| Failure {
        code: 1,
        msg: e.to_string(),
    };
    let result_path = dir.join("result.json");
    // (A checkpoint link whose target is gone is not "no checkpoint": the
    // resume reads it and refuses it.)
    if resume && dir.join("checkpoint.json").symlink_metadata().is_err() && result_path.exists() {
        // Nothing to resume: the folder holds a finished run. Say whether it
        // is this problem's (then there is nothing to do) or another's.
        let done = slewgear::fsutil::read_input_text(&result_path)
            .ok()
            .and_then(|t| serde_json::from_str::<serde_json::Value>(&t).ok());
        let hash = done
            .as_ref()
            .and_then(|v| v.get("problem_hash")?.as_str().map(str::to_string));
        return if hash.as_deref() == Some(problem_hash(&p).as_str()) {
            println!(
                "{}: nothing to resume — {} holds this problem's finished run (run without --resume to redo it)",
                p.name,
                result_path.display()
            );
            // The finished run's exit code, as the run itself ended: a
            // retry loop of `--resume` must not read success from a run
            // that did not converge or verify.
            let verdict = done.as_ref().and_then(|v| v.get("verdict"));
            let ok = verdict
                .and_then(|v| v.get("all_converged_and_verified")?.as_bool())
                .unwrap_or(false);
            if ok {
                Ok(())
            } else {
                let problems: Vec<&str> = verdict
                    .and_then(|v| v.get("problems")?.as_array())
                    .map(|a| a.iter().filter_map(|p| p.as_str()).collect())
                    .unwrap_or_default();
                Err(Failure {
                    code: 4,
                    msg: format!(
                        "{}: the finished run did not converge or verify (exit 4): {}",
                        p.name,
                        if problems.is_empty() {
                            "its result.json holds no verdict".to_string()
                        } else {
                            problems.join("; ")
                        }
                    ),
                })
            }
        } else {
            Err(Failure {
                code: 2,
                msg: format!(
                    "{}: nothing to resume, and it is not this problem's result; run without --resume",
                    result_path.display()
                ),
            })
        };
    }
    // Another problem's result is never replaced silently.
    if result_path.exists() && !force {
        let held = slewgear::fsutil::read_input_text(&result_path)
            .ok()
            .and_then(|t| serde_json::from_str::<serde_json::Value>(&t).ok());
        let hash = held
            .as_ref()
            .and_then(|v| v.get("problem_hash")?.as_str().map(str::to_string));
        if hash.as_deref() != Some(problem_hash(&p).as_str()) {
            let of = held
                .as_ref()
                .and_then(|v| v.get("problem")?.as_str().map(|n| format!("problem `{n}`")))
                .unwrap_or_else(|| "an unreadable or foreign file".into());
            return Err(Failure {
                code: 2,
                msg: format!(
                    "{} holds the result of another problem ({of}); give --force to replace it, \
                     or --out another folder",
                    result_path.display()
                ),
            });
        }
    }
    // A checkpoint that cannot be resumed is refused before anything of the
    // earlier run is removed.
    if resume {
        slewgear::design::run::check_resumable(&dir, &p, &opts).map_err(|e| Failure {
            code: 2,
            msg: e.to_string(),
        })?;
        // A mistyped --out would otherwise start a two-beam run's hour
        // afresh without a word.
        if !dir.join("checkpoint.json").exists() {
            eprintln!(
                "{}: no checkpoint in {} to resume: the run starts from the beginning",
                p.name,
                dir.display()
            );
        }
    }
    // A result or report of an earlier run would be stale beside a run that
    // fails or is interrupted: it is set aside before this one starts,
    // removed when the run ends, and put back when the run is refused as
    // bad input before it began (a checkpoint or plant refused inside the
    // run: the earlier run's files are then all the folder has).
    let earlier = Earlier::set_aside(&dir).map_err(io_fail)?;
    let result = run_design(&p, &opts, &mut observer).map_err(|e| {
        bar.finish_and_clear();
        // Bad input names the problem file (and the field, where one is
        // to blame); a checkpoint's error names the checkpoint.
        let file = path.display();
        match e {
            DesignError::Study(e) => crate::simulate_cmd::study_fail(path, e),
            DesignError::NoDesign => no_design(path),
            DesignError::Scenario(_) | DesignError::Objective(_) | DesignError::Unsimulable(_) => {
                Failure {
                    code: 2,
                    msg: format!("{file}: {e}"),
                }
            }
            DesignError::BadCheckpoint(_) => Failure {
                code: 2,
                msg: e.to_string(),
            },
            DesignError::Interrupted { .. } => Failure {
                code: 3,
                msg: e.to_string(),
            },
            _ => Failure {
                code: 1,
                msg: e.to_string(),
            },
        }
    });
    // Bad input (exit 2) was refused before the run began.
    earlier.settle(result.as_ref().is_err_and(|f| f.code == 2));
    let result = result?;
    bar.finish_and_clear();
    write_result(&result, &dir).map_err(|e| Failure {
        code: 1,
        msg: format!("{}: {e}", dir.display()),
    })?;
    finish(&p, &result, &dir, quiet, "design written to")
}

/// A run's default folder: `results/<problem file's stem>`, so that a
/// copied file with an unchanged `name` does not land on the original's
/// results.
fn default_dir(path: &Path, p: &problem::ProblemSpec) -> Result<PathBuf, Failure> {
    let stem =
        slewgear::fsutil::results_name(path, &p.name).map_err(|msg| Failure { code: 2, msg })?;
    Ok(PathBuf::from("results").join(stem))
}

/// `slewgear report`: the report, figures and pitch-curve files of a
/// finished run drawn again from its result.json (the verification slews
/// re-run, the robust check too where the problem has one) — what a
/// newer slewgear draws, or a deleted figure restored, without
/// optimising again. result.json itself is left as it is.
pub fn report(path: &Path, dir: Option<PathBuf>, quiet: bool) -> Result<(), Failure> {
    let p = problem::load(path)?;
    let dir = match dir {
        Some(d) => d,
        None => default_dir(path, &p)?,
    };
    // Read first: a mistyped folder is refused without being created.
    let mut result = load_result(&dir.join("result.json"))?;
    let _lock = claim_output(&dir)?;
    restore_report_data(&p, &mut result).map_err(|e| Failure {
        code: match e {
            DesignError::Failed(_) | DesignError::Io(_) | DesignError::Interrupted { .. } => 1,
            _ => 2,
        },
        msg: format!("{}: {e}", dir.join("result.json").display()),
    })?;
    finish(&p, &result, &dir, quiet, "report drawn again in")
}

/// The end of a design run, and all of `report`: the robust check, the
/// report and figures, the summary on the console, and the exit code of
/// the verdict (4 when an optimised case did not converge or verify).
fn finish(
    p: &problem::ProblemSpec,
    result: &slewgear::design::DesignResult,
    dir: &Path,
    quiet: bool,
    written: &str,
) -> Result<(), Failure> {
    let result_path = dir.join("result.json");
    // The robust design's check: cases 4 and 6 by a Monte Carlo of fresh
    // samples (the scenario set's seed + 1), written to robust_check/.
    let check = match p.design.as_ref().and_then(|d| d.robust.as_ref()) {
        Some(rs) if rs.check_samples >= 2 && result.cases.iter().any(|c| c.id == 6) => {
            let designs: Vec<_> = crate::robust_cmd::candidates(&result_path)?
                .into_iter()
                .filter(|c| c.name.starts_with("case 4 ") || c.name.starts_with("case 6 "))
                .collect();
            Some(crate::robust_cmd::evaluate_into(
                p,
                &designs,
                rs.check_samples,
                rs.seed.wrapping_add(1),
                &dir.join("robust_check"),
                quiet,
            )?)
        }
        _ => None,
    };
    write_design_report(result, check.as_ref(), dir).map_err(|e| Failure {
        code: 1,
        msg: format!("{}: report: {e}", dir.display()),
    })?;
    let verdict = &result.verdict;
    if !verdict.all_converged_and_verified {
        println!(
            "{}: NOT A CONVERGED DESIGN — results written to {}, but:",
            p.name,
            dir.display()
        );
        for line in &verdict.problems {
            println!("  * {line}");
        }
    }
    println!("{}: {written} {}", p.name, dir.display());
    println!(
        "  {:<22} {:>12} {:>12} {:>10} {:>9}",
        "case", "tip_ise", "residual_tip", "settling", "feasible"
    );
    for c in &result.cases {
        let nj = c.metrics.joints.len();
        for (j, m) in c.metrics.joints.iter().enumerate() {
            let label = if nj > 1 {
                format!("{} {} j{}", c.id, c.name, j + 1)
            } else {
                format!("{} {}", c.id, c.name)
            };
            println!(
                "  {:<22} {:>12.4e} {:>12.3e} {:>10} {:>9}",
                label,
                m.tip_ise,
                m.residual_tip,
                m.settling_time
                    .map_or("never".into(), |t| format!("{t:.2} s")),
                if c.feasible { "yes" } else { "no" }
            );
        }
    }
    for c in &result.cases {
        if let Some(o) = c.optimiser.as_ref().filter(|o| o.starts > 1) {
            // The starts that did not reach the best, and where they ended.
            let best = slewgear::design::StartEnd::kept_objective(&o.start_ends);
            let others: Vec<String> = o
                .start_ends
                .iter()
                .enumerate()
                .filter(|(_, e)| !e.reached(best))
                .map(|(i, e)| {
                    format!(
                        "start {} {}, {}",
                        i + 1,
                        e.status.describe(),
                        e.against(best)
                    )
                })
                .collect();
            println!(
                "  case {}: {} of {} starts reached the best objective{}",
                c.id,
                o.starts_at_best,
                o.starts,
                if others.is_empty() {
                    String::new()
                } else {
                    format!("; {}", others.join("; "))
                }
            );
        }
    }
    let cmp = &result.comparison;
    // A ratio beside no verdict may be anything (a case 4 that stalled with
    // the beam at rest had 2e-27): four decimals would print 0.0000.
    let ratio = |v: f64, verdict: Option<bool>| match verdict {
        Some(_) => format!("{v:.4}"),
        None => format!("{v:.4e}"),
    };
    println!(
        "  design / circular-optimised objective: {} ({}); verified: {}; wall time {:.2} s on {} thread(s)",
        ratio(
            cmp.design_over_circular_optimised,
            cmp.noncircular_beats_circular_optimised
        ),
        match cmp.noncircular_beats_circular_optimised {
            Some(true) => "the noncircular design wins",
            Some(false) => "the noncircular design does not win",
            None => "no verdict: a compared case did not converge or verify",
        },
        if result.verified { "yes" } else { "NO" },
        result.timing.wall_seconds,
        result.timing.threads
    );
    println!(
        "  design / shaped-circular objective: {} ({})",
        ratio(cmp.design_over_shaped, cmp.noncircular_beats_shaped),
        match cmp.noncircular_beats_shaped {
            Some(true) => "the noncircular design beats input shaping",
            Some(false) => "input shaping beats the noncircular design",
            None => "no verdict: a compared case did not converge or verify",
        },
    );
    if verdict.all_converged_and_verified {
        Ok(())
    } else {
        Err(Failure {
            code: 4,
            msg: format!(
                "{}: {} optimised case(s) did not converge or verify (exit 4); every result was written",
                p.name,
                result
                    .cases
                    .iter()
                    .filter(|c| c
                        .optimiser
                        .as_ref()
                        .is_some_and(|o| !o.status.is_converged() || !c.feasible))
                    .count()
            ),
        })
    }
}

/// An earlier run's outputs in a folder, set aside while a run starts.
struct Earlier {
    /// (where it was, where it is now).
    moved: Vec<(PathBuf, PathBuf)>,
}

impl Earlier {
    /// The outputs a run replaces: result, design and reports, and the
    /// robust check's folder.
    const NAMES: [&'static str; 6] = [
        "result.json",
        "design.json",
        "design_robust.json",
        "report.md",
        "report.html",
        "robust_check",
    ];

    fn aside(dir: &Path, name: &str) -> PathBuf {
        dir.join(format!(".{name}.earlier"))
    }

    /// Moves the earlier outputs aside (leftovers of a killed run's own
    /// setting aside are removed first: they are older still).
    fn set_aside(dir: &Path) -> std::io::Result<Self> {
        let named = |e: std::io::Error, f: &Path| {
            std::io::Error::new(e.kind(), format!("{}: {e}", f.display()))
        };
        let mut moved = Vec::new();
        for name in Self::NAMES {
            let (f, to) = (dir.join(name), Self::aside(dir, name));
            if to.is_dir() {
                std::fs::remove_dir_all(&to).map_err(|e| named(e, &to))?;
            } else if to.exists() {
                std::fs::remove_file(&to).map_err(|e| named(e, &to))?;
            }
            if f.exists() {
                std::fs::rename(&f, &to).map_err(|e| named(e, &f))?;
                moved.push((f, to));
            }
        }
        Ok(Earlier { moved })
    }

    /// Puts the outputs back (`restore`) or removes them. Best effort: a
    /// file that cannot be moved back stays under its aside name.
    fn settle(self, restore: bool) {
        for (f, to) in self.moved {
            let _ = if restore {
                std::fs::rename(&to, &f)
            } else if to.is_dir() {
                std::fs::remove_dir_all(&to)
            } else {
                std::fs::remove_file(&to)
            };
        }
    }
}
