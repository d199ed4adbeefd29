//! OpenEXR files holding all of a render's layers.
//!
//! One scan-line part, ZIP compressed (its blocks made by
//! [`crate::exr_zip`]), every channel 32-bit float. Which channels a file
//! holds is the table [`LAYERS`]: writing, reading, the round-trip test and
//! `docs/channels.md` are all driven by it.
//!
//! The header attribute `pelt` (text) records the renormalization factor,
//! its model and the background, so that `pelt renormalize` can recompose
//! the file. It is the only custom attribute: the `exr` crate writes custom
//! attributes in hash order, and one attribute keeps the bytes stable.

use std::path::Path;
use std::result::Result;

use exr::prelude::*;
use pelt_core::hide::StandIn;
use pelt_core::layers::FragmentLayer;
use pelt_core::renormalize::Model;
use pelt_core::Layers;

use crate::atomic::write_atomic;
use crate::error::Error;
use crate::exr_zip::Samples;

/// Which field of [`Layers`] a group of channels holds.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Plane {
    /// `beauty`, the final image.
    Beauty,
    /// `hair`, before renormalization.
    Hair,
    /// `hair_n`.
    HairN,
    /// `hair_dalpha`.
    HairDalpha,
    /// `surface`.
    Surface,
    /// `z`.
    Z,
    /// `fragment` made with [`StandIn::Copies`]: only with the `fragment` model.
    Fragment,
    /// `fragment` made with [`StandIn::Expected`]: only with the `pooled` model.
    Expected,
    /// Its `excess`, with it.
    ExpectedExcess,
}

/// One layer of the file: its channels and what they hold.
#[derive(Clone, Copy, Debug)]
pub struct LayerSpec {
    /// Which field of [`Layers`].
    pub plane: Plane,
    /// Its channel names, in component order (R, G, B, A for colour).
    pub channels: &'static [&'static str],
    /// Whether every pelt file has it.
    pub always: bool,
    /// What it holds, for `docs/channels.md`.
    pub doc: &'static str,
}

/// Every layer a pelt file can hold.
pub const LAYERS: &[LayerSpec] = &[
    LayerSpec {
        plane: Plane::Beauty,
        channels: &["R", "G", "B", "A"],
        always: true,
        doc: "the final image: the renormalized hair layer over the surface layer over the background",
    },
    LayerSpec {
        plane: Plane::Hair,
        channels: &["hair.R", "hair.G", "hair.B", "hair.A"],
        always: true,
        doc: "the hair layer **before** renormalization: i_n and α_n of the paper's recurrence",
    },
    LayerSpec {
        plane: Plane::HairN,
        channels: &["hair.n"],
        always: true,
        doc: "the first diagnostic channel: the number n of hairs composited in the pixel (integer-valued); particles count as objects as hairs do",
    },
    LayerSpec {
        plane: Plane::HairDalpha,
        channels: &["hair.dalpha"],
        always: true,
        doc: "the second: their mean coverage δᾱ (0 where n = 0)",
    },
    LayerSpec {
        plane: Plane::Surface,
        channels: &["surface.R", "surface.G", "surface.B", "surface.A"],
        always: true,
        doc: "the opaque layer, antialiased; alpha is the covered fraction of the pixel",
    },
    LayerSpec {
        plane: Plane::Z,
        channels: &["Z"],
        always: true,
        doc: "the nearest opaque depth (distance along the viewing axis), +inf where no surface is seen",
    },
    LayerSpec {
        plane: Plane::Fragment,
        channels: &["fragment.R", "fragment.G", "fragment.B", "fragment.A"],
        always: false,
        doc: "only with `--model fragment`: the hair layer renormalized per fragment at render time, each fragment standing for RF copies of itself (δα → 1 − (1 − δα)^RF), for the factor in the `pelt` attribute's `fragment_factor`",
    },
    LayerSpec {
        plane: Plane::Expected,
        channels: &["expected.R", "expected.G", "expected.B", "expected.A"],
        always: false,
        doc: "only with `--model pooled` (the default): each pixel's unbiased estimate of the dense pixel, made at render time with every fragment standing in with coverage RF·δα (held at 1), for the factor in `fragment_factor`; the pooled model spreads it over the neighbourhood",
    },
    LayerSpec {
        plane: Plane::ExpectedExcess,
        channels: &["expected.excess"],
        always: false,
        doc: "with `expected`: the stand-in coverage beyond 1 that it could not show, Σ max(RF·δα − 1, 0), which the pooled model passes on to the neighbours",
    },
];

