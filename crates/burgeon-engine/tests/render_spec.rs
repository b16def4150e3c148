//! The `[render]` table: plain data with defaults, the README's example parses, bad values name their key.

use std::path::Path;

use burgeon_engine::Scene;
use burgeon_engine::scene::RenderSpec;

const BASE: &str = "[shape]\nkind = \"icosphere\"\nradius = 1.0\nsubdivisions = 1\n\n[time]\nend = 1.0\n";

fn readme_render_table() -> String {
    let readme =
        std::fs::read_to_string(Path::new(env!("CARGO_MANIFEST_DIR")).join("../../README.md")).expect("README");
    let start = readme.find("```toml\n[render]").expect("README has a [render] example") + "```toml\n".len();
    let end = start + readme[start..].find("```").expect("closing fence");
    readme[start..end].to_string()
}

fn load(text: &str) -> Result<Scene, burgeon_engine::scene::SceneError> {
    let path = Path::new("s.toml");
    let scene = Scene::parse(text, path)?;
    scene.check(text, path)?;
    Ok(scene)
}

#[test]
fn render_table_defaults_when_absent() {
    let scene = load(BASE).expect("valid");
    assert_eq!(scene.render, RenderSpec::default());
    assert_eq!((scene.render.width, scene.render.height, scene.render.legend), (800, 600, true));
}

#[test]
fn readme_render_example_parses_with_its_values() {
    let text = format!("{BASE}\n{}", readme_render_table());
    let r = load(&text).expect("valid").render;
    assert_eq!(r.property.as_deref(), Some("growth_rate"));
    assert_eq!(r.range, Some([0.0, 0.5]));
    assert_eq!(r.view, Some([35.0, 30.0]));
    assert_eq!(r.columns, Some(4));
    let cam = load(&format!("{BASE}\n[render]\ncamera = {{ eye = [0.0, 1.0, 5.0] }}\n")).expect("valid").render;
    let c = cam.camera.expect("camera");
    assert_eq!((c.target, c.up, c.fov_deg), ([0.0; 3], [0.0, 1.0, 0.0], 30.0));
}

#[test]
fn bad_render_values_name_the_key_and_line() {
    for (table, key) in [
        ("[render]\nheight = 9000\n", "render.height"),
        ("[render]\nproperty = \"growth_rate\"\nrange = [0.0, 0.0]\n", "render.range"),
        ("[render]\nrange = [0.0, 1.0]\n", "render.range"),
        ("[render]\ncolumns = 0\n", "render.columns"),
        ("[render]\ncamera = { eye = [0.0, 0.0, 0.0] }\n", "render.camera.eye"),
        ("[render]\ncamera = { eye = [0.0, 0.0, 3.0], fov_deg = 180.0 }\n", "render.camera.fov_deg"),
    ] {
        let e = load(&format!("{BASE}\n{table}")).expect_err(table);
        assert_eq!(e.key, key, "{table}: {e}");
        assert!(e.line.is_some(), "{table}: {e}");
    }
    let e = load(&format!("{BASE}\n[render]\nzoom = 2\n")).expect_err("unknown key");
    assert!(e.to_string().contains("zoom"), "{e}");
}
