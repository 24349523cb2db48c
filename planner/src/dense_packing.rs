//! Dense packing (paper IV-E "Action Space", IV-F "Planning Cost Functions", appendix C): group
//! the objects in the tray into rows, push one row inward from one of its ends, predict every
//! candidate push with the learned model in one batch ([`ParticleModel`], the adapter box
//! pushing uses), and keep the push of lowest cost.
//!
//! The paper's action space: contact points in front of the outer objects, from each object's
//! geometric centre and approximate radius, and straight pushes of varying length from there
//! towards the object centres. Here, after the authors' `PackingStraightLinePushSampler`
//! (`planning/samplers.py`) and `packing_planning.py`:
//! - rows ([`packing_contacts`]): the objects' centroids (the mean of their particles), sorted
//!   across `row_axis` and split where two neighbours are more than `row_tolerance_m` apart
//!   (single linkage); rows are numbered across the axis from low to high, and each row's objects
//!   are ordered along it;
//! - contacts: 2 per row, one in front of each outer object ([`RowEnd::Min`]: the object lowest
//!   along the axis, pushed towards +axis; [`RowEnd::Max`]: the highest, pushed towards -axis), at
//!   centre - direction (radius + `contact_margin_m`), the radius being the object's extent along
//!   the push (the largest distance of its particles behind its centre, measured along the row),
//!   at `push_height_m`. The start is clear of the object's particles by the margin, which must
//!   cover the held object's reach beyond the EE;
//! - samples: `num_samples` per iteration, sample b at contact b mod C (C the usable contacts, an
//!   even split as the authors split theirs between rows), with L ~ U{min_push_steps,
//!   max_push_steps} straight steps of `step_m` along the row, padded with zero steps (the EE
//!   holds) to `horizon`; the start is the contact point, yaw kept, reached by the approach (lift,
//!   above the start, descend; not predicted), as box pushing;
//! - "first action zero": the relocation from the EE to a contact is the first action, a_0. A
//!   contact within `continue_tolerance_m` (3-D) of the EE counts as a_0 = 0: the push continues
//!   from where the EE is (the start *is* the EE pose, no approach), as the authors' `is_pushing`
//!   makes the relocation zero when the EE is already pushing that row;
//! - cost, the paper's equation, per predicted state ([`packing_cost`]):
//!   J_t = sum_{x in o_t} min_{y in o_g} |x - y| - sum_{y in o_g} min_{x in o_t} |x - y|,
//!   distances in the table plane (x, y; the paper's "2D goal region", the authors' `[..., :2]`),
//!   combined over the horizon as sum_t discount^(H-t-1) J_t ([`add_packing_costs`]; discount 0.01,
//!   the authors' `apply_reversed_exponential_decay(costs, 0.01)`: in effect the final state's cost,
//!   earlier states only breaking ties), plus r once per plan when a_0 = 0 (`continue_bonus`);
//! - the plan: the sample of lowest cost over all iterations, the cost of doing nothing (the
//!   current particles held for H steps, with the bonus, since holding does not switch rows), and
//!   each row's best cost, so a caller can log which row the cost chose.
//!
//! What o_g should cover. The paper samples o_g over the whole tray ("the area underneath the
//! tray"; the authors: a 10 x 10 grid over the objects' bounding box, 2 cm longer on the side the
//! pushes go): the first term then keeps the objects inside, the second rewards free space
//! anywhere in it. Our goal message gives the free space to make ([`PackingRegion`]); with o_g
//! sampled there, the second term clears it and the first pulls objects towards it, so the two
//! compete. With sums (the paper's, the default) the second wins when o_g has several times more
//! points than the N object particles (`targets_per_axis` 20: 400 points for the usual N = 120);
//! with means (`reduction: mean`, the authors') every object's particles weigh 1/O and a push that
//! brings objects nearer the region can win. The tests pin both behaviours down.
//!
//! Where this differs from the authors' code, and why:
//! - The cost picks the row; theirs asks a person at every plan (`input("Intervene, ...")`).
//! - Both ends of every row are candidates; theirs push every row from its +y end only.
//! - Contacts come from each object's particles; theirs relocate the EE to 3 x 4.5 cm (a fixed
//!   radius) in front of the end object's centre, so several cm of every push are free travel.
//! - The sign of r: the paper's equation (r < 0 on a plan that does not switch rows, so
//!   continuing is cheaper); the authors' code adds min(5 |a_0|^2, 0.001) to the *reward*, which
//!   favours switching. `continue_bonus: 0.001` with `reduction: mean` is theirs.
//! - Sums, as the paper's equation; the authors' code takes means (`reduction: mean`).
//! - One length range; theirs draws 60..80 steps for the first plan and 40..80 on replans.
//! - Iterations draw afresh from the same distribution (the paper and the authors plan packing
//!   with one iteration and no re-weighting); the best over all iterations is kept.
//!
//! Left out, and said so: the insertion (lower, open, lift once the EE passes a threshold), the
//! trajectory's collision with the tray walls (the approach comes down at the start from
//! `lift_m` above the push height, the caller keeps the starts clear of walls), and speed (the
//! rollout dominates; the cost is B H N |o_g| distance pairs, 0.58 G for the defaults and
//! N = 120).

use rand_chacha::rand_core::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, Uniform};
use serde::Deserialize;

use crate::{add_discounted, EePose, EeStep, ParticleModel, PlannerError, PushBatch};

/// The base-frame axis the rows run along.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum RowAxis {
    X,
    Y,
}

impl RowAxis {
    /// The coordinate index along the rows.
    pub fn along(self) -> usize {
        match self {
            RowAxis::X => 0,
            RowAxis::Y => 1,
        }
    }

    /// The coordinate index across the rows (the one rows are told apart by).
    pub fn across(self) -> usize {
        1 - self.along()
    }
}

/// How the two Chamfer terms reduce over their points: `sum` is the paper's equation, `mean`
/// the authors' code (each term divided by its point count).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum ChamferReduction {
    Sum,
    Mean,
}

/// Which end of a row a push starts at.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum RowEnd {
    /// In front of the object lowest along the row axis; the push goes towards +axis.
    Min,
    /// In front of the object highest along the row axis; the push goes towards -axis.
    Max,
}

/// A row of objects: `objects` (indices into the O objects) in order along the row axis, and
/// the mean of their centroids' coordinate across it.
#[derive(Debug, Clone, PartialEq)]
pub struct PackingRow {
    pub objects: Vec<usize>,
    pub across_m: f32,
}

/// A candidate contact: in front of `object`, the outer object of row `row` at `end`.
/// `point` is where the EE starts (base frame, z the push height) and `direction` the unit push
/// direction in the table plane (along the row, towards the object's centre).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PackingContact {
    pub row: usize,
    pub end: RowEnd,
    pub object: usize,
    pub point: [f32; 3],
    pub direction: [f32; 2],
}

/// The free region to make, an axis-aligned box in the base frame (metres), as
/// `robopack_msgs/Goal` gives it. Only its footprint (x, y) enters the cost; z may be flat.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PackingRegion {
    pub min_m: [f32; 3],
    pub max_m: [f32; 3],
}

impl PackingRegion {
    /// Finite, min < max in x and y, min <= max in z.
    pub fn validate(&self) -> Result<(), PlannerError> {
        for i in 0..3 {
            let (lo, hi) = (self.min_m[i], self.max_m[i]);
            let ordered = if i < 2 { lo < hi } else { lo <= hi };
            if !(lo.is_finite() && hi.is_finite() && ordered) {
                let want = if i < 2 { "<" } else { "<=" };
                return Err(PlannerError::Input { what: "region", reason: format!("axis {i}: min_m {lo} must be finite and {want} max_m {hi}") });
            }
        }
        Ok(())
    }

