//! LabelMe JSON polygon annotations as training labels.
//!
//! A LabelMe file (the JSON of the `labelme` annotation tool) looks like
//!
//! ```json
//! {"imagePath": "kitchen.jpg", "imageHeight": 480, "imageWidth": 640, "imageData": null,
//!  "shapes": [{"label": "floor", "points": [[0, 300], [640, 280], [640, 480], [0, 480]],
//!              "shape_type": "polygon"}]}
//! ```
//!
//! **Image.** `imageData` (base64 of the image file's bytes) when present and not null, as
//! the tool itself does; otherwise `imagePath`, relative to the JSON file's folder (Windows
//! separators `\` are accepted). The decoded image must be `imageWidth x imageHeight` when
//! those fields are given.
//!
//! **Labels.** A shape is floor when its label is `floor` or `ground`, *ignore* when it is
//! `ignore`, ignoring ASCII case and surrounding spaces ([`label_class`]); every other label
//! (`notfloor`, `chair`, ...) is not floor. Ignore marks pixels whose label is uncertain:
//! evaluation leaves them out of every score; training (which reads only the floor mask)
//! takes them for non-floor.
//!
//! **Painting order (holes).** Shapes are painted in file order onto an all-non-floor mask,
//! later shapes over earlier ones, as the tool's own `shapes_to_label` does: a shape sets its
//! pixels to its class (floor, ignore or non-floor). So an object (or a "hole") drawn after the
//! floor polygon is cut out of it, an ignore shape drawn after it takes its pixels out of the
//! scores, while a floor polygon drawn after an object covers it again. Pixels under no shape
//! are non-floor.
//!
//! **Geometry.** Coordinates are in pixels with LabelMe's (Qt's) convention: pixel `(i, j)`
//! covers `[i, i+1) x [j, j+1)`, so its centre is `(i + 0.5, j + 0.5)`. A pixel is inside a
//! shape when its centre is, exactly: polygons by the even-odd rule with the half-open
//! crossing test of [`crate::polygon`] (an exact scanline fill, so a polygon traced along pixel
//! edges gives back exactly the pixels it encloses), `rectangle` as the polygon of its two
//! corners, `circle` (centre, a point on the rim) as `distance < radius`. Shapes without
//! area (`line`, `linestrip`, `point`) change nothing; a floor shape of any other type is
//! an error. A missing or null `shape_type` means `polygon` (older LabelMe files).

use crate::polygon::fill_polygon;
use groundnav_core::image_io::{DecodeLimits, decode, read_file};
use image::{GrayImage, Luma, RgbImage};
use serde::Deserialize;
use std::path::{Path, PathBuf};

/// Why a LabelMe file could not be used; every variant's message starts with the file.
#[derive(Debug, thiserror::Error)]
#[error("{file}: {reason}")]
pub struct LabelmeError {
    /// The JSON file.
    pub file: String,
    /// What is wrong with it.
    pub reason: String,
}

/// One shape of a LabelMe file.
#[derive(Debug, Clone, PartialEq, Deserialize)]
pub struct Shape {
    /// The class name; `floor` / `ground` (any case) are floor.
    pub label: String,
    /// Vertices `[x, y]` in pixels (see the module docs for the convention).
    pub points: Vec<[f64; 2]>,
    /// `polygon` (also when absent or null), `rectangle`, `circle`, `line`, `linestrip`,
    /// `point`, ...
    #[serde(default)]
    pub shape_type: Option<String>,
}

/// The fields of a LabelMe file that training reads (others are ignored).
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(rename_all = "camelCase")]
pub struct LabelmeFile {
    /// The image file, relative to the JSON file's folder.
    #[serde(default)]
    pub image_path: Option<String>,
    /// Base64 of the image file's bytes (JPEG or PNG), if embedded.
    #[serde(default)]
    pub image_data: Option<String>,
    /// Image height, pixels.
    #[serde(default)]
    pub image_height: Option<u32>,
    /// Image width, pixels.
    #[serde(default)]
    pub image_width: Option<u32>,
    /// The annotations, painted in order.
    pub shapes: Vec<Shape>,
}

