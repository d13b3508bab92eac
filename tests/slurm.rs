//! The scheduler path of a sweep on a real single-node SLURM cluster
//! (slurmctld, slurmd and munge from Debian's packages, installed when
//! absent and started by `scripts/slurm/cluster.sh`): the array job of
//! `scripts/slurm/submit.sh` — base design, one task per shard, the merge
//! as a dependent job — gives the same bytes as the unsharded sweep. A
//! cluster that cannot be started fails the test; it is never skipped.

mod common;

use common::{slewgear, tiny_problem};
use std::path::Path;
use std::process::Command;
use std::time::Instant;

fn s(p: &Path) -> &str {
    p.to_str().unwrap()
}

#[test]
fn slurm_array_sweep_equals_the_unsharded_sweep() {
    // Removed when the guard drops, after the cluster is stopped (its state
    // lives in `cluster/`).
    let dir_guard = common::scratch("slewgear_slurm_");
    let dir = dir_guard.path();
    let prob = tiny_problem(dir);
    let state = dir.join("cluster");
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let start = Command::new(root.join("scripts/slurm/cluster.sh"))
        .arg("start")
        .env("SLEWGEAR_SLURM_DIR", &state)
        .output()
        .unwrap();
    assert!(
        start.status.success(),
        "the single-node SLURM cluster did not start: {}{}",
        String::from_utf8_lossy(&start.stdout),
        String::from_utf8_lossy(&start.stderr)
    );
    let conf = state.join("slurm.conf");
    let vary = "slew.required_time_s=5:7:3";
    let whole = dir.join("whole");
    let o = slewgear(&[
        "sweep",
        s(&prob),
        "--vary",
        vary,
        "--out",
        s(&whole),
        "--quiet",
    ]);
    assert!(
        matches!(o.status.code(), Some(0 | 4)),
        "{}",
        String::from_utf8_lossy(&o.stderr)
    );
    let out = dir.join("cluster_sweep");
    let t = Instant::now();
    let o = Command::new(root.join("scripts/slurm/submit.sh"))
        .args([s(&prob), s(&out), "3", "--vary", vary, "--wait"])
        .env("SLURM_CONF", &conf)
        .env("SLEWGEAR", env!("CARGO_BIN_EXE_slewgear"))
        .output()
        .unwrap();
    let wall = t.elapsed().as_secs_f64();
    let stop = Command::new(root.join("scripts/slurm/cluster.sh"))
        .arg("stop")
        .env("SLEWGEAR_SLURM_DIR", &state)
        .status()
        .unwrap();
    let logs = || {
        std::fs::read_dir(out.join("slurm"))
            .map(|d| {
                d.filter_map(|e| e.ok())
                    .map(|e| {
                        format!(
                            "--- {}\n{}",
                            e.path().display(),
                            std::fs::read_to_string(e.path()).unwrap_or_default()
                        )
                    })
                    .collect::<Vec<_>>()
                    .join("\n")
            })
            .unwrap_or_default()
    };
    assert!(
        matches!(o.status.code(), Some(0 | 4)),
        "submit.sh exit {:?}: {}{}\n{}",
        o.status.code(),
        String::from_utf8_lossy(&o.stdout),
        String::from_utf8_lossy(&o.stderr),
        logs()
    );
    assert!(stop.success());
    eprintln!("SLURM array sweep (3 shards, 3 points): {wall:.1} s wall");
    for k in 1..=3 {
        assert!(out.join(format!("shard-{k}-of-3/shard.json")).exists());
    }
    for f in [
        "sweep.json",
        "sweep.md",
        "objective.svg",
        "gears.svg",
        "gains.svg",
    ] {
        let (a, b) = (
            std::fs::read(whole.join(f)).unwrap(),
            std::fs::read(out.join(f)).unwrap_or_default(),
        );
        assert!(
            a == b,
            "{f}: the cluster's merge differs from the unsharded sweep\n{}",
            logs()
        );
    }
}
