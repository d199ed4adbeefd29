//! The whole pipeline on small scenes built for one property each.

use std::path::Path;

use pelt_core::render::strand_cache::StrandCache;

use pelt_core::{Render, RenderOptions, SceneFile, World};

fn render(world: &World, options: &RenderOptions) -> Render {
    pelt_core::render(world, options).expect("within the limits")
}

fn world(text: &str) -> World {
    World::build(&SceneFile::parse(Path::new("test.toml"), text.to_string()).unwrap()).unwrap()
}

const CAMERA: &str = r#"
[camera]
projection = "orthographic"
position = [0.0, 0.0, 10.0]
look_at = [0.0, 0.0, 0.0]
width = 4.0
resolution = [80, 80]

[ambient]
intensity = 1.0
"#;

/// A small furry ball at depth `z`, seen from +z.
fn ball(z: f64) -> String {
    format!(
        r#"
[[sphere]]
name = "ball"
center = [0.0, 0.0, {z}]
radius = 0.5

[[groom]]
surface = "ball"
count = 2000
length = 0.4
root_width = 0.002
root_color = [1.0, 1.0, 1.0]
"#
    )
}

/// An opaque wall at z = 0 covering the whole view.
const WALL: &str = r#"
[[nurbs]]
name = "wall"
degree_u = 1
degree_v = 1
control_points = [[[-5.0, -5.0, 0.0], [-5.0, 5.0, 0.0]], [[5.0, -5.0, 0.0], [5.0, 5.0, 0.0]]]
"#;

#[test]
fn hair_wholly_behind_a_surface_contributes_nothing() {
    let open = render(&world(&format!("{CAMERA}{}", ball(-3.0))), &RenderOptions::default());
    assert!(
        open.measurements.dalpha.count > 1000,
        "control: the hair is visible without the wall"
    );

    let hidden = render(
        &world(&format!("{CAMERA}{}{WALL}", ball(-3.0))),
        &RenderOptions::default(),
    );
    assert_eq!(hidden.measurements.dalpha.count, 0);
    assert!(hidden.layers.hair.iter().all(|p| *p == [0.0; 4]));
    assert!(hidden.layers.hair_n.iter().all(|&n| n == 0.0));
    // The final image is the wall alone.
    assert_eq!(hidden.layers.beauty, hidden.layers.surface);
}

#[test]
fn hair_in_front_of_a_surface_is_kept_whole() {
    let r = render(
        &world(&format!("{CAMERA}{}{WALL}", ball(3.0))),
        &RenderOptions::default(),
    );
    let alone = render(&world(&format!("{CAMERA}{}", ball(3.0))), &RenderOptions::default());
    assert_eq!(r.layers.hair, alone.layers.hair);
}

#[test]
fn hair_straddling_a_silhouette_counts_for_the_visible_fraction() {
    // The ball's centre lies in the wall's plane: hair behind it is hidden,
    // hair in front kept. The visible coverage sits between none and all.
    let cut = render(
        &world(&format!("{CAMERA}{}{WALL}", ball(0.0))),
        &RenderOptions::default(),
    );
    let whole = render(&world(&format!("{CAMERA}{}", ball(0.0))), &RenderOptions::default());
    let sum = |r: &pelt_core::Render| r.measurements.dalpha.mean() * r.measurements.dalpha.count as f64;
    let (c, w) = (sum(&cut), sum(&whole));
    assert!(c > 0.3 * w && c < 0.7 * w, "{c} of {w}");
}

#[test]
fn renormalization_factor_one_leaves_the_image_alone() {
    let w = world(&format!("{CAMERA}{}", ball(0.0)));
    let r = render(
        &w,
        &RenderOptions {
            renormalization_factor: Some(1.0),
            ..Default::default()
        },
    );
    let mut layers = r.layers.clone();
    layers.compose(1.0, pelt_core::renormalize::Model::Paper).unwrap();
    assert_eq!(layers.beauty, r.layers.beauty);
    // Without renormalization the final image is hair over surface.
    for i in 0..layers.pixel_count() {
        let (h, s) = (layers.hair[i], layers.surface[i]);
        let expect = (0..4).map(|c| h[c] + (1.0 - h[3]) * s[c]).collect::<Vec<f32>>();
        assert_eq!(layers.beauty[i].to_vec(), expect);
    }
}

#[test]
fn renormalized_alpha_tracks_eq5_per_pixel() {
    // After renormalization with the paper's estimator each hair pixel's
    // alpha is ⟨α_m⟩ scaled by α_n/⟨α_n⟩, never above 1.
    let w = world(&format!("{CAMERA}{}", ball(0.0)));
    let r = render(
        &w,
        &RenderOptions {
            renormalization_factor: Some(8.0),
            model: Some(pelt_core::renormalize::Model::Paper),
            ..Default::default()
        },
    );
    let hair = r.layers.renormalized_hair();
    let mut checked = 0;
    for (i, px) in hair.iter().enumerate() {
        let (n, d, a) = (
            r.layers.hair_n[i] as f64,
            r.layers.hair_dalpha[i] as f64,
            r.layers.hair[i][3] as f64,
        );
        if n == 0.0 {
            assert_eq!(*px, [0.0; 4]);
            continue;
        }
        let t = pelt_core::renormalize::transfer(d, n, 8.0);
        let expect = (a * t).min(1.0);
        assert!((px[3] as f64 - expect).abs() < 1e-6);
        assert!(px[3] <= 1.0);
        checked += 1;
    }
    assert!(checked > 100);
}

