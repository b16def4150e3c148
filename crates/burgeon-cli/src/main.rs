//! `burgeon`: run, validate and inspect growth scenes from the command line.
//!
//! Flags are parsed, then the scene is loaded and checked (including its mesh file) before anything is written:
//! a bad scene exits with code 2 and a message naming the key and line, and leaves no output behind.

use std::io::IsTerminal;
use std::path::{Path, PathBuf};
use std::process::ExitCode;
use std::time::Instant;

use anyhow::{Context, Result, bail};
use burgeon_engine::Scene;
use burgeon_engine::run::{self, Progress};
use burgeon_engine::scene::SolverName;
use clap::{Parser, Subcommand, ValueEnum};

mod render;

/// Burgeon grows surfaces: hot spots, hot curves and painted growth expand a reference state, and a mechanical
/// solver makes the surface follow (Combaz & Neyret, Semi-interactive morphogenesis, 2006).
#[derive(Parser, Debug)]
#[command(name = "burgeon", version, about, long_about = None)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand, Debug)]
enum Command {
    /// Run a scene and write frames (PLY), final.obj, final.glb and summary.json into a folder.
    Run {
        /// Scene file (TOML).
        scene: PathBuf,
        /// Output folder (created if missing; existing files of the same names are replaced atomically).
        #[arg(short, long, default_value = "out")]
        output: PathBuf,
        /// Override the scene's solver.
        #[arg(long, value_enum)]
        solver: Option<SolverArg>,
        /// Print nothing but errors.
        #[arg(short, long)]
        quiet: bool,
        /// Quick look: about half the resolution and the first quarter of the time span.
        #[arg(long)]
        preview: bool,
        /// Also draw each frame to frame_NNNN.png (one camera for all) and contact_sheet.png, as the scene's
        /// [render] table says.
        #[arg(long)]
        render: bool,
        /// Worker threads (default: one per core, or RAYON_NUM_THREADS). The output is the same, bit for bit,
        /// whatever the number; only the time changes.
        #[arg(long, value_parser = clap::value_parser!(u16).range(1..))]
        threads: Option<u16>,
    },
    /// Render a mesh file (OBJ or PLY) to a PNG image, optionally coloured by a per-vertex property.
    Render(render::RenderArgs),
    /// Check a scene file (syntax, keys, values, referenced files) without running it.
    Validate {
        /// Scene file (TOML).
        scene: PathBuf,
    },
    /// Print facts about a mesh file (OBJ or PLY): counts, bounds, boundary loops, properties.
    Info {
        /// Mesh file.
        mesh: PathBuf,
    },
}

#[derive(Copy, Clone, Debug, ValueEnum)]
enum SolverArg {
    /// Nonlinear conjugate gradient (the paper's).
    Ncg,
    /// L-BFGS.
    Lbfgs,
    /// Projected Newton with a sparse Cholesky factorization.
    Newton,
    /// L-BFGS preconditioned by a sparse Cholesky factorization kept across sub-steps.
    Plbfgs,
}

/// Exit code for invalid input (bad scene, bad mesh, bad flags are clap's 2 as well).
const EXIT_INPUT: u8 = 2;

fn main() -> ExitCode {
    let cli = Cli::parse();
    let result = match cli.command {
        Command::Run { scene, output, solver, quiet, preview, render, threads } => {
            set_threads(threads).and_then(|()| cmd_run(&scene, &output, solver, quiet, preview, render))
        }
        Command::Render(args) => render::cmd_render(&args),
        Command::Validate { scene } => cmd_validate(&scene),
        Command::Info { mesh } => cmd_info(&mesh),
    };
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("error: {e:#}");
            let input = e.downcast_ref::<burgeon_engine::scene::SceneError>().is_some()
                || e.downcast_ref::<InputError>().is_some();
            ExitCode::from(if input { EXIT_INPUT } else { 1 })
        }
    }
}

/// Starts rayon's global pool (before any parallel work starts) with `threads` workers when given, else one per
/// core. The simulation runs on its workers (`burgeon_engine::sim::on_worker`), so they get the main thread's
/// stack size (8 MiB, where a spawned thread's default is 2 MiB).
fn set_threads(threads: Option<u16>) -> Result<()> {
    let n = threads.map_or(0, usize::from);
    rayon::ThreadPoolBuilder::new().num_threads(n).stack_size(8 << 20).build_global().with_context(|| match threads {
        Some(n) => format!("cannot start {n} worker threads"),
        None => "cannot start the worker threads".to_string(),
    })
}

