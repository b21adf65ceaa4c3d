//! Wheel encoders: edges of GPIO inputs turned into ticks, and ticks into metres.
//!
//! An encoder gives pulses as its wheel (or the motor's shaft) turns: one channel (`A`, a
//! slotted disc and an optical fork, a Hall sensor) or two in quadrature (`A` and `B`, a
//! quarter cycle apart, so the order of their edges gives the direction).
//!
//! - **One channel**: every rising edge of `A` is a tick (only rising edges are asked of
//!   the kernel); the count only grows, and the direction comes from the commanded
//!   throttle's sign (the odometry applies it).
//! - **Quadrature** (x4 decoding): every edge of either channel is a tick, `+1` when `A`
//!   leads (`00 → 10 → 11 → 01 → 00`, bits `AB`), `-1` when `B` leads. An edge to the level
//!   its channel already had means one of that channel's edges was missed: it counts nothing
//!   and is counted as an error.
//!
//! Edges come from an [`EdgeSource`] — the real one is `rppal_edges::RppalEdges` (feature
//! `gpio`): the kernel's GPIO edge interrupts, read by one thread for all wheels. Interrupts rather
//! than a polling thread: the kernel catches and timestamps every edge even while the thread
//! is not running, a car standing still costs no CPU, and a motor-shaft encoder's kilohertz
//! of edges would need a thread spinning on a core to be polled without missing pulses. An
//! [`EncoderThread`] reads one source into a [`TickCount`] that the odometry reads at any
//! time; [`Encoders`] averages the wheels (two rear wheels: the rear axle's centre, which is
//! what the bicycle model moves) and divides by `ticks_per_m`.

use super::worker::Worker;
use super::{DistanceSensor, Travel};
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, AtomicI64, AtomicU64, Ordering};
use std::time::Duration;

/// One of an encoder's two channels.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Channel {
    /// The first (the only one of a single-channel encoder).
    A,
    /// The second of a quadrature pair.
    B,
}

/// A level change on one channel.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Edge {
    /// Which channel changed.
    pub channel: Channel,
    /// Its level after the edge (`true`: a rising edge).
    pub high: bool,
}

/// Where an encoder's edges come from (the Pi's GPIO, or a script in tests).
pub trait EdgeSource: Send {
    /// The channels' levels now, `(A, B)` (`B` is `false` for a single channel).
    fn levels(&mut self) -> std::io::Result<(bool, bool)>;
    /// The next edge, in the order they happened, waiting at most `timeout`; `Ok(None)`
    /// when none came in that time.
    fn next_edge(&mut self, timeout: Duration) -> std::io::Result<Option<Edge>>;
}

/// Turns edges into ticks.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Decoder {
    quadrature: bool,
    a: bool,
    b: bool,
}

/// What one edge counted.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Step {
    /// A tick forward (`+1`) or back (`-1`), or nothing (`0`: a falling edge or channel B
    /// of a single-channel encoder).
    Ticks(i64),
    /// Quadrature: the channel was already at that level, so one of its edges was missed;
    /// nothing counted.
    Invalid,
}

impl Decoder {
    /// A decoder starting from the levels `a` and `b` (read when the pins are claimed).
    pub fn new(quadrature: bool, a: bool, b: bool) -> Self {
        Decoder { quadrature, a, b }
    }

    /// Counts one edge.
    pub fn edge(&mut self, e: Edge) -> Step {
        if !self.quadrature {
            return Step::Ticks(i64::from(e.channel == Channel::A && e.high));
        }
        let before = (self.a, self.b);
        let level = match e.channel {
            Channel::A => &mut self.a,
            Channel::B => &mut self.b,
        };
        if *level == e.high {
            return Step::Invalid;
        }
        *level = e.high;
        // Gray-code position: 00 → 10 → 11 → 01 is forward (A leads).
        let pos = |(a, b): (bool, bool)| match (a, b) {
            (false, false) => 0i64,
            (true, false) => 1,
            (true, true) => 2,
            (false, true) => 3,
        };
        // One bit changed, so the step is ±1.
        if (pos((self.a, self.b)) - pos(before)).rem_euclid(4) == 1 {
            Step::Ticks(1)
        } else {
            Step::Ticks(-1)
        }
    }
}

