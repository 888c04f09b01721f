//! Exact scoring by superposition, for closed loops that are **affine in the reference**.
//!
//! docs/DESIGN.md §9.5 taken to its end. When the controller cancels the nominal model, the nominal
//! closed loop is the linear error dynamics, and when moreover `∂f/∂p` is linear in `(x, u)`
//! (the point mass: `∂f/∂m = −(u − b ż)/m²`, `∂f/∂b = −ż/m`), the whole discrete nominal
//! trajectory — `x_i`, `u_i`, `Π_i`, `Θ_i` (eq. 3–5) and so the scaled tube rows
//! `a_{i,c} = W^½ Θ_iᵀ e_c` (eq. 19) — is an affine function of the free control points `θ`:
//!
//! `u_i(θ) = u_i(θ_b) + Σ_j (θ_j − θ_b,j) G^u_{i,j}`, and the same for `a_{i,c}` and `Π(t_f)`,
//!
//! with `G_{·,j} = r(θ_b + e_j) − r(θ_b)` from `n + 1` generic (AD) rollouts. Scoring one
//! candidate then costs a handful of multiply-adds per input and sample instead of an
//! integration step, with no approximation: the numbers equal the generic path's up to
//! round-off. [`AffineModel::new`] verifies affinity against the generic path at random
//! points and refuses ([`Error::NotAffine`]) a system for which it does not hold, so the path
//! can never silently score a nonlinear closed loop.
//!
//! The scoring kernel evaluates a block of `BLOCK` = 8 candidates at once in
//! structure-of-arrays form (one `[f64; BLOCK]` per coordinate), so every multiply-add runs
//! across candidates in SIMD lanes; on x86-64 the kernel is compiled for AVX-512 and AVX2+FMA
//! as well and picked at run time. The block is this kernel's own size, private to it: the
//! crate's one public lane count is [`LANES`](crate::ad::dual::LANES), the width of the
//! batched duals of the lanes path.
//!
//! The terms it scores are the built-ins matched in [`Forms::of`] (the one list of them): a
//! task with any other term is scored by the rollout paths ([`unsupported_term`]).

use super::Score;
use crate::ad::dual::Dual;
use crate::closed_loop::{ClosedLoop, Dims, Outcome, Tangent, Workspace, simulate_nominal};
use crate::error::{Error, Result};
use crate::problem::Problem;
use crate::task::{Goal, Obstacle, Obstacles, Task, TaskTerm, TerminalKernel, excess};
use crate::tube::TubeShape;
use rand::SeedableRng;
use rand_distr::{Distribution, StandardNormal};
use rayon::prelude::*;

/// Candidates scored together by the kernel (one AVX-512 register of `f64`; not the lanes
/// path's [`LANES`](crate::ad::dual::LANES)).
pub(super) const BLOCK: usize = 8;

/// Relative deviation from superposition above which [`AffineModel::new`] refuses a system.
pub const AFFINE_TOLERANCE: f64 = 1e-10;

/// One output channel (an input, or a limited state) and the free coordinates it depends on.
#[derive(Debug, Clone)]
struct Channel {
    /// Free coordinates with a non-zero coefficient in any of this channel's rows (for the
    /// mass, the three of its own axis).
    cols: Vec<usize>,
    /// Offset of this channel's block within one sample's coefficients.
    offset: usize,
    /// Its limit.
    limit: f64,
    /// An input (enters the peak) rather than a state.
    input: bool,
    /// Whether `limit` applies (false for a position channel that only obstacles read).
    limited: bool,
}

/// Per-thread scratch of [`AffineModel::score_with`]: one block of candidates' coordinates
/// (all, and per channel), tube rows and terminal sensitivity.
#[derive(Debug, Clone)]
pub(super) struct AffineScratch<const NP: usize> {
    d: Vec<[f64; BLOCK]>,
    a: Vec<[f64; BLOCK]>,
    term: Vec<[f64; NP]>,
    dc: Vec<Vec<[f64; BLOCK]>>,
}

