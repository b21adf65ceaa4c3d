//! Prometheus metrics, rendered in the Prometheus text exposition format (0.0.4) at `/metrics`.
//!
//! Built on `prometheus-client` with a registry owned by the application state (not a
//! process-wide recorder), so several servers in one process, as in the tests, keep their own
//! counts. Every label is bounded: `method` is one of the nine standard methods or `other`
//! ([`method_label`]), `route` is the matched route template or `unmatched`, `status` the
//! status code, `stage` one of the pipeline's stage names, `version` the one build or model
//! version in service.

use prometheus_client::collector::Collector;
use prometheus_client::encoding::{DescriptorEncoder, EncodeLabelSet, EncodeMetric};
use prometheus_client::metrics::counter::{ConstCounter, Counter};
use prometheus_client::metrics::family::Family;
use prometheus_client::metrics::gauge::{ConstGauge, Gauge};
use prometheus_client::metrics::histogram::Histogram;
use prometheus_client::registry::Registry;

/// Upper bounds of the latency histograms, seconds.
pub const LATENCY_BUCKETS_S: [f64; 14] = [
    0.001, 0.0025, 0.005, 0.01, 0.02, 0.035, 0.05, 0.075, 0.1, 0.2, 0.5, 1.0, 2.5, 10.0,
];

/// The `Content-Type` of [`Metrics::render`]'s text (Prometheus text format 0.0.4).
pub const CONTENT_TYPE: &str = prometheus_client::encoding::prometheus_text::CONTENT_TYPE;

/// The standard HTTP methods, the only values of the `method` label besides `other`.
const KNOWN_METHODS: [&str; 9] = [
    "GET", "POST", "PUT", "DELETE", "HEAD", "OPTIONS", "PATCH", "CONNECT", "TRACE",
];

/// The `method` label of a request method: the method itself when it is one of the nine
/// standard ones (GET, POST, PUT, DELETE, HEAD, OPTIONS, PATCH, CONNECT, TRACE), else `other`,
/// so that clients sending made-up methods cannot grow the label set.
pub fn method_label(method: &str) -> &'static str {
    KNOWN_METHODS
        .iter()
        .find(|m| **m == method)
        .copied()
        .unwrap_or("other")
}

#[derive(Clone, Debug, Hash, PartialEq, Eq, EncodeLabelSet)]
struct RequestLabels {
    method: &'static str,
    route: String,
    status: u16,
}

#[derive(Clone, Debug, Hash, PartialEq, Eq, EncodeLabelSet)]
struct LatencyLabels {
    route: String,
    status: u16,
}

#[derive(Clone, Debug, Hash, PartialEq, Eq, EncodeLabelSet)]
struct StageLabels {
    stage: String,
}

#[derive(Clone, Debug, Hash, PartialEq, Eq, EncodeLabelSet)]
struct VersionLabels {
    version: String,
}

fn latency_histogram() -> Histogram {
    Histogram::new(LATENCY_BUCKETS_S)
}

type HistogramFamily<L> = Family<L, Histogram, fn() -> Histogram>;

/// The server's metrics and the registry that renders them.
#[derive(Debug)]
pub struct Metrics {
    registry: Registry,
    requests: Family<RequestLabels, Counter>,
    latency: HistogramFamily<LatencyLabels>,
    stages: HistogramFamily<StageLabels>,
    in_flight: Gauge,
    shed: Counter,
    stopped_at_deadline: Counter,
    frames_dropped: Counter,
    map_clears: Counter,
    contact_cells: Counter,
    partial_plans: Counter,
    approach_plans: Counter,
    sessions: Gauge,
    session_memory: Gauge,
    sessions_refused: Counter,
    sessions_idle_closed: Counter,
    models: Family<VersionLabels, Gauge>,
    pool_waiting: Gauge,
    pool_running: Gauge,
    outlet: crate::outlet::OutletCounters,
}

impl Default for Metrics {
    fn default() -> Self {
        Self::new()
    }
}

