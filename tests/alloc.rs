//! The generated hot functions never touch the heap: a counting global
//! allocator sees zero allocations while every function of every built-in
//! feature runs.
use vs_runtime::feature::Feature;
use vs_tests::allocations;

fn run_all<F, const M: usize, const P: usize, const L: usize, const S: usize>()
where
    F: Feature<M, P, L, S>,
{
    let r = [[0.0, -1.0, 0.0], [0.0, 0.0, -1.0], [1.0, 0.0, 0.0]];
    let t = [0.1, 0.0, 0.3];
    let k = [[800.0, 0.0, 320.0], [0.0, 800.0, 240.0], [0.0, 0.0, 1.0]];
    let mut lambda = [0.0; L];
    for (i, l) in lambda.iter_mut().enumerate() {
        *l = 1.0 + 0.1 * i as f64;
    }
    let c = vs_runtime::feature::c_of(&r, &t);
    let o = F::observe(&r, &t, &k, &lambda);
    let th = F::theta_of(&lambda);
    let z = F::z_hat(&r, &c, &k, &o.s, &th);
    let a = F::a_c(&r, &c, &k, &o.s, &o.y, &th);
    let d = F::dz_dxi(&r, &c, &k, &o.s, &th);
    let y = F::y_c(&r, &c, &k, &o.s, &o.y, &o.y, &[1.0; M]);
    let (w, zeta) = F::w_zeta(&r, &c, &k, &o.s, &o.y);
    let mut images = [[0.0; 3]; 8];
    for (g, &(_, kind, off, len)) in images.iter_mut().zip(F::PARAMS) {
        let kind = vs_runtime::feature::ParamKind::from_name(kind).unwrap();
        *g = vs_runtime::feature::param_image(kind, &r, &t, &k, &lambda[off..off + len]);
    }
    let before = allocations();
    let from_image = F::from_image(&k, &images[..F::PARAMS.len()]);
    assert_eq!(allocations(), before, "{}: from_image allocated", F::NAME);
    // every output reaches black_box, so nothing is optimized away
    std::hint::black_box((o, th, z, a, d, y, w, zeta, from_image.ok()));
}

/// The loaded feature's `y_from_image` (the per-frame call of an image pipeline) does
/// not allocate either.
#[test]
fn loaded_from_image_does_not_allocate() {
    use vs_runtime::feature::FeatureModel;
    for info in vs_generated::FEATURES.iter() {
        let l = vs_load::LoadedFeature::from_source(info.source, None).unwrap();
        let fi = l.info().clone();
        let images = vec![[300.0, 200.0, 1.0]; fi.params.len()];
        let k = [[800.0, 0.0, 320.0], [0.0, 800.0, 240.0], [0.0, 0.0, 1.0]];
        let (mut y, mut s) = (vec![0.0; fi.m], vec![0.0; fi.s]);
        let mut scratch = vec![0.0; l.scratch_len()];
        let before = allocations();
        let r = l.y_from_image(&k, &images, &mut y, &mut s, &mut scratch);
        assert_eq!(allocations(), before, "{}: y_from_image allocated", fi.name);
        std::hint::black_box(r.ok());
    }
}

#[test]
fn generated_functions_do_not_allocate() {
    macro_rules! run {
        ($($f:ident),*) => {{
            $( {
                use vs_generated::$f as f;
                run_all::<f::Feature, { f::M }, { f::THETA_DIM }, { f::LAMBDA_DIM }, { f::MEAS_DIM }>();
            } )*
        }};
    }
    // warm up (lazy statics of the test harness, if any)
    run!(point);
    let before = allocations();
    vs_generated::for_each_feature!(run);
    let after = allocations();
    assert_eq!(
        after - before,
        0,
        "generated code allocated {} times",
        after - before
    );
    // and the counter does count: a Vec allocates
    let v: Vec<u8> = Vec::with_capacity(16);
    assert!(allocations() > after, "{}", v.capacity());
}
