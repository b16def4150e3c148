//! Energy kernels: finite-difference gradients, invariants, the CST patch test and closed-form curvature.

use crate::common::*;
use burgeon_engine::energy::{EnergyModel, RestState, Scratch, Topology, bending, membrane};
use burgeon_engine::material::Stiffness;

/// The suite of test meshes: the shared hand-built ones (jittered grid with obtuse triangles and a boundary,
/// curved patch, sphere, noisy sphere) and the built-in shapes.
fn suite() -> Vec<(&'static str, Topology, Vec<f64>)> {
    let mut out = base_suite();
    // The built-in shapes, through the half-edge mesh's own connectivity.
    let shapes = [
        ("icosphere", burgeon_mesh::shapes::icosphere(1.3, 2)),
        ("disk", burgeon_mesh::shapes::disk(0.8, 4)),
        ("cylinder", burgeon_mesh::shapes::cylinder(0.5, 1.2, 12, 5)),
        ("triangle", burgeon_mesh::shapes::triangle(1.0, 5)),
    ];
    for (k, (name, mesh)) in shapes.into_iter().enumerate() {
        let mesh = mesh.expect("shape");
        let mut x: Vec<f64> = mesh.positions()[..mesh.vertex_count()].iter().flat_map(|p| p.to_array()).collect();
        jitter(&mut x, 0.02, 100 + k as u64);
        out.push((name, Topology::from_mesh(&mesh), x));
    }
    out
}

fn has_obtuse(topo: &Topology, x: &[f64]) -> bool {
    topo.faces.iter().any(|f| {
        (0..3).any(|i| {
            let p = |k: usize| {
                let v = f[(i + k) % 3] as usize * 3;
                [x[v], x[v + 1], x[v + 2]]
            };
            let (a, b, c) = (p(0), p(1), p(2));
            let u = [b[0] - a[0], b[1] - a[1], b[2] - a[2]];
            let w = [c[0] - a[0], c[1] - a[1], c[2] - a[2]];
            u[0] * w[0] + u[1] * w[1] + u[2] * w[2] < 0.0
        })
    })
}

type Term = fn(&EnergyModel, &[f64], Option<&mut [f64]>, &mut Scratch) -> f64;

fn membrane_term(m: &EnergyModel, x: &[f64], g: Option<&mut [f64]>, _: &mut Scratch) -> f64 {
    membrane::energy(m, x, g)
}
fn bending_term(m: &EnergyModel, x: &[f64], g: Option<&mut [f64]>, s: &mut Scratch) -> f64 {
    let mut acc = bending::Accumulators::default();
    let _ = s;
    bending::energy(m, x, g, &mut acc)
}
fn total_term(m: &EnergyModel, x: &[f64], g: Option<&mut [f64]>, s: &mut Scratch) -> f64 {
    m.evaluate(x, g, s).total()
}

/// Relative error ‖g_fd − g‖ / ‖g‖ of the analytic gradient against central differences.
fn fd_error(m: &EnergyModel, x: &[f64], term: Term) -> f64 {
    let mut s = Scratch::default();
    let mut g = vec![0.0; x.len()];
    term(m, x, Some(&mut g), &mut s);
    let h = 1e-6;
    let mut xp = x.to_vec();
    let mut num = 0.0;
    let mut den = 0.0;
    for i in 0..x.len() {
        let x0 = xp[i];
        xp[i] = x0 + h;
        let ep = term(m, &xp, None, &mut s);
        xp[i] = x0 - h;
        let em = term(m, &xp, None, &mut s);
        xp[i] = x0;
        let fd = (ep - em) / (2.0 * h);
        num += (fd - g[i]) * (fd - g[i]);
        den += g[i] * g[i];
    }
    (num / den).sqrt()
}

#[test]
fn suite_includes_obtuse_triangles() {
    let s = suite();
    assert!(has_obtuse(&s[0].1, &s[0].2), "the jittered grid must contain obtuse triangles");
    assert!(has_obtuse(&s[3].1, &s[3].2), "the noisy sphere must contain obtuse triangles");
}

