//! `palmflow experiment NAME`: the paper's Section VII experiments through the real graph.
//!
//! Every run is a lockstep launch of a graph file with `--set` overrides, judged by ground truth
//! (the `report` operator's verdict: each target truly reached, the place completed). Run `k` of
//! an arm uses camera noise seed `k` and an initial tray offset drawn uniformly in
//! +-`--offset-m` (x, y), so runs differ as trials on hardware do. Each run gets a folder under
//! `--out`; the experiment writes `experiment.json` (per run: seed, outcomes, true distances,
//! completion times, retries; per arm: the success rate with its 95 % Wilson interval) and
//! `experiment.html` (a table against the paper's numbers, and the plots).
//!
//! | name | what | the paper |
//! |---|---|---|
//! | `sweep` | seeded camera noise and initial tray offsets | (80 % with the full controller) |
//! | `ablation` | with and without the OSC's EE force objective | 80 % vs 30 %, 10 trials each |
//! | `reliability` | cycles T1, T2, T3, T1, ... without reset, until the first failure | 6 cycles |
//! | `payloads` | mug, sugar box (unmodelled); two stacked trays unmodelled and modelled in C3 | succeed; succeed; fail; succeed |
//! | `perturbation` | a push along y during the lift and during the place, impulse swept up until failure | recovers from modest pushes |
//! | `wall` | the rotation task of Fig. 11: tray at +45 and -45 deg about z, one target | succeeds both ways |
//! | `paper` | all of the above on `graphs/paper.yaml` (the paper's configuration) and `graphs/wall.yaml` | |

mod output;
mod runner;
mod stats;

use std::path::{Path, PathBuf};
use std::process::ExitCode;

use clap::ValueEnum;
use serde::Serialize;

use runner::{RunResult, RunSpec};
use stats::Rate;

/// The experiments.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Name {
    Sweep,
    Ablation,
    Reliability,
    Payloads,
    Perturbation,
    Wall,
    Paper,
}

/// The arguments of `palmflow experiment`.
#[derive(clap::Args, Debug, Clone)]
pub struct ExperimentArgs {
    /// Which experiment.
    pub name: Name,
    /// Graph file of the tray task (default `graph.yaml`; `graphs/paper.yaml` for `paper`). The
    /// wall experiment always runs `graphs/wall.yaml` (or `--wall-graph`).
    #[arg(long)]
    pub graph: Option<PathBuf>,
    /// Graph file of the wall rotation task.
    #[arg(long, default_value = "graphs/wall.yaml")]
    pub wall_graph: PathBuf,
    /// The payloads of the payload experiment (`mug`, `sugar_box`).
    #[arg(long, default_value = "models/payloads.yaml")]
    pub payloads: PathBuf,
    /// Runs per arm (the paper: 10 trials per ablation arm).
    #[arg(long, default_value_t = 10)]
    pub runs: u64,
    /// Seed of the first run (run k uses seed first_seed + k).
    #[arg(long, default_value_t = 1)]
    pub first_seed: u64,
    /// Initial tray offset bound in x and y, m (uniform in +-offset; 0 for none).
    #[arg(long, default_value_t = 0.01)]
    pub offset_m: f64,
    /// Task cycles of the reliability experiment.
    #[arg(long, default_value_t = 20)]
    pub cycles: u32,
    /// Impulse levels of the perturbation experiment tried at most (from the smallest).
    #[arg(long)]
    pub levels: Option<usize>,
    /// Settle time after the task's success before the place is judged, s (task.settle_s).
    #[arg(long)]
    pub settle_s: Option<f64>,
    /// Runs launched at once (default: the core count).
    #[arg(long)]
    pub jobs: Option<usize>,
    /// Override a parameter of every run: `op.param=value` (repeatable).
    #[arg(long = "set")]
    pub set: Vec<String>,
    /// Experiment folder (default `runs/experiment-<name>-<UTC date-time>`).
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Keep each run's summary and report but not its recording: a run records about 8 MB per
    /// simulated second (the reliability experiment's 5 runs of 20 cycles some 4.5 GB).
    #[arg(long)]
    pub no_recordings: bool,
}

