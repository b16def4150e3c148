//! Scene format: the README's reference scene parses, and errors name the key and the line.

use std::path::Path;

use burgeon_engine::Scene;

fn readme_scene() -> String {
    let readme =
        std::fs::read_to_string(Path::new(env!("CARGO_MANIFEST_DIR")).join("../../README.md")).expect("README");
    let start = readme.find("```toml\n[shape]").expect("README has the reference scene") + "```toml\n".len();
    let end = start + readme[start..].find("```").expect("closing fence");
    readme[start..end].to_string()
}

#[test]
fn the_readme_reference_scene_is_valid() {
    let text = readme_scene();
    // The real README path, so the files it names (the texture) resolve as they would for a scene file there.
    let readme = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../README.md");
    let path = readme.as_path();
    let scene = Scene::parse(&text, path).expect("parses");
    scene.check(&text, path).expect("is valid");
    assert_eq!(scene.growth.len(), 1);
    let src = &scene.sources()[0];
    assert!((src.tensor.theta - 30f64.to_radians()).abs() < 1e-15);
    assert!((scene.dt() - 0.1).abs() < 1e-15);
}

fn error_of(text: &str) -> burgeon_engine::scene::SceneError {
    let path = Path::new("s.toml");
    match Scene::parse(text, path) {
        Err(e) => e,
        Ok(scene) => scene.check(text, path).expect_err("scene must be refused"),
    }
}

const BASE: &str = "[shape]\nkind = \"disk\"\nradius = 1.0\nrings = 4\n\n[time]\nend = 1.0\n";

#[test]
fn semantic_errors_name_key_and_line() {
    let e = error_of(&format!("{BASE}\n[[growth]]\nrate = 1.1\n\n[[growth]]\nd1 = -2.0\n"));
    assert_eq!(e.key, "growth[1].d1");
    assert_eq!(e.line, Some(13), "{e}");
    let e = error_of(&BASE.replace("rings = 4", "rings = 4\nsubdivisions = 3"));
    assert_eq!(e.key, "shape.subdivisions");
    assert!(e.message.contains("does not apply"), "{e}");
    assert_eq!(e.line, Some(5));
    let e = error_of(&BASE.replace("rings = 4\n", ""));
    assert_eq!(e.key, "shape.rings");
    assert!(e.message.contains("missing"), "{e}");
    let e = error_of(&BASE.replace("end = 1.0", "start = 2.0\nend = 1.0"));
    assert_eq!(e.key, "time.end");
    assert_eq!(e.line, Some(8));
    let e = error_of(&format!("{BASE}\n[remesh]\nmin_ratio = 0.8\nmax_ratio = 1.2\n"));
    assert_eq!(e.key, "remesh.max_ratio");
    let e = error_of(&format!(
        "{BASE}\n[[growth]]\nrate = 1.1\nactivation = {{ kind = \"keyframes\", points = [[1.0, 0.0], [0.5, 1.0]] }}\n"
    ));
    assert_eq!(e.key, "growth[0].activation");
    assert_eq!(e.line, Some(11));
    let e = error_of(&format!("{BASE}\n[[growth]]\nregion = {{ kind = \"property\", name = \"w\" }}\nrate = 1.1\n"));
    assert!(e.message.contains("needs a shape read from a file"), "{e}");
}

#[test]
fn syntax_and_type_errors_carry_the_source_line() {
    let e = error_of(&BASE.replace("radius = 1.0", "radius = \"big\""));
    assert_eq!(e.line, Some(3));
    assert_eq!(e.key, "shape.radius");
    assert!(e.message.contains("radius = \"big\""), "{e}");
    let e = error_of(&BASE.replace("[time]", "[time"));
    assert!(e.line.is_some(), "{e}");
    let e = error_of(&format!("{BASE}\n[solver]\nmethod = \"magic\"\n"));
    assert_eq!(e.key, "solver.method");
    assert!(e.message.contains("magic"), "{e}");
}

