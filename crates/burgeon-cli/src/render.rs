//! `burgeon render` and `burgeon run --render`: flags and `[render]` tables validated into a [`RenderConfig`],
//! then drawn with `burgeon-render`.

use std::path::{Path, PathBuf};

use anyhow::{Context, Result, bail};
use burgeon_engine::scene::RenderSpec;
use burgeon_mesh::DVec3;
use burgeon_render::{
    Bounds, Camera, ColorMap, OffscreenRenderer, Palette, RenderMesh, RenderOptions, contact_sheet, view_direction,
    write_png,
};
use clap::Args;

use crate::InputError;

/// Flags of `burgeon render`.
#[derive(Args, Debug)]
pub struct RenderArgs {
    /// Mesh file (OBJ or PLY; PLY files may carry per-vertex properties such as Burgeon's frames do).
    pub mesh: PathBuf,
    /// Output image (PNG), written atomically.
    #[arg(short, long)]
    pub output: PathBuf,
    /// Image width in pixels.
    #[arg(long, default_value_t = 800)]
    pub width: u32,
    /// Image height in pixels.
    #[arg(long, default_value_t = 600)]
    pub height: u32,
    /// Colour the surface by this per-vertex property (see `burgeon info MESH` for a file's properties).
    #[arg(long)]
    pub property: Option<String>,
    /// Colour map range MIN,MAX (default: the property's minimum and maximum).
    #[arg(long, allow_hyphen_values = true)]
    pub range: Option<String>,
    /// Palette of the colour map: viridis or coolwarm (diverging, symmetric about zero by default).
    #[arg(long)]
    pub palette: Option<String>,
    /// View direction AZ,EL in degrees (azimuth from +Z towards +X, elevation above the XZ plane); the camera
    /// frames the mesh automatically. Default 35,30.
    #[arg(long, allow_hyphen_values = true)]
    pub view: Option<String>,
    /// Background colour: #rrggbb, #rrggbbaa, R,G,B or R,G,B,A (0-255), white, black or transparent.
    #[arg(long)]
    pub background: Option<String>,
    /// Leave the colour map's legend out.
    #[arg(long)]
    pub no_legend: bool,
    /// Darken triangle edges.
    #[arg(long)]
    pub wireframe: bool,
}

/// A validated render set-up shared by `render` and `run --render`.
#[derive(Clone, Debug)]
pub struct RenderConfig {
    /// Size, background, colour map (range possibly still open), wireframe; `camera` set when explicit.
    pub options: RenderOptions,
    /// The property to colour by.
    pub property: Option<String>,
    /// View direction for automatic framing.
    pub view_dir: DVec3,
}

fn bad(message: String) -> anyhow::Error {
    anyhow::Error::new(InputError(message))
}

fn parse_pair(flag: &str, text: &str) -> Result<(f64, f64)> {
    let parts: Vec<&str> = text.split(',').map(str::trim).collect();
    let nums: Option<Vec<f64>> = parts.iter().map(|p| p.parse::<f64>().ok().filter(|v| v.is_finite())).collect();
    match nums.as_deref() {
        Some([a, b]) => Ok((*a, *b)),
        _ => Err(bad(format!("--{flag} {text}: expected two finite numbers separated by a comma, e.g. 0,1"))),
    }
}

/// Parses a background colour: `#rrggbb`, `#rrggbbaa`, `R,G,B[,A]`, `white`, `black`, `transparent`.
pub fn parse_color(text: &str) -> Option<[u8; 4]> {
    match text.trim().to_ascii_lowercase().as_str() {
        "white" => return Some([255, 255, 255, 255]),
        "black" => return Some([0, 0, 0, 255]),
        "transparent" => return Some([255, 255, 255, 0]),
        _ => {}
    }
    if let Some(hex) = text.trim().strip_prefix('#') {
        let byte = |i: usize| hex.get(i..i + 2).and_then(|h| u8::from_str_radix(h, 16).ok());
        return match hex.len() {
            6 => Some([byte(0)?, byte(2)?, byte(4)?, 255]),
            8 => Some([byte(0)?, byte(2)?, byte(4)?, byte(6)?]),
            _ => None,
        };
    }
    let v: Vec<u8> = text.split(',').map(|p| p.trim().parse::<u8>().ok()).collect::<Option<_>>()?;
    match v.as_slice() {
        [r, g, b] => Some([*r, *g, *b, 255]),
        [r, g, b, a] => Some([*r, *g, *b, *a]),
        _ => None,
    }
}

fn palette(name: Option<&str>) -> Result<Palette> {
    match name {
        None => Ok(Palette::Viridis),
        Some(n) => Palette::from_name(n)
            .ok_or_else(|| bad(format!("unknown palette `{n}`: one of {}", RenderSpec::PALETTES.join(", ")))),
    }
}

