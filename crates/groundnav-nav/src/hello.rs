//! Checking a session's `hello` ([`validate`]): the protocol version, the camera, the mission (formula,
//! regions, area) and the vehicle, with the error codes of `/v1/plan` for formulas.

use groundnav_core::camera::{CameraMount, Intrinsics};
use groundnav_core::lens::Distortion;
use groundnav_plan::mission::{Mission, MissionError};
use groundnav_protocol::{
    CameraSpec, Hello, LensDistortion, LensModel, PROTOCOL_VERSION, Rect, VehicleSpec,
};

/// The proposition of cells the map knows to be occupied.
pub const OBS: &str = "obs";

/// Why a hello is refused: a stable code (as in the HTTP API) and a message naming the field.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("{code}: {message}")]
pub struct HelloError {
    /// Machine-readable code, e.g. `bad_hello`, `invalid_formula`.
    pub code: &'static str,
    /// What is wrong, for people.
    pub message: String,
}

impl HelloError {
    /// A `bad_hello` error.
    pub fn bad(message: impl Into<String>) -> Self {
        Self {
            code: "bad_hello",
            message: message.into(),
        }
    }
}

/// Limits a hello must respect.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct HelloLimits {
    /// Largest frame side the camera may declare, pixels.
    pub max_image_side: u32,
    /// Most map cells of the area.
    pub max_cells: usize,
    /// Most nodes of the planner's product (cells times automaton states).
    pub max_product_nodes: usize,
    /// The vehicle assumed when the hello gives none.
    pub default_vehicle: VehicleSpec,
}

impl Default for HelloLimits {
    fn default() -> Self {
        Self {
            max_image_side: 4096,
            max_cells: 250_000,
            max_product_nodes: 8_000_000,
            default_vehicle: default_vehicle(),
        }
    }
}

/// The vehicle assumed when the hello gives none: 0.16 m wheelbase, 30 degrees of steering,
/// 0.3 m/s, inside a circle of 0.15 m.
pub fn default_vehicle() -> VehicleSpec {
    VehicleSpec {
        wheelbase_m: 0.16,
        max_steer_rad: 30f64.to_radians(),
        speed_m_s: 0.3,
        radius_m: 0.15,
    }
}

/// A checked hello, in the types the session works with.
#[derive(Debug, Clone)]
pub struct Setup {
    /// The camera's intrinsics at the declared frame size.
    pub camera: Intrinsics,
    /// Its mount.
    pub mount: CameraMount,
    /// How far its pan servo turns it either way, radians (0: a fixed camera).
    pub max_pan_rad: f64,
    /// The translated mission.
    pub mission: Mission,
    /// Named regions other than `obs`, metres.
    pub regions: Vec<(String, Rect)>,
    /// A region named `obs` in the hello: a known obstacle, added to the map's occupied cells.
    pub known_obstacle: Option<Rect>,
    /// The mapped area, metres.
    pub area: Rect,
    /// Map and planning cell, metres.
    pub cell_m: f64,
    /// The vehicle.
    pub vehicle: VehicleSpec,
}

fn finite_rect(name: &str, r: &Rect) -> Result<(), HelloError> {
    let v = [r.min_x_m, r.min_y_m, r.max_x_m, r.max_y_m];
    if v.iter().any(|x| !x.is_finite()) {
        return Err(HelloError::bad(format!(
            "{name}: coordinates must be finite"
        )));
    }
    if r.min_x_m >= r.max_x_m || r.min_y_m >= r.max_y_m {
        return Err(HelloError::bad(format!(
            "{name}: min must be below max on both axes, got x {}..{} y {}..{}",
            r.min_x_m, r.max_x_m, r.min_y_m, r.max_y_m
        )));
    }
    Ok(())
}