/// One wheel's running counts, written by its [`EncoderThread`] and read at any time.
#[derive(Debug, Default)]
pub struct TickCount {
    ticks: AtomicI64,
    edges_a: AtomicU64,
    edges_b: AtomicU64,
    invalid: AtomicU64,
    failed: AtomicBool,
}

/// A copy of a [`TickCount`] at one moment.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct TickSnapshot {
    /// Ticks counted (signed for quadrature; never decreasing for one channel).
    pub ticks: i64,
    /// Edges seen on channel A.
    pub edges_a: u64,
    /// Edges seen on channel B.
    pub edges_b: u64,
    /// Quadrature edges that skipped a state (missed edges).
    pub invalid: u64,
    /// Whether the counting thread stopped on an error.
    pub failed: bool,
}

impl TickCount {
    /// Counts one edge's step.
    pub fn record(&self, e: Edge, step: Step) {
        match e.channel {
            Channel::A => self.edges_a.fetch_add(1, Ordering::Relaxed),
            Channel::B => self.edges_b.fetch_add(1, Ordering::Relaxed),
        };
        match step {
            Step::Ticks(n) => self.ticks.fetch_add(n, Ordering::Relaxed),
            Step::Invalid => self.invalid.fetch_add(1, Ordering::Relaxed) as i64,
        };
    }

    /// The counts now.
    pub fn snapshot(&self) -> TickSnapshot {
        TickSnapshot {
            ticks: self.ticks.load(Ordering::Relaxed),
            edges_a: self.edges_a.load(Ordering::Relaxed),
            edges_b: self.edges_b.load(Ordering::Relaxed),
            invalid: self.invalid.load(Ordering::Relaxed),
            failed: self.failed.load(Ordering::Relaxed),
        }
    }
}

/// How often the counting thread looks at its stop flag when no edge comes.
const STOP_CHECK: Duration = Duration::from_millis(100);

/// A thread counting one encoder's edges into a shared [`TickCount`]; stopped and joined
/// when dropped.
pub struct EncoderThread {
    count: Arc<TickCount>,
    quadrature: bool,
    worker: Worker,
}

impl EncoderThread {
    /// Reads the source's levels, then counts its edges on a new thread until dropped or
    /// until the source fails (then [`TickSnapshot::failed`] is set and the error kept for
    /// [`EncoderThread::stop`]).
    pub fn spawn(mut source: Box<dyn EdgeSource>, quadrature: bool) -> std::io::Result<Self> {
        let (a, b) = source.levels()?;
        let count = Arc::new(TickCount::default());
        let c = count.clone();
        let worker = Worker::spawn("encoder", move |stop| {
            let mut decoder = Decoder::new(quadrature, a, b);
            while !stop.load(Ordering::Relaxed) {
                match source.next_edge(STOP_CHECK) {
                    Ok(Some(e)) => c.record(e, decoder.edge(e)),
                    Ok(None) => {}
                    Err(e) => {
                        c.failed.store(true, Ordering::Relaxed);
                        return Some(e);
                    }
                }
            }
            None
        })?;
        Ok(EncoderThread {
            count,
            quadrature,
            worker,
        })
    }

    /// The shared counts.
    pub fn count(&self) -> Arc<TickCount> {
        self.count.clone()
    }

    /// Whether this encoder decodes quadrature (and so knows the direction).
    pub fn quadrature(&self) -> bool {
        self.quadrature
    }

    /// Stops the thread and returns the error it stopped on, if any.
    pub fn stop(mut self) -> Option<std::io::Error> {
        self.worker.stop()
    }
}

/// The car's encoders as one [`DistanceSensor`]: the mean of the wheels' ticks over
/// `ticks_per_m`.
pub struct Encoders {
    wheels: Vec<EncoderThread>,
    ticks_per_m: f64,
}

impl Encoders {
    /// The wheels' counting threads (one or more, all single-channel or all quadrature) and
    /// ticks per metre (positive).
    pub fn new(wheels: Vec<EncoderThread>, ticks_per_m: f64) -> std::io::Result<Self> {
        let bad = |m: &str| Err(std::io::Error::new(std::io::ErrorKind::InvalidInput, m));
        if wheels.is_empty() {
            return bad("encoders: no wheel");
        }
        if wheels.iter().any(|w| w.quadrature != wheels[0].quadrature) {
            return bad("encoders: all wheels single-channel or all quadrature");
        }
        if !(ticks_per_m.is_finite() && ticks_per_m > 0.0) {
            return bad("encoders: ticks_per_m must be positive");
        }
        Ok(Encoders {
            wheels,
            ticks_per_m,
        })
    }

