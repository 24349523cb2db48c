//! Training data for the dynamics: episodes of steps, each step the object particles, the tool
//! (bubble) particles and their tactile codes at one time, and fixed-length sequences cut from
//! them and batched into tensors.
//!
//! A step here is one particle observation (a camera frame): the tool motion between two steps is
//! the action. Reading bags into episodes is the CLI's job (it runs the tactile encoder's core, the
//! same code the node runs); this module only holds and batches numbers.

use serde::{Deserialize, Serialize};
use tch::{Device, Tensor};

use crate::config::SceneLayout;
use crate::ModelError;

/// One time step of an episode.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct StepData {
    pub stamp_ns: i64,
    /// `O*P` object particles, object-major.
    pub objects: Vec<[f32; 3]>,
    /// `T*P` tool particles, tool-major.
    pub tools: Vec<[f32; 3]>,
    /// `T*P` tactile codes.
    pub codes: Vec<[f32; 5]>,
    /// Where the scene's last tool is the held object (`held_object_particles`): its pose in
    /// the grip at this step, so that the predictor can move it on from where it was last seen
    /// (see [`SequenceBatch::tools_at`]). `None` otherwise.
    #[serde(default)]
    pub held: Option<HeldStep>,
}

/// The held object (the rod) at one step, for a scene that has it as its last tool: the
/// end-effector pose and the object's particles in the end-effector frame.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct HeldStep {
    /// The end-effector rotation in the base frame, row-major.
    pub ee_rotation: [[f32; 3]; 3],
    /// The end-effector position in the base frame (m).
    pub ee_position: [f32; 3],
    /// The held object's `P` particles in the end-effector frame, as observed at this step.
    pub in_ee: Vec<[f32; 3]>,
}

impl HeldStep {
    /// A point of the end-effector frame in the base frame.
    pub fn to_base(&self, p: &[f32; 3]) -> [f32; 3] {
        let (r, t) = (&self.ee_rotation, &self.ee_position);
        std::array::from_fn(|i| r[i][0] * p[0] + r[i][1] * p[1] + r[i][2] * p[2] + t[i])
    }
}

/// One recorded episode.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct EpisodeData {
    /// Where it came from (the bag's directory name).
    pub name: String,
    /// The scenario label (for box pushing: box_1..box_4).
    pub scenario: String,
    pub layout: SceneLayout,
    pub steps: Vec<StepData>,
}

impl EpisodeData {
    /// Checks that every step has the layout's number of points and finite values.
    pub fn validate(&self) -> Result<(), ModelError> {
        let (o, t) = (self.layout.object_nodes() as usize, self.layout.tool_nodes() as usize);
        for (i, s) in self.steps.iter().enumerate() {
            if s.objects.len() != o || s.tools.len() != t || s.codes.len() != t {
                return Err(ModelError::Config(format!(
                    "{}: step {i} has {} object, {} tool points and {} codes; the layout wants {o}, {t}, {t}",
                    self.name,
                    s.objects.len(),
                    s.tools.len(),
                    s.codes.len()
                )));
            }
            if let Some(h) = &s.held {
                if h.in_ee.len() != self.layout.points as usize || h.in_ee.len() > t {
                    return Err(ModelError::Config(format!("{}: step {i} has {} held-object points; the layout wants {}", self.name, h.in_ee.len(), self.layout.points)));
                }
                let finite = h.in_ee.iter().flatten().chain(h.ee_rotation.iter().flatten()).chain(&h.ee_position).all(|x| x.is_finite());
                if !finite {
                    return Err(ModelError::Config(format!("{}: step {i} has a non-finite held-object pose or point", self.name)));
                }
            }
            let finite = s.objects.iter().chain(&s.tools).flatten().chain(s.codes.iter().flatten()).all(|x| x.is_finite());
            if !finite {
                return Err(ModelError::Config(format!("{}: step {i} has a non-finite value", self.name)));
            }
        }
        Ok(())
    }

