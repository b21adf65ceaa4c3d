//! The open loop (`--rate R,..`): requests sent on a fixed schedule, one every 1/R s, whatever
//! the answers. Each request's latency runs from its *intended* send time on the schedule to
//! its answer, so time a request spends waiting — for the client's scheduler, for a
//! connection, in the server's queue — is counted (no coordinated omission). At most
//! `--max-in-flight` requests are in flight (one keep-alive connection each, reused from a
//! pool); a scheduled send that finds the cap full is not sent but counted, so the client
//! itself cannot pile up unbounded work.

use super::report::{HttpTally, Latency, Sample, latency_of};
use super::{LoadtestArgs, Plan, render};
use crate::cli::http::Connection;
use serde::Serialize;
use std::fmt::Write;
use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::{Arc, Mutex};
use std::time::Duration;
use tokio::sync::mpsc;
use tokio::time::Instant;

/// Largest rate accepted, requests per second.
const MAX_RATE: f64 = 10_000.0;
/// Largest in-flight cap accepted (one connection per request in flight).
const MAX_IN_FLIGHT: usize = 1024;
/// The in-flight cap by default (`--max-in-flight`).
const DEFAULT_MAX_IN_FLIGHT: usize = 256;

/// What one rate measured.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct OpenReport {
    /// Intended arrival rate, requests per second.
    pub rate_per_s: f64,
    /// Most requests allowed in flight at once.
    pub max_in_flight: usize,
    /// Sends the measured window's schedule held: min(--max-requests, rate x duration).
    pub scheduled: u64,
    /// Scheduled sends skipped because `max_in_flight` requests were in flight.
    pub not_sent: u64,
    /// Most requests that were in flight at once (warm-up included).
    pub peak_in_flight: usize,
    /// How late the client sent its requests after their intended times (its own scheduling
    /// delay; already inside every latency), p50/p90/p99/max. None when nothing was sent.
    pub send_lag: Option<Latency>,
    /// The answers of the requests sent (`requests` + `not_sent` = `scheduled`), latency from
    /// the intended send time.
    #[serde(flatten)]
    pub tally: HttpTally,
}

/// Checks the open loop's flags.
pub(super) fn check(args: &LoadtestArgs) -> anyhow::Result<()> {
    anyhow::ensure!(
        args.rate
            .iter()
            .all(|&r| r.is_finite() && r > 0.0 && r <= MAX_RATE),
        "--rate values must be requests per second above 0 and at most {MAX_RATE}"
    );
    anyhow::ensure!(
        (1..=MAX_IN_FLIGHT).contains(&max_in_flight(args)),
        "--max-in-flight must be from 1 to {MAX_IN_FLIGHT}"
    );
    Ok(())
}

/// Runs every rate of `args` (checked by [`check`]) in turn; the report as text.
pub(super) async fn run(plan: Plan, args: &LoadtestArgs) -> anyhow::Result<String> {
    let plan = Arc::new(plan);
    let mut reports = Vec::new();
    for &rate in &args.rate {
        let schedule = Schedule::new(rate, args.warmup_s, args.duration_s, args.max_requests());
        if !args.json {
            eprintln!(
                "rate {rate}/s: {} warm-up sends, {} measured sends over {:.1} s",
                schedule.warmup, schedule.measured, args.duration_s
            );
        }
        reports.push(run_level(plan.clone(), schedule, max_in_flight(args)).await);
    }
    render(&reports, args.json, table)
}

/// `--max-in-flight` or its default.
fn max_in_flight(args: &LoadtestArgs) -> usize {
    args.max_in_flight.unwrap_or(DEFAULT_MAX_IN_FLIGHT)
}

/// The sends of one level: `warmup` uncounted ones, then `measured` ones, one every 1/rate s.
#[derive(Debug, Clone, Copy, PartialEq)]
struct Schedule {
    rate: f64,
    warmup: u64,
    measured: u64,
}

impl Schedule {
    /// round(warmup_s x rate) warm-up sends, then min(max_requests, round(duration_s x rate))
    /// measured ones, at least one.
    fn new(rate: f64, warmup_s: f64, duration_s: f64, max_requests: u64) -> Self {
        let count = |s: f64| (s * rate).round().min(u64::MAX as f64) as u64;
        Schedule {
            rate,
            warmup: count(warmup_s),
            measured: count(duration_s).clamp(1, max_requests.max(1)),
        }
    }

    /// The intended time of send `i` (0-based, warm-up first) after `start`; from the index,
    /// so a late wake-up never shifts the sends after it.
    fn at(&self, start: Instant, i: u64) -> Instant {
        start + Duration::from_secs_f64(i as f64 / self.rate)
    }

    /// When the measured window opens: the intended time of its first send.
    fn window_start(&self, start: Instant) -> Instant {
        self.at(start, self.warmup)
    }
}

