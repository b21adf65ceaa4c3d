//! Reading a dataset folder and its scenes.

use super::{DatasetError, SceneMeta};
use crate::grid::OccupancyGrid;
use crate::image_io::{self, DecodeLimits};
use image::{DynamicImage, GrayImage, ImageBuffer, Luma, RgbImage};
use std::path::{Path, PathBuf};

/// A 16-bit single-channel image (depth in millimetres).
pub type DepthImage = ImageBuffer<Luma<u16>, Vec<u16>>;

/// The files a scene may have.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum SceneFile {
    /// `frame0.png`
    Frame0,
    /// `frame1.png`
    Frame1,
    /// `floor0.png`
    Floor0,
    /// `depth0.png`
    Depth0,
    /// `meta.json`
    Meta,
    /// `map.png`
    Map,
}

impl SceneFile {
    /// Every file, in the order of `DATASET.md`.
    pub const ALL: [SceneFile; 6] = [
        Self::Frame0,
        Self::Frame1,
        Self::Floor0,
        Self::Depth0,
        Self::Meta,
        Self::Map,
    ];

    /// The file's name.
    pub fn name(self) -> &'static str {
        match self {
            Self::Frame0 => "frame0.png",
            Self::Frame1 => "frame1.png",
            Self::Floor0 => "floor0.png",
            Self::Depth0 => "depth0.png",
            Self::Meta => "meta.json",
            Self::Map => "map.png",
        }
    }
}

/// A dataset folder (`DIR/scenes/*`).
#[derive(Debug, Clone)]
pub struct Dataset {
    root: PathBuf,
    scenes: Vec<Scene>,
}

impl Dataset {
    /// Opens a dataset: lists the scene folders under `dir/scenes`, sorted by name. Nothing is
    /// read until a scene's file is asked for.
    ///
    /// Files beside the scene folders are ignored, but a link under `scenes/` that leads nowhere
    /// and a `scenes/` folder with no scene in it are errors: an evaluation over no scenes, or
    /// over fewer than the user linked, would otherwise report a result for data it never read.
    pub fn open(dir: &Path) -> Result<Self, DatasetError> {
        let not_a_dataset = |reason: String| DatasetError::NotADataset {
            path: dir.display().to_string(),
            reason,
        };
        let scenes_dir = dir.join("scenes");
        let entries = std::fs::read_dir(&scenes_dir)
            .map_err(|e| not_a_dataset(format!("cannot list {}: {e}", scenes_dir.display())))?;
        let mut scenes = Vec::new();
        for entry in entries {
            let entry = entry.map_err(|e| not_a_dataset(e.to_string()))?;
            let path = entry.path();
            if path.is_dir() {
                scenes.push(Scene::at(&path));
            } else if !path.exists() {
                // `exists` follows links: only a dangling link gets here.
                return Err(not_a_dataset(format!(
                    "{} is a link to nothing",
                    path.display()
                )));
            }
        }
        if scenes.is_empty() {
            return Err(not_a_dataset(format!(
                "{} holds no scene folders",
                scenes_dir.display()
            )));
        }
        scenes.sort_by(|a, b| a.name.cmp(&b.name));
        Ok(Self {
            root: dir.to_path_buf(),
            scenes,
        })
    }

    /// The dataset's folder.
    pub fn root(&self) -> &Path {
        &self.root
    }

    /// The scenes, sorted by name.
    pub fn scenes(&self) -> &[Scene] {
        &self.scenes
    }
}

/// One scene folder.
#[derive(Debug, Clone)]
pub struct Scene {
    name: String,
    dir: PathBuf,
}

/// Limits for reading dataset images (they are trusted less than code, more than requests).
fn dataset_limits() -> DecodeLimits {
    DecodeLimits {
        max_width: 8192,
        max_height: 8192,
        max_alloc_bytes: 512 * 1024 * 1024,
    }
}

impl Scene {
    /// The scene in folder `dir`; its name is the folder's name.
    pub fn at(dir: &Path) -> Self {
        let name = dir
            .file_name()
            .map(|n| n.to_string_lossy().into_owned())
            .unwrap_or_default();
        Self {
            name,
            dir: dir.to_path_buf(),
        }
    }

    /// The scene's name (its folder's name).
    pub fn name(&self) -> &str {
        &self.name
    }

    /// The scene's folder.
    pub fn dir(&self) -> &Path {
        &self.dir
    }