    /// Each wheel's counts now.
    pub fn snapshots(&self) -> Vec<TickSnapshot> {
        self.wheels.iter().map(|w| w.count.snapshot()).collect()
    }

    /// Ticks per metre.
    pub fn ticks_per_m(&self) -> f64 {
        self.ticks_per_m
    }
}

impl DistanceSensor for Encoders {
    fn travel(&self) -> Option<Travel> {
        let snaps = self.snapshots();
        if snaps.iter().any(|s| s.failed) {
            return None;
        }
        let mean = snaps.iter().map(|s| s.ticks as f64).sum::<f64>() / snaps.len() as f64;
        Some(Travel {
            metres: mean / self.ticks_per_m,
            signed: self.wheels[0].quadrature,
        })
    }
}

/// A scripted [`EdgeSource`] for tests: the given edges in order, then timeouts (or an error,
/// with `fail_at_end`). A shared counter tells how many were handed out.
pub struct ScriptedEdges {
    /// The levels at start.
    pub start: (bool, bool),
    /// The edges to give, in order.
    pub edges: std::collections::VecDeque<Edge>,
    /// Fail with an I/O error once the edges are given out.
    pub fail_at_end: bool,
    /// How many edges were handed out.
    pub given: Arc<AtomicU64>,
}

impl ScriptedEdges {
    /// The edges of a quadrature encoder turning `cycles` full cycles (4 edges each) from
    /// `00`, forward (`A` leads) or backward.
    pub fn quadrature_cycles(cycles: usize, forward: bool) -> Vec<Edge> {
        let (first, second) = if forward {
            (Channel::A, Channel::B)
        } else {
            (Channel::B, Channel::A)
        };
        let mut out = Vec::new();
        for _ in 0..cycles {
            for (channel, high) in [
                (first, true),
                (second, true),
                (first, false),
                (second, false),
            ] {
                out.push(Edge { channel, high });
            }
        }
        out
    }

    /// The edges of `pulses` pulses (rise then fall) of a single channel.
    pub fn pulses(pulses: usize) -> Vec<Edge> {
        (0..pulses)
            .flat_map(|_| {
                [true, false].map(|high| Edge {
                    channel: Channel::A,
                    high,
                })
            })
            .collect()
    }
}

