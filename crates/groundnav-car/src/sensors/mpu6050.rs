//! The InvenSense MPU-6050's gyro over I2C: its yaw rate (the Z axis).
//!
//! Registers used (MPU-6000/MPU-6050 Register Map rev. 4.2): `SMPLRT_DIV` 0x19, `CONFIG` 0x1A
//! (`DLPF_CFG`, bits 2:0), `GYRO_CONFIG` 0x1B (`FS_SEL`, bits 4:3: ±250, ±500, ±1000,
//! ±2000 °/s at 131, 65.5, 32.8, 16.4 LSB per °/s), `GYRO_ZOUT_H` 0x47 and `_L` 0x48 (a
//! big-endian two's-complement `i16`), `PWR_MGMT_1` 0x6B (0x01: awake, clocked by the X
//! gyro's PLL; it powers up asleep, 0x40), `PWR_MGMT_2` 0x6C (0: no axis on standby),
//! `WHO_AM_I` 0x75 (0x68 whatever the AD0 pin). The chip answers at 0x68 (AD0 low, as on
//! the common GY-521 board) or 0x69 (AD0 high).
//!
//! [`Mpu6050::init`] writes every register it relies on (a previous program may have changed
//! them): awake, no standby, the low-pass filter at 42 Hz (`DLPF_CFG` 3, so readings at
//! 100 Hz are not aliased), the sample divider 0 (registers refreshed at 1 kHz), the range.
//! Tested against [`FakeMpuBus`], which answers reads from a register file and a queue of
//! recorded `GYRO_ZOUT` bytes.

use crate::actuator::pca9685::{I2cBus, I2cReadBus};
use std::collections::VecDeque;
use std::time::Duration;

/// `SMPLRT_DIV`: sample rate = gyro output rate / (1 + value).
pub const SMPLRT_DIV: u8 = 0x19;
/// `CONFIG`: `DLPF_CFG` in bits 2:0.
pub const CONFIG: u8 = 0x1A;
/// `GYRO_CONFIG`: `FS_SEL` in bits 4:3.
pub const GYRO_CONFIG: u8 = 0x1B;
/// `GYRO_ZOUT_H`, then `GYRO_ZOUT_L` at 0x48.
pub const GYRO_ZOUT_H: u8 = 0x47;
/// `PWR_MGMT_1`.
pub const PWR_MGMT_1: u8 = 0x6B;
/// `PWR_MGMT_2`.
pub const PWR_MGMT_2: u8 = 0x6C;
/// `WHO_AM_I`.
pub const WHO_AM_I: u8 = 0x75;
/// What `WHO_AM_I` reads on an MPU-6050.
pub const WHO_AM_I_VALUE: u8 = 0x68;
/// `PWR_MGMT_1`: awake, clock from the X gyro's PLL.
pub const PWR_CLOCK_PLL_X: u8 = 0x01;
/// `DLPF_CFG` 3: gyro bandwidth 42 Hz, 4.8 ms delay, 1 kHz output.
pub const DLPF_42_HZ: u8 = 0x03;
/// The default 7-bit address (AD0 low).
pub const DEFAULT_ADDRESS: u16 = 0x68;
/// Gyro start-up time from sleep is 30 ms typical (datasheet §6.1); waited after waking.
const START_UP: Duration = Duration::from_millis(50);

/// The gyro's full-scale range.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum GyroRange {
    /// ±250 °/s, 131 LSB per °/s.
    Dps250,
    /// ±500 °/s, 65.5 LSB per °/s.
    Dps500,
    /// ±1000 °/s, 32.8 LSB per °/s.
    Dps1000,
    /// ±2000 °/s, 16.4 LSB per °/s.
    Dps2000,
}

impl GyroRange {
    /// The range of `dps` degrees per second (250, 500, 1000 or 2000).
    pub fn from_dps(dps: u32) -> Option<Self> {
        match dps {
            250 => Some(GyroRange::Dps250),
            500 => Some(GyroRange::Dps500),
            1000 => Some(GyroRange::Dps1000),
            2000 => Some(GyroRange::Dps2000),
            _ => None,
        }
    }

