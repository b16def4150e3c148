//! The studio's window: one [`StudioApp`] rebuilt every frame (egui immediate mode). Gestures become session
//! [`Command`]s sent to the simulation thread ([`Worker`]); the UI draws the newest [`View`] it has received.
//!
//! Mouse: left = the active tool on the surface (orbit where it misses), right drag = orbit, middle drag or
//! Shift + right drag = pan, wheel = zoom. Keys: see [`BINDINGS`].

use std::collections::VecDeque;
use std::path::PathBuf;
use std::sync::Arc;
use std::time::{Duration, Instant};

use burgeon_engine::contact::ObstacleShape;
use burgeon_engine::growth::{Activation, Region};
use burgeon_engine::kernel::Kernel;
use burgeon_engine::paint::{PaintValues, Stroke};
use burgeon_engine::session::Command;
use burgeon_engine::tools::{CurveId, CurveSpec, PointValues, SpotId, SpotSpec};
use burgeon_mesh::raycast::{self, Hit};
use burgeon_render::{Bounds, ColorMap, Palette, RenderMesh, RenderOptions};
use egui::{Color32, Pos2, Rect, Sense, Stroke as Line, Vec2};
use glam::DVec3;

use crate::camera::OrbitCamera;
use crate::gpu::ViewportCallback;
use crate::image_view::ImageViewport;
use crate::worker::{PROPERTIES, Request, Update, View, Worker};

/// Keyboard bindings, as shown in the help window and the README.
pub const BINDINGS: &[(&str, &str)] = &[
    ("Space", "play / pause"),
    ("Period (.)", "grow one step"),
    ("Ctrl+Z / Ctrl+Shift+Z (Ctrl+Y)", "undo / redo"),
    ("Ctrl+S", "save the session (scene file)"),
    ("F", "frame all"),
    ("W", "wireframe on / off"),
    ("1 ... 9", "tools: navigate, spot, curve, paint, erase, rigidity, attach, interpolate, obstacle"),
    ("Enter / Escape", "finish / cancel the curve being drawn"),
    ("Delete", "delete the selected spot or curve"),
];

/// The tools of the left mouse button.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Tool {
    /// Orbit only.
    Navigate,
    /// Click: place a hot spot (or select one); drag a spot: move it.
    Spot,
    /// Clicks: control points of a hot curve; Enter finishes it.
    Curve,
    /// Drag: paint growth (oriented along the drag when "orient" is on).
    Paint,
    /// Drag: erase painted values.
    Erase,
    /// Drag: paint rigidity.
    Rigidity,
    /// Drag: paint an attachment (held vertices; start time only).
    Attach,
    /// Click: Laplace-interpolate the painted values within the brush radius.
    Interpolate,
    /// Click: add a sphere obstacle touching the surface there (start time only).
    Obstacle,
}

impl Tool {
    /// All tools in shortcut order.
    pub const ALL: [Tool; 9] = [
        Tool::Navigate,
        Tool::Spot,
        Tool::Curve,
        Tool::Paint,
        Tool::Erase,
        Tool::Rigidity,
        Tool::Attach,
        Tool::Interpolate,
        Tool::Obstacle,
    ];

    /// Button label.
    pub fn label(self) -> &'static str {
        match self {
            Tool::Navigate => "Navigate",
            Tool::Spot => "Hot spot",
            Tool::Curve => "Hot curve",
            Tool::Paint => "Paint growth",
            Tool::Erase => "Eraser",
            Tool::Rigidity => "Rigidity",
            Tool::Attach => "Attach",
            Tool::Interpolate => "Interpolate",
            Tool::Obstacle => "Obstacle",
        }
    }

    fn brush(self) -> bool {
        matches!(self, Tool::Paint | Tool::Erase | Tool::Rigidity | Tool::Attach | Tool::Interpolate)
    }
}

/// How the surface is drawn.
#[derive(Clone, Debug, PartialEq)]
pub struct Display {
    /// Darken triangle edges.
    pub wireframe: bool,
    /// Colour by this per-vertex property (with a legend).
    pub property: Option<String>,
    /// Palette of the colour map.
    pub palette: Palette,
}

/// Brush settings (paint, eraser, rigidity, attach, interpolate).
#[derive(Clone, Debug, PartialEq)]
pub struct Brush {
    /// Radius (world units).
    pub radius: f64,
    /// Opacity in (0, 1].
    pub strength: f64,
    /// Falloff kernel.
    pub falloff: Kernel,
    /// Painted `D1`.
    pub d1: f64,
    /// Painted `D2`.
    pub d2: f64,
    /// Orient `d1` along the drag.
    pub orient: bool,
    /// Painted time offset `t0`.
    pub t0: f64,
    /// Painted pace (0: no end).
    pub pace: f64,
    /// Painted rigidity multiplier.
    pub rigidity: f64,
}

/// Hot-curve settings.
#[derive(Clone, Debug, PartialEq)]
pub struct CurveParams {
    /// Radius of influence.
    pub radius: f64,
    /// `D_T` along the curve.
    pub d_t: f64,
    /// `D_N` across it.
    pub d_n: f64,
    /// Closed loop.
    pub closed: bool,
    /// Time offset `t0`.
    pub time_offset: f64,
    /// Pace (0: absolute time).
    pub pace: f64,
    /// Activation.
    pub activation: Activation,
}

#[derive(Clone, Debug, PartialEq)]
enum Drag {
    Orbit,
    Pan,
    Stroke(Vec<[f64; 3]>),
    MoveSpot(SpotId, Option<[f64; 3]>),
}

/// What is selected for editing.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Selection {
    /// A hot spot.
    Spot(SpotId),
    /// A hot curve.
    Curve(CurveId),
}

/// Start-up options of the app (from the command line).
#[derive(Clone, Debug, Default)]
pub struct Options {
    /// Start growing at once.
    pub play: bool,
    /// Save a screenshot here (after `quit_after`, or when asked).
    pub screenshot: Option<PathBuf>,
    /// Close the window after this many seconds (with `screenshot`, after saving it).
    pub quit_after: Option<f64>,
    /// Autosave file (crash recovery); `None` for none.
    pub autosave: Option<PathBuf>,
    /// An autosave found at start-up (the last session did not end cleanly): offered for recovery.
    pub recover: Option<PathBuf>,
    /// Redraw every frame, as fast as the renderer allows, instead of only on input and when the simulation
    /// thread sends a new state (the default, which leaves the CPU to the solver). For measuring the frame time
    /// the UI would have while the user drags (`--continuous`).
    pub continuous: bool,
    /// Turn the camera about the vertical axis at this many degrees per second (a turntable, `--turntable`):
    /// a demonstration, and a measure of the frame time while the view changes every frame (implies
    /// `continuous`).
    pub turntable: Option<f64>,
}

/// How the 3D view is drawn: chosen at start-up from the window's renderer ([`crate::Renderer`]).
pub enum View3d {
    /// An `egui_wgpu` paint callback on the window's wgpu device ([`crate::gpu`]); the adapter's name.
    Callback(String),
    /// An image drawn by a render thread on its own headless device, shown as a texture ([`ImageViewport`]):
    /// the glow window, on a software rasteriser.
    Image(Box<ImageViewport>),
    /// No renderer could be opened (the message says why); the tools still work on the mesh.
    Unavailable(String),
}

impl View3d {
    /// The camera the tool overlay is drawn with: that of the picture on screen. The image view's picture lags
    /// the orbiting camera `current` by the frames its render thread needs, and spots and curves drawn with the
    /// newer camera would lead the surface they sit on; the paint callback draws with `current` itself.
    pub fn overlay_camera(&self, current: OrbitCamera) -> OrbitCamera {
        match self {
            View3d::Image(iv) => {
                iv.shown().and_then(|(_, o)| o.camera).map_or(current, |c| OrbitCamera::from_camera(&c))
            }
            View3d::Callback(_) | View3d::Unavailable(_) => current,
        }
    }