/// The affine map from free coordinates to everything the planner's score needs.
#[derive(Debug, Clone)]
pub struct AffineModel<const NP: usize> {
    n: usize,
    base: Vec<f64>,
    samples: usize,
    skip: usize,
    ns: usize,
    channels: Vec<Channel>,
    /// Per sample, per channel, `1 + ns` rows (value, then the scaled tube row `a`) of
    /// `1 + |cols|` coefficients (constant first), contiguous.
    coefs: Vec<f64>,
    /// Coefficients per sample.
    stride: usize,
    /// `Π(t_f)`, `n_x × NP` dense rows of `n + 1` (constant first).
    terminal: Vec<f64>,
    /// `x(t_f)`, `n_x` dense rows of `n + 1` (constant first), for the goal terms.
    terminal_x: Vec<f64>,
    /// The task's goal terms.
    goals: Vec<Goal>,
    nx: usize,
    /// The task's kernel terms (the objective is their sum, plus the peak if `peak`).
    kernels: Vec<TerminalKernel>,
    peak: bool,
    /// The task's obstacle terms, each with the channels of its three position states.
    obstacles: Vec<(Obstacles, [usize; 3])>,
    /// Per obstacle set and sample, `(s_i, G_i)` for the sample-level broad phase of the
    /// hyperbox tube: the pivot's box's clearance of every sphere, `s_i = min_o (‖p₀ − c_o‖ −
    /// r_o − clearance) − Σ_k |α₀,k|`, and `G_i = Σ_k Σ_j (|g_kj| + Σ_s |g^s_kj|)`, so that a
    /// candidate within `m` of the pivot (max norm, position coordinates) is clear of every
    /// sphere wherever `s_i > m G_i` (`s_i = −∞` with a box obstacle).
    obstacle_slack: Vec<Vec<[f64; 2]>>,
    /// Per channel and sample, `(s_i, G_i)` for the sample-level broad phase of a limit under
    /// the hyperbox tube: `s_i = u_max − (|v₀| + Σ_s |a₀,s|)` at the pivot (less a rounding
    /// margin) and `G_i = Σ_j (|g_j| + Σ_s |g^s_j|)`, so a candidate within `m` of the pivot
    /// (max norm, the channel's coordinates) is within the limit wherever `s_i > m G_i`
    /// (empty for a channel without a limit).
    limit_slack: Vec<Vec<[f64; 2]>>,
    /// The broad phases' pivot, as offsets from `base` per channel coordinate (the slack
    /// tables are taken there; candidates are bounded by their distance to it).
    pivot: Vec<Vec<f64>>,
    /// `t_s` times the summed weights of the effort terms (0: none).
    effort: f64,
    uncertainty: crate::tube::Uncertainty<NP>,
}

/// A task as the affine path scores it: its terms gathered in task order (kernels, goals and
/// the effort's weights enter the objective; the peak, the limits and the obstacles are read
/// on the superposed channels).
#[derive(Debug, Default)]
struct Forms<'a> {
    kernels: Vec<TerminalKernel>,
    peak: bool,
    input_limits: Option<&'a [f64]>,
    state_limits: Option<&'a [f64]>,
    obstacles: Vec<&'a Obstacles>,
    goals: Vec<Goal>,
    effort: Vec<f64>,
}

impl<'a> Forms<'a> {
    /// The forms of `task`'s terms, or the name of the first term the path does not score.
    /// The match is the one list of the built-ins this path scores: terminal kernels, one tube
    /// peak, one set each of symmetric input and state limits, obstacles, goals and the
    /// effort; any other term (`_`), asymmetric limits and a second peak or set of limits are
    /// left to the rollout paths.
    fn of<const NP: usize>(task: &'a Task<NP>) -> std::result::Result<Self, &'a str> {
        let mut f = Forms::default();
        for t in task.terms() {
            let ok = match t {
                TaskTerm::Kernel(k) => {
                    f.kernels.push(*k);
                    true
                }
                TaskTerm::TubePeak(_) => !std::mem::replace(&mut f.peak, true),
                TaskTerm::InputLimits(l) => {
                    l.0.symmetric_limits()
                        .is_some_and(|l| f.input_limits.replace(l).is_none())
                }
                TaskTerm::StateLimits(l) => {
                    l.0.symmetric_limits()
                        .is_some_and(|l| f.state_limits.replace(l).is_none())
                }
                TaskTerm::Obstacles(o) => {
                    f.obstacles.push(o);
                    true
                }
                TaskTerm::Goal(g) => {
                    f.goals.push(g.clone());
                    true
                }
                TaskTerm::Effort(e) => {
                    f.effort.push(e.weight);
                    true
                }
                _ => false,
            };
            if !ok {
                return Err(t.name());
            }
        }
        Ok(f)
    }
}

/// The first term of `task` that the affine path does not score (`None`: it scores them
/// all; see [`Forms::of`]).
pub(super) fn unsupported_term<const NP: usize>(task: &Task<NP>) -> Option<&str> {
    Forms::of(task).err()
}

/// Everything one generic rollout gives the affine model, flattened in the model's row order.
struct Probe<const NP: usize> {
    rows: Vec<f64>,
    terminal: Vec<f64>,
    terminal_x: Vec<f64>,
}

fn probe<Sys: ClosedLoop<NP>, const NP: usize>(
    problem: &Problem<Sys, NP>,
    reference: &mut crate::reference::SplineReference,
    ws: &mut Workspace<Dual<NP>>,
    free: &[f64],
    channels: &[usize],
) -> Result<Probe<NP>> {
    let unc = problem.uncertainty();
    let ns = unc.n_scaled();
    let nx = problem.system().dims().nx;
    problem.family().fill(free, reference.control_points_mut());
    let mut rows = Vec::with_capacity(problem.grid().samples * channels.len() * (1 + ns));
    let mut a = vec![0.0; ns];
    let out = simulate_nominal(
        problem.system(),
        &*reference,
        problem.grid(),
        Tangent::Automatic,
        ws,
        |s| {
            for &c in channels {
                let v = if c < s.u.len() {
                    s.u[c]
                } else {
                    s.x[c - s.u.len()]
                };
                rows.push(v.re);
                unc.scale_row(&v.eps, &mut a);
                rows.extend_from_slice(&a);
            }
            true
        },
    )?;
    if out != Outcome::Completed {
        return Err(Error::Diverged {
            sample: match out {
                Outcome::Diverged(i) | Outcome::Stopped(i) => i,
                Outcome::Completed => 0,
            },
        });
    }
    let terminal = ws.state()[..nx]
        .iter()
        .flat_map(|v| v.eps)
        .collect::<Vec<_>>();
    let terminal_x = ws.state()[..nx].iter().map(|v| v.re).collect();
    Ok(Probe {
        rows,
        terminal,
        terminal_x,
    })
}

/// The model's channels for a system of sizes `d` and a task of `forms`: the inputs, the
/// limited states and the obstacle terms' position states (their own channels, with no
/// limit), with their limits, and the obstacle terms with the channels of their three position
/// states.
#[allow(clippy::type_complexity)]
fn layout(d: Dims, forms: &Forms<'_>) -> (Vec<usize>, Vec<f64>, Vec<(Obstacles, [usize; 3])>) {
    let mut channel_ids: Vec<usize> = (0..d.nu).collect();
    let mut limits = forms
        .input_limits
        .map_or(vec![f64::INFINITY; d.nu], <[f64]>::to_vec);
    if let Some(xl) = forms.state_limits {
        for (i, &l) in xl.iter().enumerate() {
            if l.is_finite() {
                channel_ids.push(d.nu + i);
                limits.push(l);
            }
        }
    }
    let mut obstacles = Vec::new();
    for &o in &forms.obstacles {
        let ch = o.position.map(|s| {
            channel_ids.push(d.nu + s);
            limits.push(f64::INFINITY);
            channel_ids.len() - 1
        });
        obstacles.push((o.clone(), ch));
    }
    (channel_ids, limits, obstacles)
}

/// The task's [`Forms`], or [`Error::Unsupported`] for a term the path does not score.
fn forms_of<const NP: usize>(task: &Task<NP>) -> Result<Forms<'_>> {
    Forms::of(task).map_err(|_| Error::Unsupported {
        what: "a task term on the affine path",
    })
}

