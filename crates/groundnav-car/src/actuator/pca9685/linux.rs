//! The real I2C bus: `/dev/i2c-N` with the `I2C_SLAVE` ioctl (Linux `i2c-dev`); register
//! reads with `I2C_RDWR` (a write and a read with a repeated start between them).

use super::{I2cBus, I2cReadBus};
use std::fs::{File, OpenOptions};
use std::io::Write;
use std::os::fd::AsRawFd;
use std::path::PathBuf;

/// `I2C_SLAVE` from `<linux/i2c-dev.h>`: set the address of the device to talk to.
const I2C_SLAVE: libc::c_ulong = 0x0703;
/// `I2C_RDWR` from `<linux/i2c-dev.h>`: a combined transaction of several messages.
const I2C_RDWR: libc::c_ulong = 0x0707;
/// `I2C_M_RD` from `<linux/i2c.h>`: the message is a read.
const I2C_M_RD: u16 = 0x0001;

/// `struct i2c_msg` from `<linux/i2c.h>`.
#[repr(C)]
struct I2cMsg {
    addr: u16,
    flags: u16,
    len: u16,
    buf: *mut u8,
}

/// `struct i2c_rdwr_ioctl_data` from `<linux/i2c-dev.h>`.
#[repr(C)]
struct I2cRdwrData {
    msgs: *mut I2cMsg,
    nmsgs: u32,
}

/// A device at one address of a Linux I2C bus.
pub struct LinuxI2c {
    file: File,
    path: PathBuf,
    address: u16,
}

impl LinuxI2c {
    /// Opens `/dev/i2c-{bus}` and selects the 7-bit `address`.
    pub fn open(bus: u32, address: u16) -> std::io::Result<Self> {
        let path = PathBuf::from(format!("/dev/i2c-{bus}"));
        let file = OpenOptions::new()
            .read(true)
            .write(true)
            .open(&path)
            .map_err(|e| std::io::Error::new(e.kind(), format!("{}: {e}", path.display())))?;
        // SAFETY: I2C_SLAVE takes the address as an integer argument; the fd is open and owned.
        let rc = unsafe {
            libc::ioctl(
                file.as_raw_fd(),
                I2C_SLAVE as _,
                libc::c_ulong::from(address),
            )
        };
        if rc < 0 {
            let e = std::io::Error::last_os_error();
            return Err(std::io::Error::new(
                e.kind(),
                format!("{}: I2C_SLAVE 0x{address:02x}: {e}", path.display()),
            ));
        }
        Ok(LinuxI2c {
            file,
            path,
            address,
        })
    }
}

impl I2cBus for LinuxI2c {
    fn write(&mut self, bytes: &[u8]) -> std::io::Result<()> {
        let n = self.file.write(bytes)?;
        if n != bytes.len() {
            return Err(std::io::Error::other(format!(
                "{}: short I2C write ({n} of {} bytes)",
                self.path.display(),
                bytes.len()
            )));
        }
        Ok(())
    }
}

impl I2cReadBus for LinuxI2c {
    fn write_read(&mut self, write: &[u8], read: &mut [u8]) -> std::io::Result<()> {
        let too_long = |n: usize| {
            u16::try_from(n).map_err(|_| std::io::Error::other("I2C message over 64 KiB"))
        };
        let mut out = write.to_vec();
        let mut msgs = [
            I2cMsg {
                addr: self.address,
                flags: 0,
                len: too_long(out.len())?,
                buf: out.as_mut_ptr(),
            },
            I2cMsg {
                addr: self.address,
                flags: I2C_M_RD,
                len: too_long(read.len())?,
                buf: read.as_mut_ptr(),
            },
        ];
        let mut data = I2cRdwrData {
            msgs: msgs.as_mut_ptr(),
            nmsgs: 2,
        };
        // SAFETY: I2C_RDWR reads `nmsgs` messages from `msgs`, each buffer valid for `len`
        // bytes (`out` and `read` outlive the call); the fd is open and owned.
        let rc = unsafe { libc::ioctl(self.file.as_raw_fd(), I2C_RDWR as _, &mut data) };
        if rc < 0 {
            let e = std::io::Error::last_os_error();
            return Err(std::io::Error::new(
                e.kind(),
                format!(
                    "{}: I2C read at 0x{:02x}: {e}",
                    self.path.display(),
                    self.address
                ),
            ));
        }
        Ok(())
    }
}
