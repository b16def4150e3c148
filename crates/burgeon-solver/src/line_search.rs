//! Strong-Wolfe line search: bracketing followed by zoom with safeguarded
//! cubic interpolation (Nocedal & Wright, *Numerical Optimization*, 2nd ed.,
//! Algorithms 3.5 and 3.6).

use crate::LineSearchOptions;

/// A one-dimensional restriction `φ(α) = E(x + α d)` seen by the line search.
///
/// Implemented for every `FnMut(f64) -> (f64, f64)` closure returning
/// `(φ(α), φ'(α))`, so the search can be driven directly on a 1-D function.
pub trait LineFunction {
    /// Evaluates `(φ(α), φ'(α))` at `alpha > 0`. Non-finite values are
    /// allowed and mean "step too long".
    fn evaluate(&mut self, alpha: f64) -> (f64, f64);

    /// Called right after an [`evaluate`](Self::evaluate) whose value is the
    /// lowest finite value seen so far in this search and below `φ(0)`.
    /// Lets an implementation keep that point (the fallback of
    /// [`LineSearchStatus::Decrease`]) without re-evaluating it.
    fn record_best(&mut self) {}
}

impl<F: FnMut(f64) -> (f64, f64)> LineFunction for F {
    fn evaluate(&mut self, alpha: f64) -> (f64, f64) {
        self(alpha)
    }
}

/// How a line search ended.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum LineSearchStatus {
    /// Both strong Wolfe conditions hold at the returned step, which is the
    /// last point evaluated.
    StrongWolfe,
    /// The Wolfe conditions were not met within the evaluation budget (or
    /// the bracket shrank to rounding level), but the returned step — the
    /// lowest-energy trial, the one last passed to
    /// [`LineFunction::record_best`] — lowered the energy.
    Decrease,
    /// No trial point lowered the energy, or `φ'(0) ≥ 0`; the returned step
    /// is `0` with `φ(0)`, `φ'(0)`.
    NoDecrease,
}

/// Result of [`strong_wolfe`].
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct LineSearchResult {
    /// How the search ended.
    pub status: LineSearchStatus,
    /// Step length of the returned point.
    pub alpha: f64,
    /// `φ(alpha)`.
    pub value: f64,
    /// `φ'(alpha)`.
    pub derivative: f64,
    /// Number of [`LineFunction::evaluate`] calls made.
    pub evaluations: usize,
}

/// A trial point on the line.
#[derive(Clone, Copy, Debug)]
struct Point {
    alpha: f64,
    value: f64,
    slope: f64,
}

impl Point {
    fn is_finite(&self) -> bool {
        self.value.is_finite() && self.slope.is_finite()
    }
}

struct Search<'a, L: LineFunction> {
    phi: &'a mut L,
    options: &'a LineSearchOptions,
    origin: Point,
    evaluations: usize,
    best: Option<Point>,
}

