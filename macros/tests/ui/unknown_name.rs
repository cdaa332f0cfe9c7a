// A model that uses a name it never declares.
tgx_macros::tgraph!(
    r#"
problem p
time t in [0, tf], tf free in [0.1, 10]
state x
control u in [-1, 1]
dynamics { x' = speed * u; }
subject to { x(t0) = 0; x(tf) = 1; }
minimize tf
"#
);
