//! The `slewgear` command line: parses arguments, calls the library, prints.
//! Exit codes: 0 success, 2 bad input (problem file rejected, with the field's
//! path), 1 any other failure.

use clap::{Parser, Subcommand};
use slewgear::gear::export::write_gear_files;
use slewgear::gear::SlewGear;
use slewgear::problem::{self, ProblemSpec};
use std::path::{Path, PathBuf};
use std::process::ExitCode;

#[derive(Parser)]
#[command(
    name = "slewgear",
    version,
    about = "Noncircular gear and gain design for slewing flexible structures",
    after_help = "The model (symbols, units, metrics, the design problem) is MODEL.md in the repository; \
                  the commands and file formats are in README.md."
)]
struct Cli {
    #[command(subcommand)]
    cmd: Cmd,
}

#[derive(Subcommand)]
enum Cmd {
    /// Validate problem files and say what each holds.
    ///
    /// Example: slewgear check problems/*.json
    Check {
        #[arg(required = true)]
        files: Vec<PathBuf>,
    },
    /// Check the gear pair(s) of a problem (MODEL.md §1).
    ///
    /// Example: slewgear gear problems/one_beam.json --design results/one_beam/result.json --out /tmp/cams
    Gear {
        problem: PathBuf,
        /// Use the laws of this design file (`design.json`, or a result.json).
        #[arg(long)]
        design: Option<PathBuf>,
        /// One JSON object on stdout instead of the table.
        #[arg(long)]
        json: bool,
        /// Write pitch curves (CSV, and DXF in mm for CAD) and pictures (SVG) here.
        #[arg(long, value_parser = slewgear::fsutil::output_folder)]
        out: Option<PathBuf>,
    },
    /// Design the gear pair and gains (MODEL.md §7) and write the report.
    ///
    /// Exit codes: 0 every optimised case converged and verified; 4 the run
    /// finished but a case did not (named first in the summary and the
    /// report; every result is written); 3 interrupted (continue with
    /// --resume); 2 bad input; 1 other failures.
    ///
    /// Example: slewgear design problems/one_beam.json --out /tmp/one_beam
    Design {
        problem: PathBuf,
        /// Output directory (default: results/<problem file's stem>).
        #[arg(long, value_parser = slewgear::fsutil::output_folder)]
        out: Option<PathBuf>,
        /// Replace a result of another problem in the output directory.
        #[arg(long)]
        force: bool,
        /// Continue an interrupted run from its checkpoint.
        #[arg(long)]
        resume: bool,
        /// Worker threads for the parallel finite differences (default: all cores).
        #[arg(long, allow_negative_numbers = true)]
        threads: Option<usize>,
        /// Stop after this many optimiser iterations, as if killed (testing).
        #[arg(long, hide = true, allow_negative_numbers = true)]
        stop_after: Option<usize>,
        /// No progress bar.
        #[arg(long)]
        quiet: bool,
    },
    /// Draw a finished design run's report again from its result.json.
    ///
    /// report.md, report.html, the figures and the pitch-curve files (CSV,
    /// DXF) are written anew from the cases' laws and gains (their
    /// verification slews re-run, and the robust check where the problem
    /// has one); result.json is not touched. The problem file must be the
    /// run's (its hash is checked) and every case's slew must reproduce its
    /// stored metrics with this build, else exit 2 (run design again).
    /// Exit codes otherwise as for design.
    ///
    /// Example: slewgear report problems/one_beam.json --out results/one_beam
    Report {
        problem: PathBuf,
        /// The run's output directory (default: results/<problem file's stem>).
        #[arg(long, value_parser = slewgear::fsutil::output_folder)]
        out: Option<PathBuf>,
        /// No progress bar.
        #[arg(long)]
        quiet: bool,
    },
    /// Monte Carlo of a design under the problem's uncertain parameters (MODEL.md §9).
    ///
    /// With a result.json, its optimised cases (3, 4, 5, and 6 with a robust design) are evaluated side
    /// by side on the same samples. Deterministic for a seed, any thread count.
    ///
    /// Example: slewgear robust problems/one_beam_uncertain.json --design results/one_beam_uncertain/result.json --samples 256
    Robust {
        problem: PathBuf,
        /// A design file (`design.json`) or a design run's `result.json`.
        #[arg(long)]
        design: PathBuf,
        /// Number of quasi-random samples.
        #[arg(long, default_value_t = 256, allow_negative_numbers = true)]
        samples: usize,
        /// Seed of the scrambled Sobol sequence.
        #[arg(long, default_value_t = 1, allow_negative_numbers = true)]
        seed: u32,
        /// Output directory (default: results/<problem file's stem>/robust).
        #[arg(long, value_parser = slewgear::fsutil::output_folder)]
        out: Option<PathBuf>,
        /// No progress bar.
        #[arg(long)]
        quiet: bool,
    },
    /// A design run at every point of a grid over one or two problem fields
    /// (MODEL.md §9): a Pareto front when the field is a limit, a design
    /// chart when it is a plant parameter.
    ///
    /// Every point starts from the base problem's optimum (designed first
    /// into OUT/base, or given with --start) and, if it does not converge
    /// there, from its own start. Points are checkpointed: an interrupted
    /// sweep continues with --resume. Without --shard the sweep is merged
    /// at the end (sweep.json, sweep.md, figures); with --shard K/N it
    /// writes OUT/shard-K-of-N for `slewgear merge`. Exit codes as for
    /// design (4: a point did not converge or verify).
    ///
    /// Example: slewgear sweep problems/one_beam.json --vary slew.required_time_s=4:8:9
    ///
    /// Example: slewgear sweep problems/one_beam.json --vary slew.joints[0].target.deg=60:120:4 --shard 2/4 --out /tmp/sw
    Sweep(sweep_cmd::SweepArgs),
    /// Merge shard folders of a sweep into sweep.json, sweep.md and figures.
    ///
    /// Refuses shards of different sweeps, missing or duplicated points,
    /// points computed from another problem and points in a folder or
    /// shard that is not theirs. The output is the same bytes however the
    /// sweep was sharded.
    ///
    /// Example: slewgear merge /tmp/sw/shard-*-of-4 --out /tmp/sw
    Merge {
        #[arg(required = true)]
        dirs: Vec<PathBuf>,
        /// Where the merged sweep goes (default: the shards' common parent,
        /// or the one folder given).
        #[arg(long, value_parser = slewgear::fsutil::output_folder)]
        out: Option<PathBuf>,
    },
    /// Simulate the reference slew (MODEL.md §6).
    ///
    /// Example: slewgear simulate problems/one_beam.json --design results/one_beam/design.json --both --out /tmp/slew
    Simulate {
        problem: PathBuf,
        /// A design file (laws and gains), as written by `slewgear design` (`design.json`), or a design run's `result.json` (its case 4).
        #[arg(long)]
        design: Option<PathBuf>,
        /// Use the circular baseline pair (n0) instead of the noncircular law.
        #[arg(long, conflicts_with = "both")]
        circular: bool,
        /// Run both the noncircular pair and the circular baseline.
        #[arg(long)]
        both: bool,
        /// One JSON object on stdout instead of the summary.
        #[arg(long)]
        json: bool,
        /// Write time histories (CSV) and figures (SVG) here.
        #[arg(long, value_parser = slewgear::fsutil::output_folder)]
        out: Option<PathBuf>,
    },
}

