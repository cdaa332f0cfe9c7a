//! Generators of large models (issue 18): shared by the `scale` bench, the
//! `scale` example and the `check_scale` test (included with `#[path]`).

#![allow(dead_code)]

use std::fmt::Write as _;

/// A model with `n` separate `city` declarations (`city C17 = disk(...)`),
/// each visited (`W[C17] = 1`): about 45 bytes per city and constraint, so
/// 50 000 cities make about 2.2 MB.
pub fn many_cities(n: usize) -> String {
    let mut s = String::with_capacity(n * 64 + 512);
    s.push_str(
        "problem many_cities\n\
         time t in [0, tf], tf free in [0, 1e6]\n\
         state x, y\n\
         control u in [-1, 1], v in [-1, 1]\n\
         label l[2] = (x, y)\n\
         dynamics { x' = u; y' = v }\n",
    );
    for k in 0..n {
        let (x, y) = ((k % 250) * 3, (k / 250) * 3);
        let _ = writeln!(s, "city C{k} = disk([{x}, {y}], 1)");
    }
    s.push_str("subject to {\n");
    for k in 0..n {
        let _ = writeln!(s, "  W[C{k}] = 1;");
    }
    s.push_str("  l(tf) = l(t0)\n}\nminimize tf - t0\n");
    s
}

/// A model whose `state` line lists `n` names (`state x0, x1, ...`), one
/// dynamics equation each (a chain `x5' = x4`), with the label on the first
/// two: about 20 bytes per state, so 200 000 states make about 4 MB.
pub fn many_states(n: usize) -> String {
    let n = n.max(2);
    let mut s = String::with_capacity(n * 24 + 512);
    s.push_str("problem many_states\ntime t in [0, tf], tf free in [0, 100]\nstate ");
    for k in 0..n {
        if k > 0 {
            s.push_str(", ");
        }
        let _ = write!(s, "x{k}");
    }
    s.push_str("\ncontrol u in [-1, 1], v in [-1, 1]\nlabel l[2] = (x0, x1)\ndynamics {\n");
    for k in 0..n {
        let rhs = match k {
            0 => "u".to_string(),
            1 => "v".to_string(),
            _ => format!("x{}", k - 1),
        };
        let _ = writeln!(s, "  x{k}' = {rhs};");
    }
    s.push_str(
        "}\ncity A = disk([1, 1], 0.5)\n\
         subject to { W[A] = 1; l(tf) = l(t0) }\nminimize tf - t0\n",
    );
    s
}

/// A `state` line of `n` names of which only the first two have dynamics:
/// every other state is an error, so this times diagnostics at scale.
pub fn many_states_undefined(n: usize) -> String {
    let n = n.max(2);
    let mut s = String::with_capacity(n * 10 + 512);
    s.push_str("problem many_states\ntime t in [0, tf], tf free in [0, 100]\nstate ");
    for k in 0..n {
        if k > 0 {
            s.push_str(", ");
        }
        let _ = write!(s, "x{k}");
    }
    s.push_str(
        "\ncontrol u in [-1, 1], v in [-1, 1]\nlabel l[2] = (x0, x1)\n\
         dynamics { x0' = u; x1' = v }\ncity A = disk([1, 1], 0.5)\n\
         subject to { W[A] = 1; l(tf) = l(t0) }\nminimize tf - t0\n",
    );
    s
}
