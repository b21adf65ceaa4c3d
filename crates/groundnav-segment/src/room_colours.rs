//! What a stream session learns of the room's own colours: a floor and a non-floor colour
//! model ([`RoomColours`]), learnt from pixels that are sure ([`SureLabel`]), blended into the
//! cut's unary term as a [`ColourPrior`] (see `Segmenter::segment_in_room`).
//!
//! **Model.** Each class is a histogram over RGB quantised to [`LEVELS`] levels a channel
//! ([`BINS`] bins). A learnt frame adds its sure pixels' histogram, normalised to one, with
//! weight [`RoomColourParams::rate`] after the model was multiplied by `1 - rate`
//! (exponential forgetting): after `n` learnt frames the model's mass is `1 - (1 - rate)^n`,
//! and one frame moves a class's histogram by at most `2 rate` in L1.
//!
//! **Prior.** The log ratio `ln((p_floor(c) + EPS) / (p_other(c) + EPS))` of the two
//! normalised histograms at a colour, clamped to `±cap`: a log-likelihood ratio in the same
//! units as the cut's `l_floor - l_other`. Colours neither class has seen score 0 (left to the
//! frame's own mixtures). The cut blends it as `(1 - w) u_frame + w u_room` with
//! `w = blend x min(mass_floor, mass_other)`, so the learnt model never outweighs the frame's
//! own mixtures by more than `blend` and weighs little until both classes were seen.
//! Before the first round, the cut's seed mask takes the learnt side where the evidence
//! `w x log ratio` is at least [`SEED_EVIDENCE`] ([`ColourPrior::correct_seed`]), so that the
//! frame's own mixtures are fitted to it.
//!
//! **Guards.** [`RoomColours::observe_view`] resets the model when the view changes
//! abruptly: the total-variation distance between the coarse colour histograms
//! ([`ViewHistogram`], 4 levels a channel) of consecutive frames above
//! [`RoomColourParams::reset_distance`]. [`RoomColours::learn`] does not learn again from a
//! view within [`RoomColourParams::still_distance`] of the last learnt one (a parked car
//! sending one frame for minutes moves the model by one step, not towards that frame
//! alone), learns a class only from at least [`RoomColourParams::min_pixels`] sure pixels,
//! and never from [`SureLabel::Unsure`] pixels — which is what [`SureLabel::combine`] makes
//! of pixels the sources disagree on.

use image::RgbImage;

pub mod samples;

pub use samples::{Agreement, RoomSamples, agreement_label, combined_labels, sample_frame};

/// Quantisation levels per RGB channel of the learnt histograms.
pub const LEVELS: usize = 16;
/// Bins of a learnt histogram (`LEVELS^3`).
pub const BINS: usize = LEVELS * LEVELS * LEVELS;
/// Levels per channel of the [`ViewHistogram`].
pub const VIEW_LEVELS: usize = 4;
/// Added to each normalised bin before the log ratio (about a tenth of a uniform bin).
const EPS: f32 = 1.0 / (10.0 * BINS as f32);

/// What a source says of a pixel: sure floor, sure not floor, or unsure.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum SureLabel {
    /// Sure it is floor (e.g. the car later drove over it).
    Floor,
    /// Sure it is not floor.
    NotFloor,
    /// No opinion (the default).
    #[default]
    Unsure,
}

impl SureLabel {
    /// The pixel's label from several sources: floor when some source says floor and none
    /// says not floor, not floor the other way round, unsure otherwise (no opinion, or the
    /// sources disagree).
    pub fn combine(labels: impl IntoIterator<Item = SureLabel>) -> SureLabel {
        let (mut floor, mut other) = (false, false);
        for l in labels {
            match l {
                SureLabel::Floor => floor = true,
                SureLabel::NotFloor => other = true,
                SureLabel::Unsure => {}
            }
        }
        match (floor, other) {
            (true, false) => SureLabel::Floor,
            (false, true) => SureLabel::NotFloor,
            _ => SureLabel::Unsure,
        }
    }
}

/// How fast the room model learns and when it resets.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RoomColourParams {
    /// Weight of one learnt frame (exponential forgetting; default 0.1: a frame's
    /// contribution halves after about 7 learnt frames).
    pub rate: f32,
    /// Largest weight of the learnt log ratio in the cut's unary (default 0.5).
    pub blend: f32,
    /// Clamp of the learnt log ratio, natural-log units (default 5).
    pub cap: f32,
    /// Sure pixels a class needs in a frame to be learnt from it (default 50).
    pub min_pixels: usize,
    /// Total-variation distance between consecutive views above which the model resets
    /// (default 0.5: half the colour mass moved between two frames).
    pub reset_distance: f64,
    /// Distance from the last learnt view under which a frame is not learnt from (default
    /// 0.01).
    pub still_distance: f64,
    /// Learnt evidence (`w x log ratio`, natural-log units) at which the room's colours
    /// overrule the cut's seed mask (default [`SEED_EVIDENCE`]).
    pub seed_evidence: f32,
}