    /// What draws the view, for the status bar: "wgpu (ADAPTER)", "glow, view drawn by ADAPTER" or "no 3D view".
    pub fn describe(&self) -> String {
        match self {
            Self::Callback(a) => format!("wgpu ({a})"),
            Self::Image(iv) => format!("glow, view drawn by {}", iv.adapter),
            Self::Unavailable(_) => "no 3D view".into(),
        }
    }

    /// The view for a window made by eframe: the paint callback when the window draws with wgpu, an image view
    /// on a headless device (without MSAA) when it draws with glow; `repaint` is called when an image is ready.
    pub fn for_window(cc: &eframe::CreationContext<'_>, repaint: impl Fn() + Send + 'static) -> Self {
        if crate::gpu::install(cc.wgpu_render_state.as_ref()) {
            let name = cc.wgpu_render_state.as_ref().map(|rs| rs.adapter.get_info().name).unwrap_or_default();
            return Self::Callback(name);
        }
        match ImageViewport::spawn(|| burgeon_render::OffscreenRenderer::with_msaa(false), repaint) {
            Ok(iv) => Self::Image(Box::new(iv)),
            Err(e) => Self::Unavailable(format!("no 3D renderer: {e}")),
        }
    }
}

/// The application.
pub struct StudioApp {
    worker: Worker,
    /// The newest snapshot of the session.
    pub view: Option<Arc<View>>,
    mesh: Option<(u64, Arc<RenderMesh>)>,
    /// The camera.
    pub camera: OrbitCamera,
    framed: bool,
    /// The left button's tool.
    pub tool: Tool,
    /// Drawing settings.
    pub display: Display,
    /// New hot spots' parameters.
    pub spot: SpotSpec,
    /// Brush parameters.
    pub brush: Brush,
    /// Hot-curve parameters.
    pub curve: CurveParams,
    /// Control points of the curve being drawn.
    pub pending_curve: Vec<[f64; 3]>,
    /// Radius of new sphere obstacles.
    pub obstacle_radius: f64,
    /// The selected tool instance.
    pub selection: Option<Selection>,
    /// Parameters of the selected spot being edited in the panel.
    edit_spot: Option<(SpotId, SpotSpec)>,
    drag: Option<Drag>,
    hover: Option<Hit>,
    /// Status line (last info or error).
    pub status: String,
    /// Whether the status is an error.
    pub status_error: bool,
    /// The path field of the top bar (open, save, export, screenshot).
    pub path: String,
    end_text: String,
    frame_times: VecDeque<(Instant, f64)>,
    last_frame: Option<Instant>,
    started: Instant,
    options: Options,
    screenshot_requested: Option<PathBuf>,
    screenshot_done: Arc<std::sync::Mutex<Option<Result<PathBuf, String>>>>,
    screenshot_saved: bool,
    help: bool,
    closing: bool,
    /// Frames drawn while growing and their total time (seconds), for the frame-time report.
    growing_frames: (usize, f64),
    view3d: View3d,
    viewport_rect: Rect,
}

fn hit_normal(v: &View, hit: &Hit) -> DVec3 {
    let t = v.triangles[hit.face];
    let p = |i: usize| DVec3::from_array(v.positions[t[i] as usize]);
    (p(1) - p(0)).cross(p(2) - p(0)).normalize_or(DVec3::Y)
}

fn to_pos(p: (f64, f64), rect: Rect) -> Pos2 {
    Pos2::new(rect.min.x + p.0 as f32, rect.min.y + p.1 as f32)
}

impl StudioApp {
    /// The app on a running simulation thread, drawing its 3D view as `view3d` says.
    pub fn new(worker: Worker, view3d: View3d, options: Options) -> Self {
        let mut worker = worker;
        if let Some(a) = &options.autosave {
            worker.send(Request::Autosave(Some((a.clone(), Duration::from_secs(5)))));
        }
        if options.play {
            worker.send(Request::Play(true));
        }
        Self {
            worker,
            view: None,
            mesh: None,
            camera: OrbitCamera::default(),
            framed: false,
            tool: Tool::Spot,
            display: Display { wireframe: false, property: None, palette: Palette::Viridis },
            spot: SpotSpec { d1: Some(1.3), d2: Some(1.3), ..SpotSpec::isotropic([0.0; 3], 0.4, 1.3) },
            brush: Brush {
                radius: 0.25,
                strength: 1.0,
                falloff: Kernel::Smoothstep,
                d1: 1.4,
                d2: 1.0,
                orient: true,
                t0: 0.0,
                pace: 0.0,
                rigidity: 4.0,
            },
            curve: CurveParams {
                radius: 0.15,
                d_t: 1.0,
                d_n: 1.4,
                closed: false,
                time_offset: 0.0,
                pace: 0.0,
                activation: Activation::default(),
            },
            pending_curve: Vec::new(),
            obstacle_radius: 0.5,
            selection: None,
            edit_spot: None,
            drag: None,
            hover: None,
            status: String::new(),
            status_error: false,
            path: String::new(),
            end_text: String::new(),
            frame_times: VecDeque::new(),
            last_frame: None,
            started: Instant::now(),
            options,
            screenshot_requested: None,
            screenshot_done: Arc::default(),
            screenshot_saved: false,
            help: false,
            closing: false,
            growing_frames: (0, 0.0),
            view3d,
            viewport_rect: Rect::NOTHING,
        }
    }

    /// The app as eframe creates it: sets up the 3D view for the window's renderer ([`View3d::for_window`])
    /// and starts the simulation thread.
    ///
    /// Panels are left unfilled and the window is cleared with their colour instead ([`eframe::App::clear_color`],
    /// as implemented below): the same picture, but a software rasteriser no longer shades every panel pixel
    /// through egui's shader (on llvmpipe the idle 10k frame went from 88 to 51 ms through wgpu, from 25.5 to
    /// 21.1 ms through glow).
    pub fn create(
        cc: &eframe::CreationContext<'_>,
        session: burgeon_engine::session::Session,
        options: Options,
    ) -> Self {
        cc.egui_ctx.all_styles_mut(|s| s.visuals.panel_fill = Color32::TRANSPARENT);
        let ctx = cc.egui_ctx.clone();
        let view3d = View3d::for_window(cc, move || ctx.request_repaint());
        let ctx = cc.egui_ctx.clone();
        let worker = Worker::spawn(session, move || ctx.request_repaint());
        Self::new(worker, view3d, options)
    }

    /// How the 3D view is drawn.
    pub fn view3d(&self) -> &View3d {
        &self.view3d
    }

    /// Sends a request to the simulation thread.
    pub fn send(&mut self, r: Request) {
        if !self.worker.send(r) {
            self.set_error("the simulation thread has stopped".into());
        }
    }

    /// Sends a session command.
    pub fn command(&mut self, c: Command) {
        self.send(Request::Command(c));
    }

    /// Whether every request sent has been handled and its view received.
    pub fn idle(&self) -> bool {
        self.view.as_ref().is_some_and(|v| v.handled == self.worker.sent())
    }

    /// Receives updates; returns whether anything arrived.
    pub fn poll(&mut self) -> bool {
        let updates = self.worker.poll();
        let any = !updates.is_empty();
        for u in updates {
            self.receive(u);
        }
        any
    }

    /// Blocks up to `timeout` until the simulation thread has handled every request (for tests and the
    /// command line); returns whether it has.
    pub fn wait_idle(&mut self, timeout: Duration) -> bool {
        let end = Instant::now() + timeout;
        self.poll();
        while !self.idle() {
            let left = end.saturating_duration_since(Instant::now());
            if left.is_zero() {
                return false;
            }
            if let Some(u) = self.worker.wait(left) {
                self.receive(u);
            }
        }
        true
    }

