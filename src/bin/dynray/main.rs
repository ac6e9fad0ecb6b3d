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

/// True when `e` (or its cause) is a write to a closed pipe (`dynray info x.glb | head -1`).
fn is_broken_pipe(e: &anyhow::Error) -> bool {
    e.chain().any(|c| {
        c.downcast_ref::<std::io::Error>()
            .is_some_and(|io| io.kind() == std::io::ErrorKind::BrokenPipe)
    })
}

/// Output to a closed pipe ends the program quietly, as `print!` would under SIGPIPE in C
/// tools: `print!` panics on it, so the panic hook exits with status 0 for exactly that panic
/// and leaves every other panic to the default hook.
fn quiet_on_closed_pipe() {
    let default = std::panic::take_hook();
    std::panic::set_hook(Box::new(move |info| {
        let msg = info
            .payload()
            .downcast_ref::<String>()
            .map(String::as_str)
            .or_else(|| info.payload().downcast_ref::<&str>().copied())
            .unwrap_or("");
        if msg.starts_with("failed printing to std") && msg.contains("Broken pipe") {
            std::process::exit(0);
        }
        default(info);
    }));
}

fn main() {
    quiet_on_closed_pipe();
    let cli = Cli::parse();
    let result = match cli.command {
        Command::Render(a) => render::run(a),
        Command::Info(a) => info::run(a),
        Command::Bench(a) => bench::run(a),
        Command::Export(a) => export::run(a),
        Command::Verify(a) => verify::run(a),
    };
    if let Err(e) = result {
        if is_broken_pipe(&e) {
            std::process::exit(0);
        }
        eprintln!("dynray: error: {e:#}");
        std::process::exit(1);
    }
}
