//! Lens distortion: the radial–tangential (Brown–Conrady, OpenCV's `k1 k2 p1 p2 k3`, ROS's
//! `plumb_bob`) and the fisheye / equidistant (Kannala–Brandt, OpenCV's `fisheye` `k1..k4`)
//! models, in normalised image coordinates.
//!
//! A point `(x, y)` of the normalised image plane (`x = X / Z`, `y = Y / Z` of a camera-frame
//! point) appears at `(xd, yd) = distort(x, y)`, and at pixel `(fx xd + cx, fy yd + cy)`:
//!
//! - radial–tangential: with `r² = x² + y²` and `s = 1 + k1 r² + k2 r⁴ + k3 r⁶`,
//!   `xd = x s + 2 p1 x y + p2 (r² + 2 x²)`, `yd = y s + p1 (r² + 2 y²) + 2 p2 x y`;
//! - fisheye: with `r = √(x² + y²)`, `θ = atan r` (the angle from the optical axis) and
//!   `θd = θ (1 + k1 θ² + k2 θ⁴ + k3 θ⁶ + k4 θ⁸)`, `(xd, yd) = (θd / r) (x, y)`.
//!
//! [`Distortion::undistort`] inverts them by Newton's method. A camera given without a
//! calibration is taken to have no distortion ([`Distortion::None`]): a pinhole.
//!
//! In JSON (`/v1/depth`'s intrinsics, `meta.json`; the stream hello has the same shape) a
//! distortion is `{"model": "radial_tangential", "k1": .., "k2": .., "p1": .., "p2": ..,
//! "k3": ..}` or `{"model": "fisheye", "k1": .., "k2": .., "k3": .., "k4": ..}`, coefficients
//! left out being 0; see [`Distortion::from_model`] for the other accepted model names.

use serde::{Deserialize, Serialize};

/// Largest angle from the optical axis (radians) that [`Distortion::undistort`] returns for
/// the fisheye model: just under 90 degrees, where the normalised plane ends.
pub const MAX_FISHEYE_THETA_RAD: f64 = std::f64::consts::FRAC_PI_2 - 1e-3;

/// A lens distortion model with its coefficients (see the module docs). In JSON, internally
/// tagged by `model`; a coefficient left out is 0, an unknown one is an error.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
#[serde(tag = "model", rename_all = "snake_case", deny_unknown_fields)]
pub enum Distortion {
    /// No distortion: a pinhole camera (the default).
    #[default]
    #[serde(alias = "pinhole")]
    None,
    /// Radial–tangential: radial `k1 k2 k3`, tangential `p1 p2`.
    #[serde(alias = "radtan", alias = "plumb_bob", alias = "brown_conrady")]
    RadialTangential {
        /// Radial, r².
        #[serde(default)]
        k1: f64,
        /// Radial, r⁴.
        #[serde(default)]
        k2: f64,
        /// Tangential.
        #[serde(default)]
        p1: f64,
        /// Tangential.
        #[serde(default)]
        p2: f64,
        /// Radial, r⁶.
        #[serde(default)]
        k3: f64,
    },
    /// Fisheye / equidistant (Kannala–Brandt): `θd = θ (1 + k1 θ² + k2 θ⁴ + k3 θ⁶ + k4 θ⁸)`.
    #[serde(alias = "equidistant", alias = "kannala_brandt")]
    Fisheye {
        /// θ² term.
        #[serde(default)]
        k1: f64,
        /// θ⁴ term.
        #[serde(default)]
        k2: f64,
        /// θ⁶ term.
        #[serde(default)]
        k3: f64,
        /// θ⁸ term.
        #[serde(default)]
        k4: f64,
    },
}

