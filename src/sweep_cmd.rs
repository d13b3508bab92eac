//! `slewgear sweep` and `slewgear merge`: a design run at every point of a
//! grid over problem fields (one shard of it, or all), checkpointed per
//! point, with a progress bar over points; and the merge of shard folders
//! into `sweep.json`, `sweep.md` and the figures.

use crate::design_cmd::{claim_output, interrupt_on_signals, set_threads};
use crate::Failure;
use indicatif::{ProgressBar, ProgressStyle};
use slewgear::design::run::{problem_hash, write_result, WarmStart};
use slewgear::design::{run_design, DesignError, DesignOptions};
use slewgear::fsutil::write_atomic;
use slewgear::problem::{self, FieldError};
use slewgear::report::sweep::write_sweep;
use slewgear::sweep::{
    check_warm_start, merge, read_shard, warm_start_from, warm_start_of, Axis, Grid, MergeError,
    PointRecord, Points, Shard, ShardManifest, SweepResult, SHARD_FORMAT,
};
use std::path::{Path, PathBuf};
use std::sync::atomic::AtomicBool;
use std::sync::Arc;

/// What `slewgear sweep` was asked (its command-line options).
#[derive(clap::Args)]
pub struct SweepArgs {
    pub problem: PathBuf,
    /// FIELD=LO:HI:N — a field path as in error messages (an angle with
    /// its unit: `slew.joints[0].target.deg`); once or twice. LO above HI
    /// runs the grid downward.
    #[arg(long, required = true)]
    pub vary: Vec<String>,
    /// Run only shard K of N (points i with i mod N = K − 1).
    #[arg(long, allow_hyphen_values = true)]
    pub shard: Option<String>,
    /// Sweep folder (default: results/<problem stem>-sweep-<field>).
    #[arg(long, value_parser = slewgear::fsutil::output_folder)]
    pub out: Option<PathBuf>,
    /// The base problem's result.json to start the points from (else the
    /// base is designed into the shard's folder first).
    #[arg(long)]
    pub start: Option<PathBuf>,
    /// Continue a sweep in its folder (finished points are kept).
    #[arg(long)]
    pub resume: bool,
    /// Worker threads of each design run (default: all cores).
    #[arg(long, allow_negative_numbers = true)]
    pub threads: Option<usize>,
    /// No progress bar.
    #[arg(long)]
    pub quiet: bool,
    /// Stop after this many points, as if killed (testing).
    #[arg(long, hide = true, allow_negative_numbers = true)]
    pub stop_after_points: Option<usize>,
}

fn invalid(file: &str, errors: Vec<FieldError>) -> Failure {
    problem::ProblemError::Invalid {
        file: file.to_string(),
        errors,
    }
    .into()
}

fn option_error(path: &str, reason: String) -> Failure {
    invalid(
        "command line",
        vec![FieldError {
            path: path.into(),
            reason,
        }],
    )
}

fn io_at(path: &Path) -> impl Fn(std::io::Error) -> Failure + '_ {
    move |e| Failure {
        code: 1,
        msg: format!("{}: {e}", path.display()),
    }
}

fn json_bytes<T: serde::Serialize>(v: &T) -> Vec<u8> {
    serde_json::to_vec_pretty(v).unwrap_or_default()
}

/// The folder a shard writes into: the sweep folder itself for a whole
/// sweep, `shard-K-of-N` under it for a shard.
pub fn shard_dir(out: &Path, shard: Shard) -> PathBuf {
    if shard == Shard::WHOLE {
        out.to_path_buf()
    } else {
        out.join(format!("shard-{}-of-{}", shard.k, shard.n))
    }
}

