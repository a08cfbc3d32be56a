//! Subcommands, one module each (owner in brackets in ARCHITECTURE.md).
pub mod bench;
pub mod demo;
pub mod detect;
pub mod eval;
pub mod localize;
pub mod locate;
pub mod nav;
pub mod out;
pub mod pose;
pub mod setup;
pub mod sim;
pub mod tags;
pub mod values;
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
