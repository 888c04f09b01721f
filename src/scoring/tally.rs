//! The scorer's tally: one rollout scored sample by sample, term by term, and the one-pass
//! input fold of the paper's tasks.

use crate::ad::dual::Dual;
use crate::closed_loop::Dims;
use crate::task::{Accumulator, SampleView, Task, TaskTerm, TerminalView};
use crate::tube::{TubeShape, Uncertainty};

/// For a task that reads only the inputs' bound `|u_i| + α_i` on its samples — terminal
/// kernels and goals (nothing per sample), at most one tube peak and at most one set of
/// *symmetric* input limits, as the paper's tasks and the receding-horizon cycles
/// ([`crate::online`]) — `Some(limits)` (`None` inside when there are no limits): the scoring
/// paths then fold the per-sample work into one pass over the inputs (the same operations as
/// the terms, so the same numbers bit for bit) and set the accumulators with
/// [`Tally::set_input_bound`]. `None` for any other task, and so for any term not named here.
pub(crate) fn input_bound_only<const NP: usize>(task: &Task<NP>) -> Option<Option<&[f64]>> {
    let (mut peaks, mut limits) = (0, None);
    for t in task.terms() {
        match t {
            TaskTerm::Kernel(_) | TaskTerm::Goal(_) => {}
            TaskTerm::TubePeak(_) => peaks += 1,
            TaskTerm::InputLimits(l) if limits.is_none() => limits = Some(l.0.symmetric_limits()?),
            _ => return None,
        }
    }
    (peaks <= 1).then_some(limits)
}

/// A small buffer written on every sample, with a cache line of padding on both sides: the
/// tallies of the rayon workers are made one after another, and unpadded their few-byte
/// buffers shared cache lines across threads (measured: the mass's generic path on 2 threads
/// at 0.64× of the unpadded-free layout before the task layer).
#[derive(Debug, Clone)]
struct Padded<T> {
    v: Vec<T>,
    pad: usize,
    len: usize,
}

impl<T: Clone> Padded<T> {
    fn new(value: T, len: usize) -> Self {
        let pad = 64usize.div_ceil(std::mem::size_of::<T>().max(1));
        Self {
            v: vec![value; len + 2 * pad],
            pad,
            len,
        }
    }
}

impl<T> std::ops::Deref for Padded<T> {
    type Target = [T];
    #[inline(always)]
    fn deref(&self) -> &[T] {
        &self.v[self.pad..self.pad + self.len]
    }
}

impl<T> std::ops::DerefMut for Padded<T> {
    #[inline(always)]
    fn deref_mut(&mut self) -> &mut [T] {
        &mut self.v[self.pad..self.pad + self.len]
    }
}

/// Scores one rollout sample by sample: the tube radii each term asks for, then every term's
/// [`Accumulator`]. Shared by every scoring path that sees the rollout's dual numbers (the
/// generic, hand and lanes paths) and by [`Problem::evaluate`](crate::Problem::evaluate).
/// Allocates only when made.
#[derive(Debug, Clone)]
pub(crate) struct Tally<const NP: usize> {
    /// Some term reads the state values (`false`: they are not copied per sample).
    read_x: bool,
    /// Some term reads the previous input.
    read_prev: bool,
    want_x: Vec<bool>,
    want_u: Vec<bool>,
    x: Padded<f64>,
    /// The final state (apart from `x`, which stays NaN when no term reads the states).
    x_end: Padded<f64>,
    u: Padded<f64>,
    u_prev: Padded<f64>,
    xr: Padded<f64>,
    ur: Padded<f64>,
    pi: Padded<[f64; NP]>,
    acc: Padded<Accumulator>,
    ts: f64,
    skip: usize,
    shape: TubeShape,
}

