//! The paper's two tasks (section 4): what a checkpoint, a data set and a planner are for.

use serde::{Deserialize, Serialize};

/// A task; written `box_pushing` / `dense_packing` in files and on the command line.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default, Serialize, Deserialize, clap::ValueEnum)]
#[serde(rename_all = "snake_case")]
#[value(rename_all = "snake_case")]
pub enum Task {
    /// Non-prehensile pushing of a box of unknown mass distribution with a held rod.
    #[default]
    BoxPushing,
    /// Making room in a packed tray for a held object.
    DensePacking,
}

impl Task {
    /// The name used in files, paths and on the command line.
    pub fn name(&self) -> &'static str {
        match self {
            Task::BoxPushing => "box_pushing",
            Task::DensePacking => "dense_packing",
        }
    }
}

impl std::fmt::Display for Task {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn names_round_trip_through_serde_and_clap() {
        for t in [Task::BoxPushing, Task::DensePacking] {
            let json = serde_json::to_string(&t).unwrap();
            assert_eq!(json, format!("\"{}\"", t.name()));
            assert_eq!(serde_json::from_str::<Task>(&json).unwrap(), t);
            assert_eq!(<Task as clap::ValueEnum>::from_str(t.name(), false).unwrap(), t);
        }
        assert!(serde_json::from_str::<Task>("\"box-pushing\"").is_err());
    }
}
