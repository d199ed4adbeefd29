//! pelt's Python module, `pelt._pelt` (the `pelt` package re-exports it).
//!
//! A thin layer: scenes are parsed and validated by `pelt-core` exactly as
//! the CLI parses them, strands given as numpy arrays go through the same
//! placement as strand files, renders run with the GIL released, and the
//! layers come back as float32 numpy arrays. Errors become exceptions that
//! carry the file, line, column and key (`pelt.InputError`).

#![deny(missing_docs)]
#![forbid(unsafe_code)]

use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Mutex;
use std::time::{Duration, Instant};

use numpy::{AllowTypeChange, PyArray1, PyArray2, PyArray3, PyArrayLike1, PyArrayLike2, PyArrayMethods};
use pyo3::create_exception;
use pyo3::exceptions::{PyException, PyKeyboardInterrupt, PyValueError};
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyList};

use pelt_core::hide::Hiding;
use pelt_core::renormalize::Model;
use pelt_core::scene::StrandsDesc;
use pelt_core::{Layers as CoreLayers, RenderOptions, SceneFile, World};

create_exception!(_pelt, Error, PyException, "Any error pelt reports.");
create_exception!(
    _pelt,
    InputError,
    Error,
    "Bad input: a malformed scene, a bad strand or point file, an out-of-range value. \
     Carries `file`, `line`, `column` (0 when unknown), `key` and `message`."
);
create_exception!(
    _pelt,
    LimitError,
    Error,
    "A render larger than the limits or the memory budget allow."
);

/// The exception of a core input error, with its place as attributes.
fn input_error(py: Python<'_>, e: &pelt_core::InputError) -> PyErr {
    located_error(py, e.to_string(), &e.file, e.line, e.column, &e.key, &e.message)
}

/// An `InputError` with text `text` and its place as attributes.
fn located_error(
    py: Python<'_>,
    text: String,
    file: &Path,
    line: usize,
    column: usize,
    key: &str,
    message: &str,
) -> PyErr {
    let err = InputError::new_err(text);
    let v = err.value(py);
    let _ = v.setattr("file", file.display().to_string());
    let _ = v.setattr("line", line);
    let _ = v.setattr("column", column);
    let _ = v.setattr("key", key);
    let _ = v.setattr("message", message);
    err
}

fn core_error(py: Python<'_>, e: pelt_core::Error) -> PyErr {
    match e {
        pelt_core::Error::Input(i) => input_error(py, &i),
        pelt_core::Error::Limit(l) => LimitError::new_err(l.to_string()),
        pelt_core::Error::Interrupted => PyKeyboardInterrupt::new_err("the render was interrupted"),
        other => Error::new_err(other.to_string()),
    }
}

fn io_error(e: pelt_io::Error) -> PyErr {
    Error::new_err(e.to_string())
}

/// Strand geometry from numpy arrays, as Blender's and Mitsuba's hair
/// curves are fed: every point in one (P, 3) array and the points per
/// strand in `counts`; optional per-point `widths` (P,) and linear
/// `colors` (P, 3).
#[pyclass(module = "pelt._pelt", frozen)]
struct Strands {
    curves: pelt_strands::Curves,
    /// The USD prims they were read from (empty for other sources).
    prims: Vec<pelt_strands::usd::PrimSummary>,
}