impl Distortion {
    /// The model `model` with `coefficients`: `none` / `pinhole` (no coefficients);
    /// `radial_tangential` / `radtan` / `plumb_bob` / `brown_conrady` (`k1 k2 p1 p2`, and
    /// optionally `k3`); `fisheye` / `equidistant` / `kannala_brandt` (`k1 k2 k3 k4`). Names
    /// ignore ASCII case. Every coefficient must be finite.
    pub fn from_model(model: &str, coefficients: &[f64]) -> Result<Self, String> {
        if let Some(i) = coefficients.iter().position(|c| !c.is_finite()) {
            return Err(format!("distortion coefficient {i} is not a finite number"));
        }
        let c = coefficients;
        let name = model.trim().to_ascii_lowercase();
        match name.as_str() {
            "none" | "pinhole" if c.is_empty() => Ok(Self::None),
            "radial_tangential" | "radtan" | "plumb_bob" | "brown_conrady"
                if c.len() == 4 || c.len() == 5 =>
            {
                Ok(Self::RadialTangential {
                    k1: c[0],
                    k2: c[1],
                    p1: c[2],
                    p2: c[3],
                    k3: c.get(4).copied().unwrap_or(0.0),
                })
            }
            "fisheye" | "equidistant" | "kannala_brandt" if c.len() == 4 => Ok(Self::Fisheye {
                k1: c[0],
                k2: c[1],
                k3: c[2],
                k4: c[3],
            }),
            "none" | "pinhole" => Err(format!(
                "distortion model {model} takes no coefficients, got {}",
                c.len()
            )),
            "radial_tangential" | "radtan" | "plumb_bob" | "brown_conrady" => Err(format!(
                "distortion model {model} takes 4 or 5 coefficients (k1 k2 p1 p2 [k3]), got {}",
                c.len()
            )),
            "fisheye" | "equidistant" | "kannala_brandt" => Err(format!(
                "distortion model {model} takes 4 coefficients (k1 k2 k3 k4), got {}",
                c.len()
            )),
            _ => Err(format!(
                "unknown distortion model {model:?}: expected radial_tangential or fisheye (or none)"
            )),
        }
    }

    /// Parses the command-line form `MODEL:c1,c2,...` (e.g. `fisheye:-0.02,0.004,0,0`), or
    /// `none`.
    pub fn parse(text: &str) -> Result<Self, String> {
        let (model, list) = text.split_once(':').unwrap_or((text, ""));
        let coefficients = list
            .split(',')
            .map(str::trim)
            .filter(|s| !s.is_empty())
            .map(|s| {
                s.parse::<f64>()
                    .map_err(|_| format!("distortion coefficient {s:?} is not a number"))
            })
            .collect::<Result<Vec<f64>, String>>()?;
        Self::from_model(model, &coefficients)
    }

