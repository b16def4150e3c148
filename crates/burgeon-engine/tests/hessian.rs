//! Analytic Hessians: finite differences of the analytic gradients, symmetry, PSD projection, rigid motions and the
//! sparse assembly against the dense reference.

use crate::common::*;
use burgeon_engine::energy::hessian::{self, HessianMode, HessianPattern};
use burgeon_engine::energy::{EnergyModel, RestState, Topology, bending, membrane};
use burgeon_engine::material::Stiffness;

/// The hand-built meshes of `tests/energy.rs`: a jittered flat grid (obtuse triangles, a boundary), a curved open
/// patch, a closed sphere and a noisy sphere.
fn suite() -> Vec<(&'static str, Topology, Vec<f64>)> {
    base_suite()
}

/// Small meshes for the eigenvalue tests.
fn small_suite() -> Vec<(&'static str, Topology, Vec<f64>)> {
    let mut out = Vec::new();
    let (mut x, f) = grid(3, 0.3, 13);
    jitter(&mut x, 0.05, 17);
    out.push(("small curved patch", Topology::from_faces(x.len() / 3, &f), x));
    let (mut x, f) = octasphere(1);
    jitter(&mut x, 0.05, 19);
    out.push(("small noisy sphere", Topology::from_faces(x.len() / 3, &f), x));
    out
}

/// Like `crate::common::stressed` (rest lengths off by up to ±15 %, rest curvatures in ±0.5), but drawing again until no
/// rest triangle is near-degenerate (rest area at least a third of the current one): a rest triple that breaks the
/// triangle inequality gets the floor area and a huge inverse metric, whose single face would dominate every
/// relative check here.
fn stressed(topo: &Topology, x: &[f64], stiff: Stiffness, seed: u64) -> EnergyModel {
    let mut rng = Lcg(seed);
    let len = topo.edge_lengths(x);
    for _ in 0..10_000 {
        let rest_len: Vec<f64> = len.iter().map(|l| l * (1.0 + 0.15 * rng.sym())).collect();
        let rest_curv = (0..topo.vertex_count).map(|_| 0.5 * rng.sym()).collect();
        let m = EnergyModel::new(topo.clone(), &RestState { rest_len, rest_curv }, stiff);
        let ok = topo.faces.iter().zip(&m.rest_faces).all(|(f, r)| {
            let p = |i: usize| [x[3 * f[i] as usize], x[3 * f[i] as usize + 1], x[3 * f[i] as usize + 2]];
            let (a, b, c) = (p(0), p(1), p(2));
            let n = cross([b[0] - a[0], b[1] - a[1], b[2] - a[2]], [c[0] - a[0], c[1] - a[1], c[2] - a[2]]);
            r.area >= 0.5 * frob(&n) / 3.0
        });
        if ok {
            return m;
        }
    }
    panic!("no valid stressed rest state found");
}

fn membrane_only() -> Stiffness {
    Stiffness { k_bend: 0.0, ..stiffness() }
}

fn bending_only() -> Stiffness {
    Stiffness { lambda: 0.0, mu: 0.0, ..stiffness() }
}

fn gradient(m: &EnergyModel, x: &[f64]) -> Vec<f64> {
    let mut g = vec![0.0; x.len()];
    membrane::energy(m, x, Some(&mut g));
    let mut acc = bending::Accumulators::default();
    bending::energy(m, x, Some(&mut g), &mut acc);
    g
}

/// Central differences of the analytic gradient, `n × n` row-major (column `j` = `∂g/∂x_j`).
fn fd_hessian(m: &EnergyModel, x: &[f64], h: f64) -> Vec<f64> {
    let n = x.len();
    let mut out = vec![0.0; n * n];
    let mut xp = x.to_vec();
    for j in 0..n {
        xp[j] = x[j] + h;
        let gp = gradient(m, &xp);
        xp[j] = x[j] - h;
        let gm = gradient(m, &xp);
        xp[j] = x[j];
        for i in 0..n {
            out[i * n + j] = (gp[i] - gm[i]) / (2.0 * h);
        }
    }
    out
}

fn frob(a: &[f64]) -> f64 {
    a.iter().map(|v| v * v).sum::<f64>().sqrt()
}

fn rel_err(a: &[f64], b: &[f64]) -> f64 {
    let d: Vec<f64> = a.iter().zip(b).map(|(x, y)| x - y).collect();
    frob(&d) / frob(b)
}

