//! Parameters of the sim_world node.

use node_runtime::NodeConfig;
use serde::Deserialize;
use sim::scene::BoxConfig;

#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct SimWorldConfig {
    /// `box_pushing` (dense packing is not simulated yet).
    pub task: String,
    /// The box configuration: box_1, box_2, box_3 or box_4.
    pub scenario: String,
    pub seed: u64,
    /// Simulated seconds per wall second; 0 runs as fast as the machine allows.
    pub real_time_factor: f64,
}

impl Default for SimWorldConfig {
    fn default() -> Self {
        SimWorldConfig { task: "box_pushing".into(), scenario: "box_1".into(), seed: 0, real_time_factor: 1.0 }
    }
}

/// Checks a task and scenario pair; the error names the bad field.
pub fn parse_scenario(task: &str, scenario: &str) -> Result<BoxConfig, String> {
    match task {
        "box_pushing" => BoxConfig::from_name(scenario).ok_or_else(|| format!("scenario '{scenario}' is not a box (box_1, box_2, box_3, box_4)")),
        "dense_packing" => Err("task 'dense_packing' is not simulated yet (only box_pushing)".into()),
        other => Err(format!("task '{other}' is unknown (box_pushing)")),
    }
}

impl NodeConfig for SimWorldConfig {
    fn validate(&self) -> Result<(), String> {
        parse_scenario(&self.task, &self.scenario)?;
        if !(self.real_time_factor.is_finite() && self.real_time_factor >= 0.0) {
            return Err(format!("real_time_factor must be >= 0, got {}", self.real_time_factor));
        }
        Ok(())
    }
}
