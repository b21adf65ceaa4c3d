//! Prometheus metrics, rendered in the text exposition format at `/metrics`.
//!
//! A small registry owned by the application state (not a process-wide recorder), so several
//! servers in one process, as in the tests, keep their own counts.

use std::collections::BTreeMap;
use std::fmt::Write;
use std::sync::Mutex;
use std::sync::atomic::{AtomicI64, AtomicU64, Ordering};

/// Upper bounds of the latency histograms, seconds.
pub const LATENCY_BUCKETS_S: [f64; 14] = [
    0.001, 0.0025, 0.005, 0.01, 0.02, 0.035, 0.05, 0.075, 0.1, 0.2, 0.5, 1.0, 2.5, 10.0,
];

#[derive(Debug, Clone, Default)]
struct Histogram {
    counts: [u64; LATENCY_BUCKETS_S.len()],
    count: u64,
    sum: f64,
}

impl Histogram {
    fn observe(&mut self, seconds: f64) {
        for (i, b) in LATENCY_BUCKETS_S.iter().enumerate() {
            if seconds <= *b {
                self.counts[i] += 1;
            }
        }
        self.count += 1;
        self.sum += seconds;
    }

    fn render(&self, out: &mut String, name: &str, labels: &str) {
        for (i, b) in LATENCY_BUCKETS_S.iter().enumerate() {
            let _ = writeln!(
                out,
                "{name}_bucket{{{labels},le=\"{b}\"}} {}",
                self.counts[i]
            );
        }
        let _ = writeln!(out, "{name}_bucket{{{labels},le=\"+Inf\"}} {}", self.count);
        let _ = writeln!(out, "{name}_sum{{{labels}}} {}", self.sum);
        let _ = writeln!(out, "{name}_count{{{labels}}} {}", self.count);
    }
}

/// The server's metrics.
#[derive(Debug, Default)]
pub struct Metrics {
    requests: Mutex<BTreeMap<(String, String, u16), u64>>,
    latency: Mutex<BTreeMap<String, Histogram>>,
    stages: Mutex<BTreeMap<String, Histogram>>,
    in_flight: AtomicI64,
    shed: AtomicU64,
    frames_dropped: AtomicU64,
    map_clears: AtomicU64,
    contact_cells: AtomicU64,
    partial_plans: AtomicU64,
    approach_plans: AtomicU64,
    sessions: AtomicI64,
}

impl Metrics {
    /// Counts a finished request of `route` (the matched path) and its latency.
    pub fn record_request(&self, method: &str, route: &str, status: u16, seconds: f64) {
        if let Ok(mut m) = self.requests.lock() {
            *m.entry((method.to_string(), route.to_string(), status))
                .or_default() += 1;
        }
        if let Ok(mut m) = self.latency.lock() {
            m.entry(route.to_string()).or_default().observe(seconds);
        }
    }

    /// Records the duration of one pipeline stage (e.g. `"slic"`), seconds.
    pub fn record_stage(&self, stage: &str, seconds: f64) {
        if let Ok(mut m) = self.stages.lock() {
            m.entry(stage.to_string()).or_default().observe(seconds);
        }
    }

    /// A request started (+1) or ended (-1).
    pub fn add_in_flight(&self, delta: i64) {
        self.in_flight.fetch_add(delta, Ordering::Relaxed);
    }

    /// A request was refused with 503 because the pool and its queue were full.
    pub fn count_shed(&self) {
        self.shed.fetch_add(1, Ordering::Relaxed);
    }

    /// A stream frame was dropped because a newer one arrived first.
    pub fn count_frame_dropped(&self) {
        self.frames_dropped.fetch_add(1, Ordering::Relaxed);
    }

    /// A stream session forgot its far obstacles to find a plan.
    pub fn count_map_clear(&self) {
        self.map_clears.fetch_add(1, Ordering::Relaxed);
    }

    /// A stream session remembered `cells` map cells as obstacles its car came too close to.
    pub fn count_contact_cells(&self, cells: u64) {
        self.contact_cells.fetch_add(cells, Ordering::Relaxed);
    }

    /// A stream session planned for part of its mission: nothing satisfied all of it.
    pub fn count_partial_plan(&self) {
        self.partial_plans.fetch_add(1, Ordering::Relaxed);
    }

    /// A stream session planned only to bring its car nearer the goals it has not reached.
    pub fn count_approach_plan(&self) {
        self.approach_plans.fetch_add(1, Ordering::Relaxed);
    }

