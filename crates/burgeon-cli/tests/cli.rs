//! CLI tests: they run the real `burgeon` binary.

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

fn bin() -> Command {
    Command::new(env!("CARGO_BIN_EXE_burgeon"))
}

fn root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../..")
}

fn run(args: &[&str]) -> Output {
    bin().args(args).output().expect("burgeon runs")
}

fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

/// A run's `summary.json`, parsed.
fn summary(out: &Path) -> serde_json::Value {
    serde_json::from_slice(&std::fs::read(out.join("summary.json")).expect("summary")).expect("json")
}

const SMALL: &str = r#"
[shape]
kind = "icosphere"
radius = 1.0
subdivisions = 2

[[growth]]
region = { kind = "sphere", center = [0.0, 1.0, 0.0], radius = 0.5 }
rate = 1.2

[time]
end = 0.5
dt = 0.25
"#;

fn write(dir: &Path, name: &str, text: &str) -> PathBuf {
    let p = dir.join(name);
    std::fs::write(&p, text).expect("write scene");
    p
}

#[test]
fn bundled_example_produces_frames_meshes_and_summary() {
    let dir = tempfile::tempdir().expect("tempdir");
    let out = dir.path().join("out");
    let scene = root().join("examples/bulge.toml");
    let o = run(&["run", scene.to_str().expect("utf8"), "-o", out.to_str().expect("utf8")]);
    assert!(o.status.success(), "run failed: {}", stderr(&o));
    for f in ["frame_0000.ply", "frame_0004.ply", "final.obj", "final.glb", "summary.json"] {
        assert!(out.join(f).is_file(), "{f} missing");
    }
    let s = summary(&out);
    for key in [
        "/steps",
        "/frames",
        "/final/vertices",
        "/final/faces",
        "/final/energy/membrane",
        "/final/energy/bending",
        "/final/energy/pressure",
        "/final/energy/total",
        "/final/bbox/min",
        "/final/bbox/max",
        "/solver/name",
        "/solver/iterations_total",
        "/timing/wall_s",
        "/timing/solve_s",
        "/timing/contact_s",
        "/timing/remesh_s",
        "/timing/threads",
        "/contact/list_rebuilds",
        "/contact/rebuild_s",
    ] {
        assert!(s.pointer(key).is_some(), "summary.json lacks {key}: {s}");
    }
    // The bulge has no obstacle and no self-contact: no contact time, no list, and the last line says none.
    assert_eq!(s["timing"]["contact_s"], 0.0);
    assert_eq!(s["contact"]["list_rebuilds"], 0);
    assert!(!String::from_utf8_lossy(&o.stdout).contains("contact"), "{}", String::from_utf8_lossy(&o.stdout));
    assert_eq!(s["frames"], 5);
    assert_eq!(s["steps"], 8);
    assert!(s["final"]["vertices"].as_u64().expect("count") >= 2562);
    // The bulge grew: the top of the bounding box rose above the unit sphere.
    assert!(s["final"]["bbox"]["max"][1].as_f64().expect("y") > 1.1);
    // Frames are binary PLY with the per-vertex properties.
    let ply = std::fs::read(out.join("frame_0004.ply")).expect("ply");
    let header = String::from_utf8_lossy(&ply[..ply.len().min(600)]).into_owned();
    assert!(header.starts_with("ply\nformat binary_little_endian 1.0"), "{header}");
    for p in ["growth_rate", "mean_curvature", "voronoi_area", "membrane_stress"] {
        assert!(header.contains(&format!("property float {p}")), "frame lacks {p}: {header}");
    }
    // No temporary files are left behind.
    for e in std::fs::read_dir(&out).expect("read out") {
        let name = e.expect("entry").file_name().to_string_lossy().into_owned();
        assert!(!name.ends_with(".tmp"), "left {name}");
    }
    // The GLB passes the Khronos validator (installed by `npm ci --prefix tools/gltf-validate`).
    let validator = root().join("tools/gltf-validate");
    assert!(
        validator.join("node_modules").is_dir(),
        "the glTF validator is not installed: run `npm ci --prefix tools/gltf-validate`"
    );
    let v = Command::new("node")
        .arg(validator.join("validate.mjs"))
        .arg(out.join("final.glb"))
        .output()
        .expect("node runs (install Node.js)");
    assert!(v.status.success(), "glTF validator: {}{}", String::from_utf8_lossy(&v.stdout), stderr(&v));
}