#[test]
fn membrane_gradient_matches_finite_differences() {
    for (name, topo, x) in suite() {
        let m = stressed(&topo, &x, stiffness(), 42);
        let err = fd_error(&m, &x, membrane_term);
        assert!(err < 1e-6, "{name}: membrane gradient relative error {err:e}");
    }
}

#[test]
fn bending_gradient_matches_finite_differences() {
    for (name, topo, x) in suite() {
        let m = stressed(&topo, &x, stiffness(), 43);
        let err = fd_error(&m, &x, bending_term);
        assert!(err < 1e-6, "{name}: bending gradient relative error {err:e}");
    }
}

#[test]
fn gradients_with_non_uniform_rigidity_match_finite_differences() {
    for (name, topo, x) in suite() {
        let m = with_rigidity(stressed(&topo, &x, stiffness(), 46), 7);
        for (what, term) in
            [("membrane", membrane_term as Term), ("bending", bending_term as Term), ("total", total_term as Term)]
        {
            let err = fd_error(&m, &x, term);
            assert!(err < 1e-6, "{name}: {what} gradient with rigidity, relative error {err:e}");
        }
        // The rigidity does change the energy and the forces.
        let mut s = Scratch::default();
        let (mut g0, mut g1) = (vec![0.0; x.len()], vec![0.0; x.len()]);
        let plain = EnergyModel { rigidity: Vec::new(), ..m.clone() };
        let e0 = plain.evaluate(&x, Some(&mut g0), &mut s);
        let e1 = m.evaluate(&x, Some(&mut g1), &mut s);
        assert!(e0.membrane != e1.membrane && g0 != g1, "{name}: rigidity has no effect");
        if e0.bending > 0.0 {
            assert!(e0.bending != e1.bending, "{name}: rigidity has no effect on bending");
        }
    }
}

#[test]
fn doubling_rigidity_doubles_membrane_and_bending_energy_exactly() {
    for (name, topo, x) in suite() {
        let m = stressed(&topo, &x, stiffness(), 47);
        let mut s = Scratch::default();
        let (mut g1, mut g2, mut g_ones) = (vec![0.0; x.len()], vec![0.0; x.len()], vec![0.0; x.len()]);
        let e1 = m.evaluate(&x, Some(&mut g1), &mut s);
        let ones = EnergyModel { rigidity: vec![1.0; topo.vertex_count], ..m.clone() };
        let e_ones = ones.evaluate(&x, Some(&mut g_ones), &mut s);
        assert_eq!((e_ones, &g_ones), (e1, &g1), "{name}: rigidity 1 everywhere must equal no rigidity");
        let doubled = EnergyModel { rigidity: vec![2.0; topo.vertex_count], ..m.clone() };
        let e2 = doubled.evaluate(&x, Some(&mut g2), &mut s);
        assert!(e1.membrane > 0.0, "{name}: no membrane energy");
        assert_eq!(e2.membrane, 2.0 * e1.membrane, "{name}: membrane");
        assert_eq!(e2.bending, 2.0 * e1.bending, "{name}: bending");
        assert_eq!(e2.pressure, e1.pressure, "{name}: pressure");
        for (i, (a, b)) in g2.iter().zip(&g1).enumerate() {
            assert_eq!(*a, 2.0 * b, "{name}: gradient entry {i}");
        }
    }
}

