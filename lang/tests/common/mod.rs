//! Shared by the corpus tests: one insta snapshot per corpus file.

use std::path::Path;

/// The insta snapshot `<model>.snap` next to a corpus model.
pub fn corpus_snapshot(model: &Path, text: &str) {
    let mut settings = insta::Settings::clone_current();
    settings.set_snapshot_path(model.parent().expect("corpus dir"));
    settings.set_prepend_module_to_snapshot(false);
    settings.set_omit_expression(true);
    let stem = model
        .file_stem()
        .expect("model name")
        .to_string_lossy()
        .into_owned();
    settings.bind(|| insta::assert_snapshot!(stem, text));
}
