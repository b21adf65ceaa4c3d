//! `groundnav train [--dataset DIR ...] [--labelme DIR ...] --out DIR [--seed S]
//! [--svm-features linear|quadratic] [--svm-c C] [--feature-set report|invariant]`: trains the
//! calibrated SVM and the position KDE from DATASET.md scenes and from folders of LabelMe
//! JSON polygon annotations (labels "floor" / "ground"), and writes
//! `DIR/segment-models.json` with its training metadata. A `--dataset` folder without
//! `scenes/` but with `*.json` files is read as a LabelMe folder.

use anyhow::{Context, bail};
use clap::{Args, ValueEnum};
use groundnav_learn::FeatureMapKind;
use groundnav_segment::json_files as labelme_json_files;
use groundnav_segment::{
    FeatureSet, PipelineParams, TrainParams, TrainingSet, dataset_samples, labelme_samples, train,
};
use indicatif::{ProgressBar, ProgressStyle};
use std::path::PathBuf;
use std::process::ExitCode;

/// Arguments of `groundnav train`.
#[derive(Debug, Args)]
pub struct TrainArgs {
    /// DATASET.md folders to train on (scenes with frame0.png and floor0.png); a folder
    /// without `scenes/` that holds `*.json` files is read as a LabelMe folder.
    #[arg(long = "dataset", required_unless_present = "labelme")]
    pub datasets: Vec<PathBuf>,
    /// Folders of LabelMe JSON files (polygons labelled "floor" or "ground", any case; the
    /// image from `imageData` or from `imagePath` relative to the JSON file).
    #[arg(long = "labelme")]
    pub labelme: Vec<PathBuf>,
    /// Output folder for `segment-models.json`.
    #[arg(long)]
    pub out: PathBuf,
    /// Seed of the SVM's shuffling and the KDE's fold sampling.
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// Features the SVM is linear in: the 41 superpixel features, or those standardised and
    /// all their pairwise products (902 features: an SVM with a degree-2 polynomial kernel).
    #[arg(long, value_enum, default_value_t = SvmFeatures::Linear)]
    pub svm_features: SvmFeatures,
    /// Hinge-loss weight C of the SVM (> 0; the default is the SVM's own, 0.1).
    #[arg(long)]
    pub svm_c: Option<f64>,
    /// Superpixel features: the report's 41, or those and the 14 cast- and
    /// exposure-invariant ones (log-chromaticity against the image and the near floor,
    /// edges of the log-brightness); the model file records the choice.
    #[arg(long, value_enum, default_value_t = FeatureSetArg::Report)]
    pub feature_set: FeatureSetArg,
}

/// The superpixel features (see `groundnav_segment::FeatureSet`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum FeatureSetArg {
    /// The report's 41 features.
    Report,
    /// The report's 41 and the 14 invariant ones (55).
    Invariant,
}

impl From<FeatureSetArg> for FeatureSet {
    fn from(f: FeatureSetArg) -> Self {
        match f {
            FeatureSetArg::Report => Self::Report,
            FeatureSetArg::Invariant => Self::Invariant,
        }
    }
}

/// The features the SVM is linear in (see `groundnav_learn::feature_map`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum SvmFeatures {
    /// The superpixel features as they are.
    Linear,
    /// Standardised features and their pairwise products.
    Quadratic,
}

impl From<SvmFeatures> for FeatureMapKind {
    fn from(f: SvmFeatures) -> Self {
        match f {
            SvmFeatures::Linear => Self::Linear,
            SvmFeatures::Quadratic => Self::Quadratic,
        }
    }
}

/// Runs `groundnav train`.
pub fn run(args: TrainArgs) -> anyhow::Result<ExitCode> {
    // The SVM's parameters are checked before minutes of feature extraction, by the SVM's own rule.
    let mut tp = TrainParams::default();
    tp.svm.svm.seed = args.seed;
    tp.svm.feature_map = args.svm_features.into();
    if let Some(c) = args.svm_c {
        tp.svm.svm.c = c;
    }
    tp.kde.seed = args.seed;
    tp.svm
        .svm
        .validate()
        .map_err(|e| anyhow::anyhow!("--svm-c: {e}"))?;
    let params = PipelineParams::default();
    let feature_set = FeatureSet::from(args.feature_set);
    let mut set = TrainingSet {
        feature_set,
        ..TrainingSet::default()
    };
    let mut sources: Vec<(PathBuf, bool)> = Vec::new();
    for dir in &args.datasets {
        if !dir.is_dir() {
            bail!("{} is not a folder", dir.display());
        }
        let labelme =
            !dir.join("scenes").is_dir() && labelme_json_files(dir).is_ok_and(|f| !f.is_empty());
        sources.push((dir.clone(), labelme));
    }
    sources.extend(args.labelme.iter().map(|d| (d.clone(), true)));
    for (dir, labelme) in &sources {
        let (n, unit) = if *labelme {
            let n = labelme_json_files(dir)
                .with_context(|| format!("listing {}", dir.display()))?
                .len();
            (n as u64, "LabelMe files")
        } else {
            let n = std::fs::read_dir(dir.join("scenes"))
                .map(|r| r.count() as u64)
                .unwrap_or(0);
            (n, "scenes")
        };
        let bar = ProgressBar::new(n);
        if let Ok(style) =
            ProgressStyle::with_template(&format!("{{msg}} [{{bar:30}}] {{pos}}/{{len}} {unit}"))
        {
            bar.set_style(style);
        }
        bar.set_message(dir.display().to_string());
        let part = if *labelme {
            labelme_samples(dir, &params, feature_set, &|| bar.inc(1))
        } else {
            dataset_samples(dir, &params, feature_set, &|| bar.inc(1))
        }
        .with_context(|| format!("reading {}", dir.display()))?;
        bar.finish();
        set.extend(part)?;
    }
    if set.is_empty() {
        bail!(
            "no superpixels: the folders have no scenes with frame0.png and floor0.png and no LabelMe files"
        );
    }
    println!(
        "training on {} superpixels from {} images, {} features each ({:?})",
        set.len(),
        set.images,
        set.dim(),
        feature_set
    );
    let models = train(
        &set,
        &tp,
        sources
            .iter()
            .map(|(d, labelme)| {
                if *labelme {
                    format!("labelme:{}", d.display())
                } else {
                    d.display().to_string()
                }
            })
            .collect(),
    )?;
    let m = &models.metadata;
    println!(
        "calibrated SVM, {}-fold cross-validation: accuracy {:.4}, log-loss {:.4}",
        models.svm.cross_validation().folds,
        m.cv_accuracy,
        m.cv_log_loss
    );
    println!(
        "position KDE: bandwidth {} (cross-validated), {} floor points",
        m.kde_bandwidth, m.kde_points
    );
    match &models.fusion {
        Some(f) => println!(
            "fusion, {}-fold image cross-validation: {:.2} Wa + {:.2} Wb + {:.2} Wc > {:.2}, generic mean IoU {:.4} (fixed 0.37/0.29/0.34 > 0.5: {:.4}, Wa alone: {:.4})",
            f.folds,
            f.weights.a,
            f.weights.b,
            f.weights.c,
            f.weights.threshold,
            f.cv_mean_iou,
            f.cv_mean_iou_faithful,
            f.cv_mean_iou_wa
        ),
        None => println!("fusion: too few images to learn weights; the fixed ones will be used"),
    }
    std::fs::create_dir_all(&args.out)
        .with_context(|| format!("creating {}", args.out.display()))?;
    let path = args.out.join("segment-models.json");
    models.save(&path)?;
    println!("wrote {}", path.display());
    Ok(ExitCode::SUCCESS)
}