    fn receive(&mut self, u: Update) {
        match u {
            Update::View(v) => {
                if let Some(Selection::Spot(id)) = self.selection
                    && !v.spots.iter().any(|s| s.id == id)
                {
                    self.selection = None;
                }
                if let Some(Selection::Curve(id)) = self.selection
                    && !v.curves.iter().any(|c| c.id == id)
                {
                    self.selection = None;
                }
                if self.end_text.is_empty() {
                    self.end_text = format!("{}", v.span.1);
                }
                self.view = Some(v);
            }
            Update::Error(e) => self.set_error(e),
            Update::Info(m) => {
                self.status = m;
                self.status_error = false;
            }
            Update::Outcome(o) => match o {
                burgeon_engine::session::Outcome::Spot(id) => self.selection = Some(Selection::Spot(id)),
                burgeon_engine::session::Outcome::Curve(id) => self.selection = Some(Selection::Curve(id)),
                _ => {}
            },
        }
    }

    fn set_error(&mut self, e: String) {
        self.status = e;
        self.status_error = true;
    }

    /// The render mesh of the current view (rebuilt when the view's version changes).
    fn render_mesh(&mut self) -> Option<Arc<RenderMesh>> {
        let v = self.view.clone()?;
        if let Some((ver, m)) = &self.mesh
            && *ver == v.version
        {
            return Some(m.clone());
        }
        let pos: Vec<DVec3> = v.positions.iter().map(|p| DVec3::from_array(*p)).collect();
        let scalar = v.property.as_ref().map(|(_, s)| s.as_slice());
        match RenderMesh::from_triangles(&pos, &v.triangles, scalar) {
            Ok(m) => {
                let m = Arc::new(m);
                self.mesh = Some((v.version, m.clone()));
                Some(m)
            }
            Err(e) => {
                self.set_error(format!("cannot draw the mesh: {e}"));
                None
            }
        }
    }

    /// The camera of the picture on screen ([`View3d::overlay_camera`]): what a click or a stroke on the viewport
    /// is aimed at. The image view's picture lags the orbiting camera by the frames its render thread needs.
    pub fn shown_camera(&self) -> OrbitCamera {
        self.view3d.overlay_camera(self.camera)
    }

    /// The ray cast of the pixel `p` (window coordinates) of the viewport against the current mesh, through the
    /// camera of the picture on screen ([`Self::shown_camera`]), so a click lands on the surface point under the
    /// pointer even while the image view's picture lags a turning camera.
    pub fn pick(&self, p: Pos2) -> Option<Hit> {
        let v = self.view.as_ref()?;
        let r = self.viewport_rect;
        let (o, d) = self.shown_camera().ray(
            f64::from(p.x - r.min.x),
            f64::from(p.y - r.min.y),
            f64::from(r.width()),
            f64::from(r.height()),
        );
        raycast::cast(o.to_array(), d.to_array(), &v.positions, &v.triangles)
    }

    /// Where the viewport is on screen (in points), as of the last frame.
    pub fn viewport_rect(&self) -> Rect {
        self.viewport_rect
    }

    fn frame_all(&mut self) {
        if let Some(m) = self.mesh.as_ref().map(|(_, m)| m.bounds) {
            let aspect = f64::from(self.viewport_rect.aspect_ratio()).max(0.1);
            self.camera.frame_all(&m, if aspect.is_finite() { aspect } else { 1.0 });
        } else if let Some(v) = &self.view {
            let b = Bounds::from_points(v.positions.iter().map(|p| DVec3::from_array(*p)));
            self.camera.frame_all(&b, 1.0);
        }
    }

    fn stroke_for(&self, samples: Vec<[f64; 3]>) -> Stroke {
        let b = &self.brush;
        let mut values = PaintValues::default();
        let mut erase = false;
        match self.tool {
            Tool::Paint => {
                values.d1 = Some(b.d1);
                values.d2 = Some(b.d2);
                values.t0 = Some(b.t0);
                values.pace = Some(b.pace);
            }
            Tool::Rigidity => values.rigidity = Some(b.rigidity),
            Tool::Erase => erase = true,
            _ => {}
        }
        Stroke {
            samples,
            radius: b.radius,
            falloff: b.falloff,
            strength: b.strength,
            erase,
            values,
            orient: b.orient && self.tool == Tool::Paint,
        }
    }

    fn finish_stroke(&mut self, samples: Vec<[f64; 3]>) {
        if samples.is_empty() {
            return;
        }
        let stroke = self.stroke_for(samples);
        match self.tool {
            Tool::Attach => self.command(Command::Attach(burgeon_engine::attachments::AttachmentSpec {
                select: burgeon_engine::attachments::Selection::Painted { strokes: vec![stroke] },
                hold: Default::default(),
                stiffness: None,
                motion: None,
            })),
            _ => self.command(Command::Stroke(stroke)),
        }
    }

    fn finish_curve(&mut self) {
        if self.pending_curve.len() < 2 {
            self.set_error("a hot curve needs at least 2 control points".into());
            return;
        }
        let c = &self.curve;
        let spec = CurveSpec {
            points: std::mem::take(&mut self.pending_curve),
            closed: c.closed,
            smooth: true,
            radius: c.radius,
            kernel: Kernel::Smoothstep,
            d_t: PointValues::Uniform(c.d_t),
            d_n: PointValues::Uniform(c.d_n),
            intensity_along: None,
            activation: c.activation.clone(),
            time_offset: PointValues::Uniform(c.time_offset),
            pace: (c.pace > 0.0).then_some(PointValues::Uniform(c.pace)),
            normalize: None,
        };
        self.command(Command::AddCurve(spec));
    }

    fn spot_near(&self, p: Pos2) -> Option<SpotId> {
        let v = self.view.as_ref()?;
        let r = self.viewport_rect;
        let cam = self.shown_camera();
        v.spots
            .iter()
            .filter_map(|s| {
                let q = cam.project(DVec3::from_array(s.position), f64::from(r.width()), f64::from(r.height()))?;
                let d = to_pos(q, r).distance(p);
                (d < 10.0).then_some((d, s.id))
            })
            .min_by(|a, b| a.0.total_cmp(&b.0))
            .map(|(_, id)| id)
    }

    fn on_click(&mut self, p: Pos2) {
        let hit = self.pick(p);
        match self.tool {
            Tool::Spot => {
                if let Some(id) = self.spot_near(p) {
                    self.selection = Some(Selection::Spot(id));
                } else if let Some(h) = hit {
                    self.command(Command::AddSpot(SpotSpec { position: h.point, ..self.spot.clone() }));
                }
            }
            Tool::Curve => {
                if let Some(h) = hit {
                    self.pending_curve.push(h.point);
                }
            }
            Tool::Interpolate => {
                if let (Some(h), Some(v)) = (hit, self.view.clone()) {
                    // Regions are on material coordinates: the material point under the cursor.
                    let t = v.triangles[h.face];
                    let c: [f64; 3] =
                        std::array::from_fn(|k| (0..3).map(|i| h.bary[i] * v.material[t[i] as usize][k]).sum::<f64>());
                    self.command(Command::Interpolate(Some(Region::Sphere {
                        center: c,
                        radius: self.brush.radius,
                        falloff: 0.0,
                    })));
                }
            }
            Tool::Obstacle => {
                if let (Some(h), Some(v)) = (hit, self.view.clone()) {
                    let n = hit_normal(&v, &h);
                    let (o, _) = self.shown_camera().ray(0.0, 0.0, 1.0, 1.0);
                    // The side facing the camera.
                    let n = if n.dot(o - DVec3::from_array(h.point)) < 0.0 { -n } else { n };
                    let r = self.obstacle_radius;
                    let center = DVec3::from_array(h.point) + n * (r * 1.05);
                    self.command(Command::AddObstacle(ObstacleShape::Sphere { center: center.to_array(), radius: r }));
                }
            }
            Tool::Paint | Tool::Erase | Tool::Rigidity | Tool::Attach => {
                if let Some(h) = hit {
                    self.finish_stroke(vec![h.point]);
                }
            }
            Tool::Navigate => {}
        }
    }

