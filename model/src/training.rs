//! Joint training of the estimator and the predictor (paper section 3.D, appendix A.2; DESIGN.md
//! section 3): sequences of 25 steps; a history length k ~ U(0, 24); the estimator runs the first
//! k steps from the observed particles of step 0 (touch, no vision), the predictor the rest with
//! the physics vectors the estimator reached; everything autoregressive; the loss is the MSE of the
//! object particle positions over all predicted steps. Adam 5e-4, batch 4, and the authors'
//! reduce-on-plateau schedule (factor 0.8, patience 3) on the validation loss after each epoch.
//!
//! The history length is drawn per sequence ([`predict_sequence_per_k`]). Adam is
//! [`crate::adam::Adam`], whose moments are saved beside the latest checkpoint
//! (`STEM.last.adam.safetensors`), so a resumed run continues the same optimisation.
//!
//! With [`TrainConfig::burn_in`] (not in the paper) each window starts from the memory the
//! estimator built along its episode up to the window ([`burn_in`]) instead of from nothing.
//! With [`TrainConfig::shuffle_physics`] (the authors' public code) the predictor of each
//! window is handed the physics vector of a window of the same box ([`same_box_partners`]).

use tch::nn;
use tch::{Device, Kind, Tensor};

use crate::adam::Adam;
use crate::rng::Rng;
use crate::checkpoint::Dynamics;
use crate::data::{windows, EpisodeData, SequenceBatch, StepData, Window};
use crate::estimator::{sample_physics0, EstimatorState, TouchStep};

pub mod run;

pub use crate::config::train::{Preset, TrainConfig};

/// Predicted object particles `[B, L-1, O*P, 3]` for steps 1..L of a batch, with history `k`,
/// and the physics vectors the predictor was given.
pub fn predict_sequence(model: &Dynamics, batch: &SequenceBatch, k: usize, no_tactile: bool, physics0: &Tensor) -> (Tensor, Tensor) {
    predict_sequence_with(model, batch, k, no_tactile, physics0, None)
}

/// [`predict_sequence`], with the predictor given `physics` instead of the estimator's physics
/// vectors when `Some` (the estimated particles are kept): with `physics0` it measures what the
/// estimated physics is worth to the prediction.
pub fn predict_sequence_with(model: &Dynamics, batch: &SequenceBatch, k: usize, no_tactile: bool, physics0: &Tensor, physics: Option<&Tensor>) -> (Tensor, Tensor) {
    predict_sequence_from(model, batch, k, no_tactile, physics0, physics, None)
}

/// Predicted object particles `[B, L-1, O*P, 3]` for steps 1..L of a batch with a history
/// length per sequence (`ks[i]` for sequence `i`, as the paper draws it). At each step the
/// sequences still in their history go through the estimator and the others through the
/// predictor with the physics their estimate ended on, each as one sub-batch (index_select /
/// index_copy), so the cost stays one network pass per sequence and step. `given`, when
/// `Some`, replaces the estimated physics for the predictor (see [`predict_sequence_with`]).
/// Returns the predictions and the physics vectors the predictor was given (or would have been).
pub fn predict_sequence_per_k(model: &Dynamics, batch: &SequenceBatch, ks: &[usize], no_tactile: bool, physics0: &Tensor, given: Option<&Tensor>) -> (Tensor, Tensor) {
    let run = run_sequence(model, batch, ks, no_tactile, physics0, given, false, None);
    (run.objects, run.physics)
}

/// [`predict_sequence_with`], the estimator starting from `memory` (see [`burn_in`]) when `Some`
/// instead of `physics0` and a zero LSTM state.
pub fn predict_sequence_from(model: &Dynamics, batch: &SequenceBatch, k: usize, no_tactile: bool, physics0: &Tensor, given: Option<&Tensor>, memory: Option<&Memory>) -> (Tensor, Tensor) {
    let b = batch.objects.size()[0] as usize;
    let run = run_sequence(model, batch, &vec![k; b], no_tactile, physics0, given, false, memory);
    (run.objects, run.physics)
}

/// The estimator's memory at the start of windows: physics vectors `[B, O, D]` and the LSTM
/// state (rows `i*O .. i*O + O` for window `i`).
#[derive(Debug)]
pub struct Memory {
    pub physics: Tensor,
    pub lstm: nn::LSTMState,
}

/// The memory each window starts from with [`TrainConfig::burn_in`]: from `physics0` `[B, O, D]`
/// and a zero LSTM state at its episode's first step, the estimator runs without gradients along
/// the episode's steps up to the window's start, on its own estimates of the particles from the
/// first step's observation (as `eval-latents` runs it along an episode), with the touch zeroed
/// when `no_tactile`. The windows go as one batch: at each step, those not yet at their start as
/// a sub-batch. A window at its episode's first step gets `physics0` and a zero state.
pub fn burn_in(model: &Dynamics, episodes: &[EpisodeData], windows: &[Window], no_tactile: bool, physics0: &Tensor) -> Memory {
    let device = physics0.device();
    let o = model.layout.objects;
    let rows_of = |steps: Vec<&StepData>, part: &dyn Fn(&StepData) -> Vec<f32>, width: i64| {
        let n = steps.len() as i64;
        let values: Vec<f32> = steps.into_iter().flat_map(part).collect();
        Tensor::from_slice(&values).view([n, -1, width]).to_device(device)
    };
    let objects = |s: &StepData| s.objects.iter().flatten().copied().collect::<Vec<f32>>();
    let tools = |s: &StepData| s.tools.iter().flatten().copied().collect::<Vec<f32>>();
    let codes = |s: &StepData| match no_tactile {
        true => vec![0.0; s.codes.len() * 5],
        false => s.codes.iter().flatten().copied().collect::<Vec<f32>>(),
    };
    tch::no_grad(|| {
        let first = rows_of(windows.iter().map(|w| &episodes[w.episode].steps[0]).collect(), &objects, 3);
        let mut state = model.estimator.initial_state(&first, physics0);
        let last = windows.iter().map(|w| w.start).max().unwrap_or(0);
        for s in 1..=last {
            let active: Vec<i64> = (0..windows.len() as i64).filter(|&i| windows[i as usize].start >= s).collect();
            let at = |t: usize| active.iter().map(|&i| &episodes[windows[i as usize].episode].steps[t]).collect::<Vec<_>>();
            let idx = Tensor::from_slice(&active).to_device(device);
            let rows: Vec<i64> = active.iter().flat_map(|&i| (0..o).map(move |j| i * o + j)).collect();
            let rows = Tensor::from_slice(&rows).to_device(device);
            let sub = EstimatorState { objects: state.objects.index_select(0, &idx), physics: state.physics.index_select(0, &idx), lstm: nn::LSTMState((state.lstm.h().index_select(1, &rows), state.lstm.c().index_select(1, &rows))) };
            let (tp, tn, cp, cn) = (rows_of(at(s - 1), &tools, 3), rows_of(at(s), &tools, 3), rows_of(at(s - 1), &codes, 5), rows_of(at(s), &codes, 5));
            let next = model.estimator.step(&sub, &TouchStep { tools_prev: &tp, tools_now: &tn, codes_prev: &cp, codes_now: &cn });
            state = EstimatorState {
                objects: state.objects.index_copy(0, &idx, &next.objects),
                physics: state.physics.index_copy(0, &idx, &next.physics),
                lstm: nn::LSTMState((state.lstm.h().index_copy(1, &rows, &next.lstm.h()), state.lstm.c().index_copy(1, &rows, &next.lstm.c()))),
            };
        }
        Memory { physics: state.physics, lstm: state.lstm }
    })
}

