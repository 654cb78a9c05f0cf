//! Load errors short enough to read.

/// A load error cut to its first 600 characters: burn lists every missing tensor, which for a
/// checkpoint of another network (or of an older pccn) runs to pages.
pub(crate) fn shortened(message: &str) -> String {
    const KEEP: usize = 600;
    match message.char_indices().nth(KEEP) {
        None => message.to_string(),
        Some((cut, _)) => format!(
            "{} ... ({} more characters). Was the checkpoint written for another network or by an older pccn?",
            &message[..cut],
            message.len() - cut
        ),
    }
}