impl<const NP: usize> AffineModel<NP> {
    /// Build the affine model of `problem` from `n + 1` generic rollouts around the min-norm
    /// guess and verify it at two random points.
    ///
    /// Errors: [`Error::NotAffine`] when the closed loop is not affine in the reference (the
    /// deviation exceeds [`AFFINE_TOLERANCE`] relative to the largest magnitude of each output
    /// row); [`Error::Diverged`] when a probe rollout diverges; [`Error::Unsupported`] when
    /// the task has a term the path does not score (the [`Scorer`](super::Scorer) falls back
    /// instead); problem validation errors.
    pub fn new<Sys: ClosedLoop<NP>>(problem: &Problem<Sys, NP>) -> Result<Self> {
        problem.validate()?;
        let forms = forms_of(problem.task())?;
        let n = problem.family().n_free();
        if n == 0 {
            return Err(Error::Zero {
                what: "free coordinates of the reference",
            });
        }
        let d = problem.system().dims();
        let (channel_ids, limits, obstacles) = layout(d, &forms);
        let g = problem.grid();
        let mut reference = problem.scoring_reference()?;
        let mut ws = Workspace::new(d);
        let base = problem.family().min_norm_guess()?;
        // the n + 1 probes are independent: in parallel, each with its own workspace (the
        // numbers do not depend on the order)
        let frees: Vec<Vec<f64>> = std::iter::once(base.clone())
            .chain((0..n).map(|j| {
                let mut f = base.clone();
                f[j] += 1.0;
                f
            }))
            .collect();
        let all: Vec<Probe<NP>> = frees
            .par_iter()
            .map_init(
                || (reference.clone(), Workspace::new(d)),
                |(reference, ws), free| probe(problem, reference, ws, free, &channel_ids),
            )
            .collect::<Result<_>>()?;
        let mut all = all.into_iter();
        let p0 = all.next().expect("the base probe");
        let probes: Vec<Probe<NP>> = all.collect();
        let nrows = p0.rows.len();
        // dense columns G_j = r(θ_b + e_j) − r(θ_b)
        let mut dense_rows = vec![0.0; nrows * n];
        let mut dense_term = vec![0.0; p0.terminal.len() * n];
        let mut dense_x = vec![0.0; d.nx * n];
        for (j, pj) in probes.iter().enumerate() {
            for (r, (a, b)) in pj.rows.iter().zip(&p0.rows).enumerate() {
                dense_rows[r * n + j] = a - b;
            }
            for (r, (a, b)) in pj.terminal.iter().zip(&p0.terminal).enumerate() {
                dense_term[r * n + j] = a - b;
            }
            for (r, (a, b)) in pj.terminal_x.iter().zip(&p0.terminal_x).enumerate() {
                dense_x[r * n + j] = a - b;
            }
        }
        // per channel, the union of the non-zero columns over its rows and samples
        let ns = problem.uncertainty().n_scaled();
        let per = 1 + ns;
        let nch = channel_ids.len();
        let mut chans = Vec::with_capacity(nch);
        let mut offset = 0;
        for (ch, &id) in channel_ids.iter().enumerate() {
            let cols: Vec<usize> = (0..n)
                .filter(|&j| {
                    (0..g.samples).any(|i| {
                        (0..per).any(|r| dense_rows[((i * nch + ch) * per + r) * n + j] != 0.0)
                    })
                })
                .collect();
            let width = per * (1 + cols.len());
            chans.push(Channel {
                cols,
                offset,
                limit: limits[ch],
                input: id < d.nu,
                limited: limits[ch].is_finite(),
            });
            offset += width;
        }
        let stride = offset;
        let mut coefs = Vec::with_capacity(stride * g.samples);
        for i in 0..g.samples {
            for (ch, c) in chans.iter().enumerate() {
                for r in 0..per {
                    let row = (i * nch + ch) * per + r;
                    coefs.push(p0.rows[row]);
                    coefs.extend(c.cols.iter().map(|&j| dense_rows[row * n + j]));
                }
            }
        }
        let mut terminal = Vec::with_capacity(p0.terminal.len() * (n + 1));
        for (r, &c0) in p0.terminal.iter().enumerate() {
            terminal.push(c0);
            terminal.extend_from_slice(&dense_term[r * n..(r + 1) * n]);
        }
        let mut terminal_x = Vec::with_capacity(d.nx * (n + 1));
        for (r, &c0) in p0.terminal_x.iter().enumerate() {
            terminal_x.push(c0);
            terminal_x.extend_from_slice(&dense_x[r * n..(r + 1) * n]);
        }
        let mut model = Self {
            n,
            base,
            samples: g.samples,
            skip: problem.tube_skip(),
            ns,
            channels: chans,
            coefs,
            stride,
            terminal,
            terminal_x,
            goals: Vec::new(),
            nx: d.nx,
            kernels: Vec::new(),
            peak: false,
            obstacles,
            obstacle_slack: Vec::new(),
            limit_slack: Vec::new(),
            pivot: Vec::new(),
            effort: 0.0,
            uncertainty: problem.uncertainty().clone(),
        };
        model.set_terms(&forms, g.ts);
        let base = model.base.clone();
        model.set_pivot(&base)?;
        model.verify(problem, &mut reference, &mut ws, &channel_ids, 2)?;
        Ok(model)
    }

