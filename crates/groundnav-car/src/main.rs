//! `groundnav-car`: stream a car's camera to a groundnav server and drive by its commands.
//! The CLI edge over the `groundnav_car` library; see the crate README for the flags.

mod doctor_cli;

use anyhow::{Context, Result, bail};
use clap::Parser;
use groundnav_car::car_config::{Board, CarConfig};
use groundnav_car::{
    Actuator, FolderSource, FrameSource, LogActuator, RunEnd, SessionConfig, mission,
    run_with_sensors,
};
use groundnav_protocol::Pose;
use std::path::PathBuf;
use std::process::ExitCode;
use std::time::Duration;

/// Stream a car's camera to a groundnav server and drive by its commands.
#[derive(Debug, Parser)]
#[command(name = "groundnav-car", version, about)]
struct Cli {
    /// `doctor`: check the camera, the bus, the servos (with --sweep), the server link and the
    /// clock with these same flags, say what is wrong, and exit (1 if anything failed).
    #[arg(value_enum)]
    command: Option<Command>,
    /// doctor: sweep the steering (and pan) servo slowly around centre, throttle at rest (lift
    /// the wheels off the ground).
    #[arg(long)]
    sweep: bool,
    /// Write every frame, pose and command into DIR, in the folder format `--source DIR`
    /// replays (the folder must not hold a recording already); a live camera's poses are the
    /// car's odometry.
    #[arg(long, value_name = "DIR")]
    record: Option<PathBuf>,
    /// Server stream URL: ws://HOST:PORT/v1/stream (or wss://).
    #[arg(long, value_name = "URL")]
    server: String,
    /// Bearer token for the server.
    #[arg(long, env = "GROUNDNAV_TOKEN", hide_env_values = true)]
    token: Option<String>,
    /// The car's id (overrides the mission file's car_id).
    #[arg(long, value_name = "ID")]
    car_id: Option<String>,
    /// Frames: a folder of .jpg/.png (file-name order; poses.json or poses.csv beside them),
    /// tub:DIR (a Donkey Car tub: images/ and records.jsonl, poses dead-reckoned from its
    /// steering and throttle), stdin-mjpeg (an MJPEG stream on standard input, e.g. from
    /// `rpicam-vid --codec mjpeg -o -`), or v4l2:/dev/videoN (MJPEG or YUYV; needs the `v4l2`
    /// feature).
    #[arg(long, value_name = "DIR|tub:DIR|stdin-mjpeg|v4l2:DEVICE")]
    source: String,
    /// tub: the car's speed at throttle 1.0, metres per second (measure it).
    #[arg(long, value_name = "M_S", default_value_t = 2.0)]
    tub_full_speed_m_s: f64,
    /// tub: the front wheels' angle at steering 1.0, radians.
    #[arg(long, value_name = "RAD", default_value_t = 0.4)]
    tub_full_steer_rad: f64,
    /// tub: positive steering turns left (the default is Donkey Car's: positive turns right).
    #[arg(long)]
    tub_positive_steering_left: bool,
    /// Pose of every frame of a folder that has no poses file: X_M,Y_M,YAW_RAD.
    #[arg(long, value_name = "X,Y,YAW", default_value = "0,0,0")]
    pose: String,
    /// Play the folder again from the start when it ends, instead of stopping.
    #[arg(long)]
    repeat: bool,
    /// The mission: JSON {"camera":..,"mission":..,"vehicle":..} or a full hello.
    #[arg(long, value_name = "FILE")]
    mission: PathBuf,
    /// Where commands go: log (JSON lines on stdout), log:FILE, pca9685 or robot-hat (need
    /// --config with that board's section, and the `pca9685` / `robot-hat` feature).
    #[arg(
        long,
        value_name = "log[:FILE]|pca9685|robot-hat",
        default_value = "log"
    )]
    actuator: String,
    /// The car's config file (JSON): the board's wiring and calibration (car.example.json,
    /// picarx.example.json) and the camera's calibration, which replaces the mission's
    /// intrinsics in the hello.
    #[arg(long, value_name = "FILE")]
    config: Option<PathBuf>,
    /// Stop the car when no fresh command arrives for this long, milliseconds.
    #[arg(long, value_name = "MS", default_value_t = 300)]
    deadline_ms: u64,
    /// Frames per second read from the source (at most; one frame is in flight at a time).
    #[arg(long, default_value_t = 10.0)]
    fps: f64,
    /// Reconnect when nothing arrives from the server for this long, milliseconds.
    #[arg(long, value_name = "MS", default_value_t = 3000)]
    link_timeout_ms: u64,
    /// Largest reconnection delay, milliseconds.
    #[arg(long, value_name = "MS", default_value_t = 5000)]
    max_backoff_ms: u64,
    /// Give up after this many consecutive failed connection attempts (default: never).
    #[arg(long, value_name = "N")]
    max_attempts: Option<u32>,
    /// Extra CA certificate(s), PEM, trusted for wss:// (e.g. a self-signed server's).
    #[arg(long, value_name = "PEM")]
    ca_file: Option<PathBuf>,
    /// Log level on stderr: error, warn, info, debug.
    #[arg(long, default_value = "info")]
    log_level: tracing::Level,
}

