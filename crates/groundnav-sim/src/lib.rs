//! An indoor scene simulator with exact ground truth.
//!
//! It renders random rooms (rectangular and L-shaped, walls with skirting boards, doors, windows
//! of light, furniture, rugs) from a small car's front camera, 8–15 cm above the floor, and gives
//! for every frame the exact floor mask and depth, a second frame after a known move, and the
//! room's top-down occupancy map: the labelled data that the floor segmentation is trained and
//! evaluated on, and the world the closed-loop drive runs in.
//!
//! ```no_run
//! use groundnav_core::camera::{CameraMount, CameraPose, Intrinsics, Pose2};
//! use groundnav_sim::{RenderParams, Simulator};
//! let sim = Simulator::new(7);
//! let cam = CameraPose { pose: Pose2::new(1.0, 1.0, 0.5), mount: CameraMount { height_m: 0.1, pitch_rad: 0.1 } };
//! let frame = sim.render(&cam, &Intrinsics::raspberry_pi_640x480(), &RenderParams::default());
//! frame.rgb.save("view.png").unwrap();
//! ```
//!
//! Modules, in the order a frame is made: [`rng`] and [`noise`] (determinism and texture),
//! [`materials`], [`geometry`] and [`furniture`] (what rooms are made of), [`room`] (the
//! generator), [`lighting`] (baked floor shadows), [`render`] (the camera), [`look`] (what a small
//! robot's camera module does after the lens), [`truth`] (the map)
//! and [`scene`] (a dataset scene); [`small_robot`] draws the rooms, cameras and looks that real
//! small robots meet.
#![warn(missing_docs)]

pub mod furniture;
pub mod geometry;
pub mod lighting;
pub mod look;
pub mod materials;
pub mod noise;
pub mod render;
pub mod rng;
pub mod room;
pub mod scene;
pub mod small_robot;
pub mod truth;

pub use render::{Frame, RenderParams};
pub use room::Room;

use groundnav_core::camera::{CameraPose, Intrinsics};
use lighting::Lighting;

/// A room ready to render: generated, with its floor lighting baked.
#[derive(Debug, Clone)]
pub struct Simulator {
    /// The room.
    pub room: Room,
    /// Its baked floor lighting.
    pub lighting: Lighting,
}

impl Simulator {
    /// Generates the room of `seed` and bakes its lighting.
    pub fn new(seed: u64) -> Self {
        let room = Room::generate(seed);
        let lighting = Lighting::bake(&room);
        Self { room, lighting }
    }

    /// Renders the view of camera `cam`.
    pub fn render(&self, cam: &CameraPose, k: &Intrinsics, opts: &RenderParams) -> Frame {
        render::render(&self.room, &self.lighting, cam, k, opts)
    }

    /// A frame pair one car step apart: the view of `cam`, then the view after the car moved
    /// `step = [forward_m, left_m, yaw_rad]` (metres ahead and to the left, radians turned
    /// left, in the car's frame at `cam`), rendered with the first frame's exposure and the
    /// noise seed `opts.noise_seed + 1`.
    pub fn render_step(
        &self,
        cam: &CameraPose,
        step: [f64; 3],
        k: &Intrinsics,
        opts: &RenderParams,
    ) -> (Frame, Frame) {
        let first = self.render(cam, k, opts);
        let [x, y] = cam.pose.to_world(step[0], step[1]);
        let moved = CameraPose {
            pose: groundnav_core::camera::Pose2::new(x, y, cam.pose.yaw + step[2]),
            mount: cam.mount,
        };
        let second = self.render(
            &moved,
            k,
            &RenderParams {
                exposure: Some(first.exposure),
                noise_seed: opts.noise_seed + 1,
                ..*opts
            },
        );
        (first, second)
    }

    /// The room's true occupancy map (see [`truth`]).
    pub fn occupancy_map(&self) -> image::GrayImage {
        truth::occupancy_map(&self.room)
    }
}