    /// The push phases only: the steps where the tools' mean height (a held object's left out) is within `band_m` of its
    /// lowest value in the episode. Everything the recorded episodes do above that (lifting,
    /// travelling to the next push, descending) cannot move the objects and is dropped, so that a
    /// step of history is a step of pushing, as in the paper's data (its box-pushing trajectories
    /// take about 20 steps a push; our scripted episodes spend ~62% of their 10 Hz steps in
    /// transit). Where a transit is cut out, one step joins the end of a push to the start of the
    /// next: the tools jump and the objects stay, and the models see that as one large action.
    pub fn push_phase(&self, band_m: f32) -> EpisodeData {
        // The bubbles' height: a held object's points (the last tool) are left out.
        let height = |s: &StepData| {
            let bubbles = &s.tools[..s.tools.len() - s.held.as_ref().map_or(0, |h| h.in_ee.len().min(s.tools.len()))];
            bubbles.iter().map(|p| p[2]).sum::<f32>() / bubbles.len().max(1) as f32
        };
        let lowest = self.steps.iter().map(height).fold(f32::INFINITY, f32::min);
        EpisodeData { steps: self.steps.iter().filter(|s| height(s) <= lowest + band_m).cloned().collect(), ..self.clone() }
    }
}

/// A window of `len` consecutive steps of one episode.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Window {
    pub episode: usize,
    pub start: usize,
}

/// Every window of `len` steps, `stride` apart, of every episode long enough.
pub fn windows(episodes: &[EpisodeData], len: usize, stride: usize) -> Vec<Window> {
    let mut out = Vec::new();
    for (e, ep) in episodes.iter().enumerate() {
        let mut start = 0;
        while start + len <= ep.steps.len() {
            out.push(Window { episode: e, start });
            start += stride.max(1);
        }
    }
    out
}

/// A batch of windows as tensors.
#[derive(Debug)]
pub struct SequenceBatch {
    /// `[B, L, O*P, 3]`.
    pub objects: Tensor,
    /// `[B, L, T*P, 3]`.
    pub tools: Tensor,
    /// `[B, L, T*P, 5]`.
    pub codes: Tensor,
    /// Where the scene's last tool is the held object (every step has [`StepData::held`]).
    pub held: Option<HeldBatch>,
}

/// The held object of a batch's windows, per step: `[B, L, P, 3]` its particles in the
/// end-effector frame, `[B, L, 3, 3]` and `[B, L, 3]` the end effector's rotation and position.
#[derive(Debug)]
pub struct HeldBatch {
    pub in_ee: Tensor,
    pub ee_rotation: Tensor,
    pub ee_position: Tensor,
}

impl SequenceBatch {
    pub fn new(episodes: &[EpisodeData], windows: &[Window], len: usize, device: Device) -> SequenceBatch {
        let b = windows.len() as i64;
        let gather = |f: &dyn Fn(&StepData) -> Vec<f32>| -> Vec<f32> {
            windows.iter().flat_map(|w| episodes[w.episode].steps[w.start..w.start + len].iter().flat_map(f)).collect()
        };
        let objects = gather(&|s| s.objects.iter().flatten().copied().collect());
        let tools = gather(&|s| s.tools.iter().flatten().copied().collect());
        let codes = gather(&|s| s.codes.iter().flatten().copied().collect());
        let l = len as i64;
        let (o, t) = match windows.first() {
            Some(w) => (episodes[w.episode].layout.object_nodes(), episodes[w.episode].layout.tool_nodes()),
            None => (0, 0),
        };
        let all_held = !windows.is_empty() && windows.iter().all(|w| episodes[w.episode].steps[w.start..w.start + len].iter().all(|s| s.held.is_some()));
        let held = all_held.then(|| {
            let in_ee = gather(&|s| s.held.iter().flat_map(|h| h.in_ee.iter().flatten().copied()).collect());
            let rotation = gather(&|s| s.held.iter().flat_map(|h| h.ee_rotation.iter().flatten().copied()).collect());
            let position = gather(&|s| s.held.iter().flat_map(|h| h.ee_position).collect());
            HeldBatch {
                in_ee: Tensor::from_slice(&in_ee).view([b, l, -1, 3]).to_device(device),
                ee_rotation: Tensor::from_slice(&rotation).view([b, l, 3, 3]).to_device(device),
                ee_position: Tensor::from_slice(&position).view([b, l, 3]).to_device(device),
            }
        });
        SequenceBatch {
            objects: Tensor::from_slice(&objects).view([b, l, o, 3]).to_device(device),
            tools: Tensor::from_slice(&tools).view([b, l, t, 3]).to_device(device),
            codes: Tensor::from_slice(&codes).view([b, l, t, 5]).to_device(device),
            held,
        }
    }