/// Expands the lower-triangular CSC values of `p` to a dense symmetric matrix.
fn expand(p: &HessianPattern, values: &[f64]) -> Vec<f64> {
    let n = p.dim();
    let mut d = vec![0.0; n * n];
    for ((r, c), v) in p.entries().zip(values) {
        d[r * n + c] += v;
        if r != c {
            d[c * n + r] += v;
        }
    }
    d
}

fn mat_vec(a: &[f64], v: &[f64]) -> Vec<f64> {
    let n = v.len();
    (0..n).map(|i| (0..n).map(|j| a[i * n + j] * v[j]).sum()).collect()
}

fn eigenvalues(a: &[f64], n: usize) -> Vec<f64> {
    let mut a = a.to_vec();
    let mut v = vec![0.0; n * n];
    hessian::symmetric_eigen(&mut a, n, &mut v);
    (0..n).map(|i| a[i * n + i]).collect()
}

fn check_fd(stiff: Stiffness, what: &str, seed: u64) {
    for (name, topo, x) in suite() {
        let m = stressed(&topo, &x, stiff, seed);
        let h = hessian::dense_hessian(&m, &x, false);
        assert!(frob(&h) > 0.0, "{name}: {what} Hessian is zero");
        let fd = fd_hessian(&m, &x, 1e-6);
        let err = rel_err(&h, &fd);
        assert!(err < 1e-6, "{name}: {what} Hessian relative Frobenius error {err:e}");
    }
}

#[test]
fn hessians_with_non_uniform_rigidity_match_finite_differences() {
    for (what, stiff, seed) in
        [("membrane", membrane_only(), 52), ("bending", bending_only(), 53), ("total", stiffness(), 54)]
    {
        for (name, topo, x) in suite() {
            let m = with_rigidity(stressed(&topo, &x, stiff, seed), 9);
            let h = hessian::dense_hessian(&m, &x, false);
            let fd = fd_hessian(&m, &x, 1e-6);
            let err = rel_err(&h, &fd);
            assert!(err < 1e-6, "{name}: {what} Hessian with rigidity, relative Frobenius error {err:e}");
            let plain = hessian::dense_hessian(&EnergyModel { rigidity: Vec::new(), ..m.clone() }, &x, false);
            assert!(rel_err(&h, &plain) > 1e-3, "{name}: {what}: rigidity has no effect on the Hessian");
        }
    }
}

#[test]
fn every_hessian_mode_applies_the_rigidity() {
    // Uniform rigidity 2 doubles every mode's Hessian (the PSD projection commutes with a positive scale).
    for (name, topo, x) in small_suite() {
        let m = stressed(&topo, &x, stiffness(), 55);
        let doubled = EnergyModel { rigidity: vec![2.0; topo.vertex_count], ..m.clone() };
        let pattern = HessianPattern::new(&topo);
        for mode in [HessianMode::Exact, HessianMode::Projected, HessianMode::GaussNewton] {
            let (mut one, mut two) = (vec![0.0; pattern.nnz()], vec![0.0; pattern.nnz()]);
            hessian::assemble_mode(&m, &x, mode, &pattern, &mut one);
            hessian::assemble_mode(&doubled, &x, mode, &pattern, &mut two);
            let twice: Vec<f64> = one.iter().map(|v| 2.0 * v).collect();
            let err = rel_err(&two, &twice);
            assert!(err < 1e-12, "{name} {mode:?}: rigidity 2 vs twice the Hessian {err:e}");
        }
    }
    // Non-uniform rigidity: where no mode drops or clamps anything (membrane in tension, curvature at rest) every
    // mode equals the FD-checked exact Hessian.
    let (x0, f) = grid(4, 0.3, 23);
    let topo = Topology::from_faces(x0.len() / 3, &f);
    let m = with_rigidity(rest_at(&topo, &x0, stiffness()), 11);
    let pattern = HessianPattern::new(&topo);
    let stretched: Vec<f64> = x0.iter().map(|v| 1.2 * v).collect();
    let mut exact = vec![0.0; pattern.nnz()];
    let mut other = vec![0.0; pattern.nnz()];
    hessian::assemble_mode(&m, &stretched, HessianMode::Exact, &pattern, &mut exact);
    let plain = EnergyModel { rigidity: Vec::new(), ..m.clone() };
    hessian::assemble_mode(&plain, &stretched, HessianMode::Exact, &pattern, &mut other);
    assert!(rel_err(&exact, &other) > 1e-3, "tension: rigidity has no effect");
    for mode in [HessianMode::Projected, HessianMode::GaussNewton] {
        assert_eq!(hessian::assemble_mode(&m, &stretched, mode, &pattern, &mut other), 0);
        let err = rel_err(&other, &exact);
        assert!(err < 1e-10, "tension, flat, rigidity: {mode:?} vs Exact {err:e}");
    }
    for (name, topo, x) in suite() {
        let m = with_rigidity(rest_at(&topo, &x, bending_only()), 13);
        let exact = hessian::dense_hessian_mode(&m, &x, HessianMode::Exact);
        let gn = hessian::dense_hessian_mode(&m, &x, HessianMode::GaussNewton);
        let err = rel_err(&gn, &exact);
        assert!(err < 1e-10, "{name}: GaussNewton vs Exact at rest curvature with rigidity {err:e}");
    }
}