mod design_cmd;
mod robust_cmd;
mod simulate_cmd;
mod sweep_cmd;

/// Field errors listed for one invalid file; the count says how many more.
const MAX_ERRORS_SHOWN: usize = 50;

/// A failure with its exit code.
pub(crate) struct Failure {
    pub(crate) code: u8,
    pub(crate) msg: String,
}

impl From<problem::ProblemError> for Failure {
    fn from(e: problem::ProblemError) -> Self {
        let code = match e {
            problem::ProblemError::Io { .. } => 2,
            problem::ProblemError::Invalid { .. } => 2,
        };
        let msg = match &e {
            problem::ProblemError::Invalid { file, errors } => {
                let mut s = format!("{file}: invalid ({} error(s))", errors.len());
                for er in errors.iter().take(MAX_ERRORS_SHOWN) {
                    s.push_str(&format!("\n  {er}"));
                }
                // A million-entry array has a million bad entries: the
                // first ones say what is wrong (the length check among
                // them), and the rest would be hundreds of MB of stderr.
                if errors.len() > MAX_ERRORS_SHOWN {
                    s.push_str(&format!(
                        "\n  … and {} more",
                        errors.len() - MAX_ERRORS_SHOWN
                    ));
                }
                s
            }
            _ => e.to_string(),
        };
        Failure { code, msg }
    }
}

pub(crate) fn io_fail(e: std::io::Error) -> Failure {
    Failure {
        code: 1,
        msg: format!("output: {e}"),
    }
}

