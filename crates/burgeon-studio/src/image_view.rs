//! The 3D view as an image, for the glow renderer ([`crate::Renderer::Glow`], what the studio uses on a software
//! rasteriser): a render thread owns a headless [`OffscreenRenderer`] and draws the mesh whenever the mesh, the
//! camera or the view settings change; the UI shows the newest image it has as an egui texture and never waits
//! for the rasteriser.
//!
//! Why: on Mesa's llvmpipe, egui's wgpu shader costs about 2.5× what its GL shader does per pixel, and the window
//! is mostly egui's pixels, so the glow window draws its frames in less than half the time (README, "Redrawing and
//! frame time"). Glow has no wgpu device to hand a paint callback, so the mesh is drawn offscreen with the same
//! [`burgeon_render::MeshPipeline`] and read back: on a CPU adapter the "readback" is a copy in memory. With a
//! GPU the window uses wgpu and the paint callback of [`crate::gpu`] instead.
//!
//! Requests are coalesced: while one image is being drawn, only the newest request waits, so a fast orbit or a
//! stream of converged states never queues up stale work. While the camera moves the view is drawn at half the
//! resolution (a quarter of the pixels, what a software rasteriser pays for), and at full resolution once it has
//! been still for [`ImageViewport::SETTLE`].

use std::sync::Arc;
use std::sync::mpsc::{Receiver, Sender, TryRecvError, channel};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

use burgeon_render::{OffscreenRenderer, RenderError, RenderMesh, RenderOptions};

/// What an image shows: the mesh version and the render options (camera, size, colours, wireframe).
pub type ImageKey = (u64, RenderOptions);

struct Job {
    key: ImageKey,
    mesh: Arc<RenderMesh>,
}

/// A drawn image of the view, or why it could not be drawn.
pub struct Drawn {
    /// What it shows.
    pub key: ImageKey,
    /// The pixels (sRGB, as egui textures hold them), or the renderer's error.
    pub image: Result<Arc<egui::ColorImage>, String>,
}

/// The render thread and the texture of the newest image.
pub struct ImageViewport {
    jobs: Option<Sender<Job>>,
    done: Receiver<Drawn>,
    thread: Option<JoinHandle<()>>,
    /// The request being drawn now.
    in_flight: Option<ImageKey>,
    /// The newest request that arrived while another was being drawn (sent when that one is back).
    waiting: Option<Job>,
    texture: Option<egui::TextureHandle>,
    image: Option<Arc<egui::ColorImage>>,
    /// What the texture shows.
    shown: Option<ImageKey>,
    /// The last error, until an image is drawn again.
    pub error: Option<String>,
    /// Images drawn so far.
    pub drawn: u64,
    /// The camera of the last request and when it last changed (`None`: not since the first request).
    camera: Option<(burgeon_render::Camera, Option<Instant>)>,
    /// The name of the renderer's adapter (e.g. "llvmpipe (LLVM 15.0.7, 256 bits)").
    pub adapter: String,
}

impl ImageViewport {
    /// Starts the render thread, which opens its renderer with `open` (on that thread: an EGL context is current
    /// on one thread only, and the window's GL context is current on the UI thread), and waits until it has;
    /// `on_done` is called on that thread after every image (the app passes a repaint request, so that the UI
    /// shows the image at once).
    ///
    /// # Errors
    /// The renderer's error when it cannot be opened, or why the thread could not start.
    pub fn spawn(
        open: impl FnOnce() -> Result<OffscreenRenderer, RenderError> + Send + 'static,
        on_done: impl Fn() + Send + 'static,
    ) -> Result<Self, String> {
        let (jobs, rx) = channel::<Job>();
        let (tx, done) = channel();
        let (ready_tx, ready) = channel();
        let thread = std::thread::Builder::new()
            .name("burgeon-view".into())
            .spawn(move || {
                let mut renderer = match open() {
                    Ok(r) => {
                        let _ = ready_tx.send(Ok(r.adapter_info().name));
                        r
                    }
                    Err(e) => {
                        let _ = ready_tx.send(Err(e.to_string()));
                        return;
                    }
                };
                while let Ok(job) = rx.recv() {
                    let image = renderer
                        .render(&job.mesh, &job.key.1)
                        .map(|img| {
                            let size = [img.width() as usize, img.height() as usize];
                            Arc::new(egui::ColorImage::from_rgba_unmultiplied(size, img.as_raw()))
                        })
                        .map_err(|e| e.to_string());
                    if tx.send(Drawn { key: job.key, image }).is_err() {
                        break;
                    }
                    on_done();
                }
            })
            .map_err(|e| format!("the render thread could not start: {e}"))?;
        let adapter = match ready.recv() {
            Ok(Ok(name)) => name,
            Ok(Err(e)) => {
                let _ = thread.join();
                return Err(e);
            }
            Err(_) => {
                let _ = thread.join();
                return Err("the render thread stopped while opening its renderer".into());
            }
        };
        Ok(Self {
            jobs: Some(jobs),
            done,
            thread: Some(thread),
            in_flight: None,
            waiting: None,
            texture: None,
            image: None,
            shown: None,
            error: None,
            drawn: 0,
            camera: None,
            adapter,
        })
    }