#[test]
fn membrane_hessian_matches_finite_differences() {
    check_fd(membrane_only(), "membrane", 42);
}

#[test]
fn bending_hessian_matches_finite_differences() {
    check_fd(bending_only(), "bending", 43);
}

#[test]
fn total_hessian_matches_finite_differences() {
    check_fd(stiffness(), "total", 44);
}

#[test]
fn hessian_is_symmetric() {
    for (name, topo, x) in suite() {
        let m = stressed(&topo, &x, stiffness(), 45);
        let n = x.len();
        for project in [false, true] {
            let h = hessian::dense_hessian(&m, &x, project);
            let scale = h.iter().fold(0.0f64, |s, v| s.max(v.abs()));
            for i in 0..n {
                for j in 0..i {
                    let (a, b) = (h[i * n + j], h[j * n + i]);
                    assert!((a - b).abs() <= 1e-13 * scale, "{name} (projected {project}): H[{i},{j}] {a} vs {b}");
                }
            }
        }
    }
}

#[test]
fn eigensolver_diagonalises() {
    let mut rng = Lcg(99);
    let n = 12;
    let mut a = vec![0.0; n * n];
    for i in 0..n {
        for j in 0..=i {
            let v = rng.sym();
            a[i * n + j] = v;
            a[j * n + i] = v;
        }
    }
    let mut d = a.clone();
    let mut v = vec![0.0; n * n];
    hessian::symmetric_eigen(&mut d, n, &mut v);
    // A V = V Λ and Vᵀ V = I.
    for i in 0..n {
        for k in 0..n {
            let av: f64 = (0..n).map(|j| a[i * n + j] * v[j * n + k]).sum();
            assert!((av - v[i * n + k] * d[k * n + k]).abs() < 1e-12, "A V ≠ V Λ at ({i}, {k})");
            let vv: f64 = (0..n).map(|j| v[j * n + i] * v[j * n + k]).sum();
            assert!((vv - if i == k { 1.0 } else { 0.0 }).abs() < 1e-12, "V not orthonormal at ({i}, {k})");
        }
    }
}

#[test]
fn projected_hessian_is_psd() {
    for (name, topo, x) in small_suite() {
        let m = stressed(&topo, &x, stiffness(), 46);
        let n = x.len();
        let unprojected = eigenvalues(&hessian::dense_hessian(&m, &x, false), n);
        let lo = unprojected.iter().fold(f64::INFINITY, |a, &b| a.min(b));
        assert!(lo < 0.0, "{name}: the stressed state should be indefinite (min eigenvalue {lo:e})");
        let pattern = HessianPattern::new(&topo);
        let mut values = vec![0.0; pattern.nnz()];
        let clamped = hessian::assemble(&m, &x, true, &pattern, &mut values);
        assert!(clamped > 0, "{name}: an indefinite stressed state must clamp some eigenvalue");
        let eig = eigenvalues(&hessian::dense_hessian(&m, &x, true), n);
        let scale = eig.iter().fold(0.0f64, |a, &b| a.max(b.abs()));
        let lo = eig.iter().fold(f64::INFINITY, |a, &b| a.min(b));
        assert!(lo >= -1e-10 * scale, "{name}: projected min eigenvalue {lo:e} (max |λ| {scale:e})");
    }
}