    /// Whether `p` lies in the footprint (x, y, bounds included, with 1 um of rounding).
    pub fn contains_xy(&self, p: [f32; 3]) -> bool {
        (0..2).all(|i| p[i] >= self.min_m[i] - 1e-6 && p[i] <= self.max_m[i] + 1e-6)
    }

    /// How many of `particles` lie in the footprint: what a push has cleared.
    pub fn particles_inside(&self, particles: &[[f32; 3]]) -> usize {
        particles.iter().filter(|&&p| self.contains_xy(p)).count()
    }

    /// The footprint sampled uniformly on a `per_axis` x `per_axis` grid of cell centres at
    /// `height_m` (x fastest): every point stands for an equal share of the area, and none lies on
    /// the boundary. The authors use a 10 x 10 grid including the edges.
    pub fn footprint_targets(&self, per_axis: usize, height_m: f32) -> Result<Vec<[f32; 3]>, PlannerError> {
        self.validate()?;
        if per_axis == 0 || !height_m.is_finite() {
            return Err(PlannerError::Input { what: "per_axis", reason: format!("the grid needs >= 1 point per axis and a finite height, got {per_axis} at {height_m}") });
        }
        let at = |i: usize, k: usize| self.min_m[i] + (self.max_m[i] - self.min_m[i]) * (k as f32 + 0.5) / per_axis as f32;
        Ok((0..per_axis).flat_map(|j| (0..per_axis).map(move |i| [at(0, i), at(1, j), height_m])).collect())
    }
}

/// The dense-packing goal: the region and the target points o_g in it (the paper's goal point
/// cloud), given by the caller or sampled by [`PackingGoal::from_region`].
#[derive(Debug, Clone, PartialEq)]
pub struct PackingGoal {
    pub region: PackingRegion,
    pub targets: Vec<[f32; 3]>,
}

impl PackingGoal {
    /// The region with its footprint's `per_axis` x `per_axis` grid at `height_m` as o_g
    /// ([`PackingRegion::footprint_targets`]).
    pub fn from_region(region: PackingRegion, per_axis: usize, height_m: f32) -> Result<PackingGoal, PlannerError> {
        Ok(PackingGoal { region, targets: region.footprint_targets(per_axis, height_m)? })
    }

    /// A valid region, at least one target, every target finite and in the region's footprint.
    pub fn validate(&self) -> Result<(), PlannerError> {
        self.region.validate()?;
        if self.targets.is_empty() {
            return Err(PlannerError::Input { what: "targets", reason: "no target points (o_g is empty)".into() });
        }
        if let Some(k) = self.targets.iter().position(|p| !p.iter().all(|v| v.is_finite())) {
            return Err(PlannerError::Input { what: "targets", reason: format!("target {k} is not finite: {:?}", self.targets[k]) });
        }
        if let Some(k) = self.targets.iter().position(|&p| !self.region.contains_xy(p)) {
            return Err(PlannerError::Input { what: "targets", reason: format!("target {k} {:?} is outside the region's footprint", self.targets[k]) });
        }
        Ok(())
    }
}

/// Dense-packing planner settings. Lengths in metres, in the robot base frame. The default is
/// the paper's (appendix C: 150 samples, horizon 80, 1 iteration, K = 45) and the authors'
/// sampler (2.5 mm steps, 40..80 per push, padded to 80).
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct DensePackingConfig {
    /// Pushes sampled per iteration, B.
    pub num_samples: usize,
    /// Steps per push, H, zero steps included (the model predicts every one).
    pub horizon: usize,
    /// Sample -> predict rounds per [`plan_dense_packing`] call, each drawing afresh.
    pub iteration_count: usize,
    /// Steps the caller executes before planning again, K (<= horizon).
    pub steps_to_execute: usize,
    /// Range of a push's length L in steps, inclusive, drawn uniformly; 1 <= min <= max <= horizon.
    pub min_push_steps: usize,
    pub max_push_steps: usize,
    /// Length of one step; it must match the step the model was trained on.
    pub step_m: f32,
    /// EE height during pushes. Calibration of the rig: the default 0.091 m is the simulated
    /// world's (`sim::scene::EE_PACKING_HEIGHT_M`: the held object's bottom 6 mm above the table).
    pub push_height_m: f32,
    /// How far above the push height the EE travels to a new start (the approach); it must
    /// clear the objects and the tray's walls with the held object.
    pub lift_m: f32,
    /// The axis the rows run along (the pushes go along it).
    pub row_axis: RowAxis,
    /// Objects whose centroids are at most this far apart across the rows (neighbour to
    /// neighbour) are in one row.
    pub row_tolerance_m: f32,
    /// Gap between the start and the object's particles along the push: the held object's reach
    /// beyond the EE in the push direction plus a clearance (sim: 2 cm half width + 1 cm).
    pub contact_margin_m: f32,
    /// A contact within this distance (3-D) of the EE is reached with a zero first action: the
    /// push continues from the EE pose and earns `continue_bonus`.
    pub continue_tolerance_m: f32,
    /// The paper's r, added once to a plan whose first action is zero, in cost units (metres
    /// summed over points with `reduction: sum`). Negative (the paper): continuing a row is
    /// preferred unless switching is better by |r|; -0.1 is worth 100 target points each 1 mm
    /// further from the objects. Positive favours switching, as the authors' code (0.001 in means).
    pub continue_bonus: f32,
    /// How the Chamfer terms reduce over points.
    pub reduction: ChamferReduction,
    /// Discount of the per-state costs, sum_t discount^(H-t-1) J_t, in [0, 1]: 0 is the final
    /// state alone, 1 the plain sum.
    pub discount: f32,
    /// Grid points per axis of o_g when the goal comes as a region
    /// ([`PackingGoal::from_region`]); with sums, o_g needs several times N points for the free
    /// space term to outweigh the pull of the first term (see the module documentation).
    pub targets_per_axis: usize,
    /// Reach bounds `[x, y]`: a contact whose start, or the end of its longest push, leaves them
    /// gets no samples. Keep them inside franka_bridge's workspace (which clamps, not rejects).
    pub workspace_min_m: [f32; 2],
    pub workspace_max_m: [f32; 2],
    /// Seed of the sampler's stream, see [`DensePackingConfig::rng`].
    pub seed: u64,
}

impl Default for DensePackingConfig {
    fn default() -> Self {
        DensePackingConfig {
            num_samples: 150,
            horizon: 80,
            iteration_count: 1,
            steps_to_execute: 45,
            min_push_steps: 40,
            max_push_steps: 80,
            step_m: 0.0025,
            push_height_m: 0.091,
            lift_m: 0.08,
            row_axis: RowAxis::Y,
            row_tolerance_m: 0.03,
            contact_margin_m: 0.03,
            continue_tolerance_m: 0.03,
            continue_bonus: -0.1,
            reduction: ChamferReduction::Sum,
            discount: 0.01,
            targets_per_axis: 20,
            workspace_min_m: [0.2, -0.4],
            workspace_max_m: [0.8, 0.4],
            seed: 0,
        }
    }
}

impl DensePackingConfig {
    /// The sampler's stream at the start of `seed` (ChaCha8: the same seed gives the same
    /// stream on every platform). The caller keeps it across calls so replans see fresh draws.
    pub fn rng(&self) -> ChaCha8Rng {
        ChaCha8Rng::seed_from_u64(self.seed)
    }