fn mission_error(e: MissionError) -> HelloError {
    let code = match &e {
        MissionError::Parse(_) => "invalid_formula",
        MissionError::Unsatisfiable { .. } => "unsatisfiable_mission",
        MissionError::UnknownRegion { .. } => "unknown_region",
        MissionError::UnreachableRegion { .. } => "unreachable_region",
        _ => "plan_failed",
    };
    HelloError {
        code,
        message: e.to_string(),
    }
}

/// The lens model of a hello's camera, refusing coefficients the model has not (`p1`, `p2` on
/// a fisheye, `k4` on a radial–tangential lens) and numbers that are not finite.
pub fn lens_distortion(d: &LensDistortion) -> Result<Distortion, String> {
    let (name, coefficients, stray) = match d.model {
        LensModel::RadialTangential => (
            "radial_tangential",
            vec![d.k1, d.k2, d.p1, d.p2, d.k3],
            [("k4", d.k4)].to_vec(),
        ),
        LensModel::Fisheye => (
            "fisheye",
            vec![d.k1, d.k2, d.k3, d.k4],
            [("p1", d.p1), ("p2", d.p2)].to_vec(),
        ),
    };
    if let Some((field, _)) = stray.iter().find(|(_, v)| *v != 0.0) {
        return Err(format!(
            "distortion.{field}: the {name} model has no such coefficient"
        ));
    }
    Distortion::from_model(name, &coefficients).map_err(|e| format!("distortion: {e}"))
}

/// The hello's camera for intrinsics `k` (with their distortion) on `mount`, with a pan servo
/// of `max_pan_rad` either way (`None`: a fixed camera): the inverse of what [`validate`]
/// reads.
pub fn camera_spec(k: &Intrinsics, mount: &CameraMount, max_pan_rad: Option<f64>) -> CameraSpec {
    let distortion = match k.distortion {
        Distortion::None => None,
        Distortion::RadialTangential { k1, k2, p1, p2, k3 } => {
            Some(LensDistortion::radial_tangential(k1, k2, p1, p2, k3))
        }
        Distortion::Fisheye { k1, k2, k3, k4 } => Some(LensDistortion::fisheye(k1, k2, k3, k4)),
    };
    CameraSpec {
        width: k.width,
        height: k.height,
        fx: k.fx,
        fy: k.fy,
        cx: k.cx,
        cy: k.cy,
        height_m: mount.height_m,
        pitch_rad: mount.pitch_rad,
        max_pan_rad,
        distortion,
    }
}