#[pymethods]
impl Strands {
    #[new]
    #[pyo3(signature = (points, counts, widths=None, colors=None))]
    fn new(
        points: PyArrayLike2<'_, f64, AllowTypeChange>,
        counts: PyArrayLike1<'_, i64, AllowTypeChange>,
        widths: Option<PyArrayLike1<'_, f64, AllowTypeChange>>,
        colors: Option<PyArrayLike2<'_, f64, AllowTypeChange>>,
    ) -> PyResult<Self> {
        let p = points.as_array();
        if p.ncols() != 3 {
            return Err(PyValueError::new_err(format!(
                "points: shape {:?}, expected (P, 3)",
                p.shape()
            )));
        }
        let n = p.nrows();
        let mut offsets = vec![0usize];
        for (i, &c) in counts.as_array().iter().enumerate() {
            if c < 2 {
                return Err(PyValueError::new_err(format!(
                    "counts[{i}] = {c}: a strand needs at least 2 points"
                )));
            }
            offsets.push(offsets.last().unwrap() + c as usize);
        }
        if *offsets.last().unwrap() != n {
            return Err(PyValueError::new_err(format!(
                "counts sum to {}, but points has {n} rows",
                offsets.last().unwrap()
            )));
        }
        let mut pts = Vec::with_capacity(n);
        for (k, row) in p.rows().into_iter().enumerate() {
            let q = [row[0] as f32, row[1] as f32, row[2] as f32];
            if !q.iter().all(|c| c.is_finite()) {
                return Err(PyValueError::new_err(format!("points[{k}] = {q:?} is not finite")));
            }
            pts.push(q);
        }
        let widths = match widths {
            None => None,
            Some(w) => {
                let w = w.as_array();
                if w.len() != n {
                    return Err(PyValueError::new_err(format!(
                        "widths has {} entries, points {n}",
                        w.len()
                    )));
                }
                Some(w.iter().map(|&x| x as f32).collect())
            }
        };
        let colors = match colors {
            None => None,
            Some(c) => {
                let c = c.as_array();
                if c.shape() != [n, 3] {
                    return Err(PyValueError::new_err(format!(
                        "colors: shape {:?}, expected ({n}, 3)",
                        c.shape()
                    )));
                }
                Some(
                    c.rows()
                        .into_iter()
                        .map(|r| [r[0] as f32, r[1] as f32, r[2] as f32])
                        .collect(),
                )
            }
        };
        Ok(Strands {
            curves: pelt_strands::Curves {
                points: pts,
                offsets,
                widths,
                colors,
            },
            prims: Vec::new(),
        })
    }

    /// Reads a strand file of any format pelt reads (`.hair`, `.tfx`,
    /// `.obj`, `.usda`, `.usdc`, `.usdz`). For USD, `prim` picks the curves
    /// at or under one prim and `time` the time code (frame) to read; the
    /// splines are evaluated and the transforms applied, so the strands
    /// are world-space polylines.
    #[staticmethod]
    #[pyo3(signature = (path, prim=None, time=None))]
    fn read(py: Python<'_>, path: PathBuf, prim: Option<String>, time: Option<f64>) -> PyResult<Self> {
        let select = pelt_strands::usd::Select {
            prim: prim.clone(),
            time,
        };
        let read = py.detach(|| pelt_strands::read_described(&path, &select));
        let (file, prims) = read.map_err(|e| {
            let line = match e.error.location {
                pelt_strands::Location::Line(l) => l,
                _ => 0,
            };
            let key = prim.clone().unwrap_or_default();
            located_error(py, e.to_string(), &e.path, line, 0, &key, &e.error.message)
        })?;
        Ok(Strands {
            curves: file.curves,
            prims,
        })
    }

    /// Every point, (P, 3) float32.
    #[getter]
    fn points<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray2<f32>> {
        let flat: Vec<f32> = self.curves.points.iter().flatten().copied().collect();
        PyArray1::from_vec(py, flat)
            .reshape([self.curves.points.len(), 3])
            .expect("P×3 elements")
    }

    /// Points per strand, (S,) int64.
    #[getter]
    fn counts<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<i64>> {
        let c: Vec<i64> = self.curves.offsets.windows(2).map(|w| (w[1] - w[0]) as i64).collect();
        PyArray1::from_vec(py, c)
    }