/// Whether a LabelMe label names floor: `floor` or `ground`, ignoring ASCII case and
/// surrounding whitespace.
pub fn is_floor_label(label: &str) -> bool {
    let l = label.trim();
    l.eq_ignore_ascii_case("floor") || l.eq_ignore_ascii_case("ground")
}

/// What a shape's label says about its pixels.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum LabelClass {
    /// `floor` or `ground`.
    Floor,
    /// `ignore`: uncertain, left out of every score.
    Ignore,
    /// Anything else (`notfloor`, an object's name).
    NotFloor,
}

/// The class of a LabelMe label (ASCII case and surrounding whitespace ignored): see
/// [`LabelClass`].
pub fn label_class(label: &str) -> LabelClass {
    if is_floor_label(label) {
        LabelClass::Floor
    } else if label.trim().eq_ignore_ascii_case("ignore") {
        LabelClass::Ignore
    } else {
        LabelClass::NotFloor
    }
}

/// The pixels (row-major, `width x height`) whose centres are inside `shape`; `Ok(None)` for
/// shapes without area. `Err` gives the reason for a shape that cannot be drawn.
pub fn shape_pixels(
    shape: &Shape,
    width: usize,
    height: usize,
) -> Result<Option<Vec<bool>>, String> {
    let kind = shape.shape_type.as_deref().unwrap_or("polygon");
    if shape.points.iter().flatten().any(|v| !v.is_finite()) {
        return Err("a point is not a finite number".into());
    }
    // Shift by half a pixel: `fill_polygon` puts pixel centres at integer coordinates.
    let shifted = |pts: &[[f64; 2]]| -> Vec<[f64; 2]> {
        pts.iter().map(|p| [p[0] - 0.5, p[1] - 0.5]).collect()
    };
    match kind {
        "polygon" => {
            if shape.points.len() < 3 {
                return Err(format!(
                    "a polygon needs at least 3 points, this one has {}",
                    shape.points.len()
                ));
            }
            Ok(Some(fill_polygon(&shifted(&shape.points), width, height)))
        }
        "rectangle" => {
            let [a, b] = match shape.points.as_slice() {
                [a, b] => [*a, *b],
                _ => return Err("a rectangle needs exactly 2 points".into()),
            };
            let corners = [a, [b[0], a[1]], b, [a[0], b[1]]];
            Ok(Some(fill_polygon(&shifted(&corners), width, height)))
        }
        "circle" => {
            let [c, r] = match shape.points.as_slice() {
                [c, r] => [*c, *r],
                _ => return Err("a circle needs exactly 2 points (centre, rim)".into()),
            };
            let r2 = (r[0] - c[0]).powi(2) + (r[1] - c[1]).powi(2);
            Ok(Some(
                (0..width * height)
                    .map(|i| {
                        let x = (i % width) as f64 + 0.5 - c[0];
                        let y = (i / width) as f64 + 0.5 - c[1];
                        x * x + y * y < r2
                    })
                    .collect(),
            ))
        }
        "line" | "linestrip" | "point" | "points" => Ok(None),
        other => Err(format!("shape type `{other}` is not supported")),
    }
}

/// The labels of an image, row-major: floor pixels and ignored pixels (never both).
#[derive(Debug, Clone, PartialEq)]
pub struct LabelMasks {
    /// Pixels painted floor last.
    pub floor: Vec<bool>,
    /// Pixels painted ignore last.
    pub ignore: Vec<bool>,
}

/// The class of every pixel of a `width x height` image under `shapes`, painted in order
/// (see the module docs). `Err` names the floor or ignore shape (index from 0) that cannot be
/// drawn; a non-floor shape that cannot be drawn is skipped (it could only clear floor).
pub fn label_masks(shapes: &[Shape], width: u32, height: u32) -> Result<LabelMasks, String> {
    let (w, h) = (width as usize, height as usize);
    let mut class = vec![LabelClass::NotFloor; w * h];
    for (i, shape) in shapes.iter().enumerate() {
        let c = label_class(&shape.label);
        match shape_pixels(shape, w, h) {
            Ok(Some(px)) => class
                .iter_mut()
                .zip(px)
                .filter(|(_, inside)| *inside)
                .for_each(|(m, _)| *m = c),
            Ok(None) => {}
            Err(reason) if c != LabelClass::NotFloor => {
                return Err(format!("shape {i} (label \"{}\"): {reason}", shape.label));
            }
            // Its points are still checked above, so only unsupported types land here.
            Err(_) => {}
        }
    }
    Ok(LabelMasks {
        floor: class.iter().map(|&c| c == LabelClass::Floor).collect(),
        ignore: class.iter().map(|&c| c == LabelClass::Ignore).collect(),
    })
}

