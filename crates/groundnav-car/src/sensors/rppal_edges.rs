//! The Pi's GPIO inputs as [`EdgeSource`]s (feature `gpio`): `rppal`'s synchronous
//! interrupts, which read the kernel's edge events from the GPIO character device.
//!
//! All the encoders' pins are polled together by one thread, which hands each wheel its
//! edges through a channel ([`RppalEdges`] is one wheel's end). One poller, because `rppal`
//! keeps one pending event per pin in an event loop shared by every pin of the process: two
//! threads polling their own pins would overwrite each other's pending events and lose edges.
//! The events found at one wake-up are sorted by their kernel timestamps before they are
//! handed out, so the order of a quadrature pair's `A` and `B` edges (the direction)
//! survives a wake-up that finds both.

use super::config::Pull;
use super::encoder::{Channel, Edge, EdgeSource};
use rppal::gpio::{Gpio, InputPin, Trigger};
use std::sync::mpsc::{Receiver, RecvTimeoutError, Sender, channel};
use std::sync::{Arc, Mutex};
use std::time::Duration;

/// How often the poller looks whether its wheels are still wanted when no edge comes.
const IDLE_CHECK: Duration = Duration::from_millis(100);
/// Most events gathered from one wake-up before they are sorted and handed out.
const BATCH: usize = 64;

/// One wheel's edges, from the shared poller.
pub struct RppalEdges {
    levels: (bool, bool),
    rx: Receiver<Edge>,
    /// Why the poller stopped, once it has.
    stopped: Arc<Mutex<Option<String>>>,
    /// Held while this wheel is wanted; the poller ends when no wheel holds it.
    _alive: Arc<()>,
}

fn gpio_err(what: String) -> impl FnOnce(rppal::gpio::Error) -> std::io::Error {
    move |e| std::io::Error::other(format!("{what}: {e}"))
}

/// A claimed pin: which wheel and channel it is.
struct Input {
    pin: InputPin,
    wheel: usize,
    channel: Channel,
}

/// Claims every wheel's pins (BCM `a`, and `b` for quadrature) as inputs with `pull`, arms
/// their interrupts (rising edges of a single channel, both edges of a quadrature pair;
/// `debounce` drops edges closer than that to the previous one), and starts the poller.
pub fn open_wheels(
    wheels: &[(u8, Option<u8>)],
    pull: Pull,
    debounce: Option<Duration>,
) -> std::io::Result<Vec<RppalEdges>> {
    let gpio = Gpio::new().map_err(gpio_err("GPIO (is the user in group gpio?)".into()))?;
    let mut inputs = Vec::new();
    for (wheel, &(a, b)) in wheels.iter().enumerate() {
        let trigger = if b.is_some() {
            Trigger::Both
        } else {
            Trigger::RisingEdge
        };
        for (n, channel) in std::iter::once((a, Channel::A)).chain(b.map(|b| (b, Channel::B))) {
            let p = gpio.get(n).map_err(gpio_err(format!("GPIO {n}")))?;
            let mut pin = match pull {
                Pull::Up => p.into_input_pullup(),
                Pull::Down => p.into_input_pulldown(),
                Pull::Off => p.into_input(),
            };
            pin.set_interrupt(trigger, debounce)
                .map_err(gpio_err(format!("GPIO {n} interrupt")))?;
            inputs.push(Input {
                pin,
                wheel,
                channel,
            });
        }
    }
    let alive = Arc::new(());
    let stopped = Arc::new(Mutex::new(None));
    let mut senders = Vec::new();
    let mut out = Vec::new();
    for wheel in 0..wheels.len() {
        let level = |c: Channel| {
            inputs
                .iter()
                .any(|i| i.wheel == wheel && i.channel == c && i.pin.is_high())
        };
        let (tx, rx) = channel();
        senders.push(tx);
        out.push(RppalEdges {
            levels: (level(Channel::A), level(Channel::B)),
            rx,
            stopped: stopped.clone(),
            _alive: alive.clone(),
        });
    }
    let watch = Arc::downgrade(&alive);
    drop(alive);
    let why = stopped.clone();
    std::thread::Builder::new()
        .name("encoders".into())
        .spawn(move || {
            let end = poll_forever(&gpio, &inputs, &senders, || watch.strong_count() > 0);
            if let Ok(mut w) = why.lock() {
                *w = Some(end);
            }
        })?;
    Ok(out)
}

/// Polls every input, handing edges to their wheels in time order, while `wanted()`; returns
/// why it stopped.
fn poll_forever(
    gpio: &Gpio,
    inputs: &[Input],
    senders: &[Sender<Edge>],
    wanted: impl Fn() -> bool,
) -> String {
    let pins: Vec<&InputPin> = inputs.iter().map(|i| &i.pin).collect();
    let poll = |timeout| gpio.poll_interrupts(&pins, false, Some(timeout));
    while wanted() {
        let mut batch = Vec::new();
        let mut timeout = IDLE_CHECK;
        while batch.len() < BATCH {
            match poll(timeout) {
                Ok(Some((pin, event))) => {
                    if let Some(i) = inputs.iter().find(|i| i.pin.pin() == pin.pin()) {
                        let high = event.trigger == Trigger::RisingEdge;
                        let edge = Edge {
                            channel: i.channel,
                            high,
                        };
                        batch.push((event.timestamp, i.wheel, edge));
                    }
                    // Everything else already waiting, without waiting for more.
                    timeout = Duration::ZERO;
                }
                Ok(None) => break,
                Err(e) => return format!("GPIO interrupt poll: {e}"),
            }
        }
        batch.sort_by_key(|(t, _, _)| *t);
        for (_, wheel, edge) in batch {
            // A wheel no longer read: its edges are dropped.
            let _ = senders[wheel].send(edge);
        }
    }
    "no wheel is read any more".into()
}

impl EdgeSource for RppalEdges {
    fn levels(&mut self) -> std::io::Result<(bool, bool)> {
        Ok(self.levels)
    }

    fn next_edge(&mut self, timeout: Duration) -> std::io::Result<Option<Edge>> {
        match self.rx.recv_timeout(timeout) {
            Ok(e) => Ok(Some(e)),
            Err(RecvTimeoutError::Timeout) => Ok(None),
            Err(RecvTimeoutError::Disconnected) => {
                let why = self.stopped.lock().ok().and_then(|w| w.clone());
                Err(std::io::Error::other(format!(
                    "the GPIO poller stopped: {}",
                    why.unwrap_or_else(|| "unknown".into())
                )))
            }
        }
    }
}
