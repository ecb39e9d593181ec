//! The tray retrieval task in the closed-loop harness, from the command line.
//!
//! ```text
//! cargo run -p palmflow-task --example closed_loop -- run [out.csv]   # one run (+ time series)
//! cargo run -p palmflow-task --example closed_loop -- sweep [n] [s0]  # robustness sweep, seeds s0..s0+n (s0 = 1)
//! cargo run -p palmflow-task --example closed_loop -- plan t1 t2 ...  # print C3's plan at times t_i
//! cargo run -p palmflow-task --example closed_loop -- batch < lines   # one run per line of KEY=VALUE
//! ```
//! Experiment knobs (`KEY=VALUE` as environment variables, or per line in `batch`) are listed in
//! `support/overrides.rs`, e.g. `KPXY=200 C3_MIQP=1 SEED=3`.

#[path = "support/overrides.rs"]
mod overrides;

use std::io::BufRead;

use palmflow_task::closed_loop::{ClosedLoop, ClosedLoopConfig, robustness_sweep, run, write_csv};

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let mut cfg = ClosedLoopConfig::paper()?;
    overrides::apply(&mut cfg);
    match args.first().map(String::as_str) {
        Some("sweep") => {
            let n: u64 = args.get(1).map_or(Ok(10), |s| s.parse())?;
            let first: u64 = args.get(2).map_or(Ok(1), |s| s.parse())?;
            let seeds: Vec<u64> = (first..first + n).collect();
            let runs = robustness_sweep(&cfg, &seeds)?;
            for r in &runs {
                println!(
                    "seed {:2} offset [{:+.4}, {:+.4}]: {}",
                    r.seed, r.tray_offset_m[0], r.tray_offset_m[1], r.summary
                );
            }
            let ok = runs.iter().filter(|r| r.summary.success()).count();
            println!("success {ok}/{}", runs.len());
        }
        Some("plan") => {
            let mut cl = ClosedLoop::new(&cfg)?;
            for t in args[1..].iter().map(|s| s.parse::<f64>()) {
                let t = t?;
                while cl.time_s() < t {
                    cl.tick();
                }
                print_plan(&cl);
            }
        }
        Some("batch") => {
            for line in std::io::stdin().lock().lines() {
                let line = line?;
                if line.trim().is_empty() {
                    continue;
                }
                let kv: Vec<(String, String)> = line
                    .split_whitespace()
                    .filter_map(|t| t.split_once('=').map(|(a, b)| (a.to_string(), b.to_string())))
                    .collect();
                let mut c = cfg.clone();
                overrides::apply_with(&mut c, &|k: &str| kv.iter().find(|(a, _)| a == k).map(|(_, b)| b.clone()));
                let (s, _) = run(&c)?;
                println!("{} | {line}", s);
            }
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

fn print_plan(cl: &ClosedLoop) {
    let p = cl.c3().plan();
    println!("t = {:.3} s: {:?}, knot 0 at {:.3} s", cl.time_s(), p.status, p.t0_s);
    for k in 0..p.x.ncols() {
        let c = p.x.column(k);
        print!(
            "  k{k}: ee [{:.4} {:.4} {:.4}] tray [{:.4} {:.4} {:.4}] v_ee [{:.3} {:.3} {:.3}] v_tray [{:.3} {:.3} {:.3}]",
            c[0], c[1], c[2], c[7], c[8], c[9], c[10], c[11], c[12], c[16], c[17], c[18]
        );
        if k < p.u.ncols() {
            print!(" u [{:.2} {:.2} {:.2}] normal forces", p.u[(0, k)], p.u[(1, k)], p.u[(2, k)]);
            for c in 0..p.lambda.nrows() / 4 {
                print!(" {:.2}", p.normal_force(c, k));
            }
        }
        println!();
    }
}
