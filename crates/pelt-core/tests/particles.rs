//! Particles through the whole pipeline: coverage conserved, composited
//! with hair in depth order, the same bits at any thread count.

use std::f64::consts::PI;
use std::path::Path;

use pelt_core::hide::Hiding;
use pelt_core::{Render, RenderOptions, SceneFile, World};

fn world(text: &str, dir: &Path) -> World {
    World::build(&SceneFile::parse(&dir.join("test.toml"), text.to_string()).unwrap()).unwrap()
}

fn render(w: &World) -> Render {
    pelt_core::render(w, &RenderOptions::default()).unwrap()
}

/// Orthographic, 20 pixels a world unit: world (x, y) lands on raster
/// (40 + 20x, 40 − 20y).
fn camera(shutter: &str) -> String {
    format!(
        r#"
[camera]
projection = "orthographic"
position = [0.0, 0.0, 10.0]
look_at = [0.0, 0.0, 0.0]
width = 4.0
resolution = [80, 80]
{shutter}

[ambient]
intensity = 1.0
"#
    )
}

/// One particle at `at`, radius `r`, as a box emitter of zero size.
fn particle(at: [f64; 3], r: f64, extra: &str) -> String {
    format!(
        "\n[[particles]]\nemitter = \"box\"\nmin = {at:?}\nmax = {at:?}\ncount = 1\nradius = {r}\ncolor = [0.0, 0.0, 1.0]\n{extra}\n"
    )
}

/// One `[[particles]]` table, `emitter` its keys, under a half-frame
/// shutter.
fn moving(emitter: &str) -> World {
    let scene = format!("{}\n[[particles]]\n{emitter}", camera("shutter = [0.0, 0.5]"));
    world(&scene, &std::env::temp_dir())
}

fn alpha_sum(r: &Render) -> f64 {
    r.layers.hair.iter().map(|p| p[3] as f64).sum()
}

#[test]
fn a_lone_particle_covers_its_disc_still_or_moving() {
    let dir = std::env::temp_dir();
    // r = 0.053 world = 1.06 px, off the pixel grid.
    let still = render(&world(
        &format!("{}{}", camera(""), particle([0.013, 0.027, 0.0], 0.053, "")),
        &dir,
    ));
    let area = PI * 1.06f64.powi(2);
    assert!((alpha_sum(&still) - area).abs() < 1e-5 * area, "{}", alpha_sum(&still));
    assert_eq!(still.measurements.particles, 1);
    assert_eq!(still.measurements.dalpha.count, 0, "no hair fragments");
    assert_eq!(
        still.measurements.particle_dalpha.count,
        still.layers.hair_n.iter().filter(|&&n| n > 0.0).count() as u64
    );
    // Moving 20.6 px right and 6 px up while the shutter is open: a streak
    // with the same total coverage, one fragment per pixel it crosses.
    let moving = render(&world(
        &format!(
            "{}{}",
            camera("shutter = [0.0, 1.0]"),
            particle([-0.5, 0.0, 0.0], 0.053, "velocity = [1.03, 0.3, 0.0]")
        ),
        &dir,
    ));
    assert!(
        (alpha_sum(&moving) - area).abs() < 1e-5 * area,
        "{}",
        alpha_sum(&moving)
    );
    assert!(moving.layers.hair_n.iter().all(|&n| n == 0.0 || n == 1.0));
    let touched = moving.layers.hair_n.iter().filter(|&&n| n > 0.0).count();
    // 21.5 px long, 2.1 px wide: about 24 × 3.5 pixels.
    assert!((60..110).contains(&touched), "{touched} pixels");
    // The shutter's middle is where the still particle would be drawn.
    let mid = render(&world(
        &format!(
            "{}{}",
            camera("shutter = [-0.5, 0.5]"),
            particle([0.013, 0.027, 0.0], 0.053, "velocity = [0.0, 0.0, 0.0]")
        ),
        &dir,
    ));
    assert_eq!(mid.layers.hair, still.layers.hair);
}

