//! CLI tests of `burgeon render` and `burgeon run --render`: they run the real binary and need a graphics
//! adapter (Mesa's llvmpipe through GL/EGL is enough); without one they fail, saying so.

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

fn root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../..")
}

fn run(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_burgeon")).args(args).output().expect("burgeon runs")
}

fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

fn assert_ok(o: &Output) {
    assert!(
        o.status.success(),
        "burgeon failed ({:?}); it needs a graphics adapter such as Mesa llvmpipe:\n{}",
        o.status.code(),
        stderr(o)
    );
}

fn png(path: &Path) -> image::RgbaImage {
    image::open(path).unwrap_or_else(|e| panic!("{} is not a readable PNG: {e}", path.display())).to_rgba8()
}

/// Share of pixels that differ from the top-left (background) pixel.
fn coverage(img: &image::RgbaImage) -> f64 {
    let bg = *img.get_pixel(0, 0);
    let n = img.pixels().filter(|p| (0..3).any(|c| p[c].abs_diff(bg[c]) > 24)).count();
    n as f64 / f64::from(img.width() * img.height())
}

#[test]
fn render_writes_a_png_of_a_bundled_mesh() {
    let dir = tempfile::tempdir().expect("tempdir");
    let out = dir.path().join("cap.png");
    let mesh = root().join("examples/assets/cap.ply");
    let o = run(&[
        "render",
        mesh.to_str().expect("path"),
        "-o",
        out.to_str().expect("path"),
        "--width",
        "320",
        "--height",
        "240",
        "--property",
        "w",
        "--view",
        "20,60",
    ]);
    assert_ok(&o);
    let img = png(&out);
    assert_eq!(img.dimensions(), (320, 240));
    let c = coverage(&img);
    assert!(c > 0.05 && c < 0.9, "the mesh covers {c} of the image");
    let leftovers = std::fs::read_dir(dir.path()).expect("dir").count();
    assert_eq!(leftovers, 1, "only the image is left in the folder");
}

#[test]
fn render_of_a_missing_mesh_fails_naming_the_file() {
    let dir = tempfile::tempdir().expect("tempdir");
    let out = dir.path().join("x.png");
    let o = run(&["render", "no/such/mesh.ply", "-o", out.to_str().expect("path")]);
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    assert!(stderr(&o).contains("no/such/mesh.ply"), "{}", stderr(&o));
    assert!(!out.exists());
}

#[test]
fn render_with_an_unknown_property_lists_the_available_ones() {
    let dir = tempfile::tempdir().expect("tempdir");
    let out = dir.path().join("x.png");
    let mesh = root().join("examples/assets/cap.ply");
    let o = run(&["render", mesh.to_str().expect("path"), "-o", out.to_str().expect("path"), "--property", "nope"]);
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    let e = stderr(&o);
    assert!(e.contains("unknown property `nope`") && e.contains("available: w"), "{e}");
    assert!(!out.exists());
}

#[test]
fn render_rejects_bad_flags_before_reading_anything() {
    let mesh = root().join("examples/assets/cap.ply");
    let m = mesh.to_str().expect("path");
    for (args, needle) in [
        (vec!["--range", "1,0", "--property", "w"], "minimum must be below"),
        (vec!["--range", "0,1"], "--range needs --property"),
        (vec!["--view", "10"], "two finite numbers"),
        (vec!["--background", "mauve"], "--background mauve"),
        (vec!["--palette", "rainbow", "--property", "w"], "unknown palette"),
        (vec!["--width", "0"], "--width 0"),
    ] {
        let mut a = vec!["render", m, "-o", "/tmp/burgeon-never-written.png"];
        a.extend(args.iter().copied());
        let o = run(&a);
        assert_eq!(o.status.code(), Some(2), "{args:?}: {}", stderr(&o));
        assert!(stderr(&o).contains(needle), "{args:?}: {}", stderr(&o));
    }
    let o = run(&["render", m, "-o", "/tmp/no/such/folder/x.png"]);
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    assert!(stderr(&o).contains("does not exist"), "{}", stderr(&o));
}

