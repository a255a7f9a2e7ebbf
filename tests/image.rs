//! Every feature measured from images (`from_image`, derived by the generator from the
//! feature's definition): at random poses and geometries, y and s computed from the true
//! images of the parameters (`vs_runtime::feature::param_image`) are the true y and s of
//! `observe`; they do not change when an image is scaled (a point's depth, a line's
//! moment); the loaded feature gives the compiled one's bits; and a feature that is not
//! an image quantity has no such function, with the generator's reason naming the
//! parameter.
use vs_load::LoadedFeature;
use vs_runtime::feature::{param_image, FeatureModel, ImageError, ObservationBuf};
use vs_tests::{intrinsics, random_config, Rng};

fn images(
    f: &dyn FeatureModel,
    r: &[[f64; 3]; 3],
    t: &[f64; 3],
    k: &[[f64; 3]; 3],
    lambda: &[f64],
) -> Vec<[f64; 3]> {
    f.info()
        .params
        .iter()
        .map(|p| param_image(p.kind, r, t, k, &lambda[p.offset..p.offset + p.len]))
        .collect()
}

#[test]
fn from_image_of_the_true_images_is_observe_for_every_builtin() {
    for info in vs_generated::FEATURES.iter() {
        let name = info.name;
        let c = vs_generated::model(name).unwrap();
        let l = LoadedFeature::from_source(info.source, None).unwrap();
        assert_eq!(c.info().not_image, None, "{name}: {:?}", c.info().not_image);
        let ci = c.info().clone();
        let kinds: Vec<(&str, &str, usize, usize)> = ci
            .params
            .iter()
            .map(|p| ("", p.kind.name(), p.offset, p.len))
            .collect();
        let mut rng = Rng::new(5);
        let mut sc = vec![0.0; c.scratch_len()];
        let mut sl = vec![0.0; l.scratch_len()];
        let (mut y, mut s) = (vec![0.0; ci.m], vec![0.0; ci.s]);
        let (mut y2, mut s2) = (vec![0.0; ci.m], vec![0.0; ci.s]);
        let mut worst: f64 = 0.0;
        for case in 0..100 {
            let k = intrinsics(&mut rng);
            let (pose, lambda) = random_config(&mut rng, &kinds, ci.l);
            let (r, t) = (pose.r_arr(), pose.t_arr());
            let mut o = ObservationBuf::new(&ci);
            c.observe(&r, &t, &k, &lambda, &mut o, &mut sc);
            let mut g = images(&*c, &r, &t, &k, &lambda);
            c.y_from_image(&k, &g, &mut y, &mut s, &mut sc).unwrap();
            for (a, b) in y.iter().chain(&s).zip(o.y.iter().chain(&o.s)) {
                let e = (a - b).abs() / b.abs().max(1.0);
                assert!(
                    e < 1e-9,
                    "{name} case {case}: from_image {a} vs observe {b}"
                );
                worst = worst.max(e);
            }
            // the loaded program: the same bits
            l.y_from_image(&k, &g, &mut y2, &mut s2, &mut sl).unwrap();
            assert!(
                y.iter()
                    .chain(&s)
                    .zip(y2.iter().chain(&s2))
                    .all(|(a, b)| a.to_bits() == b.to_bits()),
                "{name} case {case}: loaded {y2:?} vs compiled {y:?}"
            );
            // any positive multiple of each image: the same values
            for gi in g.iter_mut() {
                let a = rng.uniform(0.2, 5.0);
                *gi = gi.map(|x| x * a);
            }
            c.y_from_image(&k, &g, &mut y2, &mut s2, &mut sc).unwrap();
            for (a, b) in y2.iter().chain(&s2).zip(y.iter().chain(&s)) {
                assert!(
                    (a - b).abs() <= 1e-9 * b.abs().max(1.0),
                    "{name} case {case}: scaled image {a} vs {b}"
                );
            }
        }
        assert!(worst < 1e-9, "{name}: {worst}");
    }
}