    /// The path of one of the scene's files (whether or not it exists).
    pub fn path(&self, file: SceneFile) -> PathBuf {
        self.dir.join(file.name())
    }

    /// Whether the scene has a file.
    pub fn has(&self, file: SceneFile) -> bool {
        self.path(file).is_file()
    }

    /// The files the scene has.
    pub fn files(&self) -> Vec<SceneFile> {
        SceneFile::ALL
            .into_iter()
            .filter(|f| self.has(*f))
            .collect()
    }

    fn missing(&self, file: SceneFile) -> DatasetError {
        DatasetError::Missing {
            scene: self.name.clone(),
            file: file.name(),
        }
    }

    fn malformed(&self, file: SceneFile, reason: impl Into<String>) -> DatasetError {
        DatasetError::Malformed {
            scene: self.name.clone(),
            file: file.name(),
            reason: reason.into(),
        }
    }

    fn image(&self, file: SceneFile) -> Result<DynamicImage, DatasetError> {
        if !self.has(file) {
            return Err(self.missing(file));
        }
        image_io::read_file(&self.path(file), &dataset_limits())
            .map_err(|e| self.malformed(file, e.to_string()))
    }

    /// Reads and checks `meta.json`.
    pub fn meta(&self) -> Result<SceneMeta, DatasetError> {
        let file = SceneFile::Meta;
        if !self.has(file) {
            return Err(self.missing(file));
        }
        let text = std::fs::read_to_string(self.path(file))
            .map_err(|e| self.malformed(file, e.to_string()))?;
        SceneMeta::from_json(&text).map_err(|e| self.malformed(file, e))
    }

    fn rgb(&self, file: SceneFile) -> Result<RgbImage, DatasetError> {
        match self.image(file)? {
            DynamicImage::ImageRgb8(img) => Ok(img),
            DynamicImage::ImageRgba8(img) => Ok(DynamicImage::ImageRgba8(img).to_rgb8()),
            DynamicImage::ImageLuma8(img) => Ok(DynamicImage::ImageLuma8(img).to_rgb8()),
            other => Err(self.malformed(
                file,
                format!("expected 8-bit RGB, found {:?}", other.color()),
            )),
        }
    }

    /// Reads `frame0.png` as 8-bit RGB.
    pub fn frame0(&self) -> Result<RgbImage, DatasetError> {
        self.rgb(SceneFile::Frame0)
    }

    /// Reads `frame1.png` as 8-bit RGB.
    pub fn frame1(&self) -> Result<RgbImage, DatasetError> {
        self.rgb(SceneFile::Frame1)
    }

    fn grey8(&self, file: SceneFile) -> Result<GrayImage, DatasetError> {
        match self.image(file)? {
            DynamicImage::ImageLuma8(img) => Ok(img),
            DynamicImage::ImageLumaA8(img) => Ok(DynamicImage::ImageLumaA8(img).to_luma8()),
            other => Err(self.malformed(
                file,
                format!("expected an 8-bit grey mask, found {:?}", other.color()),
            )),
        }
    }

    /// Reads `floor0.png`: `true` where the pixel sees the floor (values of 128 and above).
    pub fn floor0(&self) -> Result<GrayImage, DatasetError> {
        self.grey8(SceneFile::Floor0)
    }

    /// Reads `depth0.png`: 16-bit millimetres along the optical axis, 0 = invalid.
    pub fn depth0(&self) -> Result<DepthImage, DatasetError> {
        match self.image(SceneFile::Depth0)? {
            DynamicImage::ImageLuma16(img) => Ok(img),
            other => Err(self.malformed(
                SceneFile::Depth0,
                format!(
                    "expected 16-bit grey millimetres, found {:?}",
                    other.color()
                ),
            )),
        }
    }

    /// Reads `map.png` as an 8-bit grey image (255 free, 0 obstacle).
    pub fn map_image(&self) -> Result<GrayImage, DatasetError> {
        self.grey8(SceneFile::Map)
    }

    /// Reads `map.png` as an occupancy grid placed in room coordinates (needs `meta.json`).
    pub fn map(&self) -> Result<OccupancyGrid, DatasetError> {
        let img = self.map_image()?;
        let meta = self.meta()?;
        meta.map_grid(&img)
            .map_err(|e| self.malformed(SceneFile::Map, e.to_string()))
    }
}