#[test]
fn summary_says_where_the_self_contact_time_went() {
    // The ruffle example folds with self-contact on: its candidate list is rebuilt as the rim waves, and the
    // contact's parts add up to its seconds.
    let dir = tempfile::tempdir().expect("tempdir");
    let out = dir.path().join("out");
    let scene = root().join("examples/ruffle.toml");
    let o = run(&["run", scene.to_str().expect("utf8"), "-o", out.to_str().expect("utf8")]);
    assert!(o.status.success(), "run failed: {}", stderr(&o));
    let said = String::from_utf8_lossy(&o.stdout);
    assert!(said.contains("done:") && said.contains(", contact "), "the last line names the contact's seconds: {said}");
    let s = summary(&out);
    let c = &s["contact"];
    let secs = |k: &str| c[k].as_f64().unwrap_or_else(|| panic!("contact.{k} is not a number: {s}"));
    let parts = ["rebuild_s", "energy_s", "validity_s", "ccd_s", "hessian_s"].map(secs);
    let total = s["timing"]["contact_s"].as_f64().expect("contact_s");
    assert!(total > 0.0 && total < s["timing"]["solve_s"].as_f64().expect("solve_s"), "{s}");
    assert!((parts.iter().sum::<f64>() - total).abs() <= 1e-9 + 1e-9 * total, "{parts:?} against {total}");
    assert!(parts[0] > 0.0 && parts[1] > 0.0, "rebuilds and barriers took no time: {parts:?}");
    let rebuilds = c["list_rebuilds"].as_u64().expect("list_rebuilds");
    assert!(rebuilds > 0, "{s}");
    // 1,039 vertices: below the outer list's size, so every rebuild is a grid search of its own.
    assert_eq!(c["outer_rebuilds"], 0);
    // By cause: the first list and those after remeshes (the rim's edges split as it grows), and, with `plbfgs`'s
    // long steps, rebuilds that give a line search room for its first trial.
    let by = &c["rebuilds_by_cause"];
    let count = |k: &str| by[k].as_u64().unwrap_or_else(|| panic!("rebuilds_by_cause.{k} is not a count: {s}"));
    let causes = ["mesh", "moved", "room", "asked"].map(count);
    assert_eq!(causes.iter().sum::<u64>(), rebuilds, "the causes do not add up to the rebuilds: {by}");
    assert!(causes[0] > 0 && causes[2] > 0 && causes[3] == 0, "{by}");
}

#[test]
fn same_scene_gives_identical_outputs() {
    let dir = tempfile::tempdir().expect("tempdir");
    let scene = write(dir.path(), "s.toml", SMALL);
    let mut outs = Vec::new();
    for k in 0..2 {
        let out = dir.path().join(format!("out{k}"));
        let o = run(&["run", scene.to_str().expect("utf8"), "-o", out.to_str().expect("utf8"), "-q"]);
        assert!(o.status.success(), "{}", stderr(&o));
        outs.push(out);
    }
    for f in ["final.obj", "final.glb", "frame_0002.ply"] {
        let a = std::fs::read(outs[0].join(f)).expect("a");
        let b = std::fs::read(outs[1].join(f)).expect("b");
        assert!(a == b, "{f} differs between runs");
    }
}

/// `examples/bulge.toml` cut down to two steps (still 2,562 vertices, 5,120 faces: above the engine's parallel
/// threshold, so a two-thread run takes the parallel passes).
fn small_bulge() -> String {
    let text = std::fs::read_to_string(root().join("examples/bulge.toml")).expect("bulge.toml");
    let text = text.replace("end = 2.0", "end = 0.5").replace("frame_interval = 0.5", "frame_interval = 0.25");
    assert!(text.contains("end = 0.5") && text.contains("frame_interval = 0.25"), "bulge.toml changed shape");
    text
}

