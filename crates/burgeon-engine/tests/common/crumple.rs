//! The crumpling disk shared by the self-contact test (`tests/contact.rs`) and benchmark (`benches/contact.rs`,
//! which includes this file by path): a disk whose rim grows much more than its middle (log-rates `ln 3`
//! everywhere, `−ln 3` inside radius 0.5 fading out to 0.9), so the rim buckles into waves that fold over each
//! other as they grow.

use burgeon_engine::contact::ContactOptions;
use burgeon_engine::growth::{Activation, GrowthSource, Region, Tensor};
use burgeon_engine::material::Material;
use burgeon_engine::scene::{SolverName, SolverSpec};
use burgeon_engine::{SimConfig, Simulation};

/// The crumpling disk of unit radius with `rings` rings (58 rings: 10,267 vertices), material thickness 0.01,
/// solved by `method`, with `contact`'s settings.
pub fn crumpling_disk(rings: u32, method: SolverName, contact: ContactOptions) -> Simulation {
    let mesh = burgeon_mesh::shapes::disk(1.0, rings).expect("disk");
    let config = SimConfig {
        material: Material { thickness: 0.01, ..Material::default() },
        sources: vec![
            GrowthSource {
                region: Region::Everywhere,
                tensor: Tensor::isotropic(3.0),
                activation: Activation::default(),
            },
            GrowthSource {
                region: Region::Sphere { center: [0.0, 0.0, 0.0], radius: 0.5, falloff: 0.4 },
                tensor: Tensor::isotropic(1.0 / 3.0),
                activation: Activation::default(),
            },
        ],
        solver: SolverSpec { method, ..SolverSpec::default() },
        contact,
        ..SimConfig::default()
    };
    Simulation::new(mesh, Vec::new(), config).expect("simulation")
}
