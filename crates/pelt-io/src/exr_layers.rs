//! OpenEXR files holding all of a render's layers.
//!
//! One scan-line part, ZIP compressed, every channel 32-bit float:
//!
//! | channels | content |
//! | --- | --- |
//! | `R G B A` | final image, premultiplied |
//! | `hair.R hair.G hair.B hair.A` | hair layer before renormalization |
//! | `hair.n` | hairs per pixel, n |
//! | `hair.dalpha` | mean δα per pixel, δᾱ |
//! | `surface.R surface.G surface.B surface.A` | opaque layer |
//! | `Z` | opaque depth, +inf where there is none |
//! | `fragment.R fragment.G fragment.B fragment.A` | only with the `fragment` model: the hair layer renormalized per fragment |
//!
//! The header attribute `pelt` (text) records the renormalization factor,
//! its model and the background, so that `pelt renormalize` can recompose the file.
//! It is the only custom attribute: the `exr` crate writes custom
//! attributes in hash order, and one attribute keeps the bytes stable.

use std::path::Path;

use exr::prelude::*;
use pelt_core::layers::FragmentLayer;
use pelt_core::renormalize::Model;
use pelt_core::Layers;

use crate::atomic::write_atomic;

/// The channel names pelt writes, in the file's (sorted) order.
pub const CHANNELS: [&str; 15] = [
    "A",
    "B",
    "G",
    "R",
    "Z",
    "hair.A",
    "hair.B",
    "hair.G",
    "hair.R",
    "hair.dalpha",
    "hair.n",
    "surface.A",
    "surface.B",
    "surface.G",
    "surface.R",
];

const ATTRIBUTE: &str = "pelt";

fn channel(name: &str, data: Vec<f32>) -> AnyChannel<FlatSamples> {
    AnyChannel::new(name, FlatSamples::F32(data))
}

fn plane(pixels: &[[f32; 4]], c: usize) -> Vec<f32> {
    pixels.iter().map(|p| p[c]).collect()
}

/// Writes every layer to `path`, atomically.
pub fn write_layers(path: &Path, layers: &Layers) -> std::io::Result<()> {
    let mut list = Vec::new();
    for (prefix, px) in [
        ("", &layers.beauty),
        ("hair.", &layers.hair),
        ("surface.", &layers.surface),
    ] {
        for (c, name) in ["R", "G", "B", "A"].iter().enumerate() {
            list.push(channel(&format!("{prefix}{name}"), plane(px, c)));
        }
    }
    if let Some(f) = &layers.fragment {
        for (c, name) in ["R", "G", "B", "A"].iter().enumerate() {
            list.push(channel(&format!("fragment.{name}"), plane(&f.rgba, c)));
        }
    }
    list.push(channel("hair.n", layers.hair_n.clone()));
    list.push(channel("hair.dalpha", layers.hair_dalpha.clone()));
    list.push(channel("Z", layers.z.clone()));

    let mut attributes = LayerAttributes {
        software_name: Some(Text::from(concat!("pelt ", env!("CARGO_PKG_VERSION")))),
        ..LayerAttributes::default()
    };
    let b = layers.background;
    let mut meta = format!(
        "renormalization_factor={:e} renormalization_model={} background={:e},{:e},{:e},{:e}",
        layers.renormalization_factor,
        layers.renormalization_model.name(),
        b[0],
        b[1],
        b[2],
        b[3]
    );
    if let Some(f) = &layers.fragment {
        meta += &format!(" fragment_factor={:e}", f.factor);
    }
    attributes
        .other
        .insert(Text::from(ATTRIBUTE), AttributeValue::Text(Text::from(meta.as_str())));
    let layer = Layer::new(
        (layers.width as usize, layers.height as usize),
        attributes,
        Encoding::SMALL_LOSSLESS,
        AnyChannels::sort(SmallVec::from_vec(list)),
    );
    let image = Image::from_layer(layer);
    write_atomic(path, |file| {
        image
            .write()
            .to_buffered(file)
            .map_err(|e| std::io::Error::other(e.to_string()))
    })
}