    /// Width per point, (P,) float32, or None.
    #[getter]
    fn widths<'py>(&self, py: Python<'py>) -> Option<Bound<'py, PyArray1<f32>>> {
        self.curves.widths.as_ref().map(|w| PyArray1::from_slice(py, w))
    }

    /// Linear colour per point, (P, 3) float32, or None.
    #[getter]
    fn colors<'py>(&self, py: Python<'py>) -> Option<Bound<'py, PyArray2<f32>>> {
        self.curves.colors.as_ref().map(|c| {
            let flat: Vec<f32> = c.iter().flatten().copied().collect();
            PyArray1::from_vec(py, flat)
                .reshape([c.len(), 3])
                .expect("P×3 elements")
        })
    }

    /// For strands read from USD: one dict per `BasisCurves` prim, with
    /// `prim`, `kind`, `curves`, `control_points`, `skipped`, `instances`.
    #[getter]
    fn prims<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyList>> {
        let list = PyList::empty(py);
        for p in &self.prims {
            let d = PyDict::new(py);
            d.set_item("prim", &p.prim)?;
            d.set_item("kind", p.kind.to_string())?;
            d.set_item("curves", p.curves)?;
            d.set_item("control_points", p.control_points)?;
            d.set_item("skipped", p.skipped)?;
            d.set_item("instances", p.instances)?;
            list.append(d)?;
        }
        Ok(list)
    }

    /// Number of strands.
    fn __len__(&self) -> usize {
        self.curves.len()
    }

    /// Pickles as its arrays.
    fn __reduce__<'py>(&self, py: Python<'py>) -> PyResult<(Bound<'py, PyAny>, Bound<'py, PyAny>)> {
        let cls = py.get_type::<Strands>().into_any();
        let args = (self.points(py), self.counts(py), self.widths(py), self.colors(py)).into_pyobject(py)?;
        Ok((cls, args.into_any()))
    }

    /// Number of points.
    #[getter]
    fn point_count(&self) -> usize {
        self.curves.points.len()
    }

    fn __repr__(&self) -> String {
        format!(
            "Strands({} strands, {} points)",
            self.curves.len(),
            self.curves.points.len()
        )
    }
}

/// A scene: its TOML (from a file or a dict) and any strands given as
/// arrays, built into a world once, when made or when strands are added,
/// and checked exactly as `pelt render` checks it. Files it names are read
/// then.
#[pyclass(module = "pelt._pelt")]
struct Scene {
    file: SceneFile,
    strands: Vec<Added>,
    world: World,
}

/// Strands given as arrays, with the `[[strands]]` entry that styles them.
struct Added {
    strands: Py<Strands>,
    desc: StrandsDesc,
    /// The entry as TOML text, from which a pickled scene is rebuilt.
    entry: String,
}

impl Scene {
    fn build(py: Python<'_>, file: SceneFile, strands: Vec<Added>) -> PyResult<Scene> {
        let extra: Vec<(&pelt_strands::Curves, &StrandsDesc)> =
            strands.iter().map(|a| (&a.strands.get().curves, &a.desc)).collect();
        let world = World::build_with(&file, &extra).map_err(|e| input_error(py, &e))?;
        Ok(Scene { file, strands, world })
    }

    /// Parses entry `text` as the scene's `[[strands]]` entry `i`.
    fn entry(&self, py: Python<'_>, strands: Py<Strands>, text: String, i: usize) -> PyResult<Added> {
        let desc = self
            .file
            .parse_strands_entry(&text, i)
            .map_err(|e| input_error(py, &e))?;
        Ok(Added {
            strands,
            desc,
            entry: text,
        })
    }
}

/// Rebuilds a pickled scene: its file's path and text, and its strands
/// with their entries. The files it names are read again, where it is
/// unpickled.
#[pyfunction]
fn _scene_restore(py: Python<'_>, path: PathBuf, source: String, added: Vec<(Py<Strands>, String)>) -> PyResult<Scene> {
    let file = SceneFile::parse(&path, source).map_err(|e| input_error(py, &e))?;
    let mut scene = Scene::build(py, file, Vec::new())?;
    let mut all = Vec::new();
    for (i, (strands, text)) in added.into_iter().enumerate() {
        let k = scene.file.desc.strands.len() + i;
        all.push(scene.entry(py, strands, text, k)?);
    }
    if !all.is_empty() {
        scene = Scene::build(py, scene.file, all)?;
    }
    Ok(scene)
}

/// Rebuilds pickled layers from their EXR bytes.
#[pyfunction]
fn _layers_restore(bytes: &[u8]) -> PyResult<Layers> {
    let inner = pelt_io::exr_layers::read_layers_from(bytes, Path::new("<pickled layers>")).map_err(io_error)?;
    Ok(Layers { inner })
}

/// A dict as TOML text (through JSON, which every scene value is).
fn dict_to_toml(py: Python<'_>, d: &Bound<'_, PyDict>) -> PyResult<String> {
    let json: String = py.import("json")?.call_method1("dumps", (d,))?.extract()?;
    let value: serde_json::Value =
        serde_json::from_str(&json).map_err(|e| PyValueError::new_err(format!("not a scene dict: {e}")))?;
    let t: toml::Value =
        serde_json::from_value(value).map_err(|e| PyValueError::new_err(format!("not expressible as TOML: {e}")))?;
    toml::to_string(&t).map_err(|e| PyValueError::new_err(format!("not expressible as TOML: {e}")))
}

