//! What every mode of `groundnav loadtest` reports: nearest-rank latency percentiles, and the
//! tally of HTTP answers (statuses, transport errors, share shed, throughput) shared by the
//! closed-loop and open-loop modes.

use serde::Serialize;
use std::collections::BTreeMap;
use std::time::{Duration, Instant};

/// Latency percentiles, milliseconds.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Latency {
    /// Median, ms.
    pub p50_ms: f64,
    /// 90th percentile, ms.
    pub p90_ms: f64,
    /// 99th percentile, ms.
    pub p99_ms: f64,
    /// Largest, ms.
    pub max_ms: f64,
}

impl Latency {
    /// `p50/p90/p99/max` in ms with one decimal, or `-` for none.
    pub fn text(l: &Option<Latency>) -> String {
        match l {
            Some(l) => format!(
                "{:.1}/{:.1}/{:.1}/{:.1}",
                l.p50_ms, l.p90_ms, l.p99_ms, l.max_ms
            ),
            None => "-".to_string(),
        }
    }
}

/// The nearest-rank percentile `p` (0 < p <= 100) of `sorted` (ascending): the smallest value
/// with at least p % of the values at or below it. None when empty.
pub fn percentile(sorted: &[Duration], p: f64) -> Option<Duration> {
    if sorted.is_empty() {
        return None;
    }
    let n = sorted.len();
    // p * n first, so whole percentages of whole counts stay exact.
    let rank = ((p * n as f64) / 100.0).ceil() as usize;
    Some(sorted[rank.clamp(1, n) - 1])
}

/// The percentiles of `values` (any order); None when empty.
pub fn latency_of(mut values: Vec<Duration>) -> Option<Latency> {
    values.sort_unstable();
    // Milliseconds with microsecond resolution (no float noise in the JSON).
    let ms = |p: f64| percentile(&values, p).map(|d| d.as_micros() as f64 / 1e3);
    Some(Latency {
        p50_ms: ms(50.0)?,
        p90_ms: ms(90.0)?,
        p99_ms: ms(99.0)?,
        max_ms: ms(100.0)?,
    })
}

/// One measured HTTP request: when its answer came, how long it took, and its status (Err: the
/// kind of transport error).
#[derive(Debug, Clone)]
pub struct Sample {
    /// When the answer (or the error) came.
    pub done: Instant,
    /// From the request's start (closed loop) or its intended send time (open loop) to `done`.
    pub latency: Duration,
    /// The status, or the kind of transport error (`refused`, `timeout`, ...).
    pub outcome: Result<u16, &'static str>,
}

/// The tally of a level's HTTP answers.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct HttpTally {
    /// Measured window: from its opening to the last measured answer, seconds.
    pub window_s: f64,
    /// Requests measured: answers of any status plus transport errors.
    pub requests: u64,
    /// Answers with a 2xx status.
    pub ok: u64,
    /// 2xx answers per second of the window.
    pub throughput_ok_per_s: f64,
    /// Answers of any status per second of the window.
    pub throughput_all_per_s: f64,
    /// Answers by status code ("200", "503", ...).
    pub status: BTreeMap<String, u64>,
    /// Requests that got no answer (refused, reset, timed out, malformed), by kind.
    pub errors: BTreeMap<String, u64>,
    /// Share of requests answered 503 (shed), 0 to 1.
    pub shed_share: f64,
    /// Latency of 2xx answers (None when there were none).
    pub latency_ok: Option<Latency>,
    /// Latency of all answers, any status (transport errors excluded).
    pub latency_all: Option<Latency>,
}

impl HttpTally {
    /// The tally of `samples` measured in a window that opened at `window_start`.
    pub fn of(samples: &[Sample], window_start: Instant) -> Self {
        let mut status = BTreeMap::new();
        let mut errors = BTreeMap::new();
        let mut ok_lat = Vec::new();
        let mut all_lat = Vec::new();
        let mut last = window_start;
        for s in samples {
            last = last.max(s.done);
            match s.outcome {
                Ok(code) => {
                    *status.entry(code.to_string()).or_insert(0u64) += 1;
                    all_lat.push(s.latency);
                    if (200..300).contains(&code) {
                        ok_lat.push(s.latency);
                    }
                }
                Err(kind) => *errors.entry(kind.to_string()).or_insert(0u64) += 1,
            }
        }
        let requests = samples.len() as u64;
        let ok = ok_lat.len() as u64;
        let answers = all_lat.len() as u64;
        let window_s = (last - window_start).as_secs_f64();
        let per_s = |n: u64| {
            if window_s > 0.0 {
                n as f64 / window_s
            } else {
                0.0
            }
        };
        let shed = status.get("503").copied().unwrap_or(0);
        HttpTally {
            window_s,
            requests,
            ok,
            throughput_ok_per_s: per_s(ok),
            throughput_all_per_s: per_s(answers),
            status,
            errors,
            shed_share: if requests > 0 {
                shed as f64 / requests as f64
            } else {
                0.0
            },
            latency_ok: latency_of(ok_lat),
            latency_all: latency_of(all_lat),
        }
    }