/// One arm: a configuration run `runs` times.
#[derive(Debug, Clone, Serialize)]
pub struct Arm {
    pub name: String,
    pub graph: PathBuf,
    /// Overrides of this arm (beyond the seeded ones).
    pub set: Vec<String>,
    /// What the paper reports for it.
    pub paper: String,
}

/// An arm's results.
#[derive(Debug, Clone, Serialize)]
pub struct ArmResult {
    #[serde(flatten)]
    pub arm: Arm,
    /// By ground truth.
    pub rate: Rate,
    /// The task's own verdict, for comparison.
    pub task_rate: Rate,
    /// Start to the place completed over the successful runs, s: min / median / max.
    pub completion_s: Option<[f64; 3]>,
    /// The same without the dwells, s.
    pub completion_without_dwells_s: Option<[f64; 3]>,
    /// Retries of the palm gate over all runs, and the most in one run.
    pub retries: u64,
    pub max_retries_in_a_run: u64,
    /// Cycles truly completed per run (reliability).
    pub cycles_truly_completed: Vec<u64>,
    /// Runs where the task declared success but the truth did not agree.
    pub false_successes: usize,
    pub runs: Vec<RunResult>,
}

/// A part of the experiment (`paper` has one per experiment).
#[derive(Debug, Clone, Serialize)]
pub struct Section {
    pub name: Name,
    pub arms: Vec<ArmResult>,
    /// The result in one sentence, against the paper.
    pub headline: String,
}

/// `experiment.json`.
#[derive(Debug, Clone, Serialize)]
pub struct ExperimentSummary {
    pub experiment: Name,
    pub runs_per_arm: u64,
    pub first_seed: u64,
    pub offset_m: f64,
    pub set: Vec<String>,
    pub sections: Vec<Section>,
    pub wall_time_s: f64,
}

/// splitmix64: the offsets of a seed, the same on every machine.
fn splitmix(state: &mut u64) -> f64 {
    *state = state.wrapping_add(0x9E37_79B9_7F4A_7C15);
    let mut z = *state;
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    ((z ^ (z >> 31)) >> 11) as f64 / (1u64 << 53) as f64
}

/// Two numbers uniform in [-1, 1] for `seed` and `stream` (independent streams per use).
fn uniform2(seed: u64, stream: u64) -> [f64; 2] {
    let mut s = seed ^ stream;
    [2.0 * splitmix(&mut s) - 1.0, 2.0 * splitmix(&mut s) - 1.0]
}

/// The initial tray offset of a seed, m.
fn offset_of(seed: u64, bound: f64) -> [f64; 3] {
    let [dx, dy] = uniform2(seed, 0x005E_ED0F_F5E7);
    [dx * bound, dy * bound, 0.0]
}

/// A YAML file as data (a graph: to find operator names by kind and read their parameters).
fn read_yaml(path: &Path) -> Result<serde_json::Value, String> {
    let text = std::fs::read_to_string(path).map_err(|e| format!("cannot read {}: {e}", path.display()))?;
    serde_saphyr::from_str(&text).map_err(|e| format!("{}: {e}", path.display()))
}

/// Name of the graph's operator of `kind`.
fn operator_of(graph: &serde_json::Value, kind: &str, file: &Path) -> Result<String, String> {
    let ops = graph["operators"].as_object().ok_or_else(|| format!("{}: no `operators`", file.display()))?;
    ops.iter()
        .find(|(_, op)| op["kind"] == kind)
        .map(|(name, _)| name.clone())
        .ok_or_else(|| format!("{}: the experiment needs an operator of kind `{kind}`", file.display()))
}

/// The overrides that switch off the OSC's EE force objective (the base controller and every
/// step of its gain schedule).
fn force_off(graph_file: &Path) -> Result<Vec<String>, String> {
    let g = read_yaml(graph_file)?;
    let osc = operator_of(&g, "osc", graph_file)?;
    let mut set = vec![format!("{osc}.controller.force.enabled=false")];
    if let Some(steps) = g["operators"][&osc]["params"]["schedule"].as_array().filter(|s| !s.is_empty()) {
        let steps: Vec<serde_json::Value> = steps
            .iter()
            .map(|s| {
                let mut s = s.clone();
                s["controller"]["force"]["enabled"] = false.into();
                s
            })
            .collect();
        set.push(format!("{osc}.schedule={}", serde_json::Value::from(steps)));
    }
    Ok(set)
}