#[test]
fn from_image_reports_bad_images() {
    let c = vs_generated::model("points3").unwrap();
    let ci = c.info().clone();
    let k = [[800.0, 0.0, 320.0], [0.0, 800.0, 240.0], [0.0, 0.0, 1.0]];
    let mut sc = vec![0.0; c.scratch_len()];
    let (mut y, mut s) = (vec![7.0; ci.m], vec![0.0; ci.s]);
    let good = [
        [100.0, 200.0, 1.0],
        [300.0, 200.0, 1.0],
        [200.0, 100.0, 1.0],
    ];
    assert_eq!(
        c.y_from_image(&k, &good[..2], &mut y, &mut s, &mut sc),
        Err(ImageError::Count {
            expected: 3,
            found: 2
        })
    );
    // a point at infinity (third component 0) and a NaN: degenerate, y untouched
    let mut inf = good;
    inf[1][2] = 0.0;
    assert_eq!(
        c.y_from_image(&k, &inf, &mut y, &mut s, &mut sc),
        Err(ImageError::NonFinite)
    );
    let mut nan = good;
    nan[0][0] = f64::NAN;
    assert_eq!(
        c.y_from_image(&k, &nan, &mut y, &mut s, &mut sc),
        Err(ImageError::NonFinite)
    );
    assert!(y.iter().all(|&v| v == 7.0));
    let l = LoadedFeature::from_source(vs_generated::feature_info("points3").unwrap().source, None)
        .unwrap();
    let mut sl = vec![0.0; l.scratch_len()];
    assert_eq!(
        l.y_from_image(&k, &inf, &mut y, &mut s, &mut sl),
        Err(ImageError::NonFinite)
    );
    assert_eq!(
        l.y_from_image(&k, &good[..1], &mut y, &mut s, &mut sl),
        Err(ImageError::Count {
            expected: 3,
            found: 1
        })
    );
    l.y_from_image(&k, &good, &mut y, &mut s, &mut sl).unwrap();
    // through K K⁻¹: rounding only
    let want = [100.0, 200.0, 300.0, 200.0, 200.0, 100.0];
    assert!(
        y.iter().zip(want).all(|(a, b)| (a - b).abs() < 1e-9),
        "{y:?}"
    );
}

/// Features that are not image quantities, each with the parameter and the reason the
/// generator must give.
const NOT_IMAGE: &[(&str, &str, &str)] = &[
    (
        "feature depth_ratio { param x1: point; param x2: point;
           output y = cam(x1).z / cam(x2).z; }",
        "`x1`",
        "the depth",
    ),
    (
        "feature line_dir { param l: line; let u = dir(cam(l));
           output y = xy(u) / u.z; }",
        "`l`",
        "the direction within its plane of sight",
    ),
    (
        "feature line_dist { param l: line; param x: point;
           let h = moment(cam(l)); let c = cam(x);
           output y = dot(h, c) / c.z; }",
        "`l`",
        "the scale of the moment",
    ),
    (
        "feature dir_depth { param u: direction; let a = cam(u);
           output y = a.z / a.x; }",
        "`u`",
        "the depth component",
    ),
    (
        "feature direct { param x: point; let c = cam(x);
           output y = (proj(c) + x[0..2] * c.z) / c.z; }",
        "`x`",
        "base-frame coordinates",
    ),
    (
        "feature raw_line { param l: line; measured h = image_line(l);
           let m = transpose(Kinv) * moment(cam(l));
           output y = (h[0] * m[0..2]) / m.z; }",
        "`l`",
        "the scale of the moment",
    ),
];

#[test]
fn a_feature_that_is_not_an_image_quantity_has_no_from_image() {
    for (src, param, why) in NOT_IMAGE {
        let l = LoadedFeature::from_source(src, None).unwrap_or_else(|e| panic!("{src}: {e}"));
        let reason = l
            .info()
            .not_image
            .clone()
            .unwrap_or_else(|| panic!("{src}: accepted as an image quantity"));
        assert!(
            reason.contains(param) && reason.contains(why),
            "{src}: {reason}"
        );
        let n = l.info().params.len();
        let (mut y, mut s) = (vec![0.0; l.info().m], vec![0.0; l.info().s]);
        let mut sl = vec![0.0; l.scratch_len()];
        let k = [[800.0, 0.0, 320.0], [0.0, 800.0, 240.0], [0.0, 0.0, 1.0]];
        assert_eq!(
            l.y_from_image(&k, &vec![[1.0, 2.0, 1.0]; n], &mut y, &mut s, &mut sl),
            Err(ImageError::NotImage)
        );
        // the generated module says the same and has no `from_image`
        let code = vs_derive::generate_str(src, None, None).unwrap();
        assert!(!code.contains("pub fn from_image"), "{src}");
        assert!(code.contains("NOT_IMAGE: Option<&str> = Some("), "{src}");
        // with the runtime's trait, whose `from_image` says `NotImage`: Rust that parses
        let code = vs_derive::generate_str(src, None, Some("::vs_runtime")).unwrap();
        syn::parse_file(&code).unwrap_or_else(|e| panic!("{src}: {e}"));
        assert!(code.contains("ImageError::NotImage"), "{src}");
    }
}
