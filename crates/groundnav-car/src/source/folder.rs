//! A folder of recorded images as a frame source.

use super::{Frame, FrameSource, SourceError, looks_like_image, poses, unix_ms};
use groundnav_protocol::Pose;
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

/// The JPEG and PNG files of a folder, in file-name order, each with its pose.
///
/// Poses come from `poses.json` or `poses.csv` in the folder (see [`poses`]); without either,
/// every frame gets the fixed pose given to [`FolderSource::open`].
#[derive(Debug)]
pub struct FolderSource {
    files: Vec<(PathBuf, Pose)>,
    next: usize,
    repeat: bool,
}

/// Poses by image file name.
type PoseMap = BTreeMap<String, Pose>;

fn io(path: &Path, e: std::io::Error) -> SourceError {
    SourceError::Io {
        path: path.to_path_buf(),
        message: e.to_string(),
    }
}

fn is_image_name(path: &Path) -> bool {
    path.extension()
        .and_then(|e| e.to_str())
        .map(|e| matches!(e.to_ascii_lowercase().as_str(), "jpg" | "jpeg" | "png"))
        .unwrap_or(false)
}

impl FolderSource {
    /// Lists the images of `dir` and their poses; `fixed_pose` is used when the folder has no
    /// poses file; with `repeat` the folder is played again from the start instead of ending.
    pub fn open(dir: &Path, fixed_pose: Pose, repeat: bool) -> Result<Self, SourceError> {
        let mut names: Vec<String> = Vec::new();
        for entry in std::fs::read_dir(dir).map_err(|e| io(dir, e))? {
            let entry = entry.map_err(|e| io(dir, e))?;
            let path = entry.path();
            if path.is_file()
                && is_image_name(&path)
                && let Some(name) = path.file_name().and_then(|n| n.to_str())
            {
                names.push(name.to_string());
            }
        }
        if names.is_empty() {
            return Err(SourceError::Empty(dir.to_path_buf()));
        }
        names.sort();
        let poses = Self::read_poses(dir)?;
        let files = match poses {
            None => names
                .iter()
                .map(|n| (dir.join(n), fixed_pose))
                .collect::<Vec<_>>(),
            Some((poses_path, map)) => {
                let mut files = Vec::with_capacity(names.len());
                for n in &names {
                    let pose = map.get(n).ok_or_else(|| SourceError::Poses {
                        path: poses_path.clone(),
                        message: format!("no pose for image {n}"),
                    })?;
                    files.push((dir.join(n), *pose));
                }
                if let Some(extra) = map.keys().find(|k| !names.contains(k)) {
                    return Err(SourceError::Poses {
                        path: poses_path,
                        message: format!("pose for {extra}, which is not an image of the folder"),
                    });
                }
                files
            }
        };
        Ok(FolderSource {
            files,
            next: 0,
            repeat,
        })
    }

    fn read_poses(dir: &Path) -> Result<Option<(PathBuf, PoseMap)>, SourceError> {
        let json = dir.join("poses.json");
        let csv = dir.join("poses.csv");
        if json.is_file() && csv.is_file() {
            return Err(SourceError::Poses {
                path: dir.to_path_buf(),
                message: "both poses.json and poses.csv: keep one".into(),
            });
        }
        if json.is_file() {
            let text = std::fs::read_to_string(&json).map_err(|e| io(&json, e))?;
            return Ok(Some((json.clone(), poses::parse_json(&text, &json)?)));
        }
        if csv.is_file() {
            let text = std::fs::read_to_string(&csv).map_err(|e| io(&csv, e))?;
            return Ok(Some((csv.clone(), poses::parse_csv(&text, &csv)?)));
        }
        Ok(None)
    }

    /// The images in the order they are sent, with their poses.
    pub fn files(&self) -> &[(PathBuf, Pose)] {
        &self.files
    }
}

impl FrameSource for FolderSource {
    fn next_frame(&mut self) -> Result<Option<Frame>, SourceError> {
        if self.next >= self.files.len() {
            if !self.repeat {
                return Ok(None);
            }
            self.next = 0;
        }
        let (path, pose) = &self.files[self.next];
        self.next += 1;
        let image = std::fs::read(path).map_err(|e| io(path, e))?;
        if !looks_like_image(&image) {
            return Err(SourceError::NotAnImage(path.clone()));
        }
        Ok(Some(Frame {
            image,
            pose: *pose,
            captured_ms: unix_ms(),
            camera_pan_rad: None,
        }))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const PNG: &[u8] = b"\x89PNG\r\n\x1a\nfake";
    const JPG: &[u8] = b"\xFF\xD8\xFF\xE0fake";

    fn origin() -> Pose {
        Pose {
            x_m: 0.0,
            y_m: 0.0,
            yaw_rad: 0.0,
        }
    }

    #[test]
    fn images_come_in_name_order_with_their_poses() {
        let d = tempfile::tempdir().unwrap();
        std::fs::write(d.path().join("b.png"), PNG).unwrap();
        std::fs::write(d.path().join("a.JPG"), JPG).unwrap();
        std::fs::write(d.path().join("notes.txt"), "x").unwrap();
        std::fs::write(
            d.path().join("poses.csv"),
            "file,x_m,y_m,yaw_rad\na.JPG,1,2,0.5\nb.png,3,4,-0.5\n",
        )
        .unwrap();
        let mut s = FolderSource::open(d.path(), origin(), false).unwrap();
        let f1 = s.next_frame().unwrap().unwrap();
        assert_eq!(f1.image, JPG);
        assert_eq!((f1.pose.x_m, f1.pose.y_m, f1.pose.yaw_rad), (1.0, 2.0, 0.5));
        let f2 = s.next_frame().unwrap().unwrap();
        assert_eq!(f2.image, PNG);
        assert_eq!(f2.pose.x_m, 3.0);
        assert!(s.next_frame().unwrap().is_none());
    }

    #[test]
    fn without_poses_the_fixed_pose_is_used_and_repeat_loops() {
        let d = tempfile::tempdir().unwrap();
        std::fs::write(d.path().join("0001.png"), PNG).unwrap();
        let fixed = Pose {
            x_m: 0.5,
            y_m: 0.25,
            yaw_rad: 1.0,
        };
        let mut s = FolderSource::open(d.path(), fixed, true).unwrap();
        for _ in 0..3 {
            assert_eq!(s.next_frame().unwrap().unwrap().pose, fixed);
        }
    }

    #[test]
    fn bad_folders_are_named() {
        let d = tempfile::tempdir().unwrap();
        assert!(matches!(
            FolderSource::open(d.path(), origin(), false),
            Err(SourceError::Empty(_))
        ));
        std::fs::write(d.path().join("a.png"), PNG).unwrap();
        std::fs::write(d.path().join("b.png"), b"not an image").unwrap();
        std::fs::write(
            d.path().join("poses.json"),
            r#"[{"file":"a.png","x_m":0,"y_m":0,"yaw_rad":0}]"#,
        )
        .unwrap();
        let e = FolderSource::open(d.path(), origin(), false).unwrap_err();
        assert!(e.to_string().contains("no pose for image b.png"), "{e}");
        std::fs::remove_file(d.path().join("poses.json")).unwrap();
        let mut s = FolderSource::open(d.path(), origin(), false).unwrap();
        s.next_frame().unwrap();
        assert!(matches!(s.next_frame(), Err(SourceError::NotAnImage(_))));
        assert!(FolderSource::open(&d.path().join("missing"), origin(), false).is_err());
    }
}
