//! The hot-region sphere shared by the solver tests (`tests/physics.rs`) and the engine benchmark
//! (`benches/engine.rs`, which includes this file by path, for `converged_growth_step`): an icosphere whose ball
//! of radius 0.4 around the north pole (falloff 0.2) grows 2 % in length per unit time, on a 0.02 shell, no
//! remeshing.

use burgeon_engine::growth::{Activation, GrowthSource, Region, Tensor};
use burgeon_engine::material::Material;
use burgeon_engine::scene::SolverSpec;
use burgeon_engine::{SimConfig, Simulation};

/// The hot-region sphere of unit radius, icosphere `subdivisions`, solved as `solver` says.
pub fn hot_region_sphere(subdivisions: u32, solver: SolverSpec) -> Simulation {
    let mesh = burgeon_mesh::shapes::icosphere(1.0, subdivisions).expect("icosphere");
    let config = SimConfig {
        sources: vec![GrowthSource {
            region: Region::Sphere { center: [0.0, 1.0, 0.0], radius: 0.4, falloff: 0.2 },
            tensor: Tensor::isotropic(1.02),
            activation: Activation::default(),
        }],
        material: Material { thickness: 0.02, ..Material::default() },
        solver,
        ..SimConfig::default()
    };
    Simulation::new(mesh, Vec::new(), config).expect("simulation")
}
