//! What a car's actuator needs from its hardware: a PWM board ([`PwmBoard`]: the PCA9685, the
//! PiCar-X Robot HAT's MCU) and, for motor drivers whose direction inputs hang on the
//! computer's own pins, digital outputs ([`DigitalPins`]: Raspberry Pi GPIO through `rppal`,
//! feature `gpio`). [`super::car::CarActuator`] drives any board through these traits; the
//! fakes here record what was asked, for tests.

/// What a PWM channel is used for: a board whose channels share timers (the Robot HAT) sets
/// each timer's frequency by it.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ChannelUse {
    /// A servo or ESC: 50 Hz pulses, set in microseconds.
    Servo,
    /// A motor driver's speed input: a duty cycle at the board's motor frequency.
    Motor,
}

/// A board of numbered PWM outputs.
pub trait PwmBoard: Send {
    /// Prepares `channel` for `usage` before it is first set (a board with one frequency for
    /// all channels does nothing). Fails when the board cannot serve that use on that channel.
    fn prepare(&mut self, channel: u8, usage: ChannelUse) -> std::io::Result<()>;
    /// Sets a servo channel to pulses of `pulse_us` microseconds.
    fn set_pulse_us(&mut self, channel: u8, pulse_us: f64) -> std::io::Result<()>;
    /// Sets a motor channel's duty cycle, 0..=1 (clamped).
    fn set_duty(&mut self, channel: u8, duty: f64) -> std::io::Result<()>;
    /// Sets a channel fully on or off (a digital output, e.g. an H-bridge direction input wired
    /// to the board).
    fn set_digital(&mut self, channel: u8, high: bool) -> std::io::Result<()>;
}

/// Digital outputs of the computer itself, by BCM GPIO number on a Raspberry Pi.
pub trait DigitalPins: Send {
    /// Drives `pin` high or low (claiming it as an output the first time).
    fn set_pin(&mut self, pin: u8, high: bool) -> std::io::Result<()>;
}

impl<P: DigitalPins + ?Sized> DigitalPins for Box<P> {
    fn set_pin(&mut self, pin: u8, high: bool) -> std::io::Result<()> {
        (**self).set_pin(pin, high)
    }
}

/// A fake set of pins that records every level set, in order, for tests.
#[derive(Debug, Default, Clone)]
pub struct RecordingPins {
    /// Every `(pin, high)` set.
    pub sets: Vec<(u8, bool)>,
}

impl DigitalPins for RecordingPins {
    fn set_pin(&mut self, pin: u8, high: bool) -> std::io::Result<()> {
        self.sets.push((pin, high));
        Ok(())
    }
}

/// A shared handle to [`RecordingPins`], so a test keeps reading what an actuator that owns
/// the pins set.
#[derive(Debug, Default, Clone)]
pub struct SharedPins(pub std::sync::Arc<std::sync::Mutex<RecordingPins>>);

impl SharedPins {
    /// Every `(pin, high)` set so far.
    pub fn sets(&self) -> Vec<(u8, bool)> {
        self.0.lock().map(|p| p.sets.clone()).unwrap_or_default()
    }
}

impl DigitalPins for SharedPins {
    fn set_pin(&mut self, pin: u8, high: bool) -> std::io::Result<()> {
        self.0
            .lock()
            .map_err(|_| std::io::Error::other("pins lock poisoned"))?
            .set_pin(pin, high)
    }
}

/// Resets a board's MCU by holding `pin` low for 10 ms, then high, then waiting 10 ms for it to
/// start (the Robot HAT's `utils.reset_mcu`).
pub fn reset_mcu(pins: &mut dyn DigitalPins, pin: u8) -> std::io::Result<()> {
    pins.set_pin(pin, false)?;
    std::thread::sleep(std::time::Duration::from_millis(10));
    pins.set_pin(pin, true)?;
    std::thread::sleep(std::time::Duration::from_millis(10));
    Ok(())
}