fn main() -> ExitCode {
    #[cfg(unix)]
    // SAFETY: called first thing, before any thread exists; SIG_DFL is the
    // default disposition (Rust sets SIGPIPE to ignore, turning a closed
    // pipe into a panicking println!).
    unsafe {
        libc::signal(libc::SIGPIPE, libc::SIG_DFL);
    }
    let cli = Cli::parse();
    let r = match cli.cmd {
        Cmd::Check { files } => cmd_check(&files),
        Cmd::Gear {
            problem,
            design,
            json,
            out,
        } => cmd_gear(&problem, design.as_deref(), json, out.as_deref()),
        Cmd::Design {
            problem,
            out,
            resume,
            threads,
            stop_after,
            quiet,
            force,
        } => design_cmd::run(&problem, out, resume, threads, stop_after, quiet, force),
        Cmd::Report {
            problem,
            out,
            quiet,
        } => design_cmd::report(&problem, out, quiet),
        Cmd::Robust {
            problem,
            design,
            samples,
            seed,
            out,
            quiet,
        } => robust_cmd::run(&problem, &design, samples, seed, out, quiet),
        Cmd::Sweep(args) => sweep_cmd::run(args),
        Cmd::Merge { dirs, out } => sweep_cmd::merge_cmd(&dirs, out),
        Cmd::Simulate {
            problem,
            design,
            circular,
            both,
            json,
            out,
        } => simulate_cmd::run(
            &problem,
            design.as_deref(),
            circular,
            both,
            json,
            out.as_deref(),
        ),
    };
    match r {
        Ok(()) => ExitCode::SUCCESS,
        Err(f) => {
            eprintln!("error: {}", f.msg);
            ExitCode::from(f.code)
        }
    }
}

fn summary(p: &ProblemSpec) -> String {
    let plant = match &p.plant {
        None => "geometry only".to_string(),
        Some(problem::PlantSpec::OneBeam(o)) => format!("one beam, {} modes", o.beam.modes),
        Some(problem::PlantSpec::TwoBeam(t)) => {
            format!("two beams, {}+{} modes", t.link1.modes, t.link2.modes)
        }
    };
    let laws: Vec<&str> = p
        .pairs
        .iter()
        .map(|q| match q.law {
            problem::LawSpec::Hyperbolic { .. } => "hyperbolic",
            problem::LawSpec::Constant { .. } => "constant",
            problem::LawSpec::RatioTable { .. } => "ratio table",
        })
        .collect();
    format!(
        "{}: {plant}; {} pair(s) ({}); control: {}; design: {}",
        p.name,
        p.pairs.len(),
        laws.join(", "),
        if p.control.is_some() { "yes" } else { "no" },
        if p.design.is_some() { "yes" } else { "no" }
    )
}

fn cmd_check(files: &[PathBuf]) -> Result<(), Failure> {
    let mut failed: Vec<Failure> = Vec::new();
    for f in files {
        // A file every command would refuse is not ok: with a plant, the
        // study is built too (models, LQR), as `simulate` and `design` do,
        // and G₀ must settle the loop where it is what runs (a design run's
        // start, `simulate` without the problem's own gains).
        let study = |p: &ProblemSpec| match p.plant {
            Some(_) => {
                let s =
                    slewgear::study::Study::new(p).map_err(|e| simulate_cmd::study_fail(f, e))?;
                let own_gains = p.control.as_ref().is_some_and(|c| c.gains.is_some());
                if p.design.is_some() || !own_gains {
                    s.check_g0().map_err(|e| simulate_cmd::study_fail(f, e))?;
                }
                Ok(())
            }
            None => Ok(()),
        };
        match problem::load(f) {
            Ok(p) => match study(&p) {
                Ok(()) => println!("{}: ok — {}", f.display(), summary(&p)),
                Err(e) => failed.push(e),
            },
            Err(e) => failed.push(e.into()),
        }
    }
    match failed.len() {
        0 => Ok(()),
        _ => Err(Failure {
            code: 2,
            msg: failed
                .into_iter()
                .map(|f| f.msg)
                .collect::<Vec<_>>()
                .join("\nerror: "),
        }),
    }
}

