//! `burgeon-studio`: the interactive growth modeller (see the README's "Studio" section for the bindings).

use std::path::{Path, PathBuf};

use anyhow::{Context, Result, bail};
use burgeon_engine::session::Session;
use burgeon_studio::{Options, Renderer, StudioApp};
use clap::Parser;

/// Grow a surface while you paint it: hot spots, hot curves, growth brushes (Combaz & Neyret 2006, §4).
#[derive(Parser, Debug)]
#[command(name = "burgeon-studio", version)]
struct Args {
    /// Scene file (TOML) to open.
    #[arg(long, conflicts_with = "mesh")]
    scene: Option<PathBuf>,
    /// Mesh file (OBJ or PLY) to open with a default scene.
    #[arg(long)]
    mesh: Option<PathBuf>,
    /// Start growing at once.
    #[arg(long)]
    play: bool,
    /// Save a screenshot (PNG) of the window before quitting (with --quit-after).
    #[arg(long)]
    screenshot: Option<PathBuf>,
    /// Quit after this many seconds.
    #[arg(long)]
    quit_after: Option<f64>,
    /// Redraw continuously (as while dragging) instead of only when something changes: for measuring the UI
    /// frame time, which --quit-after prints.
    #[arg(long)]
    continuous: bool,
    /// Turn the camera about the vertical axis at this many degrees per second (a turntable; redraws
    /// continuously): for showing a growing shape from all sides, and for measuring the frame time while the
    /// view changes every frame.
    #[arg(long, value_name = "DEG_PER_S")]
    turntable: Option<f64>,
    /// The window's renderer: wgpu (the 3D view drawn in the window's pass), glow (the 3D view drawn by a render
    /// thread and shown as an image: faster on a software rasteriser such as Mesa's llvmpipe), or auto (glow when
    /// the adapter is a software rasteriser, wgpu otherwise).
    #[arg(long, default_value = "auto")]
    renderer: Renderer,
    /// Autosave file for crash recovery (default: burgeon-studio-autosave.toml in the temporary directory);
    /// "none" turns autosave off.
    #[arg(long)]
    autosave: Option<PathBuf>,
}

const DEFAULT_SCENE: &str = r#"
[shape]
kind = "icosphere"
radius = 1.0
subdivisions = 4

[material]
thickness = 0.02

[remesh]
enabled = true

[time]
end = 4.0
dt = 0.1
frame_interval = 0.5
"#;

fn session(args: &Args) -> Result<Session> {
    if let Some(p) = &args.scene {
        return Session::open(p).with_context(|| format!("opening {}", p.display()));
    }
    if let Some(p) = &args.mesh {
        return Session::open_mesh(p).with_context(|| format!("opening {}", p.display()));
    }
    let file = Path::new("untitled.toml");
    let scene = burgeon_engine::Scene::parse(DEFAULT_SCENE, file)?;
    scene.check(DEFAULT_SCENE, file)?;
    Ok(Session::new(scene, file, Default::default())?)
}

fn main() -> Result<()> {
    let args = Args::parse();
    if let Some(q) = args.quit_after
        && !(q.is_finite() && q >= 0.0)
    {
        bail!("--quit-after must be a number of seconds ≥ 0, got {q}");
    }
    if let Some(r) = args.turntable
        && !r.is_finite()
    {
        bail!("--turntable must be a finite number of degrees per second, got {r}");
    }
    let session = session(&args)?;
    let autosave = match &args.autosave {
        Some(p) if p.as_os_str() == "none" => None,
        Some(p) => Some(p.clone()),
        None => Some(std::env::temp_dir().join("burgeon-studio-autosave.toml")),
    };
    // An autosave left behind means the last session did not end cleanly: offer it for recovery.
    let recover = autosave.as_ref().filter(|p| p.is_file()).map(|p| {
        let kept = p.with_extension("recovered.toml");
        let _ = std::fs::rename(p, &kept);
        kept
    });
    let options = Options {
        play: args.play,
        screenshot: args.screenshot.clone(),
        quit_after: args.quit_after,
        autosave: autosave.clone(),
        recover,
        continuous: args.continuous,
        turntable: args.turntable,
    };
    let (renderer, why) = args.renderer.resolve();
    if args.renderer == Renderer::Auto {
        eprintln!("burgeon-studio: drawing with {renderer}: {why}");
    }
    let native = eframe::NativeOptions {
        viewport: egui::ViewportBuilder::default().with_inner_size([1280.0, 800.0]).with_title("Burgeon Studio"),
        renderer: match renderer {
            Renderer::Glow => eframe::Renderer::Glow,
            _ => eframe::Renderer::Wgpu,
        },
        ..Default::default()
    };
    eframe::run_native(
        "burgeon-studio",
        native,
        Box::new(move |cc| Ok(Box::new(StudioApp::create(cc, session, options)))),
    )
    .map_err(|e| anyhow::anyhow!("the window could not run: {e}"))?;
    // A clean exit: the autosave is not needed for recovery.
    if let Some(p) = autosave {
        let _ = std::fs::remove_file(p);
    }
    Ok(())
}