/// A payload of `file` (`models/payloads.yaml`) placed at a seeded spot within `radius_m` of the tray's
/// centre (the paper: "at an arbitrary position", clear of the AprilTags), as YAML for `--set`.
fn payload_at(file: &Path, name: &str, seed: u64, radius_m: f64) -> Result<String, String> {
    let all = read_yaml(file)?;
    let found = match &all {
        serde_json::Value::Array(list) => list.iter().find(|p| p["name"] == name).cloned(),
        serde_json::Value::Object(map) => map
            .get(name)
            .cloned()
            .or_else(|| map.values().filter_map(|v| v.as_array()).flatten().find(|p| p["name"] == name).cloned()),
        _ => None,
    };
    let mut p = found.ok_or_else(|| format!("{}: no payload named `{name}`", file.display()))?;
    if p.get("name").is_none() {
        p["name"] = name.into();
    }
    // Uniform in the disk (rejection from the square, at most a few draws).
    let mut stream = 0x9A11_0AD5u64;
    let [u, v] = loop {
        let d = uniform2(seed, stream);
        if d[0] * d[0] + d[1] * d[1] <= 1.0 {
            break d;
        }
        stream += 1;
    };
    let pos =
        p["position"].as_array().cloned().ok_or_else(|| format!("{}: `{name}` has no position", file.display()))?;
    let x = pos.first().and_then(|v| v.as_f64()).unwrap_or(0.0) + u * radius_m;
    let y = pos.get(1).and_then(|v| v.as_f64()).unwrap_or(0.0) + v * radius_m;
    p["position"] = serde_json::json!([x, y, pos.get(2).and_then(|v| v.as_f64()).unwrap_or(0.0)]);
    Ok(serde_json::Value::from(vec![p]).to_string())
}

/// Impulse levels of the perturbation experiment, N s (a 0.2 s push of 1 to 16 N along y).
const IMPULSES_NS: [f64; 8] = [0.2, 0.4, 0.6, 0.8, 1.2, 1.6, 2.4, 3.2];
/// Duration of each push, s.
const PUSH_S: f64 = 0.2;

/// The arms of an experiment on the tray graph `graph` (perturbation and wall are planned apart).
fn arms(name: Name, graph: &Path, args: &ExperimentArgs) -> Result<Vec<Arm>, String> {
    let arm = |name: &str, set: Vec<String>, paper: &str| Arm {
        name: name.into(),
        graph: graph.to_path_buf(),
        set,
        paper: paper.into(),
    };
    let g = read_yaml(graph)?;
    Ok(match name {
        Name::Sweep => vec![arm("sweep", vec![], "no counterpart (hardware: 80 % with the full controller)")],
        Name::Ablation => vec![
            arm("EE force objective on", vec![], "80 % (8/10)"),
            arm("EE force objective off", force_off(graph)?, "30 % (3/10)"),
        ],
        Name::Reliability => {
            let task = operator_of(&g, "task", graph)?;
            vec![arm(
                &format!("{} cycles without reset", args.cycles),
                vec![format!("{task}.cycles={}", args.cycles)],
                "6 full cycles, then the tray missed the third target",
            )]
        }
        Name::Payloads => {
            let (sim, c3) = (operator_of(&g, "sim", graph)?, operator_of(&g, "c3", graph)?);
            // The stacked scene sits beside the graph's own scene.
            let scene = g["operators"][&sim]["params"]["scene"].as_str().unwrap_or("models/scenes/tray_supports.yaml");
            let stacked = Path::new(scene).with_file_name("tray_stacked.yaml");
            let stacked = stacked.to_string_lossy();
            vec![
                arm("mug 0.319 kg (unmodelled)", vec![format!("{sim}.payloads=@mug")], "succeeds, no parameter change"),
                arm(
                    "sugar box 0.515 kg (unmodelled)",
                    vec![format!("{sim}.payloads=@sugar_box")],
                    "succeeds, no parameter change",
                ),
                arm("two stacked trays, unmodelled", vec![format!("{sim}.scene={stacked}")], "fails"),
                arm(
                    "two stacked trays, modelled in C3",
                    vec![format!("{sim}.scene={stacked}"), format!("{c3}.object_scene={stacked}")],
                    "succeeds",
                ),
            ]
        }
        Name::Perturbation | Name::Wall | Name::Paper => unreachable!("planned apart"),
    })
}

