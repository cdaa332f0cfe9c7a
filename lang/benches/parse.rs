//! Parsing a generated 1 MB model (inline data for ~37 000 disk cities).
//! Run: `cargo bench -p tgx-lang --bench parse`.

use criterion::{criterion_group, criterion_main, Criterion, Throughput};

/// A model of about `bytes` bytes: every city given inline.
fn model(bytes: usize) -> String {
    let mut centers = String::new();
    let mut radii = String::new();
    let mut i = 0usize;
    while centers.len() + radii.len() < bytes {
        let (x, y) = (
            (i * 7919 % 10007) as f64 * 0.1,
            (i * 104729 % 10009) as f64 * 0.1,
        );
        centers.push_str(&format!("[{x:.3}, {y:.3}], "));
        radii.push_str(&format!("{:.3}, ", 0.01 + (i % 7) as f64 * 0.001));
        i += 1;
    }
    format!(
        "problem big\ndata center[N][2] = [{centers}]\ndata radius[N] = [{radii}]\n\
         time t in [0, tf], tf free\nstate p[2]\ncontrol w[2]\nlabel l[2] = p\n\
         dynamics {{ p' = w }}\npath {{ norm2(w) <= 1 }}\n\
         city C[i in 1..N] = disk(center[i], radius[i])\n\
         subject to {{ W[C[i]] = 1 for i in 1..N; l(tf) = l(t0) }}\nminimize tf - t0\n"
    )
}

fn bench(c: &mut Criterion) {
    let src = model(1 << 20);
    let mut g = c.benchmark_group("parse");
    g.throughput(Throughput::Bytes(src.len() as u64));
    g.sample_size(10);
    g.bench_function("1MB_model", |b| {
        b.iter(|| {
            let f = tgx_lang::parse::parse_bytes(std::hint::black_box(src.as_bytes()));
            assert!(f.is_ok());
            f
        })
    });
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