    /// Checks every field; the error names the first bad one.
    pub fn validate(&self) -> Result<(), PlannerError> {
        let bad = |field: &'static str, reason: String| Err(PlannerError::Config { field, reason });
        for (field, count) in [
            ("num_samples", self.num_samples),
            ("horizon", self.horizon),
            ("iteration_count", self.iteration_count),
            ("min_push_steps", self.min_push_steps),
            ("targets_per_axis", self.targets_per_axis),
        ] {
            if count == 0 {
                return bad(field, "must be at least 1".into());
            }
        }
        if self.steps_to_execute == 0 || self.steps_to_execute > self.horizon {
            return bad("steps_to_execute", format!("must be in [1, horizon = {}], got {}", self.horizon, self.steps_to_execute));
        }
        if self.max_push_steps < self.min_push_steps || self.max_push_steps > self.horizon {
            return bad("max_push_steps", format!("must be in [min_push_steps = {}, horizon = {}], got {}", self.min_push_steps, self.horizon, self.max_push_steps));
        }
        for (field, value) in [("step_m", self.step_m), ("row_tolerance_m", self.row_tolerance_m)] {
            if !(value.is_finite() && value > 0.0) {
                return bad(field, format!("must be finite and > 0, got {value}"));
            }
        }
        for (field, value) in [("push_height_m", self.push_height_m), ("continue_bonus", self.continue_bonus)] {
            if !value.is_finite() {
                return bad(field, format!("must be finite, got {value}"));
            }
        }
        for (field, value) in [("lift_m", self.lift_m), ("contact_margin_m", self.contact_margin_m), ("continue_tolerance_m", self.continue_tolerance_m)] {
            if !(value.is_finite() && value >= 0.0) {
                return bad(field, format!("must be finite and >= 0, got {value}"));
            }
        }
        if !(0.0..=1.0).contains(&self.discount) {
            return bad("discount", format!("must be in [0, 1], got {}", self.discount));
        }
        if let Some(i) = (0..2).find(|&i| !(self.workspace_min_m[i].is_finite() && self.workspace_max_m[i].is_finite() && self.workspace_min_m[i] < self.workspace_max_m[i])) {
            return bad("workspace_min_m", format!("axis {i} must be finite with min < max, got [{}, {}]", self.workspace_min_m[i], self.workspace_max_m[i]));
        }
        Ok(())
    }

    fn within_reach(&self, p: [f32; 2]) -> bool {
        (0..2).all(|i| p[i] >= self.workspace_min_m[i] && p[i] <= self.workspace_max_m[i])
    }

    /// `push_steps` steps of `step_m` along `direction`, then zero steps up to `horizon`.
    fn push_steps(&self, direction: [f32; 2], push_steps: usize) -> Vec<EeStep> {
        let step = EeStep { displacement_m: [direction[0] * self.step_m, direction[1] * self.step_m, 0.0], yaw_change_rad: 0.0 };
        let hold = EeStep { displacement_m: [0.0; 3], yaw_change_rad: 0.0 };
        (0..self.horizon).map(|t| if t < push_steps { step } else { hold }).collect()
    }
}

/// What [`plan_dense_packing`] found: the lowest-cost push of all iterations, with what a caller
/// needs to execute it (approach, start, steps, K) and to judge and log it (prediction, costs).
#[derive(Debug, Clone, PartialEq)]
pub struct PackingPlan {
    /// Where the push starts and which way it goes (`contact.row` is the row the cost chose).
    pub contact: PackingContact,
    /// L, the push's non-zero steps; `steps` holds them followed by `horizon - L` zero steps.
    pub push_steps: usize,
    /// Whether the first action is zero: the contact was within `continue_tolerance_m` of the
    /// EE, the push continues from the EE pose, and `cost` includes `continue_bonus`.
    pub continues: bool,
    /// EE poses visited in order before the first step, yaw kept at the current EE yaw: lift
    /// (current xy, push height + lift), above the start, down to the start; empty when the
    /// push continues. The model does not predict them.
    pub approach: Vec<EePose>,
    /// Where the steps begin: the contact point at the push height, or the EE pose itself.
    pub start: EePose,
    /// The `horizon` steps: L steps of `step_m` along the row, then zero steps (the EE holds).
    pub steps: Vec<EeStep>,
    /// K, the steps to execute before planning again.
    pub steps_to_execute: usize,
    /// The model's object particles after each step, `[H, N, 3]`.
    pub predicted: Vec<f32>,
    /// The push's cost, sum_t discount^(H-t-1) J_t (+ r if it continues).
    pub cost: f32,
    /// [`packing_cost`] of the last predicted state.
    pub final_state_cost: f32,
    /// The cost of not moving: the current particles held for H steps, plus r (holding does
    /// not switch rows). A plan worth executing has `cost < do_nothing_cost`.
    pub do_nothing_cost: f32,
    /// [`packing_cost`] of the current particles.
    pub current_state_cost: f32,
    /// The rows found, and the lowest cost of any sample pushing each (infinity for a row none
    /// pushed: its contacts were out of reach, or fewer samples than contacts).
    pub rows: Vec<PackingRow>,
    pub row_costs: Vec<f32>,
    /// The iteration (from 0) whose sample this is.
    pub iteration: usize,
}

impl PackingPlan {
    /// L * step_m, the distance the EE pushes.
    pub fn push_length_m(&self) -> f32 {
        self.steps.iter().take(self.push_steps).map(|s| s.displacement_m[0].hypot(s.displacement_m[1])).sum()
    }
}

/// The rows of `object_count` objects whose particles `particles` (`[O*P, 3]`, object-major)
/// are, and their candidate contacts, 2 per row in the order (row 0, Min), (row 0, Max),
/// (row 1, Min), ...; see the module documentation. Objects level along a row keep their order
/// across it (a row of one object has it at both ends).
pub fn packing_contacts(particles: &[[f32; 3]], object_count: usize, config: &DensePackingConfig) -> Result<(Vec<PackingRow>, Vec<PackingContact>), PlannerError> {
    let per_object = particles_per_object(particles, object_count)?;
    let objects: Vec<&[[f32; 3]]> = particles.chunks_exact(per_object).collect();
    let centres: Vec<[f32; 2]> = objects.iter().map(|o| centroid_xy(o)).collect();
    let (along, across) = (config.row_axis.along(), config.row_axis.across());

    let mut by_across: Vec<usize> = (0..object_count).collect();
    by_across.sort_by(|&a, &b| centres[a][across].total_cmp(&centres[b][across]));
    let mut groups: Vec<Vec<usize>> = Vec::new();
    for (k, &o) in by_across.iter().enumerate() {
        let joins = k > 0 && centres[o][across] - centres[by_across[k - 1]][across] <= config.row_tolerance_m;
        match groups.last_mut() {
            Some(group) if joins => group.push(o),
            _ => groups.push(vec![o]),
        }
    }

    let mut rows = Vec::with_capacity(groups.len());
    let mut contacts = Vec::with_capacity(2 * groups.len());
    for (r, mut members) in groups.into_iter().enumerate() {
        members.sort_by(|&a, &b| centres[a][along].total_cmp(&centres[b][along]));
        let across_m = members.iter().map(|&o| centres[o][across]).sum::<f32>() / members.len() as f32;
        for (end, object, sign) in [(RowEnd::Min, members[0], 1.0f32), (RowEnd::Max, members[members.len() - 1], -1.0)] {
            let mut direction = [0.0f32; 2];
            direction[along] = sign;
            let centre = centres[object];
            // The object's extent behind its centre along the push: how far its particles reach
            // towards the EE.
            let radius = objects[object].iter().map(|p| -sign * (p[along] - centre[along])).fold(0.0f32, f32::max);
            let mut point = [centre[0], centre[1], config.push_height_m];
            point[along] -= sign * (radius + config.contact_margin_m);
            contacts.push(PackingContact { row: r, end, object, point, direction });
        }
        rows.push(PackingRow { objects: members, across_m });
    }
    Ok((rows, contacts))
}