/// What [`run_sequence`] returns.
pub struct SequenceRun {
    /// Predicted object particles `[B, L-1, O*P, 3]`.
    pub objects: Tensor,
    /// The physics vectors the predictor was given (or would have been) `[B, O, D]`.
    pub physics: Tensor,
    /// With `touch` and a touch head: the mean squared error of the tactile codes the predictor
    /// predicted for its steps against the recorded ones (zeroed with `no_tactile`), over every
    /// predicted step, tool node and code component; `None` otherwise or when no sequence
    /// reached the predictor.
    pub touch_mse: Option<Tensor>,
}

/// [`predict_sequence_per_k`], and with `touch` the touch head's error ([`SequenceRun::touch_mse`]);
/// the estimator starts from `memory` when `Some` (see [`burn_in`]; `physics0` then only
/// matters through `given`).
#[allow(clippy::too_many_arguments)]
pub fn run_sequence(model: &Dynamics, batch: &SequenceBatch, ks: &[usize], no_tactile: bool, physics0: &Tensor, given: Option<&Tensor>, touch: bool, memory: Option<&Memory>) -> SequenceRun {
    run_sequence_with_partners(model, batch, ks, no_tactile, physics0, given, touch, memory, None)
}

/// [`run_sequence`]; with `partners` ([`TrainConfig::shuffle_physics`]) sequence `i` is
/// predicted with the physics vectors sequence `partners[i]` holds when `i` leaves its history
/// (after step `ks[i]`), frozen from then on, instead of its own; [`SequenceRun::physics`] is
/// then what each sequence was (or would have been) given. `given` takes precedence.
#[allow(clippy::too_many_arguments)]
pub fn run_sequence_with_partners(model: &Dynamics, batch: &SequenceBatch, ks: &[usize], no_tactile: bool, physics0: &Tensor, given: Option<&Tensor>, touch: bool, memory: Option<&Memory>, partners: Option<&[i64]>) -> SequenceRun {
    let (b, l) = (batch.objects.size()[0], batch.objects.size()[1] as usize);
    if let Some(p) = partners {
        assert_eq!(p.len() as i64, b, "one partner per sequence");
    }
    assert_eq!(ks.len() as i64, b, "one history length per sequence");
    let o = model.layout.objects;
    let device = batch.objects.device();
    let codes = if no_tactile { batch.codes.zeros_like() } else { batch.codes.shallow_clone() };
    let start = model.estimator.initial_state(&batch.objects.select(1, 0), physics0);
    let (mut objects, mut physics, mut h, mut c) = match memory {
        Some(m) => (start.objects, m.physics.shallow_clone(), m.lstm.h(), m.lstm.c()),
        None => (start.objects, start.physics, start.lstm.h(), start.lstm.c()),
    };
    // With partners: the physics each sequence is handed when it leaves its history. `hand`
    // gives the sequences `who` their partners' rows of `current`.
    let mut handed = physics.shallow_clone();
    let hand = |handed: &Tensor, current: &Tensor, p: &[i64], who: &[i64]| {
        let from: Vec<i64> = who.iter().map(|&i| p[i as usize]).collect();
        handed.index_copy(0, &Tensor::from_slice(who).to_device(device), &current.index_select(0, &Tensor::from_slice(&from).to_device(device)))
    };
    let mut out = Vec::with_capacity(l - 1);
    let mut touch_sq: Vec<Tensor> = Vec::new();
    let mut touch_n = 0i64;
    for s in 1..l {
        let (est, pred): (Vec<i64>, Vec<i64>) = (0..b).partition(|&i| s <= ks[i as usize]);
        // A held object is seen while the estimator runs and moved on with the tool after.
        let (tp, tn) = (batch.tools_at(s - 1, ks), batch.tools_at(s, ks));
        if !est.is_empty() {
            let idx = Tensor::from_slice(&est).to_device(device);
            // The LSTM state is per object: rows i*O .. i*O + O of sequence i.
            let rows: Vec<i64> = est.iter().flat_map(|&i| (0..o).map(move |j| i * o + j)).collect();
            let rows = Tensor::from_slice(&rows).to_device(device);
            let sub = EstimatorState { objects: objects.index_select(0, &idx), physics: physics.index_select(0, &idx), lstm: nn::LSTMState((h.index_select(1, &rows), c.index_select(1, &rows))) };
            let (cp, cn) = (codes.select(1, s as i64 - 1).index_select(0, &idx), codes.select(1, s as i64).index_select(0, &idx));
            let next = model.estimator.step(&sub, &TouchStep { tools_prev: &tp.index_select(0, &idx), tools_now: &tn.index_select(0, &idx), codes_prev: &cp, codes_now: &cn });
            objects = objects.index_copy(0, &idx, &next.objects);
            physics = physics.index_copy(0, &idx, &next.physics);
            h = h.index_copy(1, &rows, &next.lstm.h());
            c = c.index_copy(1, &rows, &next.lstm.c());
        }
        if let Some(p) = partners {
            // Those whose history ended at the step before take their partner's physics as it
            // stands now (a partner still in its history has had this step's update too).
            let leaving: Vec<i64> = pred.iter().copied().filter(|&i| ks[i as usize] + 1 == s).collect();
            if !leaving.is_empty() {
                handed = hand(&handed, &physics, p, &leaving);
            }
        }
        if !pred.is_empty() {
            let idx = Tensor::from_slice(&pred).to_device(device);
            let own = if partners.is_some() { &handed } else { &physics };
            let for_predictor = given.unwrap_or(own).index_select(0, &idx);
            let (from, tp, tn) = (objects.index_select(0, &idx), tp.index_select(0, &idx), tn.index_select(0, &idx));
            // The head only where its error is wanted (validation and evaluation skip it).
            let (next, felt) = match touch {
                true => model.predictor.step_with_touch(&from, &for_predictor, &tp, &tn),
                false => (model.predictor.step(&from, &for_predictor, &tp, &tn), None),
            };
            if let Some(felt) = felt {
                let recorded = codes.select(1, s as i64).index_select(0, &idx);
                touch_sq.push((felt - &recorded).square().sum(Kind::Float));
                touch_n += recorded.numel() as i64;
            }
            objects = objects.index_copy(0, &idx, &next);
        }
        out.push(objects.shallow_clone());
    }
    let touch_mse = (touch_n > 0).then(|| Tensor::stack(&touch_sq, 0).sum(Kind::Float) / touch_n as f64);
    if let Some(p) = partners {
        // Those that never left their history: what they would have been handed at the end.
        let stayed: Vec<i64> = (0..b).filter(|&i| ks[i as usize] + 1 >= l).collect();
        if !stayed.is_empty() {
            handed = hand(&handed, &physics, p, &stayed);
        }
        physics = handed;
    }
    SequenceRun { objects: Tensor::stack(&out, 1), physics: given.map(|g| g.shallow_clone()).unwrap_or(physics), touch_mse }
}

