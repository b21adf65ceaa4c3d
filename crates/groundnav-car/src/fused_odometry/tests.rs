use super::*;
use crate::odometry::CommandOdometry;
use crate::sensors::encoder::{EdgeSource, EncoderThread, Encoders, ScriptedEdges};
use crate::sensors::{DistanceSensor, HeadingSensor, Travel};
use std::f64::consts::PI;
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::{Arc, Mutex};
use std::time::Duration;

const ORIGIN: Pose = Pose {
    x_m: 0.0,
    y_m: 0.0,
    yaw_rad: 0.0,
};

/// A distance sensor whose reading the test sets.
#[derive(Clone, Default)]
struct FakeTravel(Arc<Mutex<Option<Travel>>>);
impl FakeTravel {
    fn set(&self, metres: f64, signed: bool) {
        *self.0.lock().unwrap() = Some(Travel { metres, signed });
    }
    fn fail(&self) {
        *self.0.lock().unwrap() = None;
    }
}
impl DistanceSensor for FakeTravel {
    fn travel(&self) -> Option<Travel> {
        *self.0.lock().unwrap()
    }
}

/// A heading sensor whose reading the test sets; it keeps what it was told about rest.
#[derive(Clone, Default)]
struct FakeHeading(Arc<Mutex<Option<f64>>>, Arc<Mutex<Vec<bool>>>);
impl FakeHeading {
    fn set(&self, rad: f64) {
        *self.0.lock().unwrap() = Some(rad);
    }
}
impl HeadingSensor for FakeHeading {
    fn heading_rad(&self) -> Option<f64> {
        *self.0.lock().unwrap()
    }
    fn set_at_rest(&self, at_rest: bool) {
        self.1.lock().unwrap().push(at_rest);
    }
}

/// The gyro is told the car is at rest at the start, not while a command moves it (forwards
/// or back), and at rest again after a stop or a zero-speed command.
#[test]
fn the_gyro_is_told_when_the_car_is_at_rest() {
    let t0 = Instant::now();
    let gyro = FakeHeading::default();
    gyro.set(0.0);
    let sensors = Sensors {
        distance: None,
        heading: Some(Box::new(gyro.clone())),
    };
    let mut o = FusedOdometry::new(ORIGIN, 0.16, 0.5, sensors, t0);
    o.apply(0.3, 0.1, at(t0, 1.0));
    o.apply(-0.2, 0.0, at(t0, 2.0));
    o.stop(at(t0, 3.0));
    o.apply(0.0, 0.2, at(t0, 4.0));
    assert_eq!(*gyro.1.lock().unwrap(), [true, false, false, true, true]);
}

/// Odometry from `start` (wheelbase `wheelbase_m`, lock 0.5 rad) reading `enc`, whose
/// reading at `t0` is 0 m (`signed`: quadrature).
fn with_encoders(
    enc: &FakeTravel,
    signed: bool,
    start: Pose,
    wheelbase_m: f64,
    t0: Instant,
) -> FusedOdometry {
    enc.set(0.0, signed);
    let sensors = Sensors {
        distance: Some(Box::new(enc.clone())),
        heading: None,
    };
    FusedOdometry::new(start, wheelbase_m, 0.5, sensors, t0)
}

fn at(t0: Instant, s: f64) -> Instant {
    t0 + Duration::from_secs_f64(s)
}

fn close(p: Pose, x: f64, y: f64, yaw: f64) -> bool {
    (p.x_m - x).abs() < 1e-9 && (p.y_m - y).abs() < 1e-9 && (p.yaw_rad - yaw).abs() < 1e-9
}