#[test]
fn projection_is_a_no_op_on_psd_blocks() {
    // A flat sheet stretched by 20 % from its rest state: the membrane is in tension (every face block PSD) and
    // the flat rest curvature is met (the bending blocks are the rank-one 2 k_b Ā ∇H ∇Hᵀ).
    let (x0, f) = grid(4, 0.3, 23);
    let topo = Topology::from_faces(x0.len() / 3, &f);
    let m = rest_at(&topo, &x0, stiffness());
    let pattern = HessianPattern::new(&topo);
    let stretched: Vec<f64> = x0.iter().map(|v| 1.2 * v).collect();
    let mut plain = vec![0.0; pattern.nnz()];
    let mut projected = vec![0.0; pattern.nnz()];
    assert_eq!(hessian::assemble(&m, &stretched, false, &pattern, &mut plain), 0);
    let clamped = hessian::assemble(&m, &stretched, true, &pattern, &mut projected);
    assert_eq!(clamped, 0, "tension: no block should need projection");
    assert_eq!(plain, projected, "tension: the projected Hessian must equal the unprojected one");
    // Compressed by 20 %, the in-plane compression makes the face blocks indefinite (buckling directions).
    let compressed: Vec<f64> = x0.iter().map(|v| 0.8 * v).collect();
    let clamped = hessian::assemble(&m, &compressed, true, &pattern, &mut projected);
    hessian::assemble(&m, &compressed, false, &pattern, &mut plain);
    assert!(clamped > 0, "compression: some block must be clamped");
    assert_ne!(plain, projected);
}

/// Infinitesimal rotation `ω × x_v` and translation `t` fields.
fn rigid_fields(x: &[f64]) -> Vec<(&'static str, Vec<f64>)> {
    let mut out = Vec::new();
    for (k, name) in ["translate x", "translate y", "translate z"].into_iter().enumerate() {
        out.push((name, (0..x.len()).map(|i| if i % 3 == k { 1.0 } else { 0.0 }).collect()));
    }
    for (k, name) in ["rotate x", "rotate y", "rotate z"].into_iter().enumerate() {
        let mut w = [0.0; 3];
        w[k] = 1.0;
        let r = x.chunks(3).flat_map(|p| cross(w, [p[0], p[1], p[2]])).collect();
        out.push((name, r));
    }
    out
}

fn cross(a: [f64; 3], b: [f64; 3]) -> [f64; 3] {
    [a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]]
}

#[test]
fn rigid_motions_are_null_at_rest_and_equivariant_when_stressed() {
    for (name, topo, x) in suite() {
        for (state, m) in
            [("rest", rest_at(&topo, &x, stiffness())), ("stressed", stressed(&topo, &x, stiffness(), 47))]
        {
            let h = hessian::dense_hessian(&m, &x, false);
            let g = gradient(&m, &x);
            let hscale = frob(&h);
            for (k, (field, v)) in rigid_fields(&x).into_iter().enumerate() {
                let hv = mat_vec(&h, &v);
                // Differentiating g(R x) = R g(x): H (ω × x) = ω × g, and H t = 0.
                let expect: Vec<f64> = if k < 3 {
                    vec![0.0; x.len()]
                } else {
                    let mut w = [0.0; 3];
                    w[k - 3] = 1.0;
                    g.chunks(3).flat_map(|gi| cross(w, [gi[0], gi[1], gi[2]])).collect()
                };
                let err = frob(&hv.iter().zip(&expect).map(|(a, b)| a - b).collect::<Vec<_>>());
                let tol = 1e-10 * hscale * frob(&v) + 1e-10 * frob(&g);
                assert!(err <= tol, "{name} ({state}), {field}: |H v − expected| = {err:e} (tol {tol:e})");
                if state == "rest" {
                    assert!(frob(&hv) <= tol, "{name} (rest), {field}: |H v| = {:e}", frob(&hv));
                }
            }
        }
    }
}