/// Every file of a run's output folder, name → bytes; `summary.json` without its `timing` object.
fn outputs(dir: &Path) -> std::collections::BTreeMap<String, Vec<u8>> {
    let mut out = std::collections::BTreeMap::new();
    for entry in std::fs::read_dir(dir).expect("output dir") {
        let path = entry.expect("entry").path();
        let name = path.file_name().expect("name").to_string_lossy().into_owned();
        let mut bytes = std::fs::read(&path).expect("read output");
        if name == "summary.json" {
            let mut v: serde_json::Value = serde_json::from_slice(&bytes).expect("json");
            let o = v.as_object_mut().expect("summary object");
            assert!(o.remove("timing").is_some(), "summary.json has no timing");
            bytes = serde_json::to_vec(&v).expect("json");
        }
        out.insert(name, bytes);
    }
    out
}

/// Runs `scene` into `dir/out{tag}` with `RAYON_NUM_THREADS=env` and, when given, `--threads flag`: the outputs
/// ([`outputs`]) and the thread count `summary.json` reports.
fn run_with_threads(
    dir: &Path,
    scene: &Path,
    tag: &str,
    env: &str,
    flag: Option<&str>,
) -> (std::collections::BTreeMap<String, Vec<u8>>, u64) {
    let out = dir.join(format!("out{tag}"));
    let mut args = vec!["run", scene.to_str().expect("utf8"), "-o", out.to_str().expect("utf8"), "-q"];
    args.extend(flag.map(|n| ["--threads", n]).iter().flatten());
    let o = bin().args(&args).env("RAYON_NUM_THREADS", env).output().expect("burgeon runs");
    assert!(o.status.success(), "{args:?} with RAYON_NUM_THREADS={env}: {}", stderr(&o));
    let summary: serde_json::Value =
        serde_json::from_slice(&std::fs::read(out.join("summary.json")).expect("summary")).expect("json");
    (outputs(&out), summary["timing"]["threads"].as_u64().expect("timing.threads"))
}

#[test]
fn one_and_two_threads_give_identical_output_bytes() {
    let dir = tempfile::tempdir().expect("tempdir");
    let scene = write(dir.path(), "bulge.toml", &small_bulge());
    // The pool sized by the environment, then by `--threads` (which wins over it).
    let runs = [("1", "1", None, 1), ("2", "2", None, 2), ("flag1", "2", Some("1"), 1), ("flag2", "1", Some("2"), 2)]
        .map(|(tag, env, flag, threads)| {
            let (files, reported) = run_with_threads(dir.path(), &scene, tag, env, flag);
            assert_eq!(reported, threads, "run {tag}: summary.json's timing.threads");
            files
        });
    for f in ["final.obj", "final.glb", "summary.json", "frame_0000.ply", "frame_0002.ply"] {
        assert!(runs[0].contains_key(f), "{f} missing");
    }
    for run in &runs[1..] {
        assert_eq!(runs[0].keys().collect::<Vec<_>>(), run.keys().collect::<Vec<_>>(), "different files");
        for (name, a) in &runs[0] {
            assert!(a == &run[name], "{name} differs between 1 and 2 threads");
        }
    }
    let zero = dir.path().join("zero");
    let o = bin()
        .args(["run", scene.to_str().expect("utf8"), "-o", zero.to_str().expect("utf8"), "--threads", "0"])
        .output()
        .expect("burgeon runs");
    assert_eq!(o.status.code(), Some(2), "--threads 0: {}", stderr(&o));
    assert!(stderr(&o).contains("--threads"), "{}", stderr(&o));
    assert!(!zero.exists(), "a refused run made its output folder");
}

