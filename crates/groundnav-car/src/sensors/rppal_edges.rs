//! The Pi's GPIO inputs as an [`EdgeSource`] (feature `gpio`): `rppal`'s synchronous
//! interrupts, which read the kernel's edge events from the GPIO character device.
//!
//! One encoder's channels are polled together by one thread (never one channel alone:
//! `rppal` keeps one pending event per pin and a poll of a single pin could overwrite the
//! other's). The events found at one wake-up are sorted by their kernel timestamps before
//! they are decoded, so the order of `A` and `B` edges (the direction) survives a wake-up
//! that finds both.

use super::config::Pull;
use super::encoder::{Channel, Edge, EdgeSource};
use rppal::gpio::{Gpio, InputPin, Trigger};
use std::collections::VecDeque;
use std::time::Duration;

/// One encoder's input pins with edge interrupts armed.
pub struct RppalEdges {
    gpio: Gpio,
    a: InputPin,
    b: Option<InputPin>,
    pending: VecDeque<(Duration, Edge)>,
}

fn gpio_err(what: String) -> impl FnOnce(rppal::gpio::Error) -> std::io::Error {
    move |e| std::io::Error::other(format!("{what}: {e}"))
}

impl RppalEdges {
    /// Claims BCM pin `a` (and `b` for quadrature) as inputs with `pull`, and arms their
    /// interrupts: rising edges of `a` alone, both edges of both for quadrature; `debounce`
    /// drops edges closer than that to the previous one (the kernel's debounce).
    pub fn open(
        a: u8,
        b: Option<u8>,
        pull: Pull,
        debounce: Option<Duration>,
    ) -> std::io::Result<Self> {
        let gpio = Gpio::new().map_err(gpio_err("GPIO (is the user in group gpio?)".into()))?;
        let claim = |pin: u8| -> std::io::Result<InputPin> {
            let p = gpio.get(pin).map_err(gpio_err(format!("GPIO {pin}")))?;
            Ok(match pull {
                Pull::Up => p.into_input_pullup(),
                Pull::Down => p.into_input_pulldown(),
                Pull::Off => p.into_input(),
            })
        };
        let mut pa = claim(a)?;
        let mut pb = b.map(claim).transpose()?;
        let trigger = if pb.is_some() {
            Trigger::Both
        } else {
            Trigger::RisingEdge
        };
        pa.set_interrupt(trigger, debounce)
            .map_err(gpio_err(format!("GPIO {a} interrupt")))?;
        if let (Some(p), Some(n)) = (pb.as_mut(), b) {
            p.set_interrupt(Trigger::Both, debounce)
                .map_err(gpio_err(format!("GPIO {n} interrupt")))?;
        }
        Ok(RppalEdges {
            gpio,
            a: pa,
            b: pb,
            pending: VecDeque::new(),
        })
    }

    fn poll(&self, timeout: Duration) -> std::io::Result<Option<(Duration, Edge)>> {
        let mut pins: Vec<&InputPin> = vec![&self.a];
        pins.extend(self.b.as_ref());
        let got = self
            .gpio
            .poll_interrupts(&pins, false, Some(timeout))
            .map_err(gpio_err("GPIO interrupt poll".into()))?;
        Ok(got.map(|(pin, event)| {
            let channel = if pin.pin() == self.a.pin() {
                Channel::A
            } else {
                Channel::B
            };
            let high = event.trigger == Trigger::RisingEdge;
            (event.timestamp, Edge { channel, high })
        }))
    }
}

impl EdgeSource for RppalEdges {
    fn levels(&mut self) -> std::io::Result<(bool, bool)> {
        Ok((
            self.a.is_high(),
            self.b.as_ref().is_some_and(|p| p.is_high()),
        ))
    }

    fn next_edge(&mut self, timeout: Duration) -> std::io::Result<Option<Edge>> {
        if let Some((_, e)) = self.pending.pop_front() {
            return Ok(Some(e));
        }
        let Some(first) = self.poll(timeout)? else {
            return Ok(None);
        };
        // Everything else already waiting, in the kernel's time order.
        let mut batch = vec![first];
        while batch.len() < 64
            && let Some(more) = self.poll(Duration::ZERO)?
        {
            batch.push(more);
        }
        batch.sort_by_key(|(t, _)| *t);
        self.pending.extend(batch);
        Ok(self.pending.pop_front().map(|(_, e)| e))
    }
}