/// The channel names every pelt file has, sorted as the file stores them.
pub fn required_channels() -> Vec<&'static str> {
    let mut names: Vec<&str> = LAYERS
        .iter()
        .filter(|l| l.always)
        .flat_map(|l| l.channels.iter().copied())
        .collect();
    names.sort_unstable();
    names
}

/// The Markdown table of [`LAYERS`], as `docs/channels.md` has it.
pub fn channels_markdown() -> String {
    let mut s = String::from("| channels | what they hold |\n| --- | --- |\n");
    for l in LAYERS {
        let names: Vec<String> = l.channels.iter().map(|c| c.to_string()).collect();
        s += &format!("| `{}` | {} |\n", names.join(" "), l.doc);
    }
    s
}

const ATTRIBUTE: &str = "pelt";

/// A view of one plane of [`Layers`].
enum PlaneRef<'a> {
    Rgba(&'a [[f32; 4]]),
    Scalar(&'a [f32]),
}

fn plane(layers: &Layers, p: Plane) -> Option<PlaneRef<'_>> {
    Some(match p {
        Plane::Beauty => PlaneRef::Rgba(&layers.beauty),
        Plane::Hair => PlaneRef::Rgba(&layers.hair),
        Plane::HairN => PlaneRef::Scalar(&layers.hair_n),
        Plane::HairDalpha => PlaneRef::Scalar(&layers.hair_dalpha),
        Plane::Surface => PlaneRef::Rgba(&layers.surface),
        Plane::Z => PlaneRef::Scalar(&layers.z),
        Plane::Fragment | Plane::Expected => {
            let f = layers.fragment.as_ref()?;
            let kind = if p == Plane::Fragment {
                StandIn::Copies
            } else {
                StandIn::Expected
            };
            PlaneRef::Rgba(&(f.stand_in == kind).then_some(f)?.rgba)
        }
        Plane::ExpectedExcess => {
            let f = layers.fragment.as_ref()?;
            PlaneRef::Scalar(&(f.stand_in == StandIn::Expected).then_some(f)?.excess)
        }
    })
}

/// The header attribute's text.
fn attribute_text(layers: &Layers) -> String {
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
    meta
}

/// Writes every layer to `path`, atomically.
pub fn write_layers(path: &Path, layers: &Layers) -> Result<(), Error> {
    write_atomic(path, |file| {
        write_exr(layers, file).map_err(|e| std::io::Error::other(e.to_string()))
    })
    .map_err(|source| Error::Write {
        path: path.to_path_buf(),
        source,
    })
}

/// The bytes [`write_layers`] writes, in memory (to send layers between
/// processes; [`read_layers_from`] reads them back).
pub fn encode_layers(layers: &Layers) -> Vec<u8> {
    let mut out = std::io::Cursor::new(Vec::new());
    write_exr(layers, &mut out).expect("an in-memory EXR of valid layers always writes");
    out.into_inner()
}

