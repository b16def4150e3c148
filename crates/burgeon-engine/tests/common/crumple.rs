//! The crumpling disk shared by the self-contact test (`tests/contact.rs`) and benchmark (`benches/contact.rs`,
//! which includes this file by path): a disk whose rim grows much more than its middle (log-rates `ln 3`
//! everywhere, `−ln 3` inside radius 0.5 fading out to 0.9), so the rim buckles out of the plane into waves that
//! fold over each other as they grow. The disk starts a hundredth of an edge out of its plane (seeded): perfectly
//! flat, it stayed flat, and its rim buckled and overlapped within the plane.

use burgeon_engine::contact::ContactOptions;
use burgeon_engine::growth::{Activation, GrowthSource, Region, Tensor};
use burgeon_engine::material::Material;
use burgeon_engine::scene::{SolverName, SolverSpec};
use burgeon_engine::{SimConfig, Simulation};

/// The crumpling disk of unit radius with `rings` rings (58 rings: 10,267 vertices), material thickness 0.01,
/// solved by `method`, with `contact`'s settings.
pub fn crumpling_disk(rings: u32, method: SolverName, contact: ContactOptions) -> Simulation {
    let mut mesh = burgeon_mesh::shapes::disk(1.0, rings).expect("disk");
    // Out of the plane by up to 1 % of an edge: a perfectly flat disk under in-plane growth stays flat, and its rim
    // would buckle and overlap within the plane (a degenerate contact no sheet meets) instead of crumpling.
    burgeon_engine::run::perturb(&mut mesh, 0.01, 2);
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