#[test]
fn particles_and_hairs_in_one_pixel_composite_in_depth_order() {
    let dir = std::env::temp_dir().join(format!("pelt-particles-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    // A red hair along row 39 (world y = 0.025), 0.4 px wide, at z = 0.
    std::fs::write(dir.join("line.obj"), "v -1 0.025 0\nv 1 0.025 0\nl 1 2\n").unwrap();
    let hair = "\n[[strands]]\nfile = \"line.obj\"\nwidth = 0.02\nroot_color = [1.0, 0.0, 0.0]\nspecular = 0.0\ndiffuse = 0.0\n";
    // A blue half-opaque particle covering pixel (40, 39) whole, in front or behind.
    let at = |z: f64| particle([0.025, 0.025, z], 0.2, "opacity = 0.5");
    let pixel = |r: &Render| r.layers.hair[39 * 80 + 40];
    let front = render(&world(&format!("{}{hair}{}", camera(""), at(1.0)), &dir));
    let behind = render(&world(&format!("{}{hair}{}", camera(""), at(-1.0)), &dir));
    // The paper's recurrence far to near: hair (δα 0.4) then particle (0.5) ...
    let close = |a: [f32; 4], b: [f64; 4]| a.iter().zip(b).all(|(x, y)| (*x as f64 - y).abs() < 1e-6);
    assert!(
        close(pixel(&front), [0.4 * 0.5, 0.0, 0.5, 0.4 * 0.5 + 0.5]),
        "{:?}",
        pixel(&front)
    );
    // ... or particle then hair.
    assert!(
        close(pixel(&behind), [0.4, 0.0, 0.5 * 0.6, 0.5 * 0.6 + 0.4]),
        "{:?}",
        pixel(&behind)
    );
    assert_eq!(front.layers.hair_n[39 * 80 + 40], 2.0);
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn particles_render_the_same_bits_at_any_thread_count() {
    let w = moving("emitter = \"sphere\"\ncenter = [0.0, 0.0, 0.0]\nextent = 1.5\ncount = 20000\nseed = 5\nradius = 0.01\nradius_distribution = \"lognormal\"\nradius_spread = 0.4\nvelocity = [0.2, -0.5, 0.1]\nvelocity_jitter = 0.2\ncolor_variation = 0.5\n");
    let at = |threads: usize| {
        rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .unwrap()
            .install(|| render(&w))
    };
    let (one, three) = (at(1), at(3));
    assert!(one.measurements.particle_dalpha.count > 20_000);
    assert_eq!(one.layers.hair, three.layers.hair);
    assert_eq!(one.layers.hair_n, three.layers.hair_n);
    assert_eq!(one.layers.hair_dalpha, three.layers.hair_dalpha);
}

#[test]
fn moving_particles_cover_under_exact_hiding_what_they_cover_under_depth() {
    // Streaks placed at random overlap as independent ones do, on average:
    // the exact mode's total coverage must agree with depth's. Each streak's
    // outline is the rectangle its disc sweeps; counted as covering all of
    // it, the exact mode came out 26 % dark (the lanes) or several times
    // too bright (the samples); it covers the share the disc does.
    let w = moving("emitter = \"box\"\nmin = [-1.5, -1.5, -1.0]\nmax = [1.5, 1.5, 1.0]\ncount = 20000\nseed = 8\nradius = 0.02\nvelocity = [1.0, -3.0, 0.0]\nvelocity_jitter = 0.3\n");
    let with = |hiding| {
        let options = RenderOptions {
            hiding: Some(hiding),
            ..RenderOptions::default()
        };
        alpha_sum(&pelt_core::render(&w, &options).unwrap())
    };
    let (depth, exact) = (with(Hiding::Depth), with(Hiding::Exact));
    assert!(depth > 1000.0, "{depth}");
    assert!(
        (exact / depth - 1.0).abs() < 0.02,
        "exact {exact} against depth {depth}"
    );
}

#[test]
fn a_denser_emitter_begins_with_the_sparser_ones_particles() {
    // Particle k depends on (seed, k) alone: 1500 particles begin with the
    // 500 of the same emitter, so --density is a brute force.
    let scene = |count: u32| {
        format!(
            "{}\n[[particles]]\nemitter = \"box\"\nmin = [-1.0, -1.0, -1.0]\nmax = [1.0, 1.0, 1.0]\ncount = {count}\nseed = 4\nradius = 0.01\nradius_distribution = \"uniform\"\nradius_spread = 0.5\nvelocity_jitter = 0.3\n",
            camera("")
        )
    };
    let (a, b) = (
        world(&scene(500), &std::env::temp_dir()),
        world(&scene(1500), &std::env::temp_dir()),
    );
    let (pa, pb) = (&a.particles[0], &b.particles[0]);
    assert_eq!((pa.count(), pb.count()), (500, 1500));
    for k in 0..500 {
        assert_eq!(pa.particle(&a.surfaces, k), pb.particle(&b.surfaces, k));
    }
    assert_ne!(pa.particle(&a.surfaces, 0), pa.particle(&a.surfaces, 1));
    let dense = pelt_core::render(
        &a,
        &RenderOptions {
            density: 3.0,
            ..Default::default()
        },
    )
    .unwrap();
    assert_eq!(dense.measurements.particles, 1500);
}

#[test]
fn a_moving_hair_is_the_average_of_its_still_positions() {
    let dir = std::env::temp_dir().join(format!("pelt-moving-hair-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    // A 0.4 px wide ribbon, 20 px long, diagonal.
    std::fs::write(dir.join("line.obj"), "v -0.4 -0.3 0\nv 0.4 0.312 0\nl 1 2\n").unwrap();
    let hair = |extra: &str| {
        format!("\n[[strands]]\nfile = \"line.obj\"\nwidth = 0.02\nroot_color = [1.0, 1.0, 1.0]\n{extra}\n")
    };
    // 6.2 px right and 13.8 px down while the shutter is open.
    let moving = render(&world(
        &format!(
            "{}{}",
            camera("shutter = [0.0, 1.0]"),
            hair("velocity = [0.31, -0.69, 0.0]")
        ),
        &dir,
    ));
    let still = render(&world(&format!("{}{}", camera(""), hair("")), &dir));
    // Translation keeps the ribbon's area.
    assert!((alpha_sum(&moving) - alpha_sum(&still)).abs() < 1e-5 * alpha_sum(&still));
    // Against the mean of 400 still renders along the path: time
    // supersampling, an independent reference (measured: 3e-6 per pixel).
    let k = 400;
    let mut mean = vec![0.0f64; 80 * 80];
    for i in 0..k {
        let t = (i as f64 + 0.5) / k as f64;
        let at = format!("translate = [{}, {}, 0.0]", 0.31 * t, -0.69 * t);
        let r = render(&world(&format!("{}{}", camera(""), hair(&at)), &dir));
        for (m, p) in mean.iter_mut().zip(&r.layers.hair) {
            *m += p[3] as f64 / k as f64;
        }
    }
    let worst = mean
        .iter()
        .zip(&moving.layers.hair)
        .map(|(m, p)| (m - p[3] as f64).abs())
        .fold(0.0, f64::max);
    assert!(worst < 1e-4, "worst per-pixel difference {worst}");
    std::fs::remove_dir_all(&dir).unwrap();
}