/// The tile pass is a seam: any consumer can take a view's fragments. Here
/// a consumer that only sums coverage sees exactly the fragments, and the
/// δα, that the camera's compositing consumer measured.
#[test]
fn a_custom_consumer_sees_the_fragments_the_camera_composites() {
    use pelt_core::coverage::HairFragment;
    use pelt_core::render::binning::{bin, HairIndex};
    use pelt_core::render::tile_pass::{FragmentSink, Radiance, TilePass};
    use pelt_core::render::view::View;
    use pelt_core::shade::Adjust;

    #[derive(Default)]
    struct Sum {
        fragments: u64,
        dalpha: f64,
    }
    impl FragmentSink for Sum {
        fn fragment(&mut self, _hair: u32, f: &HairFragment, _outline: &[pelt_core::coverage::Outline]) {
            self.fragments += 1;
            self.dalpha += f.dalpha as f32 as f64;
        }
    }

    let w = world(&format!("{CAMERA}{}", ball(0.0)));
    let camera = render(&w, &RenderOptions::default());
    let view = View::new(&w.camera, w.settings.tile_size);
    let index = HairIndex::new(&pelt_core::render::hair_counts(&w, 1.0));
    let opaque = pelt_core::zbuffer::rasterize(&w.surfaces, &w.camera, &w.lighting, w.settings.samples, 64);
    let strands = StrandCache::none();
    let adjust = vec![Adjust::NONE; w.hairs.len()];
    let (bins, seams) = bin(&w, &view, &index, &strands, &adjust, None, &|_| {}, None);
    let pass = TilePass {
        world: &w,
        view,
        index: &index,
        zbuffer: &opaque.zbuffer,
        adjust: &adjust,
        radiance: Radiance::CoverageOnly,
        lighting: &w.lighting,
        strands: &strands,
        seams: &seams,
        contrast: pelt_core::strand::Contrast::NONE,
    };
    let mut sum = Sum::default();
    for t in 0..view.grid.len() {
        pass.run(&bins.per_tile[t], view.grid.rect(t), &mut sum);
    }
    let m = &camera.measurements.dalpha;
    assert!(m.count > 1000);
    assert_eq!(sum.fragments, m.count);
    let expect = m.mean() * m.count as f64;
    assert!(
        (sum.dalpha - expect).abs() < 1e-9 * expect,
        "{} vs {expect}",
        sum.dalpha
    );
}

/// The core checks its own limits: a library caller gets an error, not an
/// abort or a wrapped hair index.
#[test]
fn the_core_refuses_renders_over_its_limits() {
    use pelt_core::limits::LimitError;
    let w = world(&format!("{CAMERA}{}", ball(0.0)));
    let too_many = pelt_core::render(
        &w,
        &RenderOptions {
            density: 3e6,
            ..Default::default()
        },
    );
    assert!(
        matches!(too_many, Err(pelt_core::Error::Limit(LimitError::Hairs { .. }))),
        "2000 hairs × 3e6 is over u32"
    );
    let small_budget = pelt_core::render(
        &w,
        &RenderOptions {
            max_memory: Some(1 << 20),
            ..Default::default()
        },
    );
    match small_budget {
        Err(pelt_core::Error::Limit(e @ LimitError::Memory { .. })) => {
            let m = e.to_string();
            assert!(m.contains("camera.resolution") && m.contains("GiB"), "{m}");
        }
        other => panic!("expected a memory limit, got {:?}", other.err()),
    }
}

/// Round hair covers more than the flat ribbon, by its silhouette's
/// widening off the axis and its round tips; everything else is the same.
#[test]
fn round_hair_covers_more_than_ribbons() {
    let scene = |profile: &str| {
        format!(
            "[camera]\nposition = [0.0, 0.0, 3.0]\nlook_at = [0.0, 0.0, 0.0]\nfov = 70.0\nresolution = [80, 80]\n\n[ambient]\nintensity = 1.0\n{}profile = \"{profile}\"\n",
            ball(0.0)
        )
    };
    let sum = |r: &pelt_core::Render| r.measurements.dalpha.mean() * r.measurements.dalpha.count as f64;
    let ribbon = render(&world(&scene("ribbon")), &RenderOptions::default());
    let round = render(&world(&scene("round")), &RenderOptions::default());
    let (a, b) = (sum(&ribbon), sum(&round));
    // A 70° view of a ball at the centre: a few tenths of a percent.
    assert!(b > a * 1.001 && b < a * 1.05, "ribbon {a}, round {b}");
    assert_eq!(ribbon.layers.surface, round.layers.surface);
}

#[test]
fn renders_of_disjoint_tile_sets_paste_into_the_whole_render_bit_for_bit() {
    // 80×80 in 16-pixel tiles: 25 tiles, dealt to three renders. The
    // fragment model keeps its extra layer, which must paste too.
    let w = world(&format!("{CAMERA}{}\n[render]\ntile_size = 16\n", ball(0.0)));
    let grid = w.tile_grid();
    assert_eq!(grid.len(), 25);
    let opts = |tiles| RenderOptions {
        renormalization_factor: Some(6.0),
        model: Some(pelt_core::renormalize::Model::Fragment),
        tiles,
        ..Default::default()
    };
    let whole = render(&w, &opts(None)).layers;
    let groups: Vec<Vec<usize>> = (0..3).map(|g| (g..grid.len()).step_by(3).collect()).collect();
    let parts: Vec<_> = groups.iter().map(|g| render(&w, &opts(Some(g))).layers).collect();
    // A part alone lacks the others' hair.
    assert!(parts[0].hair != whole.hair);
    let mut merged = parts[0].clone();
    for (g, part) in groups.iter().zip(&parts).skip(1) {
        for &t in g {
            merged.paste(part, grid.rect(t)).unwrap();
        }
    }
    let bits = |v: &[[f32; 4]]| v.iter().flatten().map(|x| x.to_bits()).collect::<Vec<_>>();
    let bits1 = |v: &[f32]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
    assert_eq!(bits(&merged.beauty), bits(&whole.beauty));
    assert_eq!(bits(&merged.hair), bits(&whole.hair));
    assert_eq!(bits(&merged.surface), bits(&whole.surface));
    assert_eq!(bits1(&merged.hair_n), bits1(&whole.hair_n));
    assert_eq!(bits1(&merged.hair_dalpha), bits1(&whole.hair_dalpha));
    assert_eq!(bits1(&merged.z), bits1(&whole.z));
    let frag = |l: &pelt_core::Layers| bits(&l.fragment.as_ref().unwrap().rgba);
    assert_eq!(frag(&merged), frag(&whole));
    // Pasting refuses another frame size or factor.
    let other = render(&w, &RenderOptions::default()).layers;
    assert!(merged.clone().paste(&other, grid.rect(0)).is_err());
}