impl Metrics {
    /// A registry holding every groundnav metric at zero, the build info and (on Linux) the
    /// process metrics.
    pub fn new() -> Self {
        let mut registry = Registry::default();
        let requests = Family::<RequestLabels, Counter>::default();
        registry.register(
            "groundnav_requests",
            "Requests served, by method (a standard method or other), route and status",
            requests.clone(),
        );
        let latency: HistogramFamily<LatencyLabels> =
            Family::new_with_constructor(latency_histogram);
        registry.register(
            "groundnav_request_duration_seconds",
            "Request latency, seconds, by route and status",
            latency.clone(),
        );
        let stages: HistogramFamily<StageLabels> = Family::new_with_constructor(latency_histogram);
        registry.register(
            "groundnav_stage_duration_seconds",
            "Pipeline stage durations, seconds",
            stages.clone(),
        );
        let gauge = |registry: &mut Registry, name: &str, help: &str| {
            let g = Gauge::default();
            registry.register(name, help, g.clone());
            g
        };
        let counter = |registry: &mut Registry, name: &str, help: &str| {
            let c = Counter::default();
            registry.register(name, help, c.clone());
            c
        };
        let in_flight = gauge(
            &mut registry,
            "groundnav_requests_in_flight",
            "Requests being served",
        );
        let shed = counter(
            &mut registry,
            "groundnav_requests_shed",
            "Requests refused with 503 at capacity",
        );
        let stopped_at_deadline = counter(
            &mut registry,
            "groundnav_jobs_stopped_at_deadline",
            "CPU jobs that stopped early because their request's deadline passed",
        );
        let frames_dropped = counter(
            &mut registry,
            "groundnav_stream_frames_dropped",
            "Stream frames dropped for a newer frame",
        );
        let map_clears = counter(
            &mut registry,
            "groundnav_stream_map_clears",
            "Times a stream session forgot its far obstacles to find a plan",
        );
        let contact_cells = counter(
            &mut registry,
            "groundnav_stream_contact_cells",
            "Map cells stream sessions keep occupied because their car came too close",
        );
        let partial_plans = counter(
            &mut registry,
            "groundnav_stream_partial_plans",
            "Plans stream sessions made for part of their mission (nothing satisfied all of it)",
        );
        let approach_plans = counter(
            &mut registry,
            "groundnav_stream_approach_plans",
            "Plans stream sessions made only to bring their car nearer goals closed off on their map",
        );
        let sessions = gauge(
            &mut registry,
            "groundnav_stream_sessions",
            "Open stream sessions",
        );
        let session_memory = gauge(
            &mut registry,
            "groundnav_stream_session_memory_bytes",
            "Bytes held by the open sessions' maps and planners (their per-cell and search buffers)",
        );
        let sessions_refused = counter(
            &mut registry,
            "groundnav_stream_sessions_refused",
            "Stream upgrades refused with 503 too_many_sessions",
        );
        let sessions_idle_closed = counter(
            &mut registry,
            "groundnav_stream_sessions_idle_closed",
            "Stream sessions closed because no frame came within the idle timeout",
        );
        let models = Family::<VersionLabels, Gauge>::default();
        registry.register(
            "groundnav_models_info",
            "The segmentation models in service (1 for the version in service)",
            models.clone(),
        );
        let pool_waiting = gauge(
            &mut registry,
            "groundnav_pool_queue_depth",
            "CPU jobs admitted and waiting for a worker",
        );
        let pool_running = gauge(
            &mut registry,
            "groundnav_pool_running",
            "CPU jobs running on a worker",
        );
        let build = Family::<VersionLabels, Gauge>::default();
        build
            .get_or_create(&VersionLabels {
                version: env!("CARGO_PKG_VERSION").into(),
            })
            .set(1);
        registry.register(
            "groundnav_build_info",
            "The server's build (1, with its version as a label)",
            build,
        );
        let outlet = crate::outlet::OutletCounters::register(&mut registry);
        registry.register_collector(Box::new(ProcessCollector));
        Self {
            registry,
            requests,
            latency,
            stages,
            in_flight,
            shed,
            stopped_at_deadline,
            frames_dropped,
            map_clears,
            contact_cells,
            partial_plans,
            approach_plans,
            sessions,
            session_memory,
            sessions_refused,
            sessions_idle_closed,
            models,
            pool_waiting,
            pool_running,
            outlet,
        }
    }

    /// Counts a finished request of `route` (the matched route template, or `unmatched`) and
    /// its latency, seconds. `method` is reduced to [`method_label`].
    pub fn record_request(&self, method: &str, route: &str, status: u16, seconds: f64) {
        self.requests
            .get_or_create(&RequestLabels {
                method: method_label(method),
                route: route.to_string(),
                status,
            })
            .inc();
        self.latency
            .get_or_create(&LatencyLabels {
                route: route.to_string(),
                status,
            })
            .observe(seconds);
    }

    /// Records the duration of one pipeline stage (e.g. `"slic"`), seconds.
    pub fn record_stage(&self, stage: &str, seconds: f64) {
        self.stages
            .get_or_create(&StageLabels {
                stage: stage.to_string(),
            })
            .observe(seconds);
    }

    /// A request started (+1) or ended (-1).
    pub fn add_in_flight(&self, delta: i64) {
        self.in_flight.inc_by(delta);
    }

    /// A request was refused with 503 because the pool and its queue were full.
    pub fn count_shed(&self) {
        self.shed.inc();
    }

