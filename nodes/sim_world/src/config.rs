//! Parameters of the sim_world node.

use node_runtime::NodeConfig;
use serde::Deserialize;
use sim::episode::Scenario;

#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct SimWorldConfig {
    /// `box_pushing` or `dense_packing`.
    pub task: String,
    /// box_pushing: box_1, box_2, box_3 or box_4; dense_packing: rows_2x3.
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
pub fn parse_scenario(task: &str, scenario: &str) -> Result<Scenario, String> {
    Scenario::parse(task, scenario)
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