    /// The model of `problem` from this model's columns `G_j`: one generic rollout at
    /// `problem`'s min-norm guess gives the constant part, and one check against the generic
    /// path at a random point verifies that the columns still hold. For a closed loop that is
    /// affine in the reference and time-invariant (the point mass), the columns depend on the
    /// grid, the reference family's free coordinates (basis and horizon) and the uncertainty,
    /// not on the initial state, its sensitivity or the boundary values: the cycles of a
    /// receding horizon with a fixed window ([`crate::online`]) rebase one model for 2 rollouts
    /// instead of the `n + 3` of [`new`](Self::new).
    ///
    /// Errors: [`Error::DimensionMismatch`] when the problem's free coordinates, samples or
    /// channels differ from this model's; [`Error::NotAffine`] when the check fails (build
    /// the model with [`new`](Self::new)); as [`new`](Self::new).
    pub fn rebase<Sys: ClosedLoop<NP>>(&self, problem: &Problem<Sys, NP>) -> Result<Self> {
        problem.validate()?;
        let forms = forms_of(problem.task())?;
        let d = problem.system().dims();
        let (channel_ids, limits, obstacles) = layout(d, &forms);
        let n = problem.family().n_free();
        let same = n == self.n
            && problem.grid().samples == self.samples
            && channel_ids.len() == self.channels.len()
            && problem.uncertainty().n_scaled() == self.ns
            && d.nx == self.nx;
        if !same {
            return Err(Error::DimensionMismatch {
                what: "affine model to rebase (free coordinates, samples, channels)",
                expected: self.n,
                got: n,
            });
        }
        let mut reference = problem.scoring_reference()?;
        let mut ws = Workspace::new(d);
        let base = problem.family().min_norm_guess()?;
        let p0 = probe(problem, &mut reference, &mut ws, &base, &channel_ids)?;
        let mut m = self.clone();
        m.base = base;
        let (per, nch) = (1 + m.ns, m.channels.len());
        for (ch, c) in m.channels.iter_mut().enumerate() {
            c.limit = limits[ch];
            c.limited = limits[ch].is_finite();
            let w = 1 + c.cols.len();
            for i in 0..m.samples {
                for r in 0..per {
                    m.coefs[i * m.stride + c.offset + r * w] = p0.rows[(i * nch + ch) * per + r];
                }
            }
        }
        for (r, &c0) in p0.terminal.iter().enumerate() {
            m.terminal[r * (n + 1)] = c0;
        }
        for (r, &c0) in p0.terminal_x.iter().enumerate() {
            m.terminal_x[r * (n + 1)] = c0;
        }
        m.skip = problem.tube_skip();
        m.obstacles = obstacles;
        m.uncertainty = problem.uncertainty().clone();
        m.set_terms(&forms, problem.grid().ts);
        let base = m.base.clone();
        m.set_pivot(&base)?;
        m.verify(problem, &mut reference, &mut ws, &channel_ids, 1)?;
        Ok(m)
    }

    /// The objective terms of a task of `forms` on time step `ts`: kernels, goals, the tube
    /// peak, the effort.
    fn set_terms(&mut self, forms: &Forms<'_>, ts: f64) {
        self.kernels = forms.kernels.clone();
        self.goals = forms.goals.clone();
        self.peak = forms.peak;
        self.effort = ts * forms.effort.iter().copied().sum::<f64>();
    }

