//! Running statistics along an episode, the model-free references of the latent probe: what a
//! linear probe can read from the objects' observed motion, the tactile codes and the bubbles' raw
//! force readings, without the learned estimator; and the step of the first contact.
//!
//! Each `*_stats` function returns one row per step `t` from 0 (zeros: nothing seen yet), the
//! statistics of steps `1..=t`.

use robopack_model::data::EpisodeData;

/// Running statistics of the objects' motion over steps `1..=t`, for every `t` up to `steps`:
/// the objects' summed centroid travel (mm), their summed absolute turn about the vertical
/// (degrees, from a 2-D Procrustes fit of the centred points), the tools' travel (mm; steps where
/// the tools jump more than 2 cm, the joins between push phases, are left out), and the two
/// ratios: object travel per tool travel and turn per object travel. Row 0 is zeros.
pub fn motion_stats(ep: &EpisodeData, steps: usize) -> Vec<Vec<f64>> {
    let (o, p) = (ep.layout.objects as usize, ep.layout.points as usize);
    let centroid = |pts: &[[f32; 3]]| {
        let n = pts.len().max(1) as f64;
        pts.iter().fold([0.0f64; 3], |acc, q| [acc[0] + q[0] as f64 / n, acc[1] + q[1] as f64 / n, acc[2] + q[2] as f64 / n])
    };
    let dist = |a: [f64; 3], b: [f64; 3]| ((a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2) + (a[2] - b[2]).powi(2)).sqrt();
    let (mut travel, mut turn, mut tool) = (0.0f64, 0.0f64, 0.0f64);
    let mut rows = vec![vec![0.0; 5]];
    for s in 1..=steps.min(ep.steps.len().saturating_sub(1)) {
        let (a, b) = (&ep.steps[s - 1], &ep.steps[s]);
        for k in 0..o {
            let (pa, pb) = (&a.objects[k * p..(k + 1) * p], &b.objects[k * p..(k + 1) * p]);
            let (ca, cb) = (centroid(pa), centroid(pb));
            travel += dist(ca, cb) * 1e3;
            let (mut cross, mut dot) = (0.0f64, 0.0f64);
            for (qa, qb) in pa.iter().zip(pb) {
                let (xa, ya) = (qa[0] as f64 - ca[0], qa[1] as f64 - ca[1]);
                let (xb, yb) = (qb[0] as f64 - cb[0], qb[1] as f64 - cb[1]);
                cross += xa * yb - ya * xb;
                dot += xa * xb + ya * yb;
            }
            turn += cross.atan2(dot).abs().to_degrees();
        }
        let moved = dist(centroid(&a.tools), centroid(&b.tools));
        if moved < 0.02 {
            tool += moved * 1e3;
        }
        rows.push(vec![travel, turn, tool, travel / (tool + 1.0), turn / (travel + 1.0)]);
    }
    rows
}

/// Running statistics of the bubbles' force readings (`forces`: per step and bubble
/// `[fx, fy, max_flow]`, see [`episodes::ForceReadings`]) at steps 0..=`steps` (zeros at 0): over steps
/// 1..=t, per bubble the mean of each reading, the mean of its magnitude and its peak magnitude,
/// 9 numbers per bubble.
pub fn force_stats_of(forces: &[Vec<[f32; 3]>], steps: usize) -> Vec<Vec<f64>> {
    let bubbles = forces.first().map_or(0, |f| f.len());
    let (mut sum, mut magnitude, mut peak) = (vec![0.0f64; 3 * bubbles], vec![0.0f64; 3 * bubbles], vec![0.0f64; 3 * bubbles]);
    let mut rows = vec![vec![0.0; 9 * bubbles]];
    for (t, step) in forces.iter().enumerate().skip(1).take(steps) {
        for (k, v) in step.iter().flatten().enumerate() {
            let v = *v as f64;
            sum[k] += v;
            magnitude[k] += v.abs();
            peak[k] = peak[k].max(v.abs());
        }
        rows.push(sum.iter().map(|v| v / t as f64).chain(magnitude.iter().map(|v| v / t as f64)).chain(peak.iter().copied()).collect());
    }
    rows
}

/// How far an object's centroid must be from where it started for [`first_motion_step`].
pub const FIRST_MOTION_M: f64 = 0.001;