impl Default for RoomColourParams {
    fn default() -> Self {
        Self {
            rate: 0.1,
            blend: 0.5,
            cap: 5.0,
            min_pixels: 50,
            reset_distance: 0.5,
            still_distance: 0.01,
            seed_evidence: SEED_EVIDENCE,
        }
    }
}

/// The histogram bin of a colour.
#[inline]
pub fn colour_bin(rgb: [u8; 3]) -> usize {
    let q = |c: u8| c as usize * LEVELS / 256;
    (q(rgb[0]) * LEVELS + q(rgb[1])) * LEVELS + q(rgb[2])
}

/// A coarse colour histogram of a whole view ([`VIEW_LEVELS`] levels a channel,
/// normalised to one), for telling an abrupt change of view.
#[derive(Debug, Clone, PartialEq)]
pub struct ViewHistogram(Vec<f32>);

impl ViewHistogram {
    /// The histogram of `img`, sampled every `step` pixels each way (at least 1).
    pub fn of_image(img: &RgbImage, step: u32) -> Self {
        let step = step.max(1);
        let n = VIEW_LEVELS;
        let mut h = vec![0f32; n * n * n];
        let mut count = 0usize;
        for y in (0..img.height()).step_by(step as usize) {
            for x in (0..img.width()).step_by(step as usize) {
                let p = img.get_pixel(x, y).0;
                let q = |c: u8| c as usize * n / 256;
                h[(q(p[0]) * n + q(p[1])) * n + q(p[2])] += 1.0;
                count += 1;
            }
        }
        let inv = 1.0 / count.max(1) as f32;
        h.iter_mut().for_each(|v| *v *= inv);
        Self(h)
    }

    /// Total-variation distance to `other`: half the L1 distance, in `[0, 1]` (0: the same
    /// colours, 1: no colour in common).
    pub fn distance(&self, other: &ViewHistogram) -> f64 {
        0.5 * self
            .0
            .iter()
            .zip(&other.0)
            .map(|(a, b)| (a - b).abs() as f64)
            .sum::<f64>()
    }
}

/// What [`RoomColours::learn`] did with a frame.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct LearnOutcome {
    /// The floor histogram was updated.
    pub floor: bool,
    /// The non-floor histogram was updated.
    pub other: bool,
    /// Skipped: the view is within `still_distance` of the last learnt one.
    pub still: bool,
}

/// The learnt floor and non-floor colour models of one session (see the module docs).
#[derive(Debug, Clone)]
pub struct RoomColours {
    params: RoomColourParams,
    floor: Vec<f32>,
    other: Vec<f32>,
    floor_mass: f32,
    other_mass: f32,
    last_view: Option<ViewHistogram>,
    last_learnt: Option<ViewHistogram>,
    resets: u64,
    learnt: u64,
}

impl RoomColours {
    /// An empty model (it changes nothing until both classes were learnt).
    pub fn new(params: RoomColourParams) -> Self {
        Self {
            params,
            floor: vec![0.0; BINS],
            other: vec![0.0; BINS],
            floor_mass: 0.0,
            other_mass: 0.0,
            last_view: None,
            last_learnt: None,
            resets: 0,
            learnt: 0,
        }
    }

    /// The parameters in use.
    pub fn params(&self) -> &RoomColourParams {
        &self.params
    }

    /// Forgets everything learnt (the views too).
    pub fn reset(&mut self) {
        let params = self.params;
        let resets = self.resets + 1;
        let learnt = self.learnt;
        *self = Self::new(params);
        self.resets = resets;
        self.learnt = learnt;
    }

    /// Notes a new frame's view; resets the model (and returns `true`) when it is further
    /// than `reset_distance` from the previous frame's.
    pub fn observe_view(&mut self, view: &ViewHistogram) -> bool {
        let jump = self
            .last_view
            .as_ref()
            .is_some_and(|v| v.distance(view) > self.params.reset_distance);
        if jump {
            self.reset();
        }
        self.last_view = Some(view.clone());
        jump
    }

    /// Learns from a frame seen as `view`: the colours of its sure pixels (`labels[i]` for
    /// `colours[i]`; unsure ones are left out).
    pub fn learn(
        &mut self,
        view: &ViewHistogram,
        colours: &[[u8; 3]],
        labels: &[SureLabel],
    ) -> LearnOutcome {
        let mut outcome = LearnOutcome {
            floor: false,
            other: false,
            still: false,
        };
        if self
            .last_learnt
            .as_ref()
            .is_some_and(|v| v.distance(view) < self.params.still_distance)
        {
            outcome.still = true;
            return outcome;
        }
        let mut floor = vec![0f32; BINS];
        let mut other = vec![0f32; BINS];
        let (mut nf, mut no) = (0usize, 0usize);
        for (c, l) in colours.iter().zip(labels) {
            match l {
                SureLabel::Floor => {
                    floor[colour_bin(*c)] += 1.0;
                    nf += 1;
                }
                SureLabel::NotFloor => {
                    other[colour_bin(*c)] += 1.0;
                    no += 1;
                }
                SureLabel::Unsure => {}
            }
        }
        let rate = self.params.rate.clamp(0.0, 1.0);
        let blend_in = |model: &mut [f32], mass: &mut f32, new: &[f32], n: usize| {
            let w = rate / n as f32;
            for (m, v) in model.iter_mut().zip(new) {
                *m = (1.0 - rate) * *m + w * v;
            }
            *mass = (1.0 - rate) * *mass + rate;
        };
        if nf >= self.params.min_pixels.max(1) {
            blend_in(&mut self.floor, &mut self.floor_mass, &floor, nf);
            outcome.floor = true;
        }
        if no >= self.params.min_pixels.max(1) {
            blend_in(&mut self.other, &mut self.other_mass, &other, no);
            outcome.other = true;
        }
        if outcome.floor || outcome.other {
            self.last_learnt = Some(view.clone());
            self.learnt += 1;
        }
        outcome
    }