/// A row-major mask as a grey image (255 = set, 0 = not).
fn mask_image(mask: &[bool], width: u32, height: u32) -> GrayImage {
    GrayImage::from_fn(width, height, |x, y| {
        Luma([if mask[(y * width + x) as usize] {
            255
        } else {
            0
        }])
    })
}

/// The floor mask (255 = floor, 0 = not) of `shapes` on a `width x height` image, painted in
/// order (see the module docs; ignored pixels are 0). `Err` names the shape (index from 0)
/// that cannot be drawn.
pub fn floor_mask(shapes: &[Shape], width: u32, height: u32) -> Result<GrayImage, String> {
    let m = label_masks(shapes, width, height)?;
    Ok(mask_image(&m.floor, width, height))
}

/// Decodes standard base64 (RFC 4648 alphabet `+/`, or the URL-safe `-_`), ignoring ASCII
/// whitespace; padding `=` is optional. The decoding is the `base64` crate's.
pub fn decode_base64(text: &str) -> Result<Vec<u8>, String> {
    use base64::Engine;
    use base64::alphabet;
    use base64::engine::{DecodePaddingMode, GeneralPurpose, GeneralPurposeConfig};
    let compact: String = text
        .chars()
        .filter(|c| !matches!(c, ' ' | '\t' | '\r' | '\n'))
        .collect();
    let config =
        GeneralPurposeConfig::new().with_decode_padding_mode(DecodePaddingMode::Indifferent);
    let url_safe = compact.contains(['-', '_']);
    let engine = GeneralPurpose::new(
        if url_safe {
            &alphabet::URL_SAFE
        } else {
            &alphabet::STANDARD
        },
        config,
    );
    engine.decode(compact).map_err(|e| e.to_string())
}

/// One annotated image: the frame, its floor mask (255 = floor) and its ignore mask (255 =
/// uncertain, left out of scores), all the same size.
#[derive(Debug, Clone, PartialEq)]
pub struct LabelmeImage {
    /// The JSON file it came from.
    pub json: PathBuf,
    /// The image, RGB.
    pub frame: RgbImage,
    /// The floor mask.
    pub floor: GrayImage,
    /// The ignored pixels (never floor in `floor`).
    pub ignore: GrayImage,
}

/// Reads a LabelMe JSON file, its image (embedded or next to it) and rasterises its floor.
pub fn load(json: &Path, limits: &DecodeLimits) -> Result<LabelmeImage, LabelmeError> {
    let err = |reason: String| LabelmeError {
        file: json.display().to_string(),
        reason,
    };
    let text = std::fs::read_to_string(json).map_err(|e| err(format!("cannot read: {e}")))?;
    let file: LabelmeFile =
        serde_json::from_str(&text).map_err(|e| err(format!("not a LabelMe JSON file: {e}")))?;
    let image = match (&file.image_data, &file.image_path) {
        (Some(data), _) if !data.trim().is_empty() => {
            let bytes = decode_base64(data).map_err(|e| err(format!("imageData: {e}")))?;
            decode(&bytes, limits).map_err(|e| err(format!("imageData: {e}")))?
        }
        (_, Some(rel)) if !rel.trim().is_empty() => {
            let rel = rel.replace('\\', "/");
            let path = json.parent().unwrap_or(Path::new(".")).join(&rel);
            read_file(&path, limits).map_err(|e| err(format!("imagePath {rel}: {e}")))?
        }
        _ => return Err(err("neither imageData nor imagePath names an image".into())),
    };
    let frame = image.to_rgb8();
    let (w, h) = frame.dimensions();
    if file.image_width.is_some_and(|fw| fw != w) || file.image_height.is_some_and(|fh| fh != h) {
        return Err(err(format!(
            "imageWidth x imageHeight say {}x{} but the image is {w}x{h} pixels",
            file.image_width.unwrap_or(w),
            file.image_height.unwrap_or(h)
        )));
    }
    let masks = label_masks(&file.shapes, w, h).map_err(err)?;
    Ok(LabelmeImage {
        json: json.to_path_buf(),
        frame,
        floor: mask_image(&masks.floor, w, h),
        ignore: mask_image(&masks.ignore, w, h),
    })
}

