//! The car's config file (`--config car.json`): which board drives it and how it is wired
//! (one of `pca9685` or `robot_hat`, [`Pca9685Config`]'s fields), and the camera's calibration
//! (`camera`, [`CameraCalibration`]), which goes into the hello in place of the mission file's
//! intrinsics and distortion; and the motion sensors when fitted (`encoders`, `gyro`:
//! [`crate::sensors::config`]), whose readings replace the commanded motion in the odometry.
//!
//! ```json
//! {"robot_hat": {"steering": {..}, "throttle": {"kind": "dir_pins", ..}, "reset_gpio": 5},
//!  "camera": {"width": 640, "height": 480, "fx": 505.1, "fy": 504.8, "cx": 318.2, "cy": 243.9,
//!             "distortion": [-0.31, 0.11, 0.0004, -0.0002, -0.018]}}
//! ```

use crate::actuator::ActuatorError;
use crate::actuator::pca9685::Pca9685Config;
use crate::sensors::config::{EncoderConfig, GyroConfig};
use serde::Deserialize;
use std::path::Path;

/// The Robot HAT section's default address when the file gives none (0x14).
const ROBOT_HAT_ADDRESS: u16 = 0x14;

/// Which PWM board the car has.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Board {
    /// An NXP PCA9685 (SunFounder PiCar-V, Adafruit servo boards, Donkey Car).
    Pca9685,
    /// The SunFounder Robot HAT's MCU (PiCar-X).
    RobotHat,
}

/// The camera's intrinsics from a calibration (see the car README's "Calibrating the camera"),
/// pixels at `width` x `height`.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CameraCalibration {
    /// Image width the calibration was made at, pixels.
    pub width: u32,
    /// Image height, pixels.
    pub height: u32,
    /// Focal length along x, pixels.
    pub fx: f64,
    /// Focal length along y, pixels.
    pub fy: f64,
    /// Principal point x, pixels.
    pub cx: f64,
    /// Principal point y, pixels.
    pub cy: f64,
    /// OpenCV's distortion coefficients `[k1, k2, p1, p2, k3]` (radial and tangential), as
    /// `calibrateCamera` gives them; sent in the hello as the radial–tangential model.
    #[serde(default)]
    pub distortion: Option<Vec<f64>>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct File {
    #[serde(default)]
    pca9685: Option<serde_json::Value>,
    #[serde(default)]
    robot_hat: Option<serde_json::Value>,
    #[serde(default)]
    camera: Option<CameraCalibration>,
    #[serde(default)]
    encoders: Option<EncoderConfig>,
    #[serde(default)]
    gyro: Option<GyroConfig>,
}

/// A parsed and checked config file.
#[derive(Debug, Clone, PartialEq)]
pub struct CarConfig {
    /// The board and its wiring, when the file has a board section.
    pub board: Option<(Board, Pca9685Config)>,
    /// The camera's calibration, when the file has one.
    pub camera: Option<CameraCalibration>,
    /// Wheel encoders, when fitted.
    pub encoders: Option<EncoderConfig>,
    /// A gyro (MPU-6050), when fitted.
    pub gyro: Option<GyroConfig>,
}

fn bad(msg: impl Into<String>) -> ActuatorError {
    ActuatorError::Config(msg.into())
}

fn drive(mut v: serde_json::Value, board: Board) -> Result<Pca9685Config, ActuatorError> {
    if board == Board::RobotHat
        && let Some(obj) = v.as_object_mut()
    {
        obj.entry("address").or_insert(ROBOT_HAT_ADDRESS.into());
    }
    let cfg: Pca9685Config = serde_json::from_value(v).map_err(|e| bad(e.to_string()))?;
    cfg.validate()?;
    Ok(cfg)
}

impl CarConfig {
    /// Reads and checks a config file.
    pub fn load(path: &Path) -> Result<Self, ActuatorError> {
        let text =
            std::fs::read_to_string(path).map_err(|e| bad(format!("{}: {e}", path.display())))?;
        Self::parse(&text).map_err(|e| bad(format!("{}: {e}", path.display())))
    }