    fn viewport(&mut self, ui: &mut egui::Ui) {
        let size = ui.available_size().max(Vec2::splat(16.0));
        let (rect, response) = ui.allocate_exact_size(size, Sense::click_and_drag());
        self.viewport_rect = rect;
        let Some(mesh) = self.render_mesh() else {
            ui.painter().rect_filled(rect, 0.0, Color32::from_gray(235));
            ui.painter().text(
                rect.center(),
                egui::Align2::CENTER_CENTER,
                "loading...",
                egui::FontId::proportional(16.0),
                Color32::DARK_GRAY,
            );
            return;
        };
        if !self.framed {
            self.frame_all();
            self.framed = true;
        }
        self.interact(ui, &response);
        let ppp = ui.ctx().pixels_per_point();
        let (w, h) = ((rect.width() * ppp).round().max(1.0) as u32, (rect.height() * ppp).round().max(1.0) as u32);
        let color_map = self.view.as_ref().and_then(|v| v.property.as_ref()).map(|(name, _)| ColorMap {
            palette: self.display.palette,
            range: None,
            legend: false,
            label: Some(name.clone()),
        });
        let options = RenderOptions {
            width: w,
            height: h,
            camera: Some(self.camera.camera()),
            background: [240, 240, 238, 255],
            color_map,
            wireframe: self.display.wireframe,
        };
        let version = self.mesh.as_ref().map_or(0, |(v, _)| *v);
        let placeholder = |text: &str, color: Color32| {
            ui.painter().rect_filled(rect, 0.0, Color32::from_gray(235));
            ui.painter().text(
                rect.center(),
                egui::Align2::CENTER_CENTER,
                text,
                egui::FontId::proportional(16.0),
                color,
            );
        };
        match &mut self.view3d {
            View3d::Callback(_) => {
                ui.painter().add(egui_wgpu::Callback::new_paint_callback(
                    rect,
                    ViewportCallback { mesh: mesh.clone(), version, options },
                ));
            }
            View3d::Image(iv) => {
                iv.poll(ui.ctx());
                iv.request(ui.ctx(), (version, options), &mesh);
                match (iv.texture(), &iv.error) {
                    (_, Some(e)) => placeholder(&format!("the 3D view could not be drawn: {e}"), Color32::DARK_RED),
                    (Some(t), None) => {
                        // Until the image of a resized view is back, the last one is stretched over it.
                        let uv = Rect::from_min_max(Pos2::ZERO, Pos2::new(1.0, 1.0));
                        ui.painter().image(t.id(), rect, uv, Color32::WHITE);
                    }
                    (None, None) => placeholder("drawing...", Color32::DARK_GRAY),
                }
            }
            View3d::Unavailable(why) => placeholder(why, Color32::DARK_RED),
        }
        let cam = self.shown_camera();
        self.overlay(ui, rect, &mesh, &cam);
    }

    fn interact(&mut self, ui: &egui::Ui, response: &egui::Response) {
        let shift = ui.input(|i| i.modifiers.shift);
        let pointer = response.interact_pointer_pos().or(response.hover_pos());
        self.hover = if self.tool.brush() { response.hover_pos().and_then(|p| self.pick(p)) } else { None };
        if response.drag_started() {
            // Where the button went down (the drag is recognised a few pixels later).
            let p = ui.input(|i| i.pointer.press_origin()).or(response.interact_pointer_pos());
            self.drag = if response.dragged_by(egui::PointerButton::Middle)
                || (shift && response.dragged_by(egui::PointerButton::Secondary))
            {
                Some(Drag::Pan)
            } else if response.dragged_by(egui::PointerButton::Secondary) {
                Some(Drag::Orbit)
            } else {
                let hit = p.and_then(|p| self.pick(p));
                match (self.tool, hit) {
                    (Tool::Spot, _) if p.and_then(|p| self.spot_near(p)).is_some() => {
                        let id = p.and_then(|p| self.spot_near(p));
                        id.map(|id| {
                            self.selection = Some(Selection::Spot(id));
                            Drag::MoveSpot(id, None)
                        })
                    }
                    (Tool::Paint | Tool::Erase | Tool::Rigidity | Tool::Attach, Some(h)) => {
                        Some(Drag::Stroke(vec![h.point]))
                    }
                    _ => Some(Drag::Orbit),
                }
            };
        }
        if response.dragged() {
            let d = response.drag_delta();
            let height = f64::from(self.viewport_rect.height());
            match &mut self.drag {
                Some(Drag::Orbit) => self.camera.orbit(f64::from(d.x), f64::from(d.y)),
                Some(Drag::Pan) => self.camera.pan(f64::from(d.x), f64::from(d.y), height),
                Some(Drag::Stroke(_)) | Some(Drag::MoveSpot(..)) => {
                    let hit = pointer.and_then(|p| self.pick(p));
                    let spacing = 0.2 * self.brush.radius;
                    match &mut self.drag {
                        Some(Drag::Stroke(samples)) => {
                            if let Some(h) = hit {
                                let far = samples.last().is_none_or(|l| {
                                    DVec3::from_array(*l).distance(DVec3::from_array(h.point)) >= spacing
                                });
                                if far {
                                    samples.push(h.point);
                                }
                            }
                        }
                        Some(Drag::MoveSpot(_, to)) => {
                            if let Some(h) = hit {
                                *to = Some(h.point);
                            }
                        }
                        _ => {}
                    }
                }
                None => {}
            }
        }
        if response.drag_stopped() {
            match self.drag.take() {
                Some(Drag::Stroke(mut samples)) => {
                    if let Some(h) = pointer.and_then(|p| self.pick(p))
                        && samples.last() != Some(&h.point)
                    {
                        samples.push(h.point);
                    }
                    self.finish_stroke(samples);
                }
                Some(Drag::MoveSpot(id, Some(to))) => self.command(Command::MoveSpot { id, position: to }),
                _ => {}
            }
        } else if response.clicked()
            && let Some(p) = response.interact_pointer_pos()
        {
            self.on_click(p);
        }
        if response.hovered() {
            let scroll = ui.input(|i| i.smooth_scroll_delta.y);
            if scroll != 0.0 {
                self.camera.zoom((f64::from(scroll) * 0.003).exp());
            }
        }
    }

    /// Spots, curves, the curve being drawn and the brush, projected with `cam`.
    fn overlay(&self, ui: &egui::Ui, rect: Rect, mesh: &RenderMesh, cam: &OrbitCamera) {
        let painter = ui.painter_at(rect);
        let Some(v) = &self.view else { return };
        let (w, h) = (f64::from(rect.width()), f64::from(rect.height()));
        let eye = cam.eye();
        let proj = |p: [f64; 3]| cam.project(DVec3::from_array(p), w, h).map(|q| to_pos(q, rect));
        // A point is drawn when it faces the camera (no surface between: the ray cast's first hit is there).
        let visible = |p: [f64; 3]| {
            let d = DVec3::from_array(p) - eye;
            raycast::cast(eye.to_array(), d.to_array(), &v.positions, &v.triangles).is_none_or(|h| h.t > 0.995)
        };
        let circle = |center: [f64; 3], radius: f64, color: Color32, width: f32| {
            if let Some(c) = proj(center) {
                let px = radius / cam.pixel_size_at(DVec3::from_array(center), h);
                painter.circle_stroke(c, px as f32, Line::new(width, color));
            }
        };
        for s in &v.spots {
            let selected = self.selection == Some(Selection::Spot(s.id));
            let color = if selected { Color32::from_rgb(230, 60, 30) } else { Color32::from_rgb(200, 90, 20) };
            let seen = visible(s.position);
            let color = if seen { color } else { color.gamma_multiply(0.35) };
            if let Some(c) = proj(s.position) {
                painter.circle_filled(c, 4.0, color);
            }
            circle(s.position, s.spec.radius, color, if selected { 2.0 } else { 1.0 });
        }
        if let Some(Drag::MoveSpot(_, Some(to))) = &self.drag
            && let Some(c) = proj(*to)
        {
            painter.circle_stroke(c, 6.0, Line::new(2.0, Color32::from_rgb(230, 60, 30)));
        }
        for c in &v.curves {
            let selected = self.selection == Some(Selection::Curve(c.id));
            let color = if selected { Color32::from_rgb(30, 90, 220) } else { Color32::from_rgb(40, 110, 200) };
            let pts: Vec<Pos2> = c.points.iter().filter_map(|p| proj(*p)).collect();
            let mut line = pts.clone();
            if c.spec.closed && pts.len() > 2 {
                line.push(pts[0]);
            }
            painter.line(line, Line::new(if selected { 2.5 } else { 1.5 }, color));
            for p in pts {
                painter.rect_filled(Rect::from_center_size(p, Vec2::splat(6.0)), 0.0, color);
            }
        }
        let pending: Vec<Pos2> = self.pending_curve.iter().filter_map(|p| proj(*p)).collect();
        if !pending.is_empty() {
            painter.line(pending.clone(), Line::new(1.5, Color32::from_rgb(20, 150, 220)));
            for p in pending {
                painter.circle_filled(p, 3.5, Color32::from_rgb(20, 150, 220));
            }
        }
        for (c, r) in &v.spheres {
            circle(*c, *r, Color32::from_gray(90), 1.5);
        }
        if let Some(Drag::Stroke(samples)) = &self.drag {
            let pts: Vec<Pos2> = samples.iter().filter_map(|p| proj(*p)).collect();
            painter.line(pts, Line::new(2.0, Color32::from_rgba_unmultiplied(255, 255, 255, 200)));
        }
        if let Some(hit) = &self.hover {
            circle(hit.point, self.brush.radius, Color32::WHITE, 1.5);
            circle(hit.point, self.brush.radius, Color32::from_gray(40), 0.5);
        }
        if let Some((name, values)) = &v.property {
            self.legend(&painter, rect, name, values, mesh);
        }
    }

