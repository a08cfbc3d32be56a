//! The crate's one error type.

/// What can go wrong speaking ROS 2.
#[derive(Debug, thiserror::Error)]
pub enum RosError {
    /// A ROS name that the rules of ROS 2 names refuse.
    #[error("ROS name {name:?}: {reason}")]
    Name {
        /// The name as given.
        name: String,
        /// Which rule it breaks.
        reason: String,
    },
    /// The DDS domain id is outside what RTPS's port mapping allows.
    #[error("ROS domain id {domain}: must be at most {max} (RTPS port mapping)")]
    Domain {
        /// The id given.
        domain: u16,
        /// The largest id allowed.
        max: u16,
    },
    /// The DDS participant, a topic, a reader or a writer could not be made.
    #[error("DDS: cannot create the {what}: {reason}")]
    Create {
        /// The entity (`participant`, `topic rt/tf`, `reader of rt/odom`).
        what: String,
        /// RustDDS's message.
        reason: String,
    },
    /// A sample could not be written.
    #[error("DDS: cannot publish on {topic}: {reason}")]
    Write {
        /// The ROS topic.
        topic: String,
        /// RustDDS's message.
        reason: String,
    },
    /// A sample could not be read.
    #[error("DDS: cannot read from {topic}: {reason}")]
    Read {
        /// The ROS topic.
        topic: String,
        /// RustDDS's message.
        reason: String,
    },
    /// A sample arrived but does not decode as the topic's type.
    #[error("{topic}: a {type_name} sample does not decode: {source}")]
    Decode {
        /// The ROS topic.
        topic: String,
        /// The ROS type expected.
        type_name: &'static str,
        /// The codec's error (field and byte offset).
        source: Box<tagnav_io::IoError>,
    },
    /// Registering a subscription with a `mio` poll failed.
    #[error("cannot wait on {topic}: {source}")]
    Poll {
        /// The ROS topic.
        topic: String,
        /// The system's error.
        source: std::io::Error,
    },
}