    /// `FS_SEL` (0..=3).
    pub fn fs_sel(self) -> u8 {
        match self {
            GyroRange::Dps250 => 0,
            GyroRange::Dps500 => 1,
            GyroRange::Dps1000 => 2,
            GyroRange::Dps2000 => 3,
        }
    }

    /// Counts per degree per second.
    pub fn lsb_per_dps(self) -> f64 {
        [131.0, 65.5, 32.8, 16.4][usize::from(self.fs_sel())]
    }

    /// Radians per second of one count.
    pub fn rad_s_per_lsb(self) -> f64 {
        1f64.to_radians() / self.lsb_per_dps()
    }
}

/// An MPU-6050 on a bus.
pub struct Mpu6050<B: I2cReadBus> {
    bus: B,
    range: GyroRange,
}

impl<B: I2cReadBus> Mpu6050<B> {
    /// Checks `WHO_AM_I`, then wakes the chip and sets it up for `range` (the register
    /// writes above), then waits for the gyro to start. A chip that is not an MPU-6050 is
    /// refused with the value it gave.
    pub fn init(mut bus: B, range: GyroRange) -> std::io::Result<Self> {
        let who = read_register(&mut bus, WHO_AM_I)?;
        if who != WHO_AM_I_VALUE {
            return Err(std::io::Error::new(
                std::io::ErrorKind::InvalidData,
                format!(
                    "WHO_AM_I (0x75) reads 0x{who:02x}, not the MPU-6050's 0x68: another chip \
                     answers at that address"
                ),
            ));
        }
        bus.write(&[PWR_MGMT_1, PWR_CLOCK_PLL_X])?;
        bus.write(&[PWR_MGMT_2, 0x00])?;
        bus.write(&[SMPLRT_DIV, 0x00])?;
        bus.write(&[CONFIG, DLPF_42_HZ])?;
        bus.write(&[GYRO_CONFIG, range.fs_sel() << 3])?;
        std::thread::sleep(START_UP);
        Ok(Mpu6050 { bus, range })
    }

    /// The range in use.
    pub fn range(&self) -> GyroRange {
        self.range
    }

    /// The bus (tests read what was written).
    pub fn bus(&self) -> &B {
        &self.bus
    }

    /// The Z axis's raw rate (counts; positive: counter-clockwise seen from the chip's top).
    pub fn read_z_raw(&mut self) -> std::io::Result<i16> {
        let mut b = [0u8; 2];
        self.bus.write_read(&[GYRO_ZOUT_H], &mut b)?;
        Ok(i16::from_be_bytes(b))
    }
}

/// Reads one register.
pub fn read_register(bus: &mut impl I2cReadBus, register: u8) -> std::io::Result<u8> {
    let mut b = [0u8];
    bus.write_read(&[register], &mut b)?;
    Ok(b[0])
}

/// A fake MPU-6050 for tests: a register file written by writes (address then data,
/// auto-incremented), read by `write_read`; reads of `GYRO_ZOUT_H` take the next recorded
/// pair of bytes from `zout` (the last one repeats when it runs out).
#[derive(Debug, Clone)]
pub struct FakeMpuBus {
    /// The register file.
    pub registers: [u8; 128],
    /// Every write, in order.
    pub writes: Vec<Vec<u8>>,
    /// Recorded `GYRO_ZOUT_H`, `GYRO_ZOUT_L` bytes, one pair per read.
    pub zout: VecDeque<[u8; 2]>,
}

impl FakeMpuBus {
    /// A chip as it powers up (`PWR_MGMT_1` 0x40: asleep; `WHO_AM_I` 0x68) that will give
    /// the recorded `zout` readings.
    pub fn new(zout: impl IntoIterator<Item = [u8; 2]>) -> Self {
        let mut registers = [0u8; 128];
        registers[usize::from(PWR_MGMT_1)] = 0x40;
        registers[usize::from(WHO_AM_I)] = WHO_AM_I_VALUE;
        FakeMpuBus {
            registers,
            writes: Vec::new(),
            zout: zout.into_iter().collect(),
        }
    }
}