    fn legend(&self, painter: &egui::Painter, rect: Rect, name: &str, values: &[f64], mesh: &RenderMesh) {
        let map = ColorMap { palette: self.display.palette, ..ColorMap::default() };
        let Ok((lo, hi)) = map.resolve_range(mesh.scalar_range().or_else(|| {
            let lo = values.iter().copied().fold(f64::INFINITY, f64::min);
            let hi = values.iter().copied().fold(f64::NEG_INFINITY, f64::max);
            (lo <= hi).then_some((lo, hi))
        })) else {
            return;
        };
        let bar = Rect::from_min_size(Pos2::new(rect.max.x - 44.0, rect.min.y + 36.0), Vec2::new(16.0, 160.0));
        let n = 32;
        for i in 0..n {
            let t0 = i as f32 / n as f32;
            let t1 = (i + 1) as f32 / n as f32;
            let c = self.display.palette.sample_u8(1.0 - f64::from(t0 + t1) * 0.5);
            let r = Rect::from_min_max(
                Pos2::new(bar.min.x, bar.min.y + t0 * bar.height()),
                Pos2::new(bar.max.x, bar.min.y + t1 * bar.height()),
            );
            painter.rect_filled(r, 0.0, Color32::from_rgb(c[0], c[1], c[2]));
        }
        painter.rect_stroke(bar, 0.0, Line::new(1.0, Color32::DARK_GRAY), egui::StrokeKind::Outside);
        let font = egui::FontId::monospace(11.0);
        for (t, value) in [(0.0, hi), (0.5, 0.5 * (lo + hi)), (1.0, lo)] {
            painter.text(
                Pos2::new(bar.min.x - 4.0, bar.min.y + t * bar.height()),
                egui::Align2::RIGHT_CENTER,
                burgeon_render::legend::format_value(value),
                font.clone(),
                Color32::BLACK,
            );
        }
        painter.text(
            Pos2::new(bar.max.x, bar.min.y - 6.0),
            egui::Align2::RIGHT_BOTTOM,
            name,
            egui::FontId::proportional(12.0),
            Color32::BLACK,
        );
    }

    fn keys(&mut self, ctx: &egui::Context) {
        if ctx.egui_wants_keyboard_input() {
            return;
        }
        let (space, period, undo, redo, save, f, w, enter, esc, del, num) = ctx.input(|i| {
            let cmd = i.modifiers.command;
            let num = [
                egui::Key::Num1,
                egui::Key::Num2,
                egui::Key::Num3,
                egui::Key::Num4,
                egui::Key::Num5,
                egui::Key::Num6,
                egui::Key::Num7,
                egui::Key::Num8,
                egui::Key::Num9,
            ]
            .iter()
            .position(|k| i.key_pressed(*k) && !cmd);
            (
                i.key_pressed(egui::Key::Space),
                i.key_pressed(egui::Key::Period),
                cmd && !i.modifiers.shift && i.key_pressed(egui::Key::Z),
                cmd && ((i.modifiers.shift && i.key_pressed(egui::Key::Z)) || i.key_pressed(egui::Key::Y)),
                cmd && i.key_pressed(egui::Key::S),
                !cmd && i.key_pressed(egui::Key::F),
                !cmd && i.key_pressed(egui::Key::W),
                i.key_pressed(egui::Key::Enter),
                i.key_pressed(egui::Key::Escape),
                i.key_pressed(egui::Key::Delete),
                num,
            )
        });
        if space {
            let playing = self.view.as_ref().is_some_and(|v| v.playing);
            self.send(Request::Play(!playing));
        }
        if period {
            self.command(Command::Step);
        }
        if undo {
            self.command(Command::Undo);
        }
        if redo {
            self.command(Command::Redo);
        }
        if save {
            self.save();
        }
        if f {
            self.frame_all();
        }
        if w {
            self.display.wireframe = !self.display.wireframe;
        }
        if enter && self.tool == Tool::Curve {
            self.finish_curve();
        }
        if esc {
            self.pending_curve.clear();
        }
        if del {
            self.delete_selected();
        }
        if let Some(k) = num {
            self.tool = Tool::ALL[k];
        }
    }

    fn delete_selected(&mut self) {
        match self.selection.take() {
            Some(Selection::Spot(id)) => self.command(Command::DeleteSpot(id)),
            Some(Selection::Curve(id)) => self.command(Command::DeleteCurve(id)),
            None => {}
        }
    }

    fn target_path(&self, ext: &str) -> PathBuf {
        if !self.path.trim().is_empty() {
            return PathBuf::from(self.path.trim()).with_extension(ext);
        }
        let base = self.view.as_ref().map_or_else(|| PathBuf::from("session.toml"), |v| v.scene_file.clone());
        let stem = base.file_stem().map_or_else(|| "session".into(), |s| s.to_string_lossy().into_owned());
        base.with_file_name(format!("{stem}-studio.{ext}"))
    }

    /// Saves the session as a scene file at the path field (or next to the scene as `NAME-studio.toml`).
    pub fn save(&mut self) {
        let p = self.target_path("toml");
        self.path = p.display().to_string();
        self.send(Request::Save(p));
    }

    /// Asks the window for a screenshot, saved as PNG at `path` when it arrives.
    pub fn screenshot(&mut self, ctx: &egui::Context, path: PathBuf) {
        self.screenshot_requested = Some(path.clone());
        let done = self.screenshot_done.clone();
        let repaint = ctx.clone();
        let callback = egui::ScreenshotCallback::new(move |image: Arc<egui::ColorImage>| {
            let [w, h] = image.size;
            let bytes: Vec<u8> = image.pixels.iter().flat_map(|c| c.to_array()).collect();
            let result = match image::RgbaImage::from_raw(w as u32, h as u32, bytes) {
                Some(img) => burgeon_render::write_png(&path, &img)
                    .map(|()| path.clone())
                    .map_err(|e| format!("screenshot {}: {e}", path.display())),
                None => Err("screenshot: bad image size".into()),
            };
            if let Ok(mut d) = done.lock() {
                *d = Some(result);
            }
            repaint.request_repaint();
        });
        ctx.send_viewport_cmd(egui::ViewportCommand::Screenshot(callback));
    }

    fn handle_screenshot(&mut self) {
        let result = self.screenshot_done.lock().ok().and_then(|mut d| d.take());
        match result {
            Some(Ok(path)) => {
                self.screenshot_requested = None;
                self.status = format!("screenshot {}", path.display());
                self.status_error = false;
                self.screenshot_saved = true;
            }
            Some(Err(e)) => {
                // Finished, though failed: `--quit-after` closes the window rather than asking again.
                self.screenshot_requested = None;
                self.screenshot_saved = true;
                eprintln!("burgeon-studio: {e}");
                self.set_error(e);
            }
            None => {}
        }
    }