/// What to do instead of driving.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
enum Command {
    /// Check the car before a drive.
    Doctor,
}

fn parse_pose(text: &str) -> Result<Pose> {
    let v: Vec<f64> = text
        .split(',')
        .map(|s| s.trim().parse::<f64>())
        .collect::<Result<_, _>>()
        .with_context(|| format!("--pose {text}: expected X,Y,YAW numbers"))?;
    match v[..] {
        [x_m, y_m, yaw_rad] if v.iter().all(|f| f.is_finite()) => Ok(Pose { x_m, y_m, yaw_rad }),
        _ => bail!("--pose {text}: expected three finite numbers X,Y,YAW"),
    }
}

fn open_source(cli: &Cli, hello: &groundnav_protocol::Hello) -> Result<Box<dyn FrameSource>> {
    if cli.source == "stdin-mjpeg" {
        let s = groundnav_car::StdinMjpegSource::stdin(parse_pose(&cli.pose)?);
        return Ok(Box::new(s));
    }
    if let Some(device) = cli.source.strip_prefix("v4l2:") {
        #[cfg(feature = "v4l2")]
        {
            let s = groundnav_car::source::V4l2Source::open(
                device.as_ref(),
                hello.camera.width,
                hello.camera.height,
                parse_pose(&cli.pose)?,
            )
            .with_context(|| format!("opening camera {device}"))?;
            return Ok(Box::new(s));
        }
        #[cfg(not(feature = "v4l2"))]
        {
            let _ = hello;
            bail!(
                "--source v4l2:{device}: this build has no V4L2 support (build with --features v4l2)"
            );
        }
    }
    if let Some(dir) = cli.source.strip_prefix("tub:") {
        let finite_positive = |v: f64| v.is_finite() && v > 0.0;
        if !finite_positive(cli.tub_full_speed_m_s) || !finite_positive(cli.tub_full_steer_rad) {
            bail!("--tub-full-speed-m-s and --tub-full-steer-rad must be positive numbers");
        }
        let calibration = groundnav_car::odometry::MotionCalibration {
            speed_at_full_throttle_m_s: cli.tub_full_speed_m_s,
            steer_at_full_rad: cli.tub_full_steer_rad,
            positive_steering_turns_right: !cli.tub_positive_steering_left,
            // The server assumes 0.16 m when the hello names no vehicle (groundnav-nav).
            wheelbase_m: hello.vehicle.as_ref().map_or(0.16, |v| v.wheelbase_m),
        };
        let s = groundnav_car::TubSource::open(dir.as_ref(), parse_pose(&cli.pose)?, &calibration)
            .with_context(|| format!("--source tub:{dir}"))?;
        return Ok(Box::new(s));
    }
    let dir = PathBuf::from(&cli.source);
    let s = FolderSource::open(&dir, parse_pose(&cli.pose)?, cli.repeat)
        .with_context(|| format!("--source {}", dir.display()))?;
    Ok(Box::new(s))
}

/// The hello's pan range made to agree with the car's pan servo (`servo_rad`, from the
/// PCA9685 config): declared from the servo when the mission file gives none (a mission file's
/// 0 keeps the camera fixed); refused when the mission file declares a pan the car has no
/// servo for, or more than its servo turns.
fn reconcile_pan(hello: &mut groundnav_protocol::Hello, servo_rad: Option<f64>) -> Result<()> {
    match (hello.camera.max_pan_rad, servo_rad) {
        (None, servo) => hello.camera.max_pan_rad = servo,
        (Some(p), None) if p > 0.0 => bail!(
            "the mission's camera.max_pan_rad is {p} but --config has no pan servo (pca9685.pan)"
        ),
        (Some(p), Some(s)) if p > s => bail!(
            "the mission's camera.max_pan_rad {p} is more than the pan servo's max_pan_rad {s}"
        ),
        (Some(_), _) => {}
    }
    Ok(())
}

