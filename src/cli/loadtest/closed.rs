//! The closed loop (`--concurrency N,..`): each of N workers holds one keep-alive HTTP/1.1
//! connection and sends its next request as soon as the previous answer has arrived, so at
//! most N requests are ever in flight. Latency runs from a request's start to its answer.

use super::report::{HttpTally, Sample};
use super::{LoadtestArgs, Plan, render};
use serde::Serialize;
use std::fmt::Write;
use std::sync::Arc;
use std::sync::atomic::{AtomicU64, Ordering};
use std::time::{Duration, Instant};

/// Largest concurrency accepted (one connection per worker).
const MAX_CONCURRENCY: usize = 1024;

/// What one concurrency level measured.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct LevelReport {
    /// Workers (connections, requests in flight at most).
    pub concurrency: usize,
    /// The answers.
    #[serde(flatten)]
    pub tally: HttpTally,
    /// 2xx throughput divided by the first level's (None when the first had none).
    pub throughput_vs_first: Option<f64>,
}

/// Checks the closed loop's flags.
pub(super) fn check(args: &LoadtestArgs) -> anyhow::Result<()> {
    anyhow::ensure!(
        args.concurrency
            .iter()
            .all(|&c| (1..=MAX_CONCURRENCY).contains(&c)),
        "--concurrency values must be from 1 to {MAX_CONCURRENCY}"
    );
    Ok(())
}

/// Runs every concurrency level of `args` (checked by [`check`]) in turn; the report as text.
pub(super) async fn run(plan: Plan, args: &LoadtestArgs) -> anyhow::Result<String> {
    let plan = Arc::new(plan);
    let shed_pause = Duration::from_millis(args.shed_pause_ms);
    let mut reports: Vec<LevelReport> = Vec::new();
    for &concurrency in &args.concurrency {
        if !args.json {
            eprintln!(
                "concurrency {concurrency}: {:.1} s warm-up, {:.1} s measured",
                args.warmup_s, args.duration_s
            );
        }
        let (samples, window_start) = run_level(
            plan.clone(),
            concurrency,
            shed_pause,
            Duration::from_secs_f64(args.warmup_s),
            Duration::from_secs_f64(args.duration_s),
            args.max_requests(),
        )
        .await;
        let first = reports.first().map(|r| r.tally.throughput_ok_per_s);
        reports.push(level_report(
            concurrency,
            HttpTally::of(&samples, window_start),
            first,
        ));
    }
    render(&reports, args.json, table)
}

/// The report of a level from its tally and the first level's 2xx throughput (None: this is
/// the first).
fn level_report(
    concurrency: usize,
    tally: HttpTally,
    first_throughput: Option<f64>,
) -> LevelReport {
    let t = tally.throughput_ok_per_s;
    LevelReport {
        concurrency,
        throughput_vs_first: match first_throughput {
            None => Some(1.0).filter(|_| t > 0.0),
            Some(f) if f > 0.0 => Some(t / f),
            Some(_) => None,
        },
        tally,
    }
}

/// Runs one level; returns its measured samples and the instant the window opened.
async fn run_level(
    plan: Arc<Plan>,
    concurrency: usize,
    shed_pause: Duration,
    warmup: Duration,
    duration: Duration,
    max_requests: u64,
) -> (Vec<Sample>, Instant) {
    let start = Instant::now();
    let window_start = start + warmup;
    let end = window_start + duration;
    let budget = Arc::new(AtomicU64::new(max_requests));
    let mut tasks = Vec::with_capacity(concurrency);
    for _ in 0..concurrency {
        tasks.push(tokio::spawn(worker(
            plan.clone(),
            shed_pause,
            window_start,
            end,
            budget.clone(),
        )));
    }
    let mut samples = Vec::new();
    for task in tasks {
        if let Ok(mut s) = task.await {
            samples.append(&mut s);
        }
    }
    (samples, window_start)
}

/// One closed-loop worker: a request, its answer, the next request, until the window closes or
/// the level's request budget is spent.
async fn worker(
    plan: Arc<Plan>,
    shed_pause: Duration,
    window_start: Instant,
    end: Instant,
    budget: Arc<AtomicU64>,
) -> Vec<Sample> {
    let mut samples = Vec::new();
    let mut conn = None;
    loop {
        let started = Instant::now();
        if started >= end {
            break;
        }
        let measured = started >= window_start;
        if measured
            && budget
                .fetch_update(Ordering::SeqCst, Ordering::SeqCst, |b| b.checked_sub(1))
                .is_err()
        {
            break;
        }
        let outcome = plan.exchange(&mut conn).await;
        let done = Instant::now();
        if measured {
            samples.push(Sample {
                done,
                latency: done - started,
                outcome,
            });
        }
        match outcome {
            // A refused or broken connection fails at once: don't spin on it.
            Err(_) => tokio::time::sleep(Duration::from_millis(10)).await,
            Ok(503) if !shed_pause.is_zero() => tokio::time::sleep(shed_pause).await,
            Ok(_) => {}
        }
    }
    samples
}

/// One row per level.
fn table(reports: &[LevelReport]) -> String {
    let mut out = String::new();
    let _ = writeln!(
        out,
        "{:>4} {:>8} {:>9} {:>6} {}",
        "conc",
        "requests",
        "2xx req/s",
        "x1st",
        HttpTally::headings()
    );
    for r in reports {
        let t = &r.tally;
        let _ = writeln!(
            out,
            "{:>4} {:>8} {:>9.1} {:>6} {}",
            r.concurrency,
            t.requests,
            t.throughput_ok_per_s,
            r.throughput_vs_first
                .map_or("-".to_string(), |x| format!("{x:.2}")),
            t.cells()
        );
        if let Some(errors) = t.errors_text() {
            let _ = writeln!(out, "     errors: {errors}");
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn throughput_is_relative_to_the_first_level() {
        let t0 = Instant::now();
        let at = |ms| Sample {
            done: t0 + Duration::from_millis(ms),
            latency: Duration::from_millis(5),
            outcome: Ok(200),
        };
        let tally = HttpTally::of(&[at(500), at(1000)], t0);
        assert!((tally.throughput_ok_per_s - 2.0).abs() < 1e-9);
        let first = level_report(1, tally.clone(), None);
        assert_eq!(first.throughput_vs_first, Some(1.0));
        let second = level_report(2, tally.clone(), Some(0.5));
        assert!((second.throughput_vs_first.unwrap() - 4.0).abs() < 1e-9);
        assert_eq!(level_report(3, tally, Some(0.0)).throughput_vs_first, None);
        let none = level_report(1, HttpTally::of(&[], t0), None);
        assert_eq!(none.throughput_vs_first, None);
    }
}