    fn menu(&mut self, ui: &mut egui::Ui) {
        let v = self.view.clone();
        let playing = v.as_ref().is_some_and(|v| v.playing);
        ui.horizontal_wrapped(|ui| {
            if ui.button(if playing { "Pause" } else { "Play" }).clicked() {
                self.send(Request::Play(!playing));
            }
            if ui.button("Step").clicked() {
                self.command(Command::Step);
            }
            if ui.button("Reset").clicked() {
                self.command(Command::Reset);
            }
            ui.separator();
            if ui.add_enabled(v.as_ref().is_some_and(|v| v.can_undo), egui::Button::new("Undo")).clicked() {
                self.command(Command::Undo);
            }
            if ui.add_enabled(v.as_ref().is_some_and(|v| v.can_redo), egui::Button::new("Redo")).clicked() {
                self.command(Command::Redo);
            }
            ui.separator();
            ui.label("File:");
            ui.add(egui::TextEdit::singleline(&mut self.path).desired_width(180.0).hint_text("path"));
            if ui.button("Open").clicked() {
                let p = PathBuf::from(self.path.trim());
                self.framed = false;
                self.send(Request::Open(p));
            }
            if ui.button("Save").clicked() {
                self.save();
            }
            for ext in ["obj", "ply", "glb"] {
                if ui.button(format!("Export {}", ext.to_uppercase())).clicked() {
                    let p = self.target_path(ext);
                    self.send(Request::Export(p));
                }
            }
            if ui.button("Screenshot").clicked() {
                let p = self.target_path("png");
                self.screenshot(ui.ctx(), p);
            }
            if let Some(r) = self.options.recover.clone()
                && ui.button("Recover autosave").clicked()
            {
                self.options.recover = None;
                self.framed = false;
                self.send(Request::Open(r));
            }
            ui.separator();
            if ui.button("Frame all").clicked() {
                self.frame_all();
            }
            if ui.button("Help").clicked() {
                self.help = !self.help;
            }
        });
    }

    fn side_panel(&mut self, ui: &mut egui::Ui) {
        ui.heading("Tools");
        ui.horizontal_wrapped(|ui| {
            for t in Tool::ALL {
                ui.selectable_value(&mut self.tool, t, t.label());
            }
        });
        ui.separator();
        let at_start = self.view.as_ref().is_none_or(|v| v.at_start);
        match self.tool {
            Tool::Navigate => {
                ui.label("Drag to orbit, middle-drag to pan, wheel to zoom.");
            }
            Tool::Spot => {
                ui.label("Click: place a hot spot. Drag a spot: move it. Delete: remove the selected one.");
                ui.label("New spots:");
                spot_editor(ui, &mut self.spot, "new");
                self.selected_spot_panel(ui);
            }
            Tool::Curve => {
                ui.label("Click control points on the surface; Enter (or Finish) places the curve.");
                let c = &mut self.curve;
                ui.add(egui::Slider::new(&mut c.radius, 0.01..=1.0).text("radius"));
                ui.add(egui::Slider::new(&mut c.d_t, 0.5..=2.0).text("D_T (along)"));
                ui.add(egui::Slider::new(&mut c.d_n, 0.5..=3.0).text("D_N (across)"));
                ui.checkbox(&mut c.closed, "closed");
                ui.add(egui::Slider::new(&mut c.time_offset, 0.0..=10.0).text("time offset t0"));
                ui.add(egui::Slider::new(&mut c.pace, 0.0..=5.0).text("pace (0: absolute time)"));
                activation_editor(ui, &mut c.activation, "curve");
                ui.horizontal(|ui| {
                    ui.label(format!("{} points", self.pending_curve.len()));
                    if ui.button("Finish curve").clicked() {
                        self.finish_curve();
                    }
                    if ui.button("Cancel").clicked() {
                        self.pending_curve.clear();
                    }
                });
                if let Some(Selection::Curve(id)) = self.selection {
                    ui.separator();
                    ui.label(format!("Selected curve {}", id.0));
                    if ui.button("Delete curve").clicked() {
                        self.delete_selected();
                    }
                }
            }
            Tool::Paint | Tool::Erase | Tool::Rigidity | Tool::Attach | Tool::Interpolate => {
                let b = &mut self.brush;
                ui.add(egui::Slider::new(&mut b.radius, 0.01..=1.5).text("radius"));
                if self.tool != Tool::Interpolate {
                    ui.add(egui::Slider::new(&mut b.strength, 0.01..=1.0).text("strength"));
                    kernel_combo(ui, &mut b.falloff, "falloff");
                }
                match self.tool {
                    Tool::Paint => {
                        ui.add(egui::Slider::new(&mut b.d1, 0.5..=3.0).text("D1"));
                        ui.add(egui::Slider::new(&mut b.d2, 0.5..=3.0).text("D2"));
                        ui.checkbox(&mut b.orient, "orient D1 along the drag");
                        ui.add(egui::Slider::new(&mut b.t0, 0.0..=10.0).text("time offset t0"));
                        ui.add(egui::Slider::new(&mut b.pace, 0.0..=5.0).text("pace (0: no end)"));
                    }
                    Tool::Rigidity => {
                        ui.add(egui::Slider::new(&mut b.rigidity, 0.1..=20.0).logarithmic(true).text("rigidity x"));
                    }
                    Tool::Attach => {
                        ui.label("Drag over the vertices to hold (start time only).");
                    }
                    Tool::Interpolate => {
                        ui.label("Click: Laplace-interpolate the painted values inside the brush (paper 4.3).");
                        if ui.button("Interpolate everywhere").clicked() {
                            self.command(Command::Interpolate(None));
                        }
                    }
                    _ => {
                        ui.label("Drag: erase the painted values.");
                    }
                }
            }
            Tool::Obstacle => {
                ui.label("Click the surface: a sphere obstacle touching it there (start time only).");
                ui.add(egui::Slider::new(&mut self.obstacle_radius, 0.05..=3.0).text("sphere radius"));
            }
        }
        if !at_start && matches!(self.tool, Tool::Attach | Tool::Obstacle) {
            ui.colored_label(Color32::DARK_RED, "only at the start time: Reset first");
        }
        ui.separator();
        ui.heading("View");
        ui.checkbox(&mut self.display.wireframe, "wireframe");
        let mut prop = self.display.property.clone();
        egui::ComboBox::from_label("colour by").selected_text(prop.clone().unwrap_or_else(|| "shaded".into())).show_ui(
            ui,
            |ui| {
                ui.selectable_value(&mut prop, None, "shaded");
                for p in PROPERTIES {
                    ui.selectable_value(&mut prop, Some((*p).to_string()), *p);
                }
            },
        );
        if prop != self.display.property {
            self.display.property = prop.clone();
            self.display.palette =
                if prop.as_deref() == Some("mean_curvature") { Palette::CoolWarm } else { Palette::Viridis };
            self.send(Request::Property(prop));
        }
        ui.separator();
        ui.heading("Time");
        ui.horizontal(|ui| {
            let label = ui.label("end");
            ui.add(egui::TextEdit::singleline(&mut self.end_text).desired_width(60.0).hint_text("end time"))
                .labelled_by(label.id);
            if ui.button("Set end").clicked() {
                match self.end_text.trim().parse::<f64>() {
                    Ok(e) => self.command(Command::SetEnd(e)),
                    Err(_) => self.set_error(format!("end time: not a number: {}", self.end_text)),
                }
            }
        });
    }