    /// How long the camera must be still before the view is drawn at full resolution again.
    pub const SETTLE: Duration = Duration::from_millis(200);

    /// Asks for an image of `mesh` (whose version is `key.0`) drawn with `key.1`, unless the texture already
    /// shows it or it is being drawn; a request made while another is drawn replaces any older waiting one.
    /// While the camera moves (it changed less than [`ImageViewport::SETTLE`] ago) the image is drawn at half
    /// the size asked for, and `ctx` is asked for a frame after that time, when the full-size image is drawn.
    pub fn request(&mut self, ctx: &egui::Context, key: ImageKey, mesh: &Arc<RenderMesh>) {
        let now = Instant::now();
        let mut key = key;
        if let Some(cam) = key.1.camera {
            let moving = match self.camera {
                None => {
                    self.camera = Some((cam, None));
                    false
                }
                Some((c, _)) if c != cam => {
                    self.camera = Some((cam, Some(now)));
                    true
                }
                Some((_, at)) => at.is_some_and(|at| now.duration_since(at) < Self::SETTLE),
            };
            if moving {
                key.1.width = key.1.width.div_ceil(2);
                key.1.height = key.1.height.div_ceil(2);
                ctx.request_repaint_after(Self::SETTLE);
            }
        }
        if self.shown.as_ref() == Some(&key) || self.in_flight.as_ref() == Some(&key) {
            self.waiting = None;
            return;
        }
        let job = Job { key, mesh: mesh.clone() };
        if self.in_flight.is_some() {
            self.waiting = Some(job);
        } else {
            self.send(job);
        }
    }

    fn send(&mut self, job: Job) {
        let key = job.key.clone();
        if self.jobs.as_ref().is_some_and(|tx| tx.send(job).is_ok()) {
            self.in_flight = Some(key);
        } else {
            self.error = Some("the render thread has stopped".into());
        }
    }

    /// Takes the images the render thread has finished into the texture (allocated in `ctx` on first use) and
    /// sends the waiting request, if any; returns whether the texture changed.
    pub fn poll(&mut self, ctx: &egui::Context) -> bool {
        let mut changed = false;
        loop {
            match self.done.try_recv() {
                Ok(d) => {
                    self.in_flight = None;
                    match d.image {
                        Ok(img) => {
                            let data = egui::ImageData::Color(img.clone());
                            match &mut self.texture {
                                Some(t) => t.set(data, egui::TextureOptions::LINEAR),
                                None => {
                                    self.texture =
                                        Some(ctx.load_texture("burgeon view", data, egui::TextureOptions::LINEAR));
                                }
                            }
                            self.image = Some(img);
                            self.shown = Some(d.key);
                            self.error = None;
                            self.drawn += 1;
                            changed = true;
                        }
                        Err(e) => {
                            // Shown as the view's error; not retried until the request changes.
                            self.shown = Some(d.key);
                            self.error = Some(e);
                        }
                    }
                }
                Err(TryRecvError::Empty) => break,
                Err(TryRecvError::Disconnected) => {
                    if self.in_flight.take().is_some() {
                        self.error = Some("the render thread has stopped".into());
                    }
                    break;
                }
            }
        }
        if self.in_flight.is_none()
            && let Some(job) = self.waiting.take()
        {
            self.send(job);
        }
        changed
    }

    /// The texture of the newest image, if one was drawn.
    pub fn texture(&self) -> Option<&egui::TextureHandle> {
        self.texture.as_ref()
    }

    /// The pixels of the newest image (what the texture holds).
    pub fn image(&self) -> Option<&Arc<egui::ColorImage>> {
        self.image.as_ref()
    }

    /// What the texture shows.
    pub fn shown(&self) -> Option<&ImageKey> {
        self.shown.as_ref()
    }

    /// Whether an image is being drawn or waits to be.
    pub fn busy(&self) -> bool {
        self.in_flight.is_some() || self.waiting.is_some()
    }
}

impl Drop for ImageViewport {
    fn drop(&mut self) {
        // Closing the channel ends the thread's loop after the image it is drawing.
        self.jobs = None;
        if let Some(t) = self.thread.take() {
            let _ = t.join();
        }
    }
}