#[pymethods]
impl Scene {
    /// Reads and validates a scene file.
    #[staticmethod]
    fn load(py: Python<'_>, path: PathBuf) -> PyResult<Scene> {
        let file = SceneFile::load(&path).map_err(|e| input_error(py, &e))?;
        Scene::build(py, file, Vec::new())
    }

    /// A scene from a dict with the TOML's keys (`{"camera": {...},
    /// "groom": [{...}], ...}`); relative paths resolve from `base`
    /// (default: the working folder).
    #[staticmethod]
    #[pyo3(signature = (scene, base=None))]
    fn from_dict(py: Python<'_>, scene: &Bound<'_, PyDict>, base: Option<PathBuf>) -> PyResult<Scene> {
        let text = dict_to_toml(py, scene)?;
        let path = base.unwrap_or_else(|| PathBuf::from(".")).join("<dict>.toml");
        let file = SceneFile::parse(&path, text).map_err(|e| input_error(py, &e))?;
        Scene::build(py, file, Vec::new())
    }

    /// Adds strands given as arrays, styled by the keys of a `[[strands]]`
    /// entry (`width`, `root_color`, `scale`, `follow_hairs`, …; `file`
    /// is not given). Returns the scene, so calls chain.
    #[pyo3(signature = (strands, **options))]
    fn add_strands<'py>(
        mut slf: PyRefMut<'py, Self>,
        strands: Py<Strands>,
        options: Option<&Bound<'py, PyDict>>,
    ) -> PyResult<PyRefMut<'py, Self>> {
        let py = slf.py();
        let opts = PyDict::new(py);
        if let Some(o) = options {
            opts.update(o.as_mapping())?;
        }
        if opts.contains("file")? {
            return Err(PyValueError::new_err(
                "add_strands takes no `file`: the arrays are the strands",
            ));
        }
        let i = slf.file.desc.strands.len() + slf.strands.len();
        opts.set_item("file", format!("<arrays {i}>"))?;
        let table = PyDict::new(py);
        table.set_item("strands", PyList::new(py, [opts])?)?;
        let text = dict_to_toml(py, &table)?;
        let added = slf.entry(py, strands, text, i)?;
        let mut all: Vec<(&pelt_strands::Curves, &StrandsDesc)> =
            slf.strands.iter().map(|a| (&a.strands.get().curves, &a.desc)).collect();
        all.push((&added.strands.get().curves, &added.desc));
        let world = World::build_with(&slf.file, &all).map_err(|e| input_error(py, &e))?;
        slf.world = world;
        slf.strands.push(added);
        Ok(slf)
    }

    /// Tiles in the camera's grid: the units `render(tiles=...)` takes.
    #[getter]
    fn tile_count(&self) -> usize {
        self.world.tile_grid().len()
    }

    /// The pixel rectangles `(x0, y0, x1, y1)` (ends exclusive) of tiles.
    fn tile_rects(&self, tiles: Vec<usize>) -> PyResult<Vec<(i32, i32, i32, i32)>> {
        let grid = self.world.tile_grid();
        tiles
            .into_iter()
            .map(|t| {
                if t >= grid.len() {
                    return Err(PyValueError::new_err(format!(
                        "tile {t}: the scene has {} tiles",
                        grid.len()
                    )));
                }
                let r = grid.rect(t);
                Ok((r.x0, r.y0, r.x1, r.y1))
            })
            .collect()
    }

    /// Pickles as the scene file's path and text plus any array strands,
    /// so a scene can be sent to other processes (Dask workers), which
    /// read the files it names at the same paths.
    fn __reduce__<'py>(&self, py: Python<'py>) -> PyResult<(Bound<'py, PyAny>, Bound<'py, PyAny>)> {
        let restore = py.import("pelt._pelt")?.getattr("_scene_restore")?;
        let added: Vec<(Py<Strands>, String)> = self
            .strands
            .iter()
            .map(|a| (a.strands.clone_ref(py), a.entry.clone()))
            .collect();
        let args = (self.file.path.clone(), self.file.source.clone(), added).into_pyobject(py)?;
        Ok((restore, args.into_any()))
    }

    /// Hairs at density 1.
    #[getter]
    fn hairs(&self) -> u64 {
        self.world.hair_count()
    }

    /// Particles at density 1.
    #[getter]
    fn particles(&self) -> u64 {
        self.world.particle_count()
    }

    /// `(width, height)` of the image.
    #[getter]
    fn resolution(&self) -> (u32, u32) {
        (self.world.camera.width, self.world.camera.height)
    }

    fn __repr__(&self) -> String {
        format!("Scene({})", self.file.path.display())
    }
}