    /// A CPU job stopped early at its request's deadline (the search, the flow or the cuts
    /// saw it pass).
    pub fn count_stopped_at_deadline(&self) {
        self.stopped_at_deadline.inc();
    }

    /// The recording and live-view counters ([`crate::outlet`]).
    pub fn outlet(&self) -> &crate::outlet::OutletCounters {
        &self.outlet
    }

    /// A stream frame was dropped because a newer one arrived first.
    pub fn count_frame_dropped(&self) {
        self.frames_dropped.inc();
    }

    /// A stream session forgot its far obstacles to find a plan.
    pub fn count_map_clear(&self) {
        self.map_clears.inc();
    }

    /// A stream session remembered `cells` map cells as obstacles its car came too close to.
    pub fn count_contact_cells(&self, cells: u64) {
        self.contact_cells.inc_by(cells);
    }

    /// A stream session planned for part of its mission: nothing satisfied all of it.
    pub fn count_partial_plan(&self) {
        self.partial_plans.inc();
    }

    /// A stream session planned only to bring its car nearer the goals it has not reached.
    pub fn count_approach_plan(&self) {
        self.approach_plans.inc();
    }

    /// A stream session opened (+1) or closed (-1).
    pub fn add_sessions(&self, delta: i64) {
        self.sessions.inc_by(delta);
    }

    /// Adds `delta` bytes to the open sessions' memory.
    pub fn add_session_memory(&self, delta: i64) {
        self.session_memory.inc_by(delta);
    }

    /// The open sessions' memory, bytes.
    pub fn session_memory(&self) -> i64 {
        self.session_memory.get()
    }

    /// A stream upgrade was refused because `max_sessions` were open.
    pub fn count_session_refused(&self) {
        self.sessions_refused.inc();
    }

    /// A stream session was closed for want of frames within the idle timeout.
    pub fn count_session_idle_closed(&self) {
        self.sessions_idle_closed.inc();
    }

    /// Sets the models-in-service gauge: 1 for `version`, no other version listed.
    pub fn set_models_version(&self, version: &str) {
        let labels = VersionLabels {
            version: version.to_string(),
        };
        if self.models.get(&labels).is_none() {
            self.models.clear();
        }
        self.models.get_or_create(&labels).set(1);
    }

    /// Sets the CPU pool gauges: jobs `waiting` for a worker and jobs `running`.
    pub fn set_pool(&self, waiting: usize, running: usize) {
        self.pool_waiting
            .set(i64::try_from(waiting).unwrap_or(i64::MAX));
        self.pool_running
            .set(i64::try_from(running).unwrap_or(i64::MAX));
    }

    /// Requests currently being served.
    pub fn in_flight(&self) -> i64 {
        self.in_flight.get()
    }

    /// Open stream sessions (the `groundnav_stream_sessions` gauge).
    pub fn sessions(&self) -> i64 {
        self.sessions.get()
    }

    /// The Prometheus text exposition (format 0.0.4, [`CONTENT_TYPE`]).
    pub fn render(&self) -> String {
        let mut out = String::new();
        // Writing to a String cannot fail; an encoder error would leave a partial text.
        if let Err(e) =
            prometheus_client::encoding::prometheus_text::encode(&mut out, &self.registry)
        {
            tracing::error!(error = %e, "encoding the metrics failed");
        }
        out
    }
}

/// Process metrics read from `/proc/self` at each scrape (Linux only; elsewhere none):
/// `process_resident_memory_bytes`, `process_cpu_seconds_total` (user + system) and
/// `process_open_fds`. A value that cannot be read is left out.
#[derive(Debug)]
struct ProcessCollector;

/// What the kernel reports in `/proc/self/stat`'s CPU times: clock ticks of `USER_HZ`, which
/// is 100 on every Linux architecture Rust targets.
const USER_HZ: f64 = 100.0;

impl ProcessCollector {
    /// Resident set size, bytes (`VmRSS` of `/proc/self/status`, given in KiB).
    fn resident_bytes() -> Option<i64> {
        let status = std::fs::read_to_string("/proc/self/status").ok()?;
        let line = status.lines().find(|l| l.starts_with("VmRSS:"))?;
        let kib: i64 = line.split_whitespace().nth(1)?.parse().ok()?;
        Some(kib * 1024)
    }

    /// User plus system CPU time, seconds (fields 14 and 15 of `/proc/self/stat`).
    fn cpu_seconds() -> Option<f64> {
        let stat = std::fs::read_to_string("/proc/self/stat").ok()?;
        // The command name (field 2) may hold spaces: count fields after its closing paren.
        let rest = &stat[stat.rfind(')')? + 1..];
        let mut fields = rest.split_whitespace();
        // `rest` starts at field 3 (state): utime is field 14, the 12th of `rest`.
        let utime: f64 = fields.nth(11)?.parse().ok()?;
        let stime: f64 = fields.next()?.parse().ok()?;
        Some((utime + stime) / USER_HZ)
    }