/// Reads a file written by [`write_layers`]. Errors name what is missing.
pub fn read_layers(path: &Path) -> std::result::Result<Layers, String> {
    let image = read()
        .no_deep_data()
        .largest_resolution_level()
        .all_channels()
        .first_valid_layer()
        .all_attributes()
        .from_file(path)
        .map_err(|e| format!("cannot read OpenEXR: {e}"))?;
    let layer = &image.layer_data;
    let (w, h) = (layer.size.width(), layer.size.height());
    let get = |name: &str| -> std::result::Result<Vec<f32>, String> {
        layer
            .channel_data
            .list
            .iter()
            .find(|c| c.name.to_string() == name)
            .map(|c| c.sample_data.values_as_f32().collect())
            .ok_or_else(|| format!("channel '{name}' is missing (pelt files have {})", CHANNELS.join(" ")))
    };
    let rgba = |prefix: &str| -> std::result::Result<Vec<[f32; 4]>, String> {
        let [r, g, b, a] = ["R", "G", "B", "A"].map(|c| get(&format!("{prefix}{c}")));
        let (r, g, b, a) = (r?, g?, b?, a?);
        Ok((0..w * h).map(|i| [r[i], g[i], b[i], a[i]]).collect())
    };
    let meta = match layer.attributes.other.get(&Text::from(ATTRIBUTE)) {
        Some(AttributeValue::Text(t)) => t.to_string(),
        _ => return Err(format!("header attribute '{ATTRIBUTE}' is missing: not a pelt render")),
    };
    let mut rf = None;
    let mut model = Some(Model::Paper);
    let mut background = None;
    let mut fragment_factor = None;
    for field in meta.split_whitespace() {
        match field.split_once('=') {
            Some(("renormalization_factor", v)) => rf = v.parse::<f64>().ok(),
            Some(("renormalization_model", v)) => model = v.parse::<Model>().ok(),
            Some(("fragment_factor", v)) => fragment_factor = v.parse::<f64>().ok(),
            Some(("background", v)) => {
                let c: Vec<f32> = v.split(',').filter_map(|x| x.parse().ok()).collect();
                background = <[f32; 4]>::try_from(c).ok();
            }
            _ => {}
        }
    }
    let (Some(rf), Some(model), Some(background)) = (rf, model, background) else {
        return Err(format!("header attribute '{ATTRIBUTE}' is malformed: '{meta}'"));
    };
    Ok(Layers {
        width: w as u32,
        height: h as u32,
        beauty: rgba("")?,
        hair: rgba("hair.")?,
        hair_n: get("hair.n")?,
        hair_dalpha: get("hair.dalpha")?,
        surface: rgba("surface.")?,
        z: get("Z")?,
        background,
        renormalization_factor: rf,
        renormalization_model: model,
        fragment: match fragment_factor {
            Some(factor) => Some(FragmentLayer {
                factor,
                rgba: rgba("fragment.")?,
            }),
            None => None,
        },
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn layers_round_trip_exactly() {
        let (w, h) = (7u32, 5u32);
        let n = (w * h) as usize;
        let px = |k: f32| (0..n).map(|i| [i as f32 * k, 0.5, 0.25 * k, 0.125]).collect::<Vec<_>>();
        let mut layers = Layers {
            width: w,
            height: h,
            hair: px(0.01),
            hair_n: (0..n).map(|i| i as f32).collect(),
            hair_dalpha: (0..n).map(|i| 0.0027 + i as f32 * 1e-5).collect(),
            surface: px(0.02),
            z: (0..n)
                .map(|i| if i % 3 == 0 { f32::INFINITY } else { i as f32 })
                .collect(),
            background: [0.1, 0.2, 0.3, 1.0],
            renormalization_factor: 1.0,
            renormalization_model: Model::Paper,
            beauty: vec![],
            fragment: None,
        };
        layers.compose(15.0, Model::Repeat).unwrap();
        layers.fragment = Some(FragmentLayer {
            factor: 4.0,
            rgba: px(0.005),
        });
        let path = std::env::temp_dir().join(format!("pelt-roundtrip-{}.exr", std::process::id()));
        write_layers(&path, &layers).unwrap();
        let back = read_layers(&path).unwrap();
        std::fs::remove_file(&path).unwrap();
        assert_eq!(back, layers);
    }
}
