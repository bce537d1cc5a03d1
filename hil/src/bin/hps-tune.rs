//! `hps-tune`: search a controller family's design weights on the nonlinear
//! lockstep simulation over a training set, keep the Pareto set, check the
//! chosen design's robustness. Scales out on a batch scheduler by shards.
//!
//! ```text
//! hps-tune run PLAN --out DIR [--shard K/N] [--jobs J]
//! hps-tune merge --out DIR SHARD.json...
//! hps-tune check PLAN RESULT.json --out DIR [--candidate I] [--jobs J]
//! hps-tune design --out GAINS.toml [--options FILE] [--set NAME=VALUE]...
//!     [--from-result RESULT.json [--candidate I]] [--pressure-every N]
//! ```
//! `run` without `--shard` writes `DIR/result.json`, `DIR/candidates.csv`
//! and `DIR/pareto.svg`; with `--shard K/N` it evaluates the candidates with
//! `index % N == K` and writes `DIR/shard.json`, which `merge` joins into the
//! same three files. `check` writes `DIR/check.json`, prints a table, and
//! exits 1 if the design fails. The progress is a bar on a terminal, a line
//! every 10 % otherwise; wall-clock times go to stderr only, never into
//! the files. See docs/tuning.md.
use anyhow::{Context, Result};
use clap::{Parser, Subcommand};
use hps_hil::tune::check;
use hps_hil::tune::eval::{self, Shard};
use hps_hil::tune::plan::Plan;
use hps_hil::tune::result::{self, ShardFile, TuneResult};
use std::io::IsTerminal;
use std::path::{Path, PathBuf};
use std::sync::Mutex;
use std::time::Instant;

#[derive(Parser, Debug)]
#[command(about = "Search controller weights on the lockstep simulation; keep the Pareto set")]
struct Args {
    #[command(subcommand)]
    cmd: Cmd,
}

#[path = "hps-tune/design.rs"]
mod design;

#[derive(Subcommand, Debug)]
enum Cmd {
    /// Write the LQG gains file hpsd's strategy = "lqg" loads.
    Design(Box<design::DesignArgs>),
    /// Evaluate the plan (or one shard of it).
    Run {
        /// Plan file (TOML), e.g. config/tune/skyhook.toml.
        plan: PathBuf,
        /// Output directory.
        #[arg(long)]
        out: PathBuf,
        /// Evaluate only slice K of N (candidates with index % N == K);
        /// writes DIR/shard.json for `hps-tune merge`.
        #[arg(long, value_name = "K/N")]
        shard: Option<String>,
        /// Worker threads (default: the CPUs this process may use).
        #[arg(long)]
        jobs: Option<usize>,
    },
    /// Join shard files into the plan's result.
    Merge {
        /// Output directory.
        #[arg(long)]
        out: PathBuf,
        /// The shard files (DIR/shard.json of each `run --shard`).
        #[arg(required = true)]
        files: Vec<PathBuf>,
    },
    /// Robustness check of the chosen (or a given) candidate.
    Check {
        /// The plan file the result is of.
        plan: PathBuf,
        /// The result file (DIR/result.json of `run` or `merge`).
        result: PathBuf,
        /// Output directory.
        #[arg(long)]
        out: PathBuf,
        /// Check this candidate instead of the chosen one.
        #[arg(long)]
        candidate: Option<usize>,
        /// Worker threads (default: the CPUs this process may use).
        #[arg(long)]
        jobs: Option<usize>,
    },
}

fn main() -> std::process::ExitCode {
    hps_hil::cli::exit_code("hps-tune", run())
}

