// A model with a syntax error (a missing `}`).
tgx_macros::tgraph!(
    r#"
problem p
time t in [0, tf], tf free in [0.1, 10]
state x
control u in [-1, 1]
dynamics { x' = u;
minimize tf
"#
);
