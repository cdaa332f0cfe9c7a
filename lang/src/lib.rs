//! `tgx-lang`: the T-graph language front end.
