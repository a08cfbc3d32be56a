//! Subcommands, one module each (owner in brackets in ARCHITECTURE.md), and what they
//! share: [`out`] (stdout that returns its errors), [`values`] (range-checked option
//! parsers), [`setup`] (the map/camera/robot options).
pub mod bench;
pub mod demo;
pub mod detect;
pub mod eval;
pub mod localize;
pub mod locate;
pub mod map;
pub mod map_input;
pub mod nav;
pub mod out;
pub mod pose;
#[cfg(feature = "ros")]
pub mod ros;
pub mod setup;
pub mod sim;
pub mod tags;
pub mod values;
pub mod walkthrough;
pub mod world;

/// An error and its causes as one line, `a: b: c`, each cause left out when the message
/// before it already says it (our errors print their source's reason themselves, so
/// `{:#}` would repeat it: "Is a directory: Is a directory (os error 21)").
pub fn error_message(e: &anyhow::Error) -> String {
    let mut text = String::new();
    for cause in e.chain() {
        let msg = cause.to_string();
        let reason = match msg.rfind(" (os error ") {
            Some(k) if msg.ends_with(')') => &msg[..k],
            _ => msg.as_str(),
        };
        if text.contains(reason) {
            continue;
        }
        if !text.is_empty() {
            text.push_str(": ");
        }
        text.push_str(&msg);
    }
    text
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_cause_already_said_is_not_repeated() {
        let io = std::io::Error::from_raw_os_error(21); // EISDIR
        let e = anyhow::Error::new(tagnav_io::IoError::Read {
            file: "maps".into(),
            source: io,
        })
        .context("loading the map");
        assert_eq!(
            error_message(&e),
            "loading the map: maps: cannot read: Is a directory"
        );
    }
}