    /// Check the model against the generic path at `points` random points (the same points
    /// for every model): [`Error::NotAffine`] when it deviates by more than
    /// [`AFFINE_TOLERANCE`].
    fn verify<Sys: ClosedLoop<NP>>(
        &self,
        problem: &Problem<Sys, NP>,
        reference: &mut crate::reference::SplineReference,
        ws: &mut Workspace<Dual<NP>>,
        channel_ids: &[usize],
        points: usize,
    ) -> Result<()> {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(0x5eed_af1e);
        let mut worst = 0.0f64;
        for _ in 0..points {
            let free: Vec<f64> = self
                .base
                .iter()
                .map(|b| {
                    let z: f64 = StandardNormal.sample(&mut rng);
                    b + z
                })
                .collect();
            let truth = probe(problem, reference, ws, &free, channel_ids)?;
            let (rows_hat, term_hat) = self.outputs(&free);
            worst = worst.max(deviation(
                &truth.rows,
                &rows_hat,
                channel_ids.len() * (1 + self.ns),
            ));
            worst = worst.max(deviation(&truth.terminal, &term_hat, 1));
            if !self.goals.is_empty() {
                let x_hat = superpose(&self.terminal_x, &free, &self.base);
                worst = worst.max(deviation(&truth.terminal_x, &x_hat, 1));
            }
        }
        if worst.is_nan() || worst > AFFINE_TOLERANCE {
            return Err(Error::NotAffine { deviation: worst });
        }
        Ok(())
    }

    /// Number of free coordinates.
    pub fn n_free(&self) -> usize {
        self.n
    }

    /// All rows (per sample, per channel: value, then the scaled tube row `a`) and `Π(t_f)`
    /// (`n_x × NP`, row-major) at `free`, evaluated one at a time (for tests and inspection).
    pub fn outputs(&self, free: &[f64]) -> (Vec<f64>, Vec<f64>) {
        let d: Vec<f64> = free.iter().zip(&self.base).map(|(f, b)| f - b).collect();
        let per = 1 + self.ns;
        let mut rows = Vec::with_capacity(self.samples * self.channels.len() * per);
        for i in 0..self.samples {
            for c in &self.channels {
                let w = 1 + c.cols.len();
                for r in 0..per {
                    let k = &self.coefs[i * self.stride + c.offset + r * w..][..w];
                    rows.push(
                        k[0] + c
                            .cols
                            .iter()
                            .zip(&k[1..])
                            .map(|(&j, g)| g * d[j])
                            .sum::<f64>(),
                    );
                }
            }
        }
        (rows, superpose(&self.terminal, free, &self.base))
    }

    /// Scratch memory for [`score_with`](Self::score_with), reused across calls so scoring
    /// allocates nothing.
    pub(super) fn scratch(&self) -> AffineScratch<NP> {
        AffineScratch {
            d: vec![[0.0; BLOCK]; self.n],
            a: vec![[0.0; BLOCK]; self.ns],
            term: vec![[0.0; NP]; self.nx],
            dc: self
                .channels
                .iter()
                .map(|c| vec![[0.0; BLOCK]; c.cols.len()])
                .collect(),
        }
    }

    /// Score candidates (`K × n_free`, row-major) exactly as the generic path does, a block of
    /// [`BLOCK`] at a time (any shape, the chance tube of a Gaussian included: the radius is the
    /// shape's norm of the superposed `a`), with scratch from [`scratch`](Self::scratch).
    /// Errors: [`Error::DimensionMismatch`] for a wrongly sized candidate matrix,
    /// [`crate::Uncertainty::check_shape`]'s errors.
    pub(super) fn score_with(
        &self,
        scratch: &mut AffineScratch<NP>,
        shape: TubeShape,
        penalty: f64,
        candidates: &[f64],
        scores: &mut [Score],
    ) -> Result<()> {
        self.uncertainty.check_shape(shape)?;
        let n = self.n;
        if candidates.len() != n * scores.len() {
            return Err(Error::DimensionMismatch {
                what: "candidate matrix",
                expected: n * scores.len(),
                got: candidates.len(),
            });
        }
        let AffineScratch { d, a, term, dc } = scratch;
        for (block, out) in candidates.chunks(n * BLOCK).zip(scores.chunks_mut(BLOCK)) {
            let k = out.len();
            for l in 0..BLOCK {
                // pad a short block with copies of its last candidate
                let c = &block[l.min(k - 1) * n..][..n];
                for j in 0..n {
                    d[j][l] = c[j] - self.base[j];
                }
            }
            for (c, dc) in self.channels.iter().zip(dc.iter_mut()) {
                for (x, &j) in dc.iter_mut().zip(&c.cols) {
                    *x = d[j];
                }
            }
            let (peak, viol) = self.block(shape, dc, a);
            let effort = if self.effort > 0.0 {
                self.effort_block(dc)
            } else {
                [0.0; BLOCK]
            };
            for l in 0..k {
                let c = &block[l * n..][..n];
                out[l] = if c.iter().any(|v| !v.is_finite()) {
                    Score::DIVERGED
                } else {
                    // the kernels, the peak, the effort and the goals
                    let mut objective = 0.0;
                    if !self.kernels.is_empty() {
                        for (r, row) in term.iter_mut().enumerate() {
                            for (j, v) in row.iter_mut().enumerate() {
                                let t = &self.terminal[(r * NP + j) * (n + 1)..][..n + 1];
                                *v = t[0] + (0..n).map(|q| t[1 + q] * d[q][l]).sum::<f64>();
                            }
                        }
                        for k in &self.kernels {
                            objective += k.value(&self.uncertainty, term);
                        }
                    }
                    if self.peak {
                        objective += peak[l];
                    }
                    if self.effort > 0.0 {
                        objective += self.effort * effort[l];
                    }
                    for g in &self.goals {
                        let mut sq = 0.0;
                        for (&k, &target) in g.states.iter().zip(&g.target) {
                            let t = &self.terminal_x[k * (n + 1)..][..n + 1];
                            let x = t[0] + (0..n).map(|q| t[1 + q] * d[q][l]).sum::<f64>();
                            sq += (x - target) * (x - target);
                        }
                        objective += g.weight * sq;
                    }
                    Score::from_parts(objective, viol[l], penalty)
                };
            }
        }
        Ok(())
    }

