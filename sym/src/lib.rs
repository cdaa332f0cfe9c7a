//! `tgx-sym`: hash-consed symbolic expression graph.