    /// The canonical model name: `none`, `radial_tangential` or `fisheye`.
    pub fn model_name(&self) -> &'static str {
        match self {
            Self::None => "none",
            Self::RadialTangential { .. } => "radial_tangential",
            Self::Fisheye { .. } => "fisheye",
        }
    }

    /// The coefficients in the model's order (`k1 k2 p1 p2 k3`; `k1 k2 k3 k4`; none).
    pub fn coefficients(&self) -> Vec<f64> {
        match *self {
            Self::None => Vec::new(),
            Self::RadialTangential { k1, k2, p1, p2, k3 } => vec![k1, k2, p1, p2, k3],
            Self::Fisheye { k1, k2, k3, k4 } => vec![k1, k2, k3, k4],
        }
    }

    /// Whether this is [`Distortion::None`].
    pub fn is_none(&self) -> bool {
        matches!(self, Self::None)
    }

    /// Where the undistorted normalised point `(x, y)` appears (see the module docs).
    pub fn distort(&self, x: f64, y: f64) -> [f64; 2] {
        match *self {
            Self::None => [x, y],
            Self::RadialTangential { k1, k2, p1, p2, k3 } => {
                let r2 = x * x + y * y;
                let s = 1.0 + r2 * (k1 + r2 * (k2 + r2 * k3));
                [
                    x * s + 2.0 * p1 * x * y + p2 * (r2 + 2.0 * x * x),
                    y * s + p1 * (r2 + 2.0 * y * y) + 2.0 * p2 * x * y,
                ]
            }
            Self::Fisheye { .. } => {
                let r = x.hypot(y);
                if r < 1e-15 {
                    return [x, y];
                }
                let td = self.fisheye_theta_d(r.atan());
                [x * td / r, y * td / r]
            }
        }
    }

    /// `θd(θ)` of the fisheye model (θ itself for other models).
    fn fisheye_theta_d(&self, t: f64) -> f64 {
        match *self {
            Self::Fisheye { k1, k2, k3, k4 } => {
                let t2 = t * t;
                t * (1.0 + t2 * (k1 + t2 * (k2 + t2 * (k3 + t2 * k4))))
            }
            _ => t,
        }
    }

    /// `dθd/dθ` of the fisheye model (1 for other models).
    fn fisheye_slope(&self, t: f64) -> f64 {
        match *self {
            Self::Fisheye { k1, k2, k3, k4 } => {
                let t2 = t * t;
                1.0 + t2 * (3.0 * k1 + t2 * (5.0 * k2 + t2 * (7.0 * k3 + t2 * 9.0 * k4)))
            }
            _ => 1.0,
        }
    }

    /// The undistorted normalised point that appears at `(xd, yd)`: the inverse of
    /// [`Distortion::distort`] by Newton's method (at most 30 steps, to 1e-12), exact where
    /// the model is invertible. Fisheye angles are capped at [`MAX_FISHEYE_THETA_RAD`].
    pub fn undistort(&self, xd: f64, yd: f64) -> [f64; 2] {
        match *self {
            Self::None => [xd, yd],
            Self::RadialTangential { .. } => {
                let (mut x, mut y) = (xd, yd);
                for _ in 0..30 {
                    let [fx, fy] = self.distort(x, y);
                    let (ex, ey) = (fx - xd, fy - yd);
                    if ex.abs() < 1e-12 && ey.abs() < 1e-12 {
                        break;
                    }
                    let [a, b, c, d] = self.radtan_jacobian(x, y);
                    let det = a * d - b * c;
                    if det.abs() < 1e-12 {
                        break;
                    }
                    x -= (d * ex - b * ey) / det;
                    y -= (-c * ex + a * ey) / det;
                }
                [x, y]
            }
            Self::Fisheye { .. } => {
                let rd = xd.hypot(yd);
                if rd < 1e-15 {
                    return [xd, yd];
                }
                let mut t = rd.min(MAX_FISHEYE_THETA_RAD);
                for _ in 0..30 {
                    let e = self.fisheye_theta_d(t) - rd;
                    let slope = self.fisheye_slope(t);
                    if e.abs() < 1e-12 || slope.abs() < 1e-12 {
                        break;
                    }
                    t = (t - e / slope).clamp(0.0, MAX_FISHEYE_THETA_RAD);
                }
                let r = t.tan();
                [xd * r / rd, yd * r / rd]
            }
        }
    }

    /// The Jacobian `[dxd/dx, dxd/dy, dyd/dx, dyd/dy]` of the radial–tangential model.
    fn radtan_jacobian(&self, x: f64, y: f64) -> [f64; 4] {
        let Self::RadialTangential { k1, k2, p1, p2, k3 } = *self else {
            return [1.0, 0.0, 0.0, 1.0];
        };
        let r2 = x * x + y * y;
        let s = 1.0 + r2 * (k1 + r2 * (k2 + r2 * k3));
        // ds/d(r²), and d(r²)/dx = 2x.
        let ds = k1 + r2 * (2.0 * k2 + 3.0 * k3 * r2);
        [
            s + 2.0 * x * x * ds + 2.0 * p1 * y + 6.0 * p2 * x,
            2.0 * x * y * ds + 2.0 * p1 * x + 2.0 * p2 * y,
            2.0 * x * y * ds + 2.0 * p1 * x + 2.0 * p2 * y,
            s + 2.0 * y * y * ds + 6.0 * p1 * y + 2.0 * p2 * x,
        ]
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn hand_computed_values() {
        // Radial–tangential at (0.1, 0.2): r² = 0.05; s = 1 + 0.1 * 0.05 + 0.01 * 0.0025
        // + 0.001 * 0.000125 = 1.005025125; xd = 0.1 s + 2 * 0.001 * 0.02 + 0.002 * (0.05 +
        // 0.02) = 0.1005025125 + 0.00004 + 0.00014; yd = 0.2 s + 0.001 * (0.05 + 0.08) + 2 *
        // 0.002 * 0.02 = 0.201005025 + 0.00013 + 0.00008.
        let d = Distortion::from_model("radtan", &[0.1, 0.01, 0.001, 0.002, 0.001]).unwrap();
        let [xd, yd] = d.distort(0.1, 0.2);
        assert!((xd - 0.1006825125).abs() < 1e-14, "{xd}");
        assert!((yd - 0.201215025).abs() < 1e-14, "{yd}");
        // Fisheye at (1, 0): θ = π/4; with k1 = 0.1 and the rest 0, θd = θ (1 + 0.1 θ²).
        let f = Distortion::from_model("fisheye", &[0.1, 0.0, 0.0, 0.0]).unwrap();
        let t = std::f64::consts::FRAC_PI_4;
        let [xd, yd] = f.distort(1.0, 0.0);
        assert!((xd - t * (1.0 + 0.1 * t * t)).abs() < 1e-15 && yd == 0.0);
        // A pure equidistant lens (all k 0): a point at 60 degrees appears at radius π/3.
        let e = Distortion::from_model("equidistant", &[0.0; 4]).unwrap();
        let r = 60f64.to_radians().tan();
        let [xd, _] = e.distort(r, 0.0);
        assert!((xd - std::f64::consts::FRAC_PI_3).abs() < 1e-12);
        assert_eq!(Distortion::None.distort(0.3, -0.4), [0.3, -0.4]);
    }

    #[test]
    fn undistort_inverts_distort() {
        let models = [
            // A mild webcam, a strong barrel lens, a 160-degree fisheye (IMX219-like).
            Distortion::from_model("radial_tangential", &[-0.1, 0.02, 0.001, -0.0005]).unwrap(),
            Distortion::from_model("plumb_bob", &[-0.3, 0.09, 0.0, 0.0, -0.01]).unwrap(),
            Distortion::from_model("fisheye", &[-0.02, 0.004, -0.001, 0.0002]).unwrap(),
        ];
        for (m, d) in models.iter().enumerate() {
            for i in -8..=8 {
                for j in -6..=6 {
                    let (x, y) = (i as f64 * 0.1, j as f64 * 0.1);
                    let [xd, yd] = d.distort(x, y);
                    let [xu, yu] = d.undistort(xd, yd);
                    assert!(
                        (xu - x).abs() < 1e-9 && (yu - y).abs() < 1e-9,
                        "model {m} at ({x}, {y}): back at ({xu}, {yu})"
                    );
                }
            }
        }
        // Fisheye beyond 45 degrees: a point at 75 degrees from the axis.
        let f = models[2];
        let r = 75f64.to_radians().tan();
        let [xd, yd] = f.distort(0.6 * r, 0.8 * r);
        let [xu, yu] = f.undistort(xd, yd);
        assert!((xu - 0.6 * r).abs() < 1e-8 && (yu - 0.8 * r).abs() < 1e-8);
    }

    #[test]
    fn names_counts_json_and_the_command_line_form() {
        assert_eq!(Distortion::parse("none").unwrap(), Distortion::None);
        let d = Distortion::parse("fisheye:-0.02, 0.004,0,0").unwrap();
        assert_eq!(d.coefficients(), vec![-0.02, 0.004, 0.0, 0.0]);
        assert_eq!(
            Distortion::parse("RadTan:0.1,0,0,0")
                .unwrap()
                .coefficients(),
            vec![0.1, 0.0, 0.0, 0.0, 0.0]
        );
        assert!(
            Distortion::parse("fisheye:1,2,3")
                .unwrap_err()
                .contains("4 coefficients")
        );
        assert!(
            Distortion::parse("radtan:1,2,3")
                .unwrap_err()
                .contains("4 or 5")
        );
        assert!(
            Distortion::parse("fisheye:1,2,x,4")
                .unwrap_err()
                .contains("\"x\"")
        );
        assert!(
            Distortion::parse("mystery:1")
                .unwrap_err()
                .contains("unknown")
        );
        assert!(Distortion::from_model("fisheye", &[f64::NAN, 0.0, 0.0, 0.0]).is_err());
        let json = serde_json::to_string(&d).unwrap();
        assert_eq!(
            json,
            r#"{"model":"fisheye","k1":-0.02,"k2":0.004,"k3":0.0,"k4":0.0}"#
        );
        assert_eq!(serde_json::from_str::<Distortion>(&json).unwrap(), d);
        // Left-out coefficients are 0, aliases name the same model, unknown fields are errors.
        let plumb: Distortion = serde_json::from_str(r#"{"model":"plumb_bob","k1":0.5}"#).unwrap();
        assert_eq!(plumb.coefficients(), vec![0.5, 0.0, 0.0, 0.0, 0.0]);
        let bad = r#"{"model":"fisheye","p1":1}"#;
        assert!(serde_json::from_str::<Distortion>(bad).is_err());
    }
}