/// The paper's per-state cost J without the bonus, sum_x min_y |x - y| - sum_y min_x |x - y|
/// over the object particles x and the targets y, in the table plane (z is ignored); with
/// `Mean`, each term is divided by its point count. NaN for no particles, no targets, or a
/// non-finite particle.
pub fn packing_cost(particles: &[[f32; 3]], targets: &[[f32; 3]], reduction: ChamferReduction) -> f32 {
    let targets_xy: Vec<[f32; 2]> = targets.iter().map(|t| [t[0], t[1]]).collect();
    state_cost(particles.as_flattened(), &targets_xy, reduction, &mut vec![0.0; targets.len()])
}

/// Adds the dense-packing cost of B predicted pushes, sum_t discount^(H-t-1) J_t (without the
/// bonus), to `costs` (length B), for predictions `[B, H, N, 3]` with N = `particle_count`.
pub fn add_packing_costs(predicted: &[f32], particle_count: usize, targets: &[[f32; 3]], horizon: usize, discount: f32, reduction: ChamferReduction, costs: &mut [f32]) -> Result<(), PlannerError> {
    let frame = particle_count * 3;
    if frame == 0 || predicted.len() != costs.len() * horizon * frame {
        return Err(PlannerError::Shape { what: "predicted particles [B, H, N, 3]", expected: costs.len() * horizon * frame, got: predicted.len() });
    }
    let targets_xy: Vec<[f32; 2]> = targets.iter().map(|t| [t[0], t[1]]).collect();
    let mut nearest = vec![0.0f32; targets.len()];
    let step_costs: Vec<f32> = predicted.chunks_exact(frame).map(|p| state_cost(p, &targets_xy, reduction, &mut nearest)).collect();
    add_discounted(&step_costs, horizon, discount, costs)
}

/// J of one state, `particles` flat `[N, 3]`; `nearest_sq` (length M) is scratch for each
/// target's squared distance to its nearest particle. One pass over the N x M pairs serves both
/// terms; square roots only of the minima; sums in f64 in a fixed order.
fn state_cost(particles: &[f32], targets: &[[f32; 2]], reduction: ChamferReduction, nearest_sq: &mut [f32]) -> f32 {
    if particles.is_empty() || targets.is_empty() {
        return f32::NAN;
    }
    nearest_sq.fill(f32::INFINITY);
    let mut to_targets = 0.0f64;
    for p in particles.chunks_exact(3) {
        // f32::min drops NaN, so a broken prediction must be caught here, not by the minima.
        if !p.iter().all(|v| v.is_finite()) {
            return f32::NAN;
        }
        let mut best = f32::INFINITY;
        for (t, near) in targets.iter().zip(nearest_sq.iter_mut()) {
            let (dx, dy) = (p[0] - t[0], p[1] - t[1]);
            let d = dx * dx + dy * dy;
            best = best.min(d);
            *near = near.min(d);
        }
        to_targets += best.sqrt() as f64;
    }
    let to_objects: f64 = nearest_sq.iter().map(|d| d.sqrt() as f64).sum();
    match reduction {
        ChamferReduction::Sum => (to_targets - to_objects) as f32,
        ChamferReduction::Mean => (to_targets / (particles.len() / 3) as f64 - to_objects / targets.len() as f64) as f32,
    }
}

/// Plans one push that makes space for `goal` among `object_count` objects whose particles are
/// `particles` (`[O*P, 3]`, object-major, base frame), from the EE at `ee_now`: the rows and
/// contacts of [`packing_contacts`], `iteration_count` rounds of `num_samples` pushes drawn from
/// `rng` and one batched `model.predict`, the lowest cost kept; see the module documentation.
/// The same config, inputs, model and `rng` state give the same plan.
pub fn plan_dense_packing<M: ParticleModel>(
    config: &DensePackingConfig,
    particles: &[[f32; 3]],
    object_count: usize,
    goal: &PackingGoal,
    ee_now: &EePose,
    model: &mut M,
    rng: &mut ChaCha8Rng,
) -> Result<PackingPlan, PlannerError> {
    config.validate()?;
    check_inputs(particles, object_count, goal, ee_now)?;
    let (rows, contacts) = packing_contacts(particles, object_count, config)?;
    let (n, h) = (particles.len(), config.horizon);

    // The contacts that can be pushed, with their starts: the EE itself where a_0 = 0.
    let longest = config.max_push_steps as f32 * config.step_m;
    let candidates: Vec<Candidate> = contacts
        .iter()
        .enumerate()
        .filter_map(|(contact, c)| {
            let gap = (0..3).map(|i| (c.point[i] - ee_now.position[i]).powi(2)).sum::<f32>().sqrt();
            let continues = gap <= config.continue_tolerance_m;
            let start = if continues { *ee_now } else { EePose { position: c.point, yaw_rad: ee_now.yaw_rad } };
            let [x, y, _] = start.position;
            let end = [x + c.direction[0] * longest, y + c.direction[1] * longest];
            (config.within_reach([x, y]) && config.within_reach(end)).then_some(Candidate { contact, start, continues })
        })
        .collect();
    if candidates.is_empty() {
        return Err(PlannerError::Input { what: "particles", reason: format!("none of the {} row ends has a push within reach", contacts.len()) });
    }

    let current_state_cost = packing_cost(particles, &goal.targets, config.reduction);
    let mut do_nothing = [config.continue_bonus];
    add_discounted(&vec![current_state_cost; h], h, config.discount, &mut do_nothing)?;

    let lengths = Uniform::new_inclusive(config.min_push_steps as u32, config.max_push_steps as u32);
    let mut row_costs = vec![f32::INFINITY; rows.len()];
    let mut best: Option<Best> = None;
    for iteration in 0..config.iteration_count {
        let mut drawn = Vec::with_capacity(config.num_samples);
        let mut batch = PushBatch { starts: Vec::with_capacity(config.num_samples), steps: Vec::with_capacity(config.num_samples * h), horizon: h };
        for b in 0..config.num_samples {
            let candidate = b % candidates.len();
            let push_steps = lengths.sample(rng) as usize;
            batch.starts.push(candidates[candidate].start);
            batch.steps.extend(config.push_steps(contacts[candidates[candidate].contact].direction, push_steps));
            drawn.push((candidate, push_steps));
        }
        let predicted = model.predict(&batch).map_err(|e| PlannerError::Rollout(Box::new(e)))?;
        let mut costs = vec![0.0f32; config.num_samples];
        add_packing_costs(&predicted, n, &goal.targets, h, config.discount, config.reduction, &mut costs)?;
        for (cost, &(candidate, _)) in costs.iter_mut().zip(&drawn) {
            if candidates[candidate].continues {
                *cost += config.continue_bonus;
            }
        }
        if let Some((sample, &value)) = costs.iter().enumerate().find(|(_, c)| c.is_nan() || **c == f32::NEG_INFINITY) {
            return Err(PlannerError::NonFiniteCost { sample, value });
        }
        for (&cost, &(candidate, _)) in costs.iter().zip(&drawn) {
            let row = contacts[candidates[candidate].contact].row;
            row_costs[row] = row_costs[row].min(cost);
        }
        // The first sample with the lowest cost; +inf (an overflowing prediction) never wins.
        let (arg, &lowest) = costs.iter().enumerate().min_by(|x, y| x.1.total_cmp(y.1)).ok_or(PlannerError::NoFeasibleSample)?;
        if lowest.is_finite() && best.as_ref().is_none_or(|b| lowest < b.cost) {
            let frames = h * n * 3;
            let (candidate, push_steps) = drawn[arg];
            best = Some(Best { candidate, push_steps, predicted: predicted[arg * frames..(arg + 1) * frames].to_vec(), cost: lowest, iteration });
        }
    }
    let Best { candidate, push_steps, predicted, cost, iteration } = best.ok_or(PlannerError::NoFeasibleSample)?;
    let Candidate { contact, start, continues } = candidates[candidate];
    let contact = contacts[contact];
    let targets_xy: Vec<[f32; 2]> = goal.targets.iter().map(|t| [t[0], t[1]]).collect();
    let final_state_cost = state_cost(&predicted[(h - 1) * n * 3..], &targets_xy, config.reduction, &mut vec![0.0; targets_xy.len()]);
    let approach = if continues {
        Vec::new()
    } else {
        let high = config.push_height_m + config.lift_m;
        let [x, y, _] = ee_now.position;
        vec![EePose { position: [x, y, high], yaw_rad: ee_now.yaw_rad }, EePose { position: [start.position[0], start.position[1], high], yaw_rad: ee_now.yaw_rad }, start]
    };
    Ok(PackingPlan {
        contact,
        push_steps,
        continues,
        approach,
        start,
        steps: config.push_steps(contact.direction, push_steps),
        steps_to_execute: config.steps_to_execute,
        predicted,
        cost,
        final_state_cost,
        do_nothing_cost: do_nothing[0],
        current_state_cost,
        rows,
        row_costs,
        iteration,
    })
}