#[test]
fn pressure_activation_scales_the_strength_and_a_negative_level_is_refused() {
    let text = format!(
        "{BASE}\n[pressure]\nstrength = 0.2\nactivation = {{ kind = \"constant\", start = 0.0, duration = 0.5 }}\n"
    );
    let path = Path::new("s.toml");
    let scene = Scene::parse(&text, path).expect("parses");
    scene.check(&text, path).expect("is valid");
    assert_eq!(scene.pressure.strength_at(0.25), 0.2);
    assert_eq!(scene.pressure.strength_at(0.75), 0.0);
    // Without `activation` the strength holds for ever.
    let plain = Scene::parse(&format!("{BASE}\n[pressure]\nstrength = 0.2\n"), path).expect("parses");
    assert_eq!(plain.pressure.strength_at(1e6), 0.2);
    let e = error_of(&format!(
        "{BASE}\n[pressure]\nstrength = 0.2\nactivation = {{ kind = \"keyframes\", points = [[0.0, 1.0], [1.0, -0.5]] }}\n"
    ));
    assert_eq!(e.key, "pressure.activation");
    assert!(e.message.contains("≥ 0"), "{e}");
    assert_eq!(e.line, Some(11), "{e}");
}

#[test]
fn pressure_travel_is_a_positive_length() {
    let path = Path::new("s.toml");
    let text = format!("{BASE}\n[pressure]\nstrength = 0.2\ntravel = 0.002\n");
    let scene = Scene::parse(&text, path).expect("parses");
    scene.check(&text, path).expect("is valid");
    assert_eq!(scene.pressure.travel, Some(0.002));
    // Absent: the paper's linear load.
    let plain = Scene::parse(&format!("{BASE}\n[pressure]\nstrength = 0.2\n"), path).expect("parses");
    assert_eq!(plain.pressure.travel, None);
    for bad in ["0.0", "-0.01", "inf"] {
        let e = error_of(&format!("{BASE}\n[pressure]\nstrength = 0.2\ntravel = {bad}\n"));
        assert_eq!(e.key, "pressure.travel", "{bad}: {e}");
        assert!(e.message.contains("> 0"), "{bad}: {e}");
        assert_eq!(e.line, Some(11), "{bad}: {e}");
    }
}

/// Tables chosen by `kind = …` (obstacles, regions, attachments, shapes, events) are read whole before their
/// fields, so serde reports a wrong value there at the table rather than at its key: the parser finds the key.
#[test]
fn errors_inside_kind_tables_name_the_key_and_its_line() {
    let obstacle = "\n[[obstacle]]\nkind = \"box\"\ncenter = [0.0, -0.35, 0.0]\nhalf_extents = [0.9, 0.3]\n";
    let e = error_of(&format!("{BASE}{obstacle}"));
    assert_eq!((e.key.as_str(), e.line), ("obstacle[0].half_extents", Some(12)), "{e}");
    assert!(e.message.contains("invalid length 2") && e.message.contains("half_extents = [0.9, 0.3]"), "{e}");
    // A string where a number goes, in a region nested in an inline table of the second attachment.
    let attach = "\n[[attach]]\nselect = { kind = \"boundary\" }\n\n[[attach]]\nselect = { kind = \"region\", \
                  region = { kind = \"sphere\", center = [0.0, 0.0, 0.0], radius = \"wide\" } }\n";
    let e = error_of(&format!("{BASE}{attach}"));
    assert_eq!((e.key.as_str(), e.line), ("attach[1].select.region.radius", Some(13)), "{e}");
    assert!(e.message.contains("\"wide\""), "{e}");
    // An unknown field in a tagged table is pointed at, not its header.
    let e = error_of(&format!(
        "{BASE}\n[[obstacle]]\nkind = \"sphere\"\ncenter = [0.0, 0.0, 0.0]\nradius = 1.0\nradiu = 2.0\n"
    ));
    assert_eq!((e.key.as_str(), e.line), ("obstacle[0].radiu", Some(13)), "{e}");
    // An unknown kind.
    let e = error_of(&format!("{BASE}\n[[obstacle]]\ncenter = [0.0, 0.0, 0.0]\nkind = \"cone\"\n"));
    assert_eq!((e.key.as_str(), e.line), ("obstacle[0].kind", Some(11)), "{e}");
    // A missing field stays at the table's header, where it would go.
    let e = error_of(&format!("{BASE}\n[[obstacle]]\nkind = \"sphere\"\ncenter = [0.0, 0.0, 0.0]\n"));
    assert_eq!(e.line, Some(9), "{e}");
    assert!(e.message.contains("missing field `radius`"), "{e}");
    // Two keys that would fit the message: the parser does not guess, the error stays at the table.
    let e =
        error_of(&format!("{BASE}\n[[obstacle]]\nkind = \"box\"\ncenter = [0.0, 0.0]\nhalf_extents = [1.0, 1.0]\n"));
    assert_eq!(e.line, Some(9), "{e}");
}