    /// Parses and checks the text of a config file: at most one board section; the camera's
    /// sizes and focal lengths positive, its principal point inside the image, five distortion
    /// coefficients when given.
    pub fn parse(text: &str) -> Result<Self, ActuatorError> {
        let f: File = serde_json::from_str(text).map_err(|e| bad(e.to_string()))?;
        let board = match (f.pca9685, f.robot_hat) {
            (Some(_), Some(_)) => return Err(bad("both pca9685 and robot_hat: keep one board")),
            (Some(v), None) => Some((Board::Pca9685, drive(v, Board::Pca9685)?)),
            (None, Some(v)) => Some((Board::RobotHat, drive(v, Board::RobotHat)?)),
            (None, None) => None,
        };
        if let Some(c) = &f.camera {
            let positive = |v: f64| v.is_finite() && v > 0.0;
            if c.width == 0 || c.height == 0 || !positive(c.fx) || !positive(c.fy) {
                return Err(bad("camera: width, height, fx and fy must be positive"));
            }
            if !(0.0..=f64::from(c.width)).contains(&c.cx)
                || !(0.0..=f64::from(c.height)).contains(&c.cy)
            {
                return Err(bad(
                    "camera: the principal point (cx, cy) is outside the image",
                ));
            }
            if let Some(d) = &c.distortion
                && (d.len() != 5 || d.iter().any(|k| !k.is_finite()))
            {
                return Err(bad(
                    "camera.distortion: expected five finite numbers [k1, k2, p1, p2, k3]",
                ));
            }
        }
        if let Some(e) = &f.encoders {
            e.validate().map_err(bad)?;
            let board_pins = board.as_ref().map_or_else(Vec::new, |(_, cfg)| {
                let mut pins = cfg.throttle.gpio_pins();
                pins.extend(cfg.reset_gpio);
                pins
            });
            if let Some(p) = e.gpio_pins().iter().find(|p| board_pins.contains(p)) {
                return Err(bad(format!(
                    "encoders: GPIO {p} is also one of the board's pins"
                )));
            }
        }
        if let Some(g) = &f.gyro {
            g.validate().map_err(bad)?;
        }
        Ok(CarConfig {
            board,
            camera: f.camera,
            encoders: f.encoders,
            gyro: f.gyro,
        })
    }

    /// Puts the calibration into the hello's camera: the intrinsics, and the distortion as
    /// the radial–tangential model when the file gives one (none: the mission file's
    /// distortion, if any, stays). The mission file's mount (`height_m`, `pitch_rad`) stays.
    /// Refused when the sizes differ: a calibration belongs to one image size.
    pub fn apply_camera(
        &self,
        camera: &mut groundnav_protocol::CameraSpec,
    ) -> Result<(), ActuatorError> {
        let Some(c) = &self.camera else {
            return Ok(());
        };
        if (c.width, c.height) != (camera.width, camera.height) {
            return Err(bad(format!(
                "camera: calibrated at {}x{} but the mission's camera is {}x{}: calibrate at \
                 the size the car streams, or set the mission's camera to {}x{}",
                c.width, c.height, camera.width, camera.height, c.width, c.height
            )));
        }
        camera.fx = c.fx;
        camera.fy = c.fy;
        camera.cx = c.cx;
        camera.cy = c.cy;
        if let Some(&[k1, k2, p1, p2, k3]) = c.distortion.as_deref() {
            camera.distortion = Some(groundnav_protocol::LensDistortion::radial_tangential(
                k1, k2, p1, p2, k3,
            ));
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const HAT: &str = r#"{"robot_hat": {
        "steering": {"channel": 2, "centre_us": 1500, "left_us": 1833, "right_us": 1167, "max_steer_rad": 0.52},
        "pan": {"channel": 0, "centre_us": 1500, "left_us": 2500, "right_us": 500, "max_pan_rad": 1.5},
        "throttle": {"kind": "dir_pins", "max_duty": 0.8, "max_speed_m_s": 0.6, "motors": [
            {"pwm_channel": 13, "dir_gpio": 23, "forward_high": false},
            {"pwm_channel": 12, "dir_gpio": 24, "forward_high": true}]},
        "reset_gpio": 5},
      "camera": {"width": 640, "height": 480, "fx": 505.1, "fy": 504.8, "cx": 318.2, "cy": 243.9,
                 "distortion": [-0.31, 0.11, 0.0004, -0.0002, -0.018]}}"#;

