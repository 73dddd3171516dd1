//! Errors from reading a robot description. Every variant names the element at fault so that a
//! user with a 90-link URDF can find the line to fix.

use std::path::PathBuf;

#[derive(Debug, thiserror::Error)]
pub enum ModelError {
    #[error("cannot read {path}: {source}")]
    Io {
        path: PathBuf,
        source: std::io::Error,
    },
    #[error("URDF does not parse: {0}")]
    Parse(String),
    #[error("robot config {path} does not parse: {message}")]
    Config { path: PathBuf, message: String },
    #[error("URDF has no links")]
    Empty,
    #[error("link `{0}` is defined twice")]
    DuplicateLink(String),
    #[error("joint `{0}` is defined twice")]
    DuplicateJoint(String),
    #[error("joint `{joint}` names parent link `{link}`, which does not exist")]
    MissingParent { joint: String, link: String },
    #[error("joint `{joint}` names child link `{link}`, which does not exist")]
    MissingChild { joint: String, link: String },
    #[error("link `{link}` is the child of two joints (`{first}` and `{second}`)")]
    TwoParents {
        link: String,
        first: String,
        second: String,
    },
    #[error("the kinematic graph has several roots: {0:?}; a robot must be one tree")]
    SeveralRoots(Vec<String>),
    #[error("the kinematic graph has a cycle through link `{0}`")]
    Cycle(String),
    #[error("{element}: value `{field}` is not finite")]
    NotFinite { element: String, field: String },
    #[error("link `{link}`: {reason}")]
    BadInertia { link: String, reason: String },
    #[error("joint `{joint}`: {reason}")]
    BadJoint { joint: String, reason: String },
    #[error("link `{link}`, collision {index}: {reason}")]
    BadCollision {
        link: String,
        index: usize,
        reason: String,
    },
    #[error("robot config: unknown joint `{joint}` (in {context})")]
    UnknownJoint { joint: String, context: String },
    #[error("robot config: unknown link `{link}` (in {context})")]
    UnknownLink { link: String, context: String },
    #[error("robot config: {0}")]
    BadConfig(String),
}

pub type Result<T, E = ModelError> = std::result::Result<T, E>;