    /// Peak `|u| + α` and summed relative violation of one block of candidates (`dc[ch]` =
    /// the offsets from the base point of channel `ch`'s coordinates, one lane per candidate).
    #[inline]
    fn block(
        &self,
        shape: TubeShape,
        dc: &[Vec<[f64; BLOCK]>],
        a: &mut [[f64; BLOCK]],
    ) -> ([f64; BLOCK], [f64; BLOCK]) {
        #[cfg(target_arch = "x86_64")]
        {
            if std::arch::is_x86_feature_detected!("avx512f") {
                // SAFETY: the CPU supports AVX-512F (checked just above).
                return unsafe { self.block_avx512(shape, dc, a) };
            }
            if std::arch::is_x86_feature_detected!("avx2")
                && std::arch::is_x86_feature_detected!("fma")
            {
                // SAFETY: the CPU supports AVX2 and FMA (checked just above).
                return unsafe { self.block_avx2(shape, dc, a) };
            }
        }
        self.block_portable(shape, dc, a)
    }

    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx512f")]
    fn block_avx512(
        &self,
        shape: TubeShape,
        dc: &[Vec<[f64; BLOCK]>],
        a: &mut [[f64; BLOCK]],
    ) -> ([f64; BLOCK], [f64; BLOCK]) {
        self.block_portable(shape, dc, a)
    }

    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2,fma")]
    fn block_avx2(
        &self,
        shape: TubeShape,
        dc: &[Vec<[f64; BLOCK]>],
        a: &mut [[f64; BLOCK]],
    ) -> ([f64; BLOCK], [f64; BLOCK]) {
        self.block_portable(shape, dc, a)
    }

    #[inline(always)]
    fn block_portable(
        &self,
        shape: TubeShape,
        dc: &[Vec<[f64; BLOCK]>],
        a: &mut [[f64; BLOCK]],
    ) -> ([f64; BLOCK], [f64; BLOCK]) {
        let mut peak = [0.0f64; BLOCK];
        let mut viol = [0.0f64; BLOCK];
        let ns = self.ns;
        let hyperbox = shape == TubeShape::Hyperbox;
        let mut lane = if hyperbox && self.obstacles.is_empty() {
            Vec::new()
        } else {
            vec![0.0; ns]
        };
        for (ci, ((c, dc), slack)) in self
            .channels
            .iter()
            .zip(dc)
            .zip(&self.limit_slack)
            .enumerate()
        {
            if !c.limited && !c.input {
                continue;
            }
            // without a peak to find, samples provably within the limit add nothing
            let broad = hyperbox && !self.peak && !slack.is_empty();
            let mut m = [0.0f64; BLOCK];
            if broad {
                for (dj, p) in dc.iter().zip(&self.pivot[ci]) {
                    for l in 0..BLOCK {
                        m[l] = m[l].max((dj[l] - p).abs());
                    }
                }
            }
            let w = 1 + dc.len();
            let eval = |k: &[f64]| -> [f64; BLOCK] {
                let mut acc = [k[0]; BLOCK];
                for (g, dj) in k[1..w].iter().zip(dc) {
                    for l in 0..BLOCK {
                        acc[l] += g * dj[l];
                    }
                }
                acc
            };
            let (lim, input) = (c.limit, c.input);
            for i in 0..self.samples {
                if broad {
                    let [s0, g] = slack[i];
                    if (0..BLOCK).all(|l| s0 - m[l] * g * (1.0 + 1e-9) > 0.0) {
                        continue;
                    }
                }
                let k = &self.coefs[i * self.stride + c.offset..][..w * (1 + ns)];
                let v = eval(k);
                let mut rad = [0.0; BLOCK];
                if i >= self.skip {
                    if hyperbox {
                        for s in 0..ns {
                            let r = eval(&k[w * (1 + s)..]);
                            for l in 0..BLOCK {
                                rad[l] += r[l].abs();
                            }
                        }
                    } else {
                        for s in 0..ns {
                            a[s] = eval(&k[w * (1 + s)..]);
                        }
                        for l in 0..BLOCK {
                            for s in 0..ns {
                                lane[s] = a[s][l];
                            }
                            rad[l] = shape.radius(&lane);
                        }
                    }
                }
                for l in 0..BLOCK {
                    let b = v[l].abs() + rad[l];
                    if input {
                        peak[l] = peak[l].max(b);
                    }
                    viol[l] += excess(b, lim);
                }
            }
        }
        if !self.obstacles.is_empty() {
            self.obstacle_violation(shape, dc, a, &mut lane, &mut viol);
        }
        (peak, viol)
    }