/// Every region is checked where it is written (growth, attachments, textures, interpolations, events), and an
/// obstacle's bad parameter is reported at its key: before, a negative radius in an attachment's region passed
/// the check and the run stopped at "attachment 0: select: selects no vertex", and an obstacle's error had no line.
#[test]
fn regions_and_obstacle_parameters_are_checked_at_their_keys() {
    let e = error_of(&format!(
        "{BASE}\n[[attach]]\nselect = {{ kind = \"region\", region = {{ kind = \"sphere\", center = [0.0, 0.0, 0.0], \
         radius = -0.5 }} }}\n"
    ));
    assert_eq!((e.key.as_str(), e.line), ("attach[0].select.region.radius", Some(10)), "{e}");
    assert!(e.message.contains("must be a positive number, got -0.5"), "{e}");
    let e = error_of(&format!(
        "{BASE}\n[[interpolate]]\nregion = {{ kind = \"box\", min = [0.0, 0.0, 0.0], max = [1.0, -1.0, 1.0] }}\n"
    ));
    assert_eq!((e.key.as_str(), e.line), ("interpolate[0].region.min", Some(10)), "{e}");
    let e = error_of(&format!(
        "{BASE}\n[[event]]\nat = 0.5\naction = {{ kind = \"interpolate\", region = {{ kind = \"sphere\", center = \
         [0.0, 0.0, 0.0], radius = 0.5, falloff = -1.0 }} }}\n"
    ));
    assert_eq!(e.key, "event[0].action.region.falloff", "{e}");
    let e = error_of(&format!("{BASE}\n[[growth]]\nregion = {{ kind = \"property\", name = \"w\" }}\nrate = 1.1\n"));
    assert_eq!(e.key, "growth[0].region.name", "{e}");
    // Obstacles: the parameter's key and line, a component named in the message.
    let e = error_of(&format!("{BASE}\n[[obstacle]]\nkind = \"sphere\"\ncenter = [0.0, 0.0, 0.0]\nradius = -1.0\n"));
    assert_eq!((e.key.as_str(), e.line), ("obstacle[0].radius", Some(12)), "{e}");
    assert!(e.message.contains("must be > 0, got -1"), "{e}");
    let e = error_of(&format!(
        "{BASE}\n[[obstacle]]\nkind = \"plane\"\npoint = [0.0, 0.0, 0.0]\nnormal = [0.0, 1.0, 0.0]\n\n[[obstacle]]\n\
         kind = \"box\"\ncenter = [0.0, 0.0, 0.0]\nhalf_extents = [1.0, 0.0, 1.0]\n"
    ));
    assert_eq!((e.key.as_str(), e.line), ("obstacle[1].half_extents", Some(17)), "{e}");
    assert!(e.message.contains("half_extents[1] must be > 0"), "{e}");
}

/// Table headers are recognised as TOML writes them, with a comment after them, and not confused with the rows
/// of a multi-line array (which also start with `[`).
#[test]
fn keys_are_found_past_header_comments_and_multi_line_arrays() {
    let e = error_of(&format!(
        "{BASE}\n[[obstacle]]  # the floor\nkind = \"plane\"\npoint = [0.0, 0.0, 0.0]\nnormal = [0.0, 1.0, 0.0]\n\n\
         [[obstacle]] # the bed\ncenter = [0.0, 0.0, 0.0]\nkind = \"cone\"\n"
    ));
    assert_eq!((e.key.as_str(), e.line), ("obstacle[1].kind", Some(16)), "{e}");
    let e = error_of(&format!(
        "{BASE}\n[[attach]]\nselect = {{ kind = \"boundary\" }}\nmotion = [\n  [0.0, 0.0, 0.0, 0.0],\n  \
         [1.0, 0.0, 0.1, 0.0],\n]\nstiffness = -1.0\n"
    ));
    assert_eq!((e.key.as_str(), e.line), ("attach[0].stiffness", Some(15)), "{e}");
}