/// Every layer as one EXR part, channels in the table's order (the file
/// sorts them by name): the header from the `exr` crate, the pixel blocks
/// from [`crate::exr_zip`], which reads the samples where they lie.
fn write_exr(layers: &Layers, out: impl std::io::Write + std::io::Seek) -> exr::error::UnitResult {
    let mut channels = Vec::new();
    for spec in LAYERS {
        match plane(layers, spec.plane) {
            Some(PlaneRef::Rgba(px)) => {
                for (c, name) in spec.channels.iter().enumerate() {
                    channels.push(Samples::strided(name, px.as_flattened(), 4, c));
                }
            }
            Some(PlaneRef::Scalar(v)) => channels.push(Samples::strided(spec.channels[0], v, 1, 0)),
            None => {}
        }
    }
    // The header needs the channels' names and types, not their samples.
    let list = channels
        .iter()
        .map(|c| AnyChannel::new(c.name, FlatSamples::F32(Vec::new())))
        .collect();
    let mut attributes = LayerAttributes {
        software_name: Some(Text::from(concat!("pelt ", env!("CARGO_PKG_VERSION")))),
        ..LayerAttributes::default()
    };
    attributes.other.insert(
        Text::from(ATTRIBUTE),
        AttributeValue::Text(Text::from(attribute_text(layers).as_str())),
    );
    let layer = Layer::new(
        (layers.width as usize, layers.height as usize),
        attributes,
        Encoding::SMALL_LOSSLESS,
        AnyChannels::sort(list),
    );
    let headers = Image::from_layer(layer).write().infer_meta_data();
    crate::exr_zip::write_zip(headers, &channels, out)
}

/// The first valid part of an EXR in memory, every channel flat, with its
/// attributes.
pub(crate) fn read_flat(bytes: &[u8]) -> exr::error::Result<Image<Layer<AnyChannels<FlatSamples>>>> {
    read()
        .no_deep_data()
        .largest_resolution_level()
        .all_channels()
        .first_valid_layer()
        .all_attributes()
        .from_buffered(std::io::Cursor::new(bytes))
}

/// What the `pelt` attribute records.
struct Header {
    rf: f64,
    model: Model,
    background: [f32; 4],
    fragment_factor: Option<f64>,
}

/// Parses and validates the `pelt` attribute: every number finite, factors
/// positive, the background's alpha in [0, 1].
fn parse_header(path: &Path, meta: &str) -> Result<Header, Error> {
    let bad = |what: String| Error::Header {
        path: path.to_path_buf(),
        problem: what,
    };
    let (mut rf, mut model, mut background, mut fragment_factor) = (None, Some(Model::Paper), None, None);
    for field in meta.split_whitespace() {
        match field.split_once('=') {
            Some(("renormalization_factor", v)) => rf = v.parse::<f64>().ok(),
            Some(("renormalization_model", v)) => model = v.parse::<Model>().ok(),
            Some(("fragment_factor", v)) => {
                fragment_factor = Some(
                    v.parse::<f64>()
                        .map_err(|_| bad(format!("fragment_factor '{v}' is not a number")))?,
                )
            }
            Some(("background", v)) => {
                let c: Vec<f32> = v.split(',').filter_map(|x| x.parse().ok()).collect();
                background = <[f32; 4]>::try_from(c).ok();
            }
            _ => {}
        }
    }
    let (Some(rf), Some(model), Some(background)) = (rf, model, background) else {
        return Err(bad(format!("'{}' is malformed", shorten(meta))));
    };
    let positive = |x: f64| x.is_finite() && x > 0.0;
    if !positive(rf) {
        return Err(bad(format!("renormalization_factor {rf} is not a finite number > 0")));
    }
    if let Some(f) = fragment_factor.filter(|&f| !positive(f)) {
        return Err(bad(format!("fragment_factor {f} is not a finite number > 0")));
    }
    if background.iter().any(|c| !c.is_finite() || *c < 0.0) || background[3] > 1.0 {
        return Err(bad(format!(
            "background {background:?} is not a premultiplied colour (finite, >= 0, alpha <= 1)"
        )));
    }
    Ok(Header {
        rf,
        model,
        background,
        fragment_factor,
    })
}

/// At most 80 characters of `s`, for messages about untrusted text.
fn shorten(s: &str) -> String {
    if s.chars().count() <= 80 {
        s.to_string()
    } else {
        format!("{}…", s.chars().take(80).collect::<String>())
    }
}