#[test]
fn sparse_assembly_equals_dense() {
    for (name, topo, x) in suite() {
        let m = stressed(&topo, &x, stiffness(), 48);
        let pattern = HessianPattern::new(&topo);
        let n = pattern.dim();
        assert_eq!(n, x.len());
        // Layout: lower triangle, rows sorted, diagonal first in every column.
        let (cp, ri) = (pattern.col_ptr(), pattern.row_idx());
        assert_eq!(cp.len(), n + 1);
        assert_eq!(cp[n], pattern.nnz());
        assert_eq!(pattern.entries().count(), pattern.nnz());
        for c in 0..n {
            let rows = &ri[cp[c]..cp[c + 1]];
            assert_eq!(rows.first(), Some(&c), "{name}: column {c} must start at its diagonal");
            assert!(rows.windows(2).all(|w| w[0] < w[1]), "{name}: column {c} rows not sorted");
        }
        let mut values = vec![f64::NAN; pattern.nnz()];
        for project in [false, true] {
            hessian::assemble(&m, &x, project, &pattern, &mut values);
            let sparse = expand(&pattern, &values);
            let dense = hessian::dense_hessian(&m, &x, project);
            let err = rel_err(&sparse, &dense);
            assert!(err < 1e-14, "{name} (projected {project}): sparse vs dense {err:e}");
            // Every non-zero of the dense matrix is in the pattern.
            for (i, (a, b)) in sparse.iter().zip(&dense).enumerate() {
                assert!(*b == 0.0 || *a != 0.0, "{name}: dense entry ({}, {}) outside the pattern", i / n, i % n);
            }
        }
    }
}

fn min_eig_ratio(h: &[f64], n: usize) -> (f64, f64) {
    let eig = eigenvalues(h, n);
    let scale = eig.iter().fold(0.0f64, |a, &b| a.max(b.abs()));
    (eig.iter().fold(f64::INFINITY, |a, &b| a.min(b)), scale)
}

#[test]
fn psd_modes_are_psd() {
    for (name, topo, x) in small_suite() {
        for (what, stiff) in [("total", stiffness()), ("membrane", membrane_only()), ("bending", bending_only())] {
            let m = stressed(&topo, &x, stiff, 46);
            let n = x.len();
            let pattern = HessianPattern::new(&topo);
            for mode in [HessianMode::Projected, HessianMode::GaussNewton] {
                let h = hessian::dense_hessian_mode(&m, &x, mode);
                let (lo, scale) = min_eig_ratio(&h, n);
                assert!(scale > 0.0, "{name} {what} {mode:?}: zero Hessian");
                assert!(lo >= -1e-10 * scale, "{name} {what} {mode:?}: min eigenvalue {lo:e} (max |λ| {scale:e})");
                // The sparse assembly agrees with the dense reference in every mode.
                let mut values = vec![f64::NAN; pattern.nnz()];
                hessian::assemble_mode(&m, &x, mode, &pattern, &mut values);
                let err = rel_err(&expand(&pattern, &values), &h);
                assert!(err < 1e-14, "{name} {what} {mode:?}: sparse vs dense {err:e}");
            }
        }
    }
}

#[test]
fn psd_modes_equal_exact_without_projection() {
    // The stretched flat sheet of `projection_is_a_no_op_on_psd_blocks`: membrane in tension (S positive definite)
    // and H = H̄ = 0, so neither mode has anything to clamp or drop.
    let (x0, f) = grid(4, 0.3, 23);
    let topo = Topology::from_faces(x0.len() / 3, &f);
    let m = rest_at(&topo, &x0, stiffness());
    let pattern = HessianPattern::new(&topo);
    let stretched: Vec<f64> = x0.iter().map(|v| 1.2 * v).collect();
    let mut exact = vec![0.0; pattern.nnz()];
    let mut other = vec![0.0; pattern.nnz()];
    assert_eq!(hessian::assemble_mode(&m, &stretched, HessianMode::Exact, &pattern, &mut exact), 0);
    assert_eq!(hessian::assemble_mode(&m, &stretched, HessianMode::Projected, &pattern, &mut other), 0);
    assert_eq!(exact, other, "tension: Projected must equal Exact");
    assert_eq!(hessian::assemble_mode(&m, &stretched, HessianMode::GaussNewton, &pattern, &mut other), 0);
    let err = rel_err(&other, &exact);
    assert!(err < 1e-10, "tension, flat: GaussNewton vs Exact {err:e}");
    // Compressed, the Gauss–Newton membrane clamps the stress term.
    let compressed: Vec<f64> = x0.iter().map(|v| 0.8 * v).collect();
    assert!(hessian::assemble_mode(&m, &compressed, HessianMode::GaussNewton, &pattern, &mut other) > 0);
}

