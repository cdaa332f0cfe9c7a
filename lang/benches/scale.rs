//! The two models of issue 18 item 5: 50 000 separate `city` declarations
//! (each visited: `W[C17] = 1`), and a `state` line of 200 000 names (with a
//! dynamics equation each, and without: 199 998 errors). Parse + lower +
//! every check + summary + rendering the diagnostics.
//! Run: `cargo bench -p tgx-lang --bench scale`.

use criterion::{criterion_group, criterion_main, Criterion, Throughput};
use tgx_lang::driver::check_bytes;

mod gen;

fn bench(c: &mut Criterion) {
    let mut g = c.benchmark_group("scale");
    g.sample_size(10);
    for (name, src, errors) in [
        ("50000_cities", gen::many_cities(50_000), false),
        ("200000_states", gen::many_states(200_000), false),
        (
            "200000_states_without_dynamics",
            gen::many_states_undefined(200_000),
            true,
        ),
    ] {
        let out = check_bytes("big.tgx", src.as_bytes(), None);
        assert_eq!(out.has_errors(), errors, "{name}");
        g.throughput(Throughput::Bytes(src.len() as u64));
        g.bench_function(format!("check {name}"), |b| {
            b.iter(|| {
                let out = check_bytes("big.tgx", std::hint::black_box(src.as_bytes()), None);
                out.render().len()
            })
        });
        g.bench_function(format!("parse {name}"), |b| {
            b.iter(|| tgx_lang::parse::parse_bytes(std::hint::black_box(src.as_bytes())).is_ok())
        });
    }
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