impl<L: LineFunction> Search<'_, L> {
    fn evaluate(&mut self, alpha: f64) -> Point {
        self.evaluations += 1;
        let (value, slope) = self.phi.evaluate(alpha);
        let p = Point { alpha, value, slope };
        let best_value = self.best.map_or(self.origin.value, |b| b.value);
        if p.is_finite() && p.value < best_value {
            self.best = Some(p);
            self.phi.record_best();
        }
        p
    }

    fn budget_left(&self) -> bool {
        self.evaluations < self.options.max_evaluations
    }

    fn armijo(&self, p: &Point) -> bool {
        p.value <= self.origin.value + self.options.c1 * p.alpha * self.origin.slope
    }

    fn curvature(&self, p: &Point) -> bool {
        p.slope.abs() <= -self.options.c2 * self.origin.slope
    }

    fn accept(&self, p: Point) -> LineSearchResult {
        LineSearchResult {
            status: LineSearchStatus::StrongWolfe,
            alpha: p.alpha,
            value: p.value,
            derivative: p.slope,
            evaluations: self.evaluations,
        }
    }

    fn give_up(&self) -> LineSearchResult {
        match self.best {
            Some(b) => LineSearchResult {
                status: LineSearchStatus::Decrease,
                alpha: b.alpha,
                value: b.value,
                derivative: b.slope,
                evaluations: self.evaluations,
            },
            None => LineSearchResult {
                status: LineSearchStatus::NoDecrease,
                alpha: 0.0,
                value: self.origin.value,
                derivative: self.origin.slope,
                evaluations: self.evaluations,
            },
        }
    }

    /// Algorithm 3.5: grow the step until an interval containing a strong
    /// Wolfe point is bracketed, then zoom.
    fn run(&mut self, first_step: f64, max_step: f64) -> LineSearchResult {
        let mut prev = self.origin;
        let mut alpha = first_step;
        let mut first = true;
        while self.budget_left() {
            let cur = self.evaluate(alpha);
            if !cur.is_finite() {
                return self.zoom(prev, cur);
            }
            if !self.armijo(&cur) || (!first && cur.value >= prev.value) {
                return self.zoom(prev, cur);
            }
            if self.curvature(&cur) {
                return self.accept(cur);
            }
            if cur.slope >= 0.0 {
                return self.zoom(cur, prev);
            }
            if alpha >= max_step {
                break;
            }
            // Still descending: extrapolate, at least 1.1 and at most 4 times
            // the last increment further (the Moré–Thuente safeguard).
            let delta = cur.alpha - prev.alpha;
            let lo = cur.alpha + 1.1 * delta;
            let hi = cur.alpha + 4.0 * delta;
            let next = cubic_minimizer(&prev, &cur).map_or(hi, |c| c.clamp(lo, hi));
            prev = cur;
            alpha = next.min(max_step);
            first = false;
        }
        self.give_up()
    }

    /// Algorithm 3.6. Invariants: `lo` satisfies sufficient decrease and has
    /// the lowest value among such trials; `φ'(lo)·(hi − lo) < 0`, or `hi`
    /// violates sufficient decrease / is non-finite.
    fn zoom(&mut self, mut lo: Point, mut hi: Point) -> LineSearchResult {
        while self.budget_left() {
            let (a, b) = if lo.alpha < hi.alpha { (lo.alpha, hi.alpha) } else { (hi.alpha, lo.alpha) };
            let width = b - a;
            if width <= f64::EPSILON * b {
                break;
            }
            let alpha = if hi.is_finite() {
                // Keep the trial at least 10% of the bracket away from both
                // ends so the bracket shrinks geometrically.
                interpolate(&lo, &hi).map_or(0.5 * (a + b), |c| c.clamp(a + 0.1 * width, b - 0.1 * width))
            } else {
                // A non-finite end carries no shape information: retreat hard
                // towards the good end.
                lo.alpha + 0.1 * (hi.alpha - lo.alpha)
            };
            let p = self.evaluate(alpha);
            // `>` rather than Algorithm 3.6's `>=`: near a minimum values tie
            // at rounding level, and a tie must fall through to the slope
            // tests or the bracket collapses onto `lo` without ever testing
            // curvature. Ties keep both invariants.
            if !p.is_finite() || !self.armijo(&p) || p.value > lo.value {
                hi = p;
            } else {
                if self.curvature(&p) {
                    return self.accept(p);
                }
                if p.slope * (hi.alpha - lo.alpha) >= 0.0 {
                    hi = lo;
                }
                lo = p;
            }
        }
        self.give_up()
    }
}

/// Trial step inside a bracket: the cubic minimiser, except when the two
/// values agree to within ~1e-8 relative (their difference is then mostly
/// rounding) and the slopes change sign, where the derivative-only secant
/// step is the accurate one.
fn interpolate(lo: &Point, hi: &Point) -> Option<f64> {
    let scale = lo.value.abs().max(hi.value.abs());
    if lo.slope * hi.slope < 0.0 && (lo.value - hi.value).abs() <= 1e-8 * scale {
        let x = lo.alpha - lo.slope * (hi.alpha - lo.alpha) / (hi.slope - lo.slope);
        return x.is_finite().then_some(x);
    }
    cubic_minimizer(lo, hi)
}