/// Writes one line to standard output. A reader that closed the pipe early (`burgeon info mesh.obj | head -3`) is
/// not an error: it has what it wanted, and the work the line reports is done; every other write error is.
pub(crate) fn say(line: std::fmt::Arguments<'_>) -> Result<()> {
    use std::io::Write;
    let mut out = std::io::stdout().lock();
    match writeln!(out, "{line}").and_then(|()| out.flush()) {
        Err(e) if e.kind() == std::io::ErrorKind::BrokenPipe => Ok(()),
        r => r.context("cannot write to standard output"),
    }
}

/// An input problem found before running (mesh unreadable or invalid).
#[derive(Debug)]
struct InputError(String);

impl std::fmt::Display for InputError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(&self.0)
    }
}

impl std::error::Error for InputError {}

fn load_scene(path: &Path, solver: Option<SolverArg>) -> Result<Scene> {
    let mut scene = Scene::load(path)?;
    if let Some(s) = solver {
        scene.solver.method = match s {
            SolverArg::Ncg => SolverName::Ncg,
            SolverArg::Lbfgs => SolverName::Lbfgs,
            SolverArg::Newton => SolverName::Newton,
            SolverArg::Plbfgs => SolverName::Plbfgs,
        };
    }
    Ok(scene)
}

/// The scene's simulation ([`run::prepare`]); what stops it (a mesh, an attachment selecting nothing, a start
/// shape inside an obstacle) is reported as bad input naming the scene file.
fn prepare(scene: &Scene, path: &Path) -> Result<burgeon_engine::Simulation> {
    run::prepare(scene, path).map_err(|e| item_error(path, &e))
}

/// `e` as bad input in the scene file `path`; an item of the scene at fault (an attachment selecting nothing, a
/// texture that cannot be applied, an event naming no tool) at its line, found in the file's text as the scene's
/// own errors are.
fn item_error(path: &Path, e: &run::RunError) -> anyhow::Error {
    let line = match e {
        run::RunError::Input { key, .. } => std::fs::read_to_string(path)
            .ok()
            .and_then(|text| burgeon_engine::scene::locate_key(&text, key))
            .map(|l| format!(":{l}")),
        _ => None,
    };
    InputError(format!("{}{}: {}", path.display(), line.unwrap_or_default(), burgeon_engine::error_text(e))).into()
}

fn cmd_validate(path: &Path) -> Result<()> {
    let scene = load_scene(path, None)?;
    let sim = prepare(&scene, path)?;
    say(format_args!(
        "{}: ok ({} vertices, {} faces; {} growth region(s), {} hot spot(s), {} hot curve(s), {} paint stroke(s); \
         t = {} .. {})",
        path.display(),
        sim.mesh().vertex_count(),
        sim.mesh().face_count(),
        scene.growth.len(),
        scene.spot.len(),
        scene.curve.len(),
        scene.paint.len(),
        scene.time.start,
        scene.time.end
    ))?;
    Ok(())
}

fn cmd_info(path: &Path) -> Result<()> {
    let soup = burgeon_mesh::io::read_mesh_file(path).map_err(|e| InputError(burgeon_engine::error_text(&e)))?;
    let props: Vec<String> = soup.vertex_properties.iter().map(|(n, _)| n.clone()).collect();
    // Where the surface passes through itself (triangles sharing no vertex that intersect), the check that a
    // grown shape is physically possible.
    let x: Vec<f64> = soup.positions.iter().flat_map(|p| p.to_array()).collect();
    let crossings = burgeon_engine::contact::intersecting_triangle_pairs(&soup.triangles, &x).len();
    let mesh = burgeon_mesh::Mesh::from_triangles(soup.positions, &soup.triangles)
        .map_err(|e| InputError(format!("{}: {e}", path.display())))?;
    let (lo, hi) = mesh.bbox();
    let loops = mesh.boundary_loops();
    say(format_args!("file:        {}", path.display()))?;
    say(format_args!("vertices:    {}", mesh.vertex_count()))?;
    say(format_args!("faces:       {}", mesh.face_count()))?;
    say(format_args!("edges:       {}", mesh.edge_count()))?;
    say(format_args!("euler:       {}", mesh.euler_characteristic()))?;
    say(format_args!("boundaries:  {} loop(s){}", loops.len(), if loops.is_empty() { " (closed)" } else { "" }))?;
    say(format_args!("bbox min:    [{:.6}, {:.6}, {:.6}]", lo.x, lo.y, lo.z))?;
    say(format_args!("bbox max:    [{:.6}, {:.6}, {:.6}]", hi.x, hi.y, hi.z))?;
    say(format_args!("mean edge:   {:.6}", burgeon_mesh::geometry::mean_edge_length(&mesh)))?;
    say(format_args!("area:        {:.6}", burgeon_mesh::geometry::total_area(&mesh)))?;
    say(format_args!(
        "crossings:   {}",
        if crossings == 0 { "none".to_string() } else { format!("{crossings} intersecting triangle pair(s)") }
    ))?;
    say(format_args!("properties:  {}", if props.is_empty() { "none".to_string() } else { props.join(", ") }))?;
    Ok(())
}

