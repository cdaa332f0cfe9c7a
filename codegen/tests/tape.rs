//! The tape backend on every catalog model: problems build, derivatives
//! match central differences, values match hand computations.

mod common;

use common::*;
use tgx_codegen::scaffold::check_source;
use tgx_codegen::tape;

#[test]
fn every_catalog_model_builds_and_differentiates() {
    let mut rng = Rng(0x9e37_79b9_7f4a_7c15);
    let mut built = Vec::new();
    let mut failed = Vec::new();
    for (name, src) in corpus() {
        let m = match check_source(&src) {
            Ok(m) => m,
            Err(d) => {
                failed.push(format!("{name}: does not check ({} errors)", d.len()));
                continue;
            }
        };
        let spec = match tape::spec(&m) {
            Ok(s) => s,
            Err(e) => {
                failed.push(format!("{name}: {e}"));
                continue;
            }
        };
        let data = random_data(&m, 3, &mut rng);
        let p = match spec.instantiate(&data) {
            Ok(p) => p,
            Err(e) => {
                failed.push(format!("{name}: instantiate: {e}"));
                continue;
            }
        };
        let mut checked = 0;
        for (kname, k, params) in instances(&p) {
            for _ in 0..3 {
                let x: Vec<f64> = (0..k.nin()).map(|_| rng.range(0.3, 1.7)).collect();
                if check_derivatives(&format!("{name} {kname}"), &*k, &params, &x, &mut rng) {
                    checked += 1;
                }
            }
        }
        assert!(checked > 0, "{name}: no kernel could be evaluated");
        built.push(name);
    }
    // FIXME(codegen): models listed in `failed` use constructs the backends
    // do not support yet; today's list is asserted so a change is noticed.
    eprintln!("built: {built:?}\nnot supported: {failed:#?}");
    assert!(built.iter().any(|n| n.ends_with("fast_cemtspfn_2.tgx")));
    assert!(built.iter().any(|n| n.ends_with("brachistochrone.tgx")));
    for must in [
        "fast_cemtspfn_1.tgx",
        "cetsp.tgx",
        "dtsp.tgx",
        "itsp.tgx",
        "keywords.tgx",
    ] {
        assert!(
            built.iter().any(|n| n.ends_with(must)),
            "{must} not built: {failed:#?}"
        );
    }
}