#[test]
fn pressure_gradient_matches_finite_differences() {
    use burgeon_engine::energy::pressure::{PressureLoad, Side};
    for (name, topo, x) in suite() {
        // Compressed rest state (rest lengths 10 % long) so the load is non-zero.
        let rest_len = topo.edge_lengths(&x).into_iter().map(|l| 1.1 * l).collect();
        let rest = RestState { rest_len, rest_curv: vec![0.0; topo.vertex_count] };
        let mut m = EnergyModel::new(topo.clone(), &rest, stiffness());
        let mut anchor = x.clone();
        jitter(&mut anchor, 0.01, 9);
        let mut load = PressureLoad::compute(&m, &anchor, 0.7, Side::Outward);
        assert!(load.force.iter().any(|f| f.abs() > 0.0), "{name}: compression must give a load");
        load.anchor = anchor;
        m.pressure = Some(load);
        let err = fd_error(&m, &x, |m, x, g, _| m.pressure.as_ref().map_or(0.0, |p| p.energy(x, g)));
        assert!(err < 1e-6, "{name}: pressure gradient relative error {err:e}");
        let err = fd_error(&m, &x, total_term);
        assert!(err < 1e-6, "{name}: total gradient relative error {err:e}");
        // The saturating load: travels of 0.001 to 0.1 against the jitter of 0.01 put vertices on both sides of
        // the anchor and well into the saturated regime.
        for travel in [0.1, 0.01, 0.001] {
            m.pressure = m.pressure.take().map(|p| p.with_travel(Some(travel)));
            let err = fd_error(&m, &x, |m, x, g, _| m.pressure.as_ref().map_or(0.0, |p| p.energy(x, g)));
            assert!(err < 1e-6, "{name}: saturating (L = {travel}) pressure gradient relative error {err:e}");
            let err = fd_error(&m, &x, total_term);
            assert!(err < 1e-6, "{name}: total gradient with L = {travel}: relative error {err:e}");
        }
    }
}

#[test]
fn saturating_pressure_is_the_linear_load_near_the_anchor_and_bounded_below() {
    use burgeon_engine::energy::pressure::{PressureLoad, Side};
    for (name, topo, x) in suite() {
        let rest_len = topo.edge_lengths(&x).into_iter().map(|l| 1.1 * l).collect();
        let m = EnergyModel::new(
            topo.clone(),
            &RestState { rest_len, rest_curv: vec![0.0; topo.vertex_count] },
            stiffness(),
        );
        let linear = PressureLoad::compute(&m, &x, 0.7, Side::Outward);
        let travel = 0.05;
        let saturating = linear.clone().with_travel(Some(travel));
        let work_cap: f64 =
            linear.force.chunks(3).map(|f| (f[0] * f[0] + f[1] * f[1] + f[2] * f[2]).sqrt()).sum::<f64>() * travel;
        assert!(work_cap > 0.0, "{name}: no load");
        // Moved by ε along the load (d_v = ε m_v): 0 ≤ d − L tanh(d / L) ≤ d³ / (3 L²), so the saturating term
        // sits above the linear one by at most Σ m_v d_v³ / (3 L²): they agree to third order.
        let along = |s: f64| -> Vec<f64> { x.iter().zip(&linear.force).map(|(xi, fi)| xi + s * fi).collect() };
        let mags: Vec<f64> = linear.force.chunks(3).map(|f| (f[0] * f[0] + f[1] * f[1] + f[2] * f[2]).sqrt()).collect();
        for eps in [1e-4, 1e-3] {
            let y = along(eps);
            let (el, es) = (linear.energy(&y, None), saturating.energy(&y, None));
            let third: f64 = mags.iter().map(|m| m * (eps * m).powi(3) / (3.0 * travel * travel)).sum();
            let round = 1e-12 * el.abs();
            assert!(el < 0.0 && es < 0.0, "{name}: moving along the load must release energy");
            assert!(
                es - el >= -round && es - el <= third + round,
                "{name}: ε = {eps}: linear {el:e}, saturating {es:e}, third-order bound {third:e}"
            );
            // Backwards (d < 0) the two are the same term.
            let y = along(-eps);
            let (el, es) = (linear.energy(&y, None), saturating.energy(&y, None));
            assert!((el - es).abs() <= 1e-12 * el.abs(), "{name}: backwards: {el:e} vs {es:e}");
        }
        // Far along the load the linear term falls without bound; the saturating one stays above −Σ m L.
        for s in [1.0, 100.0, 1e6] {
            let y = along(s);
            let es = saturating.energy(&y, None);
            assert!(es >= -work_cap * (1.0 + 1e-12), "{name}: E = {es} below the cap −{work_cap}");
            assert!(linear.energy(&y, None) < es, "{name}: the linear load should release more");
        }
        assert!(saturating.energy(&along(1e6), None) < -0.999 * work_cap, "{name}: the cap is reached far out");
    }
}