/// The specs of an arm's runs: the seeded variations plus the arm's and the command line's
/// overrides.
fn specs(arm: &Arm, args: &ExperimentArgs, dir: &Path, seeded_offsets: bool) -> Result<Vec<RunSpec>, String> {
    let g = read_yaml(&arm.graph)?;
    let sim = operator_of(&g, "sim", &arm.graph)?;
    let task = operator_of(&g, "task", &arm.graph)?;
    let slug: String = arm.name.chars().map(|c| if c.is_ascii_alphanumeric() || c == '-' { c } else { '_' }).collect();
    (args.first_seed..args.first_seed + args.runs)
        .map(|seed| {
            let mut set = vec![format!("{sim}.camera.seed={seed}")];
            if seeded_offsets && args.offset_m > 0.0 {
                let o = offset_of(seed, args.offset_m);
                set.push(format!("{sim}.tray_offset_m=[{}, {}, {}]", o[0], o[1], o[2]));
            }
            if let Some(s) = args.settle_s {
                set.push(format!("{task}.settle_s={s}"));
            }
            for s in &arm.set {
                // `payloads=@name`: the named payload at this seed's spot.
                match s.split_once("=@") {
                    Some((lhs, name)) => set.push(format!("{lhs}={}", payload_at(&args.payloads, name, seed, 0.08)?)),
                    None => set.push(s.clone()),
                }
            }
            set.extend(args.set.iter().cloned());
            Ok(RunSpec {
                arm: arm.name.clone(),
                graph: arm.graph.clone(),
                seed,
                set,
                dir: dir.join(&slug).join(format!("seed-{seed}")),
                record: !args.no_recordings,
            })
        })
        .collect()
}

fn summarize_arm(arm: Arm, runs: Vec<RunResult>) -> ArmResult {
    let ok: Vec<&RunResult> = runs.iter().filter(|r| r.success).collect();
    let completion: Vec<f64> = ok.iter().filter_map(|r| r.completion_s).collect();
    let without: Vec<f64> = ok.iter().filter_map(|r| r.completion_without_dwells_s).collect();
    ArmResult {
        rate: Rate::new(ok.len(), runs.len()),
        task_rate: Rate::new(runs.iter().filter(|r| r.task_success).count(), runs.len()),
        completion_s: stats::min_median_max(&completion),
        completion_without_dwells_s: stats::min_median_max(&without),
        retries: runs.iter().map(|r| r.retries).sum(),
        max_retries_in_a_run: runs.iter().map(|r| r.retries).max().unwrap_or(0),
        cycles_truly_completed: runs.iter().map(|r| r.cycles_truly_completed).collect(),
        false_successes: runs.iter().filter(|r| r.task_success && !r.success).count(),
        arm,
        runs,
    }
}

fn jobs(args: &ExperimentArgs) -> usize {
    args.jobs.unwrap_or_else(|| std::thread::available_parallelism().map_or(2, |n| n.get()))
}

/// Runs arms whose runs are independent, all at once.
fn run_arms(name: Name, arms: Vec<Arm>, args: &ExperimentArgs, dir: &Path, offsets: bool) -> Result<Section, String> {
    let mut all = Vec::new();
    for a in &arms {
        all.extend(specs(a, args, dir, offsets)?);
    }
    let label = format!("{name:?}").to_lowercase();
    let results = runner::run_all(&label, &all, jobs(args))?;
    let arms: Vec<ArmResult> = arms
        .into_iter()
        .map(|a| {
            let runs = results.iter().filter(|r| r.arm == a.name).cloned().collect();
            summarize_arm(a, runs)
        })
        .collect();
    let headline = match name {
        Name::Reliability => {
            let c = &arms[0].cycles_truly_completed;
            let med = stats::min_median_max(&c.iter().map(|&x| x as f64).collect::<Vec<_>>());
            format!(
                "cycles truly completed before the first failure: {} (median {}; the paper: 6)",
                c.iter().map(u64::to_string).collect::<Vec<_>>().join(", "),
                med.map_or("-".into(), |m| format!("{:.0}", m[1]))
            )
        }
        _ => arms
            .iter()
            .map(|a| format!("{}: {} (the paper: {})", a.arm.name, a.rate, a.arm.paper))
            .collect::<Vec<_>>()
            .join("; "),
    };
    Ok(Section { name, arms, headline })
}

