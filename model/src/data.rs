//! Training data for the dynamics: episodes of steps, each step the object particles, the tool
//! (bubble) particles and their tactile codes at one time, and fixed-length sequences cut from
//! them and batched into tensors.
//!
//! A step here is one particle observation (a camera frame): the tool motion between two steps is
//! the action. Reading bags into episodes is the CLI's job (it runs the tactile encoder's core, the
//! same code the node runs); this module only holds and batches numbers.

use serde::{Deserialize, Serialize};
use tch::{Device, Tensor};

use crate::dynamics::SceneLayout;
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
            let finite = s.objects.iter().chain(&s.tools).flatten().chain(s.codes.iter().flatten()).all(|x| x.is_finite());
            if !finite {
                return Err(ModelError::Config(format!("{}: step {i} has a non-finite value", self.name)));
            }
        }
        Ok(())
    }

    /// The push phases only: the steps where the tools' mean height is within `band_m` of its
    /// lowest value in the episode. Everything the recorded episodes do above that (lifting,
    /// travelling to the next push, descending) cannot move the objects and is dropped, so that a
    /// step of history is a step of pushing, as in the paper's data (its box-pushing trajectories
    /// take about 20 steps a push; our scripted episodes spend ~62% of their 10 Hz steps in
    /// transit). Where a transit is cut out, one step joins the end of a push to the start of the
    /// next: the tools jump and the objects stay, and the models see that as one large action.
    pub fn push_phase(&self, band_m: f32) -> EpisodeData {
        let height = |s: &StepData| s.tools.iter().map(|p| p[2]).sum::<f32>() / s.tools.len().max(1) as f32;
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
        SequenceBatch {
            objects: Tensor::from_slice(&objects).view([b, l, o, 3]).to_device(device),
            tools: Tensor::from_slice(&tools).view([b, l, t, 3]).to_device(device),
            codes: Tensor::from_slice(&codes).view([b, l, t, 5]).to_device(device),
        }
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
                .map(|i| StepData { stamp_ns: i as i64, objects: vec![[i as f32, 0.0, 0.0], [i as f32, 1.0, 0.0]], tools: vec![[0.0; 3]; 2], codes: vec![[i as f32; 5]; 2] })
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
}