fn run() -> Result<()> {
    match Args::parse().cmd {
        Cmd::Design(a) => design::run(&a),
        Cmd::Run {
            plan,
            out,
            shard,
            jobs,
        } => {
            let shard_given = shard.is_some();
            let shard: Shard = match &shard {
                Some(s) => s.parse()?,
                None => Shard::WHOLE,
            };
            let plan = Plan::load(&plan)?;
            let threads = hps_hil::cli::pool(jobs)?;
            // Before the runs: a bad --out is found before the work, not after.
            std::fs::create_dir_all(&out).with_context(|| format!("creating {}", out.display()))?;
            let t0 = Instant::now();
            let progress = Progress::new();
            let evaluation =
                threads.install(|| eval::evaluate(&plan, shard, &|d, t| progress.tick(d, t)))?;
            progress.finish();
            let n = evaluation.candidates.len();
            let shard_file = ShardFile::new(&plan, shard, evaluation);
            eprintln!(
                "hps-tune: plan `{}` (hash {}), shard {shard}: {n} candidate(s) x {} case(s) ({} road run(s) per car) + {} passive run(s) in {:.2} s on {} thread(s)",
                plan.name,
                plan.hash,
                plan.cases.len(),
                plan.runs_per_car(),
                plan.runs_per_car(),
                t0.elapsed().as_secs_f64(),
                threads.current_num_threads()
            );
            if shard_given {
                let path = result::write_shard(&out, &shard_file)?;
                println!("wrote {}", path.display());
                Ok(())
            } else {
                let r = result::merge(&[(PathBuf::from("(this run)"), shard_file)])?;
                finish(&out, &r)
            }
        }
        Cmd::Merge { out, files } => {
            let shards = files
                .iter()
                .map(|f| Ok((f.clone(), result::read_shard(f)?)))
                .collect::<Result<Vec<(PathBuf, ShardFile)>>>()?;
            let r = result::merge(&shards)?;
            finish(&out, &r)
        }
        Cmd::Check {
            plan,
            result: result_path,
            out,
            candidate,
            jobs,
        } => {
            let plan = Plan::load(&plan)?;
            let r = result::read_result(&result_path)?;
            let threads = hps_hil::cli::pool(jobs)?;
            let t0 = Instant::now();
            let report = threads.install(|| check::check(&plan, &r, candidate))?;
            eprintln!(
                "hps-tune: check of candidate {} in {:.2} s",
                report.candidate,
                t0.elapsed().as_secs_f64()
            );
            std::fs::create_dir_all(&out).with_context(|| format!("creating {}", out.display()))?;
            let path = out.join("check.json");
            std::fs::write(&path, result::to_json(&report))
                .with_context(|| format!("writing {}", path.display()))?;
            print!("{}", check::table(&report));
            println!("wrote {}", path.display());
            if report.pass {
                Ok(())
            } else {
                anyhow::bail!(
                    "candidate {} fails the robustness check (see {})",
                    report.candidate,
                    path.display()
                )
            }
        }
    }
}

/// Write the result's files and print the Pareto set and the chosen one.
fn finish(out: &Path, r: &TuneResult) -> Result<()> {
    let files = result::write_result(out, r)?;
    println!(
        "plan `{}`: {} candidates, {} feasible, Pareto set of {}",
        r.plan.name,
        r.candidates.len(),
        r.candidates.iter().filter(|c| c.aggregate.feasible).count(),
        r.pareto.len()
    );
    println!(
        "{:>6} {:>9} {:>9}  weights",
        "index", "Wk ratio", "DTL ratio"
    );
    for &i in &r.pareto {
        let c = &r.candidates[i];
        println!(
            "{:>6} {:>9.4} {:>9.4}  {}{}",
            i,
            c.aggregate.wk_ratio,
            c.aggregate.dtl_ratio,
            hps_hil::tune::family::describe(&c.weights),
            if r.chosen == Some(i) {
                "  <- chosen"
            } else {
                ""
            }
        );
    }
    if r.chosen.is_none() {
        println!("no candidate chosen: {}: none qualifies", r.rule);
    }
    for f in files {
        println!("wrote {}", f.display());
    }
    Ok(())
}

/// Progress on stderr: a bar on a terminal, a line every 10 % otherwise.
struct Progress {
    bar: Option<indicatif::ProgressBar>,
    plain: Mutex<(usize, Instant)>,
}

impl Progress {
    fn new() -> Progress {
        let bar = std::io::stderr().is_terminal().then(|| {
            let b = indicatif::ProgressBar::new(0);
            b.set_style(
                indicatif::ProgressStyle::with_template(
                    "{elapsed_precise} [{bar:40}] {pos}/{len} runs, eta {eta}",
                )
                .expect("a valid template")
                .progress_chars("=> "),
            );
            b
        });
        Progress {
            bar,
            plain: Mutex::new((0, Instant::now())),
        }
    }

    fn tick(&self, done: usize, total: usize) {
        if let Some(b) = &self.bar {
            b.set_length(total as u64);
            b.inc(1);
            return;
        }
        let mut g = self.plain.lock().unwrap_or_else(|e| e.into_inner());
        let decile = done * 10 / total.max(1);
        if decile > g.0 {
            g.0 = decile;
            eprintln!(
                "hps-tune: {done}/{total} runs ({} %), {:.1} s",
                done * 100 / total.max(1),
                g.1.elapsed().as_secs_f64()
            );
        }
    }

    fn finish(&self) {
        if let Some(b) = &self.bar {
            b.finish_and_clear();
        }
    }
}