/// The perturbation experiment: for the lift and for the place, impulses from the smallest
/// up, `runs` seeds each, until a level where some seed ends worse by ground truth (fewer
/// targets truly reached, or the place lost) than the same seed without a push. The unpushed
/// runs are an arm of their own, so a push is judged against what the controller does without
/// it, also while the unpushed task does not yet succeed.
fn perturbation(graph: &Path, args: &ExperimentArgs, dir: &Path) -> Result<Section, String> {
    let g = read_yaml(graph)?;
    let sim = operator_of(&g, "sim", graph)?;
    let levels = args.levels.unwrap_or(IMPULSES_NS.len()).clamp(1, IMPULSES_NS.len());
    let paper = "recovers from modest manual pushes (not quantified)";
    let baseline = Arm { name: "no push".into(), graph: graph.to_path_buf(), set: vec![], paper: paper.into() };
    let base = run_arms(Name::Perturbation, vec![baseline], args, dir, true)?.arms.remove(0);
    let score_of = |seed: u64| base.runs.iter().find(|r| r.seed == seed).map(RunResult::truth_score);
    let mut arms = Vec::new();
    let mut lines = Vec::new();
    // During the lift: 0.2 s after the 0.5 s idle at T1; during the place: 0.3 s after the 3 s
    // hold at T2 (the tray is sliding back onto the supports).
    for (phase, after_target, delay_s) in [("lift", 1, 0.5 + 0.2), ("place", 2, 3.0 + 0.3)] {
        let mut recovered = None;
        for &impulse in &IMPULSES_NS[..levels] {
            let force = impulse / PUSH_S;
            let arm = Arm {
                name: format!("push +y during the {phase}, {impulse:.1} N s"),
                graph: graph.to_path_buf(),
                set: vec![format!(
                    "{sim}.pushes=[{{after_target: {after_target}, delay_s: {delay_s}, force_n: [0.0, {force}, 0.0], duration_s: {PUSH_S}}}]"
                )],
                paper: paper.into(),
            };
            let a = run_arms(Name::Perturbation, vec![arm], args, dir, true)?.arms.remove(0);
            let no_worse = a.runs.iter().all(|r| score_of(r.seed).is_none_or(|b| r.truth_score() >= b));
            arms.push(a);
            if !no_worse {
                break;
            }
            recovered = Some(impulse);
        }
        lines.push(format!(
            "during the {phase}: largest impulse after which every seed ended as well as without the push (ground truth) {}",
            recovered.map_or("none (the smallest already did worse)".to_string(), |i| format!("{i:.1} N s"))
        ));
    }
    lines.push(format!("without a push: {}", base.rate));
    arms.insert(0, base);
    Ok(Section { name: Name::Perturbation, arms, headline: lines.join("; ") })
}

/// The wall rotation: the tray turned +45 and -45 degrees about z, one target.
fn wall(args: &ExperimentArgs, dir: &Path) -> Result<Section, String> {
    let graph = &args.wall_graph;
    let g = read_yaml(graph)?;
    let sim = operator_of(&g, "sim", graph)?;
    // The paper's initial quaternion [0.925, 0, 0, 0.38] is 44.67 degrees about z; the -45
    // degree case mirrors it. The scene's own orientation is replaced.
    let arm = |deg: f64| Arm {
        name: format!("tray at {:+.0} deg", deg.round()),
        graph: graph.clone(),
        set: vec![format!("{sim}.tray_orientation_wxyz=[1.0, 0.0, 0.0, 0.0]"), format!("{sim}.tray_yaw_deg={deg}")],
        paper: "succeeds".into(),
    };
    // The wall task starts balanced on the palm: no offset on the supports to vary.
    run_arms(Name::Wall, vec![arm(44.67), arm(-44.67)], args, dir, false)
}