    #[test]
    fn a_robot_hat_file_parses_with_its_default_address_and_the_camera() {
        let c = CarConfig::parse(HAT).unwrap();
        let (board, drive) = c.board.clone().unwrap();
        assert_eq!(board, Board::RobotHat);
        assert_eq!(drive.address, 0x14);
        assert_eq!(drive.reset_gpio, Some(5));
        assert_eq!(drive.throttle.gpio_pins(), vec![23, 24]);
        // Parsed, not built field by field: the protocol's camera may gain fields.
        let mut cam: groundnav_protocol::CameraSpec = serde_json::from_str(
            r#"{"width":640,"height":480,"fx":532,"fy":532,"cx":320,"cy":240,
                "height_m":0.1,"pitch_rad":0.1}"#,
        )
        .unwrap();
        c.apply_camera(&mut cam).unwrap();
        assert_eq!(
            (cam.fx, cam.fy, cam.cx, cam.cy),
            (505.1, 504.8, 318.2, 243.9)
        );
        assert_eq!(
            cam.distortion,
            Some(groundnav_protocol::LensDistortion::radial_tangential(
                -0.31, 0.11, 0.0004, -0.0002, -0.018
            ))
        );
        // In the hello's JSON as the protocol names it.
        let json = serde_json::to_value(cam).unwrap();
        assert_eq!(json["distortion"]["model"], "radial_tangential");
        assert_eq!(json["distortion"]["p1"], 0.0004);
        assert_eq!((cam.height_m, cam.pitch_rad), (0.1, 0.1), "the mount stays");
        cam.width = 320;
        assert!(
            c.apply_camera(&mut cam)
                .unwrap_err()
                .to_string()
                .contains("640x480")
        );
    }

    #[test]
    fn bad_files_are_refused_with_the_reason() {
        let err = |text: &str| CarConfig::parse(text).unwrap_err().to_string();
        let v: serde_json::Value = serde_json::from_str(HAT).unwrap();
        let with = |path: &[&str], x: serde_json::Value| {
            let mut b = v.clone();
            let mut cur = &mut b;
            for p in &path[..path.len() - 1] {
                cur = &mut cur[*p];
            }
            cur[path[path.len() - 1]] = x;
            err(&b.to_string())
        };
        assert!(with(&["robot_hat", "reset_gpio"], 23.into()).contains("GPIO 23 is used twice"));
        assert!(with(&["camera", "cx"], 700.into()).contains("principal point"));
        assert!(with(&["camera", "distortion"], serde_json::json!([0.1])).contains("five"));
        assert!(with(&["pca9685"], v["robot_hat"].clone()).contains("keep one board"));
        let mut no_motors = v.clone();
        no_motors["robot_hat"]["throttle"]["motors"] = serde_json::json!([]);
        assert!(err(&no_motors.to_string()).contains("motors is empty"));
        assert!(err(r#"{"camera": {"width": 1}}"#).contains("missing field"));
        assert_eq!(
            CarConfig::parse("{}").unwrap(),
            CarConfig {
                board: None,
                camera: None,
                encoders: None,
                gyro: None,
            }
        );
    }

    /// The sensor sections parse with their defaults; an encoder on one of the board's pins
    /// is refused.
    #[test]
    fn sensor_sections_parse_and_keep_off_the_boards_pins() {
        let mut v: serde_json::Value = serde_json::from_str(HAT).unwrap();
        v["encoders"] =
            serde_json::json!({"wheels": [{"a_gpio": 6, "b_gpio": 13}], "ticks_per_m": 1630});
        v["gyro"] = serde_json::json!({"address": 105});
        let c = CarConfig::parse(&v.to_string()).unwrap();
        let e = c.encoders.unwrap();
        assert_eq!(
            (e.gpio_pins(), e.quadrature(), e.ticks_per_m),
            (vec![6, 13], true, 1630.0)
        );
        let g = c.gyro.unwrap();
        assert_eq!((g.i2c_bus, g.address, g.range_dps), (1, 0x69, 500));
        v["encoders"]["wheels"][0]["a_gpio"] = 23.into();
        let e = CarConfig::parse(&v.to_string()).unwrap_err().to_string();
        assert!(e.contains("GPIO 23 is also one of the board's pins"), "{e}");
        v["encoders"]["wheels"][0]["a_gpio"] = 6.into();
        v["gyro"]["rate_hz"] = 0.into();
        assert!(
            CarConfig::parse(&v.to_string())
                .unwrap_err()
                .to_string()
                .contains("rate_hz")
        );
    }

    #[test]
    fn the_shipped_examples_parse_and_fit_the_shipped_mission() {
        let hat = CarConfig::parse(include_str!("../deploy/picarx.example.json")).unwrap();
        let (board, drive) = hat.board.clone().unwrap();
        assert_eq!(
            (board, drive.address, drive.steering.channel),
            (Board::RobotHat, 0x14, 2)
        );
        let tb = CarConfig::parse(include_str!("../deploy/tb6612.example.json")).unwrap();
        let (board, drive) = tb.board.unwrap();
        assert_eq!(
            (board, drive.throttle.gpio_pins()),
            (Board::Pca9685, vec![17, 27])
        );
        let sensed = CarConfig::parse(include_str!("../deploy/sensors.example.json")).unwrap();
        assert_eq!(sensed.board.unwrap().1.throttle.gpio_pins(), vec![17, 27]);
        assert_eq!(sensed.encoders.unwrap().gpio_pins(), vec![6, 13]);
        assert_eq!(sensed.gyro.unwrap().address, 0x68);
        let mut hello = crate::mission::hello_from_json(
            include_str!("../deploy/mission.example.json"),
            Some("c"),
        )
        .unwrap();
        assert_eq!(
            hello.camera.max_pan_rad,
            Some(0.0),
            "the example keeps the camera fixed"
        );
        hat.apply_camera(&mut hello.camera).unwrap();
        assert_eq!(
            hello.camera.distortion, None,
            "the example has no distortion"
        );
        assert_eq!(hello.mission.regions.len(), 2);
    }
}