/// Reads a file written by [`write_layers`]. Errors name what is missing.
pub fn read_layers(path: &Path) -> Result<Layers, Error> {
    let bytes =
        pelt_strands::files::read_regular(path, pelt_strands::files::MAX_FILE_BYTES).map_err(|m| Error::Exr {
            path: path.to_path_buf(),
            message: m.to_string(),
        })?;
    read_layers_from(&bytes, path)
}

/// Reads the bytes of a file written by [`write_layers`]; `path` names it
/// in errors. The header is checked before any pixel is allocated: at most
/// [`pelt_core::limits::MAX_PIXELS`] pixels in one part.
pub fn read_layers_from(bytes: &[u8], path: &Path) -> Result<Layers, Error> {
    let exr_error = |message: String| Error::Exr {
        path: path.to_path_buf(),
        message,
    };
    let meta = exr::meta::MetaData::read_from_buffered(std::io::Cursor::new(bytes), false)
        .map_err(|e| exr_error(e.to_string()))?;
    for h in meta.headers.iter() {
        let (w, hh) = (h.layer_size.width() as u64, h.layer_size.height() as u64);
        if w.saturating_mul(hh) > pelt_core::limits::MAX_PIXELS || h.channels.list.len() > 64 {
            return Err(exr_error(format!(
                "a part of {w} x {hh} pixels and {} channels: more than a pelt render has",
                h.channels.list.len()
            )));
        }
    }
    let image = read_flat(bytes).map_err(|e| exr_error(e.to_string()))?;
    let layer = &image.layer_data;
    let (w, h) = (layer.size.width(), layer.size.height());
    let get = |name: &str| -> Result<Vec<f32>, Error> {
        layer
            .channel_data
            .list
            .iter()
            .find(|c| c.name.to_string() == name)
            .map(|c| c.sample_data.values_as_f32().collect())
            .ok_or_else(|| Error::MissingChannel {
                path: path.to_path_buf(),
                channel: name.to_string(),
            })
    };
    let meta = match layer.attributes.other.get(&Text::from(ATTRIBUTE)) {
        Some(AttributeValue::Text(t)) => t.to_string(),
        _ => {
            return Err(Error::NotPelt {
                path: path.to_path_buf(),
            })
        }
    };
    let header = parse_header(path, &meta)?;
    let mut layers = Layers {
        width: w as u32,
        height: h as u32,
        beauty: Vec::new(),
        hair: Vec::new(),
        hair_n: Vec::new(),
        hair_dalpha: Vec::new(),
        surface: Vec::new(),
        z: Vec::new(),
        background: header.background,
        renormalization_factor: header.rf,
        renormalization_model: header.model,
        fragment: None,
    };
    // A file holds at most one render-time layer, `fragment` or `expected`.
    let has = |name: &str| layer.channel_data.list.iter().any(|c| c.name.to_string() == name);
    let stand_in = if has("expected.A") {
        StandIn::Expected
    } else {
        StandIn::Copies
    };
    for spec in LAYERS {
        let wanted = match spec.plane {
            Plane::Fragment => header.fragment_factor.is_some() && stand_in == StandIn::Copies,
            Plane::Expected | Plane::ExpectedExcess => {
                header.fragment_factor.is_some() && stand_in == StandIn::Expected
            }
            _ => true,
        };
        if !wanted {
            continue;
        }
        let data: Vec<Vec<f32>> = spec.channels.iter().map(|c| get(c)).collect::<Result<_, _>>()?;
        let rgba = || -> Vec<[f32; 4]> {
            (0..w * h)
                .map(|i| [data[0][i], data[1][i], data[2][i], data[3][i]])
                .collect()
        };
        match spec.plane {
            Plane::Beauty => layers.beauty = rgba(),
            Plane::Hair => layers.hair = rgba(),
            Plane::Surface => layers.surface = rgba(),
            Plane::Fragment | Plane::Expected => {
                layers.fragment = Some(FragmentLayer {
                    factor: header.fragment_factor.unwrap_or(1.0),
                    stand_in,
                    rgba: rgba(),
                    excess: Vec::new(),
                })
            }
            Plane::ExpectedExcess => {
                if let Some(f) = layers.fragment.as_mut() {
                    f.excess = data[0].clone();
                }
            }
            Plane::HairN => layers.hair_n = data[0].clone(),
            Plane::HairDalpha => layers.hair_dalpha = data[0].clone(),
            Plane::Z => layers.z = data[0].clone(),
        }
    }
    Ok(layers)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn sample_layers(fragment: Option<StandIn>) -> Layers {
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
        if let Some(stand_in) = fragment {
            layers.fragment = Some(FragmentLayer {
                factor: 4.0,
                stand_in,
                rgba: px(0.005),
                excess: match stand_in {
                    StandIn::Expected => (0..n).map(|i| (i % 4) as f32 * 0.25).collect(),
                    StandIn::Copies => Vec::new(),
                },
            });
        }
        layers
    }

    fn temp(name: &str) -> std::path::PathBuf {
        std::env::temp_dir().join(format!("pelt-{name}-{}.exr", std::process::id()))
    }

    #[test]
    fn layers_round_trip_exactly() {
        for fragment in [None, Some(StandIn::Copies), Some(StandIn::Expected)] {
            let layers = sample_layers(fragment);
            let path = temp(&format!("roundtrip-{fragment:?}"));
            write_layers(&path, &layers).unwrap();
            let back = read_layers(&path).unwrap();
            std::fs::remove_file(&path).unwrap();
            assert_eq!(back, layers);
            // Every plane of the table came back, and no other.
            for spec in LAYERS {
                let present = plane(&back, spec.plane).is_some();
                let kept = match spec.plane {
                    Plane::Fragment => fragment == Some(StandIn::Copies),
                    Plane::Expected | Plane::ExpectedExcess => fragment == Some(StandIn::Expected),
                    _ => spec.always,
                };
                assert_eq!(present, kept, "{:?}", spec.plane);
            }
        }
    }

    #[test]
    fn the_docs_list_exactly_the_table() {
        let docs = std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/../../docs/channels.md")).unwrap();
        let table = channels_markdown();
        assert!(
            docs.contains(&table),
            "docs/channels.md must contain, verbatim:\n{table}"
        );
        // 15 channels in every file, 4 more with the fragment model, 5
        // with the pooled model.
        assert_eq!(required_channels().len(), 15);
        assert_eq!(LAYERS.iter().map(|l| l.channels.len()).sum::<usize>(), 24);
    }

    #[test]
    fn bad_headers_are_refused() {
        let p = Path::new("x.exr");
        let ok = "renormalization_factor=1e0 renormalization_model=paper background=0e0,0e0,0e0,0e0";
        assert!(parse_header(p, ok).is_ok());
        for bad in [
            "renormalization_factor=NaN renormalization_model=paper background=0e0,0e0,0e0,0e0",
            "renormalization_factor=-5e0 renormalization_model=paper background=0e0,0e0,0e0,0e0",
            "renormalization_factor=1e0 renormalization_model=paper background=NaN,0e0,0e0,0e0",
            "renormalization_factor=1e0 renormalization_model=paper background=0e0,0e0,0e0,2e0",
            "renormalization_factor=1e0 renormalization_model=paper background=0e0,0e0,0e0,0e0 fragment_factor=inf",
            "renormalization_factor=1e0 renormalization_model=nope background=0e0,0e0,0e0,0e0",
            "renormalization_factor=1e0",
        ] {
            let e = parse_header(p, bad).err().unwrap_or_else(|| panic!("accepted {bad}"));
            assert!(e.to_string().starts_with("x.exr: header attribute 'pelt': "), "{e}");
        }
    }
}