pub fn run(a: SweepArgs) -> Result<(), Failure> {
    let base = problem::load(&a.problem)?;
    let axes = a
        .vary
        .iter()
        .enumerate()
        .map(|(k, s)| {
            s.parse::<Axis>()
                .map_err(|e| option_error(&format!("--vary[{k}]"), e))
        })
        .collect::<Result<Vec<_>, _>>()?;
    let grid = Grid::new(axes).map_err(|e| option_error("--vary", e))?;
    let shard = match &a.shard {
        None => Shard::WHOLE,
        Some(s) => s.parse().map_err(|e| option_error("--shard", e))?,
    };
    let points = Points::new(&base, grid)
        .map_err(|es| invalid(&format!("{} (swept by --vary)", a.problem.display()), es))?;
    if !(0..points.grid.len()).any(|i| shard.owns(i)) {
        return Err(option_error(
            "--shard",
            format!(
                "shard {}/{} owns no point of the {} (at most {} shards do)",
                shard.k,
                shard.n,
                points.grid.len(),
                points.grid.len()
            ),
        ));
    }
    set_threads(a.threads)?;
    let out = match &a.out {
        Some(d) => d.clone(),
        None => {
            let stem = slewgear::fsutil::results_name(&a.problem, &base.name)
                .map_err(|msg| Failure { code: 2, msg })?;
            let last = points.grid.axes[0]
                .path
                .rsplit('.')
                .next()
                .unwrap_or("field");
            PathBuf::from("results").join(format!("{stem}-sweep-{last}"))
        }
    };
    let dir = shard_dir(&out, shard);
    std::fs::create_dir_all(&dir).map_err(io_at(&dir))?;
    let _lock = claim_output(&dir)?;
    let interrupt = interrupt_on_signals()?;
    // A folder holding another sweep, or this one without --resume, is
    // refused before anything runs.
    let manifest_path = dir.join("shard.json");
    let held = if manifest_path.exists() {
        let held = read_shard(&dir).map_err(|e| Failure {
            code: 2,
            msg: format!("{e} (mend or remove that file to resume, or use another --out)"),
        })?;
        if held.manifest.sweep_hash != points.sweep_hash || held.manifest.shard != shard {
            return Err(Failure {
                code: 2,
                msg: format!(
                    "{} holds another sweep or shard; use another --out",
                    dir.display()
                ),
            });
        }
        if !a.resume {
            return Err(Failure {
                code: 2,
                msg: format!(
                    "{} holds this sweep already: give --resume to continue it (finished points are kept)",
                    dir.display()
                ),
            });
        }
        Some(held.manifest)
    } else {
        None
    };
    // The warm start: a given base result, or the base problem's own run.
    let warm = match &a.start {
        Some(f) => {
            let w = warm_start_from(f, &points.base_hash)
                .and_then(|w| check_warm_start(f, &base, &w).map(|()| w))
                .map_err(|e| invalid("--start", vec![e]))?;
            Some(w)
        }
        None => base_run(
            &base,
            &a.problem,
            &dir.join("base"),
            &points.base_hash,
            &interrupt,
            a.quiet,
        )?,
    };
    if held.is_some_and(|m| m.warm_start != warm) {
        return Err(Failure {
            code: 2,
            msg: format!(
                "{}: its points started from another base optimum than this run's; use another --out",
                dir.display()
            ),
        });
    }
    let manifest = ShardManifest {
        format: SHARD_FORMAT.into(),
        sweep_hash: points.sweep_hash.clone(),
        base_problem_hash: points.base_hash.clone(),
        base_problem: base.clone(),
        grid: points.grid.clone(),
        shard,
        warm_start: warm.clone(),
    };
    write_atomic(&manifest_path, &json_bytes(&manifest)).map_err(io_at(&manifest_path))?;
    let owned: Vec<usize> = (0..points.grid.len()).filter(|&i| shard.owns(i)).collect();
    let bar = if a.quiet {
        ProgressBar::hidden()
    } else {
        ProgressBar::new(owned.len() as u64)
    };
    bar.set_style(
        ProgressStyle::with_template("{bar:30} {pos}/{len} points [{elapsed_precise}] {msg}")
            .unwrap_or_else(|_| ProgressStyle::default_bar()),
    );
    let mut records = Vec::new();
    let mut ran = 0;
    for &i in &owned {
        if a.stop_after_points.is_some_and(|n| ran >= n) {
            bar.finish_and_clear();
            return Err(Failure {
                code: 3,
                msg: format!(
                    "interrupted after {ran} point(s); continue with the same command and --resume ({})",
                    dir.display()
                ),
            });
        }
        let (rec, fresh) = run_point(&points, i, &dir, warm.as_ref(), &interrupt, &bar)?;
        ran += usize::from(fresh);
        records.push(rec);
        bar.inc(1);
    }
    bar.finish_and_clear();
    let failed = records.iter().filter(|r| !r.ok()).count();
    println!(
        "{}: {} point(s) of {} in {} ({} not a converged, verified design)",
        base.name,
        records.len(),
        points.grid.len(),
        dir.display(),
        failed
    );
    if shard == Shard::WHOLE {
        let shard_out = read_shard(&dir).map_err(merge_failure)?;
        let merged = merge(vec![shard_out]).map_err(merge_failure)?;
        return write_merged(&merged, &dir);
    }
    if failed > 0 {
        return Err(Failure {
            code: 4,
            msg: format!("{failed} point(s) did not converge or verify (every point was written)"),
        });
    }
    Ok(())
}