/// Every layer of a render, as a `pelt render` EXR holds them.
#[pyclass(module = "pelt._pelt")]
struct Layers {
    inner: CoreLayers,
}

fn rgba<'py>(py: Python<'py>, l: &CoreLayers, px: &[[f32; 4]]) -> Bound<'py, PyArray3<f32>> {
    let flat: Vec<f32> = px.iter().flatten().copied().collect();
    PyArray1::from_vec(py, flat)
        .reshape([l.height as usize, l.width as usize, 4])
        .expect("the layer has width × height pixels")
}

fn plane<'py>(py: Python<'py>, l: &CoreLayers, v: &[f32]) -> Bound<'py, PyArray2<f32>> {
    PyArray1::from_slice(py, v)
        .reshape([l.height as usize, l.width as usize])
        .expect("the layer has width × height pixels")
}

fn parse_model(model: &str) -> PyResult<Model> {
    model
        .parse()
        .map_err(|e: pelt_core::names::UnknownName| PyValueError::new_err(e.to_string()))
}

#[pymethods]
impl Layers {
    /// The final image, premultiplied linear RGBA, (H, W, 4) float32.
    #[getter]
    fn beauty<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray3<f32>> {
        rgba(py, &self.inner, &self.inner.beauty)
    }

    /// The hair layer before renormalization: i_n and α_n, (H, W, 4).
    #[getter]
    fn hair<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray3<f32>> {
        rgba(py, &self.inner, &self.inner.hair)
    }

    /// The opaque surfaces, (H, W, 4).
    #[getter]
    fn surface<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray3<f32>> {
        rgba(py, &self.inner, &self.inner.surface)
    }

    /// The first diagnostic channel: objects composited per pixel, (H, W).
    #[getter]
    fn n<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray2<f32>> {
        plane(py, &self.inner, &self.inner.hair_n)
    }

    /// The second diagnostic channel: mean δα per pixel, (H, W).
    #[getter]
    fn dalpha<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray2<f32>> {
        plane(py, &self.inner, &self.inner.hair_dalpha)
    }

    /// Depth of the nearest opaque surface, (H, W).
    #[getter]
    fn z<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray2<f32>> {
        plane(py, &self.inner, &self.inner.z)
    }

    /// `(width, height)`.
    #[getter]
    fn resolution(&self) -> (u32, u32) {
        (self.inner.width, self.inner.height)
    }

    /// The factor the final image was composed with.
    #[getter]
    fn renormalization_factor(&self) -> f64 {
        self.inner.renormalization_factor
    }

    /// Copies every layer's pixels inside each rectangle `(x0, y0, x1, y1)`
    /// from `other`, a render of the same scene and options (of other
    /// tiles: `render(tiles=...)`, `Scene.tile_rects`).
    fn paste(&mut self, other: &Layers, rects: Vec<(i32, i32, i32, i32)>) -> PyResult<()> {
        for (x0, y0, x1, y1) in rects {
            self.inner
                .paste(&other.inner, pelt_core::coverage::PixelRect { x0, y0, x1, y1 })
                .map_err(PyValueError::new_err)?;
        }
        Ok(())
    }