#[test]
fn pooled_renormalization_matches_brute_force_and_leaves_no_halo() {
    // A sparse ball (about one hair a pixel in its fur): many fur pixels
    // are empty in the sparse render but not in the dense one.
    let scene = format!("{CAMERA}{}", ball(0.0)).replace("count = 2000", "count = 400");
    let w = world(&scene);
    let rf = 15.0;
    let sparse = render(&w, &RenderOptions::default()).layers;
    let pooled = render(
        &w,
        &RenderOptions {
            renormalization_factor: Some(rf),
            model: Some(pelt_core::renormalize::Model::Pooled),
            ..Default::default()
        },
    )
    .layers;
    let dense = render(
        &w,
        &RenderOptions {
            density: rf,
            ..Default::default()
        },
    )
    .layers;
    let hair = pooled.renormalized_hair();
    let (width, height) = (sparse.width as i32, sparse.height as i32);
    // Empty sparse pixels inside the fur are filled.
    let filled = (0..hair.len())
        .filter(|&i| sparse.hair_n[i] == 0.0 && hair[i][3] > 0.0)
        .count();
    assert!(filled > 100, "{filled} empty pixels filled");
    // No pixel farther than 2 px (the kernel's reach) from a sparse hair gets any.
    for y in 0..height {
        for x in 0..width {
            let near = (-2..=2).any(|dy: i32| {
                (-2..=2).any(|dx: i32| {
                    let (xx, yy) = (x + dx, y + dy);
                    xx >= 0 && yy >= 0 && xx < width && yy < height && sparse.hair_n[(yy * width + xx) as usize] > 0.0
                })
            });
            if !near {
                assert_eq!(hair[(y * width + x) as usize], [0.0; 4], "halo at ({x}, {y})");
            }
        }
    }
    // Against the brute force of 15× the hairs: mean hair alpha within 2 %,
    // where the paper's estimator, blind to empty pixels, falls far short.
    let mean = |v: &[[f32; 4]]| v.iter().map(|p| p[3] as f64).sum::<f64>() / v.len() as f64;
    let (got, want) = (mean(&hair), mean(&dense.hair));
    assert!((got / want - 1.0).abs() < 0.02, "pooled {got}, brute force {want}");
    let mut paper = sparse.clone();
    paper.compose(rf, pelt_core::renormalize::Model::Paper).unwrap();
    let p = mean(&paper.renormalized_hair());
    eprintln!("mean hair alpha: pooled {got:.5}, paper {p:.5}, brute force {want:.5}; {filled} empty pixels filled");
    assert!(p / want < 0.95, "paper {p}, brute force {want}");
}

#[test]
fn hair_shading_uses_the_fibre_and_leaves_coverage_alone() {
    // The same ball with Kajiya-Kay and with the physically based fibre:
    // coverage (alpha, n, δα) is the same, colour is not; melanin presets
    // order as their concentrations (black darker than blond).
    let base = format!("{CAMERA}{}", ball(0.0)).replace("[ambient]\nintensity = 1.0", "[ambient]\nintensity = 0.0")
        + "\n[[distant_light]]\ndirection = [0.3, -0.4, -1.0]\nintensity = 3.0\n";
    let with = |extra: &str| {
        let text = base.replace("[[groom]]\n", &format!("[[groom]]\n{extra}\n"));
        render(&world(&text), &RenderOptions::default()).layers
    };
    let kk = with("");
    let blond = with("shading = \"hair\"\nfiber = { melanin = \"blond\" }");
    let black = with("shading = \"hair\"\nfiber = { melanin = \"black\", roughness = [0.3, 0.3], cuticle_tilt = 2.0 }");
    assert_eq!(kk.hair_n, blond.hair_n);
    assert_eq!(kk.hair_dalpha, blond.hair_dalpha);
    assert!(kk.hair.iter().zip(&blond.hair).all(|(a, b)| a[3] == b[3]));
    assert_ne!(kk.hair, blond.hair);
    let luminance = |l: &pelt_core::Layers| l.hair.iter().map(|p| (p[0] + p[1] + p[2]) as f64).sum::<f64>();
    assert!(
        luminance(&black) < 0.5 * luminance(&blond),
        "{} {}",
        luminance(&black),
        luminance(&blond)
    );
    assert!(blond.hair.iter().all(|p| p.iter().all(|c| c.is_finite() && *c >= 0.0)));
    // A bad preset is a located error.
    let bad = base.replace(
        "[[groom]]\n",
        "[[groom]]\nshading = \"hair\"\nfiber = { melanin = \"green\" }\n",
    );
    let msg = SceneFile::parse(Path::new("test.toml"), bad)
        .map(|_| ())
        .unwrap_err()
        .to_string();
    assert!(
        msg.contains("groom[0].fiber.melanin: unknown melanin preset 'green': expected black, brown, blond or red"),
        "{msg}"
    );
}