/// One answered (or failed) measured request and how late it was sent.
struct Done {
    sample: Sample,
    lag: Duration,
}

/// Runs one level on its schedule and waits for every request sent.
async fn run_level(plan: Arc<Plan>, schedule: Schedule, max_in_flight: usize) -> OpenReport {
    let start = Instant::now();
    let pool: Arc<Mutex<Vec<Connection>>> = Arc::default();
    let in_flight = Arc::new(AtomicUsize::new(0));
    let (tx, mut rx) = mpsc::unbounded_channel::<Done>();
    let mut not_sent = 0u64;
    let mut peak = 0usize;
    for i in 0..schedule.warmup + schedule.measured {
        let intended = schedule.at(start, i);
        tokio::time::sleep_until(intended).await;
        let measured = i >= schedule.warmup;
        let now = in_flight.load(Ordering::SeqCst);
        if now >= max_in_flight {
            not_sent += u64::from(measured);
            continue;
        }
        in_flight.fetch_add(1, Ordering::SeqCst);
        peak = peak.max(now + 1);
        let (plan, pool, in_flight, tx) =
            (plan.clone(), pool.clone(), in_flight.clone(), tx.clone());
        tokio::spawn(async move {
            let lag = Instant::now().saturating_duration_since(intended);
            let mut conn = lock(&pool).pop();
            let outcome = plan.exchange(&mut conn).await;
            let done = Instant::now();
            if let Some(c) = conn.filter(Connection::is_open) {
                lock(&pool).push(c);
            }
            in_flight.fetch_sub(1, Ordering::SeqCst);
            if measured {
                let sample = Sample {
                    done: done.into_std(),
                    latency: done - intended,
                    outcome,
                };
                let _ = tx.send(Done { sample, lag });
            }
        });
    }
    // Every request task holds a sender: the channel closes when the last one has answered.
    drop(tx);
    let mut samples = Vec::new();
    let mut lags = Vec::new();
    while let Some(d) = rx.recv().await {
        samples.push(d.sample);
        lags.push(d.lag);
    }
    OpenReport {
        rate_per_s: schedule.rate,
        max_in_flight,
        scheduled: schedule.measured,
        not_sent,
        peak_in_flight: peak,
        send_lag: latency_of(lags),
        tally: HttpTally::of(&samples, schedule.window_start(start).into_std()),
    }
}

/// The connection pool (a poisoned lock still holds usable connections).
fn lock(pool: &Mutex<Vec<Connection>>) -> std::sync::MutexGuard<'_, Vec<Connection>> {
    pool.lock().unwrap_or_else(|p| p.into_inner())
}

/// One row per rate.
fn table(reports: &[OpenReport]) -> String {
    let mut out = String::new();
    let _ = writeln!(
        out,
        "{:>7} {:>9} {:>8} {:>8} {:>9} {}  {:>8}",
        "rate/s",
        "scheduled",
        "sent",
        "not sent",
        "2xx req/s",
        HttpTally::headings(),
        "lag p99"
    );
    for r in reports {
        let t = &r.tally;
        let _ = writeln!(
            out,
            "{:>7} {:>9} {:>8} {:>8} {:>9.1} {}  {:>8}",
            r.rate_per_s,
            r.scheduled,
            t.requests,
            r.not_sent,
            t.throughput_ok_per_s,
            t.cells(),
            r.send_lag
                .map_or("-".to_string(), |l| format!("{:.1}", l.p99_ms))
        );
        if let Some(errors) = t.errors_text() {
            let _ = writeln!(out, "        errors: {errors}");
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_schedule_counts_sends_from_rate_and_time() {
        assert_eq!(
            Schedule::new(100.0, 0.5, 2.0, 100_000),
            Schedule {
                rate: 100.0,
                warmup: 50,
                measured: 200
            }
        );
        // --max-requests bounds the measured sends, never the warm-up.
        let s = Schedule::new(100.0, 1.0, 2.0, 20);
        assert_eq!((s.warmup, s.measured), (100, 20));
        // At least one measured send, however short the window.
        assert_eq!(Schedule::new(1.0, 0.0, 0.1, 10).measured, 1);
        // 0.3 s at 10/s is 3 sends, not 4 (3.0000000000000004 rounds to 3).
        assert_eq!(Schedule::new(10.0, 0.0, 0.3, 10).measured, 3);
    }

    #[test]
    fn send_times_come_from_the_index_and_the_window_opens_after_the_warm_up() {
        let s = Schedule::new(4.0, 0.5, 1.0, 100);
        let t0 = Instant::now();
        assert_eq!(s.at(t0, 0), t0);
        assert_eq!(s.at(t0, 3), t0 + Duration::from_millis(750));
        assert_eq!(s.at(t0, 1000), t0 + Duration::from_secs(250));
        assert_eq!(s.window_start(t0), t0 + Duration::from_millis(500));
    }
}