    /// The tool particles at step `s` `[B, T*P, 3]` for sequences whose histories end at `ks`:
    /// as recorded, except that a held object (the last tool, where the batch has one) is, for a
    /// sequence past its history (`s > k`), the one last seen at step `k` moved rigidly with the
    /// end effector since. The estimator sees the held object (as the cameras would); the
    /// predictor cannot see how it will deflect or slip in the grip, only how the end effector
    /// moves. (The authors' code moves the rod on from a window's first step instead; see
    /// `model/checkpoints/README.md` for why this does not.)
    pub fn tools_at(&self, s: usize, ks: &[usize]) -> Tensor {
        let now = self.tools.select(1, s as i64);
        let Some(h) = &self.held else { return now };
        let moved: Vec<i64> = (0..ks.len()).filter(|&i| s > ks[i]).map(|i| i as i64).collect();
        if moved.is_empty() {
            return now;
        }
        let (t, p) = (now.size()[1], h.in_ee.size()[2]);
        let carried: Vec<Tensor> = moved
            .iter()
            .map(|&i| {
                let seen = h.in_ee.get(i).get(ks[i as usize] as i64);
                seen.matmul(&h.ee_rotation.get(i).get(s as i64).tr()) + h.ee_position.get(i).get(s as i64)
            })
            .collect();
        let idx = Tensor::from_slice(&moved).to_device(now.device());
        let rows = Tensor::cat(&[now.index_select(0, &idx).narrow(1, 0, t - p), Tensor::stack(&carried, 0)], 1);
        now.index_copy(0, &idx, &rows)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn episode(steps: usize) -> EpisodeData {
        let layout = SceneLayout { objects: 1, tools: 1, points: 2 };
        EpisodeData {
            name: "e".into(),
            scenario: "box_1".into(),
            layout,
            steps: (0..steps)
                .map(|i| StepData { stamp_ns: i as i64, objects: vec![[i as f32, 0.0, 0.0], [i as f32, 1.0, 0.0]], tools: vec![[0.0; 3]; 2], codes: vec![[i as f32; 5]; 2], held: None })
                .collect(),
        }
    }

    #[test]
    fn the_push_phase_keeps_the_steps_near_the_lowest_tool_height_in_order() {
        // Tool heights: transit at 0.10, pushes at 0.02-0.03 (with a 0.5 mm wobble), one descent
        // step at 0.045 (outside a 2 cm band) and one at 0.035 (inside).
        let heights = [0.10, 0.045, 0.035, 0.0205, 0.02, 0.03, 0.10, 0.10, 0.021, 0.10];
        let mut ep = episode(heights.len());
        for (s, h) in ep.steps.iter_mut().zip(heights) {
            s.tools = vec![[0.0, 0.0, h - 0.0005], [0.0, 0.0, h + 0.0005]];
        }
        let kept: Vec<i64> = ep.push_phase(0.02).steps.iter().map(|s| s.stamp_ns).collect();
        assert_eq!(kept, [2, 3, 4, 5, 8]);
        assert_eq!(ep.push_phase(1.0).steps.len(), heights.len());
        assert_eq!(ep.push_phase(0.02).scenario, "box_1");
    }

    #[test]
    fn windows_cover_each_episode_with_the_stride_and_batch_in_order() {
        let eps = [episode(30), episode(24), episode(40)];
        let w = windows(&eps, 25, 5);
        // 30 steps: starts 0, 5; 24: none; 40: 0, 5, 10, 15.
        assert_eq!(w.iter().map(|w| (w.episode, w.start)).collect::<Vec<_>>(), [(0, 0), (0, 5), (2, 0), (2, 5), (2, 10), (2, 15)]);
        let b = SequenceBatch::new(&eps, &w[1..3], 25, Device::Cpu);
        assert_eq!(b.objects.size(), [2, 25, 2, 3]);
        // Window (0, 5): step k has x = 5 + k.
        assert_eq!(b.objects.double_value(&[0, 3, 1, 0]), 8.0);
        assert_eq!(b.codes.double_value(&[1, 24, 0, 4]), 24.0);
        eps[0].validate().unwrap();
        let mut bad = episode(3);
        bad.steps[1].tools.pop();
        assert!(bad.validate().unwrap_err().to_string().contains("step 1"));
    }

    /// Two bubble points and a two-point held object (the last tool) per step: the end effector
    /// at x = 0.01 s, turned by 0.1 s rad about z, and the held object, in its frame, at
    /// `[0, 0, -0.1 - 0.001 s]` and `[0.001 s, 0, -0.05]` (it slips as it goes).
    fn held_episode(steps: usize) -> EpisodeData {
        let layout = SceneLayout { objects: 1, tools: 2, points: 2 };
        let mut ep = episode(steps);
        ep.layout = layout;
        for (i, s) in ep.steps.iter_mut().enumerate() {
            let (f, a) = (i as f32, 0.1 * i as f32);
            let held = HeldStep {
                ee_rotation: [[a.cos(), -a.sin(), 0.0], [a.sin(), a.cos(), 0.0], [0.0, 0.0, 1.0]],
                ee_position: [0.01 * f, 0.0, 0.2],
                in_ee: vec![[0.0, 0.0, -0.1 - 0.001 * f], [0.001 * f, 0.0, -0.05]],
            };
            s.tools = [vec![[0.01 * f, 0.05, 0.2 - 0.0001 * f], [0.01 * f, -0.05, 0.2]], held.in_ee.iter().map(|p| held.to_base(p)).collect()].concat();
            s.codes = vec![[f; 5]; 4];
            s.held = Some(held);
        }
        ep
    }

    #[test]
    fn past_its_history_a_sequence_moves_the_held_object_on_from_where_it_was_last_seen() {
        let ep = held_episode(6);
        ep.validate().unwrap();
        let b = SequenceBatch::new(std::slice::from_ref(&ep), &[Window { episode: 0, start: 1 }, Window { episode: 0, start: 0 }], 5, Device::Cpu);
        let close = |a: &[f32; 3], b: [f32; 3]| (0..3).all(|k| (a[k] - b[k]).abs() < 1e-6);
        let row = |t: &Tensor, i: i64, j: i64| -> [f32; 3] { std::array::from_fn(|k| t.double_value(&[i, j, k as i64]) as f32) };
        // Window step 3 (episode steps 4 and 3) with histories ending at window steps 1 and 3.
        let at = b.tools_at(3, &[1, 3]);
        assert_eq!(at.size(), [2, 4, 3]);
        // The first is past its history: its held object is the one seen at episode step 2, in
        // the grip, carried by step 4's end effector (turned 0.4 rad, at x = 0.04); the bubbles
        // are step 4's own.
        let a = 0.4f32;
        assert!(close(&row(&at, 0, 2), [0.04, 0.0, 0.2 - 0.102]), "{:?}", row(&at, 0, 2));
        assert!(close(&row(&at, 0, 3), [0.04 + 0.002 * a.cos(), 0.002 * a.sin(), 0.15]), "{:?}", row(&at, 0, 3));
        assert!(!close(&row(&at, 0, 3), ep.steps[4].tools[3]), "the slip since step 2 is not seen");
        assert!(close(&row(&at, 0, 0), ep.steps[4].tools[0]) && close(&row(&at, 0, 1), ep.steps[4].tools[1]));
        // The second is still in its history: everything as recorded at episode step 3.
        (0..4).for_each(|j| assert!(close(&row(&at, 1, j), ep.steps[3].tools[j as usize])));
        // At the last step of a history, moved on and seen are the same; in history, as recorded.
        assert!(b.tools_at(1, &[1, 1]).allclose(&b.tools.select(1, 1), 1e-6, 1e-7, false));
        assert!(b.tools_at(2, &[4, 4]).equal(&b.tools.select(1, 2)));
        // Without a held object nothing is replaced.
        let plain = SequenceBatch::new(&[episode(6)], &[Window { episode: 0, start: 0 }], 5, Device::Cpu);
        assert!(plain.held.is_none() && plain.tools_at(4, &[0]).equal(&plain.tools.select(1, 4)));
        // The push phases are chosen on the bubbles' height alone (0.25 mm apart here): with the
        // held object counted (it slips 1 mm a step), step 0 would be 1.4 mm above step 5,
        // outside a 1 mm band.
        assert_eq!(ep.push_phase(0.001).steps.len(), 6);
        // A held object with the wrong number of points or a NaN in its pose is refused.
        let mut bad = ep.clone();
        bad.steps[2].held.as_mut().unwrap().in_ee.pop();
        assert!(bad.validate().unwrap_err().to_string().contains("step 2 has 1 held-object points"));
        let mut bad = ep.clone();
        bad.steps[3].held.as_mut().unwrap().ee_position[1] = f32::NAN;
        assert!(bad.validate().unwrap_err().to_string().contains("step 3 has a non-finite held-object pose"));
    }
}