    fn selected_spot_panel(&mut self, ui: &mut egui::Ui) {
        let Some(Selection::Spot(id)) = self.selection else { return };
        let Some(current) =
            self.view.as_ref().and_then(|v| v.spots.iter().find(|s| s.id == id)).map(|s| s.spec.clone())
        else {
            return;
        };
        if self.edit_spot.as_ref().is_none_or(|(e, _)| *e != id) {
            self.edit_spot = Some((id, current));
        }
        ui.separator();
        ui.label(format!("Selected spot {}", id.0));
        let mut apply = false;
        let mut delete = false;
        if let Some((_, spec)) = &mut self.edit_spot {
            spot_editor(ui, spec, "selected");
            ui.horizontal(|ui| {
                apply = ui.button("Apply to spot").clicked();
                delete = ui.button("Delete spot").clicked();
            });
        }
        if apply && let Some((id, spec)) = self.edit_spot.clone() {
            self.command(Command::EditSpot { id, spec });
            self.edit_spot = None;
        }
        if delete {
            self.delete_selected();
        }
    }

    fn timeline(&mut self, ui: &mut egui::Ui) {
        let Some(v) = self.view.clone() else { return };
        ui.horizontal(|ui| {
            ui.label(format!("t = {:.3}  (end {})", v.time, v.span.1));
            ui.separator();
            ui.label("checkpoints:");
            let mut restore = None;
            for (i, t) in v.checkpoints.iter().enumerate() {
                let current = (t - v.time).abs() < 1e-12;
                if ui.selectable_label(current, format!("{t:.2}")).clicked() {
                    restore = Some(i);
                }
            }
            if let Some(i) = restore {
                self.command(Command::Restore(i));
            }
        });
    }

    fn insight(&mut self, ui: &mut egui::Ui) {
        let Some(v) = self.view.clone() else { return };
        let fps = self.fps();
        let last = v.samples.last();
        ui.horizontal(|ui| {
            ui.label(format!("vertices {}", v.positions.len()));
            ui.separator();
            ui.label(format!("step {:.0} ms", last.map_or(0.0, |s| s.step_s * 1000.0)));
            ui.separator();
            ui.label(format!("iterations {}", last.map_or(0, |s| s.iterations)));
            ui.separator();
            ui.label(format!("energy {:.4e}", last.map_or(0.0, |s| s.energy)));
            ui.separator();
            ui.label(format!("UI {:.0} fps ({:.1} ms)", fps.0, fps.1));
            ui.separator();
            ui.label(self.view3d.describe());
        });
        let (rect, _) = ui.allocate_exact_size(Vec2::new(ui.available_width(), 70.0), Sense::hover());
        let painter = ui.painter_at(rect);
        painter.rect_filled(rect, 2.0, Color32::from_gray(250));
        if v.samples.len() >= 2 {
            let t0 = v.span.0;
            let t1 = v.samples.iter().map(|s| s.time).fold(t0, f64::max).max(t0 + 1e-9);
            let series = |f: &dyn Fn(&burgeon_engine::session::Sample) -> f64, color: Color32| {
                let vals: Vec<f64> = v.samples.iter().map(f).collect();
                let hi = vals.iter().copied().fold(f64::NEG_INFINITY, f64::max);
                let lo = vals.iter().copied().fold(f64::INFINITY, f64::min).min(0.0);
                let span = (hi - lo).max(1e-300);
                let pts: Vec<Pos2> = v
                    .samples
                    .iter()
                    .zip(&vals)
                    .map(|(s, y)| {
                        Pos2::new(
                            rect.min.x + ((s.time - t0) / (t1 - t0)) as f32 * rect.width(),
                            rect.max.y - 4.0 - ((y - lo) / span) as f32 * (rect.height() - 8.0),
                        )
                    })
                    .collect();
                painter.line(pts, Line::new(1.5, color));
                hi
            };
            let e = series(&|s| s.energy, Color32::from_rgb(200, 60, 40));
            let it = series(&|s| s.iterations as f64, Color32::from_rgb(40, 90, 200));
            painter.text(
                rect.left_top() + Vec2::new(4.0, 2.0),
                egui::Align2::LEFT_TOP,
                format!("energy (red, max {e:.3e})   solver iterations (blue, max {it})"),
                egui::FontId::proportional(11.0),
                Color32::DARK_GRAY,
            );
        } else {
            painter.text(
                rect.center(),
                egui::Align2::CENTER_CENTER,
                "energy and solver iterations appear here while growing",
                egui::FontId::proportional(11.0),
                Color32::GRAY,
            );
        }
    }

    /// Frames per second and milliseconds per frame of the UI over the last two seconds.
    pub fn fps(&self) -> (f64, f64) {
        let n = self.frame_times.len();
        if n == 0 {
            return (0.0, 0.0);
        }
        let ms = self.frame_times.iter().map(|(_, d)| d).sum::<f64>() / n as f64 * 1000.0;
        (if ms > 0.0 { 1000.0 / ms } else { 0.0 }, ms)
    }

    fn tick(&mut self, ctx: &egui::Context) {
        let now = Instant::now();
        if let Some(last) = self.last_frame {
            let dt = (now - last).as_secs_f64();
            if let Some(rate) = self.options.turntable {
                self.camera.azimuth = (self.camera.azimuth + rate * dt).rem_euclid(360.0);
            }
            self.frame_times.push_back((now, dt));
            if self.view.as_ref().is_some_and(|v| v.playing) {
                self.growing_frames.0 += 1;
                self.growing_frames.1 += dt;
            }
        }
        self.last_frame = Some(now);
        while self.frame_times.front().is_some_and(|(t, _)| now.duration_since(*t) > Duration::from_secs(2)) {
            self.frame_times.pop_front();
        }
        if let Some(q) = self.options.quit_after
            && self.started.elapsed().as_secs_f64() >= q
        {
            match self.options.screenshot.clone() {
                Some(p) if !self.screenshot_saved && self.screenshot_requested.is_none() => self.screenshot(ctx, p),
                Some(_) if !self.screenshot_saved => {}
                _ if self.closing => {}
                _ => {
                    self.closing = true;
                    if let Some(v) = &self.view {
                        let (fps, ms) = self.fps();
                        let (n, total) = self.growing_frames;
                        let grow_ms = if n > 0 { total / n as f64 * 1000.0 } else { 0.0 };
                        let redraw = match self.options.turntable {
                            Some(r) => format!("turntable {r}°/s"),
                            None if self.options.continuous => "continuous".into(),
                            None => "reactive".into(),
                        };
                        let images = match &self.view3d {
                            View3d::Image(iv) => format!("; 3D view images drawn: {}", iv.drawn),
                            _ => String::new(),
                        };
                        eprintln!(
                            "burgeon-studio: quitting after {:.1} s at t = {}, {} vertices, {} steps; UI ({redraw} \
                             redraw, {}) while growing: {n} frames, {grow_ms:.1} ms per frame; last 2 s: {fps:.1} \
                             fps ({ms:.1} ms per frame){images}",
                            self.started.elapsed().as_secs_f64(),
                            v.time,
                            v.positions.len(),
                            v.samples.len(),
                            self.view3d.describe(),
                        );
                    }
                    ctx.send_viewport_cmd(egui::ViewportCommand::Close);
                }
            }
        }
        // Reactive by default: the simulation thread wakes the UI when it sends a state, and input repaints by
        // itself, so a growing session draws a frame per converged step rather than spinning the renderer (on a
        // software rasteriser that took both cores from the solver).
        if self.options.continuous || self.options.turntable.is_some() {
            ctx.request_repaint();
        } else if let Some(q) = self.options.quit_after {
            let left = (q - self.started.elapsed().as_secs_f64()).max(0.0);
            ctx.request_repaint_after(Duration::from_secs_f64(left.min(0.25)));
        }
    }