fn rotate(x: &[f64], axis: [f64; 3], angle: f64, t: [f64; 3]) -> Vec<f64> {
    let l = (axis[0] * axis[0] + axis[1] * axis[1] + axis[2] * axis[2]).sqrt();
    let k = [axis[0] / l, axis[1] / l, axis[2] / l];
    let (s, c) = angle.sin_cos();
    x.chunks(3)
        .flat_map(|p| {
            let kxp = [k[1] * p[2] - k[2] * p[1], k[2] * p[0] - k[0] * p[2], k[0] * p[1] - k[1] * p[0]];
            let kp = k[0] * p[0] + k[1] * p[1] + k[2] * p[2];
            (0..3).map(move |i| p[i] * c + kxp[i] * s + k[i] * kp * (1.0 - c) + t[i])
        })
        .collect()
}

#[test]
fn elastic_energy_is_invariant_under_rigid_motions() {
    for (name, topo, x) in suite() {
        let m = stressed(&topo, &x, stiffness(), 44);
        let mut s = Scratch::default();
        let e0 = m.evaluate(&x, None, &mut s);
        for (axis, angle, t) in [([1.0, 2.0, 3.0], 0.7, [0.3, -2.0, 5.0]), ([0.0, 1.0, 0.0], 2.9, [0.0; 3])] {
            let y = rotate(&x, axis, angle, t);
            let e1 = m.evaluate(&y, None, &mut s);
            for (a, b, what) in [(e0.membrane, e1.membrane, "membrane"), (e0.bending, e1.bending, "bending")] {
                assert!((a - b).abs() <= 1e-10 * a.abs().max(1e-300), "{name}: {what} {a} vs {b}");
            }
        }
    }
}

#[test]
fn elastic_forces_have_zero_net_force_and_torque() {
    for (name, topo, x) in suite() {
        let m = stressed(&topo, &x, stiffness(), 45);
        let mut s = Scratch::default();
        let mut g = vec![0.0; x.len()];
        m.evaluate(&x, Some(&mut g), &mut s);
        let scale: f64 = g.iter().map(|v| v.abs()).sum();
        let mut f = [0.0; 3];
        let mut tq = [0.0; 3];
        for (p, gi) in x.chunks(3).zip(g.chunks(3)) {
            for k in 0..3 {
                f[k] += gi[k];
            }
            tq[0] += p[1] * gi[2] - p[2] * gi[1];
            tq[1] += p[2] * gi[0] - p[0] * gi[2];
            tq[2] += p[0] * gi[1] - p[1] * gi[0];
        }
        for k in 0..3 {
            assert!(f[k].abs() < 1e-10 * scale, "{name}: net force {f:?} (scale {scale})");
            assert!(tq[k].abs() < 1e-10 * scale, "{name}: net torque {tq:?} (scale {scale})");
        }
    }
}

#[test]
fn rest_state_has_zero_energy_and_gradient() {
    for (name, topo, x) in suite() {
        let m = rest_at(&topo, &x, stiffness());
        let mut s = Scratch::default();
        let mut g = vec![0.0; x.len()];
        let e = m.evaluate(&x, Some(&mut g), &mut s);
        // Compare with the energy and force scale of a 1 % stretch.
        let stretched: Vec<f64> = x.iter().map(|v| v * 1.01).collect();
        let mut g1 = vec![0.0; x.len()];
        let e1 = m.evaluate(&stretched, Some(&mut g1), &mut s);
        assert!(e.total().abs() < 1e-12 * e1.total(), "{name}: rest energy {e:?} vs {e1:?}");
        let ref_norm = g1.iter().map(|v| v * v).sum::<f64>().sqrt();
        let norm = g.iter().map(|v| v * v).sum::<f64>().sqrt();
        assert!(norm < 1e-10 * ref_norm, "{name}: rest gradient {norm:e} vs {ref_norm:e}");
    }
}