fn check_size(width: u32, height: u32) -> Result<()> {
    for (k, v) in [("width", width), ("height", height)] {
        if !(1..=8192).contains(&v) {
            bail!(bad(format!("--{k} {v}: must be in 1..=8192")));
        }
    }
    Ok(())
}

impl RenderArgs {
    /// Validates the flags.
    pub fn config(&self) -> Result<RenderConfig> {
        check_size(self.width, self.height)?;
        let range = self.range.as_deref().map(|r| parse_pair("range", r)).transpose()?;
        if let Some((lo, hi)) = range
            && lo >= hi
        {
            bail!(bad(format!("--range {lo},{hi}: the minimum must be below the maximum")));
        }
        if range.is_some() && self.property.is_none() {
            bail!(bad("--range needs --property".into()));
        }
        let palette = palette(self.palette.as_deref())?;
        let view_dir = match self.view.as_deref() {
            Some(v) => {
                let (az, el) = parse_pair("view", v)?;
                view_direction(az, el)
            }
            None => Camera::default_view_direction(),
        };
        let background = match self.background.as_deref() {
            Some(b) => parse_color(b).ok_or_else(|| {
                bad(format!("--background {b}: expected #rrggbb, #rrggbbaa, R,G,B[,A], white, black or transparent"))
            })?,
            None => RenderOptions::default().background,
        };
        let color_map = self.property.as_ref().map(|p| ColorMap {
            palette,
            range,
            legend: !self.no_legend,
            label: Some(p.clone()),
        });
        Ok(RenderConfig {
            options: RenderOptions {
                width: self.width,
                height: self.height,
                camera: None,
                background,
                color_map,
                wireframe: self.wireframe,
            },
            property: self.property.clone(),
            view_dir,
        })
    }
}

impl RenderConfig {
    /// The set-up of a scene's `[render]` table (already checked by the scene loader).
    pub fn from_spec(spec: &RenderSpec) -> Result<RenderConfig> {
        check_size(spec.width, spec.height)?;
        let palette = palette(spec.palette.as_deref())?;
        let color_map = spec.property.as_ref().map(|p| ColorMap {
            palette,
            range: spec.range.map(|[lo, hi]| (lo, hi)),
            legend: spec.legend,
            label: Some(p.clone()),
        });
        let camera = spec.camera.as_ref().map(|c| Camera {
            eye: DVec3::from_array(c.eye),
            target: DVec3::from_array(c.target),
            up: DVec3::from_array(c.up),
            fov_y_deg: c.fov_deg,
        });
        let view_dir = spec.view.map_or_else(Camera::default_view_direction, |[az, el]| view_direction(az, el));
        Ok(RenderConfig {
            options: RenderOptions {
                width: spec.width,
                height: spec.height,
                camera,
                background: RenderOptions::default().background,
                color_map,
                wireframe: false,
            },
            property: spec.property.clone(),
            view_dir,
        })
    }

    /// Checks that the property to colour by is one of `available` (an input error listing them otherwise);
    /// `what` names where they come from.
    pub fn check_property<'a>(&self, available: impl IntoIterator<Item = &'a str>, what: &str) -> Result<()> {
        let Some(p) = &self.property else { return Ok(()) };
        let names: Vec<&str> = available.into_iter().collect();
        if names.contains(&p.as_str()) {
            return Ok(());
        }
        let list =
            if names.is_empty() { "it has none".to_string() } else { format!("available: {}", names.join(", ")) };
        Err(bad(format!("unknown property `{p}` in {what}; {list}")))
    }

    /// The options for meshes with `bounds` overall: the explicit camera, or one framed on `bounds`.
    pub fn options_for(&self, bounds: &Bounds) -> RenderOptions {
        let mut o = self.options.clone();
        if o.camera.is_none() {
            o.camera = Some(Camera::frame(bounds, self.view_dir, o.aspect()));
        }
        o
    }
}

/// Reads a mesh file into a render mesh with the configured property.
fn load(path: &Path, config: &RenderConfig) -> Result<RenderMesh> {
    let soup = burgeon_mesh::io::read_mesh_file(path).map_err(|e| bad(burgeon_engine::error_text(&e)))?;
    config.check_property(soup.vertex_properties.iter().map(|(n, _)| n.as_str()), &path.display().to_string())?;
    let scalar = config.property.as_deref().and_then(|p| soup.property(p));
    RenderMesh::from_triangles(&soup.positions, &soup.triangles, scalar)
        .map_err(|e| bad(format!("{}: {e}", path.display())))
}