/// The first step (up to `steps`) at which an object's centroid is more than
/// [`FIRST_MOTION_M`] in the plane from where it was at step 0: the first contact's step, in a
/// history of the episode's steps (a push moves the box 1-3 mm a step; settling moves it
/// hundredths of a millimetre). `None` where nothing moves that far.
pub fn first_motion_step(ep: &EpisodeData, steps: usize) -> Option<usize> {
    let (o, p) = (ep.layout.objects as usize, ep.layout.points as usize);
    let centre = |pts: &[[f32; 3]]| pts.iter().fold([0.0f64; 2], |acc, q| [acc[0] + q[0] as f64 / p as f64, acc[1] + q[1] as f64 / p as f64]);
    let start = ep.steps.first()?;
    (1..=steps.min(ep.steps.len().saturating_sub(1))).find(|&s| {
        (0..o).any(|k| {
            let (a, b) = (centre(&start.objects[k * p..(k + 1) * p]), centre(&ep.steps[s].objects[k * p..(k + 1) * p]));
            ((a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2)).sqrt() > FIRST_MOTION_M
        })
    })
}

/// Running statistics of the tactile codes at steps 0..=`steps` (zeros at 0): over steps
/// 1..=t, the mean of the codes and of their magnitudes over a group's points, and the peak
/// magnitude over its points and steps, 15 numbers per group; `groups` equal groups of
/// consecutive points (1: both bubbles pooled; the tool count: per bubble).
pub fn touch_stats_of(ep: &EpisodeData, steps: usize, groups: usize) -> Vec<Vec<f64>> {
    let groups = groups.max(1);
    let mut sums = vec![0.0f64; 10 * groups];
    let mut peaks = vec![0.0f64; 5 * groups];
    let mut rows = vec![vec![0.0f64; 15 * groups]];
    for s in 1..=steps.min(ep.steps.len().saturating_sub(1)) {
        let codes = &ep.steps[s].codes;
        let per_group = (codes.len() / groups).max(1);
        let share = 1.0 / per_group as f64;
        for (i, c) in codes.iter().enumerate() {
            let g = (i / per_group).min(groups - 1);
            for k in 0..5 {
                sums[10 * g + k] += c[k] as f64 * share;
                sums[10 * g + 5 + k] += (c[k] as f64).abs() * share;
                peaks[5 * g + k] = peaks[5 * g + k].max((c[k] as f64).abs());
            }
        }
        rows.push((0..groups).flat_map(|g| sums[10 * g..10 * g + 10].iter().map(|v| v / s as f64).chain(peaks[5 * g..5 * g + 5].iter().copied()).collect::<Vec<_>>()).collect());
    }
    rows
}

#[cfg(test)]
mod tests {
    use super::*;
    use robopack_model::config::SceneLayout;
    use robopack_model::data::StepData;

    #[test]
    fn motion_stats_measure_a_known_slide_and_turn() {
        // A square of 4 points that moves 2 mm along x and turns 1 degree per step, pushed by a
        // tool that moves 4 mm per step; at step 2 the tool jumps 5 cm (a join between pushes).
        let layout = SceneLayout { objects: 1, tools: 1, points: 4 };
        let corners = [[0.01f64, 0.01], [-0.01, 0.01], [-0.01, -0.01], [0.01, -0.01]];
        let step = |s: usize| {
            let (a, x) = ((s as f64).to_radians(), 0.3 + 0.002 * s as f64);
            let objects = corners.iter().map(|c| [(x + a.cos() * c[0] - a.sin() * c[1]) as f32, (a.sin() * c[0] + a.cos() * c[1]) as f32, 0.02]).collect();
            let tool_x = 0.2 + 0.004 * s as f32 + if s >= 2 { 0.05 } else { 0.0 };
            StepData { stamp_ns: s as i64, objects, tools: vec![[tool_x, 0.0, 0.02]; 4], codes: vec![[0.0; 5]; 4], held: None }
        };
        let ep = EpisodeData { name: "e".into(), scenario: "box_1".into(), layout, steps: (0..=4).map(step).collect() };
        let rows = motion_stats(&ep, 4);
        assert_eq!(rows.len(), 5);
        assert!(rows[0].iter().all(|v| *v == 0.0));
        let last = &rows[4];
        assert!((last[0] - 8.0).abs() < 1e-3, "travel {}", last[0]);
        assert!((last[1] - 4.0).abs() < 1e-3, "turn {}", last[1]);
        // 3 of the 4 tool steps count (4 mm each); the jump does not.
        assert!((last[2] - 12.0).abs() < 1e-3, "tool travel {}", last[2]);
        assert!((last[3] - 8.0 / 13.0).abs() < 1e-4 && (last[4] - 4.0 / 9.0).abs() < 1e-4, "ratios {} {}", last[3], last[4]);
    }