fn patch_energy(lambda: f64, mu: f64, map: impl Fn(f64, f64) -> [f64; 3]) -> (f64, f64) {
    let (x0, f) = grid(6, 0.3, 21);
    let topo = Topology::from_faces(x0.len() / 3, &f);
    let stiff = Stiffness { lambda, mu, k_bend: 0.0 };
    let m = rest_at(&topo, &x0, stiff);
    let x: Vec<f64> = x0.chunks(3).flat_map(|p| map(p[0], p[2])).collect();
    let area: f64 = m.rest_faces.iter().map(|r| r.area).sum();
    (membrane::energy(&m, &x, None), area)
}

#[test]
fn cst_patch_test_uniaxial_and_equibiaxial() {
    let (lambda, mu) = (0.6, 1.7);
    for s in [0.8, 1.1, 1.5] {
        let (e, area) = patch_energy(lambda, mu, |x, z| [s * x, 0.0, z]);
        let w = (lambda / 2.0 + mu) * (s * s - 1.0) * (s * s - 1.0) / 4.0;
        assert!((e - area * w).abs() < 1e-12 * (area * w), "uniaxial {s}: {e} vs {}", area * w);
        let (e, area) = patch_energy(lambda, mu, |x, z| [s * x, 0.0, s * z]);
        let w = (lambda + mu) * (s * s - 1.0) * (s * s - 1.0) / 2.0;
        assert!((e - area * w).abs() < 1e-12 * (area * w), "equibiaxial {s}: {e} vs {}", area * w);
    }
    // Simple shear γ: W = λγ⁴/8 + μ(γ²/2 + γ⁴/4).
    let g = 0.3;
    let (e, area) = patch_energy(lambda, mu, |x, z| [x + g * z, 0.0, z]);
    let w = lambda * g.powi(4) / 8.0 + mu * (g * g / 2.0 + g.powi(4) / 4.0);
    assert!((e - area * w).abs() < 1e-12 * (area * w), "shear: {e} vs {}", area * w);
    // Rigid rotation of the patch out of its plane: no energy.
    let (e, area) = patch_energy(lambda, mu, |x, z| [0.6 * x, 0.8 * x, z]);
    assert!(e.abs() < 1e-14 * area * mu, "rigid rotation energy {e}");
}

#[test]
fn mean_curvature_of_a_sphere_and_its_scaling() {
    let (x, f) = octasphere(4);
    let topo = Topology::from_faces(x.len() / 3, &f);
    let m = rest_at(&topo, &x, stiffness());
    let mut acc = bending::Accumulators::default();
    let (h, a) = bending::curvature_and_area(&m, &x, &mut acc);
    let total: f64 = a.iter().sum();
    assert!((total - 4.0 * std::f64::consts::PI).abs() < 0.02 * 4.0 * std::f64::consts::PI);
    for (v, hv) in h.iter().enumerate() {
        assert!((hv - 1.0).abs() < 0.05, "vertex {v}: H = {hv}");
    }
    let x2: Vec<f64> = x.iter().map(|v| 2.5 * v).collect();
    let (h2, a2) = bending::curvature_and_area(&m, &x2, &mut acc);
    for v in 0..h.len() {
        assert!((h2[v] * 2.5 - h[v]).abs() < 1e-12);
        assert!((a2[v] - 6.25 * a[v]).abs() < 1e-12 * a2[v]);
    }
}

#[test]
fn boundary_vertices_are_excluded_from_bending() {
    let (mut x, f) = grid(4, 0.0, 1);
    let topo = Topology::from_faces(x.len() / 3, &f);
    let m = rest_at(&topo, &x, stiffness());
    // Lift one boundary corner only slightly: the energy comes only from interior vertices near it.
    x[1] = 0.05;
    let mut acc = bending::Accumulators::default();
    let e = bending::energy(&m, &x, None, &mut acc);
    // Lifting a corner whose only neighbours are boundary vertices gives zero bending energy.
    assert!(topo.boundary[0]);
    let interior_neighbour = topo
        .edges
        .iter()
        .any(|e| (e[0] == 0 && !topo.boundary[e[1] as usize]) || (e[1] == 0 && !topo.boundary[e[0] as usize]));
    if interior_neighbour {
        assert!(e > 0.0);
    } else {
        assert!(e.abs() < 1e-20, "corner has only boundary neighbours, energy {e}");
    }
}