    /// The mass of the floor and non-floor models, each in `[0, 1)`.
    pub fn masses(&self) -> (f32, f32) {
        (self.floor_mass, self.other_mass)
    }

    /// The floor (`true`) or non-floor model as a distribution over [`BINS`] (all zeros
    /// before that class was learnt).
    pub fn distribution(&self, floor: bool) -> Vec<f32> {
        let (h, m) = if floor {
            (&self.floor, self.floor_mass)
        } else {
            (&self.other, self.other_mass)
        };
        if m <= 0.0 {
            return vec![0.0; BINS];
        }
        h.iter().map(|v| v / m).collect()
    }

    /// Times the model was reset.
    pub fn resets(&self) -> u64 {
        self.resets
    }

    /// Frames learnt from so far (over resets).
    pub fn learnt_frames(&self) -> u64 {
        self.learnt
    }

    /// The prior the cut blends in, `None` until both classes were learnt.
    pub fn prior(&self) -> Option<ColourPrior> {
        let weight = self.params.blend.clamp(0.0, 1.0) * self.floor_mass.min(self.other_mass);
        if weight <= 0.0 {
            return None;
        }
        let (pf, po) = (self.distribution(true), self.distribution(false));
        let cap = self.params.cap.abs();
        let table = pf
            .iter()
            .zip(&po)
            .map(|(a, b)| ((a + EPS) / (b + EPS)).ln().clamp(-cap, cap))
            .collect();
        Some(ColourPrior {
            table,
            weight,
            seed_evidence: self.params.seed_evidence,
        })
    }
}

/// A learnt colour log ratio per [`colour_bin`] and its blend weight in the cut's unary.
#[derive(Debug, Clone, PartialEq)]
pub struct ColourPrior {
    table: Vec<f32>,
    weight: f32,
    seed_evidence: f32,
}

impl ColourPrior {
    /// A prior from a table of [`BINS`] log ratios and a weight in `[0, 1]`, overruling the
    /// seed at [`SEED_EVIDENCE`]; `None` when the table has another length or a value is not
    /// finite.
    pub fn new(table: Vec<f32>, weight: f32) -> Option<Self> {
        (table.len() == BINS && table.iter().all(|v| v.is_finite()) && weight.is_finite())
            .then_some(Self {
                table,
                weight: weight.clamp(0.0, 1.0),
                seed_evidence: SEED_EVIDENCE,
            })
    }

    /// The learnt log ratio of floor against non-floor at a colour.
    #[inline]
    pub fn log_ratio(&self, rgb: [u8; 3]) -> f32 {
        self.table[colour_bin(rgb)]
    }

    /// The blend weight `w` of `(1 - w) u_frame + w u_room`.
    pub fn weight(&self) -> f32 {
        self.weight
    }

    /// The learnt evidence at a colour: `w x log ratio`.
    #[inline]
    pub fn evidence(&self, rgb: [u8; 3]) -> f32 {
        self.weight * self.log_ratio(rgb)
    }

    /// Corrects the cut's seed mask (one flag per pixel of `rgb`, interleaved RGB) where
    /// the learnt evidence is at least the seed evidence ([`RoomColourParams::seed_evidence`])
    /// either way: floor where it is that
    /// much for floor, not floor where it is that much against. The frame's own mixtures
    /// are then fitted to the corrected seed (they would otherwise learn the seed's mistakes
    /// with a confidence no blend of the unary outweighs).
    pub fn correct_seed(&self, seed: &mut [bool], rgb: &[u8]) {
        for (m, p) in seed.iter_mut().zip(rgb.chunks_exact(3)) {
            let e = self.evidence([p[0], p[1], p[2]]);
            if e >= self.seed_evidence {
                *m = true;
            } else if e <= -self.seed_evidence {
                *m = false;
            }
        }
    }
}

/// Learnt evidence (`w x log ratio`, natural-log units) at which the room's colours
/// overrule the frame's seed mask (2.0: with the full blend weight 0.5, colours at least
/// e^4, about 55 times likelier in one class than in the other — colours both classes show,
/// such as a grey floor under a grey wall, are left to the frame's own position-aware
/// mixtures; a young model, of fewer than about 6 learnt frames, overrules nothing). At 1.0
/// a simulated room with a grey floor and grey walls lost its whole floor
/// (docs/experiments/2026-12-25-session-learning.md).
pub const SEED_EVIDENCE: f32 = 2.0;

#[cfg(test)]
mod tests;