#[test]
fn gauss_newton_equals_exact_where_curvature_is_at_rest() {
    // At `rest_at` every vertex has H = H̄ (the curvature term (H − H̄) ∇²H vanishes) and the membrane is unstrained
    // (stress term zero): the Gauss–Newton Hessian is exact, while the unprojected Hessian is not rank one.
    for (name, topo, x) in suite() {
        for (what, stiff) in [("bending", bending_only()), ("total", stiffness())] {
            let m = rest_at(&topo, &x, stiff);
            let exact = hessian::dense_hessian_mode(&m, &x, HessianMode::Exact);
            let gn = hessian::dense_hessian_mode(&m, &x, HessianMode::GaussNewton);
            let err = rel_err(&gn, &exact);
            assert!(frob(&exact) > 0.0, "{name} {what}: zero Hessian");
            assert!(err < 1e-10, "{name} {what}: GaussNewton vs Exact at rest curvature {err:e}");
        }
        // Away from it they differ (the mode does drop something).
        let m = stressed(&topo, &x, bending_only(), 49);
        let exact = hessian::dense_hessian_mode(&m, &x, HessianMode::Exact);
        let gn = hessian::dense_hessian_mode(&m, &x, HessianMode::GaussNewton);
        assert!(rel_err(&gn, &exact) > 1e-6, "{name}: stressed GaussNewton should differ from Exact");
    }
}

#[test]
fn projected_membrane_block_is_the_exact_projection() {
    // One triangle (all corners on the boundary: no bending), rest lengths scaled anisotropically so that the stress
    // matrix is indefinite or negative definite: the projected block must be V max(Λ, 0) Vᵀ of the exact 9×9 block.
    let x = vec![0.0, 0.0, 0.0, 1.0, 0.1, 0.0, 0.3, 0.9, 0.2];
    let topo = Topology::from_faces(3, &[[0, 1, 2]]);
    let len = topo.edge_lengths(&x);
    for scales in [[1.3, 0.9, 1.0], [0.8, 1.25, 1.1], [1.2, 1.2, 1.2], [0.9, 0.95, 1.3]] {
        let rest_len = len.iter().zip(scales).map(|(l, s)| l * s).collect();
        let m = EnergyModel::new(topo.clone(), &RestState { rest_len, rest_curv: vec![0.0; 3] }, membrane_only());
        let exact = hessian::dense_hessian(&m, &x, false);
        let mut a = exact.clone();
        let mut v = vec![0.0; 81];
        hessian::symmetric_eigen(&mut a, 9, &mut v);
        let lam: Vec<f64> = (0..9).map(|i| a[i * 9 + i]).collect();
        let reference: Vec<f64> = (0..81)
            .map(|rc| {
                (0..9).filter(|&i| lam[i] > 0.0).map(|i| lam[i] * v[(rc / 9) * 9 + i] * v[(rc % 9) * 9 + i]).sum()
            })
            .collect();
        let projected = hessian::dense_hessian(&m, &x, true);
        assert!(lam.iter().any(|&l| l < -1e-8), "{scales:?}: the block should be indefinite");
        let err = rel_err(&projected, &reference);
        assert!(err < 1e-10, "{scales:?}: projected vs reference projection {err:e}");
    }
}