#[test]
fn progress_is_plain_lines_when_not_a_terminal() {
    let dir = tempfile::tempdir().expect("tempdir");
    let scene = write(dir.path(), "s.toml", SMALL);
    let out = dir.path().join("out");
    let o = run(&["run", scene.to_str().expect("utf8"), "-o", out.to_str().expect("utf8")]);
    assert!(o.status.success());
    let err = stderr(&o);
    let lines: Vec<&str> = err.lines().filter(|l| l.starts_with("t=")).collect();
    assert_eq!(lines.len(), 2, "{err}");
    for l in &lines {
        for w in ["frame", "vertices", "energy", "eta"] {
            assert!(l.contains(w), "progress line lacks {w}: {l}");
        }
    }
}

#[test]
fn solver_flag_overrides_the_scene() {
    let dir = tempfile::tempdir().expect("tempdir");
    let scene = write(dir.path(), "s.toml", SMALL);
    let out = dir.path().join("out");
    let o = run(&["run", scene.to_str().expect("utf8"), "-o", out.to_str().expect("utf8"), "--solver", "ncg", "-q"]);
    assert!(o.status.success(), "{}", stderr(&o));
    let s = summary(&out);
    assert_eq!(s["solver"]["name"], "ncg");
    let ncg_energy = s["final"]["energy"]["total"].as_f64().expect("energy");
    let o = run(&["run", scene.to_str().expect("utf8"), "-o", out.to_str().expect("utf8"), "--solver", "newton", "-q"]);
    assert!(o.status.success(), "{}", stderr(&o));
    let s = summary(&out);
    assert_eq!(s["solver"]["name"], "newton");
    let newton_energy = s["final"]["energy"]["total"].as_f64().expect("energy");
    assert!((newton_energy - ncg_energy).abs() < 1e-3 * ncg_energy, "{newton_energy} vs {ncg_energy}");
    let o = run(&["run", scene.to_str().expect("utf8"), "--solver", "newtonish"]);
    assert_eq!(o.status.code(), Some(2));
}

/// A bad scene must fail with exit code 2, a message containing every `needle`, and no output folder.
fn assert_bad_scene(text: &str, needles: &[&str]) {
    let dir = tempfile::tempdir().expect("tempdir");
    let scene = write(dir.path(), "bad.toml", text);
    let out = dir.path().join("out");
    let o = run(&["run", scene.to_str().expect("utf8"), "-o", out.to_str().expect("utf8")]);
    assert_eq!(o.status.code(), Some(2), "exit code for {needles:?}: {}", stderr(&o));
    let err = stderr(&o);
    for n in needles {
        assert!(err.contains(n), "message lacks {n:?}: {err}");
    }
    assert!(!out.exists(), "a failed run must not create its output folder");
    let v = run(&["validate", scene.to_str().expect("utf8")]);
    assert_eq!(v.status.code(), Some(2));
    assert!(stderr(&v).contains(needles[0]));
}

#[test]
fn unknown_key_is_rejected_with_key_and_line() {
    let text = SMALL.replace("rate = 1.2", "rate = 1.2\nspeed = 3.0");
    assert_bad_scene(&text, &["speed", "bad.toml:10"]);
}

#[test]
fn wrong_type_is_rejected_with_line() {
    let text = SMALL.replace("subdivisions = 2", "subdivisions = \"two\"");
    assert_bad_scene(&text, &["shape.subdivisions", "bad.toml:5", "invalid type"]);
}

/// What only the built shape can tell (an attachment whose region holds no vertex of it, a vertex index beyond
/// it) is reported at the item's line of the scene file, as the file's own errors are.
#[test]
fn an_item_the_start_shape_refuses_is_reported_at_its_line() {
    let hold = "\n[[attach]]\nselect = { kind = \"boundary\" }\n\n[[attach]]\nhold = { kind = \"point\" }\n\
                select = { kind = \"region\", region = { kind = \"sphere\", center = [5.0, 0.0, 0.0], radius = 0.1 } }\n";
    // An icosphere has no boundary: the first attachment selects nothing.
    assert_bad_scene(&format!("{SMALL}{hold}"), &["bad.toml:16: attach[0].select", "selects no vertex"]);
    let hold = hold.replace("kind = \"boundary\"", "kind = \"vertices\", indices = [0, 1]");
    assert_bad_scene(&format!("{SMALL}{hold}"), &["bad.toml:20: attach[1].select", "selects no vertex"]);
    let hold = hold.replace("indices = [0, 1]", "indices = [0, 100000]");
    assert_bad_scene(
        &format!("{SMALL}{hold}"),
        &["bad.toml:16: attach[0].select.indices", "vertex 100000 does not exist"],
    );
}