#[test]
fn run_render_writes_frame_images_and_a_contact_sheet() {
    let dir = tempfile::tempdir().expect("tempdir");
    let scene = root().join("examples/bulge.toml");
    let out = dir.path().join("out");
    let o =
        run(&["run", scene.to_str().expect("path"), "-o", out.to_str().expect("path"), "--preview", "--render", "-q"]);
    assert_ok(&o);
    let mut frames = 0;
    while out.join(format!("frame_{frames:04}.ply")).exists() {
        let img = png(&out.join(format!("frame_{frames:04}.png")));
        assert_eq!(img.dimensions(), (800, 600));
        let c = coverage(&img);
        assert!(c > 0.05, "frame {frames} covers {c}");
        frames += 1;
    }
    assert_eq!(frames, 3, "the preview writes frames at t = 0, 0.25, 0.5");
    let sheet = png(&out.join("contact_sheet.png"));
    // Two columns of 400-pixel thumbnails, two rows.
    assert!(sheet.width() > 800 && sheet.width() < 900, "sheet {:?}", sheet.dimensions());
    assert!(sheet.height() > 600 && sheet.height() < 700, "sheet {:?}", sheet.dimensions());
}

#[test]
fn run_render_follows_the_scene_render_table() {
    let dir = tempfile::tempdir().expect("tempdir");
    let text = std::fs::read_to_string(root().join("examples/bulge.toml")).expect("bulge");
    let text = format!(
        "{text}\n[render]\nwidth = 240\nheight = 160\nproperty = \"growth_rate\"\npalette = \"viridis\"\ncolumns = 3\n\
         camera = {{ eye = [0.0, 1.0, 5.0], fov_deg = 35.0 }}\n"
    );
    let scene = dir.path().join("scene.toml");
    std::fs::write(&scene, text).expect("scene");
    let out = dir.path().join("out");
    let o =
        run(&["run", scene.to_str().expect("path"), "-o", out.to_str().expect("path"), "--preview", "--render", "-q"]);
    assert_ok(&o);
    let first = png(&out.join("frame_0000.png"));
    assert_eq!(first.dimensions(), (240, 160));
    // The growth region glows yellow at the top of the first frame.
    let yellow = first.pixels().filter(|p| p[0] > 180 && p[1] > 180 && p[2] < 90).count();
    assert!(yellow > 20, "{yellow} yellow pixels");
    let sheet = png(&out.join("contact_sheet.png"));
    assert!(sheet.width() > 3 * 240 && sheet.height() < 2 * 160, "three in a row: {:?}", sheet.dimensions());
}

#[test]
fn run_render_with_an_unknown_property_fails_before_running() {
    let dir = tempfile::tempdir().expect("tempdir");
    let text = std::fs::read_to_string(root().join("examples/bulge.toml")).expect("bulge");
    let scene = dir.path().join("scene.toml");
    std::fs::write(&scene, format!("{text}\n[render]\nproperty = \"sparkle\"\n")).expect("scene");
    let out = dir.path().join("out");
    let o = run(&["run", scene.to_str().expect("path"), "-o", out.to_str().expect("path"), "--render", "-q"]);
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    let e = stderr(&o);
    assert!(e.contains("unknown property `sparkle`") && e.contains("growth_rate"), "{e}");
    assert!(!out.exists(), "nothing was written");
}

#[test]
fn scene_render_table_rejects_unknown_keys_and_bad_values() {
    let dir = tempfile::tempdir().expect("tempdir");
    let text = std::fs::read_to_string(root().join("examples/bulge.toml")).expect("bulge");
    for (table, needle) in [
        ("[render]\nzoom = 2.0\n", "zoom"),
        ("[render]\nwidth = 0\n", "render.width"),
        ("[render]\npalette = \"rainbow\"\n", "render.palette"),
        ("[render]\nview = [0.0, 10.0]\ncamera = { eye = [0.0, 0.0, 3.0] }\n", "render.view"),
        ("[render]\nproperty = \"growth_rate\"\nrange = [1.0, 0.0]\n", "render.range"),
    ] {
        let scene = dir.path().join("scene.toml");
        std::fs::write(&scene, format!("{text}\n{table}")).expect("scene");
        let o = run(&["validate", scene.to_str().expect("path")]);
        assert_eq!(o.status.code(), Some(2), "{table}: {}", stderr(&o));
        assert!(stderr(&o).contains(needle), "{table}: {}", stderr(&o));
    }
}