fn check_png_path(path: &Path) -> Result<()> {
    let ext = path.extension().and_then(|e| e.to_str()).map(str::to_ascii_lowercase);
    if ext.as_deref() != Some("png") {
        bail!(bad(format!("output {}: the image must be a .png file", path.display())));
    }
    let parent = path.parent().filter(|p| !p.as_os_str().is_empty()).unwrap_or(Path::new("."));
    if !parent.is_dir() {
        bail!(bad(format!("output {}: folder {} does not exist", path.display(), parent.display())));
    }
    Ok(())
}

fn open_renderer() -> Result<OffscreenRenderer> {
    OffscreenRenderer::new().context("cannot render")
}

/// `burgeon render MESH -o IMAGE`.
pub fn cmd_render(args: &RenderArgs) -> Result<()> {
    let config = args.config()?;
    check_png_path(&args.output)?;
    let mesh = load(&args.mesh, &config)?;
    let mut renderer = open_renderer()?;
    let image = renderer
        .render(&mesh, &config.options_for(&mesh.bounds))
        .with_context(|| format!("cannot render {}", args.mesh.display()))?;
    write_png(&args.output, &image)?;
    crate::say(format_args!(
        "{} → {} ({}×{}, {} triangles, {} via {:?}, {}× MSAA)",
        args.mesh.display(),
        args.output.display(),
        image.width(),
        image.height(),
        mesh.triangle_count(),
        renderer.adapter_info().name,
        renderer.adapter_info().backend,
        renderer.sample_count()
    ))?;
    Ok(())
}

/// `run --render`: set up before the run (the config checked against the frame properties, the renderer
/// opened), then [`RunRender::render_frames`] after it.
pub struct RunRender {
    config: RenderConfig,
    renderer: OffscreenRenderer,
    columns: Option<u32>,
}

impl RunRender {
    /// Validates `spec` against the properties the frames will carry and opens the renderer.
    pub fn new(spec: &RenderSpec, frame_properties: &[&str], frames_written: bool) -> Result<RunRender> {
        if !frames_written {
            bail!(bad("--render draws the frames, but the scene turns them off ([output] frames = false)".into()));
        }
        let config = RenderConfig::from_spec(spec)?;
        config.check_property(frame_properties.iter().copied(), "[render] property (the frames' properties)")?;
        Ok(RunRender { config, renderer: open_renderer()?, columns: spec.columns })
    }

    /// Renders `frame_NNNN.ply` (with times `times`) in `dir` to `frame_NNNN.png` beside them with one camera
    /// (explicit, or framed on the union of all frames' bounds) and one colour-map range (explicit, or over
    /// all frames), then `contact_sheet.png`. Returns the paths written.
    pub fn render_frames(&mut self, dir: &Path, times: &[f64]) -> Result<Vec<PathBuf>> {
        let mut meshes = Vec::with_capacity(times.len());
        for i in 0..times.len() {
            let path = dir.join(format!("frame_{i:04}.ply"));
            meshes.push(load(&path, &self.config)?);
        }
        let Some(first) = meshes.first() else { return Ok(Vec::new()) };
        let bounds = meshes.iter().fold(first.bounds, |b, m| b.union(&m.bounds));
        let mut options = self.config.options_for(&bounds);
        if let Some(map) = &mut options.color_map
            && map.range.is_none()
        {
            let range = meshes.iter().filter_map(RenderMesh::scalar_range).reduce(|a, b| (a.0.min(b.0), a.1.max(b.1)));
            map.range = Some(map.resolve_range(range)?);
        }
        let mut written = Vec::new();
        let mut cells = Vec::new();
        let thumb_w = options.width.min(400);
        let thumb_h =
            (f64::from(options.height) * f64::from(thumb_w) / f64::from(options.width)).round().max(1.0) as u32;
        for (i, (mesh, t)) in meshes.iter().zip(times).enumerate() {
            let image = self.renderer.render(mesh, &options).with_context(|| format!("cannot render frame {i}"))?;
            let path = dir.join(format!("frame_{i:04}.png"));
            write_png(&path, &image)?;
            written.push(path);
            let thumb = if thumb_w == image.width() {
                image
            } else {
                image::imageops::resize(&image, thumb_w, thumb_h, image::imageops::FilterType::Triangle)
            };
            cells.push((thumb, format!("t = {}", format_time(*t))));
        }
        let columns = self.columns.map_or_else(|| (cells.len() as f64).sqrt().ceil() as usize, |c| c as usize);
        let sheet = contact_sheet(&cells, columns);
        let path = dir.join("contact_sheet.png");
        write_png(&path, &sheet)?;
        written.push(path);
        Ok(written)
    }
}

/// A frame time for a label: at most 4 decimals, trailing zeros removed.
fn format_time(t: f64) -> String {
    let s = format!("{t:.4}");
    let s = s.trim_end_matches('0').trim_end_matches('.');
    if s.is_empty() || s == "-0" { "0".into() } else { s.to_string() }
}