/// Real encoder ticks (scripted quadrature edges counted by the threads, two wheels at
/// 2000 ticks per metre) for 1.5 m straight from (1, 2) heading 30°: the pose is
/// (1 + 1.5 cos 30°, 2 + 1.5 sin 30°), whatever the commanded speed (0.3 m/s for 2 s would
/// have said 0.6 m), tagged `encoders`.
#[test]
fn encoder_ticks_along_a_straight_line_give_the_closed_form_pose() {
    let t0 = Instant::now();
    let start = Pose {
        x_m: 1.0,
        y_m: 2.0,
        yaw_rad: PI / 6.0,
    };
    let given = Arc::new(AtomicU64::new(0));
    let wheel = |given: &Arc<AtomicU64>| {
        let s = ScriptedEdges {
            start: (false, false),
            edges: ScriptedEdges::quadrature_cycles(750, true).into(),
            fail_at_end: false,
            given: given.clone(),
        };
        EncoderThread::spawn(Box::new(s) as Box<dyn EdgeSource>, true).unwrap()
    };
    // A scripted wheel counts as soon as its thread starts, so the odometry takes its zero
    // on a standing pair and the turning pair is put in its place (their counts start at 0
    // too, so the zero holds).
    let held = Arc::new(AtomicU64::new(0));
    let idle = |g: &Arc<AtomicU64>| {
        let s = ScriptedEdges {
            start: (false, false),
            edges: Default::default(),
            fail_at_end: false,
            given: g.clone(),
        };
        EncoderThread::spawn(Box::new(s) as Box<dyn EdgeSource>, true).unwrap()
    };
    let standing = Encoders::new(vec![idle(&held), idle(&held)], 2000.0).unwrap();
    let mut o = FusedOdometry::new(
        start,
        0.2,
        0.5,
        Sensors {
            distance: Some(Box::new(standing)),
            heading: None,
        },
        t0,
    );
    assert_eq!(o.pose_at(t0), (start, PoseSource::Encoders));
    // The turning pair: 3000 edges each, 1.5 m.
    o.sensors.distance = Some(Box::new(
        Encoders::new(vec![wheel(&given), wheel(&given)], 2000.0).unwrap(),
    ));
    o.apply(0.3, 0.0, t0);
    while given.load(Ordering::Relaxed) < 6000 {
        std::thread::yield_now();
    }
    let mut p = o.pose_at(at(t0, 2.0));
    while (p.0.x_m - start.x_m - 1.5 * (PI / 6.0).cos()).abs() > 1e-9 {
        std::thread::yield_now(); // the last edge handed out may not be counted yet
        p = o.pose_at(at(t0, 2.0));
    }
    let (x, y) = (1.0 + 1.5 * (PI / 6.0).cos(), 2.0 + 1.5 * (PI / 6.0).sin());
    assert!(close(p.0, x, y, PI / 6.0), "{p:?}");
    assert_eq!(p.1, PoseSource::Encoders);
    assert!((o.distance_m() - 1.5).abs() < 1e-9);
}

/// Encoder travel of a quarter of the steering's circle (R = L / tan δ), sampled at uneven
/// times with a commanded speed that is wrong, ends at (R, R) heading 90°: the arc is the
/// bicycle's on the measured distance.
#[test]
fn encoder_ticks_along_an_arc_give_the_closed_form_pose() {
    let t0 = Instant::now();
    let (l, delta) = (0.25, 0.3f64);
    let r = l / delta.tan();
    let quarter = PI / 2.0 * r;
    let enc = FakeTravel::default();
    let mut o = with_encoders(&enc, true, ORIGIN, l, t0);
    o.apply(5.0, delta, t0);
    let fractions = [0.05, 0.2, 0.21, 0.5, 0.77, 0.9, 1.0];
    let mut p = (ORIGIN, PoseSource::Commands);
    for (i, f) in fractions.iter().enumerate() {
        enc.set(f * quarter, true);
        p = o.pose_at(at(t0, 0.37 * (i + 1) as f64));
    }
    assert!(close(p.0, r, r, PI / 2.0), "{p:?} vs R {r}");
    assert_eq!(p.1, PoseSource::Encoders);
}

/// The gyro's heading replaces the steering's: commanded straight (a steering bias: the car
/// really turns) while the encoders measure a quarter arc and the gyro a quarter turn, the
/// pose ends at (R, R) heading 90°, tagged `encoders_gyro`; with the gyro but no encoders
/// the distance is the commanded one, tagged `commands_gyro`.
#[test]
fn the_gyro_heading_replaces_the_steering() {
    let t0 = Instant::now();
    let r = 0.8;
    let quarter = PI / 2.0 * r;
    let (enc, gyro) = (FakeTravel::default(), FakeHeading::default());
    enc.set(0.0, true);
    gyro.set(0.4); // any reading at start is the zero
    let mut o = FusedOdometry::new(
        ORIGIN,
        0.2,
        0.5,
        Sensors {
            distance: Some(Box::new(enc.clone())),
            heading: Some(Box::new(gyro.clone())),
        },
        t0,
    );
    o.apply(0.5, 0.0, t0);
    for i in 1..=20 {
        let f = f64::from(i) / 20.0;
        enc.set(f * quarter, true);
        gyro.set(0.4 + f * PI / 2.0);
        o.pose_at(at(t0, 0.1 * f64::from(i)));
    }
    let p = o.pose_at(at(t0, 2.0));
    assert!(close(p.0, r, r, PI / 2.0), "{p:?}");
    assert_eq!(p.1, PoseSource::EncodersGyro);

    // Gyro only: 1 m/s commanded for 2 s while the gyro turns 90° → a quarter circle of
    // length 2 m (radius 4 / π): ends at (4 / π, 4 / π) heading 90°.
    let gyro = FakeHeading::default();
    gyro.set(0.0);
    let mut o = FusedOdometry::new(
        ORIGIN,
        0.2,
        0.5,
        Sensors {
            distance: None,
            heading: Some(Box::new(gyro.clone())),
        },
        t0,
    );
    o.apply(1.0, 0.0, t0);
    for i in 1..=50 {
        gyro.set(PI / 2.0 * f64::from(i) / 50.0);
        o.pose_at(at(t0, 2.0 * f64::from(i) / 50.0));
    }
    let (p, tag) = o.pose_at(at(t0, 2.0));
    assert!(close(p, 4.0 / PI, 4.0 / PI, PI / 2.0), "{p:?}");
    assert_eq!(tag, PoseSource::CommandsGyro);
}