    /// Open file descriptors (entries of `/proc/self/fd`).
    fn open_fds() -> Option<i64> {
        let n = std::fs::read_dir("/proc/self/fd").ok()?.count();
        i64::try_from(n).ok()
    }
}

impl Collector for ProcessCollector {
    fn encode(&self, mut encoder: DescriptorEncoder) -> Result<(), std::fmt::Error> {
        if !cfg!(target_os = "linux") {
            return Ok(());
        }
        if let Some(v) = Self::resident_bytes() {
            let g = ConstGauge::new(v);
            let m = encoder.encode_descriptor(
                "process_resident_memory_bytes",
                "Resident memory size, bytes",
                None,
                g.metric_type(),
            )?;
            g.encode(m)?;
        }
        if let Some(v) = Self::cpu_seconds() {
            let c = ConstCounter::new(v);
            let m = encoder.encode_descriptor(
                "process_cpu_seconds",
                "User and system CPU time spent, seconds",
                None,
                c.metric_type(),
            )?;
            c.encode(m)?;
        }
        if let Some(v) = Self::open_fds() {
            let g = ConstGauge::new(v);
            let m = encoder.encode_descriptor(
                "process_open_fds",
                "Open file descriptors",
                None,
                g.metric_type(),
            )?;
            g.encode(m)?;
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn value(text: &str, line_start: &str) -> f64 {
        text.lines()
            .find_map(|l| {
                l.strip_prefix(line_start)
                    .and_then(|r| r.trim().parse().ok())
            })
            .unwrap_or_else(|| panic!("no {line_start} in\n{text}"))
    }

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
        let b = |le: &str, status: u16| {
            value(
                &text,
                &format!(
                    "groundnav_request_duration_seconds_bucket{{route=\"/v1/plan\",status=\"{status}\",le=\"{le}\"}}"
                ),
            )
        };
        assert_eq!(b("0.001", 200), 0.0);
        assert_eq!(b("0.005", 200), 1.0);
        assert_eq!(b("0.5", 200), 2.0);
        assert_eq!(b("+Inf", 200), 2.0);
        assert_eq!(b("0.001", 422), 1.0);
        assert_eq!(
            value(
                &text,
                "groundnav_request_duration_seconds_count{route=\"/v1/plan\",status=\"200\"}"
            ),
            2.0
        );
    }

    #[test]
    fn methods_outside_the_standard_nine_are_other() {
        assert_eq!(method_label("GET"), "GET");
        assert_eq!(method_label("TRACE"), "TRACE");
        assert_eq!(method_label("BREW"), "other");
        assert_eq!(method_label("get"), "other");
        let m = Metrics::default();
        m.record_request("BREW", "/v1/plan", 405, 0.001);
        m.record_request("XYZZY", "/v1/plan", 405, 0.001);
        let text = m.render();
        assert!(
            text.contains(
                "groundnav_requests_total{method=\"other\",route=\"/v1/plan\",status=\"405\"} 2"
            ),
            "{text}"
        );
        assert!(!text.contains("BREW"), "{text}");
    }

    #[test]
    fn counters_gauges_and_infos_render() {
        let m = Metrics::default();
        m.count_shed();
        m.count_contact_cells(7);
        m.add_sessions(2);
        m.add_sessions(-1);
        m.set_models_version("v1");
        m.set_models_version("v2");
        m.set_pool(3, 2);
        let text = m.render();
        assert_eq!(value(&text, "groundnav_requests_shed_total"), 1.0);
        assert_eq!(value(&text, "groundnav_stream_contact_cells_total"), 7.0);
        assert_eq!(value(&text, "groundnav_stream_sessions "), 1.0);
        assert_eq!(value(&text, "groundnav_models_info{version=\"v2\"}"), 1.0);
        assert!(!text.contains("version=\"v1\""), "{text}");
        assert_eq!(value(&text, "groundnav_pool_queue_depth"), 3.0);
        assert_eq!(value(&text, "groundnav_pool_running"), 2.0);
        assert_eq!(
            value(
                &text,
                &format!(
                    "groundnav_build_info{{version=\"{}\"}}",
                    env!("CARGO_PKG_VERSION")
                )
            ),
            1.0
        );
        if cfg!(target_os = "linux") {
            // A test process holds some memory and at least stdin/stdout/stderr.
            assert!(
                value(&text, "process_resident_memory_bytes") > 1e6,
                "{text}"
            );
            assert!(value(&text, "process_open_fds") >= 3.0, "{text}");
            assert!(value(&text, "process_cpu_seconds_total") >= 0.0, "{text}");
        }
    }
}