/// MSE of the object particles over steps 1..L, in m^2.
pub fn sequence_loss(model: &Dynamics, batch: &SequenceBatch, k: usize, no_tactile: bool, physics0: &Tensor) -> Tensor {
    sequence_loss_per_k(model, batch, &vec![k; batch.objects.size()[0] as usize], no_tactile, physics0)
}

/// [`sequence_loss`] with a history length per sequence (what training draws).
pub fn sequence_loss_per_k(model: &Dynamics, batch: &SequenceBatch, ks: &[usize], no_tactile: bool, physics0: &Tensor) -> Tensor {
    sequence_loss_given(model, batch, ks, no_tactile, physics0, None, None)
}

/// [`sequence_loss_per_k`]; with `oracle` (see [`oracle_physics`]) the estimator starts from it
/// and the predictor is given it in place of the estimated physics.
fn sequence_loss_given(model: &Dynamics, batch: &SequenceBatch, ks: &[usize], no_tactile: bool, physics0: &Tensor, oracle: Option<&Tensor>, memory: Option<&Memory>) -> Tensor {
    sequence_losses(model, batch, ks, no_tactile, physics0, oracle, false, memory, None).0
}

/// The position MSE (m^2) of [`sequence_loss_given`] and, with `touch`, the touch head's error
/// ([`SequenceRun::touch_mse`]).
#[allow(clippy::too_many_arguments)]
fn sequence_losses(model: &Dynamics, batch: &SequenceBatch, ks: &[usize], no_tactile: bool, physics0: &Tensor, oracle: Option<&Tensor>, touch: bool, memory: Option<&Memory>, partners: Option<&[i64]>) -> (Tensor, Option<Tensor>) {
    let run = run_sequence_with_partners(model, batch, ks, no_tactile, oracle.unwrap_or(physics0), oracle, touch, memory, partners);
    let l = batch.objects.size()[1];
    (run.objects.mse_loss(&batch.objects.narrow(1, 1, l - 1), tch::Reduction::Mean), run.touch_mse)
}

/// The privileged physics vectors of [`TrainConfig::oracle_scenarios`] for a batch of windows:
/// `[B, O, D]`, for every object 1 at the index of its episode's scenario in `scenarios` and 0
/// elsewhere (all 0 for a scenario not in the list, e.g. a box held out of training, or one
/// whose index is not below `D`). `None` when `scenarios` is empty.
pub fn oracle_physics(episodes: &[EpisodeData], windows: &[Window], scenarios: &[String], objects: i64, dim: i64, device: Device) -> Option<Tensor> {
    if scenarios.is_empty() {
        return None;
    }
    let (o, d) = (objects as usize, dim as usize);
    let mut v = vec![0f32; windows.len() * o * d];
    for (i, w) in windows.iter().enumerate() {
        if let Some(k) = scenarios.iter().position(|s| *s == episodes[w.episode].scenario).filter(|&k| k < d) {
            for j in 0..o {
                v[(i * o + j) * d + k] = 1.0;
            }
        }
    }
    Some(Tensor::from_slice(&v).view([windows.len() as i64, objects, dim]).to_device(device))
}