    #[test]
    fn the_first_motion_is_the_first_step_an_object_has_moved_a_millimetre() {
        // Two objects of 2 points; object 1 creeps 0.1 mm a step, object 0 is pushed 2 mm at
        // step 3 (its centroid: both points move).
        let layout = SceneLayout { objects: 2, tools: 1, points: 2 };
        let step = |s: usize| {
            let push = if s >= 3 { 0.002 } else { 0.0 };
            let creep = 0.0001 * s as f32;
            StepData {
                stamp_ns: s as i64,
                objects: vec![[0.1 + push, 0.0, 0.02], [0.2 + push, 0.0, 0.02], [0.5, creep, 0.02], [0.6, creep, 0.02]],
                tools: vec![[0.0; 3]; 2],
                codes: vec![[0.0; 5]; 2],
                held: None,
            }
        };
        let ep = EpisodeData { name: "e".into(), scenario: "box_1".into(), layout, steps: (0..=5).map(step).collect() };
        assert_eq!(first_motion_step(&ep, 5), Some(3));
        assert_eq!(first_motion_step(&ep, 2), None, "creeping 0.2 mm is not a contact");
    }

    #[test]
    fn force_stats_are_running_means_magnitudes_and_peaks_per_bubble() {
        // Two bubbles; bubble 0 pushes fx = +2 then -4, bubble 1 reads flow 1 then 3.
        let forces = vec![vec![[0.0; 3]; 2], vec![[2.0, 0.0, 0.0], [0.0, 0.0, 1.0]], vec![[-4.0, 0.0, 0.0], [0.0, 0.0, 3.0]]];
        let rows = force_stats_of(&forces, 2);
        assert_eq!((rows.len(), rows[2].len()), (3, 18));
        assert!(rows[0].iter().all(|v| *v == 0.0));
        // Means (6), mean magnitudes (6), peaks (6), bubble-major within each.
        assert_eq!((rows[2][0], rows[2][6], rows[2][12]), (-1.0, 3.0, 4.0));
        assert_eq!((rows[2][5], rows[2][11], rows[2][17]), (2.0, 2.0, 3.0));
        assert_eq!(rows[1][0], 2.0);
    }

    #[test]
    fn touch_stats_pool_both_bubbles_or_keep_them_apart() {
        // Two bubbles of 2 points: bubble 0 presses +1 (code 0) at step 1 and +3 at step 2,
        // bubble 1 presses -1 at both steps.
        let layout = SceneLayout { objects: 1, tools: 2, points: 2 };
        let step = |s: usize| {
            let (a, b) = ([1.0f32, 3.0][s.saturating_sub(1).min(1)], -1.0f32);
            let codes = vec![[a, 0.0, 0.0, 0.0, 0.0], [a, 0.0, 0.0, 0.0, 0.0], [b, 0.0, 0.0, 0.0, 0.0], [b, 0.0, 0.0, 0.0, 0.0]];
            StepData { stamp_ns: s as i64, objects: vec![[0.0; 3]; 2], tools: vec![[0.0; 3]; 4], codes: if s == 0 { vec![[0.0; 5]; 4] } else { codes }, held: None }
        };
        let ep = EpisodeData { name: "e".into(), scenario: "box_1".into(), layout, steps: (0..=2).map(step).collect() };
        let pooled = touch_stats_of(&ep, 2, 1);
        let apart = touch_stats_of(&ep, 2, 2);
        assert_eq!((pooled.len(), pooled[2].len(), apart[2].len()), (3, 15, 30));
        assert!(pooled[0].iter().chain(&apart[0]).all(|v| *v == 0.0));
        // Pooled at step 2: mean code (0 + 1) / 2 = 0.5, mean magnitude (1 + 2) / 2 = 1.5, peak 3.
        assert_eq!((pooled[2][0], pooled[2][5], pooled[2][10]), (0.5, 1.5, 3.0));
        // Apart: bubble 0 mean 2, magnitude 2, peak 3; bubble 1 mean -1, magnitude 1, peak 1.
        assert_eq!((apart[2][0], apart[2][5], apart[2][10]), (2.0, 2.0, 3.0));
        assert_eq!((apart[2][15], apart[2][20], apart[2][25]), (-1.0, 1.0, 1.0));
    }
}