/// Checks `hello` against `limits`.
pub fn validate(hello: &Hello, limits: &HelloLimits) -> Result<Setup, HelloError> {
    if hello.protocol != PROTOCOL_VERSION {
        return Err(HelloError {
            code: "unsupported_protocol",
            message: format!(
                "protocol {} is not supported (the server speaks {PROTOCOL_VERSION})",
                hello.protocol
            ),
        });
    }
    if hello.car_id.is_empty() || hello.car_id.len() > 128 {
        return Err(HelloError::bad("car_id: must have 1 to 128 bytes"));
    }
    // The camera.
    let c = &hello.camera;
    let camera = Intrinsics {
        width: c.width,
        height: c.height,
        fx: c.fx,
        fy: c.fy,
        cx: c.cx,
        cy: c.cy,
        distortion: match &c.distortion {
            Some(d) => lens_distortion(d).map_err(|e| HelloError::bad(format!("camera: {e}")))?,
            None => Distortion::None,
        },
    };
    camera
        .validate()
        .map_err(|e| HelloError::bad(format!("camera: {e}")))?;
    if c.width < 8 || c.height < 8 || c.width.max(c.height) > limits.max_image_side {
        return Err(HelloError::bad(format!(
            "camera: {}x{} pixels is outside 8..={} per side",
            c.width, c.height, limits.max_image_side
        )));
    }
    if !(c.height_m.is_finite() && c.height_m > 0.0 && c.height_m <= 2.0) {
        return Err(HelloError::bad(format!(
            "camera.height_m: must be in (0, 2] metres, got {}",
            c.height_m
        )));
    }
    if !(c.pitch_rad.is_finite() && c.pitch_rad.abs() < 1.5) {
        return Err(HelloError::bad(format!(
            "camera.pitch_rad: must be within -1.5..1.5 radians, got {}",
            c.pitch_rad
        )));
    }
    let max_pan_rad = c.max_pan_rad.unwrap_or(0.0);
    if !(max_pan_rad.is_finite() && (0.0..=1.5).contains(&max_pan_rad)) {
        return Err(HelloError::bad(format!(
            "camera.max_pan_rad: must be within 0..=1.5 radians, got {max_pan_rad}"
        )));
    }
    let mount = CameraMount {
        height_m: c.height_m,
        pitch_rad: c.pitch_rad,
    };
    if mount
        .pixel_to_floor(&camera, camera.cx, (c.height - 1) as f64)
        .is_none()
    {
        return Err(HelloError::bad(
            "camera: the bottom row of the image does not see the floor (pitch too far up)",
        ));
    }
    // The area and the cell.
    let m = &hello.mission;
    finite_rect("mission.area", &m.area)?;
    let cell_m = m.cell_m.unwrap_or(0.05);
    if !(cell_m.is_finite() && (0.01..=0.5).contains(&cell_m)) {
        return Err(HelloError::bad(format!(
            "mission.cell_m: must be 0.01 to 0.5 metres, got {cell_m}"
        )));
    }
    let cols = ((m.area.max_x_m - m.area.min_x_m) / cell_m).ceil();
    let rows = ((m.area.max_y_m - m.area.min_y_m) / cell_m).ceil();
    if cols * rows > limits.max_cells as f64 {
        return Err(HelloError::bad(format!(
            "mission.area: {cols} x {rows} cells of {cell_m} m is more than {} cells",
            limits.max_cells
        )));
    }
    // Regions.
    let mut regions = Vec::new();
    let mut known_obstacle = None;
    for (name, r) in &m.regions {
        let field = format!("mission.regions.{name}");
        if name.is_empty() || name.len() > 64 {
            return Err(HelloError::bad(format!(
                "{field}: names have 1 to 64 bytes"
            )));
        }
        finite_rect(&field, r)?;
        let tol = 1e-9;
        if r.min_x_m < m.area.min_x_m - tol
            || r.min_y_m < m.area.min_y_m - tol
            || r.max_x_m > m.area.max_x_m + tol
            || r.max_y_m > m.area.max_y_m + tol
        {
            return Err(HelloError::bad(format!(
                "{field}: lies (partly) outside mission.area"
            )));
        }
        // At least one cell centre inside (cells are centred at area.min + (i + 0.5) cell).
        let has_centre = |lo: f64, hi: f64, origin: f64| {
            let first = ((lo - origin) / cell_m - 0.5).ceil();
            origin + (first + 0.5) * cell_m <= hi + tol
        };
        if !has_centre(r.min_x_m, r.max_x_m, m.area.min_x_m)
            || !has_centre(r.min_y_m, r.max_y_m, m.area.min_y_m)
        {
            return Err(HelloError::bad(format!(
                "{field}: contains no cell centre at a cell size of {cell_m} m"
            )));
        }
        if name == OBS {
            known_obstacle = Some(*r);
        } else {
            regions.push((name.clone(), *r));
        }
    }
    if regions.len() + 1 > groundnav_plan::world::MAX_REGIONS {
        return Err(HelloError::bad(format!(
            "mission.regions: at most {} regions",
            groundnav_plan::world::MAX_REGIONS - 1
        )));
    }
    // The formula.
    if m.formula.len() > 4096 {
        return Err(HelloError {
            code: "invalid_formula",
            message: "mission.formula: longer than 4096 bytes".into(),
        });
    }
    let mission = Mission::parse(&m.formula).map_err(mission_error)?;
    for (atom, &column) in &mission.atom_columns {
        if atom != OBS && !regions.iter().any(|(n, _)| n == atom) {
            return Err(mission_error(MissionError::UnknownRegion {
                name: atom.clone(),
                column,
            }));
        }
    }
    let nodes = cols * rows * mission.automaton.states.len() as f64;
    if nodes > limits.max_product_nodes as f64 {
        return Err(HelloError::bad(format!(
            "mission: {} automaton states over {cols} x {rows} cells is too large to plan (limit {} product nodes)",
            mission.automaton.states.len(),
            limits.max_product_nodes
        )));
    }
    // The vehicle.
    let vehicle = hello.vehicle.unwrap_or(limits.default_vehicle);
    let ok = |v: f64, lo: f64, hi: f64| v.is_finite() && v > lo && v <= hi;
    if !ok(vehicle.wheelbase_m, 0.0, 2.0) {
        return Err(HelloError::bad(
            "vehicle.wheelbase_m: must be in (0, 2] metres",
        ));
    }
    if !ok(vehicle.max_steer_rad, 0.0, 1.4) {
        return Err(HelloError::bad(
            "vehicle.max_steer_rad: must be in (0, 1.4] radians",
        ));
    }
    if !ok(vehicle.speed_m_s, 0.0, 3.0) {
        return Err(HelloError::bad("vehicle.speed_m_s: must be in (0, 3] m/s"));
    }
    if !(vehicle.radius_m.is_finite() && (0.0..=1.0).contains(&vehicle.radius_m)) {
        return Err(HelloError::bad(
            "vehicle.radius_m: must be in [0, 1] metres",
        ));
    }
    Ok(Setup {
        camera,
        mount,
        max_pan_rad,
        mission,
        regions,
        known_obstacle,
        area: m.area,
        cell_m,
        vehicle,
    })
}

