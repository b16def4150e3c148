//! Reusable buffers for [`minimize`](fn@crate::minimize).

/// Scratch memory for [`minimize`](fn@crate::minimize): gradients, search
/// direction, line-search trial points and the L-BFGS correction pairs.
///
/// Buffers grow to the largest dimension (and L-BFGS memory) seen and are
/// never shrunk, so repeated solves — the growth simulation relaxes the mesh
/// after every growth step — allocate nothing after the first one of a given
/// size. One workspace may serve problems of different dimensions in turn;
/// it carries no state between solves.
#[derive(Clone, Debug, Default)]
pub struct Workspace {
    /// Gradient at the current iterate.
    pub(crate) g: Vec<f64>,
    /// Gradient at the previous iterate (nonlinear CG).
    pub(crate) g_prev: Vec<f64>,
    /// Search direction (also the L-BFGS two-loop work vector).
    pub(crate) d: Vec<f64>,
    /// Last line-search trial point and its gradient.
    pub(crate) trial_x: Vec<f64>,
    pub(crate) trial_g: Vec<f64>,
    /// Lowest-energy line-search trial point and its gradient.
    pub(crate) best_x: Vec<f64>,
    pub(crate) best_g: Vec<f64>,
    /// L-BFGS pairs, `memory` rows of `n`, used as a ring buffer.
    pub(crate) s: Vec<f64>,
    pub(crate) y: Vec<f64>,
    /// `1 / s_i·y_i` per pair and the two-loop coefficients.
    pub(crate) rho: Vec<f64>,
    pub(crate) coef: Vec<f64>,
    dimension: usize,
}

impl Workspace {
    /// An empty workspace; buffers are sized by the first solve.
    pub fn new() -> Self {
        Self::default()
    }

    /// A workspace already sized for dimension `n` with `memory` L-BFGS
    /// pairs, so that even the first solve of that size allocates nothing.
    pub fn with_capacity(n: usize, memory: usize) -> Self {
        let mut w = Self::new();
        w.prepare(n, memory);
        w
    }

    /// Dimension of the last solve (or of [`with_capacity`](Self::with_capacity)).
    pub fn dimension(&self) -> usize {
        self.dimension
    }

    /// Sizes every buffer for dimension `n` and `memory` pairs. `Vec::resize`
    /// only reallocates beyond the current capacity.
    pub(crate) fn prepare(&mut self, n: usize, memory: usize) {
        for v in [
            &mut self.g,
            &mut self.g_prev,
            &mut self.d,
            &mut self.trial_x,
            &mut self.trial_g,
            &mut self.best_x,
            &mut self.best_g,
        ] {
            v.resize(n, 0.0);
        }
        let pairs = n.saturating_mul(memory);
        self.s.resize(pairs, 0.0);
        self.y.resize(pairs, 0.0);
        self.rho.resize(memory, 0.0);
        self.coef.resize(memory, 0.0);
        self.dimension = n;
    }
}