fn open_actuator(
    cli: &Cli,
    hello: &mut groundnav_protocol::Hello,
    car: Option<&CarConfig>,
) -> Result<Box<dyn Actuator>> {
    if cli.actuator == "log" {
        return Ok(Box::new(LogActuator::new(Box::new(std::io::stdout()))));
    }
    if let Some(file) = cli.actuator.strip_prefix("log:") {
        let f = std::fs::OpenOptions::new()
            .create(true)
            .append(true)
            .open(file)
            .with_context(|| format!("--actuator log:{file}"))?;
        return Ok(Box::new(LogActuator::new(Box::new(f))));
    }
    let want = match cli.actuator.as_str() {
        "pca9685" => Board::Pca9685,
        "robot-hat" => Board::RobotHat,
        other => bail!("--actuator {other}: expected log, log:FILE, pca9685 or robot-hat"),
    };
    let section = if want == Board::Pca9685 {
        "pca9685"
    } else {
        "robot_hat"
    };
    let car = car.with_context(|| {
        format!(
            "--actuator {} needs --config FILE with a {section} section (see the car README)",
            cli.actuator
        )
    })?;
    let cfg = match &car.board {
        Some((b, cfg)) if *b == want => cfg.clone(),
        _ => bail!(
            "--actuator {}: the --config file has no {section} section",
            cli.actuator
        ),
    };
    reconcile_pan(hello, cfg.pan.map(|p| p.max_pan_rad))?;
    open_board(want, cfg)
}

/// The board's GPIO pins, when its config drives any (direction pins, an MCU reset).
#[cfg(feature = "gpio")]
fn open_pins(
    cfg: &groundnav_car::actuator::pca9685::Pca9685Config,
) -> Result<Option<Box<dyn groundnav_car::actuator::board::DigitalPins>>> {
    if cfg.throttle.gpio_pins().is_empty() && cfg.reset_gpio.is_none() {
        return Ok(None);
    }
    let pins = groundnav_car::actuator::gpio::RppalPins::open()
        .context("opening the GPIO pins (is the user in group gpio?)")?;
    Ok(Some(Box::new(pins)))
}

#[cfg(not(feature = "gpio"))]
fn open_pins(
    cfg: &groundnav_car::actuator::pca9685::Pca9685Config,
) -> Result<Option<Box<dyn groundnav_car::actuator::board::DigitalPins>>> {
    if cfg.throttle.gpio_pins().is_empty() && cfg.reset_gpio.is_none() {
        return Ok(None);
    }
    bail!("the config drives GPIO pins: this build has no GPIO (build with --features gpio)")
}

#[cfg(feature = "pca9685")]
fn open_board(
    board: Board,
    cfg: groundnav_car::actuator::pca9685::Pca9685Config,
) -> Result<Box<dyn Actuator>> {
    use groundnav_car::actuator::car::CarActuator;
    use groundnav_car::actuator::pca9685::{LinuxI2c, Pca9685};
    use groundnav_car::actuator::robot_hat::RobotHat;
    let mut pins = open_pins(&cfg)?;
    if let (Some(pin), Some(p)) = (cfg.reset_gpio, pins.as_mut()) {
        groundnav_car::actuator::board::reset_mcu(p.as_mut(), pin)
            .with_context(|| format!("resetting the board's MCU on GPIO {pin}"))?;
    }
    let bus = LinuxI2c::open(cfg.i2c_bus, cfg.address).with_context(|| {
        format!(
            "opening the board on /dev/i2c-{} at 0x{:02x}",
            cfg.i2c_bus, cfg.address
        )
    })?;
    let what = || format!("/dev/i2c-{} at 0x{:02x}", cfg.i2c_bus, cfg.address);
    let car: Box<dyn Actuator> = match board {
        Board::Pca9685 => {
            let chip = Pca9685::init(bus, cfg.pwm_hz)
                .with_context(|| format!("initialising the PCA9685 on {}", what()))?;
            Box::new(CarActuator::with_board(chip, pins, cfg.clone()).with_context(what)?)
        }
        Board::RobotHat => Box::new(
            CarActuator::with_board(RobotHat::new(bus), pins, cfg.clone()).with_context(what)?,
        ),
    };
    Ok(car)
}

#[cfg(not(feature = "pca9685"))]
fn open_board(
    _board: Board,
    _cfg: groundnav_car::actuator::pca9685::Pca9685Config,
) -> Result<Box<dyn Actuator>> {
    let _ = open_pins;
    bail!("this build has no I2C support (build with --features pca9685, or robot-hat)")
}

/// The car's config file, when given, with its camera calibration put into the hello.
fn load_car_config(cli: &Cli, hello: &mut groundnav_protocol::Hello) -> Result<Option<CarConfig>> {
    let Some(path) = &cli.config else {
        return Ok(None);
    };
    let car = CarConfig::load(path)?;
    car.apply_camera(&mut hello.camera)?;
    Ok(Some(car))
}