#[cfg(test)]
pub(crate) mod tests {
    use super::*;
    use groundnav_protocol::{CameraSpec, MissionSpec};
    use std::collections::BTreeMap;

    pub(crate) fn rect(x0: f64, y0: f64, x1: f64, y1: f64) -> Rect {
        Rect {
            min_x_m: x0,
            min_y_m: y0,
            max_x_m: x1,
            max_y_m: y1,
        }
    }

    /// A 4 m x 3 m area with s, g1, g2, g3 in its corners and the seed mission.
    pub(crate) fn hello() -> Hello {
        let mut regions = BTreeMap::new();
        regions.insert("s".into(), rect(0.2, 0.2, 0.6, 0.6));
        regions.insert("g1".into(), rect(3.2, 0.2, 3.6, 0.6));
        regions.insert("g2".into(), rect(3.2, 2.4, 3.6, 2.8));
        regions.insert("g3".into(), rect(0.2, 2.4, 0.6, 2.8));
        Hello {
            protocol: PROTOCOL_VERSION,
            car_id: "car-1".into(),
            camera: CameraSpec {
                width: 640,
                height: 480,
                fx: 532.5,
                fy: 532.5,
                cx: 319.5,
                cy: 239.5,
                height_m: 0.1,
                pitch_rad: 0.2,
                max_pan_rad: None,
                distortion: None,
            },
            mission: MissionSpec {
                formula: "[]<> s && <> g1 && <> g2 && <> g3 && [] !obs".into(),
                regions,
                area: rect(0.0, 0.0, 4.0, 3.0),
                cell_m: None,
            },
            vehicle: None,
        }
    }

