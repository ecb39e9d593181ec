//! Runs the tray retrieval task in the closed-loop harness.
//!
//! `cargo run -p palmflow-task --example closed_loop [-- run [out.csv] | sweep [n_seeds]]`

use palmflow_task::closed_loop::{ClosedLoopConfig, robustness_sweep, run, write_csv};

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let mut cfg = ClosedLoopConfig::paper()?;
    match args.first().map(String::as_str) {
        Some("sweep") => {
            let n: u64 = args.get(1).map_or(Ok(10), |s| s.parse())?;
            let seeds: Vec<u64> = (1..=n).collect();
            let runs = robustness_sweep(&cfg, &seeds)?;
            let ok = runs.iter().filter(|r| r.summary.success()).count();
            for r in &runs {
                println!(
                    "seed {:2} offset [{:+.4}, {:+.4}]: {}",
                    r.seed, r.tray_offset_m[0], r.tray_offset_m[1], r.summary
                );
            }
            println!("success {ok}/{}", runs.len());
        }
        _ => {
            let csv = args.get(1).cloned();
            if csv.is_some() {
                cfg.record_every = 10;
            }
            let (summary, samples) = run(&cfg)?;
            println!("{summary}");
            if let Some(path) = csv {
                let mut f = std::io::BufWriter::new(std::fs::File::create(&path)?);
                write_csv(&samples, &mut f)?;
                println!("wrote {} samples to {path}", samples.len());
            }
        }
    }
    Ok(())
}
