//! The same bits whatever the thread count: energy, gradient and every Hessian mode on rayon pools of one and two
//! threads (one thread runs the serial passes, two the parallel ones), on a mesh above the parallel threshold.

use crate::common::*;
use burgeon_engine::energy::hessian::{self, HessianMode, HessianPattern};
use burgeon_engine::energy::{EnergyModel, PARALLEL_MIN_FACES, Scratch, Topology};

fn pool(threads: usize) -> rayon::ThreadPool {
    rayon::ThreadPoolBuilder::new().num_threads(threads).build().expect("thread pool")
}

fn bits(v: &[f64]) -> Vec<u64> {
    v.iter().map(|x| x.to_bits()).collect()
}

/// A stressed icosphere of 10,242 vertices (20,480 faces) with non-uniform rigidity and face stiffness.
fn model() -> (EnergyModel, Vec<f64>) {
    let mesh = burgeon_mesh::shapes::icosphere(1.0, 5).expect("icosphere");
    let mut x: Vec<f64> = mesh.positions()[..mesh.vertex_count()].iter().flat_map(|p| p.to_array()).collect();
    jitter(&mut x, 0.003, 31);
    let topo = Topology::from_mesh(&mesh);
    assert!(topo.faces.len() >= PARALLEL_MIN_FACES, "the mesh must take the parallel path");
    let mut m = with_rigidity(stressed(&topo, &x, stiffness(), 57), 3);
    let mut rng = Lcg(5);
    for k in &mut m.face_stiffness {
        *k = 0.5 + rng.next();
    }
    (m, x)
}

#[test]
fn evaluate_gives_the_same_bits_on_one_and_two_threads() {
    let (m, x) = model();
    let run = |threads: usize| {
        pool(threads).install(|| {
            let mut s = Scratch::default();
            let mut g = vec![f64::NAN; x.len()];
            let e = m.evaluate(&x, Some(&mut g), &mut s);
            let e_only = m.evaluate(&x, None, &mut s);
            // A second call reuses the scratch buffers.
            let mut g2 = vec![0.0; x.len()];
            let e2 = m.evaluate(&x, Some(&mut g2), &mut s);
            assert_eq!(bits(&g), bits(&g2), "{threads} threads: repeated evaluation differs");
            assert_eq!(e, e2);
            (e, e_only, g)
        })
    };
    let (e1, o1, g1) = run(1);
    let (e2, o2, g2) = run(2);
    assert!(e1.membrane > 0.0 && e1.bending > 0.0);
    for (a, b, what) in [
        (e1.membrane, e2.membrane, "membrane"),
        (e1.bending, e2.bending, "bending"),
        (o1.membrane, o2.membrane, "membrane (no gradient)"),
        (o1.bending, o2.bending, "bending (no gradient)"),
    ] {
        assert_eq!(a.to_bits(), b.to_bits(), "{what}: {a} (1 thread) vs {b} (2 threads)");
    }
    assert_eq!(bits(&g1), bits(&g2), "gradient differs between 1 and 2 threads");
    // And the chunked passes, four faces at a time (20 face chunks, so some vertices sum slots from two chunks),
    // agree with the term-by-term reference passes (one face at a time, no slots): energies and gradient.
    let mut gs = vec![0.0; x.len()];
    let mem = burgeon_engine::energy::membrane::energy(&m, &x, Some(&mut gs));
    let mut acc = burgeon_engine::energy::bending::Accumulators::default();
    let bend = burgeon_engine::energy::bending::energy(&m, &x, Some(&mut gs), &mut acc);
    assert!(bend > 0.0);
    for (a, b, what) in [
        (e2.membrane, mem, "membrane"),
        (e2.bending, bend, "bending"),
        (o2.membrane, mem, "membrane (no gradient)"),
        (o2.bending, bend, "bending (no gradient)"),
    ] {
        assert!((a - b).abs() <= 1e-12 * b, "{what}: chunked {a} vs reference {b}");
    }
    let scale = gs.iter().fold(0.0f64, |s, v| s.max(v.abs()));
    for (i, (a, b)) in g2.iter().zip(&gs).enumerate() {
        assert!((a - b).abs() <= 1e-12 * scale, "gradient {i}: chunked {a} vs reference {b} (scale {scale})");
    }
}

#[test]
fn hessian_gives_the_same_bits_on_one_and_two_threads() {
    let (m, x) = model();
    let pattern = HessianPattern::new(&m.topology);
    for mode in [HessianMode::Exact, HessianMode::Projected, HessianMode::GaussNewton] {
        let run = |threads: usize| {
            pool(threads).install(|| {
                let mut v = vec![f64::NAN; pattern.nnz()];
                let clamped = hessian::assemble_mode(&m, &x, mode, &pattern, &mut v);
                (clamped, v)
            })
        };
        let (c1, v1) = run(1);
        let (c2, v2) = run(2);
        assert!(v1.iter().any(|&v| v != 0.0), "{mode:?}: zero Hessian");
        assert_eq!(c1, c2, "{mode:?}: clamped counts differ");
        assert_eq!(bits(&v1), bits(&v2), "{mode:?}: Hessian differs between 1 and 2 threads");
    }
}
