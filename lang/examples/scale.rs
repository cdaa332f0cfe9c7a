//! Times `check_bytes` on the two large models of issue 18 (50 000 `city`
//! declarations; a `state` line of 200 000 names).
//! Run: `cargo run --release -p tgx-lang --example scale [-- CITIES STATES]`.

use std::time::Instant;
use tgx_lang::driver::check_bytes;

#[path = "../benches/gen.rs"]
mod gen;

fn main() {
    let args: Vec<usize> = std::env::args()
        .skip(1)
        .filter_map(|a| a.parse().ok())
        .collect();
    let cities = args.first().copied().unwrap_or(50_000);
    let states = args.get(1).copied().unwrap_or(200_000);
    for (name, src) in [
        ("cities", gen::many_cities(cities)),
        ("states", gen::many_states(states)),
        ("states_undefined", gen::many_states_undefined(states)),
    ] {
        let t = Instant::now();
        let parsed = tgx_lang::parse::parse_bytes(src.as_bytes()).is_ok();
        let tp = t.elapsed();
        let t = Instant::now();
        let out = check_bytes("big.tgx", src.as_bytes(), None);
        let tc = t.elapsed();
        let t = Instant::now();
        let rendered = out.render();
        let tr = t.elapsed();
        println!(
            "{name}: {} bytes, parse ok={parsed} {:.3}s, check {:.3}s, render {:.3}s ({} diags, {} bytes), summary {:?}",
            src.len(),
            tp.as_secs_f64(),
            tc.as_secs_f64(),
            tr.as_secs_f64(),
            out.diags.len(),
            rendered.len(),
            out.summary.as_ref().map(|s| (s.nx, s.city_sets, s.cities)),
        );
        if let Some(d) = out.diags.last() {
            let last = tgx_lang::diag::render(std::slice::from_ref(d), "big.tgx", &src);
            println!("last of the diagnostics:\n{last}");
        }
    }
}