fn cmd_run(path: &Path, out: &Path, solver: Option<SolverArg>, quiet: bool, preview: bool, draw: bool) -> Result<()> {
    let mut scene = load_scene(path, solver)?;
    if preview {
        scene.preview();
    }
    let mut sim = prepare(&scene, path)?;
    let mut renderer = if draw {
        let props = sim.vertex_properties();
        let names: Vec<&str> = props.iter().map(|(n, _)| *n).collect();
        Some(render::RunRender::new(&scene.render, &names, scene.output.frames)?)
    } else {
        None
    };
    if out.exists() && !out.is_dir() {
        bail!(InputError(format!("output path {} exists and is not a folder", out.display())));
    }
    std::fs::create_dir_all(out).with_context(|| format!("cannot create output folder {}", out.display()))?;
    let started = Instant::now();
    let tty = std::io::stderr().is_terminal();
    let bar = (!quiet && tty).then(|| {
        let b = indicatif::ProgressBar::new(1000);
        b.set_style(
            indicatif::ProgressStyle::with_template("{bar:30} t={msg} [{elapsed_precise} < {eta_precise}]")
                .unwrap_or_else(|_| indicatif::ProgressStyle::default_bar()),
        );
        b
    });
    let report = |p: &Progress| {
        let frac = ((p.time - p.span.0) / (p.span.1 - p.span.0)).clamp(0.0, 1.0);
        let line =
            format!("{:.3}/{:.3} frame {} vertices {} energy {:.6e}", p.time, p.span.1, p.frames, p.vertices, p.energy);
        if let Some(b) = &bar {
            b.set_position((frac * 1000.0) as u64);
            b.set_message(line);
        } else if !quiet {
            let elapsed = started.elapsed().as_secs_f64();
            let eta = if frac > 0.0 { elapsed * (1.0 - frac) / frac } else { 0.0 };
            eprintln!("t={line} elapsed {elapsed:.1}s eta {eta:.1}s");
        }
    };
    // An event that cannot be applied when its time comes is bad input too; the rest (a failed solve, a frame
    // that cannot be written) is not.
    let summary = run::run(&mut sim, &scene, path, out, report).map_err(|e| match e {
        run::RunError::Input { .. } => item_error(path, &e),
        other => other.into(),
    })?;
    if let Some(b) = bar {
        b.finish_and_clear();
    }
    if let Some(r) = &mut renderer {
        let times = frame_times(scene.time.start, scene.time.end, scene.frame_interval(), summary.frames);
        let written = r.render_frames(out, &times)?;
        if !quiet {
            say(format_args!("rendered {} image(s) → {}", written.len(), out.display()))?;
        }
    }
    if !quiet {
        // The contact's part of the solve, where there is one (its parts are in summary.json).
        let contact = match summary.timing.contact_s {
            c if c > 0.0 => format!(", contact {c:.2}s"),
            _ => String::new(),
        };
        say(format_args!(
            "done: {} steps, {} frames, {} vertices, energy {:.6e}, {:.2}s (solve {:.2}s{contact}) → {}",
            summary.steps,
            summary.frames,
            summary.final_state.vertices,
            summary.final_state.energy.total,
            summary.timing.wall_s,
            summary.timing.solve_s,
            out.display()
        ))?;
    }
    Ok(())
}

/// The times `run::run` writes frames at: the start, every `interval` after it, and the end (a frame time within
/// `10⁻⁹ · max(span, 1)` of the end is the end); `count` of them.
fn frame_times(start: f64, end: f64, interval: f64, count: usize) -> Vec<f64> {
    let eps = 1e-9 * (end - start).abs().max(1.0);
    (0..count)
        .map(|i| if i == 0 { start } else { (start + i as f64 * interval).min(end) })
        .map(|t| if (end - t).abs() < eps { end } else { t })
        .collect()
}