    fn code(h: &Hello) -> &'static str {
        validate(h, &HelloLimits::default())
            .err()
            .map_or("ok", |e| e.code)
    }

    #[test]
    fn a_good_hello_passes_with_the_defaults() {
        let s = validate(&hello(), &HelloLimits::default()).unwrap();
        assert_eq!(s.cell_m, 0.05);
        assert_eq!(s.regions.len(), 4);
        assert_eq!(s.vehicle, default_vehicle());
        assert!(s.known_obstacle.is_none());
        assert_eq!(s.max_pan_rad, 0.0, "no pan servo declared: a fixed camera");
    }

    #[test]
    fn a_hello_may_give_the_lens_and_camera_spec_is_the_inverse_of_validate() {
        let k = Intrinsics::from_hfov(224, 224, 90f64.to_radians()).with_distortion(
            Distortion::from_model("fisheye", &[-0.02, 0.004, -0.001, 0.0002]).unwrap(),
        );
        let mount = CameraMount {
            height_m: 0.1,
            pitch_rad: 0.3,
        };
        let mut h = hello();
        h.camera = camera_spec(&k, &mount, Some(0.5));
        let s = validate(&h, &HelloLimits::default()).unwrap();
        assert_eq!((s.camera, s.mount, s.max_pan_rad), (k, mount, 0.5));
        // The old hello, without a lens, is a pinhole.
        let s = validate(&hello(), &HelloLimits::default()).unwrap();
        assert!(s.camera.distortion.is_none());
        // A tangential coefficient on a fisheye is refused, naming the field.
        let mut bad = h.clone();
        bad.camera.distortion = Some(LensDistortion {
            p1: 0.01,
            ..LensDistortion::fisheye(0.0, 0.0, 0.0, 0.0)
        });
        let e = validate(&bad, &HelloLimits::default()).unwrap_err();
        assert!(
            e.code == "bad_hello" && e.message.contains("distortion.p1"),
            "{e}"
        );
        // So is a lens whose model folds over inside the image.
        bad.camera.distortion = Some(LensDistortion::radial_tangential(-1.0, 0.0, 0.0, 0.0, 0.0));
        let e = validate(&bad, &HelloLimits::default()).unwrap_err();
        assert!(e.message.contains("does not invert"), "{e}");
    }

    #[test]
    fn bad_hellos_get_the_codes_of_the_http_api() {
        let mut h = hello();
        h.mission.formula = "<> g1 &&".into();
        assert_eq!(code(&h), "invalid_formula");
        h.mission.formula = "<> g1 && [] !g1".into();
        assert_eq!(code(&h), "unsatisfiable_mission");
        h.mission.formula = "<> kitchen".into();
        assert_eq!(code(&h), "unknown_region");
        let mut h = hello();
        h.protocol = 9;
        assert_eq!(code(&h), "unsupported_protocol");
        let mut h = hello();
        h.mission
            .regions
            .insert("g4".into(), rect(3.5, 2.5, 4.5, 2.9));
        assert_eq!(code(&h), "bad_hello", "a region outside the area");
        let mut h = hello();
        h.mission.area = rect(0.0, 0.0, 1000.0, 1000.0);
        assert_eq!(code(&h), "bad_hello", "an absurd area");
        let mut h = hello();
        h.camera.fx = -1.0;
        assert_eq!(code(&h), "bad_hello");
        let mut h = hello();
        h.camera.pitch_rad = -1.2;
        assert_eq!(code(&h), "bad_hello", "a camera that never sees the floor");
        for pan in [-0.1, 1.6, f64::NAN] {
            let mut h = hello();
            h.camera.max_pan_rad = Some(pan);
            let e = validate(&h, &HelloLimits::default()).unwrap_err();
            assert_eq!(e.code, "bad_hello");
            assert!(e.message.contains("camera.max_pan_rad"), "{}", e.message);
        }
        let mut h = hello();
        h.camera.max_pan_rad = Some(1.0);
        assert_eq!(
            validate(&h, &HelloLimits::default()).unwrap().max_pan_rad,
            1.0
        );
        let mut h = hello();
        h.mission
            .regions
            .insert("tiny".into(), rect(1.01, 1.01, 1.02, 1.02));
        assert_eq!(code(&h), "bad_hello", "a region with no cell centre");
        let mut h = hello();
        h.mission
            .regions
            .insert("obs".into(), rect(1.0, 1.0, 2.0, 2.0));
        let s = validate(&h, &HelloLimits::default()).unwrap();
        assert_eq!(s.known_obstacle, Some(rect(1.0, 1.0, 2.0, 2.0)));
        assert_eq!(s.regions.len(), 4);
    }
}