/// A random permutation of a batch's windows that moves each only among the windows whose
/// episodes have its scenario (box type), shuffled with `rng` (see
/// [`TrainConfig::shuffle_physics`]): entry `i` is the window whose physics window `i` is
/// predicted with. A window alone with its scenario in the batch keeps its own.
pub fn same_box_partners(episodes: &[EpisodeData], windows: &[Window], rng: &mut Rng) -> Vec<i64> {
    let mut partners: Vec<i64> = (0..windows.len() as i64).collect();
    // Each scenario's windows, in window order; scenarios in sorted order (so the draws are seeded).
    let mut groups: std::collections::BTreeMap<&str, Vec<i64>> = std::collections::BTreeMap::new();
    for (i, w) in windows.iter().enumerate() {
        groups.entry(episodes[w.episode].scenario.as_str()).or_default().push(i as i64);
    }
    for group in groups.into_values() {
        let mut shuffled = group.clone();
        rng.shuffle(&mut shuffled);
        for (&i, &j) in group.iter().zip(&shuffled) {
            partners[i as usize] = j;
        }
    }
    partners
}

/// Reduce-on-plateau: the rate is multiplied by `factor` after `patience` epochs without a new best.
pub struct Plateau {
    pub factor: f64,
    pub patience: usize,
    best: f64,
    bad: usize,
}

impl Plateau {
    pub fn new(factor: f64, patience: usize, best: f64) -> Plateau {
        Plateau { factor, patience, best, bad: 0 }
    }

    /// Returns the new learning rate.
    pub fn observe(&mut self, loss: f64, lr: f64) -> f64 {
        if loss < self.best * (1.0 - 1e-4) {
            self.best = loss;
            self.bad = 0;
            lr
        } else {
            self.bad += 1;
            if self.bad > self.patience {
                self.bad = 0;
                lr * self.factor
            } else {
                lr
            }
        }
    }
}

/// Validation loss (MSE, mm^2) with a fixed history length per window (`k = i mod L`), so
/// epochs are comparable.
pub fn validation_loss(model: &Dynamics, episodes: &[EpisodeData], windows: &[Window], cfg: &TrainConfig) -> f64 {
    if windows.is_empty() {
        return f64::NAN;
    }
    let device = model.vs.device();
    let mut total = 0.0;
    tch::no_grad(|| {
        for (i, w) in windows.iter().enumerate() {
            let batch = SequenceBatch::new(episodes, std::slice::from_ref(w), cfg.sequence_len, device);
            let physics0 = sample_physics0(1, model.layout.objects, model.config.physics_dim, model.config.physics_init_std, 1_000_003 + i as u64, device);
            let oracle = oracle_physics(episodes, std::slice::from_ref(w), &cfg.oracle_scenarios, model.layout.objects, model.config.physics_dim, device);
            let memory = cfg.burn_in.then(|| burn_in(model, episodes, std::slice::from_ref(w), cfg.no_tactile, &physics0));
            total += sequence_loss_given(model, &batch, &[i % cfg.sequence_len], cfg.no_tactile, &physics0, oracle.as_ref(), memory.as_ref()).double_value(&[]);
        }
    });
    total / windows.len() as f64 * 1e6
}

/// Progress of one epoch: (batch index, batches, running mean loss in mm^2).
pub type Progress<'a> = dyn FnMut(usize, usize, f64) + 'a;

/// The mean losses of a training epoch.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct EpochLosses {
    /// Position MSE (mm^2), what the validation loss measures.
    pub position_mm2: f64,
    /// The touch head's code MSE (code units^2) over the batches that reached the predictor;
    /// `None` with [`TrainConfig::touch_loss_weight`] 0.
    pub touch: Option<f64>,
}

/// One pass over the training windows in seeded order; returns the mean position MSE (mm^2)
/// and, with [`TrainConfig::touch_loss_weight`], the touch head's mean error. `progress` gets
/// the running mean position MSE.
pub fn train_epoch(
    model: &Dynamics,
    opt: &mut Adam,
    episodes: &[EpisodeData],
    train_windows: &[Window],
    cfg: &TrainConfig,
    rng: &mut Rng,
    progress: &mut Progress,
) -> EpochLosses {
    let device = model.vs.device();
    let mut order = train_windows.to_vec();
    rng.shuffle(&mut order);
    let batches: Vec<&[Window]> = order.chunks(cfg.batch_size.max(1)).collect();
    let mut total = 0.0;
    let (mut touch_total, mut touch_batches) = (0.0, 0usize);
    let touch = cfg.touch_loss_weight > 0.0;
    for (i, chunk) in batches.iter().enumerate() {
        let batch = SequenceBatch::new(episodes, chunk, cfg.sequence_len, device);
        // The history length k ~ U(0, L-1) per sequence (paper A.2).
        let ks: Vec<usize> = chunk.iter().map(|_| rng.below(cfg.sequence_len)).collect();
        let physics0 = sample_physics0(chunk.len() as i64, model.layout.objects, model.config.physics_dim, model.config.physics_init_std, rng.next_u64(), device);
        let oracle = oracle_physics(episodes, chunk, &cfg.oracle_scenarios, model.layout.objects, model.config.physics_dim, device);
        let memory = cfg.burn_in.then(|| burn_in(model, episodes, chunk, cfg.no_tactile, &physics0));
        let partners = cfg.shuffle_physics.then(|| same_box_partners(episodes, chunk, rng));
        let (position, touch_mse) = sequence_losses(model, &batch, &ks, cfg.no_tactile, &physics0, oracle.as_ref(), touch, memory.as_ref(), partners.as_deref());
        total += position.double_value(&[]) * 1e6;
        let loss = match touch_mse {
            Some(t) => {
                touch_total += t.double_value(&[]);
                touch_batches += 1;
                position + t * cfg.touch_loss_weight
            }
            None => position,
        };
        opt.backward_step(&loss);
        progress(i + 1, batches.len(), total / (i + 1) as f64);
    }
    EpochLosses { position_mm2: total / batches.len().max(1) as f64, touch: touch.then(|| touch_total / touch_batches.max(1) as f64) }
}