async fn real_main(cli: Cli) -> Result<()> {
    if cli.sweep && cli.command != Some(Command::Doctor) {
        bail!("--sweep is for `groundnav-car doctor`");
    }
    let text = std::fs::read_to_string(&cli.mission)
        .with_context(|| format!("--mission {}", cli.mission.display()))?;
    let mut hello = mission::hello_from_json(&text, cli.car_id.as_deref())
        .with_context(|| format!("--mission {}", cli.mission.display()))?;
    if !(cli.fps.is_finite() && cli.fps > 0.0 && cli.fps <= 1000.0) {
        bail!("--fps {}: expected a number in (0, 1000]", cli.fps);
    }
    let mut config = SessionConfig::new(cli.server.clone());
    config.token = cli.token.clone().filter(|t| !t.is_empty());
    config.deadline = Duration::from_millis(cli.deadline_ms);
    config.frame_interval = Duration::from_secs_f64(1.0 / cli.fps);
    config.link_timeout = Duration::from_millis(cli.link_timeout_ms);
    config.backoff_max = Duration::from_millis(cli.max_backoff_ms);
    config.max_attempts = cli.max_attempts;
    config.ca_file = cli.ca_file.clone();
    config.record = cli.record.clone();
    let car = load_car_config(&cli, &mut hello)?;
    if cli.command == Some(Command::Doctor) {
        return doctor_cli::doctor(&cli, hello, config, car.as_ref()).await;
    }
    let actuator = open_actuator(&cli, &mut hello, car.as_ref())?;
    let source = open_source(&cli, &hello)?;
    // The motion sensors serve a live camera's odometry only (the car stands still now:
    // the actuator is at rest, so the gyro's bias can be measured).
    let sensors = match &car {
        Some(c) if !source.has_own_poses() => {
            let (sensors, said) =
                groundnav_car::sensors::open::open_sensors(c.encoders.as_ref(), c.gyro.as_ref())
                    .context("starting the car's sensors (--config)")?;
            for line in said {
                tracing::info!("{line}");
            }
            sensors
        }
        _ => groundnav_car::sensors::Sensors::default(),
    };
    let shutdown = async {
        if tokio::signal::ctrl_c().await.is_err() {
            std::future::pending::<()>().await;
        }
    };
    let report = run_with_sensors(config, hello, source, actuator, sensors, shutdown).await?;
    tracing::info!(
        connections = report.connections,
        frames_sent = report.frames_sent,
        commands_applied = report.commands_applied,
        commands_ignored = report.commands_ignored,
        frames_dropped = report.frames_dropped,
        watchdog_stops = report.watchdog_stops,
        ended = match report.end {
            Some(RunEnd::Shutdown) => "shutdown",
            _ => "source ended",
        },
        "done"
    );
    Ok(())
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    tracing_subscriber::fmt()
        .with_max_level(cli.log_level)
        .with_writer(std::io::stderr)
        .init();
    let rt = match tokio::runtime::Builder::new_current_thread()
        .enable_all()
        .build()
    {
        Ok(rt) => rt,
        Err(e) => {
            eprintln!("groundnav-car: cannot start the runtime: {e}");
            return ExitCode::FAILURE;
        }
    };
    match rt.block_on(real_main(cli)) {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("groundnav-car: {e:#}");
            ExitCode::FAILURE
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn hello(max_pan_rad: Option<f64>) -> groundnav_protocol::Hello {
        let text = r#"{"camera":{"width":640,"height":480,"fx":532,"fy":532,"cx":320,"cy":240,
            "height_m":0.1,"pitch_rad":0.1},
            "mission":{"formula":"<>g1","regions":{"g1":{"min_x_m":1,"min_y_m":1,"max_x_m":1.5,"max_y_m":1.5}},
            "area":{"min_x_m":0,"min_y_m":0,"max_x_m":4,"max_y_m":3}}}"#;
        let mut h = mission::hello_from_json(text, Some("c1")).unwrap();
        h.camera.max_pan_rad = max_pan_rad;
        h
    }

    #[test]
    fn the_hello_declares_the_servo_it_has_and_no_more() {
        let pan = |declared: Option<f64>, servo: Option<f64>| {
            let mut h = hello(declared);
            reconcile_pan(&mut h, servo).map(|()| h.camera.max_pan_rad)
        };
        assert_eq!(pan(None, None).unwrap(), None, "no servo: a fixed camera");
        assert_eq!(
            pan(None, Some(1.0)).unwrap(),
            Some(1.0),
            "declared from the servo"
        );
        assert_eq!(
            pan(Some(0.5), Some(1.0)).unwrap(),
            Some(0.5),
            "a smaller range stays"
        );
        assert_eq!(
            pan(Some(0.0), Some(1.0)).unwrap(),
            Some(0.0),
            "0 keeps it fixed"
        );
        assert_eq!(pan(Some(0.0), None).unwrap(), Some(0.0));
        assert!(
            pan(Some(1.2), Some(1.0)).is_err(),
            "more than the servo turns"
        );
        assert!(pan(Some(0.5), None).is_err(), "a pan with no servo");
    }
}