#[test]
fn one_ring_pattern_adds_a_psd_lumping_and_stays_psd() {
    for (name, topo, x) in small_suite() {
        let full = HessianPattern::new(&topo);
        let ring = HessianPattern::one_ring(&topo);
        assert!(ring.nnz() < full.nnz(), "{name}: the one-ring pattern must be smaller");
        for mode in [HessianMode::Projected, HessianMode::GaussNewton] {
            let m = with_rigidity(stressed(&topo, &x, stiffness(), 58), 15);
            let n = x.len();
            let mut v = vec![f64::NAN; full.nnz()];
            hessian::assemble_mode(&m, &x, mode, &full, &mut v);
            let exact = expand(&full, &v);
            let mut w = vec![f64::NAN; ring.nnz()];
            hessian::assemble_mode(&m, &x, mode, &ring, &mut w);
            let lumped = expand(&ring, &w);
            // Only edge-sharing vertex pairs are stored.
            for (r, c) in ring.entries() {
                let (i, j) = ((r / 3) as u32, (c / 3) as u32);
                assert!(i == j || topo.edges.iter().any(|e| *e == [i.min(j), i.max(j)]), "{name}: ({i}, {j})");
            }
            let (lo, scale) = min_eig_ratio(&lumped, n);
            assert!(lo >= -1e-10 * scale, "{name} {mode:?}: one-ring matrix min eigenvalue {lo:e}");
            let diff: Vec<f64> = lumped.iter().zip(&exact).map(|(a, b)| a - b).collect();
            let (lo, _) = min_eig_ratio(&diff, n);
            assert!(lo >= -1e-10 * scale, "{name} {mode:?}: lumped − exact min eigenvalue {lo:e}");
            // The lumping acts on differences to the stencil's centre: like the exact Hessian, the one-ring matrix
            // does not resist a translation (lumped onto the diagonals, it would: a stiffness for the smooth modes
            // that grows as the mesh is refined).
            for axis in 0..3 {
                let t: Vec<f64> = (0..n).map(|i| if i % 3 == axis { 1.0 } else { 0.0 }).collect();
                for (what, m) in [("exact", &exact), ("one-ring", &lumped)] {
                    let r = mat_vec(m, &t).iter().map(|v| v * v).sum::<f64>().sqrt();
                    assert!(r <= 1e-9 * scale, "{name} {mode:?}: the {what} matrix resists translation {axis}: {r:e}");
                }
            }
            assert!(rel_err(&lumped, &exact) > 1e-6, "{name} {mode:?}: nothing was lumped");
        }
    }
}

#[test]
fn saturating_pressure_hessian_matches_finite_differences_and_is_psd() {
    use burgeon_engine::energy::pressure::{PressureLoad, Side};
    for (name, topo, x) in suite() {
        let rest_len = topo.edge_lengths(&x).into_iter().map(|l| 1.1 * l).collect();
        let mut m = EnergyModel::new(
            topo.clone(),
            &RestState { rest_len, rest_curv: vec![0.0; topo.vertex_count] },
            stiffness(),
        );
        let mut anchor = x.clone();
        jitter(&mut anchor, 0.01, 21);
        let pattern = HessianPattern::new(&topo);
        let mut elastic = vec![0.0; pattern.nnz()];
        hessian::assemble(&m, &x, false, &pattern, &mut elastic);
        for travel in [0.1, 0.01, 0.003] {
            let mut load = PressureLoad::compute(&m, &anchor, 0.7, Side::Outward).with_travel(Some(travel));
            load.anchor = anchor.clone();
            let n = x.len();
            // Central differences of the pressure gradient alone.
            let grad = |y: &[f64]| {
                let mut g = vec![0.0; n];
                load.energy(y, Some(&mut g));
                g
            };
            let mut fd = vec![0.0; n * n];
            let mut xp = x.clone();
            let h = 1e-7;
            for j in 0..n {
                xp[j] = x[j] + h;
                let gp = grad(&xp);
                xp[j] = x[j] - h;
                let gm = grad(&xp);
                xp[j] = x[j];
                for i in 0..n {
                    fd[i * n + j] = (gp[i] - gm[i]) / (2.0 * h);
                }
            }
            m.pressure = Some(load);
            let mut values = vec![0.0; pattern.nnz()];
            hessian::assemble(&m, &x, false, &pattern, &mut values);
            let part: Vec<f64> = values.iter().zip(&elastic).map(|(a, b)| a - b).collect();
            let dense = expand(&pattern, &part);
            assert!(frob(&dense) > 0.0, "{name}: L = {travel}: no vertex in the saturating regime");
            let err = rel_err(&dense, &fd);
            assert!(err < 1e-5, "{name}: L = {travel}: pressure Hessian relative error {err:e}");
            // The term couples no two vertices: PSD means every 3×3 diagonal block is.
            let load = m.pressure.take().expect("load");
            for v in 0..topo.vertex_count {
                let b = load.vertex_hessian(&x, v);
                let block = [b[0], b[1], b[2], b[1], b[3], b[4], b[2], b[4], b[5]];
                let eig = eigenvalues(&block, 3);
                let top = eig.iter().fold(0.0_f64, |a, e| a.max(e.abs()));
                assert!(eig.iter().all(|e| *e >= -1e-12 * top), "{name}: L = {travel}: vertex {v} block {eig:?}");
            }
        }
    }
}
