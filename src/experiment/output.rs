//! `experiment.json` and `experiment.html`: the results against the paper's, and the plots.

use std::path::Path;

use palmflow_report::plots::{
    self, BLUE, BROWN, Dash, Figure, GRAY, GREEN, Mark, ORANGE, PURPLE, Panel, RED, Rule, Series,
};

use super::{ArmResult, ExperimentSummary, Section};

/// Colours of the arms in the plots.
const COLORS: [plots::RGBColor; 6] = [BLUE, RED, GREEN, PURPLE, ORANGE, BROWN];

fn cm(m: Option<f64>) -> String {
    m.map_or("-".into(), |m| format!("{:.1} cm", 100.0 * m))
}

fn range(r: Option<[f64; 3]>) -> String {
    r.map_or("-".into(), |r| format!("{:.2} / {:.2} / {:.2} s", r[0], r[1], r[2]))
}

/// The results table of a section: one row per arm.
fn arm_rows(s: &Section) -> Vec<(String, String)> {
    let mut rows = vec![("result".to_string(), s.headline.clone())];
    for a in &s.arms {
        rows.push((
            a.arm.name.clone(),
            format!(
                "ground truth {}; the task's own verdict {}; the paper: {}; completion min/median/max {} ({} without the dwells); {} retries (at most {} in a run){}",
                a.rate,
                a.task_rate,
                a.arm.paper,
                range(a.completion_s),
                range(a.completion_without_dwells_s),
                a.retries,
                a.max_retries_in_a_run,
                if a.false_successes > 0 {
                    format!("; {} declared successes the truth contradicts", a.false_successes)
                } else {
                    String::new()
                }
            ),
        ));
    }
    rows
}

/// One row per run.
fn run_rows(a: &ArmResult) -> Vec<(String, String)> {
    a.runs
        .iter()
        .map(|r| {
            let verdict = if r.success { "success".to_string() } else { format!("FAILED: {}", r.reasons.join("; ")) };
            let declared: Vec<String> = r.true_distance_at_declaration_m.iter().map(|d| cm(*d)).collect();
            (
                format!("{} seed {}", a.arm.name, r.seed),
                format!(
                    "{verdict}; task: {}; true distance at each declaration [{}]; at the end {}; completion {}; {} retries; run folder {} (report.html)",
                    r.outcome,
                    declared.join(", "),
                    cm(r.end_distance_m),
                    r.completion_s.map_or("-".into(), |c| format!("{c:.2} s")),
                    r.retries,
                    r.run_dir.display()
                ),
            )
        })
        .collect()
}

/// Per arm: each run's true distance to the final target at the end, and its completion time.
fn figure(s: &Section) -> Figure {
    let mut end = Panel {
        y_label: "true distance to the final target at the end, cm".into(),
        hrules: vec![Rule { at: 5.0, color: GRAY, dash: Dash::Dashed, text: "5 cm".into(), legend: String::new() }],
        ..Default::default()
    };
    let mut completion = Panel { y_label: "place completed, s".into(), ..Default::default() };
    for (i, a) in s.arms.iter().enumerate() {
        let color = COLORS[i % COLORS.len()];
        let pts = |f: &dyn Fn(&super::RunResult) -> Option<f64>| -> Vec<(f64, f64)> {
            a.runs.iter().filter_map(|r| f(r).map(|y| (r.seed as f64, y))).collect()
        };
        let series =
            |label: String, points| Series { label, color, dash: Dash::Solid, mark: Mark::Dots, width_px: 0, points };
        end.series.push(series(a.arm.name.clone(), pts(&|r| r.end_distance_m.map(|d| 100.0 * d))));
        completion.series.push(series(a.arm.name.clone(), pts(&|r| r.completion_s)));
    }
    Figure {
        title: format!("{:?}: every run (x: seed)", s.name),
        x_label: "seed".into(),
        panels: vec![end, completion],
        x_range: None,
        width_px: 1000,
        panel_height_px: 260,
    }
}

/// Writes `experiment.json` and `experiment.html` into `dir`.
pub fn write(dir: &Path, summary: &ExperimentSummary) -> Result<(), String> {
    let json = serde_json::to_string_pretty(summary).map_err(|e| e.to_string())?;
    let path = dir.join("experiment.json");
    std::fs::write(&path, json).map_err(|e| format!("cannot write {}: {e}", path.display()))?;
    let mut sections = vec![(
        "Experiment".to_string(),
        vec![
            ("experiment".to_string(), format!("{:?}", summary.experiment)),
            ("runs per arm".to_string(), summary.runs_per_arm.to_string()),
            ("seeds".to_string(), format!("from {}", summary.first_seed)),
            ("initial tray offset".to_string(), format!("uniform in +-{:.3} m (x, y)", summary.offset_m)),
            ("overrides".to_string(), summary.set.join(" ")),
            ("judged by".to_string(), "ground truth (true tray at each target; the place completed)".to_string()),
            ("wall time".to_string(), format!("{:.1} s", summary.wall_time_s)),
        ],
    )];
    let mut figures = Vec::new();
    for s in &summary.sections {
        sections.push((format!("{:?} against the paper", s.name), arm_rows(s)));
        sections.push((format!("{:?}: every run", s.name), s.arms.iter().flat_map(run_rows).collect()));
        match plots::render_svg(&figure(s)) {
            Ok(svg) => figures.push((format!("{:?}", s.name), svg)),
            Err(e) => eprintln!("palmflow experiment: {e}"),
        }
    }
    let title = format!("palmflow experiment {:?}", summary.experiment);
    let html = plots::report_html(&title, &sections, &figures);
    let path = dir.join("experiment.html");
    std::fs::write(&path, html).map_err(|e| format!("cannot write {}: {e}", path.display()))
}