/// An event that cannot be applied when its time comes (it names a spot that does not exist) stops the run as bad
/// input (exit 2), at the event's line; the frames written before it stay.
#[test]
fn an_event_that_cannot_be_applied_stops_the_run_at_its_line() {
    let dir = tempfile::tempdir().expect("tempdir");
    let text = format!("{SMALL}\n[[event]]\nat = 0.25\naction = {{ kind = \"remove_spot\", id = 7 }}\n");
    let scene = write(dir.path(), "bad.toml", &text);
    let out = dir.path().join("out");
    let o = run(&["run", scene.to_str().expect("utf8"), "-o", out.to_str().expect("utf8"), "-q"]);
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    let err = stderr(&o);
    assert!(err.contains("bad.toml:15: event[0]: at t = 0.25: "), "{err}");
    assert!(err.contains("no hot spot with this handle"), "{err}");
    assert!(out.join("frame_0000.ply").is_file(), "the start frame was written before the event");
}

#[test]
fn missing_mesh_file_is_rejected() {
    let text = r#"
[shape]
kind = "file"
path = "no/such/mesh.obj"
[time]
end = 1.0
"#;
    assert_bad_scene(text, &["shape.path", "no/such/mesh.obj", "does not exist", "bad.toml:4"]);
}

#[test]
fn a_folder_named_as_the_mesh_file_is_called_a_folder() {
    // It used to read "mesh file … does not exist" for a path that exists.
    let dir = tempfile::tempdir().expect("tempdir");
    std::fs::create_dir(dir.path().join("meshes")).expect("mkdir");
    let text = "[shape]\nkind = \"file\"\npath = \"meshes\"\n[time]\nend = 1.0\n";
    let scene = write(dir.path(), "bad.toml", text);
    let o = run(&["validate", scene.to_str().expect("utf8")]);
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    for needle in ["bad.toml:3", "shape.path", "meshes is a folder, not a mesh file"] {
        assert!(stderr(&o).contains(needle), "no {needle:?} in: {}", stderr(&o));
    }
}

#[test]
fn an_unreadable_mesh_is_reported_with_the_systems_reason() {
    // `info` and `render` on a missing file said "I/O error on PATH" and dropped the operating system's reason.
    let dir = tempfile::tempdir().expect("tempdir");
    let missing = dir.path().join("gone.obj");
    let reason = std::fs::read(&missing).expect_err("the file is missing").to_string();
    let png = dir.path().join("x.png");
    for args in [
        vec!["info", missing.to_str().expect("utf8")],
        vec!["render", missing.to_str().expect("utf8"), "-o", png.to_str().expect("utf8")],
    ] {
        let o = run(&args);
        assert_eq!(o.status.code(), Some(2), "{args:?}: {}", stderr(&o));
        assert!(stderr(&o).contains("gone.obj"), "{args:?}: {}", stderr(&o));
        assert!(stderr(&o).contains(&reason), "{args:?}: no {reason:?} in {}", stderr(&o));
        assert_eq!(stderr(&o).matches(&reason).count(), 1, "{args:?}: the reason repeated: {}", stderr(&o));
    }
}

#[test]
fn negative_thickness_is_rejected() {
    let text = format!("{SMALL}\n[material]\nthickness = -0.01\n");
    assert_bad_scene(&text, &["material.thickness", "positive", "bad.toml:16"]);
}