/// A contact that can be pushed (index into the contacts), where its pushes start, and whether
/// that start is the EE itself (a_0 = 0).
#[derive(Debug, Clone, Copy)]
struct Candidate {
    contact: usize,
    start: EePose,
    continues: bool,
}

/// The lowest-cost sample so far (its candidate and length), with its prediction `[H, N, 3]`.
struct Best {
    candidate: usize,
    push_steps: usize,
    predicted: Vec<f32>,
    cost: f32,
    iteration: usize,
}

/// P = N / O, checking that there are objects, that their particles split evenly into them,
/// and that every particle is finite.
fn particles_per_object(particles: &[[f32; 3]], object_count: usize) -> Result<usize, PlannerError> {
    if object_count == 0 {
        return Err(PlannerError::Input { what: "object_count", reason: "no objects".into() });
    }
    let per_object = particles.len() / object_count;
    if per_object == 0 || per_object * object_count != particles.len() {
        return Err(PlannerError::Input { what: "particles", reason: format!("{} particles do not split into {object_count} objects of P >= 1 each", particles.len()) });
    }
    if let Some(k) = particles.iter().position(|p| !p.iter().all(|v| v.is_finite())) {
        return Err(PlannerError::Input { what: "particles", reason: format!("particle {k} is not finite: {:?}", particles[k]) });
    }
    Ok(per_object)
}

fn check_inputs(particles: &[[f32; 3]], object_count: usize, goal: &PackingGoal, ee_now: &EePose) -> Result<(), PlannerError> {
    particles_per_object(particles, object_count)?;
    goal.validate()?;
    if !(ee_now.position.iter().all(|v| v.is_finite()) && ee_now.yaw_rad.is_finite()) {
        return Err(PlannerError::Input { what: "ee_now", reason: format!("not finite: {ee_now:?}") });
    }
    Ok(())
}