/// The problem's pairs with a design file's laws in place of its own; the
/// design must be for this problem and its laws must obey the problem-file
/// rules (same messages, paths under `laws[k]`).
fn pairs_with_design(p: &ProblemSpec, path: &Path) -> Result<Vec<problem::PairSpec>, Failure> {
    let d = simulate_cmd::load_design_file(path)?;
    simulate_cmd::design_notices(path, &d, p);
    // A design file is one thing for every command: with a plant, its
    // gains are checked as `simulate` checks them (shape, size), though
    // the gears do not use them.
    if p.plant.is_some() {
        let study =
            slewgear::study::Study::new(p).map_err(|e| simulate_cmd::study_fail(path, e))?;
        study.apply_design(&d).map_err(|e| Failure {
            code: 2,
            msg: format!("{}: {e}", path.display()),
        })?;
    }
    let mut errors = Vec::new();
    if d.problem != p.name {
        errors.push(problem::FieldError {
            path: "problem".into(),
            reason: format!("design is for `{}`, not `{}`", d.problem, p.name),
        });
    }
    if d.laws.len() != p.pairs.len() {
        errors.push(problem::FieldError {
            path: "laws".into(),
            reason: format!("{} laws for {} gear pair(s)", d.laws.len(), p.pairs.len()),
        });
    }
    for (k, (law, (pair, joint))) in d
        .laws
        .iter()
        .zip(p.pairs.iter().zip(&p.slew.joints))
        .enumerate()
    {
        let span = (joint.target.rad() - joint.start.rad()).abs();
        errors.extend(problem::check_law(
            &format!("laws[{k}]"),
            law,
            pair.design_margin.rad(),
            Some(span),
        ));
    }
    if !errors.is_empty() {
        return Err(problem::ProblemError::Invalid {
            file: path.display().to_string(),
            errors,
        }
        .into());
    }
    Ok(p.pairs
        .iter()
        .zip(d.laws)
        .map(|(pair, law)| problem::PairSpec {
            law,
            ..pair.clone()
        })
        .collect())
}

fn cmd_gear(
    path: &Path,
    design: Option<&Path>,
    json: bool,
    out: Option<&Path>,
) -> Result<(), Failure> {
    let p = problem::load(path)?;
    let pairs = match design {
        Some(d) => pairs_with_design(&p, d)?,
        None => p.pairs.clone(),
    };
    let mut reports = Vec::new();
    for (k, (pair, slew)) in pairs.iter().zip(&p.slew.joints).enumerate() {
        let g = SlewGear::from_spec(pair, slew, false);
        let rep = g.check();
        if let Some(dir) = out {
            let prefix = if p.pairs.len() > 1 {
                format!("pair{}_", k + 1)
            } else {
                String::new()
            };
            write_gear_files(&g, dir, &prefix, &format!("{} pair {}", p.name, k + 1))
                .map_err(io_fail)?;
        }
        reports.push(rep);
    }
    if json {
        let v = if reports.len() == 1 {
            serde_json::to_value(&reports[0])
        } else {
            serde_json::to_value(&reports)
        }
        .map_err(|e| Failure {
            code: 1,
            msg: e.to_string(),
        })?;
        println!("{}", serde_json::to_string_pretty(&v).unwrap_or_default());
    } else {
        for (k, r) in reports.iter().enumerate() {
            print_gear_table(&p.name, k, r);
        }
    }
    Ok(())
}

fn print_gear_table(name: &str, k: usize, r: &slewgear::gear::GearReport) {
    let d = f64::to_degrees;
    println!("{name} — gear pair {}", k + 1);
    println!("  {:<34} {:>14} {:>14}", "check", "driving", "driven");
    println!(
        "  {:<34} {:>13.2}° {:>14}",
        "driver travel (slew)",
        d(r.driver_travel),
        ""
    );
    println!(
        "  {:<34} {:>13.2}° {:>13.2}°",
        "extent over design range",
        d(r.cam_extent),
        d(r.driven_extent)
    );
    println!(
        "  {:<34} {:>14.5} {:>14.5}",
        "convexity margin min κ·r_max", r.convexity_margin.driving, r.convexity_margin.driven
    );
    println!(
        "  {:<34} {:>14.6} {:>14.6}",
        "minimum radius (m)", r.min_radius.driving, r.min_radius.driven
    );
    println!(
        "  {:<34} {:>13.2}% {:>13.2}%",
        "minimum radius / C",
        100.0 * r.min_radius_fraction.driving,
        100.0 * r.min_radius_fraction.driven
    );
    println!(
        "  {:<34} {:>13.2}° {:>13.2}°",
        "max transmission angle",
        d(r.max_transmission_angle.driving),
        d(r.max_transmission_angle.driven)
    );
    println!(
        "  {:<34} {:>14.6} {:>14.6}",
        "arc length (m)", r.arc_length.driving, r.arc_length.driven
    );
    println!(
        "  {:<34} {:>14.2e}",
        "arc-length mismatch |a−b|/a", r.arc_length_mismatch
    );
    println!(
        "  {:<34} {:>14.5} {:>14.5}",
        "ratio n min / max", r.ratio_min, r.ratio_max
    );
    if r.feasible {
        println!("  feasible: yes");
    } else {
        println!("  feasible: NO — {} failed check(s):", r.violations.len());
        for v in &r.violations {
            println!("    - {v}");
        }
    }
}