    /// A stream session opened (+1) or closed (-1).
    pub fn add_sessions(&self, delta: i64) {
        self.sessions.fetch_add(delta, Ordering::Relaxed);
    }

    /// Requests currently being served.
    pub fn in_flight(&self) -> i64 {
        self.in_flight.load(Ordering::Relaxed)
    }

    /// The Prometheus text exposition.
    pub fn render(&self) -> String {
        let mut out = String::new();
        out.push_str(
            "# HELP groundnav_requests_total Requests served, by method, route and status.\n",
        );
        out.push_str("# TYPE groundnav_requests_total counter\n");
        if let Ok(m) = self.requests.lock() {
            for ((method, route, status), n) in m.iter() {
                let _ = writeln!(
                    out,
                    "groundnav_requests_total{{method=\"{method}\",route=\"{route}\",status=\"{status}\"}} {n}"
                );
            }
        }
        out.push_str("# HELP groundnav_request_duration_seconds Request latency by route.\n");
        out.push_str("# TYPE groundnav_request_duration_seconds histogram\n");
        if let Ok(m) = self.latency.lock() {
            for (route, h) in m.iter() {
                h.render(
                    &mut out,
                    "groundnav_request_duration_seconds",
                    &format!("route=\"{route}\""),
                );
            }
        }
        out.push_str("# HELP groundnav_stage_duration_seconds Pipeline stage durations.\n");
        out.push_str("# TYPE groundnav_stage_duration_seconds histogram\n");
        if let Ok(m) = self.stages.lock() {
            for (stage, h) in m.iter() {
                h.render(
                    &mut out,
                    "groundnav_stage_duration_seconds",
                    &format!("stage=\"{stage}\""),
                );
            }
        }
        let gauges = [
            (
                "groundnav_requests_in_flight",
                "gauge",
                "Requests being served.",
                self.in_flight.load(Ordering::Relaxed) as f64,
            ),
            (
                "groundnav_requests_shed_total",
                "counter",
                "Requests refused with 503 at capacity.",
                self.shed.load(Ordering::Relaxed) as f64,
            ),
            (
                "groundnav_stream_frames_dropped_total",
                "counter",
                "Stream frames dropped for a newer frame.",
                self.frames_dropped.load(Ordering::Relaxed) as f64,
            ),
            (
                "groundnav_stream_map_clears_total",
                "counter",
                "Times a stream session forgot its far obstacles to find a plan.",
                self.map_clears.load(Ordering::Relaxed) as f64,
            ),
            (
                "groundnav_stream_contact_cells_total",
                "counter",
                "Map cells stream sessions keep occupied because their car came too close.",
                self.contact_cells.load(Ordering::Relaxed) as f64,
            ),
            (
                "groundnav_stream_partial_plans_total",
                "counter",
                "Plans stream sessions made for part of their mission (nothing satisfied all of it).",
                self.partial_plans.load(Ordering::Relaxed) as f64,
            ),
            (
                "groundnav_stream_approach_plans_total",
                "counter",
                "Plans stream sessions made only to bring their car nearer goals closed off on their map.",
                self.approach_plans.load(Ordering::Relaxed) as f64,
            ),
            (
                "groundnav_stream_sessions",
                "gauge",
                "Open stream sessions.",
                self.sessions.load(Ordering::Relaxed) as f64,
            ),
        ];
        for (name, kind, help, v) in gauges {
            let _ = writeln!(
                out,
                "# HELP {name} {help}\n# TYPE {name} {kind}\n{name} {v}"
            );
        }
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn histogram_buckets_are_cumulative() {
        let m = Metrics::default();
        m.record_request("POST", "/v1/plan", 200, 0.004);
        m.record_request("POST", "/v1/plan", 200, 0.3);
        m.record_request("POST", "/v1/plan", 422, 0.0005);
        let text = m.render();
        assert!(
            text.contains(
                "groundnav_requests_total{method=\"POST\",route=\"/v1/plan\",status=\"200\"} 2"
            ),
            "{text}"
        );
        assert!(text.contains(
            "groundnav_request_duration_seconds_bucket{route=\"/v1/plan\",le=\"0.001\"} 1"
        ));
        assert!(text.contains(
            "groundnav_request_duration_seconds_bucket{route=\"/v1/plan\",le=\"0.005\"} 2"
        ));
        assert!(text.contains(
            "groundnav_request_duration_seconds_bucket{route=\"/v1/plan\",le=\"+Inf\"} 3"
        ));
        assert!(text.contains("groundnav_request_duration_seconds_count{route=\"/v1/plan\"} 3"));
    }
}
