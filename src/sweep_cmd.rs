//! `palmflow sweep FILE --runs N`: the robustness sweep of a lockstep task graph. Run `k` launches
//! the whole graph in this process with camera noise seed `k` (`sim.camera.seed`) and an initial
//! tray offset drawn uniformly in +-`--offset-m` in x and y (`sim.tray_offset_m`), each into its own
//! run folder; the sweep prints one line per run, the success rate and the completion times, and
//! writes `sweep.json` beside the runs.

use std::path::{Path, PathBuf};
use std::process::ExitCode;

use clap::Parser;
use palmflow_runtime::launch::{LaunchOptions, launch};
use palmflow_runtime::{Overrides, Registry, load_file};
use serde::Serialize;

/// Robustness sweep: N lockstep runs with seeded sensor noise and initial tray offsets.
#[derive(Parser, Debug)]
#[command(name = "palmflow sweep")]
struct SweepArgs {
    /// Graph file (lockstep, with a `sim` and a `report` operator).
    file: PathBuf,
    /// Number of runs.
    #[arg(long, default_value_t = 10)]
    runs: u64,
    /// Seed of the first run (run k uses seed first_seed + k).
    #[arg(long, default_value_t = 1)]
    first_seed: u64,
    /// Initial tray offset bound in x and y, m (uniform in +-offset).
    #[arg(long, default_value_t = 0.01)]
    offset_m: f64,
    /// Override a parameter of every run: `op.param=value` (repeatable).
    #[arg(long = "set", value_parser = Overrides::parse_set)]
    set: Vec<(String, String, String)>,
    /// Sweep folder (default `runs/sweep-<graph>-<UTC date-time>`).
    #[arg(long)]
    out: Option<PathBuf>,
}

/// One run of the sweep.
#[derive(Debug, Clone, Serialize)]
struct SweepRun {
    seed: u64,
    tray_offset_m: [f64; 3],
    success: bool,
    outcome: String,
    /// Sim time at which each target was reached, s.
    reached_s: Vec<Option<f64>>,
    sim_time_s: f64,
    wall_time_s: f64,
    run_dir: PathBuf,
}

/// The sweep's result (`sweep.json`).
#[derive(Debug, Clone, Serialize)]
struct SweepSummary {
    graph: PathBuf,
    runs: Vec<SweepRun>,
    successes: usize,
    success_rate: f64,
    /// Time the last target was reached over the successful runs, s: min / median / max.
    completion_s: Option<[f64; 3]>,
}

/// splitmix64: the offsets of a seed, the same on every machine.
fn splitmix(state: &mut u64) -> f64 {
    *state = state.wrapping_add(0x9E37_79B9_7F4A_7C15);
    let mut z = *state;
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    ((z ^ (z >> 31)) >> 11) as f64 / (1u64 << 53) as f64
}

fn offset_of(seed: u64, bound: f64) -> [f64; 3] {
    let mut s = seed ^ 0x005E_ED0F_F5E7;
    let dx = (2.0 * splitmix(&mut s) - 1.0) * bound;
    let dy = (2.0 * splitmix(&mut s) - 1.0) * bound;
    [dx, dy, 0.0]
}

fn run_one(args: &SweepArgs, reg: &Registry, seed: u64, dir: &Path) -> Result<SweepRun, String> {
    let offset = offset_of(seed, args.offset_m);
    let mut set = args.set.clone();
    set.push(("sim".into(), "tray_offset_m".into(), format!("[{}, {}, {}]", offset[0], offset[1], offset[2])));
    set.push(("sim".into(), "camera.seed".into(), seed.to_string()));
    let graph = load_file(&args.file, reg, &Overrides { place: Vec::new(), set }).map_err(|e| e.to_string())?;
    let run_dir = dir.join(format!("seed-{seed}"));
    let opts = LaunchOptions { run_dir: Some(run_dir.clone()), ..Default::default() };
    // A failed task ends the launch with an error; its summary is in the run folder all the same.
    let launched = launch(graph, reg, &opts);
    let text = std::fs::read(run_dir.join("summary.json")).map_err(|e| match &launched {
        Err(le) => format!("{le} (and no summary: {e})"),
        Ok(_) => format!("no summary in {}: {e}", run_dir.display()),
    })?;
    let summary: serde_json::Value = serde_json::from_slice(&text).map_err(|e| e.to_string())?;
    let r = &summary["operators"]["report"];
    if r.is_null() {
        return Err(format!("{}: the graph has no `report` operator (its summary is missing)", args.file.display()));
    }
    Ok(SweepRun {
        seed,
        tray_offset_m: offset,
        success: r["success"].as_bool().unwrap_or(false),
        outcome: r["outcome"].as_str().unwrap_or("?").to_string(),
        reached_s: r["reached_s"].as_array().map(|a| a.iter().map(|t| t.as_f64()).collect()).unwrap_or_default(),
        sim_time_s: r["sim_time_s"].as_f64().unwrap_or(0.0),
        wall_time_s: summary["wall_s"].as_f64().unwrap_or(0.0),
        run_dir,
    })
}