#[test]
fn non_manifold_mesh_file_is_rejected_naming_the_edge() {
    let dir = tempfile::tempdir().expect("tempdir");
    let asset = root().join("tests/assets/nonmanifold.obj");
    let text = format!("[shape]\nkind = \"file\"\npath = \"{}\"\n[time]\nend = 1.0\n", asset.display());
    let scene = write(dir.path(), "bad.toml", &text);
    let out = dir.path().join("out");
    let o = run(&["run", scene.to_str().expect("utf8"), "-o", out.to_str().expect("utf8")]);
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    assert!(stderr(&o).contains("non-manifold"), "{}", stderr(&o));
    assert!(!out.exists());
    let o = run(&["info", asset.to_str().expect("utf8")]);
    assert_eq!(o.status.code(), Some(2));
    assert!(stderr(&o).contains("shared by 3 faces"), "{}", stderr(&o));
}

#[test]
fn validate_accepts_the_bundled_example() {
    let o = run(&["validate", root().join("examples/bulge.toml").to_str().expect("utf8")]);
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(String::from_utf8_lossy(&o.stdout).contains("ok (2562 vertices"));
}

#[test]
fn validate_counts_every_kind_of_growth_tool() {
    // It used to count only `[[growth]]` regions: a hot-spot scene read "0 growth source(s)".
    let o = run(&["validate", root().join("examples/gallery/a3-twisted.toml").to_str().expect("utf8")]);
    assert!(o.status.success(), "{}", stderr(&o));
    let s = String::from_utf8_lossy(&o.stdout);
    assert!(s.contains("0 growth region(s), 1 hot spot(s), 0 hot curve(s), 0 paint stroke(s)"), "{s}");
    let o = run(&["validate", root().join("examples/gallery/b3-leaf.toml").to_str().expect("utf8")]);
    assert!(String::from_utf8_lossy(&o.stdout).contains("1 hot spot(s), 1 hot curve(s)"), "{}", stderr(&o));
}

#[test]
fn info_reports_counts_and_properties() {
    let o = run(&["info", root().join("tests/assets/growth_disk.ply").to_str().expect("utf8")]);
    assert!(o.status.success(), "{}", stderr(&o));
    let s = String::from_utf8_lossy(&o.stdout);
    assert!(s.contains("vertices:    7"), "{s}");
    assert!(s.contains("growth"), "{s}");
    assert!(s.contains("1 loop"), "{s}");
    assert!(s.contains("crossings:   none"), "{s}");
}

#[test]
fn info_into_a_closed_pipe_exits_quietly() {
    // `burgeon info mesh | head -3`: the reader is gone before the report is written. The pipe's read end is closed
    // before the command starts, so every write meets a broken pipe (it used to panic, exit 101, with a backtrace).
    let (reader, writer) = std::io::pipe().expect("pipe");
    drop(reader);
    let o = bin()
        .args(["info", root().join("tests/assets/growth_disk.ply").to_str().expect("utf8")])
        .stdout(writer)
        .stderr(std::process::Stdio::piped())
        .output()
        .expect("run burgeon");
    assert!(o.status.success(), "exit {:?}: {}", o.status.code(), stderr(&o));
    assert!(stderr(&o).is_empty(), "{}", stderr(&o));
}

#[test]
fn info_counts_triangles_that_pass_through_each_other() {
    // Two separate triangles, the second piercing the first.
    let dir = tempfile::tempdir().expect("tempdir");
    let obj = "v 0 0 0\nv 1 0 0\nv 0 1 0\nv 0.2 0.2 -0.5\nv 0.3 0.2 0.5\nv 0.2 0.3 0.5\nf 1 2 3\nf 4 5 6\n";
    let mesh = write(dir.path(), "pierced.obj", obj);
    let o = run(&["info", mesh.to_str().expect("utf8")]);
    assert!(o.status.success(), "{}", stderr(&o));
    let s = String::from_utf8_lossy(&o.stdout);
    assert!(s.contains("crossings:   1 intersecting triangle pair(s)"), "{s}");
}

