//! `groundnav-car doctor ...`: the checks of `groundnav_car::doctor` run with the drive's own
//! flags, one line each on stdout; an error (exit 1) when any failed.

use crate::{Cli, open_actuator, open_source};
use anyhow::{Result, bail};
use groundnav_car::SessionConfig;
use groundnav_car::car_config::CarConfig;
use groundnav_car::doctor::{self, Check, Status};
use groundnav_protocol::{ClientMessage, Hello};
use std::time::Duration;

/// How long the camera gets to give its first frame.
const CAMERA_WAIT: Duration = Duration::from_secs(10);
/// Each step of the servo sweep.
const SWEEP_STEP: Duration = Duration::from_millis(150);
/// How long the encoder check watches for ticks.
const ENCODER_WATCH: Duration = Duration::from_secs(5);

/// The gyro (read still) and the encoders (counted while the user turns a wheel), when the
/// config names them.
fn sensor_checks(car: Option<&CarConfig>) -> Vec<Check> {
    use groundnav_car::doctor::sensors::{encoder_check, gyro_check};
    use groundnav_car::sensors::open::{open_encoders, open_mpu6050};
    let skipped = |name, what: &str| Check {
        name,
        status: Status::Skipped,
        message: format!("no {what} section in --config"),
    };
    let gyro = match car.and_then(|c| c.gyro.as_ref()) {
        None => skipped("gyro", "gyro"),
        Some(cfg) => {
            eprintln!("gyro: keep the car still ({:.1} s)", cfg.still_s);
            gyro_check(cfg, open_mpu6050(cfg))
        }
    };
    let encoder = match car.and_then(|c| c.encoders.as_ref()) {
        None => skipped("encoder", "encoders"),
        Some(cfg) => match open_encoders(cfg) {
            Err(e) => Check {
                name: "encoder",
                status: Status::Fail,
                message: format!("{e}"),
            },
            Ok(enc) => {
                eprintln!(
                    "encoder: turn the wheels by hand now, or push the car forward ({} s)",
                    ENCODER_WATCH.as_secs()
                );
                let before = enc.snapshots();
                std::thread::sleep(ENCODER_WATCH);
                encoder_check(cfg, &before, &enc.snapshots(), ENCODER_WATCH)
            }
        },
    };
    vec![gyro, encoder]
}

/// Reads one frame on a thread of its own, so a camera that never answers cannot hang the
/// doctor.
fn camera_check(cli: &Cli, hello: &Hello) -> Check {
    let mut source = match open_source(cli, hello) {
        Ok(s) => s,
        Err(e) => {
            return Check {
                name: "camera",
                status: Status::Fail,
                message: format!("{e:#}"),
            };
        }
    };
    let (w, h) = (hello.camera.width, hello.camera.height);
    let (tx, rx) = std::sync::mpsc::channel();
    std::thread::spawn(move || {
        let _ = tx.send(doctor::check_camera(source.as_mut(), w, h));
    });
    rx.recv_timeout(CAMERA_WAIT).unwrap_or_else(|_| Check {
        name: "camera",
        status: Status::Fail,
        message: format!(
            "no frame in {} s (for stdin-mjpeg: is rpicam-vid piped in?)",
            CAMERA_WAIT.as_secs()
        ),
    })
}

/// The bus check: opening the actuator; then the sweep when asked.
fn bus_and_servo_checks(cli: &Cli, hello: &mut Hello, car: Option<&CarConfig>) -> Vec<Check> {
    let check = |name, status, message: String| Check {
        name,
        status,
        message,
    };
    let mut actuator = match open_actuator(cli, hello, car) {
        Ok(a) => a,
        Err(e) => {
            let io = e.chain().find_map(|c| {
                c.downcast_ref::<std::io::Error>().or_else(|| {
                    match c.downcast_ref::<groundnav_car::ActuatorError>() {
                        Some(groundnav_car::ActuatorError::Io(io)) => Some(io),
                        _ => None,
                    }
                })
            });
            let message = match io {
                Some(io) => doctor::explain_io(&format!("{e}"), io),
                None => format!("{e:#}"),
            };
            return vec![
                check("bus", Status::Fail, message),
                check("servos", Status::Skipped, "no actuator".into()),
            ];
        }
    };
    let bus = check(
        "bus",
        Status::Ok,
        format!("--actuator {} opened and at rest", cli.actuator),
    );
    let board = car.and_then(|c| c.board.as_ref()).map(|(_, cfg)| cfg);
    let servos = match (cli.sweep, board) {
        (false, _) => check(
            "servos",
            Status::Skipped,
            "not swept (add --sweep, wheels off the ground)".into(),
        ),
        (true, None) => check(
            "servos",
            Status::Skipped,
            "no board in --config: nothing to sweep".into(),
        ),
        (true, Some(cfg)) => doctor::sweep(
            actuator.as_mut(),
            cfg.steering.max_steer_rad,
            cfg.pan.map(|p| p.max_pan_rad),
            SWEEP_STEP,
        ),
    };
    vec![bus, servos]
}

/// Runs every check and prints it.
pub async fn doctor(
    cli: &Cli,
    mut hello: Hello,
    config: SessionConfig,
    car: Option<&CarConfig>,
) -> Result<()> {
    let mut checks = vec![camera_check(cli, &hello)];
    checks.extend(bus_and_servo_checks(cli, &mut hello, car));
    checks.extend(sensor_checks(car));
    let (server, healthz) = doctor::check_healthz(&cli.server, Duration::from_secs(5)).await;
    checks.push(server);
    let hello_json = serde_json::to_string(&ClientMessage::Hello(Box::new(hello.clone())))?;
    checks.push(doctor::check_hello(&config, &hello.car_id, &hello_json).await);
    checks.push(doctor::check_clock(
        groundnav_car::source::unix_ms(),
        healthz.and_then(|h| h.server_unix_ms),
    ));
    for c in &checks {
        println!("{c}");
    }
    let failed = checks.iter().filter(|c| c.status == Status::Fail).count();
    if failed > 0 {
        bail!("{failed} check(s) failed");
    }
    Ok(())
}