/// The base problem's design run, the start of every point: reused when
/// `dir` holds its finished result, else run (resumably) into `dir`. A
/// base that cannot be designed leaves the points their own starts.
fn base_run(
    base: &problem::ProblemSpec,
    file: &Path,
    dir: &Path,
    hash: &str,
    interrupt: &Arc<AtomicBool>,
    quiet: bool,
) -> Result<Option<WarmStart>, Failure> {
    slewgear::fsutil::remove_temporaries(dir).map_err(|e| Failure {
        code: 1,
        msg: e.to_string(),
    })?;
    let result = dir.join("result.json");
    if result.exists() {
        if let Ok(w) = warm_start_from(&result, hash) {
            return Ok(Some(w));
        }
    }
    if !quiet {
        eprintln!(
            "{}: designing the base problem first (every point starts from its optimum) into {}",
            base.name,
            dir.display()
        );
    }
    let mut opts = DesignOptions::new(dir.to_path_buf());
    opts.resume = true;
    opts.interrupt = Some(interrupt.clone());
    match run_design(
        base,
        &opts,
        &mut |_: &str, _: &slewgear::opt::IterRecord| {},
    ) {
        Ok(r) => {
            write_result(&r, dir).map_err(|e| Failure {
                code: 1,
                msg: format!("{}: {e}", dir.display()),
            })?;
            Ok(Some(warm_start_of(&r)))
        }
        Err(DesignError::Interrupted { checkpoint, .. }) => Err(Failure {
            code: 3,
            msg: format!("interrupted in the base run ({checkpoint}); continue with --resume"),
        }),
        Err(e @ DesignError::Io(_)) => Err(Failure {
            code: 1,
            msg: e.to_string(),
        }),
        // Bad input of the base run is bad input of the sweep: every shard
        // must start from the same base optimum, never silently without it.
        Err(e @ (DesignError::BadCheckpoint(_) | DesignError::Scenario(_))) => Err(Failure {
            code: 2,
            msg: format!("{}: base run: {e}", dir.display()),
        }),
        // The weights are the problem file's.
        Err(e @ (DesignError::Objective(_) | DesignError::Unsimulable(_))) => Err(Failure {
            code: 2,
            msg: format!("{}: {e}", file.display()),
        }),
        Err(e) => {
            eprintln!(
                "{}: the base problem could not be designed ({e}); every point starts from its own problem",
                base.name
            );
            Ok(None)
        }
    }
}

/// Point `i`'s record: read back when its folder holds it finished, else
/// its design run (resumed from a checkpoint if one is there). The flag
/// says whether a run was done.
fn run_point(
    points: &Points,
    i: usize,
    dir: &Path,
    warm: Option<&WarmStart>,
    interrupt: &Arc<AtomicBool>,
    bar: &ProgressBar,
) -> Result<(PointRecord, bool), Failure> {
    let pdir = dir.join("points").join(format!("p{i:04}"));
    // A killed run's temporary files (the shard folder is locked: nothing
    // else writes here).
    slewgear::fsutil::remove_temporaries(&pdir).map_err(|e| Failure {
        code: 1,
        msg: e.to_string(),
    })?;
    let rec_path = pdir.join("point.json");
    let prob = points
        .problem(i)
        .map_err(|es| invalid(&format!("point {i} ({})", points.describe(i)), es))?;
    let hash = problem_hash(&prob);
    if rec_path.exists() {
        let text = slewgear::fsutil::read_input_text(&rec_path).map_err(io_at(&rec_path))?;
        match serde_json::from_str::<PointRecord>(&text) {
            Ok(r)
                if r.sweep_hash == points.sweep_hash && r.problem_hash == hash && r.index == i =>
            {
                return Ok((r, false))
            }
            _ => {
                return Err(Failure {
                    code: 2,
                    msg: format!(
                        "{}: not this sweep's point {i}; remove it or use another --out",
                        rec_path.display()
                    ),
                })
            }
        }
    }
    std::fs::create_dir_all(&pdir).map_err(io_at(&pdir))?;
    let pp = pdir.join("problem.json");
    write_atomic(&pp, &json_bytes(&prob)).map_err(io_at(&pp))?;
    let mut opts = DesignOptions::new(pdir.clone());
    opts.resume = true;
    opts.warm_start = warm.cloned();
    opts.interrupt = Some(interrupt.clone());
    let at = points.describe(i);
    let mut observer = |case: &str, r: &slewgear::opt::IterRecord| {
        bar.set_message(format!(
            "point {i} ({at}): {case} iteration {} objective {:.4e}",
            r.iteration, r.f
        ));
    };
    let rec = match run_design(&prob, &opts, &mut observer) {
        Ok(r) => {
            write_result(&r, &pdir).map_err(|e| Failure {
                code: 1,
                msg: format!("{}: {e}", pdir.display()),
            })?;
            PointRecord::of_result(points, i, &r)
        }
        Err(DesignError::Interrupted { checkpoint, .. }) => {
            return Err(Failure {
                code: 3,
                msg: format!(
                    "interrupted at point {i} ({checkpoint}); continue with the same command and --resume"
                ),
            })
        }
        Err(e @ DesignError::BadCheckpoint(_)) => {
            return Err(Failure {
                code: 2,
                msg: e.to_string(),
            })
        }
        Err(e @ DesignError::Io(_)) => {
            return Err(Failure {
                code: 1,
                msg: e.to_string(),
            })
        }
        Err(e) => PointRecord::failed(points, i, hash, e.to_string()),
    };
    let rec = PointRecord {
        started_from: Some(slewgear::sweep::start_hash(warm)),
        ..rec
    };
    write_atomic(&rec_path, &json_bytes(&rec)).map_err(io_at(&rec_path))?;
    Ok((rec, true))
}