    /// `Σ_i ‖u_i‖²` of one block of candidates (for the effort terms).
    #[inline(never)]
    fn effort_block(&self, dc: &[Vec<[f64; BLOCK]>]) -> [f64; BLOCK] {
        let mut effort = [0.0f64; BLOCK];
        for (c, dc) in self.channels.iter().zip(dc).filter(|(c, _)| c.input) {
            let w = 1 + dc.len();
            for i in 0..self.samples {
                let k = &self.coefs[i * self.stride + c.offset..][..w];
                let mut v = [k[0]; BLOCK];
                for (g, dj) in k[1..w].iter().zip(dc) {
                    for l in 0..BLOCK {
                        v[l] += g * dj[l];
                    }
                }
                for l in 0..BLOCK {
                    effort[l] += v[l] * v[l];
                }
            }
        }
        effort
    }

    /// Take the broad phases' slack tables at `free` (the planner sets its initial mean):
    /// candidates near it skip most samples. Scores do not depend on it: a sample is skipped
    /// only where it provably adds nothing. Errors: [`Error::DimensionMismatch`].
    pub(super) fn set_pivot(&mut self, free: &[f64]) -> Result<()> {
        crate::error::check_len("pivot free coordinates", self.n, free.len())?;
        self.pivot = self
            .channels
            .iter()
            .map(|c| c.cols.iter().map(|&j| free[j] - self.base[j]).collect())
            .collect();
        self.obstacle_slack = self
            .obstacles
            .iter()
            .map(|(o, ch)| self.slack_table(o, ch))
            .collect();
        self.limit_slack = (0..self.channels.len())
            .map(|c| self.limit_table(c))
            .collect();
        Ok(())
    }

    /// `k₀ + Σ_j g_j dp_j` (the row `k` at the pivot `dp`) and `Σ_j |g_j|`.
    fn at_pivot(k: &[f64], dp: &[f64]) -> (f64, f64) {
        let v = k[0] + k[1..].iter().zip(dp).map(|(g, d)| g * d).sum::<f64>();
        (v, k[1..].iter().map(|g| g.abs()).sum())
    }

    /// Value, hyperbox radius and coefficient-magnitude sum `G` of channel `ch` at sample
    /// `i` at the pivot.
    fn pivot_row(&self, ch: usize, i: usize) -> (f64, f64, f64) {
        let c = &self.channels[ch];
        let dp = &self.pivot[ch];
        let w = 1 + c.cols.len();
        let k = &self.coefs[i * self.stride + c.offset..][..w * (1 + self.ns)];
        let (v, mut g) = Self::at_pivot(&k[..w], dp);
        let mut r = 0.0;
        if i >= self.skip {
            for s in 0..self.ns {
                let (a, gs) = Self::at_pivot(&k[w * (1 + s)..][..w], dp);
                r += a.abs();
                g += gs;
            }
        }
        (v, r, g)
    }

    /// The broad-phase table of one channel's limit ([`Self::limit_slack`]).
    fn limit_table(&self, ch: usize) -> Vec<[f64; 2]> {
        let c = &self.channels[ch];
        if !(c.limited && c.limit.is_finite()) {
            return Vec::new();
        }
        (0..self.samples)
            .map(|i| {
                let (v, r, g) = self.pivot_row(ch, i);
                let b0 = v.abs() + r;
                [c.limit - b0 - 1e-9 * (c.limit + b0), g]
            })
            .collect()
    }

    /// The broad-phase table of one obstacle set ([`Self::obstacle_slack`]).
    fn slack_table(&self, o: &Obstacles, ch: &[usize; 3]) -> Vec<[f64; 2]> {
        (0..self.samples)
            .map(|i| {
                let mut p0 = [0.0; 3];
                let (mut r0, mut g) = (0.0, 0.0);
                for (k, p) in p0.iter_mut().enumerate() {
                    let (v, r, gk) = self.pivot_row(ch[k], i);
                    *p = v;
                    r0 += r;
                    g += gk;
                }
                // each sphere's clearance, less a relative safety margin for rounding (wider
                // than the per-lane broad phase's, so a skipped sample would pass that too)
                let mut clear = f64::INFINITY;
                for ob in &o.obstacles {
                    clear = clear.min(match *ob {
                        Obstacle::Sphere { center, radius } => {
                            let d2: f64 = (0..3).map(|k| (p0[k] - center[k]).powi(2)).sum();
                            let d = d2.sqrt();
                            let reach = radius + o.clearance;
                            d - reach - 1e-8 * (1.0 + d + reach + r0)
                        }
                        // no broad phase for these: every sample goes to the exact test
                        Obstacle::Aabb { .. } | Obstacle::Cylinder { .. } => f64::NEG_INFINITY,
                    });
                }
                [clear - r0, g]
            })
            .collect()
    }