fn section(name: Name, graph: &Path, args: &ExperimentArgs, dir: &Path) -> Result<Section, String> {
    match name {
        Name::Perturbation => perturbation(graph, args, dir),
        Name::Wall => wall(args, dir),
        Name::Paper => unreachable!("paper is a list of sections"),
        _ => run_arms(name, arms(name, graph, args)?, args, dir, true),
    }
}

pub fn experiment(args: &ExperimentArgs) -> Result<ExperimentSummary, String> {
    if !(args.offset_m.is_finite() && (0.0..=0.1).contains(&args.offset_m)) {
        return Err(format!("--offset-m {}: must be in [0, 0.1] m", args.offset_m));
    }
    if args.runs == 0 {
        return Err("--runs 0: give at least one run".into());
    }
    let started = std::time::Instant::now();
    let default_graph = if args.name == Name::Paper { "graphs/paper.yaml" } else { "graph.yaml" };
    let graph = args.graph.clone().unwrap_or_else(|| PathBuf::from(default_graph));
    let label = format!("experiment-{:?}", args.name).to_lowercase();
    let dir = args.out.clone().unwrap_or_else(|| palmflow_cli::default_run_dir(&label, None));
    std::fs::create_dir_all(&dir).map_err(|e| format!("cannot create the experiment folder {}: {e}", dir.display()))?;
    let names = match args.name {
        Name::Paper => {
            vec![Name::Sweep, Name::Ablation, Name::Reliability, Name::Payloads, Name::Perturbation, Name::Wall]
        }
        n => vec![n],
    };
    let mut sections = Vec::new();
    for n in names {
        let sub = if args.name == Name::Paper { dir.join(format!("{n:?}").to_lowercase()) } else { dir.clone() };
        let s = section(n, &graph, args, &sub)?;
        println!("{:?}: {}", n, s.headline);
        sections.push(s);
    }
    let summary = ExperimentSummary {
        experiment: args.name,
        runs_per_arm: args.runs,
        first_seed: args.first_seed,
        offset_m: args.offset_m,
        set: args.set.clone(),
        sections,
        wall_time_s: started.elapsed().as_secs_f64(),
    };
    output::write(&dir, &summary)?;
    println!("experiment folder {} (experiment.json, experiment.html)", dir.display());
    Ok(summary)
}

/// Runs `palmflow experiment ...`.
pub fn run(parsed: ExperimentArgs) -> ExitCode {
    palmflow_cli::init_logging();
    match experiment(&parsed) {
        Ok(_) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("palmflow experiment: {e}");
            ExitCode::FAILURE
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn offsets_are_seeded_and_bounded() {
        let a: Vec<[f64; 3]> = (1..=200).map(|s| offset_of(s, 0.01)).collect();
        assert_eq!(a[0], offset_of(1, 0.01), "same seed, same offset");
        assert!(a.iter().all(|o| o[0].abs() <= 0.01 && o[1].abs() <= 0.01 && o[2] == 0.0));
        let (min_x, max_x) = a.iter().fold((1.0f64, -1.0f64), |(lo, hi), o| (lo.min(o[0]), hi.max(o[0])));
        assert!(min_x < -0.008 && max_x > 0.008, "{min_x} {max_x}");
        let mean_y = a.iter().map(|o| o[1]).sum::<f64>() / a.len() as f64;
        assert!(mean_y.abs() < 0.0015, "{mean_y}");
    }

    #[test]
    fn the_ablation_switches_off_the_force_objective_in_every_controller() {
        let set = force_off(Path::new("graph.yaml")).unwrap();
        assert_eq!(set[0], "osc.controller.force.enabled=false");
        // graph.yaml has a gain schedule: its controller loses the force objective too.
        assert!(set[1].starts_with("osc.schedule=[") && set[1].contains(r#""force":{"enabled":false}"#), "{set:?}");
    }
}