#[test]
fn a_slab_of_hair_casts_the_transmittance_of_its_fragments() {
    // 400 straight hairs lying in a thin slab, lit from above. Seen from
    // the light, a texel behind them all passes Π(1 − δα) of their
    // fragments: exactly 1 − α of a render through the light's own view
    // with the paper's (unordered) compositing.
    let dir = std::env::temp_dir().join(format!("pelt-slab-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let mut obj = String::new();
    let mut state = 12345u64;
    let mut next = || {
        state = state
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        (state >> 11) as f64 / (1u64 << 53) as f64
    };
    for i in 0..400 {
        let (x, y, a) = (2.0 * next() - 1.0, 2.0 * next() - 1.0, std::f64::consts::TAU * next());
        let z = 0.1 * next();
        obj += &format!(
            "v {x} {y} {z}\nv {} {} {z}\nl {} {}\n",
            x + 0.4 * a.cos(),
            y + 0.4 * a.sin(),
            2 * i + 1,
            2 * i + 2
        );
    }
    std::fs::write(dir.join("slab.obj"), obj).unwrap();
    let text = format!(
        "[camera]\nposition = [0.0, 0.0, 5.0]\nlook_at = [0.0, 0.0, 0.0]\nfov = 40.0\nresolution = [16, 16]\n\n\
         [[distant_light]]\ndirection = [0.0, 0.0, -1.0]\nshadows = true\nshadow_map = {{ resolution = 48, layers = 8 }}\n\n\
         [[strands]]\nfile = \"{}\"\nwidth = 0.01\n",
        dir.join("slab.obj").display()
    );
    let w = world(&text);
    let spec = w.shadow_specs[0].expect("the light casts shadows");
    let counts = pelt_core::render::hair_counts(&w, 1.0);
    let index = pelt_core::render::binning::HairIndex::new(&counts);
    use pelt_core::shadow::LightView;
    // The slab rendered through a map's own view, unordered as the map
    // sums its fragments, renormalized by `rf` with the pooled model.
    let through = |map: &pelt_core::shadow::DeepOpacityMap, rf: f64| {
        let mut seen = w.clone();
        seen.camera = map.camera().clone();
        render(
            &seen,
            &RenderOptions {
                hiding: Some(pelt_core::hide::Hiding::Unordered),
                renormalization_factor: Some(rf),
                model: Some(pelt_core::renormalize::Model::Pooled),
                ..Default::default()
            },
        )
    };
    // A distant light's orthographic map, and a point light's frustum; and a
    // deep shadow map of each, keeping 3 fragments a texel apart and the
    // rest merged into the third, which keeps the whole.
    let deep = pelt_core::shadow::ShadowSpec {
        resolution: 48,
        depth: pelt_core::shadow::ShadowDepth::Fragments { kept: 3 },
    };
    for (view, spec) in [
        (LightView::Distant(glam::DVec3::NEG_Z), spec),
        (LightView::Point(glam::DVec3::new(0.3, -0.2, 12.0)), spec),
        (LightView::Distant(glam::DVec3::NEG_Z), deep),
        (LightView::Point(glam::DVec3::new(0.3, -0.2, 12.0)), deep),
    ] {
        let map = pelt_core::shadow::build(&w, view, &spec, &index, &StrandCache::none(), 1.0, None).unwrap();
        assert_eq!(map.keeps_fragments(), spec == deep);
        let r = through(&map, 1.0);
        let res = map.camera().width as usize;
        let (mut worst, mut shaded) = (0.0f64, 0);
        for y in 0..res {
            for x in 0..res {
                let want = 1.0 - r.layers.hair[y * res + x][3] as f64;
                let got = map.texel_transmittance(x, y, 1e9);
                worst = worst.max((got - want).abs());
                shaded += usize::from(want < 0.99);
            }
        }
        eprintln!(
            "slab, {view:?}, {:?}: {shaded} texels under hair, largest |T − Π(1 − δα)| = {worst:.1e}",
            spec.depth
        );
        assert!(shaded > 100, "{shaded} texels under hair");
        assert!(worst < 1e-3, "transmittance off by {worst}");
    }
    // Cancelled, a map is given up; the flag unset, it is the same map.
    let distant = LightView::Distant(glam::DVec3::NEG_Z);
    let (set, unset) = (
        std::sync::atomic::AtomicBool::new(true),
        std::sync::atomic::AtomicBool::new(false),
    );
    let map = |cancel| pelt_core::shadow::build(&w, distant, &spec, &index, &StrandCache::none(), 1.0, cancel);
    assert!(map(Some(&set)).is_none());
    let (kept, plain) = (map(Some(&unset)).unwrap(), map(None).unwrap());
    for y in 0..kept.camera().width as usize {
        assert_eq!(
            kept.texel_transmittance(y, y, 1e9),
            plain.texel_transmittance(y, y, 1e9)
        );
    }
    // A point light inside the scene's bounds gets no map.
    assert!(pelt_core::shadow::build(
        &w,
        LightView::Point(glam::DVec3::new(0.0, 0.0, 0.05)),
        &spec,
        &index,
        &StrandCache::none(),
        1.0,
        None
    )
    .is_none());
    let from_above = |factor: f64| {
        let strands = StrandCache::none();
        pelt_core::shadow::build(
            &w,
            LightView::Distant(glam::DVec3::NEG_Z),
            &spec,
            &index,
            &strands,
            factor,
            None,
        )
        .unwrap()
    };
    let map = from_above(1.0);
    // Renormalized shadows: each fragment stands in with coverage RF·δα,
    // as the `pooled` model's render-time layer does in the image, so a
    // texel passes Π(1 − RF·δα): 1 − α of that layer through the light's
    // view. It is darker than RF copies of each fragment, T^RF (Jensen).
    let map15 = from_above(15.0);
    let r = through(&map15, 15.0);
    let layer = r.layers.fragment.as_ref().expect("the pooled model's layer");
    assert_eq!(layer.stand_in, pelt_core::hide::StandIn::Expected);
    let res = map15.camera().width as usize;
    let (mut worst, mut darker) = (0.0f64, 0);
    for y in 0..res {
        for x in 0..res {
            let want = 1.0 - layer.rgba[y * res + x][3] as f64;
            let (t1, t15) = (map.texel_transmittance(x, y, 1e9), map15.texel_transmittance(x, y, 1e9));
            worst = worst.max((t15 - want).abs());
            assert!(t15 <= t1.powf(15.0) + 1e-6, "{t1} {t15}");
            darker += usize::from(t15 < t1.powf(15.0) - 1e-3);
        }
    }
    assert!(worst < 1e-3, "renormalized transmittance off by {worst}");
    assert!(darker > 20, "{darker} texels darker than T^RF");
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn a_cancelled_render_stops_before_its_shadow_maps_are_used() {
    // Cancelled from the start, a render with a light's map stops with
    // `Interrupted` (the Python API's Ctrl-C): the strands and the map
    // are cut short, and nothing is rasterized with them.
    let text = format!(
        "{CAMERA}{}\n[[distant_light]]\ndirection = [0.0, -0.3, -1.0]\nshadows = true\n",
        ball(0.0)
    );
    let w = world(&text);
    let cancel = std::sync::atomic::AtomicBool::new(true);
    let options = RenderOptions {
        cancel: Some(&cancel),
        ..RenderOptions::default()
    };
    assert!(matches!(
        pelt_core::render(&w, &options),
        Err(pelt_core::Error::Interrupted)
    ));
    cancel.store(false, std::sync::atomic::Ordering::Relaxed);
    let done = render(&w, &options);
    assert!(done.layers.hair.iter().any(|p| p[3] > 0.0));
}

#[test]
fn a_shadow_map_over_its_memory_cap_is_refused_by_key() {
    let text = format!(
        "{CAMERA}\n[[distant_light]]\ndirection = [0.0, 0.0, -1.0]\nshadows = true\nshadow_map = {{ resolution = 8192, layers = 256 }}\n"
    );
    let e = World::build(&SceneFile::parse(Path::new("test.toml"), text).unwrap_or_else(|e| panic!("{e}")))
        .map(|_| ())
        .unwrap_err();
    assert_eq!(e.key, "distant_light[0].shadow_map.resolution", "{e}");
    assert!(e.to_string().contains("65536 MiB"), "{e}");
}

/// Two straight hairs from `obj` (an OBJ of `l` lines) of width `width`,
/// under a light shining down −z with `shadow_map`: the light's map, built
/// as a render builds it.
fn two_hairs_under_a_light(tag: &str, obj: &str, shadow_map: &str, width: f64) -> pelt_core::shadow::DeepOpacityMap {
    let dir = std::env::temp_dir().join(format!("pelt-{tag}-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    std::fs::write(dir.join("two.obj"), obj).unwrap();
    let text = format!(
        "[camera]\nposition = [0.0, 0.0, 5.0]\nlook_at = [0.0, 0.0, 0.0]\nfov = 40.0\nresolution = [16, 16]\n\n\
         [[distant_light]]\ndirection = [0.0, 0.0, -1.0]\nshadow_map = {{ {shadow_map} }}\n\n\
         [[strands]]\nfile = \"{}\"\nwidth = {width}\n",
        dir.join("two.obj").display()
    );
    let w = world(&text);
    let _ = std::fs::remove_dir_all(&dir);
    let spec = w.shadow_specs[0].expect("shadows are on by default");
    let counts = pelt_core::render::hair_counts(&w, 1.0);
    let index = pelt_core::render::binning::HairIndex::new(&counts);
    pelt_core::shadow::build(
        &w,
        pelt_core::shadow::LightView::Distant(glam::DVec3::NEG_Z),
        &spec,
        &index,
        &StrandCache::none(),
        1.0,
        None,
    )
    .unwrap()
}

#[test]
fn a_hair_is_shadowed_by_the_hair_above_it_and_not_by_itself() {
    // Hair A lies 0.105 nearer a light shining down −z than hair B, right
    // above it. B reads the map half a layer (0.005) nearer the light than
    // where it is: it gets A's shadow and none of its own coverage, which
    // shares its texels and lies mid-layer; read at its own depth it would
    // be darkened by half of it. A, first along the light, is unshadowed.
    let map = two_hairs_under_a_light(
        "self",
        "v -0.5 0.0 0.1\nv 0.5 0.0 0.1\nv -0.5 0.0 -0.005\nv 0.5 0.0 -0.005\nl 1 2\nl 3 4\n",
        "resolution = 64, layers = 64, spacing = 0.01",
        0.02,
    );
    for x in [-0.3, 0.0, 0.21] {
        let (a, b) = (glam::DVec3::new(x, 0.0, 0.1), glam::DVec3::new(x, 0.0, -0.005));
        assert_eq!(map.fibre_transmittance(a), 1.0, "A at x = {x}");
        let between = map.transmittance(b + glam::DVec3::new(0.0, 0.0, 0.05));
        let on_b = map.fibre_transmittance(b);
        assert!(between < 0.9, "A shadows the space below it: {between}");
        assert!((on_b - between).abs() < 1e-6, "B at x = {x}: {on_b} vs {between}");
        assert!(
            map.transmittance(b) < between - 0.05,
            "unbiased: {}",
            map.transmittance(b)
        );
        // Seen by a camera whose ray makes cot φ with the light's, B reads
        // the map 0.7·w·cot φ nearer the light (w its pixel's width, here
        // 0.01) when that is more than the half layer: the clear space the
        // camera already sees it through.
        let seen = |cot: f64| {
            let c = cot / (1.0 + cot * cot).sqrt();
            let to_eye = glam::DVec3::new((1.0 - c * c).sqrt(), 0.0, c);
            let seen = pelt_core::shade::Seen {
                to_eye,
                pixel: 0.01,
                object: None,
                span: None,
            };
            map.seen_transmittance(b, glam::DVec3::Z, seen)
        };
        assert_eq!(seen(0.5), on_b, "60° off the light: the half layer, B at x = {x}");
        let halfway = seen(0.05 / (0.7 * 0.01));
        assert!(
            (halfway - between).abs() < 1e-9,
            "read 0.05 nearer: {halfway} vs {between}"
        );
        assert_eq!(
            seen(30.0),
            1.0,
            "within 2° of the light, A is what the camera sees B past"
        );
        assert_eq!(
            seen(-1.0),
            on_b,
            "a light behind the camera's view of B: the half layer"
        );
        // What lies beyond each along the light, where backscatter comes
        // from: B's coverage behind A (the map's own, 1 − T across the
        // two), nothing behind B.
        assert!(
            (map.behind(a, None) - (1.0 - between)).abs() < 1e-6,
            "behind A at x = {x}: {}",
            map.behind(a, None)
        );
        assert_eq!(map.behind(b, None), 0.0, "behind B at x = {x}");
        let seen = pelt_core::shade::Seen::from(glam::DVec3::Z);
        assert_eq!(
            map.seen_forward(b, glam::DVec3::Z, seen, glam::DVec3::ONE),
            None,
            "layers: e^(−τ·loss) serves"
        );
    }
}

/// The two hairs of the test above in a deep shadow map: B is shadowed by
/// A's fragments and never by its own, which the map leaves out by name at
/// any depth; and a point reads the mean of the map over the piece of hair
/// it stands for.
#[test]
fn a_deep_shadow_map_leaves_out_the_hairs_own_fragments_and_averages_its_span() {
    // A covers x < 0 only; B runs the width below it.
    let map = two_hairs_under_a_light(
        "deep",
        "v -0.5 0.0 0.1\nv 0.0 0.0 0.1\nv -0.5 0.0 -0.005\nv 0.5 0.0 -0.005\nl 1 2\nl 3 4\n",
        "kind = \"deep\", resolution = 256",
        0.002,
    );
    assert!(map.keeps_fragments());
    assert_eq!(
        (map.resolution(), map.layers()),
        (256, 16),
        "the deep map's default 16 fragments"
    );
    let seen = |object: Option<u32>, span: Option<[glam::DVec3; 2]>| pelt_core::shade::Seen {
        to_eye: glam::DVec3::new(1.0, 0.0, 0.0),
        pixel: 0.0,
        object,
        span,
    };
    let at = |x: f64, z: f64| glam::DVec3::new(x, 0.0, z);
    // Under A, well inside its shadow: A's coverage of a texel, e^(−τ).
    let under = map.transmittance(at(-0.3, 0.05));
    assert!(under < 0.95, "A shadows the space below it: {under}");
    for x in [-0.3, -0.21] {
        let b = at(x, -0.005);
        assert_eq!(
            map.seen_transmittance(at(x, 0.1), glam::DVec3::Z, seen(Some(0), None)),
            1.0
        );
        let on_b = map.seen_transmittance(b, glam::DVec3::Z, seen(Some(1), None));
        assert!((on_b - under).abs() < 1e-6, "B at x = {x}: {on_b} vs {under}");
        // Dual scattering's forward light: through A passing on a share
        // 1 − loss of what it meets, 1 − loss·δα (linear in δα, so the
        // bilinear mean of A's texels is 1 − loss·(1 − T)); all of it
        // lost, the transmittance itself; none, everything.
        let forward = |loss: f64| {
            let (t, through) = map
                .seen_forward(b, glam::DVec3::Z, seen(Some(1), None), glam::DVec3::splat(loss))
                .expect("a deep map knows its fragments");
            assert_eq!(t, on_b, "the same transmittance, to the bit");
            through
        };
        assert!((forward(1.0) - glam::DVec3::splat(under)).abs().max_element() < 1e-6);
        assert!(
            (forward(0.5) - glam::DVec3::splat(1.0 - 0.5 * (1.0 - under)))
                .abs()
                .max_element()
                < 1e-6
        );
        assert_eq!(forward(0.0), glam::DVec3::ONE);
        // Below B, a point that is B's own (a hair bending back under
        // itself) is shadowed by A only; any other point by both.
        let deeper = at(x, -0.05);
        let own = map.seen_transmittance(deeper, glam::DVec3::Z, seen(Some(1), None));
        assert!((own - under).abs() < 1e-6, "B's own below it at x = {x}: {own}");
        assert!(
            map.transmittance(deeper) < 0.95 * under,
            "both: {}",
            map.transmittance(deeper)
        );
    }
    // Beyond A's end B is lit; a point at A's end standing for B from
    // x = −0.2 to 0.2 reads their mean, half in A's shadow.
    let lit = map.seen_transmittance(at(0.3, -0.005), glam::DVec3::Z, seen(Some(1), None));
    assert_eq!(lit, 1.0);
    let span = [at(-0.2, -0.005), at(0.2, -0.005)];
    let mean = map.seen_transmittance(at(0.0, -0.005), glam::DVec3::Z, seen(Some(1), Some(span)));
    let want = 0.5 * (under + 1.0);
    assert!((mean - want).abs() < 0.02, "the span's mean {mean}, want {want}");
    // Backscatter comes from what lies beyond: B behind A, nothing behind B.
    assert!((map.behind(at(-0.3, 0.1), Some(0)) - (1.0 - map.transmittance(at(-0.3, -0.05)) / under)).abs() < 1e-6);
    assert_eq!(map.behind(at(-0.3, -0.005), Some(1)), 0.0);
}

#[test]
fn the_forward_light_through_a_stack_of_hairs_is_the_product_of_what_each_passes_on() {
    // Three hairs stacked along a light shining down −z, each wide enough
    // (0.05, a dozen texels) to cover the texels under its middle, δα = 1
    // there, over a fourth: each passes on the share 1 − loss of the light
    // it meets, so dual scattering's forward light at the fourth is
    // (1 − loss)³, while the transmittance is 0.
    let map = two_hairs_under_a_light(
        "stack",
        "v -0.5 0.0 0.1\nv 0.0 0.0 0.1\nv -0.5 0.0 0.07\nv 0.0 0.0 0.07\nv -0.5 0.0 0.04\nv 0.0 0.0 0.04\n\
         v -0.5 0.0 -0.005\nv 0.5 0.0 -0.005\nl 1 2\nl 3 4\nl 5 6\nl 7 8\n",
        "kind = \"deep\", resolution = 256",
        0.05,
    );
    let seen = pelt_core::shade::Seen {
        to_eye: glam::DVec3::X,
        pixel: 0.0,
        object: Some(3),
        span: None,
    };
    for x in [-0.3, -0.25] {
        let below = glam::DVec3::new(x, 0.0, -0.005);
        for loss in [0.0, 0.25, 0.5, 0.9, 1.0] {
            let (t, through) = map
                .seen_forward(below, glam::DVec3::Z, seen, glam::DVec3::splat(loss))
                .expect("a deep map knows its fragments");
            assert!(t < 1e-6, "under three hairs that cover it: {t}");
            let want = (1.0 - loss).powi(3);
            assert!(
                (through - glam::DVec3::splat(want)).abs().max_element() < 1e-6,
                "x = {x}, loss {loss}: {through} vs {want}"
            );
        }
    }
}

#[test]
fn a_deep_shadow_map_takes_its_own_keys_only() {
    for (keys, field) in [
        ("kind = \"deep\", layers = 8", "layers"),
        ("kind = \"deep\", spacing = 0.1", "spacing"),
        ("fragments = 8", "fragments"),
        ("kind = \"deep\", resolution = 8192", "resolution"),
    ] {
        let text = format!("{CAMERA}\n[[distant_light]]\ndirection = [0.0, 0.0, -1.0]\nshadow_map = {{ {keys} }}\n");
        let e = World::build(&SceneFile::parse(Path::new("test.toml"), text).unwrap_or_else(|e| panic!("{e}")))
            .map(|_| ())
            .unwrap_err();
        assert_eq!(e.key, format!("distant_light[0].shadow_map.{field}"), "{keys}: {e}");
    }
}

/// The strand cache holds exactly the grown strands, as many whole hairs
/// as its capacity allows from the first on, and nothing at capacity 0.
#[test]
fn the_strand_cache_holds_the_grown_strands_up_to_its_capacity() {
    use pelt_core::render::binning::HairIndex;
    use pelt_core::strand::Contrast;
    use pelt_core::strand::Strand;
    // Two sources: hair numbers run across both.
    let w = world(&format!(
        "{CAMERA}{}{}",
        ball(0.0),
        ball(-1.0)
            .replace("name = \"ball\"", "name = \"second\"")
            .replace("surface = \"ball\"", "surface = \"second\"")
    ));
    let index = HairIndex::new(&pelt_core::render::hair_counts(&w, 3.0));
    let total = index.total();
    let full = StrandCache::build(&w, &index, u64::MAX, u64::MAX, None);
    assert_eq!(full.cached(), total);
    let (mut grown, mut scratch) = (Strand::default(), Strand::default());
    for hair in 0..total {
        let (g, k) = index.locate(hair);
        w.hairs[g].grow(&w.surfaces, k, &mut grown);
        assert!(full.holds(hair));
        let cached = full.strand(&w, (hair, g, k), Contrast::NONE, &mut scratch);
        assert_eq!(cached.points, &grown.points[..]);
        assert_eq!(cached.widths, &grown.widths[..]);
        assert_eq!(cached.colors, &grown.colors[..]);
        assert_eq!(cached.velocity, grown.velocity);
    }
    assert!(!StrandCache::build(&w, &index, u64::MAX, 0, None).holds(0));
    let part = StrandCache::build(&w, &index, u64::MAX, full.bytes() / 3, None);
    assert!(part.bytes() <= full.bytes() / 3, "{} of {}", part.bytes(), full.bytes());
    assert!(part.cached() > 0 && part.cached() < total);
    assert!(part.holds(part.cached() - 1) && !part.holds(part.cached()));
    // A prefix of the hairs (the camera's: the procedural sources before
    // the first strand file), grown or kept from a fuller cache, at chunk
    // boundaries and between them; its hairs are still the grown ones.
    let second = index.start(1);
    assert_eq!(StrandCache::build(&w, &index, second, u64::MAX, None).cached(), second);
    // Cancelled, it grows nothing more; not cancelled, the flag changes nothing.
    let cancel = |c: bool| std::sync::atomic::AtomicBool::new(c);
    assert_eq!(
        StrandCache::build(&w, &index, u64::MAX, u64::MAX, Some(&cancel(true))).cached(),
        0
    );
    assert_eq!(
        StrandCache::build(&w, &index, u64::MAX, u64::MAX, Some(&cancel(false))).cached(),
        total
    );
    for keep in [0, 1, 4095, 4096, 4097, second, total - 1, total, total + 1] {
        let mut kept = StrandCache::build(&w, &index, u64::MAX, u64::MAX, None);
        kept.keep_first(keep);
        assert_eq!(kept.cached(), keep.min(total), "keep {keep}");
        assert!(
            keep >= total || kept.bytes() < full.bytes(),
            "keep {keep}: the rest freed"
        );
        for hair in [keep.saturating_sub(1), keep].map(|h| h.min(total - 1)) {
            let (g, k) = index.locate(hair);
            w.hairs[g].grow(&w.surfaces, k, &mut grown);
            assert_eq!(kept.holds(hair), hair < keep);
            let lent = kept.strand(&w, (hair, g, k), Contrast::NONE, &mut scratch);
            assert_eq!(lent.points, &grown.points[..], "keep {keep}, hair {hair}");
            assert_eq!(lent.colors, &grown.colors[..]);
        }
    }
}

#[test]
fn renormalizing_narrows_each_hairs_brightness_variation_by_the_root_of_rf() {
    use pelt_core::render::binning::HairIndex;
    use pelt_core::strand::Strand;
    let varied = ball(0.0).replace(
        "root_color = [1.0, 1.0, 1.0]",
        "root_color = [0.8, 0.6, 0.4]\ncolor_variation = 0.9",
    );
    let w = world(&format!("{CAMERA}{varied}"));
    let index = HairIndex::new(&pelt_core::render::hair_counts(&w, 1.0));
    // The cache lends each hair with its brightness b made 1 + k(b − 1),
    // cached or grown on demand; k = 1 changes no bit.
    use pelt_core::strand::Contrast;
    let k = 15f64.sqrt().recip();
    let (cached, grown_now) = (
        StrandCache::build(&w, &index, u64::MAX, u64::MAX, None),
        StrandCache::none(),
    );
    let narrow = Contrast::keep(k);
    let (mut grown, mut s1, mut s2, mut s3) = (
        Strand::default(),
        Strand::default(),
        Strand::default(),
        Strand::default(),
    );
    let mut spread = (0.0f64, 0.0f64);
    for hair in 0..index.total() {
        let (g, i) = index.locate(hair);
        w.hairs[g].grow(&w.surfaces, i, &mut grown);
        let (a, b) = (
            cached.strand(&w, (hair, g, i), narrow, &mut s1),
            grown_now.strand(&w, (hair, g, i), narrow, &mut s2),
        );
        assert_eq!(a.points, b.points);
        assert_eq!(a.colors, b.colors);
        assert_eq!(a.widths, &grown.widths[..]);
        let same = StrandCache::none()
            .strand(&w, (hair, g, i), Contrast::keep(1.0), &mut s3)
            .colors
            .to_vec();
        assert_eq!(same, grown.colors);
        let (before, after) = (grown.colors[0].x / 0.8, a.colors[0].x / 0.8);
        assert!((after - 1.0 - k * (before - 1.0)).abs() < 1e-12, "{before} -> {after}");
        spread.0 += (before - 1.0).powi(2);
        spread.1 += (after - 1.0).powi(2);
    }
    // 1 + 0.9u, u uniform in [−1, 1]: a spread of 0.9/√3, then k of it.
    let n = index.total() as f64;
    let (sd0, sd1) = ((spread.0 / n).sqrt(), (spread.1 / n).sqrt());
    assert!((sd0 / (0.9 / 3f64.sqrt()) - 1.0).abs() < 0.05, "{sd0}");
    assert!((sd1 / sd0 - k).abs() < 1e-9, "{sd1} / {sd0}");

    // A render renormalized by RF 15 shades its hairs so, and says so; one
    // without renormalization, or with the setting off, does not.
    let options = |rf: f64| RenderOptions {
        renormalization_factor: Some(rf),
        ..Default::default()
    };
    let (plain, renormalized) = (render(&w, &options(1.0)), render(&w, &options(15.0)));
    assert_eq!(plain.measurements.variation_contrast, 1.0);
    assert!((renormalized.measurements.variation_contrast - k).abs() < 1e-15);
    assert_eq!(plain.layers.hair_n, renormalized.layers.hair_n);
    assert_eq!(plain.layers.hair_dalpha, renormalized.layers.hair_dalpha);
    assert_ne!(plain.layers.hair, renormalized.layers.hair);
    let off = world(&format!(
        "{CAMERA}{varied}\n[render]\nrenormalization_contrast = false\n"
    ));
    let off = render(&off, &options(15.0));
    assert_eq!(off.measurements.variation_contrast, 1.0);
    assert_eq!(off.layers.hair, plain.layers.hair);
}

#[test]
fn a_compensated_render_does_not_depend_on_the_tile_size() {
    // Geometric compensation widens the ball's 0.04 px hairs (to 1 px
    // under `opacity`, by the area scale under `widen`) after they are
    // binned: a hair that reaches a tile only widened must still be drawn
    // there, or the tiles' seams lose hair. One 1024² tile has no seams.
    use pelt_core::compensation::Compensation;
    let differ = |a: &[f32], b: &[f32]| a.iter().zip(b).filter(|(x, y)| x.to_bits() != y.to_bits()).count();
    for method in [Compensation::Opacity, Compensation::Widen] {
        let opts = RenderOptions {
            renormalization_factor: Some(6.0),
            compensation: Some(method),
            ..Default::default()
        };
        let at = |tile: u32| {
            let w = world(&format!("{CAMERA}{}\n[render]\ntile_size = {tile}\n", ball(0.0)));
            render(&w, &opts).layers
        };
        let (tiled, whole) = (at(16), at(1024));
        assert!(whole.hair_n.iter().sum::<f32>() > 10_000.0);
        let n = differ(&tiled.hair_n, &whole.hair_n);
        let dalpha = differ(&tiled.hair_dalpha, &whole.hair_dalpha);
        let hair = differ(tiled.hair.as_flattened(), whole.hair.as_flattened());
        assert_eq!(
            (n, dalpha, hair),
            (0, 0, 0),
            "{method:?}: pixels that differ in n, δα, hair"
        );
    }
}

#[test]
fn a_cancelled_compensation_plan_measures_nothing_and_an_unset_flag_changes_nothing() {
    // The plan renders a sample of every source's hairs (20,000 each): a
    // cancelled render stops it between chunks, as it stops the shadow
    // maps and the tiles.
    use pelt_core::compensation::{plan, Compensation};
    use pelt_core::render::binning::HairIndex;
    use pelt_core::render::view::View;
    use std::sync::atomic::AtomicBool;
    let w = world(&format!("{CAMERA}{}", ball(0.0)));
    let view = View::new(&w.camera, w.settings.tile_size);
    let index = HairIndex::new(&pelt_core::render::hair_counts(&w, 1.0));
    let opaque = pelt_core::zbuffer::rasterize(&w.surfaces, &w.camera, &w.lighting, w.settings.samples, 64);
    let at = |cancel: Option<&AtomicBool>| plan(&w, view, &index, &opaque.zbuffer, (Compensation::Widen, 6.0), cancel);
    let (set, unset) = (AtomicBool::new(true), AtomicBool::new(false));
    let ((_, plain), (_, kept), (_, stopped)) = (at(None), at(Some(&unset)), at(Some(&set)));
    assert!(plain.coverage_per_hair[0] > 0.0, "{:?}", plain.coverage_per_hair);
    assert_eq!(kept.coverage_per_hair, plain.coverage_per_hair);
    assert_eq!(kept.area_scale, plain.area_scale);
    assert_eq!(stopped.coverage_per_hair, vec![0.0; w.hairs.len()]);
}

#[test]
fn a_render_lit_through_a_deep_shadow_map_does_not_depend_on_the_tile_size() {
    // A deep shadow map averages a shaded point's shadow over the piece of
    // hair it stands for, halfway to its neighbours, points between
    // included. Placed once for the whole raster, a vertex at a tile's
    // seam has the same neighbours in every tile that draws it; placed
    // per tile, a segment the tile did not draw had no points between, so
    // the vertex's piece and radiance changed with the tiles.
    let light = r#"
[[distant_light]]
direction = [0.3, -0.4, -1.0]
intensity = 2.0
shadows = true
shadow_map = { kind = "deep", resolution = 256 }
"#;
    let differ = |a: &[f32], b: &[f32]| a.iter().zip(b).filter(|(x, y)| x.to_bits() != y.to_bits()).count();
    // Segments of some 6 px, so that points lie between their ends.
    let fur = ball(0.0).replace("length = 0.4", "length = 0.6\nsegments = 2");
    let scene = |tile: u32| world(&format!("{CAMERA}{fur}{light}\n[render]\ntile_size = {tile}\n"));
    // With the memory the render is planned to take and no more, no seam
    // is kept: each tile shades what it draws.
    let w = scene(16);
    let hairs = pelt_core::render::hair_counts(&w, 1.0).iter().sum();
    let plan = pelt_core::limits::check(80, 80, w.settings.samples, hairs, 1.0, false, u64::MAX).unwrap();
    let at = |tile: u32, cached: bool| {
        let opts = RenderOptions {
            max_memory: (!cached).then_some(plan.total()),
            ..Default::default()
        };
        render(&scene(tile), &opts).layers
    };
    let whole = at(1024, true);
    assert!(whole.hair_n.iter().sum::<f32>() > 10_000.0);
    for (tile, cached) in [(16, true), (16, false), (1024, false)] {
        let tiled = at(tile, cached);
        assert_eq!(
            (
                differ(tiled.hair.as_flattened(), whole.hair.as_flattened()),
                differ(&tiled.hair_n, &whole.hair_n)
            ),
            (0, 0),
            "tiles of {tile}, cached {cached}: pixels that differ in hair, n"
        );
    }
}