    /// The headings of [`HttpTally::cells`].
    pub fn headings() -> String {
        format!(
            "{:>6} {:>6} {:>6} {:>6}  {:>24}  {:>24}",
            "200", "503", "other", "shed%", "2xx p50/p90/p99/max ms", "all p50/p90/p99/max ms"
        )
    }

    /// Table cells: answers 200, 503 and other, the share shed (%) and the latencies of 2xx
    /// and of all answers.
    pub fn cells(&self) -> String {
        let (s200, s503) = (self.with_status(200), self.with_status(503));
        format!(
            "{:>6} {:>6} {:>6} {:>6.1}  {:>24}  {:>24}",
            s200,
            s503,
            self.requests - s200 - s503,
            self.shed_share * 100.0,
            Latency::text(&self.latency_ok),
            Latency::text(&self.latency_all)
        )
    }

    /// Answers with status `code`.
    pub fn with_status(&self, code: u16) -> u64 {
        self.status.get(&code.to_string()).copied().unwrap_or(0)
    }

    /// The transport errors as `kind n, kind n`, or None when there were none.
    pub fn errors_text(&self) -> Option<String> {
        (!self.errors.is_empty()).then(|| {
            let list: Vec<String> = self
                .errors
                .iter()
                .map(|(k, v)| format!("{k} {v}"))
                .collect();
            list.join(", ")
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn ms(v: &[u64]) -> Vec<Duration> {
        v.iter().map(|&m| Duration::from_millis(m)).collect()
    }

    #[test]
    fn nearest_rank_percentiles_of_1_to_100() {
        let v = ms(&(1..=100).collect::<Vec<_>>());
        let at = |p| percentile(&v, p).unwrap().as_millis();
        assert_eq!(
            (at(50.0), at(90.0), at(99.0), at(100.0), at(1.0)),
            (50, 90, 99, 100, 1)
        );
        assert_eq!(at(99.5), 100);
        assert_eq!(at(0.1), 1);
    }

    #[test]
    fn nearest_rank_percentiles_of_small_sets() {
        assert_eq!(percentile(&[], 50.0), None);
        let one = ms(&[7]);
        assert_eq!(percentile(&one, 50.0), Some(Duration::from_millis(7)));
        assert_eq!(percentile(&one, 99.0), Some(Duration::from_millis(7)));
        let four = ms(&[10, 20, 30, 40]);
        assert_eq!(percentile(&four, 50.0), Some(Duration::from_millis(20)));
        assert_eq!(percentile(&four, 75.0), Some(Duration::from_millis(30)));
        assert_eq!(percentile(&four, 76.0), Some(Duration::from_millis(40)));
        assert_eq!(percentile(&four, 99.0), Some(Duration::from_millis(40)));
        // p99 of 1000 values is the 990th: one slow answer in a hundred shows, one in 2000 not.
        let mut many = vec![Duration::from_millis(5); 1000];
        many[999] = Duration::from_millis(900);
        many.sort();
        assert_eq!(percentile(&many, 99.0), Some(Duration::from_millis(5)));
        assert_eq!(percentile(&many, 100.0), Some(Duration::from_millis(900)));
    }

    #[test]
    fn latency_sorts_before_ranking() {
        let l = latency_of(ms(&[40, 10, 30, 20])).unwrap();
        assert_eq!(
            (l.p50_ms, l.p90_ms, l.p99_ms, l.max_ms),
            (20.0, 40.0, 40.0, 40.0)
        );
        assert_eq!(latency_of(Vec::new()), None);
    }

    #[test]
    fn the_tally_counts_statuses_shed_share_and_throughput() {
        let t0 = Instant::now();
        let sample = |at_ms: u64, lat_ms: u64, outcome| Sample {
            done: t0 + Duration::from_millis(at_ms),
            latency: Duration::from_millis(lat_ms),
            outcome,
        };
        let samples = vec![
            sample(100, 10, Ok(200)),
            sample(200, 20, Ok(200)),
            sample(300, 1, Ok(503)),
            sample(400, 2, Ok(404)),
            sample(500, 30, Ok(201)),
            sample(1000, 5, Err("refused")),
        ];
        let r = HttpTally::of(&samples, t0);
        assert_eq!((r.requests, r.ok), (6, 3));
        assert!((r.window_s - 1.0).abs() < 1e-9);
        assert!((r.throughput_ok_per_s - 3.0).abs() < 1e-9);
        assert!((r.throughput_all_per_s - 5.0).abs() < 1e-9);
        assert_eq!((r.with_status(200), r.with_status(503)), (2, 1));
        assert_eq!(r.errors.get("refused"), Some(&1));
        assert_eq!(r.errors_text().as_deref(), Some("refused 1"));
        assert!((r.shed_share - 1.0 / 6.0).abs() < 1e-12);
        assert_eq!(r.latency_ok.unwrap().p50_ms, 20.0);
        assert_eq!(r.latency_all.unwrap().max_ms, 30.0);
        let empty = HttpTally::of(&[], t0);
        assert_eq!((empty.requests, empty.window_s), (0, 0.0));
        assert_eq!(empty.errors_text(), None);
    }
}