    /// The EXR file's bytes, as `write` would write them.
    fn to_bytes<'py>(&self, py: Python<'py>) -> Bound<'py, pyo3::types::PyBytes> {
        let bytes = py.detach(|| pelt_io::exr_layers::encode_layers(&self.inner));
        pyo3::types::PyBytes::new(py, &bytes)
    }

    /// Pickles as EXR bytes (lossless, every channel and the metadata).
    fn __reduce__<'py>(&self, py: Python<'py>) -> PyResult<(Bound<'py, PyAny>, Bound<'py, PyAny>)> {
        let restore = py.import("pelt._pelt")?.getattr("_layers_restore")?;
        let args = (self.to_bytes(py),).into_pyobject(py)?;
        Ok((restore, args.into_any()))
    }

    /// A copy composed with factor `rf` and estimator `model` (`paper`,
    /// `repeat`, `pooled` (from its render-time layer when the render made
    /// one for `rf`, else from n and δᾱ), or `fragment` when the render
    /// stored its layer for `rf`; default: the model the layers were
    /// composed with), without
    /// rendering again: the pixels `pelt renormalize` gives.
    #[pyo3(signature = (rf, model=None))]
    fn compose(&self, py: Python<'_>, rf: f64, model: Option<&str>) -> PyResult<Layers> {
        let model = model
            .map(parse_model)
            .transpose()?
            .unwrap_or(self.inner.renormalization_model);
        let mut l = self.inner.clone();
        py.detach(|| l.compose(rf, model))
            .map_err(|e| core_error(py, pelt_core::Error::Compose(e)))?;
        Ok(Layers { inner: l })
    }

    /// Writes the layered OpenEXR file `pelt render` writes (the same
    /// bytes), through a temporary file and a rename.
    fn write(&self, py: Python<'_>, path: PathBuf) -> PyResult<()> {
        py.detach(|| pelt_io::write_layers(&path, &self.inner))
            .map_err(io_error)
    }

    fn __repr__(&self) -> String {
        format!(
            "Layers({}x{}, RF {})",
            self.inner.width, self.inner.height, self.inner.renormalization_factor
        )
    }
}

/// Reads a pelt EXR back into `Layers`.
#[pyfunction]
fn read(py: Python<'_>, path: PathBuf) -> PyResult<Layers> {
    let inner = py
        .detach(|| pelt_io::exr_layers::read_layers(&path))
        .map_err(io_error)?;
    Ok(Layers { inner })
}

/// Renders `scene` and returns its layers. The GIL is released while it
/// runs; `progress(done, total)` is called from time to time, and Ctrl-C
/// (or an exception raised by `progress`) stops it. With `tiles`, only
/// those tiles (of `Scene.tile_count`) are composited, the others left as
/// background, for `Layers.paste` (how `pelt.distributed` splits a frame).
#[pyfunction]
#[pyo3(signature = (scene, renormalize=None, model=None, density=1.0, hiding=None, threads=None, max_memory=None, progress=None, tiles=None))]
#[allow(clippy::too_many_arguments)]
fn render(
    py: Python<'_>,
    scene: &Scene,
    renormalize: Option<f64>,
    model: Option<&str>,
    density: f64,
    hiding: Option<&str>,
    threads: Option<usize>,
    max_memory: Option<f64>,
    progress: Option<Py<PyAny>>,
    tiles: Option<Vec<usize>>,
) -> PyResult<Layers> {
    if let Some(t) = tiles
        .as_ref()
        .and_then(|t| t.iter().find(|&&t| t >= scene.world.tile_grid().len()))
    {
        return Err(PyValueError::new_err(format!(
            "tiles: tile {t}, but the scene has {} tiles",
            scene.world.tile_grid().len()
        )));
    }
    if !(density.is_finite() && density > 0.0) {
        return Err(PyValueError::new_err(format!(
            "density {density}: expected a finite number > 0"
        )));
    }
    if let Some(rf) = renormalize {
        if !(rf.is_finite() && rf >= 1.0) {
            return Err(PyValueError::new_err(format!(
                "renormalize {rf}: expected a finite number >= 1"
            )));
        }
    }
    let model = model.map(parse_model).transpose()?;
    let hiding: Option<Hiding> = hiding
        .map(|h| {
            h.parse()
                .map_err(|e: pelt_core::names::UnknownName| PyValueError::new_err(e.to_string()))
        })
        .transpose()?;
    let world = &scene.world;
    let cancel = AtomicBool::new(false);
    let failure: Mutex<Option<PyErr>> = Mutex::new(None);
    let last = Mutex::new(Instant::now() - Duration::from_secs(1));
    // Runs on render threads: takes the GIL only every 50 ms, to call the
    // user's callback.
    let report = |done: u64, total: u64| {
        let mut t = last.lock().unwrap();
        if t.elapsed() < Duration::from_millis(50) || cancel.load(Ordering::Relaxed) {
            return;
        }
        *t = Instant::now();
        if let Some(cb) = progress.as_ref() {
            Python::attach(|py| {
                if let Err(e) = cb.call1(py, (done, total)) {
                    failure.lock().unwrap().get_or_insert(e);
                    cancel.store(true, Ordering::Relaxed);
                }
            });
        }
    };
    let options = RenderOptions {
        density,
        renormalization_factor: renormalize,
        model,
        hiding,
        max_memory: max_memory.map(|g| (g * (1u64 << 30) as f64) as u64),
        progress: Some(&report),
        cancel: Some(&cancel),
        tiles: tiles.as_deref(),
        ..Default::default()
    };
    // The global pool serves the default thread count (and measured faster
    // than a pool of the same size made here, 4.6 s against 6.2 s on the
    // paper's scene at density 4: not yet understood).
    let threads = threads.filter(|&n| n != rayon::current_num_threads());
    let run = || match threads {
        Some(n) => thread_pool(n)
            .map_err(|e| pelt_core::Error::Input(pelt_core::InputError::file(Path::new("threads"), e)))
            .and_then(|pool| pool.install(|| pelt_core::render(world, &options))),
        None => pelt_core::render(world, &options),
    };
    // The render runs on its own thread; this one, Python's, wakes every
    // 20 ms to let Python see Ctrl-C (signals are only handled on the main
    // thread) and cancels the render when it does.
    let result = py.detach(|| {
        std::thread::scope(|s| {
            let job = s.spawn(run);
            while !job.is_finished() {
                std::thread::sleep(Duration::from_millis(20));
                if let Err(e) = Python::attach(|py| py.check_signals()) {
                    failure.lock().unwrap().get_or_insert(e);
                    cancel.store(true, Ordering::Relaxed);
                }
            }
            job.join().unwrap_or(Err(pelt_core::Error::Interrupted))
        })
    });
    if let Some(e) = failure.lock().unwrap().take() {
        return Err(e);
    }
    let r = result.map_err(|e| core_error(py, e))?;
    Ok(Layers { inner: r.layers })
}