impl EdgeSource for ScriptedEdges {
    fn levels(&mut self) -> std::io::Result<(bool, bool)> {
        Ok(self.start)
    }
    fn next_edge(&mut self, timeout: Duration) -> std::io::Result<Option<Edge>> {
        match self.edges.pop_front() {
            Some(e) => {
                self.given.fetch_add(1, Ordering::Relaxed);
                Ok(Some(e))
            }
            None if self.fail_at_end => Err(std::io::Error::other("the script ended")),
            None => {
                std::thread::sleep(timeout.min(Duration::from_millis(5)));
                Ok(None)
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn decode(quadrature: bool, edges: &[Edge]) -> (i64, u64) {
        let mut d = Decoder::new(quadrature, false, false);
        let (mut ticks, mut invalid) = (0, 0);
        for e in edges {
            match d.edge(*e) {
                Step::Ticks(n) => ticks += n,
                Step::Invalid => invalid += 1,
            }
        }
        (ticks, invalid)
    }

    /// 10 quadrature cycles are 40 ticks forward, -40 backward; a single channel counts its
    /// rising edges only; an edge to the level a channel already had counts nothing and is an
    /// error.
    #[test]
    fn quadrature_and_single_channel_counts() {
        let fwd = ScriptedEdges::quadrature_cycles(10, true);
        assert_eq!(decode(true, &fwd), (40, 0));
        let back = ScriptedEdges::quadrature_cycles(10, false);
        assert_eq!(decode(true, &back), (-40, 0));
        // Forward 3 cycles then back 1: 12 - 4.
        let mut both = ScriptedEdges::quadrature_cycles(3, true);
        both.extend(ScriptedEdges::quadrature_cycles(1, false));
        assert_eq!(decode(true, &both), (8, 0));
        assert_eq!(decode(false, &ScriptedEdges::pulses(25)), (25, 0));
        // Rising edges only, as the kernel gives a single channel: each is a tick.
        let rises = vec![
            Edge {
                channel: Channel::A,
                high: true
            };
            7
        ];
        assert_eq!(decode(false, &rises), (7, 0));
        // B's edges on a single-channel decoder count nothing.
        let b_only: Vec<Edge> = back
            .iter()
            .filter(|e| e.channel == Channel::B)
            .copied()
            .collect();
        assert_eq!(decode(false, &b_only), (0, 0));
        // A rises, A rises again (its fall was missed): one tick, one error; then B rises
        // from 10: forward.
        let a = |high| Edge {
            channel: Channel::A,
            high,
        };
        let b = |high| Edge {
            channel: Channel::B,
            high,
        };
        assert_eq!(decode(true, &[a(true), a(true), b(true)]), (2, 1));
        // From 01 (B high, A low) A rising is 01 → 11: backward.
        let mut d = Decoder::new(true, false, true);
        assert_eq!(d.edge(a(true)), Step::Ticks(-1));
        assert_eq!(d.edge(a(false)), Step::Ticks(1), "and back to 01");
    }

    /// The counting thread counts a scripted wheel's edges; an encoder set of two wheels
    /// gives the mean over ticks_per_m, signed for quadrature; a failed source makes the
    /// travel unknown.
    #[test]
    fn threads_count_and_encoders_average() {
        let scripted = |edges: Vec<Edge>, fail: bool| {
            let given = Arc::new(AtomicU64::new(0));
            let s = ScriptedEdges {
                start: (false, false),
                edges: edges.into(),
                fail_at_end: fail,
                given: given.clone(),
            };
            (Box::new(s) as Box<dyn EdgeSource>, given)
        };
        let (left, _) = scripted(ScriptedEdges::quadrature_cycles(25, true), true);
        let (right, _) = scripted(ScriptedEdges::quadrature_cycles(30, true), true);
        let left = EncoderThread::spawn(left, true).unwrap();
        let right = EncoderThread::spawn(right, true).unwrap();
        let (lc, rc) = (left.count(), right.count());
        // The script ends in an error: the threads stop by themselves after the last edge.
        while !(lc.snapshot().failed && rc.snapshot().failed) {
            std::thread::yield_now();
        }
        let el = left.stop().expect("the script's end");
        assert!(el.to_string().contains("script ended"));
        let _ = right.stop();
        assert_eq!(lc.snapshot().ticks, 100);
        assert_eq!(rc.snapshot().ticks, 120);
        assert_eq!(lc.snapshot().edges_a, 50);
        assert!(lc.snapshot().failed);

        let (a, given_a) = scripted(ScriptedEdges::quadrature_cycles(25, true), false);
        let (b, given_b) = scripted(ScriptedEdges::quadrature_cycles(30, true), false);
        let wheels = vec![
            EncoderThread::spawn(a, true).unwrap(),
            EncoderThread::spawn(b, true).unwrap(),
        ];
        let enc = Encoders::new(wheels, 200.0).unwrap();
        // Wait until both scripts are handed out (no clock involved: the counts decide).
        while given_a.load(Ordering::Relaxed) < 100 || given_b.load(Ordering::Relaxed) < 120 {
            std::thread::yield_now();
        }
        let mut t = enc.travel();
        while t.map(|t| t.metres) != Some(0.55) {
            std::thread::yield_now();
            t = enc.travel();
        }
        assert_eq!(
            t,
            Some(Travel {
                metres: 0.55,
                signed: true
            })
        );
        drop(enc);

        let (c, _) = scripted(ScriptedEdges::pulses(3), true);
        let single = EncoderThread::spawn(c, false).unwrap();
        let count = single.count();
        while !count.snapshot().failed {
            std::thread::yield_now();
        }
        let _ = single.stop();
        assert_eq!(count.snapshot().ticks, 3);
        let (d, _) = scripted(vec![], true);
        let failed = Encoders::new(vec![EncoderThread::spawn(d, false).unwrap()], 100.0).unwrap();
        while !failed.snapshots()[0].failed {
            std::thread::yield_now();
        }
        assert_eq!(failed.travel(), None, "a failed encoder is not a reading");
        assert!(Encoders::new(vec![], 100.0).is_err());
    }
}