/// Splits episodes into training and validation windows.
pub fn split_windows(episodes: &[EpisodeData], validation: &[usize], cfg: &TrainConfig) -> (Vec<Window>, Vec<Window>) {
    let all = windows(episodes, cfg.sequence_len, cfg.stride);
    // Validation windows do not overlap each other: stride = sequence length.
    let val: Vec<Window> = windows(episodes, cfg.sequence_len, cfg.sequence_len).into_iter().filter(|w| validation.contains(&w.episode)).collect();
    let train = all.into_iter().filter(|w| !validation.contains(&w.episode)).collect();
    (train, val)
}

/// Adam at `lr` over every variable of the model.
pub fn optimizer(model: &Dynamics, lr: f64) -> Adam {
    Adam::new(&model.vs, lr)
}

/// Overall mean of a tensor as f64 (helper for reports).
pub fn mean(t: &Tensor) -> f64 {
    t.mean(Kind::Double).double_value(&[])
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::config::{DynamicsConfig, SceneLayout};

    /// A box of 20 particles in a row, pushed by two tools that move 5 mm a step along x.
    fn episode(steps: usize) -> EpisodeData {
        let layout = SceneLayout { objects: 1, tools: 2, points: 20 };
        let step = |t: usize| {
            let x = 0.005 * t as f32;
            StepData {
                stamp_ns: t as i64,
                objects: (0..20).map(|i| [0.1 + 0.01 * (i % 10) as f32 + 0.3 * x, 0.01 * (i / 10) as f32, 0.02]).collect(),
                tools: (0..40).map(|i| [x + 0.002 * (i % 20) as f32, 0.05 * (i / 20) as f32, 0.03]).collect(),
                codes: (0..40).map(|i| [(i as f32 * 0.1 + t as f32 * 0.3).sin(); 5]).collect(),
                held: None,
            }
        };
        EpisodeData { name: "e".into(), scenario: "box_1".into(), layout, steps: (0..steps).map(step).collect() }
    }

    /// [`episode`] with a held rod as a third tool: 20 points 8 cm below the tools' end effector
    /// (at the tools' x, 3 cm up), slipping 5 mm a step along x in the grip.
    fn held_episode(steps: usize) -> EpisodeData {
        let mut ep = episode(steps);
        ep.layout.tools = 3;
        for (t, s) in ep.steps.iter_mut().enumerate() {
            let held = crate::data::HeldStep {
                ee_rotation: [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]],
                ee_position: [0.005 * t as f32, 0.0, 0.03],
                in_ee: (0..20).map(|i| [0.005 * t as f32, 0.0, -0.08 + 0.004 * i as f32]).collect(),
            };
            s.tools.extend(held.in_ee.iter().map(|p| held.to_base(p)));
            s.codes.extend([[0.0; 5]; 20]);
            s.held = Some(held);
        }
        ep
    }

    #[test]
    fn the_predictor_moves_the_held_object_on_from_where_the_estimator_last_saw_it() {
        let _rng = crate::seeded_torch(31);
        let cfg = DynamicsConfig { hidden_dim: 16, lstm_hidden: 16, ..Default::default() };
        let eps = [held_episode(12)];
        eps[0].validate().unwrap();
        let model = Dynamics::new(&cfg, eps[0].layout, Device::Cpu).unwrap();
        randomise(&model);
        let windows = [Window { episode: 0, start: 0 }, Window { episode: 0, start: 2 }];
        let batch = SequenceBatch::new(&eps, &windows, 10, Device::Cpu);
        let physics0 = sample_physics0(2, 1, 16, 0.1, 6, Device::Cpu);
        let ks = [1usize, 2];
        let with = tch::no_grad(|| run_sequence(&model, &batch, &ks, false, &physics0, None, false, None)).objects;
        // The same windows with the rod as recorded at every step (it slips on past the history).
        let recorded = SequenceBatch { held: None, ..SequenceBatch::new(&eps, &windows, 10, Device::Cpu) };
        let seen = tch::no_grad(|| run_sequence(&model, &recorded, &ks, false, &physics0, None, false, None)).objects;
        for (i, &k) in ks.iter().enumerate() {
            let (i, k) = (i as i64, k as i64);
            // Output j is step j + 1: the same through the history (steps 1..=k), different
            // from the first predicted step on (where the rod has slipped 5 mm since it was seen).
            let same = (with.get(i).narrow(0, 0, k) - seen.get(i).narrow(0, 0, k)).abs().max().double_value(&[]);
            let apart = (with.get(i).get(k) - seen.get(i).get(k)).abs().max().double_value(&[]);
            assert!(same < 1e-7 && apart > 1e-6, "window {i}: {same} m apart in the history, {apart} m at its first predicted step");
        }
        // And by hand: the predictor's steps take the tools of SequenceBatch::tools_at.
        let (mut objects, mut physics) = (batch.objects.get(0).narrow(0, 0, 1), physics0.narrow(0, 0, 1));
        let mut state = model.estimator.initial_state(&objects, &physics);
        let one = |t: Tensor| t.narrow(0, 0, 1);
        tch::no_grad(|| {
            for s in 1..10 {
                let (tp, tn) = (one(batch.tools_at(s - 1, &ks)), one(batch.tools_at(s, &ks)));
                if s <= ks[0] {
                    let (cp, cn) = (one(batch.codes.select(1, s as i64 - 1)), one(batch.codes.select(1, s as i64)));
                    state = model.estimator.step(&state, &TouchStep { tools_prev: &tp, tools_now: &tn, codes_prev: &cp, codes_now: &cn });
                    (objects, physics) = (state.objects.shallow_clone(), state.physics.shallow_clone());
                } else {
                    objects = model.predictor.step(&objects, &physics, &tp, &tn);
                }
                let d = (&objects - with.get(0).get(s as i64 - 1).unsqueeze(0)).abs().max().double_value(&[]);
                assert!(d < 1e-5, "step {s}: {d} m from run_sequence");
            }
        });
    }

    /// Every weight drawn from N(0, 0.3^2) (libtorch's generator, seeded by the caller): non-zero
    /// heads, so the estimator, the physics update and the predictor all move things.
    fn randomise(model: &Dynamics) {
        tch::no_grad(|| {
            for mut v in model.vs.trainable_variables() {
                let r = v.randn_like() * 0.3;
                v.copy_(&r);
            }
        });
    }

    /// One 12-step episode, three 10-step windows of it starting at steps 0, 1 and 2, a small
    /// randomised model (libtorch's generator seeded by the caller), the windows' batch and xi_0.
    fn three_windows() -> ([EpisodeData; 1], [Window; 3], Dynamics, SequenceBatch, Tensor) {
        let cfg = DynamicsConfig { hidden_dim: 16, lstm_hidden: 16, ..Default::default() };
        let eps = [episode(12)];
        let model = Dynamics::new(&cfg, eps[0].layout, Device::Cpu).unwrap();
        randomise(&model);
        let windows = [Window { episode: 0, start: 0 }, Window { episode: 0, start: 1 }, Window { episode: 0, start: 2 }];
        let batch = SequenceBatch::new(&eps, &windows, 10, Device::Cpu);
        let physics0 = sample_physics0(3, 1, 16, 0.1, 4, Device::Cpu);
        (eps, windows, model, batch, physics0)
    }

    #[test]
    fn a_history_length_per_sequence_equals_each_sequence_predicted_alone() {
        let _rng = crate::seeded_torch(21);
        let (eps, windows, model, batch, physics0) = three_windows();
        let ks = [0usize, 7, 3];
        let (together, _) = tch::no_grad(|| predict_sequence_per_k(&model, &batch, &ks, false, &physics0, None));
        assert_eq!(together.size(), [3, 9, 20, 3]);
        for (i, &k) in ks.iter().enumerate() {
            let one = SequenceBatch::new(&eps, &windows[i..i + 1], 10, Device::Cpu);
            let (alone, _) = tch::no_grad(|| predict_sequence(&model, &one, k, false, &physics0.narrow(0, i as i64, 1)));
            let diff = (together.narrow(0, i as i64, 1) - &alone).abs().max().double_value(&[]);
            let moved = (&alone - one.objects.narrow(1, 0, 1)).abs().max().double_value(&[]);
            assert!(moved > 1e-3 && diff < 1e-5, "sequence {i} (k = {k}): differs by {diff} m, moves {moved} m");
        }
        // Another k for one sequence changes that sequence's prediction and no other's.
        let (other, _) = tch::no_grad(|| predict_sequence_per_k(&model, &batch, &[0, 2, 3], false, &physics0, None));
        let by_sequence: Vec<f64> = (0..3).map(|i| (other.get(i) - together.get(i)).abs().max().double_value(&[])).collect();
        assert!(by_sequence[1] > 1e-4 && by_sequence[0] < 1e-6 && by_sequence[2] < 1e-6, "{by_sequence:?}");
    }

    #[test]
    fn same_box_partners_permute_windows_only_among_those_of_the_same_box() {
        let mut eps: Vec<EpisodeData> = ["box_1", "box_2", "box_1", "box_1", "box_3"].iter().map(|s| EpisodeData { scenario: s.to_string(), ..episode(3) }).collect();
        eps[4].name = "other".into();
        let windows: Vec<Window> = (0..eps.len()).map(|episode| Window { episode, start: 0 }).collect();
        let mut rng = Rng::new(5);
        let mut seen = std::collections::BTreeSet::new();
        for _ in 0..200 {
            let p = same_box_partners(&eps, &windows, &mut rng);
            let mut sorted = p.clone();
            sorted.sort_unstable();
            assert_eq!(sorted, [0, 1, 2, 3, 4], "{p:?} is not a permutation");
            for (i, &j) in p.iter().enumerate() {
                assert_eq!(eps[i].scenario, eps[j as usize].scenario, "window {i} given window {j}'s physics: {p:?}");
                seen.insert((i, j));
            }
        }
        // Alone with their box, windows 1 and 4 keep their own; each box_1 window meets all three.
        for i in [0, 2, 3] {
            for j in [0, 2, 3] {
                assert!(seen.contains(&(i, j)), "window {i} never given window {j}'s physics");
            }
        }
        assert!(!seen.contains(&(1, 0)) && seen.contains(&(1, 1)) && seen.contains(&(4, 4)));
        // Seeded: the same draws again.
        let (mut a, mut b) = (Rng::new(9), Rng::new(9));
        assert_eq!(same_box_partners(&eps, &windows, &mut a), same_box_partners(&eps, &windows, &mut b));
    }

    #[test]
    fn a_shuffled_window_is_predicted_with_its_partners_physics_as_it_stood_when_the_window_left_its_history() {
        let _rng = crate::seeded_torch(29);
        let (_, _, model, batch, physics0) = three_windows();
        let ks = [2usize, 6, 9];
        let partners = [1i64, 2, 0];
        let run = |ks: &[usize], given: Option<&Tensor>, partners: Option<&[i64]>| tch::no_grad(|| run_sequence_with_partners(&model, &batch, ks, false, &physics0, given, false, None, partners));
        // Identity partners change nothing.
        let (plain, same) = (run(&ks, None, None), run(&ks, None, Some(&[0, 1, 2])));
        assert!((&plain.objects - &same.objects).abs().max().double_value(&[]) < 1e-7);
        assert!((&plain.physics - &same.physics).abs().max().double_value(&[]) < 1e-7);
        // Window 0 leaves after step 2 and takes window 1's physics after its step 3; window 1
        // leaves after 6 and takes window 2's after its step 7; window 2 never leaves and ends
        // with window 0's, frozen after its step 2.
        let at = run(&[2, 3, 7], None, None).physics;
        let expected = Tensor::stack(&[at.get(1), at.get(2), at.get(0)], 0);
        let shuffled = run(&ks, None, Some(&partners));
        let diff = (&shuffled.physics - &expected).abs().max().double_value(&[]);
        let apart = (&at.get(1) - &at.get(0)).abs().max().double_value(&[]);
        assert!(diff < 1e-6 && apart > 1e-4, "handed physics off by {diff}; windows' physics {apart} apart");
        // And the predictions are those made with that physics given.
        let given = run(&ks, Some(&expected), None);
        let diff = (&shuffled.objects - &given.objects).abs().max().double_value(&[]);
        let changed = (&shuffled.objects - &plain.objects).abs().max().double_value(&[]);
        assert!(diff < 1e-6 && changed > 1e-5, "predictions off by {diff} m; the shuffle moved them {changed} m");
    }

    #[test]
    fn a_burned_in_window_starts_from_the_estimator_run_along_its_episode_so_far() {
        let _rng = crate::seeded_torch(23);
        let cfg = DynamicsConfig { hidden_dim: 16, lstm_hidden: 16, ..Default::default() };
        let eps = [episode(12), episode(9)];
        let model = Dynamics::new(&cfg, eps[0].layout, Device::Cpu).unwrap();
        randomise(&model);
        let windows = [Window { episode: 0, start: 5 }, Window { episode: 1, start: 0 }, Window { episode: 0, start: 3 }];
        let physics0 = sample_physics0(3, 1, 16, 0.1, 8, Device::Cpu);
        let memory = burn_in(&model, &eps, &windows, false, &physics0);
        assert_eq!(memory.physics.size(), [3, 1, 16]);
        let rows = |v: Vec<f32>, width: i64| Tensor::from_slice(&v).view([1, -1, width]);
        let diff = |a: &Tensor, b: &Tensor| (a - b).abs().max().double_value(&[]);
        for (i, w) in windows.iter().enumerate() {
            // By hand, one window at a time: the estimator along the episode from step 0.
            let ep = &eps[w.episode];
            let at = |t: usize| &ep.steps[t];
            let mut state = model.estimator.initial_state(&rows(at(0).objects.iter().flatten().copied().collect(), 3), &physics0.narrow(0, i as i64, 1));
            for s in 1..=w.start {
                let (tp, tn) = (rows(at(s - 1).tools.iter().flatten().copied().collect(), 3), rows(at(s).tools.iter().flatten().copied().collect(), 3));
                let (cp, cn) = (rows(at(s - 1).codes.iter().flatten().copied().collect(), 5), rows(at(s).codes.iter().flatten().copied().collect(), 5));
                state = tch::no_grad(|| model.estimator.step(&state, &TouchStep { tools_prev: &tp, tools_now: &tn, codes_prev: &cp, codes_now: &cn }));
            }
            let i = i as i64;
            let (dp, dh, dc) = (diff(&memory.physics.narrow(0, i, 1), &state.physics), diff(&memory.lstm.h().narrow(1, i, 1), &state.lstm.h()), diff(&memory.lstm.c().narrow(1, i, 1), &state.lstm.c()));
            assert!(dp < 1e-5 && dh < 1e-5 && dc < 1e-5, "window {i}: physics {dp}, h {dh}, c {dc} from the estimator run by hand");
        }
        // The window at its episode's first step starts from xi_0 and a zero state; the others do not.
        assert_eq!(diff(&memory.physics.narrow(0, 1, 1), &physics0.narrow(0, 1, 1)), 0.0);
        assert_eq!(memory.lstm.h().narrow(1, 1, 1).abs().max().double_value(&[]), 0.0);
        let moved = diff(&memory.physics.narrow(0, 0, 1), &physics0.narrow(0, 0, 1));
        assert!(moved > 1e-3, "five steps of burn-in moved xi by {moved}");
        // Without touch, the burn-in reaches another memory.
        let blind = burn_in(&model, &eps, &windows, true, &physics0);
        assert!(diff(&blind.physics.narrow(0, 0, 1), &memory.physics.narrow(0, 0, 1)) > 1e-4);
        // A window predicted from the start (k = 0) is predicted with the burned-in physics.
        let batch = SequenceBatch::new(&eps, &windows, 4, Device::Cpu);
        let (from, _) = tch::no_grad(|| predict_sequence_from(&model, &batch, 0, false, &physics0, None, Some(&memory)));
        let (given, _) = tch::no_grad(|| predict_sequence_with(&model, &batch, 0, false, &physics0, Some(&memory.physics)));
        let (fresh, _) = tch::no_grad(|| predict_sequence_with(&model, &batch, 0, false, &physics0, None));
        assert!(diff(&from, &given) < 1e-6, "k = 0 predicts with the memory's physics");
        assert!(diff(&from.narrow(0, 0, 1), &fresh.narrow(0, 0, 1)) > 1e-5, "the memory changed the prediction");
    }

    #[test]
    fn the_oracle_physics_is_the_scenarios_one_hot_and_replaces_the_estimated_physics() {
        let _rng = crate::seeded_torch(22);
        let cfg = DynamicsConfig { hidden_dim: 16, lstm_hidden: 16, ..Default::default() };
        let mut eps = vec![episode(12), episode(12), episode(12)];
        eps[1].scenario = "box_3".into();
        eps[2].scenario = "box_4".into();
        let windows = [Window { episode: 0, start: 0 }, Window { episode: 1, start: 1 }, Window { episode: 2, start: 2 }];
        let scenarios = vec!["box_1".to_string(), "box_2".into(), "box_3".into()];
        assert!(oracle_physics(&eps, &windows, &[], 1, 16, Device::Cpu).is_none());
        let oracle = oracle_physics(&eps, &windows, &scenarios, 1, 16, Device::Cpu).unwrap();
        assert_eq!(oracle.size(), [3, 1, 16]);
        let hot: Vec<Vec<f32>> = (0..3).map(|i| Vec::try_from(oracle.get(i).reshape([-1])).unwrap()).collect();
        let expect = |k: Option<usize>| (0..16).map(|j| if Some(j) == k { 1.0 } else { 0.0 }).collect::<Vec<f32>>();
        // box_1 is index 0, box_3 index 2; box_4 is not in the list: no label, all zero.
        assert_eq!(hot, vec![expect(Some(0)), expect(Some(2)), expect(None)]);

        let model = Dynamics::new(&cfg, eps[0].layout, Device::Cpu).unwrap();
        randomise(&model);
        // The validation loss with the oracle is the loss of predictions given the one-hot codes,
        // window by window (k = i mod L), and differs from the loss with the estimated physics.
        let train = TrainConfig { sequence_len: 10, oracle_scenarios: scenarios.clone(), ..Default::default() };
        let with = validation_loss(&model, &eps, &windows, &train);
        let without = validation_loss(&model, &eps, &windows, &TrainConfig { oracle_scenarios: Vec::new(), ..train.clone() });
        let mut by_hand = 0.0;
        for (i, w) in windows.iter().enumerate() {
            let batch = SequenceBatch::new(&eps, std::slice::from_ref(w), 10, Device::Cpu);
            let one = oracle.narrow(0, i as i64, 1);
            let (pred, given) = tch::no_grad(|| predict_sequence_per_k(&model, &batch, &[i % 10], false, &one, Some(&one)));
            assert!(given.equal(&one));
            by_hand += f64::try_from(pred.mse_loss(&batch.objects.narrow(1, 1, 9), tch::Reduction::Mean)).unwrap();
        }
        by_hand = by_hand / 3.0 * 1e6;
        assert!((with - by_hand).abs() < 1e-6 * by_hand, "with the oracle {with} mm^2, by hand {by_hand}");
        assert!((with - without).abs() > 1e-3, "the oracle changed nothing: {with} vs {without}");
    }

    #[test]
    fn the_touch_head_scores_the_predictors_steps_leaves_the_particles_alone_and_teaches_the_physics_lstm() {
        let _rng = crate::seeded_torch(23);
        let eps = [episode(12)];
        let with_head = |touch_head: bool| {
            let cfg = DynamicsConfig { hidden_dim: 16, lstm_hidden: 16, touch_head, ..Default::default() };
            let model = Dynamics::new(&cfg, eps[0].layout, Device::Cpu).unwrap();
            tch::no_grad(|| {
                for (name, mut v) in model.vs.variables() {
                    // The same draw for the shared variables whether or not the head exists.
                    let mut g = Rng::new(name.bytes().fold(7u64, |h, b| h.wrapping_mul(31).wrapping_add(b as u64)));
                    // Small, so the estimator's steps leave the box within the tools' radius (a box
                    // moved out of it sends the tools nothing, and their touch no gradient).
                    let vals: Vec<f32> = (0..v.numel()).map(|_| (g.below(2001) as f32 / 1000.0 - 1.0) * 0.15).collect();
                    v.copy_(&Tensor::from_slice(&vals).view(v.size().as_slice()));
                }
            });
            model
        };
        let (model, plain) = (with_head(true), with_head(false));
        let windows = [Window { episode: 0, start: 0 }, Window { episode: 0, start: 2 }];
        let batch = SequenceBatch::new(&eps, &windows, 10, Device::Cpu);
        let physics0 = sample_physics0(2, 1, 16, 0.1, 5, Device::Cpu);
        let ks = [0usize, 4];

        // The head changes no predicted particle, and is scored only when asked.
        let run = tch::no_grad(|| run_sequence(&model, &batch, &ks, false, &physics0, None, true, None));
        let (without, _) = tch::no_grad(|| predict_sequence_per_k(&plain, &batch, &ks, false, &physics0, None));
        assert!(run.objects.allclose(&without, 1e-6, 1e-7, false), "the touch head moved the particles");
        assert!(tch::no_grad(|| run_sequence(&model, &batch, &ks, false, &physics0, None, false, None)).touch_mse.is_none());
        assert!(tch::no_grad(|| run_sequence(&plain, &batch, &ks, false, &physics0, None, true, None)).touch_mse.is_none());
        // All history (k = L-1): the predictor takes no step, nothing to score.
        assert!(tch::no_grad(|| run_sequence(&model, &batch, &[9, 9], false, &physics0, None, true, None)).touch_mse.is_none());

        // By hand for k = 0 (every step the predictor's): the mean over steps 1..L, tool nodes and
        // code components of (predicted - recorded)^2, the recorded codes zeroed without touch.
        for no_tactile in [false, true] {
            let one = SequenceBatch::new(&eps, &windows[..1], 10, Device::Cpu);
            let p0 = physics0.narrow(0, 0, 1);
            let got = tch::no_grad(|| run_sequence(&model, &one, &[0], no_tactile, &p0, None, true, None)).touch_mse.unwrap().double_value(&[]);
            let (mut objects, mut sq, mut n) = (one.objects.select(1, 0), 0.0, 0i64);
            tch::no_grad(|| {
                for s in 1..10 {
                    let (next, felt) = model.predictor.step_with_touch(&objects, &p0, &one.tools.select(1, s - 1), &one.tools.select(1, s));
                    let felt = felt.unwrap();
                    assert_eq!(felt.size(), [1, 40, 5]);
                    let recorded = if no_tactile { one.codes.select(1, s).zeros_like() } else { one.codes.select(1, s) };
                    sq += f64::try_from((felt - &recorded).square().sum(Kind::Double)).unwrap();
                    n += recorded.numel() as i64;
                    objects = next;
                }
            });
            let by_hand = sq / n as f64;
            assert!((got - by_hand).abs() < 1e-5 * by_hand, "no_tactile {no_tactile}: touch MSE {got}, by hand {by_hand}");
        }

        // The predictor sees no touch: the error's gradient reaches the estimator's physics LSTM
        // through the physics vectors the predictor is given (sequence 1 has 4 history steps;
        // sequence 0 none, so its physics is xi_0, a constant).
        let run = run_sequence(&model, &batch, &ks, false, &physics0, None, true, None);
        run.touch_mse.as_ref().unwrap().backward();
        let vars = model.vs.variables();
        let grad = |name: &str| vars[name].grad().abs().sum(Kind::Double).double_value(&[]);
        assert!(grad("estimator.physics_lstm.weight_ih_l0") > 0.0 && grad("estimator.physics_head.l0.weight") > 0.0);
        assert!(grad("predictor.touch_head.l0.weight") > 0.0);
    }
}
