//! Raspberry Pi GPIO outputs through `rppal` (feature `gpio`): H-bridge direction pins and the
//! Robot HAT's MCU reset.

use super::board::DigitalPins;
use rppal::gpio::{Gpio, OutputPin};
use std::collections::BTreeMap;

/// The Pi's GPIO pins (BCM numbers), each claimed as an output the first time it is set.
pub struct RppalPins {
    gpio: Gpio,
    outputs: BTreeMap<u8, OutputPin>,
}

impl RppalPins {
    /// Opens the GPIO controller (`/dev/gpiomem`; the user must be in group `gpio`).
    pub fn open() -> std::io::Result<Self> {
        let gpio = Gpio::new().map_err(|e| std::io::Error::other(format!("GPIO: {e}")))?;
        Ok(RppalPins {
            gpio,
            outputs: BTreeMap::new(),
        })
    }
}

impl DigitalPins for RppalPins {
    fn set_pin(&mut self, pin: u8, high: bool) -> std::io::Result<()> {
        if !self.outputs.contains_key(&pin) {
            let p = self
                .gpio
                .get(pin)
                .map_err(|e| std::io::Error::other(format!("GPIO {pin}: {e}")))?
                .into_output_low();
            self.outputs.insert(pin, p);
        }
        let p = self.outputs.get_mut(&pin).expect("claimed just above");
        if high {
            p.set_high();
        } else {
            p.set_low();
        }
        Ok(())
    }
}