fn merge_failure(e: MergeError) -> Failure {
    Failure {
        code: 2,
        msg: match e {
            MergeError::Refused(m) => format!("merge refused: {m}"),
            e => e.to_string(),
        },
    }
}

/// Writes the merged sweep and prints its verdict and table; exit 4 when
/// a point is not a converged, verified design.
fn write_merged(r: &SweepResult, dir: &Path) -> Result<(), Failure> {
    write_sweep(r, dir).map_err(io_at(dir))?;
    let bad: Vec<&PointRecord> = r.points.iter().filter(|p| !p.ok()).collect();
    if !bad.is_empty() {
        println!(
            "{}: NOT EVERY POINT IS A CONVERGED DESIGN — {} of {} points (sweep.md lists them)",
            r.problem,
            bad.len(),
            r.points.len()
        );
    }
    let names: Vec<&str> = r.grid.axes.iter().map(|a| a.path.as_str()).collect();
    println!(
        "  {:<28} {:>22} {:>22} {:>22}",
        names.join(", "),
        "case 3",
        "case 4",
        "case 5"
    );
    for p in &r.points {
        let cell = |id: u8| match p.case(id) {
            None => "no design".to_string(),
            Some(k) if k.counts() => format!("{:.4e}", k.objective),
            Some(k) => format!("{:.4e} (not ok)", k.objective),
        };
        let vals: Vec<String> = p.values.iter().map(|v| format!("{v}")).collect();
        println!(
            "  {:<28} {:>22} {:>22} {:>22}",
            vals.join(", "),
            cell(3),
            cell(4),
            cell(5)
        );
    }
    println!("{}: sweep written to {}", r.problem, dir.display());
    if bad.is_empty() {
        Ok(())
    } else {
        Err(Failure {
            code: 4,
            msg: format!(
                "{} point(s) did not converge or verify (every point was written)",
                bad.len()
            ),
        })
    }
}

/// `slewgear merge DIR... [--out DIR]`.
pub fn merge_cmd(dirs: &[PathBuf], out: Option<PathBuf>) -> Result<(), Failure> {
    let out = match out {
        Some(o) => o,
        None if dirs.len() == 1 => dirs[0].clone(),
        None => {
            let parent = dirs[0].parent().map(Path::to_path_buf);
            if dirs
                .iter()
                .all(|d| d.parent().map(Path::to_path_buf) == parent)
            {
                parent.unwrap_or_else(|| PathBuf::from("."))
            } else {
                return Err(option_error(
                    "--out",
                    "the shard folders have different parents: say where the merged sweep goes"
                        .into(),
                ));
            }
        }
    };
    let shards = dirs
        .iter()
        .map(|d| read_shard(d))
        .collect::<Result<Vec<_>, _>>()
        .map_err(merge_failure)?;
    let merged = merge(shards).map_err(merge_failure)?;
    std::fs::create_dir_all(&out).map_err(io_at(&out))?;
    write_merged(&merged, &out)
}