/// The thread pool of `n` threads, made once and kept: a fresh pool per
/// render would start cold threads whose per-thread scratch buffers grow
/// again every time (measured: 33 % slower on the paper's scene).
fn thread_pool(n: usize) -> Result<std::sync::Arc<rayon::ThreadPool>, String> {
    static POOLS: Mutex<Vec<(usize, std::sync::Arc<rayon::ThreadPool>)>> = Mutex::new(Vec::new());
    let mut pools = POOLS.lock().unwrap_or_else(|e| e.into_inner());
    if let Some((_, p)) = pools.iter().find(|(k, _)| *k == n) {
        return Ok(p.clone());
    }
    let pool = std::sync::Arc::new(
        rayon::ThreadPoolBuilder::new()
            .num_threads(n)
            .build()
            .map_err(|e| e.to_string())?,
    );
    pools.push((n, pool.clone()));
    Ok(pool)
}

/// `pelt compare`: `test` against `reference`, as a dict (RMSE, relative
/// luminance per mask, SSIM, sharp and blurred by σ = `blur` pixels).
#[pyfunction]
#[pyo3(signature = (test, reference, blur=2.0))]
fn compare<'py>(py: Python<'py>, test: &Layers, reference: &Layers, blur: f64) -> PyResult<Bound<'py, PyAny>> {
    let c = py
        .detach(|| pelt_analysis::compare::compare(&test.inner, &reference.inner, blur))
        .map_err(|e| PyValueError::new_err(e.to_string()))?;
    let json = serde_json::to_string(&c).map_err(|e| Error::new_err(e.to_string()))?;
    py.import("json")?.call_method1("loads", (json,))
}

#[pymodule]
fn _pelt(m: &Bound<'_, PyModule>) -> PyResult<()> {
    let py = m.py();
    m.add("Error", py.get_type::<Error>())?;
    m.add("InputError", py.get_type::<InputError>())?;
    m.add("LimitError", py.get_type::<LimitError>())?;
    m.add_class::<Strands>()?;
    m.add_class::<Scene>()?;
    m.add_class::<Layers>()?;
    m.add_function(wrap_pyfunction!(render, m)?)?;
    m.add_function(wrap_pyfunction!(read, m)?)?;
    m.add_function(wrap_pyfunction!(compare, m)?)?;
    m.add_function(wrap_pyfunction!(_scene_restore, m)?)?;
    m.add_function(wrap_pyfunction!(_layers_restore, m)?)?;
    m.add("__version__", env!("CARGO_PKG_VERSION"))?;
    Ok(())
}