    /// One frame of the whole UI (what `eframe::App::ui` calls).
    pub fn frame(&mut self, ui: &mut egui::Ui) {
        let ctx = ui.ctx().clone();
        self.poll();
        self.handle_screenshot();
        self.keys(&ctx);
        egui::Panel::top("menu").show(ui, |ui| self.menu(ui));
        egui::Panel::bottom("status").show(ui, |ui| {
            self.timeline(ui);
            self.insight(ui);
            let color = if self.status_error { Color32::DARK_RED } else { Color32::DARK_GRAY };
            ui.colored_label(color, self.status.clone());
        });
        egui::Panel::left("tools").default_size(280.0).show(ui, |ui| {
            egui::ScrollArea::vertical().show(ui, |ui| self.side_panel(ui));
        });
        egui::CentralPanel::default().frame(egui::Frame::NONE).show(ui, |ui| self.viewport(ui));
        if self.help {
            egui::Window::new("Bindings").open(&mut self.help).show(&ctx, |ui| {
                ui.label("Mouse: left = tool (orbit where it misses the surface), right drag = orbit,");
                ui.label("middle drag or Shift+right drag = pan, wheel = zoom.");
                egui::Grid::new("keys").show(ui, |ui| {
                    for (k, what) in BINDINGS {
                        ui.monospace(*k);
                        ui.label(*what);
                        ui.end_row();
                    }
                });
            });
        }
        self.tick(&ctx);
    }
}

impl eframe::App for StudioApp {
    /// The panels' colour (they are drawn unfilled, see [`StudioApp::create`]).
    fn clear_color(&self, visuals: &egui::Visuals) -> [f32; 4] {
        let theme = if visuals.dark_mode { egui::Visuals::dark() } else { egui::Visuals::light() };
        theme.panel_fill.to_normalized_gamma_f32()
    }

    fn ui(&mut self, ui: &mut egui::Ui, _frame: &mut eframe::Frame) {
        self.frame(ui);
    }
}

fn kernel_combo(ui: &mut egui::Ui, k: &mut Kernel, label: &str) {
    egui::ComboBox::from_label(label).selected_text(format!("{k:?}").to_lowercase()).show_ui(ui, |ui| {
        for (v, name) in
            [(Kernel::Constant, "constant"), (Kernel::Smoothstep, "smoothstep"), (Kernel::Gaussian, "gaussian")]
        {
            ui.selectable_value(k, v, name);
        }
    });
}

/// Edits a hot spot's parameters: D1, D2, θ, radius, kernel, twist and the activation.
fn spot_editor(ui: &mut egui::Ui, s: &mut SpotSpec, id: &str) {
    ui.push_id(id, |ui| {
        let mut d1 = s.rate.or(s.d1).unwrap_or(1.0);
        let mut d2 = s.rate.or(s.d2).unwrap_or(d1);
        ui.add(egui::Slider::new(&mut s.radius, 0.01..=2.0).text("radius"));
        ui.add(egui::Slider::new(&mut d1, 0.5..=3.0).text("D1"));
        ui.add(egui::Slider::new(&mut d2, 0.5..=3.0).text("D2"));
        ui.add(egui::Slider::new(&mut s.angle_deg, -180.0..=180.0).text("theta (deg)"));
        ui.add(egui::Slider::new(&mut s.twist_deg, -90.0..=90.0).text("twist (deg / time)"));
        s.rate = None;
        s.d1 = Some(d1);
        s.d2 = Some(d2);
        kernel_combo(ui, &mut s.kernel, "kernel");
        activation_editor(ui, &mut s.activation, id);
    });
}

/// Edits an activation `I(t)`: constant (start, duration, level) or keyframes, the latter with a small curve
/// editor (drag a point; double-click adds one; right-click removes one).
pub fn activation_editor(ui: &mut egui::Ui, a: &mut Activation, id: &str) {
    ui.push_id(("activation", id), |ui| {
        let keyframes = matches!(a, Activation::Keyframes { .. });
        ui.horizontal(|ui| {
            ui.label("activation");
            if ui.selectable_label(!keyframes, "constant").clicked() && keyframes {
                *a = Activation::default();
            }
            if ui.selectable_label(keyframes, "curve").clicked() && !keyframes {
                *a = Activation::Keyframes { points: vec![[0.0, 0.0], [0.5, 1.0], [2.0, 1.0], [3.0, 0.0]] };
            }
        });
        match a {
            Activation::Constant { start, duration, intensity } => {
                ui.add(egui::Slider::new(start, 0.0..=10.0).text("start"));
                let mut d = duration.unwrap_or(0.0);
                ui.add(egui::Slider::new(&mut d, 0.0..=20.0).text("duration (0: forever)"));
                *duration = (d > 0.0).then_some(d);
                ui.add(egui::Slider::new(intensity, 0.0..=2.0).text("level"));
            }
            Activation::Keyframes { points } => curve_editor(ui, points),
            Activation::Decay { start, rate, intensity } => {
                ui.add(egui::Slider::new(start, 0.0..=10.0).text("start"));
                ui.add(egui::Slider::new(rate, 0.0..=5.0).text("decay rate"));
                ui.add(egui::Slider::new(intensity, 0.0..=2.0).text("level"));
            }
        }
    });
}

/// The keyframe editor of [`activation_editor`]: `(t, I)` points, `t` in `[0, t_max]`, `I` in `[0, 2]`, kept in
/// increasing `t`.
fn curve_editor(ui: &mut egui::Ui, points: &mut Vec<[f64; 2]>) {
    let t_max = points.iter().map(|p| p[0]).fold(4.0, f64::max);
    let (rect, response) =
        ui.allocate_exact_size(Vec2::new(ui.available_width().min(240.0), 90.0), Sense::click_and_drag());
    let painter = ui.painter_at(rect);
    painter.rect_filled(rect, 2.0, Color32::from_gray(248));
    let to_screen = |p: [f64; 2]| {
        Pos2::new(rect.min.x + (p[0] / t_max) as f32 * rect.width(), rect.max.y - (p[1] / 2.0) as f32 * rect.height())
    };
    let from_screen = |q: Pos2| {
        [
            (f64::from((q.x - rect.min.x) / rect.width()) * t_max).clamp(0.0, t_max),
            (f64::from((rect.max.y - q.y) / rect.height()) * 2.0).clamp(0.0, 2.0),
        ]
    };
    let y1 = to_screen([0.0, 1.0]).y;
    painter.hline(rect.x_range(), y1, Line::new(0.5, Color32::LIGHT_GRAY));
    painter.line(points.iter().map(|p| to_screen(*p)).collect(), Line::new(1.5, Color32::from_rgb(200, 90, 20)));
    let nearest = |q: Pos2, pts: &[[f64; 2]]| {
        pts.iter()
            .enumerate()
            .map(|(i, p)| (i, to_screen(*p).distance(q)))
            .filter(|(_, d)| *d < 8.0)
            .min_by(|a, b| a.1.total_cmp(&b.1))
            .map(|(i, _)| i)
    };
    for p in points.iter() {
        painter.circle_filled(to_screen(*p), 3.5, Color32::from_rgb(200, 90, 20));
    }
    let drag_id = ui.scope_id().with("dragged_key");
    if response.drag_started()
        && let Some(q) = response.interact_pointer_pos()
    {
        let i = nearest(q, points);
        ui.data_mut(|d| d.insert_temp(drag_id, i));
    }
    if response.dragged()
        && let (Some(Some(i)), Some(q)) =
            (ui.data(|d| d.get_temp::<Option<usize>>(drag_id)), response.interact_pointer_pos())
        && i < points.len()
    {
        let mut p = from_screen(q);
        // Keep t increasing: between the neighbours.
        let lo = if i > 0 { points[i - 1][0] + 1e-3 } else { 0.0 };
        let hi = if i + 1 < points.len() { points[i + 1][0] - 1e-3 } else { t_max * 1.5 };
        p[0] = p[0].clamp(lo, hi.max(lo));
        points[i] = p;
    }
    if response.double_clicked()
        && let Some(q) = response.interact_pointer_pos()
    {
        let p = from_screen(q);
        let k = points.partition_point(|x| x[0] < p[0]);
        if points.iter().all(|x| (x[0] - p[0]).abs() > 1e-3) {
            points.insert(k, p);
        }
    }
    if response.secondary_clicked()
        && let Some(q) = response.interact_pointer_pos()
        && let Some(i) = nearest(q, points)
        && points.len() > 1
    {
        points.remove(i);
    }
    ui.label(format!(
        "I(t): {} keys over t in [0, {t_max:.1}]: drag, double-click adds, right-click removes",
        points.len()
    ));
}