/// Minimiser of the cubic interpolating values and slopes at `p` and `q`
/// (Nocedal & Wright eq. 3.59), or `None` when the cubic has no minimiser or
/// the formula is numerically meaningless.
fn cubic_minimizer(p: &Point, q: &Point) -> Option<f64> {
    let h = q.alpha - p.alpha;
    if h == 0.0 {
        return None;
    }
    let d1 = p.slope + q.slope - 3.0 * (p.value - q.value) / (p.alpha - q.alpha);
    let disc = d1 * d1 - p.slope * q.slope;
    if disc.is_nan() || disc < 0.0 {
        return None;
    }
    let d2 = disc.sqrt().copysign(h);
    let denom = q.slope - p.slope + 2.0 * d2;
    if denom == 0.0 {
        return None;
    }
    let x = q.alpha - h * (q.slope + d2 - d1) / denom;
    x.is_finite().then_some(x)
}

/// Finds a step `α` along a descent direction satisfying the strong Wolfe
/// conditions `φ(α) ≤ φ(0) + c1 α φ'(0)` and `|φ'(α)| ≤ c2 |φ'(0)|`.
///
/// * `value0`, `slope0`: `φ(0)` and `φ'(0)` (already known, not re-evaluated).
///   If `slope0` is not negative (or either is non-finite) the search returns
///   [`LineSearchStatus::NoDecrease`] without evaluating anything.
/// * `initial_step`: first trial `α`; `max_step`: largest allowed `α`
///   (may be infinite). Both in units of `α`, not of `x`; the first trial is
///   `min(initial_step, max_step)`, which must be finite and positive (else
///   [`LineSearchStatus::NoDecrease`] with no evaluation).
///
/// Each trial costs exactly one [`LineFunction::evaluate`] call, at most
/// `options.max_evaluations` in total. A non-finite trial value or slope is
/// treated as "step too long" and shrinks the step. If the budget runs out
/// the lowest-energy trial is returned as [`LineSearchStatus::Decrease`]
/// when it lowered the energy, otherwise [`LineSearchStatus::NoDecrease`].
pub fn strong_wolfe<L: LineFunction>(
    phi: &mut L,
    value0: f64,
    slope0: f64,
    initial_step: f64,
    max_step: f64,
    options: &LineSearchOptions,
) -> LineSearchResult {
    let mut search =
        Search { phi, options, origin: Point { alpha: 0.0, value: value0, slope: slope0 }, evaluations: 0, best: None };
    let first_step = initial_step.min(max_step);
    let usable_step = first_step.is_finite() && first_step > 0.0;
    if !(value0.is_finite() && slope0.is_finite() && slope0 < 0.0 && usable_step) {
        return search.give_up();
    }
    search.run(first_step, max_step)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn point(alpha: f64, phi: impl Fn(f64) -> (f64, f64)) -> Point {
        let (value, slope) = phi(alpha);
        Point { alpha, value, slope }
    }

    #[test]
    fn cubic_minimizer_is_exact_for_cubics_and_parabolas() {
        let cubic = |a: f64| (a * a * a - 3.0 * a, 3.0 * a * a - 3.0);
        let m = cubic_minimizer(&point(0.0, cubic), &point(2.0, cubic));
        assert!((m.unwrap_or(f64::NAN) - 1.0).abs() < 1e-14);
        // Order of the two points does not matter.
        let m = cubic_minimizer(&point(2.0, cubic), &point(-0.5, cubic));
        assert!((m.unwrap_or(f64::NAN) - 1.0).abs() < 1e-14);
        let parabola = |a: f64| ((a - 0.3).powi(2), 2.0 * (a - 0.3));
        let m = cubic_minimizer(&point(0.0, parabola), &point(5.0, parabola));
        assert!((m.unwrap_or(f64::NAN) - 0.3).abs() < 1e-14);
    }

    #[test]
    fn cubic_minimizer_declines_degenerate_data() {
        let line = |a: f64| (-a, -1.0);
        assert_eq!(cubic_minimizer(&point(0.0, line), &point(2.0, line)), None);
        assert_eq!(cubic_minimizer(&point(1.0, line), &point(1.0, line)), None);
    }

    #[test]
    fn secant_is_used_when_values_tie() {
        let lo = Point { alpha: 1.0, value: -2.0, slope: -1e-3 };
        let hi = Point { alpha: 2.0, value: -2.0, slope: 3e-3 };
        assert_eq!(interpolate(&lo, &hi), Some(1.25));
    }
}