fn summarize(graph: &Path, runs: Vec<SweepRun>) -> SweepSummary {
    let successes = runs.iter().filter(|r| r.success).count();
    let mut done: Vec<f64> =
        runs.iter().filter(|r| r.success).filter_map(|r| r.reached_s.iter().rev().find_map(|t| *t)).collect();
    done.sort_by(f64::total_cmp);
    let completion_s = (!done.is_empty()).then(|| [done[0], done[done.len() / 2], done[done.len() - 1]]);
    SweepSummary {
        graph: graph.to_path_buf(),
        success_rate: if runs.is_empty() { 0.0 } else { successes as f64 / runs.len() as f64 },
        successes,
        completion_s,
        runs,
    }
}

fn sweep(args: &SweepArgs, reg: &Registry) -> Result<SweepSummary, String> {
    if !(args.offset_m.is_finite() && (0.0..=0.1).contains(&args.offset_m)) {
        return Err(format!("--offset-m {}: must be in [0, 0.1] m", args.offset_m));
    }
    let name = args.file.file_stem().map(|s| s.to_string_lossy().into_owned()).unwrap_or_else(|| "graph".into());
    let dir =
        args.out.clone().unwrap_or_else(|| palmflow_runtime::cli::default_run_dir(&format!("sweep-{name}"), None));
    std::fs::create_dir_all(&dir).map_err(|e| format!("cannot create the sweep folder {}: {e}", dir.display()))?;
    let mut runs = Vec::new();
    for seed in args.first_seed..args.first_seed + args.runs {
        let r = run_one(args, reg, seed, &dir)?;
        let reached: Vec<String> =
            r.reached_s.iter().map(|t| t.map_or("-".to_string(), |t| format!("{t:.2}"))).collect();
        println!(
            "seed {:3}  offset [{:+.4}, {:+.4}] m  {:7}  {:14}  targets at [{}] s  sim {:.2} s  wall {:.2} s",
            r.seed,
            r.tray_offset_m[0],
            r.tray_offset_m[1],
            if r.success { "success" } else { "FAILED" },
            r.outcome,
            reached.join(", "),
            r.sim_time_s,
            r.wall_time_s
        );
        runs.push(r);
    }
    let s = summarize(&args.file, runs);
    let text = serde_json::to_string_pretty(&s).map_err(|e| e.to_string())?;
    std::fs::write(dir.join("sweep.json"), text)
        .map_err(|e| format!("cannot write {}/sweep.json: {e}", dir.display()))?;
    println!(
        "success {}/{} ({:.0} %); completion (last target reached) min/median/max {}; folder {}",
        s.successes,
        s.runs.len(),
        100.0 * s.success_rate,
        s.completion_s.map_or("-".to_string(), |c| format!("{:.2} / {:.2} / {:.2} s", c[0], c[1], c[2])),
        dir.display()
    );
    Ok(s)
}

/// Handles `palmflow sweep ...`; `None` for every other command.
pub fn dispatch(args: &[String], reg: &Registry) -> Option<ExitCode> {
    if args.get(1).map(String::as_str) != Some("sweep") {
        return None;
    }
    let parsed = match SweepArgs::try_parse_from(args.iter().skip(1)) {
        Ok(a) => a,
        Err(e) => {
            let _ = e.print();
            return Some(if e.use_stderr() { ExitCode::from(2) } else { ExitCode::SUCCESS });
        }
    };
    palmflow_runtime::cli::init_logging();
    Some(match sweep(&parsed, reg) {
        Ok(_) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("palmflow sweep: {e}");
            ExitCode::FAILURE
        }
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn offsets_are_seeded_and_bounded() {
        let a: Vec<[f64; 3]> = (1..=200).map(|s| offset_of(s, 0.01)).collect();
        assert_eq!(a[0], offset_of(1, 0.01), "same seed, same offset");
        assert!(a.iter().all(|o| o[0].abs() <= 0.01 && o[1].abs() <= 0.01 && o[2] == 0.0));
        // they spread over the box (not all in one corner)
        let (min_x, max_x) = a.iter().fold((1.0f64, -1.0f64), |(lo, hi), o| (lo.min(o[0]), hi.max(o[0])));
        assert!(min_x < -0.008 && max_x > 0.008, "{min_x} {max_x}");
        let mean_y = a.iter().map(|o| o[1]).sum::<f64>() / a.len() as f64;
        assert!(mean_y.abs() < 0.0015, "{mean_y}");
    }

    #[test]
    fn summary_counts_and_completion_times() {
        let run = |seed, success, last: Option<f64>| SweepRun {
            seed,
            tray_offset_m: [0.0; 3],
            success,
            outcome: String::new(),
            reached_s: vec![Some(0.7), Some(1.5), last],
            sim_time_s: 5.0,
            wall_time_s: 2.0,
            run_dir: PathBuf::new(),
        };
        let s = summarize(
            Path::new("g.yaml"),
            vec![run(1, true, Some(5.0)), run(2, false, None), run(3, true, Some(5.4)), run(4, true, Some(4.9))],
        );
        assert_eq!(s.successes, 3);
        assert!((s.success_rate - 0.75).abs() < 1e-12);
        assert_eq!(s.completion_s, Some([4.9, 5.0, 5.4]));
    }
}