impl<const NP: usize> Tally<NP> {
    /// A tally for `task` on a system of sizes `dims`, time step `ts`, radii of shape `shape`
    /// forced to 0 on the first `tube_skip` samples.
    pub(crate) fn new(
        task: &Task<NP>,
        dims: Dims,
        ts: f64,
        tube_skip: usize,
        shape: TubeShape,
    ) -> Self {
        let (mut want_x, mut want_u) = (vec![false; dims.nx], vec![false; dims.nu]);
        for t in task.terms() {
            let c = t.channels(dims);
            for k in c.states {
                want_x[k] = true;
            }
            for k in c.inputs {
                want_u[k] = true;
            }
        }
        let reads = task.terms().iter().map(TaskTerm::reads);
        Self {
            read_x: reads.clone().any(|r| r.states),
            read_prev: reads.clone().any(|r| r.previous_input),
            want_x,
            want_u,
            // NaN until copied: a term that reads what its line of the term table does not
            // name (`crate::task`, "Adding a built-in term") scores NaN, not stale numbers
            x: Padded::new(f64::NAN, dims.nx),
            x_end: Padded::new(0.0, dims.nx),
            u: Padded::new(0.0, dims.nu),
            u_prev: Padded::new(f64::NAN, dims.nu),
            xr: Padded::new(f64::NAN, dims.nx),
            ur: Padded::new(f64::NAN, dims.nu),
            pi: Padded::new([0.0; NP], dims.nx),
            acc: Padded::new(Accumulator::default(), task.terms().len()),
            ts,
            skip: tube_skip,
            shape,
        }
    }
    /// Start a new rollout, with radii of shape `shape`.
    #[inline]
    pub(crate) fn reset(&mut self, shape: TubeShape) {
        self.shape = shape;
        self.acc.fill(Accumulator::default());
    }
    /// Sample `i` at time `t` with states `x` and inputs `u` as dual numbers (tangents: the
    /// rows of `Π_i` and `Θ_i`).
    #[inline(always)]
    pub(crate) fn sample_duals(
        &mut self,
        task: &Task<NP>,
        unc: &Uncertainty<NP>,
        i: usize,
        t: f64,
        x: impl Iterator<Item = Dual<NP>>,
        u: impl Iterator<Item = Dual<NP>>,
    ) {
        let tube = i >= self.skip;
        for (k, v) in x.enumerate() {
            if !self.read_x {
                break;
            }
            self.x[k] = v.re;
            if self.want_x[k] {
                self.xr[k] = if tube {
                    unc.radius(self.shape, &v.eps)
                } else {
                    0.0
                };
            }
        }
        for (k, v) in u.enumerate() {
            self.u[k] = v.re;
            if self.want_u[k] {
                self.ur[k] = if tube {
                    unc.radius(self.shape, &v.eps)
                } else {
                    0.0
                };
            }
        }
        self.visit(task, i, t);
    }
    /// Run the terms on the values and radii in place.
    #[inline(always)]
    fn visit(&mut self, task: &Task<NP>, i: usize, t: f64) {
        if i == 0 && self.read_prev {
            self.u_prev.copy_from_slice(&self.u);
        }
        let view = SampleView {
            i,
            t,
            ts: self.ts,
            x: &self.x,
            u: &self.u,
            u_prev: &self.u_prev,
            x_radius: &self.xr,
            u_radius: &self.ur,
        };
        for (term, acc) in task.terms().iter().zip(self.acc.iter_mut()) {
            term.sample(&view, acc);
        }
        if self.read_prev {
            self.u_prev.copy_from_slice(&self.u);
        }
    }
    /// For a task of [`input_bound_only`], whose samples a scoring path folded itself:
    /// the tube peak's cost is `peak = max_{t,i} (|u_i| + α_i)`, the input limits' violation
    /// `integral = Σ_t Σ_i (|u_i| + α_i − u_max,i)₊ / u_max,i`.
    #[inline]
    pub(crate) fn set_input_bound(&mut self, task: &Task<NP>, peak: f64, integral: f64) {
        for (term, acc) in task.terms().iter().zip(self.acc.iter_mut()) {
            match term {
                TaskTerm::TubePeak(_) => acc.cost = peak,
                TaskTerm::InputLimits(_) => acc.violation = integral,
                _ => {}
            }
        }
    }
    /// The terminal contributions with the final state `x` (duals: tangents = `Π(t_f)`) at
    /// time `t`, then `(objective, violation)`: the sums over the terms.
    #[inline]
    pub(crate) fn finish(
        &mut self,
        task: &Task<NP>,
        unc: &Uncertainty<NP>,
        t: f64,
        x: impl Iterator<Item = Dual<NP>>,
    ) -> (f64, f64) {
        for ((k, v), row) in x.enumerate().zip(self.pi.iter_mut()) {
            self.x_end[k] = v.re;
            *row = v.eps;
        }
        let view = TerminalView {
            t,
            x: &self.x_end,
            pi: &self.pi,
            uncertainty: unc,
            shape: self.shape,
        };
        let (mut objective, mut violation) = (0.0, 0.0);
        for (term, acc) in task.terms().iter().zip(self.acc.iter_mut()) {
            term.terminal(&view, acc);
            objective += acc.cost;
            violation += acc.violation;
        }
        (objective, violation)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::closed_loop::Integrator;
    use crate::paper::mass;
    use crate::task::{Goal, InputLimits, Smoothness, TubePeak, at_end};

    /// The paper's task folds; a goal beside it keeps the fold (it adds nothing per sample),
    /// the same cost as a user's closure does not, nor asymmetric limits, a second peak or a
    /// running cost.
    #[test]
    fn a_goal_keeps_the_input_fold_and_a_closure_does_not() {
        let base = mass::paper_problem(Integrator::Euler, 9).unwrap();
        let with = |t: TaskTerm<2>| base.to_builder().term(t).build().unwrap();
        let set = |t: TaskTerm<2>| base.to_builder().set(t).build().unwrap();
        assert!(input_bound_only(base.task()).unwrap().is_some());
        let goal = Goal {
            states: vec![0, 1],
            target: vec![1.0, 3.0],
            weight: 2.0,
        };
        assert!(input_bound_only(with(goal.into()).task()).is_some());
        assert!(input_bound_only(with(TubePeak.into()).task()).is_some());
        let peaks = with(TubePeak.into())
            .to_builder()
            .term(TubePeak)
            .build()
            .unwrap();
        assert!(input_bound_only(peaks.task()).is_none());
        let closure = at_end("goal as a closure", |_: &TerminalView<'_, 2>| (1.0, 0.0));
        assert!(input_bound_only(with(TaskTerm::custom(closure)).task()).is_none());
        assert!(input_bound_only(with(Smoothness { weight: 1.0 }.into()).task()).is_none());
        let asymmetric = InputLimits::new(vec![-10.0; 3], vec![16.0; 3]).unwrap();
        assert!(input_bound_only(set(asymmetric.into()).task()).is_none());
    }
}
