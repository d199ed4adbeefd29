//! Properties of projection and coverage on random strands, including
//! strands through the near plane, behind the eye and absurdly wide: every
//! fragment is finite, and the work is bounded by what can reach the tile,
//! whatever the geometry.

use glam::DVec3;
use pelt_core::camera::{Camera, Lens, NEAR};
use pelt_core::coverage::{HairFragment, PixelRect, StrandRasterizer};
use pelt_core::shade::project_strand;
use pelt_core::strand::{Profile, Strand};
use proptest::prelude::*;

const TILE: PixelRect = PixelRect {
    x0: 0,
    y0: 0,
    x1: 64,
    y1: 64,
};

/// Pieces one projected segment may cost in a 64² tile at `max_len` 1:
/// a thin ribbon's reach is at most the tile's diagonal plus its own
/// width (≤ 8 px) and a pixel each side, in pieces a pixel long; a wide
/// one is diced in pieces a quarter as long as it is wide.
const PIECES_PER_SEGMENT: u64 = 256;

fn camera(perspective: bool) -> Camera {
    let lens = if perspective {
        Lens::Perspective { fov_y: 1.0 }
    } else {
        Lens::Orthographic { width: 4.0 }
    };
    Camera::look_at(DVec3::ZERO, DVec3::new(0.0, 0.0, -1.0), DVec3::Y, lens, 64, 64).unwrap()
}

fn strand() -> impl Strategy<Value = Strand> {
    // Points around the eye: depth from 10 behind to 10 in front, some at
    // exactly the near plane; widths from 1e-5 to 1e6 world units.
    let point = (
        -5.0f64..5.0,
        -5.0f64..5.0,
        prop_oneof![-10.0f64..10.0, Just(-NEAR), Just(0.0), -1e-5f64..1e-5],
    );
    let width = (-5.0f64..6.0).prop_map(|e| 10f64.powf(e));
    prop::collection::vec((point, width), 2..7).prop_map(|v| Strand {
        points: v.iter().map(|((x, y, z), _)| DVec3::new(*x, *y, *z)).collect(),
        widths: v.iter().map(|(_, w)| *w).collect(),
        colors: v.iter().map(|_| DVec3::splat(0.5)).collect(),
        velocity: DVec3::ZERO,
    })
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 2000, ..ProptestConfig::default() })]

    #[test]
    fn fragments_are_finite_and_work_is_bounded(
        s in strand(),
        perspective in any::<bool>(),
        profile in prop_oneof![Just(Profile::Ribbon), Just(Profile::Round)],
    ) {
        let cam = camera(perspective);
        let mut verts = Vec::new();
        let tip = project_strand(&s, &cam, profile, &mut verts);
        // Every projected vertex is a run break or in front of the eye.
        for v in &verts {
            prop_assert!(!v.xy.is_finite() || (v.depth >= NEAR && v.width.is_finite() && v.width >= 0.0));
        }
        let mut raster = StrandRasterizer::default();
        let mut out: Vec<HairFragment> = Vec::new();
        raster.rasterize_with_tip(&verts, 1.0, TILE, perspective, tip && profile == Profile::Round, &mut out);
        let segments = verts.len().saturating_sub(1) as u64;
        prop_assert!(
            raster.pieces_diced <= segments * PIECES_PER_SEGMENT,
            "{} pieces for {} segments", raster.pieces_diced, segments
        );
        let mut seen = std::collections::HashSet::new();
        for f in &out {
            prop_assert!(f.dalpha > 0.0 && f.dalpha <= 1.0, "δα {}", f.dalpha);
            prop_assert!(f.depth.is_finite() && f.depth >= NEAR * 0.999, "depth {}", f.depth);
            prop_assert!(f.color.is_finite());
            prop_assert!((f.pixel as usize) < 64 * 64);
            prop_assert!(seen.insert(f.pixel), "one fragment per pixel");
        }
    }
}
