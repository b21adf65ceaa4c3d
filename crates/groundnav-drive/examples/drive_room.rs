//! Drives a simulated car through a simulated room against a groundnav server: one started in
//! this process with the default models, or the one whose stream URL is given.
//!
//! Run with: `cargo run --release -p groundnav-drive --example drive_room -- [ROOM] [ws://HOST:PORT/v1/stream]`
//! (room 5 by default; start a server first with `cargo run --release -- serve` to use a URL).

use groundnav_drive::{DriveConfig, run};

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let mut args = std::env::args().skip(1);
    let room: u64 = args.next().map(|r| r.parse()).transpose()?.unwrap_or(5);
    let mut config = DriveConfig::new(room);
    config.server = args.next();
    let outcome = run(&config)?;
    let s = &outcome.summary;
    println!(
        "room {room}: goals {}/{} ({}), collisions {}, {} frames, ended by {}",
        s.goals_reached,
        s.goals_total,
        s.goals_reached_names.join(" "),
        s.collisions,
        s.frames,
        s.ended_by
    );
    Ok(())
}