/// The mean of the points' x and y.
fn centroid_xy(points: &[[f32; 3]]) -> [f32; 2] {
    let sum = points.iter().fold([0.0f64; 2], |a, p| [a[0] + p[0] as f64, a[1] + p[1] as f64]);
    [(sum[0] / points.len() as f64) as f32, (sum[1] / points.len() as f64) as f32]
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The simulated tray's layout: rows along y at these x, objects at these y.
    const ROW_X: [f32; 2] = [0.445, 0.523];
    const OBJECT_Y: [f32; 3] = [-0.075, 0.0, 0.075];
    /// Half extent of a toy object's particles, in x and y.
    const HALF: f32 = 0.02;
    /// How far a soft row compresses at most (its gaps are 7.5 - 4 = 3.5 cm each).
    const SLACK: f32 = 0.06;

    /// Object `k` of row `r` (index 3 r + k): 20 particles on a 5 x 4 grid over a 4 x 4 cm
    /// square at z 0.03.
    fn tray() -> Vec<[f32; 3]> {
        let mut particles = Vec::new();
        for x in ROW_X {
            for y in OBJECT_Y {
                particles.extend((0..5).flat_map(|i| (0..4).map(move |j| [x - HALF + 0.01 * i as f32, y - HALF + 2.0 * HALF / 3.0 * j as f32, 0.03])));
            }
        }
        particles
    }

    /// Two rows of three objects. The EE is a point; a push along a soft row, once the EE has
    /// passed the near object's face by p (at most SLACK), compresses the row: the object k-th
    /// from the pushed end moves p (2 - k) / 2 with the push (the near one p, the far one, against
    /// a wall, not at all). A rigid row does not move. Records every batch it sees.
    struct ToyTray {
        particles: Vec<[f32; 3]>,
        soft: [bool; 2],
        seen: Vec<PushBatch>,
    }

    impl ToyTray {
        fn new(soft: [bool; 2]) -> ToyTray {
            ToyTray { particles: tray(), soft, seen: Vec::new() }
        }
    }

    impl ParticleModel for ToyTray {
        type Error = std::convert::Infallible;
        fn predict(&mut self, batch: &PushBatch) -> Result<Vec<f32>, Self::Error> {
            let mut out = Vec::new();
            for (b, start) in batch.starts.iter().enumerate() {
                let steps = batch.steps_of(b);
                let row = (0..2).find(|&r| (start.position[0] - ROW_X[r]).abs() < 0.03 && self.soft[r]);
                let sign = steps.iter().map(|s| s.displacement_m[1]).find(|dy| *dy != 0.0).map_or(0.0, f32::signum);
                let mut ee_y = start.position[1];
                for step in steps {
                    ee_y += step.displacement_m[1];
                    let mut shift = [0.0f32; 6];
                    if let (Some(r), true) = (row, sign != 0.0) {
                        // Pushing towards -y starts at object 2, towards +y at object 0.
                        let (near, face) = if sign < 0.0 { (2, OBJECT_Y[2] + HALF) } else { (0, OBJECT_Y[0] - HALF) };
                        let p = (sign * (ee_y - face)).clamp(0.0, SLACK);
                        for k in 0..3usize {
                            let from_near = k.abs_diff(near) as f32;
                            shift[3 * r + k] = sign * p * (2.0 - from_near) / 2.0;
                        }
                    }
                    out.extend(self.particles.iter().enumerate().flat_map(|(i, p)| [p[0], p[1] + shift[i / 20], p[2]]));
                }
            }
            self.seen.push(batch.clone());
            Ok(out)
        }
    }

    /// The +y end of the tray across both rows: where the held object should go.
    const FREE_END: PackingRegion = PackingRegion { min_m: [0.41, 0.05, 0.0], max_m: [0.56, 0.115, 0.0] };
    const EE_NOW: EePose = EePose { position: [0.33, 0.0, 0.17], yaw_rad: 0.2 };

    fn goal(per_axis: usize) -> PackingGoal {
        PackingGoal::from_region(FREE_END, per_axis, 0.0).expect("valid region")
    }

    fn plan(config: &DensePackingConfig, model: &mut ToyTray, goal: &PackingGoal, ee: &EePose) -> Result<PackingPlan, PlannerError> {
        let particles = model.particles.clone();
        plan_dense_packing(config, &particles, 6, goal, ee, model, &mut config.rng())
    }

    /// The particles of one predicted state `[N, 3]` of a flat `[H, N, 3]` prediction.
    fn state(predicted: &[f32], t: usize) -> Vec<[f32; 3]> {
        predicted[t * 360..(t + 1) * 360].chunks_exact(3).map(|p| [p[0], p[1], p[2]]).collect()
    }

    /// Fewer samples than the paper's 150 keep the debug-build tests quick; every contact still
    /// gets 6.
    fn quick() -> DensePackingConfig {
        DensePackingConfig { num_samples: 24, ..Default::default() }
    }

    #[test]
    fn cost_on_a_hand_case() {
        // x1 (0, 0), x2 (3, 4); y1 (0, 0), y2 (0, 1) (z is ignored). Particles to targets:
        // x1 -> y1 0, x2 -> y2 sqrt(9 + 9) = 4.242641 (y1 is 5 away); sum 4.242641. Targets to
        // particles: y1 -> x1 0, y2 -> x1 1; sum 1. J = 4.242641 - 1 = 3.242641; with means
        // 4.242641 / 2 - 1 / 2 = 1.621320.
        let particles = [[0.0, 0.0, 0.0], [3.0, 4.0, 7.0]];
        let targets = [[0.0, 0.0, 9.0], [0.0, 1.0, 0.0]];
        assert!((packing_cost(&particles, &targets, ChamferReduction::Sum) - 3.242641).abs() < 1e-5);
        assert!((packing_cost(&particles, &targets, ChamferReduction::Mean) - 1.62132).abs() < 1e-5);
        // Over H = 2 with discount 0.01: push 0 is that state then the particles on the targets
        // (J = 0): 0.01 * 3.242641 + 0 = 0.032426; push 1 the other way round: 3.242641.
        let (at, on) = (particles.concat(), [0.0, 0.0, 0.0, 0.0, 1.0, 0.0]);
        let predicted = [at.clone(), on.to_vec(), on.to_vec(), at].concat();
        let mut costs = vec![0.0; 2];
        add_packing_costs(&predicted, 2, &targets, 2, 0.01, ChamferReduction::Sum, &mut costs).expect("[2, 2, 2, 3]");
        assert!((costs[0] - 0.032426).abs() < 1e-5 && (costs[1] - 3.242641).abs() < 1e-5, "{costs:?}");
        // Discount 0: the final state alone.
        let mut last = vec![0.0; 2];
        add_packing_costs(&predicted, 2, &targets, 2, 0.0, ChamferReduction::Sum, &mut last).expect("[2, 2, 2, 3]");
        assert!(last[0] == 0.0 && (last[1] - 3.242641).abs() < 1e-5, "{last:?}");
        let err = add_packing_costs(&predicted[..9], 2, &targets, 2, 0.01, ChamferReduction::Sum, &mut costs[..1]);
        assert!(matches!(err, Err(PlannerError::Shape { expected: 12, got: 9, .. })), "{err:?}");
        // A non-finite particle is NaN, not silently dropped by the minima; so is no point at all.
        assert!(packing_cost(&[[f32::NAN, 0.0, 0.0], [0.0, 0.0, 0.0]], &targets, ChamferReduction::Sum).is_nan());
        assert!(packing_cost(&[], &targets, ChamferReduction::Sum).is_nan() && packing_cost(&particles, &[], ChamferReduction::Sum).is_nan());
    }

    #[test]
    fn the_goal_grid_is_the_footprints_cell_centres_x_fastest() {
        // 1 x 2 m split 2 x 2: cells of 0.5 x 1 m, centres at x 0.25, 0.75 and y 0.5, 1.5.
        let region = PackingRegion { min_m: [0.0, 0.0, 0.0], max_m: [1.0, 2.0, 0.3] };
        let grid = PackingGoal::from_region(region, 2, 0.02).expect("valid");
        assert_eq!(grid.targets, vec![[0.25, 0.5, 0.02], [0.75, 0.5, 0.02], [0.25, 1.5, 0.02], [0.75, 1.5, 0.02]]);
        grid.validate().expect("inside its region");
        assert_eq!(region.particles_inside(&[[0.5, 1.0, 5.0], [1.0, 2.0, 0.0], [1.1, 1.0, 0.0]]), 2);
        assert_eq!(DensePackingConfig::default().targets_per_axis, 20);
        assert_eq!(goal(20).targets.len(), 400);
    }

    #[test]
    fn rows_and_contacts_in_front_of_the_outer_objects() {
        let config = DensePackingConfig::default();
        let particles = tray();
        let (rows, contacts) = packing_contacts(&particles, 6, &config).expect("6 objects of 20");
        // Rows by x: objects 0, 1, 2 at x 0.445, then 3, 4, 5 at 0.523, each in order of y.
        assert_eq!(rows.iter().map(|r| r.objects.clone()).collect::<Vec<_>>(), vec![vec![0, 1, 2], vec![3, 4, 5]]);
        assert!((rows[0].across_m - 0.445).abs() < 1e-6 && (rows[1].across_m - 0.523).abs() < 1e-6, "{rows:?}");
        let ends: Vec<(usize, RowEnd, usize)> = contacts.iter().map(|c| (c.row, c.end, c.object)).collect();
        assert_eq!(ends, vec![(0, RowEnd::Min, 0), (0, RowEnd::Max, 2), (1, RowEnd::Min, 3), (1, RowEnd::Max, 5)]);
        for c in &contacts {
            // The object reaches 2 cm behind its centre along the row, so the start is
            // 2 + 3 cm in front of it: y = -/+ (0.075 + 0.05), inward towards +/- y.
            let sign = if c.end == RowEnd::Min { 1.0 } else { -1.0 };
            assert_eq!(c.direction, [0.0, sign]);
            assert!((c.point[0] - ROW_X[c.row]).abs() < 1e-6 && (c.point[1] + sign * 0.125).abs() < 1e-6 && c.point[2] == config.push_height_m, "{c:?}");
            // In front of every particle of its row by the margin, against the push.
            let row = &particles[c.row * 60..(c.row + 1) * 60];
            assert!(row.iter().all(|p| sign * (p[1] - c.point[1]) >= config.contact_margin_m - 1e-6), "{c:?}");
        }
        // The same tray turned so the rows run along x: the same rows and contacts, turned.
        let turned: Vec<[f32; 3]> = particles.iter().map(|p| [p[1], p[0], p[2]]).collect();
        let along_x = DensePackingConfig { row_axis: RowAxis::X, ..Default::default() };
        let (rows_x, contacts_x) = packing_contacts(&turned, 6, &along_x).expect("6 objects of 20");
        assert_eq!(rows_x.iter().map(|r| r.objects.clone()).collect::<Vec<_>>(), vec![vec![0, 1, 2], vec![3, 4, 5]]);
        for (c, x) in contacts.iter().zip(&contacts_x) {
            assert_eq!((x.row, x.end, x.object, x.direction), (c.row, c.end, c.object, [c.direction[1], 0.0]));
            assert!((x.point[0] - c.point[1]).abs() < 1e-6 && (x.point[1] - c.point[0]).abs() < 1e-6);
        }
        // A tolerance above the 7.8 cm between the rows merges them into one row of six in order
        // of y, ties in order of x: 0, 3, 1, 4, 2, 5; its ends are objects 0 and 5.
        let (merged, ends) = packing_contacts(&particles, 6, &DensePackingConfig { row_tolerance_m: 0.1, ..Default::default() }).expect("valid");
        assert_eq!(merged.iter().map(|r| r.objects.clone()).collect::<Vec<_>>(), vec![vec![0, 3, 1, 4, 2, 5]]);
        assert_eq!((ends.len(), ends[0].object, ends[1].object), (2, 0, 5));
    }

    #[test]
    fn picks_the_soft_row_and_clears_the_free_end() {
        let mut model = ToyTray::new([true, false]);
        let goal = goal(20);
        let plan = plan(&quick(), &mut model, &goal, &EE_NOW).expect("feasible");
        // The cost chose row 0 (soft) from its +y end, pushing towards -y, away from the region.
        assert_eq!((plan.contact.row, plan.contact.end, plan.contact.object), (0, RowEnd::Max, 2), "{:?}", plan.row_costs);
        assert!(plan.row_costs[0] < plan.row_costs[1] && plan.cost == plan.row_costs[0], "{:?}", plan.row_costs);
        assert!(plan.cost < plan.do_nothing_cost && plan.final_state_cost < plan.current_state_cost, "{plan:?}");
        // The region had objects 2 and 5 (40 particles) in it; the push leaves only object 5.
        let last = state(&plan.predicted, 79);
        assert_eq!((FREE_END.particles_inside(&model.particles), FREE_END.particles_inside(&last)), (40, 20));
        assert!((packing_cost(&last, &goal.targets, ChamferReduction::Sum) - plan.final_state_cost).abs() < 1e-6);
        // Doing nothing: the current state's cost over 80 steps, sum_k 0.01^k = 1 / 0.99 (to f32
        // precision), plus r = -0.1. The rigid row moves nothing: its pushes cost the same
        // without the bonus.
        assert!((plan.do_nothing_cost - (plan.current_state_cost / 0.99 - 0.1)).abs() < 1e-5, "{plan:?}");
        assert!((plan.row_costs[1] - (plan.do_nothing_cost + 0.1)).abs() < 1e-5, "{plan:?}");
        // One batched prediction; the plan is what the model predicted, K = 45 of 80 steps.
        assert_eq!(model.seen.len(), 1);
        assert_eq!((plan.predicted.len(), plan.steps.len(), plan.steps_to_execute, plan.iteration), (80 * 120 * 3, 80, 45, 0));
        assert!(!plan.continues && (40..=80).contains(&plan.push_steps));
        assert!((plan.push_length_m() - plan.push_steps as f32 * 0.0025).abs() < 1e-5);
        // Approach: up from here, across, down to the start at the push height, current yaw.
        let high = 0.091 + 0.08;
        assert_eq!(plan.approach, vec![EePose { position: [0.33, 0.0, high], yaw_rad: 0.2 }, EePose { position: [0.445, plan.start.position[1], high], yaw_rad: 0.2 }, plan.start]);
        assert_eq!(plan.start, EePose { position: plan.contact.point, yaw_rad: 0.2 });
    }

    #[test]
    fn the_choice_follows_the_soft_row() {
        let mut model = ToyTray::new([false, true]);
        let plan = plan(&quick(), &mut model, &goal(20), &EE_NOW).expect("feasible");
        assert_eq!((plan.contact.row, plan.contact.end, plan.contact.object), (1, RowEnd::Max, 5), "{:?}", plan.row_costs);
        assert!(plan.row_costs[1] < plan.row_costs[0] && plan.cost < plan.do_nothing_cost, "{plan:?}");
    }

    #[test]
    fn with_sparse_targets_or_means_the_first_term_pulls_objects_in() {
        // The behaviour the module documentation warns of, pinned: with 100 targets against 120
        // particles (sums), or with means, drawing objects 0 and 1 towards the region (from the
        // row's -y end) beats clearing it; 400 targets (above) clear it.
        let sparse = plan(&quick(), &mut ToyTray::new([true, false]), &goal(10), &EE_NOW).expect("feasible");
        assert_eq!((sparse.contact.row, sparse.contact.end), (0, RowEnd::Min), "{:?}", sparse.row_costs);
        let means = DensePackingConfig { reduction: ChamferReduction::Mean, continue_bonus: 0.0, ..quick() };
        let mean = plan(&means, &mut ToyTray::new([true, false]), &goal(20), &EE_NOW).expect("feasible");
        assert_eq!((mean.contact.row, mean.contact.end), (0, RowEnd::Min), "{:?}", mean.row_costs);
    }

    #[test]
    fn every_push_is_straight_along_its_row_and_padded_with_holds() {
        // The paper's 150 samples; one target keeps the cost cheap, the sampling is the point.
        let config = DensePackingConfig::default();
        let one = PackingGoal { region: FREE_END, targets: vec![[0.5, 0.08, 0.0]] };
        let mut model = ToyTray::new([true, true]);
        let plan = plan(&config, &mut model, &one, &EE_NOW).expect("feasible");
        let (_, contacts) = packing_contacts(&model.particles, 6, &config).expect("valid");
        let batch = &model.seen[0];
        assert_eq!((batch.samples(), batch.horizon), (150, 80));
        let mut lengths = Vec::new();
        for b in 0..150 {
            // Sample b pushes contact b mod 4, starting at its point with the EE's yaw.
            let c = contacts[b % 4];
            assert_eq!(batch.starts[b], EePose { position: c.point, yaw_rad: 0.2 });
            let steps = batch.steps_of(b);
            let push = steps.iter().take_while(|s| s.displacement_m != [0.0; 3]).count();
            let along = EeStep { displacement_m: [0.0, c.direction[1] * 0.0025, 0.0], yaw_change_rad: 0.0 };
            assert!(steps[..push].iter().all(|s| *s == along), "sample {b}");
            assert!(steps[push..].iter().all(|s| s.displacement_m == [0.0; 3] && s.yaw_change_rad == 0.0), "sample {b}");
            lengths.push(push);
        }
        // L ~ U{40..80}: all in range, spread over it.
        assert!(lengths.iter().all(|l| (40..=80).contains(l)), "{lengths:?}");
        let (lo, hi) = (lengths.iter().min().copied(), lengths.iter().max().copied());
        assert!(lo <= Some(42) && hi >= Some(78), "{lengths:?}");
        lengths.sort();
        lengths.dedup();
        assert!(lengths.len() > 25, "{lengths:?}");
        // The plan is one of the samples, steps and all.
        assert!((0..150).any(|b| batch.starts[b] == plan.start && batch.steps_of(b) == plan.steps.as_slice()), "{plan:?}");
    }

    #[test]
    fn a_push_that_continues_from_the_ee_earns_the_bonus() {
        // Nothing moves, so every push's state costs are the same; the EE rests 1 cm short of
        // the (row 1, Max) contact (y 0.125) at the push height, within the 3 cm tolerance.
        let ee = EePose { position: [0.523, 0.135, 0.091], yaw_rad: -0.3 };
        let mut model = ToyTray::new([false, false]);
        let plan = plan(&quick(), &mut model, &goal(10), &ee).expect("feasible");
        assert_eq!((plan.contact.row, plan.contact.end), (1, RowEnd::Max));
        assert!(plan.continues && plan.approach.is_empty() && plan.start == ee, "{plan:?}");
        // It does not switch rows, as doing nothing does not: the same cost, r included.
        assert!((plan.cost - plan.do_nothing_cost).abs() < 1e-5 && (plan.row_costs[0] - plan.cost - 0.1).abs() < 1e-5, "{plan:?}");
        // Its pushes start at the EE itself; the others at their contact points.
        let batch = &model.seen[0];
        assert!((0..24).all(|b| (batch.starts[b] == ee) == (b % 4 == 3)));
        // With r = 0 all tie and the first sample (row 0, Min) stays; with r > 0 (the authors'
        // sign) the continuing push is the one never chosen.
        let tie = plan_dense_packing(&DensePackingConfig { continue_bonus: 0.0, ..quick() }, &tray(), 6, &goal(10), &ee, &mut ToyTray::new([false, false]), &mut quick().rng()).expect("feasible");
        assert_eq!((tie.contact.row, tie.contact.end, tie.continues), (0, RowEnd::Min, false));
        let switch = DensePackingConfig { continue_bonus: 0.1, ..quick() };
        let switched = plan_dense_packing(&switch, &tray(), 6, &goal(10), &ee, &mut ToyTray::new([false, false]), &mut switch.rng()).expect("feasible");
        assert!(!switched.continues && switched.row_costs[1] < f32::INFINITY);
    }

    #[test]
    fn same_seed_same_plan_other_seed_other_draws() {
        let run = |seed| {
            let config = DensePackingConfig { seed, ..quick() };
            let mut model = ToyTray::new([true, false]);
            let plan = plan(&config, &mut model, &goal(10), &EE_NOW).expect("feasible");
            (plan, model.seen)
        };
        let (a, seen_a) = run(3);
        let (b, seen_b) = run(3);
        assert_eq!((a, seen_a.clone()), (b, seen_b));
        assert_ne!(seen_a, run(4).1);
    }

    #[test]
    fn contacts_out_of_reach_get_no_samples() {
        // The reach ends at y = 0.12, short of the +y contacts at 0.125: only the -y ends are
        // pushed (their longest push ends at -0.125 + 0.2 = 0.075, within reach).
        let config = DensePackingConfig { workspace_max_m: [0.8, 0.12], ..quick() };
        let mut model = ToyTray::new([true, false]);
        let plan = plan(&config, &mut model, &goal(10), &EE_NOW).expect("feasible");
        assert!(model.seen[0].starts.iter().all(|s| s.position[1] < 0.0));
        assert_eq!(plan.contact.end, RowEnd::Min);
        assert!(plan.row_costs.iter().all(|c| c.is_finite()));
        // Reach only beyond the tray: nothing to push.
        let far = DensePackingConfig { workspace_min_m: [0.6, -0.4], ..quick() };
        let err = plan_dense_packing(&far, &tray(), 6, &goal(10), &EE_NOW, &mut ToyTray::new([true, false]), &mut far.rng());
        assert!(matches!(err, Err(PlannerError::Input { what: "particles", .. })), "{err:?}");
    }

    #[test]
    fn bad_inputs_and_model_outputs_are_errors() {
        struct Broken(f32, usize);
        impl ParticleModel for Broken {
            type Error = std::convert::Infallible;
            fn predict(&mut self, batch: &PushBatch) -> Result<Vec<f32>, Self::Error> {
                Ok(vec![self.0; batch.samples() * batch.horizon * self.1 * 3])
            }
        }
        let config = DensePackingConfig { num_samples: 4, ..Default::default() };
        let (particles, goal) = (tray(), goal(10));
        let what = |particles: &[[f32; 3]], objects: usize, goal: &PackingGoal, ee: &EePose| match plan_dense_packing(
            &config,
            particles,
            objects,
            goal,
            ee,
            &mut ToyTray::new([true, false]),
            &mut config.rng(),
        ) {
            Err(PlannerError::Input { what, .. }) => what,
            other => panic!("expected an input error, got {other:?}"),
        };
        assert_eq!(what(&particles, 0, &goal, &EE_NOW), "object_count");
        assert_eq!(what(&[], 6, &goal, &EE_NOW), "particles");
        assert_eq!(what(&particles[1..], 6, &goal, &EE_NOW), "particles");
        let mut nan = particles.clone();
        nan[33][0] = f32::NAN;
        assert_eq!(what(&nan, 6, &goal, &EE_NOW), "particles");
        assert_eq!(what(&particles, 6, &PackingGoal { targets: Vec::new(), ..goal.clone() }, &EE_NOW), "targets");
        assert_eq!(what(&particles, 6, &PackingGoal { targets: vec![[0.3, 0.0, 0.0]], ..goal.clone() }, &EE_NOW), "targets");
        let flat_x = PackingRegion { max_m: [0.41, 0.115, 0.0], ..FREE_END };
        assert_eq!(what(&particles, 6, &PackingGoal { region: flat_x, ..goal.clone() }, &EE_NOW), "region");
        let upside_down = PackingRegion { min_m: FREE_END.max_m, max_m: FREE_END.min_m };
        assert!(matches!(PackingGoal::from_region(upside_down, 10, 0.0), Err(PlannerError::Input { what: "region", .. })));
        assert!(matches!(FREE_END.footprint_targets(0, 0.0), Err(PlannerError::Input { what: "per_axis", .. })));
        assert_eq!(what(&particles, 6, &goal, &EePose { yaw_rad: f32::NAN, ..EE_NOW }), "ee_now");
        // A model that predicts too few particles, or NaN.
        let err = plan_dense_packing(&config, &particles, 6, &goal, &EE_NOW, &mut Broken(0.5, 119), &mut config.rng());
        assert!(matches!(err, Err(PlannerError::Shape { expected: 115200, got: 114240, .. })), "{err:?}");
        let err = plan_dense_packing(&config, &particles, 6, &goal, &EE_NOW, &mut Broken(f32::NAN, 120), &mut config.rng());
        assert!(matches!(err, Err(PlannerError::NonFiniteCost { sample: 0, .. })), "{err:?}");
    }

    #[test]
    fn validate_names_the_bad_field() {
        let field_of = |config: DensePackingConfig| match config.validate() {
            Err(PlannerError::Config { field, .. }) => field,
            other => panic!("expected a config error, got {other:?}"),
        };
        let d = DensePackingConfig::default();
        d.validate().expect("the default is valid");
        assert_eq!((d.num_samples, d.horizon, d.iteration_count, d.steps_to_execute, d.min_push_steps, d.max_push_steps, d.step_m), (150, 80, 1, 45, 40, 80, 0.0025));
        assert_eq!(field_of(DensePackingConfig { horizon: 0, ..Default::default() }), "horizon");
        assert_eq!(field_of(DensePackingConfig { steps_to_execute: 81, ..Default::default() }), "steps_to_execute");
        assert_eq!(field_of(DensePackingConfig { max_push_steps: 81, ..Default::default() }), "max_push_steps");
        assert_eq!(field_of(DensePackingConfig { min_push_steps: 60, max_push_steps: 50, ..Default::default() }), "max_push_steps");
        assert_eq!(field_of(DensePackingConfig { min_push_steps: 0, ..Default::default() }), "min_push_steps");
        assert_eq!(field_of(DensePackingConfig { step_m: 0.0, ..Default::default() }), "step_m");
        assert_eq!(field_of(DensePackingConfig { row_tolerance_m: -0.01, ..Default::default() }), "row_tolerance_m");
        assert_eq!(field_of(DensePackingConfig { push_height_m: f32::NAN, ..Default::default() }), "push_height_m");
        assert_eq!(field_of(DensePackingConfig { continue_bonus: f32::NEG_INFINITY, ..Default::default() }), "continue_bonus");
        assert_eq!(field_of(DensePackingConfig { contact_margin_m: -0.01, ..Default::default() }), "contact_margin_m");
        assert_eq!(field_of(DensePackingConfig { discount: 1.5, ..Default::default() }), "discount");
        assert_eq!(field_of(DensePackingConfig { targets_per_axis: 0, ..Default::default() }), "targets_per_axis");
        assert_eq!(field_of(DensePackingConfig { workspace_max_m: [0.8, -0.5], ..Default::default() }), "workspace_min_m");
        let config: DensePackingConfig = serde_yaml::from_str("reduction: mean\nrow_axis: x\ncontinue_bonus: 0.001\npush_height_m: 0.308\n").expect("valid yaml");
        assert_eq!((config.reduction, config.row_axis, config.continue_bonus, config.num_samples), (ChamferReduction::Mean, RowAxis::X, 0.001, 150));
        config.validate().expect("valid");
        // The authors' key names are not aliases: a misspelt or foreign key is an error.
        assert!(serde_yaml::from_str::<DensePackingConfig>("num_actions: 80\n").is_err());
        assert!(serde_yaml::from_str::<DensePackingConfig>("reduction: max\n").is_err());
    }
}