impl I2cBus for FakeMpuBus {
    fn write(&mut self, bytes: &[u8]) -> std::io::Result<()> {
        self.writes.push(bytes.to_vec());
        if let Some((&reg, data)) = bytes.split_first() {
            for (i, b) in data.iter().enumerate() {
                if let Some(r) = self.registers.get_mut(usize::from(reg) + i) {
                    *r = *b;
                }
            }
        }
        Ok(())
    }
}

impl I2cReadBus for FakeMpuBus {
    fn write_read(&mut self, write: &[u8], read: &mut [u8]) -> std::io::Result<()> {
        let reg = *write
            .first()
            .ok_or_else(|| std::io::Error::other("no register address"))?;
        if reg == GYRO_ZOUT_H && read.len() == 2 {
            let pair = if self.zout.len() > 1 {
                self.zout.pop_front()
            } else {
                self.zout.front().copied()
            };
            read.copy_from_slice(&pair.unwrap_or([0, 0]));
            return Ok(());
        }
        for (i, b) in read.iter_mut().enumerate() {
            *b = self
                .registers
                .get(usize::from(reg) + i)
                .copied()
                .ok_or_else(|| std::io::Error::other("read past the register file"))?;
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The datasheet's scales: ±500 °/s is FS_SEL 1 (0x08 in GYRO_CONFIG) at 65.5 LSB/(°/s).
    #[test]
    fn ranges_and_scales() {
        let r = GyroRange::from_dps(500).unwrap();
        assert_eq!(r.fs_sel() << 3, 0x08);
        assert_eq!(r.lsb_per_dps(), 65.5);
        assert_eq!(GyroRange::from_dps(2000).unwrap().fs_sel() << 3, 0x18);
        assert_eq!(GyroRange::from_dps(250).unwrap().lsb_per_dps(), 131.0);
        assert!(GyroRange::from_dps(300).is_none());
        // 131 counts at ±250 °/s are 1 °/s.
        let one = 131.0 * GyroRange::Dps250.rad_s_per_lsb();
        assert!((one - 1f64.to_radians()).abs() < 1e-15);
    }

    /// `init` reads WHO_AM_I then writes the set-up registers in order; a reading is the
    /// big-endian i16 at 0x47 (0xF0 0x60 is -4000).
    #[test]
    fn init_writes_the_register_sequence_and_reads_z() {
        let bus = FakeMpuBus::new([[0x0F, 0x5A], [0xF0, 0x60]]);
        let mut mpu = Mpu6050::init(bus, GyroRange::Dps1000).unwrap();
        assert_eq!(
            mpu.bus().writes,
            vec![
                vec![0x6B, 0x01],
                vec![0x6C, 0x00],
                vec![0x19, 0x00],
                vec![0x1A, 0x03],
                vec![0x1B, 0x10],
            ]
        );
        assert_eq!(mpu.bus().registers[0x6B], 0x01, "awake");
        assert_eq!(mpu.read_z_raw().unwrap(), 3930);
        assert_eq!(mpu.read_z_raw().unwrap(), -4000);
        assert_eq!(mpu.read_z_raw().unwrap(), -4000, "the last reading repeats");
        assert_eq!(mpu.range(), GyroRange::Dps1000);
    }

    /// Another chip at the address (an MPU-9250 reads 0x71) is refused with its value.
    #[test]
    fn another_chip_is_refused_in_words() {
        let mut bus = FakeMpuBus::new([]);
        bus.registers[usize::from(WHO_AM_I)] = 0x71;
        let e = Mpu6050::init(bus, GyroRange::Dps500).err().unwrap();
        assert!(e.to_string().contains("reads 0x71"), "{e}");
    }
}
