//! Parsing + checking a 1 MB model: the fast_cemtspfn model with ~20 000
//! cities given as inline data defaults (so the data and geometry checks run
//! too).

use criterion::{criterion_group, criterion_main, Criterion};
use tgx_lang::driver::check_bytes;

/// A model of about `bytes` bytes.
pub fn big_model(bytes: usize) -> String {
    let mut centers = String::new();
    let mut radii = String::new();
    let mut taus = String::new();
    let mut k = 0usize;
    while centers.len() + radii.len() + taus.len() < bytes {
        if k > 0 {
            centers.push_str(",\n  ");
            radii.push_str(", ");
            taus.push_str(", ");
        }
        centers.push_str(&format!("[{}.5, {}.25]", (k % 300) * 4, (k / 300) * 4));
        radii.push_str("1.25");
        taus.push_str("0.5");
        k += 1;
    }
    format!(
        "problem big\n\
         data center[N][2] = [\n  {centers}\n]\n\
         data radius[N] = [{radii}]\n\
         data tau[N] = [{taus}]\n\
         data obs_center[M][2] = [[-10, -10]], obs_axes[M][2] = [[2, 1]]\n\
         time t in [0, tf], tf free\n\
         state x1, x2, x3, x4\n\
         control u1 in [-1, 1], u2 in [-1, 1]\n\
         label l[4] = (x1, x2, x3, x4)\n\
         dynamics {{ x1' = x3; x2' = x4; x3' = u1; x4' = u2 }}\n\
         path {{ -1 <= x3 <= 1; -1 <= x4 <= 1 }}\n\
         city C[i in 1..N] = disk(center[i], radius[i]) on (l1, l2)\n\
         forbid F[k in 1..M] = ellipse(obs_center[k], obs_axes[k]) on (x1, x2)\n\
         subject to {{ T[C[i]] >= tau[i] for i in 1..N; l(t0) = 0; l(tf) = 0 }}\n\
         minimize tf - t0\n"
    )
}

fn bench(c: &mut Criterion) {
    let src = big_model(1 << 20);
    let out = check_bytes("big.tgx", src.as_bytes(), None);
    assert!(!out.has_errors(), "{}", out.render());
    let mut g = c.benchmark_group("check");
    g.sample_size(10);
    g.bench_function("parse+check 1 MB model", |b| {
        b.iter(|| check_bytes("big.tgx", src.as_bytes(), None))
    });
    g.bench_function("parse only 1 MB model", |b| {
        b.iter(|| tgx_lang::parse::parse_bytes(src.as_bytes()).is_ok())
    });
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