#[test]
fn existing_outputs_are_replaced_whole() {
    let dir = tempfile::tempdir().expect("tempdir");
    let scene = write(dir.path(), "s.toml", SMALL);
    let out = dir.path().join("out");
    std::fs::create_dir_all(&out).expect("mkdir");
    std::fs::write(out.join("final.obj"), "old content").expect("old");
    let o = run(&["run", scene.to_str().expect("utf8"), "-o", out.to_str().expect("utf8"), "-q"]);
    assert!(o.status.success());
    let text = std::fs::read_to_string(out.join("final.obj")).expect("obj");
    assert!(text.contains("\nv ") || text.starts_with("v ") || text.contains("v "), "final.obj replaced");
    assert!(!text.contains("old content"));
    // An output path that is a file is refused before anything runs.
    let o = run(&["run", scene.to_str().expect("utf8"), "-o", out.join("final.obj").to_str().expect("utf8")]);
    assert_eq!(o.status.code(), Some(2));
}

#[test]
fn every_bundled_example_validates() {
    let mut n = 0;
    for e in std::fs::read_dir(root().join("examples")).expect("examples") {
        let p = e.expect("entry").path();
        if p.extension().is_some_and(|x| x == "toml") {
            let o = run(&["validate", p.to_str().expect("utf8")]);
            assert!(o.status.success(), "{}: {}", p.display(), stderr(&o));
            n += 1;
        }
    }
    assert!(n >= 4, "expected the bundled examples, found {n}");
}

/// Every scene under `examples/` (one level of sub-folders, so `examples/tools/` too).
fn example_scenes() -> Vec<PathBuf> {
    let mut out = Vec::new();
    let mut dirs = vec![root().join("examples")];
    while let Some(d) = dirs.pop() {
        for e in std::fs::read_dir(&d).expect("examples") {
            let p = e.expect("entry").path();
            if p.is_dir() {
                dirs.push(p);
            } else if p.extension().is_some_and(|x| x == "toml") {
                out.push(p);
            }
        }
    }
    out.sort();
    out
}

#[test]
fn every_tool_example_runs_from_the_cli_at_reduced_resolution() {
    let tmp = tempfile::tempdir().expect("tempdir");
    let scenes: Vec<PathBuf> =
        example_scenes().into_iter().filter(|p| p.parent().is_some_and(|d| d.ends_with("tools"))).collect();
    assert!(scenes.len() >= 5, "expected one example per tool, found {}", scenes.len());
    for (i, scene) in scenes.iter().enumerate() {
        let out = tmp.path().join(format!("run{i}"));
        let o = run(&["run", scene.to_str().expect("utf8"), "-o", out.to_str().expect("utf8"), "--preview", "--quiet"]);
        assert!(o.status.success(), "{}: {}", scene.display(), stderr(&o));
        assert!(out.join("final.obj").is_file() && out.join("summary.json").is_file(), "{}", scene.display());
    }
}

#[test]
fn every_example_in_every_folder_validates() {
    let scenes = example_scenes();
    assert!(scenes.len() >= 9, "found {}", scenes.len());
    for p in scenes {
        let o = run(&["validate", p.to_str().expect("utf8")]);
        assert!(o.status.success(), "{}: {}", p.display(), stderr(&o));
    }
}

#[test]
fn a_bad_tool_in_a_scene_is_rejected_with_its_key() {
    assert_bad_scene(
        "[shape]\nkind = \"icosphere\"\nradius = 1.0\nsubdivisions = 2\n\n[[spot]]\nposition = [0.0, 1.0, 0.0]\nradius = -0.3\nrate = 1.2\n\n[time]\nend = 1.0\n",
        &["spot[0].radius", "positive"],
    );
    assert_bad_scene(
        "[shape]\nkind = \"icosphere\"\nradius = 1.0\nsubdivisions = 2\n\n[[curve]]\npoints = [[0.0, 1.0, 0.0], [1.0, 0.0, 0.0]]\nradius = 0.2\nd_n = [1.2, 1.3, 1.4]\n\n[time]\nend = 1.0\n",
        &["curve[0].d_n", "3 values for 2 control points"],
    );
    assert_bad_scene(
        "[shape]\nkind = \"sheet\"\nwidth = 1.0\ndepth = 1.0\nnx = 4\nnz = 4\n\n[[paint]]\nsamples = [[0.0, 0.0, 0.0]]\nradius = 0.0\n\n[time]\nend = 1.0\n",
        &["paint[0]", "radius"],
    );
}
