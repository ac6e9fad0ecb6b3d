//! `dynray`: render animated scenes to OpenEXR, measure structures, inspect scenes.

mod args;
mod bench;
mod export;
mod info;
mod render;
mod scene_arg;
mod suite;
mod verify;
mod xy;

use clap::{Parser, Subcommand};

/// Exact, fast CPU ray casting of animated triangle scenes.
#[derive(Parser, Debug)]
#[command(name = "dynray", version, about, long_about = None)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand, Debug)]
enum Command {
    /// Render a frame range to one EXR file per frame.
    Render(render::RenderArgs),
    /// Print what a scene holds (meshes, joints, morph targets, clips, bounds) and how it moves.
    Info(info::InfoArgs),
    /// Measure every structure on a scene: speed against error, beside the oracle floor.
    Bench(bench::BenchArgs),
    /// Write the posed triangles of each frame as OBJ files, in dynray's triangle order.
    Export(export::ExportArgs),
    /// Check every ray of every frame of a scene against the f64 reference (small scenes).
    Verify(verify::VerifyArgs),
}

fn main() {
    let cli = Cli::parse();
    let result = match cli.command {
        Command::Render(a) => render::run(a),
        Command::Info(a) => info::run(a),
        Command::Bench(a) => bench::run(a),
        Command::Export(a) => export::run(a),
        Command::Verify(a) => verify::run(a),
    };
    if let Err(e) = result {
        eprintln!("dynray: error: {e:#}");
        std::process::exit(1);
    }
}