/// The `*.json` files of a folder (not recursive), sorted by name.
pub fn json_files(dir: &Path) -> std::io::Result<Vec<PathBuf>> {
    let mut files: Vec<PathBuf> = std::fs::read_dir(dir)?
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| {
            p.is_file()
                && p.extension()
                    .is_some_and(|e| e.eq_ignore_ascii_case("json"))
        })
        .collect();
    files.sort();
    Ok(files)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::polygon::point_in_polygon;

    fn poly(label: &str, pts: &[[f64; 2]]) -> Shape {
        Shape {
            label: label.into(),
            points: pts.to_vec(),
            shape_type: Some("polygon".into()),
        }
    }

    /// Brute force: every pixel centre `(x + 0.5, y + 0.5)` tested against the polygon.
    fn brute(pts: &[[f64; 2]], w: usize, h: usize) -> Vec<bool> {
        (0..w * h)
            .map(|i| point_in_polygon(pts, (i % w) as f64 + 0.5, (i / w) as f64 + 0.5))
            .collect()
    }

    #[test]
    fn scanline_fill_equals_point_in_polygon_on_small_polygons() {
        // Deterministic pseudo-random polygons (3..9 vertices, some self-intersecting, some
        // partly outside, vertices on pixel corners, centres and in between) on 13x11.
        let mut s = 0x2545_f491_4f6c_dd1du64;
        let mut next = move || {
            s ^= s << 13;
            s ^= s >> 7;
            s ^= s << 17;
            s
        };
        for case in 0..400 {
            let n = 3 + (next() % 7) as usize;
            let pts: Vec<[f64; 2]> = (0..n)
                .map(|_| {
                    let q = |r: u64| -> f64 {
                        match case % 3 {
                            0 => (r % 17) as f64 - 2.0,          // pixel corners
                            1 => (r % 34) as f64 * 0.5 - 2.0,    // corners and centres
                            _ => (r % 1700) as f64 * 0.01 - 2.0, // anywhere
                        }
                    };
                    [q(next()), q(next())]
                })
                .collect();
            let got = shape_pixels(&poly("floor", &pts), 13, 11).unwrap().unwrap();
            assert_eq!(got, brute(&pts, 13, 11), "case {case}: {pts:?}");
        }
    }

    #[test]
    fn a_polygon_along_pixel_edges_gives_back_its_pixels() {
        // An L traced along pixel edges: pixels x 1..4, y 1..3 plus x 1..2, y 3..6.
        let l = [
            [1.0, 1.0],
            [4.0, 1.0],
            [4.0, 3.0],
            [2.0, 3.0],
            [2.0, 6.0],
            [1.0, 6.0],
        ];
        let m = shape_pixels(&poly("floor", &l), 6, 7).unwrap().unwrap();
        let want: Vec<bool> = (0..42)
            .map(|i| {
                let (x, y) = (i % 6, i / 6);
                (1..4).contains(&x) && (1..3).contains(&y) || x == 1 && (3..6).contains(&y)
            })
            .collect();
        assert_eq!(m, want);
        assert_eq!(m.iter().filter(|&&v| v).count(), 6 + 3);
    }

    #[test]
    fn later_shapes_paint_over_earlier_ones_and_labels_ignore_case() {
        let shapes = vec![
            poly(" Floor ", &[[0.0, 0.0], [8.0, 0.0], [8.0, 4.0], [0.0, 4.0]]),
            // A chair drawn over the floor: a hole.
            Shape {
                label: "chair".into(),
                points: vec![[2.0, 1.0], [4.0, 3.0]],
                shape_type: Some("rectangle".into()),
            },
            // Ground drawn again over part of the chair (null shape_type = polygon).
            Shape {
                label: "GROUND".into(),
                points: vec![[3.0, 1.0], [4.0, 1.0], [4.0, 3.0], [3.0, 3.0]],
                shape_type: None,
            },
            // A line has no area.
            Shape {
                label: "floor".into(),
                points: vec![[0.0, 0.0], [8.0, 4.0]],
                shape_type: Some("line".into()),
            },
        ];
        let m = floor_mask(&shapes, 8, 4).unwrap();
        let floor: Vec<bool> = m.as_raw().iter().map(|&v| v == 255).collect();
        let hole: Vec<usize> = (0..32).filter(|&i| !floor[i]).collect();
        // The chair covered x 2..4, y 1..3; the ground put back x = 3.
        assert_eq!(hole, vec![8 + 2, 16 + 2]);
        assert!(is_floor_label("Ground") && !is_floor_label("floor mat"));
    }

    #[test]
    fn notfloor_cuts_floor_and_ignore_is_its_own_class() {
        let rect = |label: &str, a: [f64; 2], b: [f64; 2]| Shape {
            label: label.into(),
            points: vec![a, b],
            shape_type: Some("rectangle".into()),
        };
        // 6x2: floor everywhere, a notfloor box over x 0..2, an ignore box over x 4..6 of the
        // bottom row, then floor again over x 5..6 of the bottom row.
        let shapes = vec![
            rect("floor", [0.0, 0.0], [6.0, 2.0]),
            rect("notfloor", [0.0, 0.0], [2.0, 2.0]),
            rect(" Ignore", [4.0, 1.0], [6.0, 2.0]),
            rect("floor", [5.0, 1.0], [6.0, 2.0]),
        ];
        let m = label_masks(&shapes, 6, 2).unwrap();
        let bits = |v: &[bool]| {
            v.iter()
                .map(|&b| if b { '1' } else { '0' })
                .collect::<String>()
        };
        assert_eq!(bits(&m.floor), "001111001101");
        assert_eq!(bits(&m.ignore), "000000000010");
        assert_eq!(label_class("NOTFLOOR"), LabelClass::NotFloor);
        assert_eq!(label_class("ignore "), LabelClass::Ignore);
        assert_eq!(label_class("ground"), LabelClass::Floor);
        // An ignore shape that cannot be drawn is an error, like a floor one.
        let bad = Shape {
            label: "ignore".into(),
            points: vec![[0.0, 0.0], [1.0, 1.0]],
            shape_type: None,
        };
        assert!(label_masks(&[bad], 4, 4).unwrap_err().contains("shape 0"));
    }

    #[test]
    fn circles_and_bad_shapes() {
        let c = Shape {
            label: "floor".into(),
            points: vec![[5.0, 5.0], [5.0, 7.0]],
            shape_type: Some("circle".into()),
        };
        // Radius 2 around (5, 5): pixel centres (x + 0.5, y + 0.5) with distance < 2.
        let m = shape_pixels(&c, 10, 10).unwrap().unwrap();
        assert_eq!(m.iter().filter(|&&v| v).count(), 12);
        let two = poly("floor", &[[0.0, 0.0], [3.0, 3.0]]);
        let e = floor_mask(std::slice::from_ref(&two), 4, 4).unwrap_err();
        assert!(e.contains("shape 0") && e.contains("3 points"), "{e}");
        // The same degenerate shape under another label is skipped.
        assert!(floor_mask(&[poly("wall", &two.points)], 4, 4).is_ok());
        let odd = Shape {
            shape_type: Some("mask".into()),
            ..poly("floor", &[[0.0, 0.0], [3.0, 0.0], [3.0, 3.0]])
        };
        assert!(floor_mask(&[odd], 4, 4).unwrap_err().contains("`mask`"));
    }

    #[test]
    fn base64_round_trip() {
        assert_eq!(decode_base64("TWFu").unwrap(), b"Man");
        assert_eq!(decode_base64("TWE=").unwrap(), b"Ma");
        assert_eq!(decode_base64("TQ==\n").unwrap(), b"M");
        assert_eq!(decode_base64("TQ").unwrap(), b"M");
        assert_eq!(decode_base64("").unwrap(), b"");
        assert_eq!(decode_base64("+/+/").unwrap(), vec![0xfb, 0xff, 0xbf]);
        assert!(decode_base64("TQ=a").is_err());
        assert!(decode_base64("T").is_err());
        assert!(decode_base64("T*Q=").is_err());
        assert_eq!(decode_base64("-_-_").unwrap(), vec![0xfb, 0xff, 0xbf]);
        assert_eq!(decode_base64("TW\r\nFu").unwrap(), b"Man");
    }

    #[test]
    fn files_with_embedded_or_adjacent_images() {
        let dir = std::env::temp_dir().join(format!("labelme-test-{}", std::process::id()));
        std::fs::create_dir_all(dir.join("img")).unwrap();
        let frame = RgbImage::from_fn(6, 4, |x, y| image::Rgb([x as u8 * 40, y as u8 * 60, 7]));
        frame.save(dir.join("img/a.png")).unwrap();
        let shapes = r#"[{"label": "floor", "points": [[0, 2], [6, 2], [6, 4], [0, 4]], "shape_type": "polygon"}]"#;
        std::fs::write(
            dir.join("a.json"),
            format!(
                r#"{{"imagePath": "img\\a.png", "imageData": null, "imageHeight": 4, "imageWidth": 6, "shapes": {shapes}}}"#
            ),
        )
        .unwrap();
        let got = load(&dir.join("a.json"), &DecodeLimits::default()).unwrap();
        assert_eq!(got.frame, frame);
        let floor: Vec<bool> = got.floor.as_raw().iter().map(|&v| v == 255).collect();
        assert_eq!(floor, (0..24).map(|i| i >= 12).collect::<Vec<_>>());
        // The same image embedded as base64 (written here with a tiny encoder).
        let bytes = std::fs::read(dir.join("img/a.png")).unwrap();
        let b64 = encode_base64(&bytes);
        std::fs::write(
            dir.join("b.json"),
            format!(r#"{{"imagePath": "missing.png", "imageData": "{b64}", "shapes": {shapes}}}"#),
        )
        .unwrap();
        assert_eq!(
            load(&dir.join("b.json"), &DecodeLimits::default())
                .unwrap()
                .frame,
            frame
        );
        // Errors name the file and the cause.
        std::fs::write(
            dir.join("c.json"),
            format!(r#"{{"imagePath": "img/a.png", "imageWidth": 7, "shapes": {shapes}}}"#),
        )
        .unwrap();
        let e = load(&dir.join("c.json"), &DecodeLimits::default())
            .unwrap_err()
            .to_string();
        assert!(e.contains("c.json") && e.contains("7x4"), "{e}");
        std::fs::write(
            dir.join("d.json"),
            r#"{"imagePath": "nope.png", "shapes": []}"#,
        )
        .unwrap();
        let e = load(&dir.join("d.json"), &DecodeLimits::default())
            .unwrap_err()
            .to_string();
        assert!(e.contains("d.json") && e.contains("nope.png"), "{e}");
        std::fs::write(dir.join("e.json"), r#"{"shapes": 3}"#).unwrap();
        let e = load(&dir.join("e.json"), &DecodeLimits::default())
            .unwrap_err()
            .to_string();
        assert!(e.contains("e.json") && e.contains("not a LabelMe"), "{e}");
        let names: Vec<String> = json_files(&dir)
            .unwrap()
            .iter()
            .map(|p| p.file_name().unwrap().to_string_lossy().into_owned())
            .collect();
        assert_eq!(names, ["a.json", "b.json", "c.json", "d.json", "e.json"]);
        std::fs::remove_dir_all(&dir).unwrap();
    }

    fn encode_base64(bytes: &[u8]) -> String {
        const A: &[u8; 64] = b"ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz0123456789+/";
        let mut s = String::new();
        for c in bytes.chunks(3) {
            let v = (u32::from(c[0]) << 16)
                | (u32::from(*c.get(1).unwrap_or(&0)) << 8)
                | u32::from(*c.get(2).unwrap_or(&0));
            for k in 0..=c.len() {
                s.push(A[(v >> (18 - 6 * k) & 63) as usize] as char);
            }
        }
        while !s.len().is_multiple_of(4) {
            s.push('=');
        }
        s
    }
}
