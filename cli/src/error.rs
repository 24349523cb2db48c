//! What can go wrong in a command, split by exit code: 2 for the user's input, 1 for the system.

#[derive(Debug)]
pub enum CliError {
    Usage(String),
    Runtime(anyhow::Error),
}

impl From<node_runtime::RuntimeError> for CliError {
    fn from(e: node_runtime::RuntimeError) -> Self {
        match e {
            node_runtime::RuntimeError::Name(_) | node_runtime::RuntimeError::DomainId(_) => CliError::Usage(e.to_string()),
            e => CliError::Runtime(e.into()),
        }
    }
}

impl From<msgs::MsgError> for CliError {
    fn from(e: msgs::MsgError) -> Self {
        CliError::Usage(e.to_string())
    }
}

impl From<episodes::EpisodeError> for CliError {
    fn from(e: episodes::EpisodeError) -> Self {
        CliError::Usage(e.to_string())
    }
}

/// A model error in the user's input (a bad checkpoint path, a bad configuration).
pub fn usage(what: &str) -> impl Fn(robopack_model::ModelError) -> CliError + '_ {
    move |e| CliError::Usage(format!("{what}: {e}"))
}