/// A speed calibration 30 % high (the commands say 0.65 m/s for 4 s: 2.6 m) with good
/// encoders (2.0 m) gives the true 2.0 m; the same drive without them, 2.6 m.
#[test]
fn a_wrong_speed_calibration_with_good_encoders_gives_the_true_distance() {
    let t0 = Instant::now();
    let enc = FakeTravel::default();
    let mut fused = with_encoders(&enc, false, ORIGIN, 0.2, t0);
    let mut commands = FusedOdometry::new(ORIGIN, 0.2, 0.5, Sensors::default(), t0);
    for o in [&mut fused, &mut commands] {
        o.apply(0.65, 0.0, t0);
    }
    for i in 1..=40 {
        enc.set(0.05 * f64::from(i), false);
        fused.pose_at(at(t0, 0.1 * f64::from(i)));
    }
    fused.stop(at(t0, 4.0));
    commands.stop(at(t0, 4.0));
    let (p, tag) = fused.pose_at(at(t0, 9.0));
    assert!(close(p, 2.0, 0.0, 0.0), "{p:?}");
    assert_eq!(tag, PoseSource::Encoders);
    let (p, tag) = commands.pose_at(at(t0, 9.0));
    assert!(close(p, 2.6, 0.0, 0.0), "{p:?}");
    assert_eq!(tag, PoseSource::Commands);
}

/// A single-channel encoder's ticks take the commanded direction: 0.5 m while reversing
/// moves the car back; after the stop it coasts back another 0.1 m; forward again, forward.
#[test]
fn single_channel_ticks_take_the_commanded_direction() {
    let t0 = Instant::now();
    let enc = FakeTravel::default();
    let mut o = with_encoders(&enc, false, ORIGIN, 0.2, t0);
    o.apply(-0.4, 0.0, t0);
    enc.set(0.5, false);
    o.stop(at(t0, 1.0));
    enc.set(0.6, false);
    assert!(close(o.pose_at(at(t0, 2.0)).0, -0.6, 0.0, 0.0));
    o.apply(0.4, 0.0, at(t0, 3.0));
    enc.set(1.0, false);
    assert!(close(o.pose_at(at(t0, 4.0)).0, -0.2, 0.0, 0.0));
    assert!((o.distance_m() - 1.0).abs() < 1e-9);
}

/// Encoders that fail are dropped: the commanded speed fills in from the failure on, and the
/// tag says `commands`.
#[test]
fn a_failed_sensor_is_replaced_by_the_commands() {
    let t0 = Instant::now();
    let enc = FakeTravel::default();
    let mut o = with_encoders(&enc, true, ORIGIN, 0.2, t0);
    o.apply(0.5, 0.0, t0);
    enc.set(0.3, true);
    assert_eq!(o.pose_at(at(t0, 1.0)).1, PoseSource::Encoders);
    enc.fail();
    // 1 s more at the commanded 0.5 m/s.
    let (p, tag) = o.pose_at(at(t0, 2.0));
    assert!(close(p, 0.8, 0.0, 0.0), "{p:?}");
    assert_eq!(tag, PoseSource::Commands);
    enc.set(5.0, true);
    assert!(
        close(o.pose_at(at(t0, 2.0)).0, 0.8, 0.0, 0.0),
        "not taken back"
    );
}

/// Without sensors the fused odometry is the command dead reckoning, pose for pose.
#[test]
fn without_sensors_it_is_the_command_dead_reckoning() {
    let t0 = Instant::now();
    let mut fused = FusedOdometry::new(ORIGIN, 0.2, 0.4, Sensors::default(), t0);
    let mut plain = CommandOdometry::new(ORIGIN, 0.2, 0.4, t0);
    let script = [
        (0.5, 0.0, 1.0),
        (0.5, 0.3, 2.5),
        (-0.3, -2.0, 3.0),
        (0.0, 0.0, 4.2),
    ];
    for (v, d, t) in script {
        fused.apply(v, d, at(t0, t));
        plain.apply(v, d, at(t0, t));
        for probe in [t + 0.1, t + 0.45] {
            let a = fused.pose_at(at(t0, probe)).0;
            let b = plain.pose_at(at(t0, probe));
            assert!(close(a, b.x_m, b.y_m, b.yaw_rad), "{a:?} vs {b:?}");
        }
    }
    assert_eq!(fused.pose_at(at(t0, 9.0)).1, PoseSource::Commands);
}