    /// Add the obstacle terms' violation of one block of candidates to `viol`.
    #[inline(never)]
    fn obstacle_violation(
        &self,
        shape: TubeShape,
        dc: &[Vec<[f64; BLOCK]>],
        a: &mut [[f64; BLOCK]],
        lane: &mut [f64],
        viol: &mut [f64; BLOCK],
    ) {
        for ((obstacles, ch), slack) in self.obstacles.iter().zip(&self.obstacle_slack) {
            // ‖d‖_∞ per lane over the position channels' coordinates
            let mut m = [0.0f64; BLOCK];
            for &c in ch {
                for (dj, p) in dc[c].iter().zip(&self.pivot[c]) {
                    for l in 0..BLOCK {
                        m[l] = m[l].max((dj[l] - p).abs());
                    }
                }
            }
            let hyperbox = shape == TubeShape::Hyperbox;
            for i in 0..self.samples {
                // sample-level broad phase: every lane's box provably clear of every sphere
                // (with a relative safety margin for rounding) contributes nothing
                if hyperbox {
                    let [s0, g] = slack[i];
                    if (0..BLOCK).all(|l| s0 - m[l] * g * (1.0 + 1e-9) > 0.0) {
                        continue;
                    }
                }
                let mut p = [[0.0; BLOCK]; 3];
                let mut r = [[0.0; BLOCK]; 3];
                for k in 0..3 {
                    let c = &self.channels[ch[k]];
                    (p[k], r[k]) = self.value_radius(shape, c, &dc[ch[k]], i, a, lane);
                }
                // broad phase across the lanes (vectorised): every lane's box far from
                // every sphere contributes nothing, exactly as `violation` would find
                let mut far = true;
                for o in &obstacles.obstacles {
                    match *o {
                        Obstacle::Sphere { center, radius } => {
                            for l in 0..BLOCK {
                                let d2 = (p[0][l] - center[0]).powi(2)
                                    + (p[1][l] - center[1]).powi(2)
                                    + (p[2][l] - center[2]).powi(2);
                                let reach = (radius
                                    + obstacles.clearance
                                    + r[0][l].abs()
                                    + r[1][l].abs()
                                    + r[2][l].abs())
                                    * (1.0 + 1e-9);
                                far &= d2 > reach * reach;
                            }
                        }
                        Obstacle::Aabb { .. } | Obstacle::Cylinder { .. } => far = false,
                    }
                }
                if far {
                    continue;
                }
                for l in 0..BLOCK {
                    let pl = [p[0][l], p[1][l], p[2][l]];
                    let rl = [r[0][l], r[1][l], r[2][l]];
                    viol[l] += obstacles.violation(&pl, &rl);
                }
            }
        }
    }

    /// Value and tube radius of channel `c` at sample `i` for one block of candidates
    /// (radius 0 on the first `skip` samples).
    #[inline(always)]
    fn value_radius(
        &self,
        shape: TubeShape,
        c: &Channel,
        dc: &[[f64; BLOCK]],
        i: usize,
        a: &mut [[f64; BLOCK]],
        lane: &mut [f64],
    ) -> ([f64; BLOCK], [f64; BLOCK]) {
        let ns = self.ns;
        let w = 1 + dc.len();
        let eval = |k: &[f64]| -> [f64; BLOCK] {
            let mut acc = [k[0]; BLOCK];
            for (g, dj) in k[1..w].iter().zip(dc) {
                for l in 0..BLOCK {
                    acc[l] += g * dj[l];
                }
            }
            acc
        };
        let k = &self.coefs[i * self.stride + c.offset..][..w * (1 + ns)];
        let v = eval(k);
        let mut rad = [0.0; BLOCK];
        if i >= self.skip {
            if shape == TubeShape::Hyperbox {
                for s in 0..ns {
                    let r = eval(&k[w * (1 + s)..]);
                    for l in 0..BLOCK {
                        rad[l] += r[l].abs();
                    }
                }
            } else {
                for s in 0..ns {
                    a[s] = eval(&k[w * (1 + s)..]);
                }
                for l in 0..BLOCK {
                    for s in 0..ns {
                        lane[s] = a[s][l];
                    }
                    rad[l] = shape.radius(lane);
                }
            }
        }
        (v, rad)
    }
}

/// Dense rows of `n + 1` coefficients (constant first) evaluated at `free`, offsets from
/// `base`.
fn superpose(rows: &[f64], free: &[f64], base: &[f64]) -> Vec<f64> {
    rows.chunks(base.len() + 1)
        .map(|r| {
            r[0] + r[1..]
                .iter()
                .zip(free.iter().zip(base))
                .map(|(g, (f, b))| g * (f - b))
                .sum::<f64>()
        })
        .collect()
}

/// Largest `|a − b|` relative to the largest `|a|` of the same row kind (`stride` kinds
/// interleaved).
fn deviation(truth: &[f64], approx: &[f64], stride: usize) -> f64 {
    let mut worst = 0.0f64;
    for kind in 0..stride {
        let scale = truth
            .iter()
            .skip(kind)
            .step_by(stride)
            .fold(0.0f64, |m, v| m.max(v.abs()));
        let err = truth
            .iter()
            .zip(approx)
            .skip(kind)
            .step_by(stride)
            .fold(0.0f64, |m, (a, b)| m.max((a - b).abs()));
        if err > 0.0 {
            worst = worst.max(if scale > 0.0 {
                err / scale
            } else {
                f64::INFINITY
            });
        }
    }
    worst
}
