//! `spacewarp._native`: the Rust side of the Python package.
//!
//! A `Recipe` is a validated list of deformations (any recipe the command
//! line runs), built once when it is made. Points come in as numpy arrays of
//! shape (n, 3), float64 or float32, in any memory layout (C, Fortran, strided
//! views); they are checked (shape, finiteness, naming the row) before
//! anything is written, and deformed with the GIL released, in parallel on
//! rayon's global pool (which honours `RAYON_NUM_THREADS`) or on a pool of
//! `threads` threads.
//!
//! The pure-Python package (`python/spacewarp/`) builds on these functions:
//! dict and keyword constructors, the PyGeM layer and Dask.

use glam::DVec3;
use numpy::ndarray::{ArrayView2, ArrayViewMut2, Axis};
use numpy::{Element, PyArray2, PyArray3, PyArrayDescrMethods, PyArrayMethods, PyUntypedArray, PyUntypedArrayMethods};
use pyo3::exceptions::{PyTypeError, PyValueError};
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyTuple};
use rayon::prelude::*;
use spacewarp::combine::Compose;
use spacewarp::recipe::Recipe as RecipeData;
use spacewarp::{Deformation, CHUNK};
use std::cell::RefCell;
use std::collections::BTreeMap;
use std::sync::Arc;

fn value_error(e: impl std::fmt::Display) -> PyErr {
    PyValueError::new_err(e.to_string())
}

/// A float type numpy arrays may hold.
trait Real: Element + Copy + Send + Sync + 'static {
    fn to_f64(self) -> f64;
    fn from_f64(v: f64) -> Self;
    /// The slice as points, where the type is f64.
    fn as_points_mut(s: &mut [Self]) -> Option<&mut [DVec3]>;
    /// The slice as f64 values, where the type is f64.
    fn as_f64_mut(s: &mut [Self]) -> Option<&mut [f64]>;
}

impl Real for f64 {
    fn to_f64(self) -> f64 {
        self
    }
    fn from_f64(v: f64) -> Self {
        v
    }
    fn as_points_mut(s: &mut [Self]) -> Option<&mut [DVec3]> {
        bytemuck::try_cast_slice_mut(s).ok()
    }
    fn as_f64_mut(s: &mut [Self]) -> Option<&mut [f64]> {
        Some(s)
    }
}

impl Real for f32 {
    fn to_f64(self) -> f64 {
        f64::from(self)
    }
    #[allow(clippy::cast_possible_truncation)]
    fn from_f64(v: f64) -> Self {
        v as f32
    }
    fn as_points_mut(_: &mut [Self]) -> Option<&mut [DVec3]> {
        None
    }
    fn as_f64_mut(_: &mut [Self]) -> Option<&mut [f64]> {
        None
    }
}

fn row<T: Real>(v: &ArrayView2<T>, i: usize) -> DVec3 {
    DVec3::new(v[[i, 0]].to_f64(), v[[i, 1]].to_f64(), v[[i, 2]].to_f64())
}

/// Whether every value is finite: a fold without early exit, which the
/// compiler vectorises (a short-circuiting `all` is a loop of branches).
fn all_finite<T: Real>(values: &[T]) -> bool {
    values.iter().fold(true, |ok, x| ok & x.to_f64().is_finite())
}

/// The first row of `v` that is not finite.
fn first_non_finite<T: Real>(v: &ArrayView2<T>) -> Option<(usize, DVec3)> {
    if let Some(flat) = v.as_slice() {
        // Contiguous: whole chunks at memory speed, then the row within the first bad one.
        let bad = flat.par_chunks(3 * CHUNK).position_first(|c| !all_finite(c))?;
        let start = bad * CHUNK;
        return (start..(start + CHUNK).min(v.nrows())).map(|i| (i, row(v, i))).find(|(_, p)| !p.is_finite());
    }
    (0..v.nrows()).into_par_iter().map(|i| (i, row(v, i))).find_first(|(_, p)| !p.is_finite())
}

/// Rayon pools of a given size, made once per calling thread: two Python
/// threads asking for one thread each run at once, not one after the other.
fn pool(threads: usize) -> PyResult<Arc<rayon::ThreadPool>> {
    thread_local! {
        static POOLS: RefCell<BTreeMap<usize, Arc<rayon::ThreadPool>>> = const { RefCell::new(BTreeMap::new()) };
    }
    if let Some(p) = POOLS.with(|m| m.borrow().get(&threads).cloned()) {
        return Ok(p);
    }
    let p = Arc::new(
        rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .thread_name(|i| format!("spacewarp-{i}"))
            .build()
            .map_err(value_error)?,
    );
    POOLS.with(|m| m.borrow_mut().insert(threads, p.clone()));
    Ok(p)
}

/// Runs `job` without the GIL, on `threads` threads or rayon's global pool.
fn run<R: Send>(py: Python<'_>, threads: Option<usize>, job: impl FnOnce() -> R + Send) -> PyResult<R> {
    check_threads(threads)?;
    match threads {
        None | Some(0) => Ok(py.detach(job)),
        Some(n) => {
            let p = pool(n)?;
            Ok(py.detach(move || p.install(job)))
        }
    }
}

/// An array of shape (n, 3) and float dtype: the array itself when it is
/// float64 or float32, otherwise converted to float64 (when `convert`).
fn float_array<'py>(obj: &Bound<'py, PyAny>, name: &str, convert: bool) -> PyResult<Bound<'py, PyUntypedArray>> {
    let py = obj.py();
    let arr = match obj.cast::<PyUntypedArray>() {
        Ok(a) if a.dtype().is_equiv_to(&numpy::dtype::<f64>(py)) || a.dtype().is_equiv_to(&numpy::dtype::<f32>(py)) => {
            a.clone()
        }
        Ok(a) if !convert => {
            return Err(PyTypeError::new_err(format!(
                "{name} must be a float64 or float32 array to be deformed in place; it is {}",
                a.dtype()
            )))
        }
        _ if !convert => {
            return Err(PyTypeError::new_err(format!(
                "{name} must be a numpy array to be deformed in place; got {}",
                obj.get_type().name()?
            )))
        }
        _ => {
            // Real numbers only: numpy would drop an imaginary part, read
            // booleans as 0 and 1, and parse strings.
            let np = py.import("numpy")?;
            let a = np.call_method1("asarray", (obj,)).map_err(|e| {
                PyTypeError::new_err(format!("{name} must be an array of numbers of shape (n, 3): {e}"))
            })?;
            let kind: char = a.getattr("dtype")?.getattr("kind")?.extract()?;
            if !matches!(kind, 'f' | 'i' | 'u') {
                let dtype = a.getattr("dtype")?.str()?.to_string();
                return Err(PyTypeError::new_err(format!(
                    "{name} must hold real numbers (float or integer); its dtype is {dtype}"
                )));
            }
            let a = a.call_method1("astype", ("float64",))?;
            a.cast::<PyUntypedArray>()?.clone()
        }
    };
    let arr = if convert && !well_strided(&arr) { packed(&arr)? } else { arr };
    let shape = arr.shape();
    if shape.len() != 2 || shape[1] != 3 {
        let dims: Vec<String> = shape.iter().map(ToString::to_string).collect();
        return Err(value_error(format!(
            "{name} must have shape (n, 3); got ({}{})",
            dims.join(", "),
            if dims.len() == 1 { "," } else { "" }
        )));
    }
    Ok(arr)
}

/// A C-ordered, aligned copy of `arr` (numpy's `require`): an array that is
/// contiguous but not aligned (a block unpickled from a byte buffer, say) is
/// copied too, which `ascontiguousarray` would return as it is.
fn packed<'py>(arr: &Bound<'py, PyUntypedArray>) -> PyResult<Bound<'py, PyUntypedArray>> {
    let np = arr.py().import("numpy")?;
    Ok(np.call_method1("require", (arr, arr.dtype(), ["C", "A"]))?.cast::<PyUntypedArray>()?.clone())
}

/// Whether the array's strides are whole elements and its data aligned, as
/// the ndarray view needs (a column view of a packed structured array is not).
fn well_strided(arr: &Bound<'_, PyUntypedArray>) -> bool {
    let size = arr.dtype().itemsize() as isize;
    let aligned =
        arr.getattr("flags").and_then(|f| f.getattr("aligned")).and_then(|a| a.extract::<bool>()).unwrap_or(false);
    aligned && arr.strides().iter().all(|s| s % size == 0)
}

fn check_finite<T: Real>(v: &ArrayView2<T>, name: &str) -> PyResult<()> {
    match first_non_finite(v) {
        Some((i, p)) => Err(not_finite(name, i, p)),
        None => Ok(()),
    }
}

/// The error of row `i` of the array `name`, `p`, not being finite.
fn not_finite(name: &str, i: usize, p: DVec3) -> PyErr {
    value_error(format!("{name}[{i}] is not finite: ({}, {}, {})", p.x, p.y, p.z))
}

/// A row a deformation could not take: its input is not finite
/// (`output` None), or the deformation sent it to `output`, not finite.
#[derive(Clone, Copy, Debug)]
struct BadRow {
    index: usize,
    output: Option<DVec3>,
}

impl BadRow {
    /// The error, naming the row of `input`.
    fn error<T: Real>(self, input: &ArrayView2<T>) -> PyErr {
        let p = row(input, self.index);
        match self.output {
            None => not_finite("points", self.index, p),
            Some(out) => sent_astray(self.index, p, out),
        }
    }
}

/// The first row of `values` (3 per row, from row `start`) that is not finite.
fn first_bad_row<T: Real>(values: &[T], start: usize) -> Option<BadRow> {
    if all_finite(values) {
        return None;
    }
    let k = values.chunks(3).position(|r| !all_finite(r))?;
    let output = DVec3::new(values[3 * k].to_f64(), values[3 * k + 1].to_f64(), values[3 * k + 2].to_f64());
    Some(BadRow { index: start + k, output: Some(output) })
}

/// Deforms the rows of `input` into the C-ordered `out` (3 values per row);
/// the first row that is not finite, in the input or (unless `keep`) after
/// the deformation, in the output's type. The output is to be discarded then.
fn deform_into<T: Real>(f: &dyn Deformation, input: &ArrayView2<T>, out: &mut [T], keep: bool) -> Option<BadRow> {
    // Each chunk is checked as it is copied, while it is in cache, and again
    // after it is deformed. A float64 chunk is deformed in a buffer that
    // stays in cache, then written out by stores that bypass the caches: a
    // plain store would first read each line of the new array, half again the
    // memory traffic of deforming in place (most of the time of the kernels
    // that memory bounds).
    let contiguous = input.as_slice();
    out.par_chunks_mut(3 * CHUNK)
        .enumerate()
        .map_init(Vec::new, |buf: &mut Vec<T>, (c, o)| {
            let start = c * CHUNK;
            let n = o.len() / 3;
            if let Some(src) = contiguous {
                let src = &src[3 * start..3 * (start + n)];
                if !all_finite(src) {
                    return (start..start + n)
                        .find(|&i| !row(input, i).is_finite())
                        .map(|index| BadRow { index, output: None });
                }
                buf.clear();
                buf.extend_from_slice(src);
                if let Some(points) = T::as_points_mut(buf) {
                    f.apply_chunk(points);
                    if !keep {
                        if let Some(bad) = first_bad_row(buf, start) {
                            return Some(bad);
                        }
                    }
                    match (T::as_f64_mut(o), T::as_f64_mut(buf)) {
                        (Some(o), Some(values)) => spacewarp::math::simd::stream_copy(o, values),
                        _ => o.copy_from_slice(buf),
                    }
                    return None;
                }
            }
            let mut points: Vec<DVec3> = (start..start + n).map(|i| row(input, i)).collect();
            if let Some(k) = points.iter().position(|p| !p.is_finite()) {
                return Some(BadRow { index: start + k, output: None });
            }
            f.apply_chunk(&mut points);
            for (k, p) in points.iter().enumerate() {
                o[3 * k] = T::from_f64(p.x);
                o[3 * k + 1] = T::from_f64(p.y);
                o[3 * k + 2] = T::from_f64(p.z);
            }
            // Checked in the output's type: a finite f64 may round to an infinite f32.
            if keep {
                None
            } else {
                first_bad_row(o, start)
            }
        })
        .flatten()
        .min_by_key(|b| b.index)
}

/// Deforms the rows of `view` in place, in any layout.
fn deform_in_place<T: Real>(f: &dyn Deformation, mut view: ArrayViewMut2<T>) {
    if let Some(s) = view.as_slice_mut() {
        if T::as_points_mut(s).is_some() {
            s.par_chunks_mut(3 * CHUNK).for_each(|c| {
                if let Some(points) = T::as_points_mut(c) {
                    f.apply_chunk(points);
                }
            });
            return;
        }
    }
    view.axis_chunks_iter_mut(Axis(0), CHUNK).into_par_iter().for_each(|mut chunk| {
        let mut buf: Vec<DVec3> = (0..chunk.nrows()).map(|i| row(&chunk.view(), i)).collect();
        f.apply_chunk(&mut buf);
        for (k, p) in buf.iter().enumerate() {
            chunk[[k, 0]] = T::from_f64(p.x);
            chunk[[k, 1]] = T::from_f64(p.y);
            chunk[[k, 2]] = T::from_f64(p.z);
        }
    });
}

/// Writes C-ordered rows (3 values each) into `view`, in any layout.
fn write_rows<T: Real>(values: &[T], mut view: ArrayViewMut2<T>) {
    if let Some(s) = view.as_slice_mut() {
        s.par_chunks_mut(3 * CHUNK).zip(values.par_chunks(3 * CHUNK)).for_each(|(d, v)| d.copy_from_slice(v));
        return;
    }
    view.axis_chunks_iter_mut(Axis(0), CHUNK).into_par_iter().enumerate().for_each(|(c, mut chunk)| {
        for k in 0..chunk.nrows() {
            for a in 0..3 {
                chunk[[k, a]] = values[3 * (c * CHUNK + k) + a];
            }
        }
    });
}

fn to_points<T: Real>(v: &ArrayView2<T>) -> Vec<DVec3> {
    (0..v.nrows()).into_par_iter().map(|i| row(v, i)).collect()
}

fn points_array<'py, T: Real>(py: Python<'py>, points: &[DVec3]) -> Bound<'py, PyArray2<T>> {
    let flat: Vec<T> = points.iter().flat_map(|p| [T::from_f64(p.x), T::from_f64(p.y), T::from_f64(p.z)]).collect();
    numpy::ndarray::Array2::from_shape_vec((points.len(), 3), flat)
        .map(|a| PyArray2::from_owned_array(py, a))
        .unwrap_or_else(|_| PyArray2::zeros(py, [0, 3], false))
}

/// A validated recipe: one deformation, or several applied in order.
#[pyclass(module = "spacewarp._native", frozen)]
struct Recipe {
    data: RecipeData,
    /// The inverse of the recipe instead of the recipe.
    inverse: bool,
    /// The space deformation, when the recipe has no surface kind.
    space: Option<Arc<Compose>>,
}

impl Recipe {
    fn make(data: RecipeData, inverse: bool) -> PyResult<Self> {
        // Validates every entry, surface kinds included, in the recipe's
        // order. A forward recipe of space deformations is built once:
        // building is the validation, and an entry's build may be a large
        // solve (an RBF of 10⁴ control points).
        let forward = !inverse && !data.needs_surface();
        if !forward {
            data.stages().map_err(value_error)?;
        }
        let space = if data.needs_surface() {
            None
        } else if inverse {
            Some(Arc::new(data.build_inverse().map_err(value_error)?))
        } else {
            Some(Arc::new(data.build().map_err(value_error)?))
        };
        Ok(Self { data, inverse, space })
    }

    /// Refuses a recipe that is not linear in its parameters, or an inverse.
    fn linear(&self, f: &Compose) -> PyResult<()> {
        if self.inverse || f.as_linear().is_none() {
            return Err(value_error(
                "sensitivities are exact for a recipe of one entry linear in its parameters (ffd with either basis, rbf, idw, dmffd without repair); \
                 this recipe is not",
            ));
        }
        Ok(())
    }

    /// `op(W, points, other)` for jvp and vjp, `other` named in errors.
    fn product<'py>(
        &self,
        py: Python<'py>,
        points: &Bound<'py, PyAny>,
        (other, name): (&Bound<'py, PyAny>, &str),
        threads: Option<usize>,
        op: Product,
    ) -> PyResult<Bound<'py, PyArray2<f64>>> {
        check_threads(threads)?;
        let f = self.space()?;
        self.linear(&f)?;
        let points = read_points(points, "points")?;
        let other = read_points(other, name)?;
        let out = run(py, threads, || f.as_linear().map(|l| op(l, &points, &other)))?
            .ok_or_else(|| value_error("the recipe is not linear in its parameters"))?
            .map_err(|e| value_error(format!("{name}: {e}")))?;
        Ok(points_array::<f64>(py, &out))
    }

    fn space(&self) -> PyResult<Arc<Compose>> {
        self.space.clone().ok_or_else(|| {
            let kind = self.data.deform.iter().find(|s| s.is_surface()).map_or("a surface kind", |s| s.kind());
            value_error(format!(
                "`{kind}` moves a surface's vertices and needs its faces: use spacewarp.deform_mesh(recipe, vertices, faces)"
            ))
        })
    }
}

/// A dict from field paths to numbers, in its order.
fn field_values(d: &Bound<'_, PyDict>) -> PyResult<Vec<(String, f64)>> {
    d.iter().map(|(k, v)| Ok((k.extract::<String>()?, v.extract::<f64>()?))).collect()
}

/// The pairs as the library takes them.
fn as_refs(pairs: &[(String, f64)]) -> Vec<(&str, f64)> {
    pairs.iter().map(|(p, v)| (p.as_str(), *v)).collect()
}

/// jvp or vjp: (W, points, the other array) to the product.
type Product = fn(&dyn spacewarp::Linear, &[DVec3], &[DVec3]) -> Result<Vec<DVec3>, String>;

/// The most threads a call may ask for, per hardware thread of the machine.
const THREADS_PER_CPU: usize = 4;

fn check_threads(threads: Option<usize>) -> PyResult<()> {
    let cpus = std::thread::available_parallelism().map_or(1, std::num::NonZeroUsize::get);
    match threads {
        Some(0) => Err(value_error("threads must be at least 1")),
        Some(n) if n > THREADS_PER_CPU * cpus => Err(value_error(format!(
            "threads = {n} is more than {THREADS_PER_CPU} per hardware thread of this machine ({cpus}): at most {}",
            THREADS_PER_CPU * cpus
        ))),
        _ => Ok(()),
    }
}

/// What a call does with a point the deformation sends to a non-finite
/// position: refuse the call (`"raise"`, the default) or return it (`"keep"`).
fn keep_nonfinite(nonfinite: &str) -> PyResult<bool> {
    match nonfinite {
        "raise" => Ok(false),
        "keep" => Ok(true),
        other => Err(value_error(format!("nonfinite must be \"raise\" or \"keep\", got {other:?}"))),
    }
}

/// The library's error for point `index` (at `input`) sent to `output`.
fn sent_astray(index: usize, input: DVec3, output: DVec3) -> PyErr {
    value_error(spacewarp::NonFinite { index, input, output })
}

macro_rules! with_real {
    ($arr:expr, $t:ident => $body:expr) => {{
        let arr = $arr;
        if let Ok(a) = arr.cast::<PyArray2<f64>>() {
            type $t = f64;
            let a = a.clone();
            $body(a)
        } else {
            let a = arr.cast::<PyArray2<f32>>()?.clone();
            type $t = f32;
            $body(a)
        }
    }};
}

/// An (n, 3) array of any float layout as checked points, named `name` in errors.
fn read_points(obj: &Bound<'_, PyAny>, name: &str) -> PyResult<Vec<DVec3>> {
    let arr = float_array(obj, name, true)?;
    with_real!(arr, T => |a: Bound<'_, PyArray2<T>>| -> PyResult<Vec<DVec3>> {
        let ro = a.readonly();
        let view = ro.as_array();
        check_finite(&view, name)?;
        Ok(to_points(&view))
    })
}

#[pymethods]
impl Recipe {
    /// A recipe from TOML text (the command line's format).
    #[staticmethod]
    fn from_toml(text: &str) -> PyResult<Self> {
        Self::make(RecipeData::from_toml(text).map_err(|e| value_error(e.to_string().trim_end()))?, false)
    }

    /// A recipe from JSON text of the same structure.
    #[staticmethod]
    fn from_json(text: &str) -> PyResult<Self> {
        Self::make(parse_json(text)?, false)
    }

    /// A recipe from a dict: `{"deform": [...], "adaptive": {...}}`, or one
    /// entry `{"kind": ..., ...}`; numpy arrays and scalars are taken as lists
    /// and numbers.
    #[staticmethod]
    fn from_dict(d: &Bound<'_, PyAny>) -> PyResult<Self> {
        let py = d.py();
        let abc = py.import("collections.abc")?;
        if !d.is_instance(&abc.getattr("Mapping")?)? {
            return Err(PyTypeError::new_err(format!("a recipe is a dict, got {}", d.get_type().name()?)));
        }
        let numpy_generic = py.import("numpy")?.getattr("generic")?;
        let plain = Plain { mapping: abc.getattr("Mapping")?, numpy_generic };
        let value = if d.contains("kind")? {
            serde_json::json!({ "deform": [plain.value(d, &Field::Root("deform[0]"))?] })
        } else {
            plain.value(d, &Field::Root(""))?
        };
        Self::make(deserialize_recipe(value)?, false)
    }

    /// The recipe as a dict (`from_dict` gives it back).
    fn to_dict<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        py.import("json")?.call_method1("loads", (self.to_json()?,))
    }

    /// The control structures every entry draws: dicts with `role`
    /// (reference, deformed, tool or anchor), `shape`, `label` (the recipe
    /// field), the shape's fields, and `segments`, a (k, 2, 3) array of the
    /// lines that draw it.
    fn handles<'py>(&self, py: Python<'py>) -> PyResult<Vec<Bound<'py, PyAny>>> {
        let json = py.import("json")?;
        self.data
            .handles()
            .iter()
            .map(|h| {
                let d = json.call_method1("loads", (handle_json(h).to_string(),))?;
                let segs = h.segments();
                let flat: Vec<f64> = segs.iter().flat_map(|[a, b]| [a.x, a.y, a.z, b.x, b.y, b.z]).collect();
                let arr = numpy::ndarray::Array3::from_shape_vec((segs.len(), 2, 3), flat).map_err(value_error)?;
                d.set_item("segments", numpy::PyArray3::from_owned_array(py, arr))?;
                Ok(d)
            })
            .collect()
    }

    /// A recipe file, with the mesh tools and `.prm` files it names.
    #[staticmethod]
    fn load(path: std::path::PathBuf) -> PyResult<Self> {
        Self::make(spacewarp_mesh::run::read_recipe(&path).map_err(value_error)?, false)
    }

    /// The recipes' entries one after the other.
    #[staticmethod]
    fn compose(parts: Vec<PyRef<'_, Recipe>>) -> PyResult<Self> {
        if parts.iter().any(|p| p.inverse) {
            return Err(value_error("an inverse cannot be composed: compose the recipe, then take its inverse"));
        }
        let deform = parts.iter().flat_map(|p| p.data.deform.iter().cloned()).collect();
        Self::make(RecipeData { deform, ..RecipeData::default() }, false)
    }

    /// The weights matrix W of a recipe linear in its parameters (see
    /// `sensitivity`), as compressed rows: (indptr, indices, values, rows, cols).
    #[pyo3(signature = (points, threads = None))]
    fn _sensitivity_csr<'py>(
        &self,
        py: Python<'py>,
        points: &Bound<'py, PyAny>,
        threads: Option<usize>,
    ) -> PyResult<Bound<'py, PyTuple>> {
        check_threads(threads)?;
        let f = self.space()?;
        let points = read_points(points, "points")?;
        self.linear(&f)?;
        let w = run(py, threads, || f.as_linear().map(|l| spacewarp::sensitivity::weights_matrix(l, &points)))?
            .ok_or_else(|| value_error("the recipe is not linear in its parameters"))?;
        let indptr = numpy::PyArray1::from_vec(py, w.indptr.iter().map(|&v| v as i64).collect()).into_any();
        let indices = numpy::PyArray1::from_vec(py, w.indices.iter().map(|&v| v as i32).collect()).into_any();
        let values = numpy::PyArray1::from_vec(py, w.values).into_any();
        let rows = w.rows.into_pyobject(py)?.into_any();
        let cols = w.cols.into_pyobject(py)?.into_any();
        PyTuple::new(py, [indptr, indices, values, rows, cols])
    }

    /// W·delta without forming W: the first-order motion of each point when
    /// the parameters change by `delta` (an (m, 3) array, one row per parameter).
    #[pyo3(signature = (points, delta, threads = None))]
    fn jvp<'py>(
        &self,
        py: Python<'py>,
        points: &Bound<'py, PyAny>,
        delta: &Bound<'py, PyAny>,
        threads: Option<usize>,
    ) -> PyResult<Bound<'py, PyArray2<f64>>> {
        self.product(py, points, (delta, "delta"), threads, spacewarp::sensitivity::jvp)
    }

    /// Wᵀ·g without forming W: the gradient in the parameters (an (m, 3)
    /// array) of an objective whose gradient in the deformed points is `g`.
    #[pyo3(signature = (points, g, threads = None))]
    fn vjp<'py>(
        &self,
        py: Python<'py>,
        points: &Bound<'py, PyAny>,
        g: &Bound<'py, PyAny>,
        threads: Option<usize>,
    ) -> PyResult<Bound<'py, PyArray2<f64>>> {
        self.product(py, points, (g, "g"), threads, spacewarp::sensitivity::vjp)
    }

    /// Every numeric field of the recipe's entries, as a dict from its path
    /// (`"deform[0].angle_deg"`, `"deform[1].moved[2][3]"`) to its value: the
    /// design variables that `tangent` differentiates in and `with_fields` sets.
    fn fields<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let d = PyDict::new(py);
        for f in self.data.fields().map_err(value_error)? {
            d.set_item(f.path, f.value)?;
        }
        Ok(d)
    }

    /// A new recipe with the fields named by `values` (a dict from path to
    /// number, paths as `fields` names them) set, validated as it is built.
    fn with_fields(&self, values: &Bound<'_, PyDict>) -> PyResult<Self> {
        let pairs = field_values(values)?;
        Self::make(self.data.with_fields(&as_refs(&pairs)).map_err(value_error)?, self.inverse)
    }

    /// The forward-mode product: the first-order motion of each deformed
    /// point, an (n, 3) array, when the recipe's fields move along
    /// `direction` (a field's path for a unit move of it, or a dict from
    /// paths to their rates). It works for every kind of space deformation
    /// (Richardson-extrapolated central differences of the recipe rebuilt
    /// at nearby values; see `spacewarp.sensitivity` for the exact matrix
    /// of the linear kinds).
    #[pyo3(signature = (points, direction, threads = None))]
    fn tangent<'py>(
        &self,
        py: Python<'py>,
        points: &Bound<'py, PyAny>,
        direction: &Bound<'py, PyAny>,
        threads: Option<usize>,
    ) -> PyResult<Bound<'py, PyArray2<f64>>> {
        check_threads(threads)?;
        if self.inverse {
            return Err(value_error("the tangent is of a recipe, not of its inverse"));
        }
        let pairs: Vec<(String, f64)> = match direction.extract::<String>() {
            Ok(path) => vec![(path, 1.0)],
            Err(_) => field_values(
                direction
                    .cast::<PyDict>()
                    .map_err(|_| value_error("direction must be a field's path or a dict from paths to numbers"))?,
            )?,
        };
        let points = read_points(points, "points")?;
        let refs = as_refs(&pairs);
        let t = run(py, threads, || self.data.tangent(&points, &refs))?.map_err(value_error)?;
        Ok(points_array::<f64>(py, &t))
    }

    /// The number of 3-vector parameters of a recipe linear in them (the
    /// columns of `sensitivity`), or None.
    #[getter]
    fn parameter_count(&self) -> Option<usize> {
        self.space.as_ref().and_then(|f| f.as_linear().map(|l| l.parameter_count()))
    }

    /// f(points): a new (n, 3) array of the same float type (float64 for
    /// other real input). A point the deformation sends to a non-finite
    /// position raises ValueError naming it, unless `nonfinite="keep"`.
    #[pyo3(signature = (points, threads = None, nonfinite = "raise"))]
    fn apply<'py>(
        &self,
        py: Python<'py>,
        points: &Bound<'py, PyAny>,
        threads: Option<usize>,
        nonfinite: &str,
    ) -> PyResult<Bound<'py, PyAny>> {
        check_threads(threads)?;
        let keep = keep_nonfinite(nonfinite)?;
        let f = self.space()?;
        let arr = float_array(points, "points", true)?;
        with_real!(arr, T => |a: Bound<'py, PyArray2<T>>| -> PyResult<Bound<'py, PyAny>> {
            let ro = a.readonly();
            let view = ro.as_array();
            // numpy.empty, not zeros: every value is written below, and memory
            // that malloc hands back is not zeroed (nor faulted in) again.
            let out = py
                .import("numpy")?
                .call_method1("empty", ((view.nrows(), 3), numpy::dtype::<T>(py)))?
                .cast_into::<PyArray2<T>>()?;
            let bad = {
                let mut rw = out.readwrite();
                let slice = rw.as_slice_mut().map_err(value_error)?;
                run(py, threads, || deform_into(&*f, &view, slice, keep))?
            };
            if let Some(bad) = bad {
                return Err(bad.error(&view));
            }
            Ok(out.into_any())
        })
    }

    /// Deforms `points` in place (a writeable float64 or float32 array of
    /// shape (n, 3), any layout); nothing is changed when an error is raised,
    /// a point sent to a non-finite position included (unless
    /// `nonfinite="keep"`, which also deforms in place without a buffer).
    #[pyo3(signature = (points, threads = None, nonfinite = "raise"))]
    fn apply_inplace<'py>(
        &self,
        py: Python<'py>,
        points: &Bound<'py, PyAny>,
        threads: Option<usize>,
        nonfinite: &str,
    ) -> PyResult<()> {
        check_threads(threads)?;
        let keep = keep_nonfinite(nonfinite)?;
        let f = self.space()?;
        let arr = float_array(points, "points", false)?;
        if !well_strided(&arr) {
            // Deformed in a packed copy, then written back through numpy.
            let copy = packed(&arr)?;
            self.apply_inplace(py, &copy, threads, nonfinite)?;
            arr.set_item(py.Ellipsis(), copy)?;
            return Ok(());
        }
        with_real!(arr, T => |a: Bound<'py, PyArray2<T>>| -> PyResult<()> {
            let mut rw = a.try_readwrite().map_err(|e| {
                value_error(format!("points cannot be deformed in place: {e} (is it a read-only array or view?)"))
            })?;
            let view = rw.as_array_mut();
            // Checked, then deformed, without the GIL and on the threads asked
            // for: into a buffer, written back when every row is finite.
            let bad = run(py, threads, || -> Option<(usize, DVec3, Option<DVec3>)> {
                if keep {
                    let bad = first_non_finite(&view.view());
                    if bad.is_none() {
                        deform_in_place(&*f, view);
                    }
                    return bad.map(|(index, p)| (index, p, None));
                }
                let mut out = vec![T::from_f64(0.0); 3 * view.nrows()];
                if let Some(bad) = deform_into(&*f, &view.view(), &mut out, false) {
                    return Some((bad.index, row(&view.view(), bad.index), bad.output));
                }
                write_rows(&out, view);
                None
            })?;
            match bad {
                None => Ok(()),
                Some((index, p, None)) => Err(not_finite("points", index, p)),
                Some((index, p, Some(out))) => Err(sent_astray(index, p, out)),
            }
        })
    }

    /// J(f, p) at every point: an (n, 3, 3) array, J[i, r, c] = ∂f_r/∂x_c.
    /// A Jacobian that is not finite raises ValueError naming its point,
    /// unless `nonfinite="keep"`.
    #[pyo3(signature = (points, threads = None, nonfinite = "raise"))]
    fn jacobian<'py>(
        &self,
        py: Python<'py>,
        points: &Bound<'py, PyAny>,
        threads: Option<usize>,
        nonfinite: &str,
    ) -> PyResult<Bound<'py, PyAny>> {
        check_threads(threads)?;
        let keep = keep_nonfinite(nonfinite)?;
        let f = self.space()?;
        let arr = float_array(points, "points", true)?;
        with_real!(arr, T => |a: Bound<'py, PyArray2<T>>| -> PyResult<Bound<'py, PyAny>> {
            let ro = a.readonly();
            let view = ro.as_array();
            check_finite(&view, "points")?;
            let out = PyArray3::<T>::zeros(py, [view.nrows(), 3, 3], false);
            let bad = {
                let mut rw = out.readwrite();
                let slice = rw.as_slice_mut().map_err(value_error)?;
                run(py, threads, || {
                    slice
                        .par_chunks_mut(9)
                        .enumerate()
                        .filter_map(|(i, o)| {
                            let m = f.jacobian(row(&view, i));
                            for r in 0..3 {
                                for c in 0..3 {
                                    o[3 * r + c] = T::from_f64(m.col(c)[r]);
                                }
                            }
                            (!keep && !all_finite(o)).then_some(i)
                        })
                        .min()
                })?
            };
            if let Some(i) = bad {
                let p = row(&view, i);
                return Err(value_error(format!(
                    "the Jacobian at point {i} (counted from 0), at [{}, {}, {}], is not finite",
                    p.x, p.y, p.z
                )));
            }
            Ok(out.into_any())
        })
    }

    /// (f(points), the deformed unit normals by eq. 2): two new arrays. A
    /// point or normal that is not finite after the deformation raises
    /// ValueError naming the point, unless `nonfinite="keep"`.
    #[pyo3(signature = (points, normals, threads = None, nonfinite = "raise"))]
    fn apply_with_normals<'py>(
        &self,
        py: Python<'py>,
        points: &Bound<'py, PyAny>,
        normals: &Bound<'py, PyAny>,
        threads: Option<usize>,
        nonfinite: &str,
    ) -> PyResult<Bound<'py, PyTuple>> {
        check_threads(threads)?;
        let keep = keep_nonfinite(nonfinite)?;
        let f = self.space()?;
        let given = read_points(points, "points")?;
        let mut ps = given.clone();
        let mut ns = read_points(normals, "normals")?;
        if ps.len() != ns.len() {
            return Err(value_error(format!(
                "{} points but {} normals: give one normal per point",
                ps.len(),
                ns.len()
            )));
        }
        run(py, threads, || f.apply_slice_with_normals(&mut ps, &mut ns))?.map_err(value_error)?;
        if !keep {
            if let Some(i) = spacewarp::first_non_finite(&ps) {
                return Err(sent_astray(i, given[i], ps[i]));
            }
            if let Some(i) = spacewarp::first_non_finite(&ns) {
                let p = given[i];
                return Err(value_error(format!(
                    "the deformed normal at point {i} (counted from 0), at [{}, {}, {}], is not finite",
                    p.x, p.y, p.z
                )));
            }
        }
        let f32_in = points.cast::<PyUntypedArray>().is_ok_and(|a| a.dtype().is_equiv_to(&numpy::dtype::<f32>(py)));
        let out = if f32_in {
            (points_array::<f32>(py, &ps).into_any(), points_array::<f32>(py, &ns).into_any())
        } else {
            (points_array::<f64>(py, &ps).into_any(), points_array::<f64>(py, &ns).into_any())
        };
        PyTuple::new(py, [out.0, out.1])
    }

    /// The positions after every step, in order: one (n, 3) float64 array per
    /// step of a stepped entry (sweepers, repaired DMFFD, …) and per other
    /// entry; the last is `apply(points)`. A point sent to a non-finite
    /// position raises ValueError naming it, unless `nonfinite="keep"`.
    #[pyo3(signature = (points, threads = None, nonfinite = "raise"))]
    fn apply_steps<'py>(
        &self,
        py: Python<'py>,
        points: &Bound<'py, PyAny>,
        threads: Option<usize>,
        nonfinite: &str,
    ) -> PyResult<Vec<Bound<'py, PyArray2<f64>>>> {
        check_threads(threads)?;
        let keep = keep_nonfinite(nonfinite)?;
        let f = self.space()?;
        let start = read_points(points, "points")?;
        let frames = run(py, threads, move || {
            let mut current = start.clone();
            let mut frames = Vec::new();
            let mut step = |d: &dyn Deformation, frames: &mut Vec<Vec<DVec3>>| {
                d.apply_slice(&mut current);
                if !keep {
                    if let Some(i) = spacewarp::first_non_finite(&current) {
                        return Err(spacewarp::NonFinite { index: i, input: start[i], output: current[i] });
                    }
                }
                frames.push(current.clone());
                Ok(())
            };
            for part in f.parts() {
                match part.as_stepped() {
                    Some(st) => {
                        for k in 0..st.step_count() {
                            if let Some(d) = st.step(k) {
                                step(d, &mut frames)?;
                            }
                        }
                    }
                    None => step(part.as_ref(), &mut frames)?,
                }
            }
            Ok::<_, spacewarp::NonFinite>(frames)
        })?
        .map_err(value_error)?;
        Ok(frames.iter().map(|f| points_array::<f64>(py, f)).collect())
    }

    /// The number of arrays [`Self::apply_steps`] returns.
    #[getter]
    fn step_count(&self) -> PyResult<usize> {
        Ok(self.space()?.parts().iter().map(|p| p.as_stepped().map_or(1, |s| s.step_count())).sum())
    }

    /// The inverse, where every entry has one (applied last entry first).
    fn inverse(&self) -> PyResult<Self> {
        Self::make(self.data.clone(), !self.inverse)
    }

    /// A box outside which the recipe is the identity, as a (2, 3) array
    /// [min, max]; None when it moves all of space.
    fn support<'py>(&self, py: Python<'py>) -> PyResult<Option<Bound<'py, PyArray2<f64>>>> {
        Ok(self.space()?.support().map(|b| points_array::<f64>(py, &[b.min(), b.max()])))
    }

    /// The recipe as TOML text.
    fn to_toml(&self) -> PyResult<String> {
        self.data.to_toml().map_err(value_error)
    }

    /// The recipe as JSON text.
    fn to_json(&self) -> PyResult<String> {
        serde_json::to_string(&self.data).map_err(value_error)
    }

    /// The kinds of the entries, in order.
    #[getter]
    fn kinds(&self) -> Vec<&'static str> {
        self.data.deform.iter().map(|s| s.kind()).collect()
    }

    /// The solved weights of a recipe that is one `rbf` entry, in PyGeM's
    /// layout: an (n + 4, 3) array of the kernel weights W_i, the constant c,
    /// then the rows of Qᵀ (f(x) = Σ W_i φ(‖x − X_i‖) + c + x Qᵀ).
    fn _rbf_weights<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray2<f64>>> {
        let [spacewarp::recipe::Spec::Rbf(spec)] = self.data.deform.as_slice() else {
            return Err(value_error("the weights are those of a recipe of one `rbf` entry"));
        };
        let rbf = spec.technique().map_err(value_error)?;
        let (c, linear) = rbf.affine();
        let mut rows = rbf.weights().to_vec();
        rows.push(c);
        rows.extend([linear.x_axis, linear.y_axis, linear.z_axis]);
        Ok(points_array::<f64>(py, &rows))
    }

    /// Whether this is the inverse of its recipe.
    #[getter]
    fn is_inverse(&self) -> bool {
        self.inverse
    }

    /// Whether the recipe has a surface kind (SFD), which needs a mesh.
    #[getter]
    fn needs_surface(&self) -> bool {
        self.data.needs_surface()
    }

    fn __len__(&self) -> usize {
        self.data.deform.len()
    }

    fn __eq__(&self, other: &Bound<'_, PyAny>) -> bool {
        other.cast::<Recipe>().is_ok_and(|o| o.get().data == self.data && o.get().inverse == self.inverse)
    }

    fn __repr__(&self) -> String {
        format!("spacewarp.Recipe({}{})", self.kinds().join(", "), if self.inverse { ", inverse" } else { "" })
    }

    fn __reduce__<'py>(slf: &Bound<'py, Self>) -> PyResult<Bound<'py, PyTuple>> {
        let py = slf.py();
        let make = py.import("spacewarp._native")?.getattr("_recipe_from_state")?;
        let r = slf.get();
        let state = PyTuple::new(
            py,
            [r.to_json()?.into_pyobject(py)?.into_any(), r.inverse.into_pyobject(py)?.to_owned().into_any()],
        )?;
        PyTuple::new(py, [make, state.into_any()])
    }
}

fn vec3(p: DVec3) -> serde_json::Value {
    serde_json::json!([p.x, p.y, p.z])
}

fn handle_json(h: &spacewarp::handle::Handle) -> serde_json::Value {
    use serde_json::json;
    use spacewarp::handle::{Role, Shape};
    let role = match h.role {
        Role::Reference => "reference",
        Role::Deformed => "deformed",
        Role::Tool => "tool",
        Role::Anchor => "anchor",
    };
    let (shape, fields) = match &h.shape {
        Shape::Point(p) => ("point", json!({ "point": vec3(*p) })),
        Shape::Arrow { from, to } => ("arrow", json!({ "from": vec3(*from), "to": vec3(*to) })),
        Shape::Polyline(ps) => ("polyline", json!({ "points": ps.iter().map(|p| vec3(*p)).collect::<Vec<_>>() })),
        Shape::Segments(_) => ("segments", json!({})),
        Shape::Lattice { points, counts } => {
            ("lattice", json!({ "points": points.iter().map(|p| vec3(*p)).collect::<Vec<_>>(), "counts": counts }))
        }
        Shape::Box { origin, edges } => ("box", json!({ "origin": vec3(*origin), "edges": edges.map(vec3) })),
        Shape::Ball { center, radius } => ("ball", json!({ "center": vec3(*center), "radius": radius })),
        Shape::Ellipsoid { center, axes } => ("ellipsoid", json!({ "center": vec3(*center), "axes": axes.map(vec3) })),
        Shape::Circle { center, normal, radius } => {
            ("circle", json!({ "center": vec3(*center), "normal": vec3(*normal), "radius": radius }))
        }
        Shape::Frame { origin, axes } => ("frame", json!({ "origin": vec3(*origin), "axes": axes.map(vec3) })),
        Shape::Plane { point, normal, size } => {
            ("plane", json!({ "point": vec3(*point), "normal": vec3(*normal), "size": size }))
        }
        Shape::Mesh { vertices, faces } => {
            ("mesh", json!({ "vertices": vertices.iter().map(|p| vec3(*p)).collect::<Vec<_>>(), "faces": faces }))
        }
    };
    let mut v = fields;
    v["role"] = json!(role);
    v["shape"] = json!(shape);
    v["label"] = json!(h.label);
    v
}

/// A recipe from JSON, errors naming the field (`deform[0].axis: …`).
fn parse_json(text: &str) -> PyResult<RecipeData> {
    deserialize_recipe(&mut serde_json::Deserializer::from_str(text))
}

/// A recipe read by serde from `de` (JSON text or a JSON value); an error
/// names the field.
fn deserialize_recipe<'de, D: serde::Deserializer<'de>>(de: D) -> PyResult<RecipeData>
where
    D::Error: std::fmt::Display,
{
    serde_path_to_error::deserialize(de).map_err(|e| {
        let path = e.path().to_string();
        let inner = e.into_inner().to_string();
        // serde_json appends the position in the JSON text, which the user never wrote.
        let message = inner.split(" at line ").next().unwrap_or(&inner).to_string();
        value_error(if path == "." { message } else { format!("{path}: {message}") })
    })
}

/// Python recipe values as JSON values, without going through text (a
/// float's decimal text costs about a microsecond in Python, a large lattice
/// or RBF many milliseconds): dicts and other mappings, lists, tuples,
/// strings, booleans, integers, floats, None, numpy arrays and scalars. A
/// number that is not finite raises ValueError naming its field.
struct Plain<'py> {
    mapping: Bound<'py, PyAny>,
    numpy_generic: Bound<'py, PyAny>,
}

/// Where a value is in the recipe, written out only for an error:
/// `deform[0].deformed[4][2]`.
#[derive(Clone, Copy)]
enum Field<'a> {
    Root(&'a str),
    Key(&'a Field<'a>, &'a str),
    Index(&'a Field<'a>, usize),
}

impl std::fmt::Display for Field<'_> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Field::Root("") => write!(f, "value"),
            Field::Root(name) => write!(f, "{name}"),
            Field::Key(Field::Root(""), key) => write!(f, "{key}"),
            Field::Key(parent, key) => write!(f, "{parent}.{key}"),
            Field::Index(parent, i) => write!(f, "{parent}[{i}]"),
        }
    }
}

impl<'py> Plain<'py> {
    fn value(&self, v: &Bound<'py, PyAny>, at: &Field<'_>) -> PyResult<serde_json::Value> {
        use pyo3::types::{PyBool, PyFloat, PyInt, PyList, PyString};
        use serde_json::Value;
        if v.is_none() {
            return Ok(Value::Null);
        }
        if let Ok(b) = v.cast::<PyBool>() {
            return Ok(Value::Bool(b.is_true()));
        }
        if let Ok(f) = v.cast::<PyFloat>() {
            return finite(f.value(), at);
        }
        if v.cast::<PyInt>().is_ok() {
            if let Ok(i) = v.extract::<i64>() {
                return Ok(Value::from(i));
            }
            if let Ok(u) = v.extract::<u64>() {
                return Ok(Value::from(u));
            }
            return finite(v.extract::<f64>()?, at);
        }
        if let Ok(t) = v.cast::<PyString>() {
            return Ok(Value::String(t.to_str()?.to_owned()));
        }
        if let Ok(a) = v.cast::<numpy::PyArrayDyn<f64>>() {
            let ro = a.readonly();
            return array_value(&ro.as_array(), at);
        }
        if v.cast::<PyUntypedArray>().is_ok() {
            return self.value(&v.call_method0("tolist")?, at);
        }
        if v.is_instance(&self.numpy_generic)? {
            return self.value(&v.call_method0("item")?, at);
        }
        if let Ok(d) = v.cast::<PyDict>() {
            return self.object(d.iter(), at);
        }
        if v.cast::<PyList>().is_ok() || v.cast::<PyTuple>().is_ok() {
            let items: PyResult<Vec<Value>> =
                v.try_iter()?.enumerate().map(|(i, x)| self.value(&x?, &Field::Index(at, i))).collect();
            return Ok(Value::Array(items?));
        }
        if v.is_instance(&self.mapping)? {
            let pairs: PyResult<Vec<(Bound<'py, PyAny>, Bound<'py, PyAny>)>> =
                v.call_method0("items")?.try_iter()?.map(|kv| kv?.extract()).collect();
            return self.object(pairs?.into_iter(), at);
        }
        Err(PyTypeError::new_err(format!("{at}: {} is not a recipe value", v.get_type().name()?)))
    }

    fn object(
        &self,
        pairs: impl Iterator<Item = (Bound<'py, PyAny>, Bound<'py, PyAny>)>,
        at: &Field<'_>,
    ) -> PyResult<serde_json::Value> {
        let mut out = serde_json::Map::new();
        for (k, v) in pairs {
            let key = k.str()?.to_str()?.to_owned();
            let value = self.value(&v, &Field::Key(at, &key))?;
            out.insert(key, value);
        }
        Ok(serde_json::Value::Object(out))
    }
}

/// A float as a JSON number, or ValueError naming its field (the number as
/// Python prints it).
fn finite(x: f64, at: &Field<'_>) -> PyResult<serde_json::Value> {
    serde_json::Number::from_f64(x).map(serde_json::Value::Number).ok_or_else(|| {
        let shown = if x.is_nan() {
            "nan"
        } else if x > 0.0 {
            "inf"
        } else {
            "-inf"
        };
        value_error(format!("{at}: must be finite, got {shown}"))
    })
}

/// A float64 array of any shape as nested JSON lists (a 0-d array as its number).
fn array_value(a: &numpy::ndarray::ArrayViewD<'_, f64>, at: &Field<'_>) -> PyResult<serde_json::Value> {
    if a.ndim() == 0 {
        return finite(a.iter().next().copied().unwrap_or(f64::NAN), at);
    }
    let items: PyResult<Vec<serde_json::Value>> =
        a.axis_iter(Axis(0)).enumerate().map(|(i, sub)| array_value(&sub, &Field::Index(at, i))).collect();
    Ok(serde_json::Value::Array(items?))
}

/// Rebuilds a pickled recipe.
#[pyfunction]
fn _recipe_from_state(json: &str, inverse: bool) -> PyResult<Recipe> {
    Recipe::make(parse_json(json)?, inverse)
}

/// The catalogue of kinds as JSON: name, section, summary and parameters.
#[pyfunction]
fn kinds_json() -> PyResult<String> {
    let v: Vec<serde_json::Value> = spacewarp::recipe::CATALOGUE
        .iter()
        .map(|k| {
            serde_json::json!({
                "name": k.name,
                "section": k.section,
                "summary": k.summary,
                "params": k.params().iter().map(|p| serde_json::json!({
                    "name": p.name,
                    "required": p.required,
                    "default": p.default.as_deref().and_then(|d| serde_json::from_str::<serde_json::Value>(d).ok()),
                    "doc": p.doc,
                })).collect::<Vec<_>>(),
            })
        })
        .collect();
    serde_json::to_string(&v).map_err(value_error)
}

/// A PyGeM FFD parameter file's contents: a dict of `control_points`,
/// `lengths`, `origin`, `rotation_deg` and `mu` (one row per control point,
/// index (i·ny + j)·nz + k).
#[pyfunction]
fn read_ffd_prm<'py>(py: Python<'py>, text: &str) -> PyResult<Bound<'py, pyo3::types::PyDict>> {
    let prm = spacewarp::Prm::parse(text).map_err(value_error)?;
    let d = pyo3::types::PyDict::new(py);
    d.set_item("control_points", prm.control_points.to_vec())?;
    d.set_item("lengths", prm.lengths.to_vec())?;
    d.set_item("origin", prm.origin.to_vec())?;
    d.set_item("rotation_deg", prm.rotation_deg.to_vec())?;
    d.set_item("mu", prm.mu.iter().map(|m| m.to_array().to_vec()).collect::<Vec<_>>())?;
    Ok(d)
}

/// A PyGeM FFD parameter file's text, as PyGeM writes it.
#[pyfunction]
fn write_ffd_prm(
    control_points: [usize; 3],
    lengths: [f64; 3],
    origin: [f64; 3],
    rotation_deg: [f64; 3],
    mu: Vec<[f64; 3]>,
) -> PyResult<String> {
    let n = control_points.iter().product::<usize>();
    if mu.len() != n {
        return Err(value_error(format!("{} weights for {n} control points", mu.len())));
    }
    let mu = mu.into_iter().map(DVec3::from_array).collect();
    Ok(spacewarp::Prm { control_points, lengths, origin, rotation_deg, mu }.to_text())
}

/// The JSON Schema of recipes, as text.
#[pyfunction]
fn schema_json() -> PyResult<String> {
    serde_json::to_string(&RecipeData::json_schema()).map_err(value_error)
}

type MeshArrays<'py> = (Bound<'py, PyArray2<f64>>, Bound<'py, PyArray2<i64>>);

fn mesh_arrays<'py>(py: Python<'py>, mesh: &spacewarp_mesh::Mesh) -> MeshArrays<'py> {
    let faces: Vec<i64> = mesh.faces().iter().flat_map(|f| f.map(i64::from)).collect();
    let faces = numpy::ndarray::Array2::from_shape_vec((mesh.faces().len(), 3), faces)
        .map(|a| PyArray2::from_owned_array(py, a))
        .unwrap_or_else(|_| PyArray2::zeros(py, [0, 3], false));
    (points_array::<f64>(py, mesh.positions()), faces)
}

/// A mesh from arrays: vertices (n, 3) and integer faces (m, 3).
fn mesh_from<'py>(vertices: &Bound<'py, PyAny>, faces: &Bound<'py, PyAny>) -> PyResult<spacewarp_mesh::Mesh> {
    let positions = read_points(vertices, "vertices")?;
    let np = vertices.py().import("numpy")?;
    let fa = np.call_method1("asarray", (faces, "int64")).map_err(|e| PyTypeError::new_err(format!("faces: {e}")))?;
    let fa = fa.cast::<PyArray2<i64>>().map_err(|_| value_error("faces must have shape (m, 3)"))?;
    let ro = fa.readonly();
    let view = ro.as_array();
    if view.ncols() != 3 && view.nrows() > 0 {
        return Err(value_error(format!("faces must have shape (m, 3); got ({}, {})", view.nrows(), view.ncols())));
    }
    let n = positions.len();
    let mut tris = Vec::with_capacity(view.nrows());
    for (i, f) in view.rows().into_iter().enumerate() {
        let mut t = [0_u32; 3];
        for (k, v) in f.iter().enumerate() {
            t[k] = u32::try_from(*v)
                .ok()
                .filter(|v| (*v as usize) < n)
                .ok_or_else(|| value_error(format!("faces[{i}] names vertex {v}, but there are {n} vertices")))?;
        }
        tris.push(t);
    }
    spacewarp_mesh::Mesh::new(positions, tris).map_err(value_error)
}

/// The certificate of cells given in blocks of one meshio type each (VTK's
/// node order): per cell its scaled Jacobian (NaN where not measured), and
/// (measured, min, inverted, first inverted).
#[pyfunction]
fn _cell_quality<'py>(
    py: Python<'py>,
    points: &Bound<'py, PyAny>,
    names: Vec<String>,
    blocks: Vec<numpy::PyReadonlyArray2<'py, i64>>,
) -> PyResult<Bound<'py, PyTuple>> {
    use spacewarp_mesh::volume::{kind_of_name, Certificate, Shape};
    let points = read_points(points, "points")?;
    let mut cells: Vec<(Shape, Vec<usize>)> = Vec::new();
    for (name, block) in names.iter().zip(&blocks) {
        let kind = kind_of_name(name).ok_or_else(|| {
            value_error(format!(
                "cells: unknown cell type `{name}` (meshio's names: tetra, hexahedron, wedge, pyramid, …)"
            ))
        })?;
        let a = block.as_array();
        let need = kind.shape.corners();
        if kind.shape.is_volume() && a.ncols() < need {
            return Err(value_error(format!(
                "cells[\"{name}\"]: {} nodes per cell, a {name} has at least {need}",
                a.ncols()
            )));
        }
        for (i, row) in a.rows().into_iter().enumerate() {
            let mut nodes = Vec::with_capacity(kind.corners.len());
            for &c in &kind.corners {
                let v = row[c];
                let n = usize::try_from(v).ok().filter(|&n| n < points.len()).ok_or_else(|| {
                    value_error(format!(
                        "cells[\"{name}\"][{i}] names point {v}, but there are {} points",
                        points.len()
                    ))
                })?;
                nodes.push(n);
            }
            cells.push((if kind.shape.is_volume() { kind.shape } else { Shape::Other }, nodes));
        }
    }
    let c = py.detach(|| Certificate::of(&points, cells.iter().map(|(s, n)| (*s, n.as_slice()))));
    let scaled: Vec<f64> = c.scaled.iter().map(|s| s.unwrap_or(f64::NAN)).collect();
    let arr = numpy::PyArray1::from_vec(py, scaled).into_any();
    let s = c.summary;
    let rest = (s.measured, s.min, s.inverted, s.first_inverted).into_pyobject(py)?.into_any();
    PyTuple::new(py, [arr, rest])
}

/// Reads a volume mesh (.vtk, .vtu, .msh): its points and its cells as
/// (meshio name, node array) blocks of consecutive cells of one type.
#[pyfunction]
fn read_volume(py: Python<'_>, path: std::path::PathBuf) -> PyResult<Bound<'_, PyTuple>> {
    let mesh = py.detach(|| spacewarp_mesh::volume::VolumeMesh::read(&path)).map_err(value_error)?;
    let points = points_array::<f64>(py, mesh.points()).into_any();
    let blocks = pyo3::types::PyList::empty(py);
    let mut i = 0;
    while let Some((kind, nodes)) = mesh.cell(i) {
        let width = nodes.len();
        let mut flat: Vec<i64> = Vec::new();
        let mut rows = 0;
        while let Some((k, n)) = mesh.cell(i) {
            if k != kind || n.len() != width {
                break;
            }
            flat.extend(n.iter().map(|&v| v as i64));
            rows += 1;
            i += 1;
        }
        let arr = numpy::PyArray1::from_vec(py, flat).reshape([rows, width])?;
        blocks.append((kind.name.clone(), arr))?;
    }
    PyTuple::new(py, [points, blocks.into_any()])
}

/// Reads a mesh file (any format of the library): (vertices, faces), and the
/// file's normals as a third array (None when it has none) with `normals`.
#[pyfunction]
#[pyo3(signature = (path, normals = false))]
fn read_mesh(py: Python<'_>, path: std::path::PathBuf, normals: bool) -> PyResult<Bound<'_, PyTuple>> {
    let mesh = py.detach(|| spacewarp_mesh::io::read(&path)).map_err(value_error)?;
    let (v, f) = mesh_arrays(py, &mesh);
    if normals {
        let n =
            mesh.normals().map(|n| points_array::<f64>(py, n).into_any()).unwrap_or_else(|| py.None().into_bound(py));
        PyTuple::new(py, [v.into_any(), f.into_any(), n])
    } else {
        PyTuple::new(py, [v.into_any(), f.into_any()])
    }
}

/// Writes a mesh file atomically, in the format of its extension.
#[pyfunction]
#[pyo3(signature = (path, vertices, faces = None, ascii = false))]
fn write_mesh(
    py: Python<'_>,
    path: std::path::PathBuf,
    vertices: &Bound<'_, PyAny>,
    faces: Option<&Bound<'_, PyAny>>,
    ascii: bool,
) -> PyResult<()> {
    let empty = numpy::PyArray2::<i64>::zeros(py, [0, 3], false).into_any();
    let mesh = mesh_from(vertices, faces.unwrap_or(&empty))?;
    let options = spacewarp_mesh::io::WriteOptions { ascii, big_endian: false };
    py.detach(|| spacewarp_mesh::io::write(&mesh, &path, options)).map_err(value_error)
}

/// A mesh deformed by a recipe, surface kinds included; `adaptive` None
/// follows the recipe's `[adaptive]` table, True turns the adaptive surface on
/// (L_max 1.5 × the mean edge), False off, a number sets L_max. With
/// `normals` (one unit normal per vertex), the deformed normals (eq. 2) come
/// back as a third array.
#[pyfunction]
#[pyo3(signature = (recipe, vertices, faces, normals = None, adaptive = None, threads = None))]
fn deform_mesh<'py>(
    py: Python<'py>,
    recipe: &Recipe,
    vertices: &Bound<'py, PyAny>,
    faces: &Bound<'py, PyAny>,
    normals: Option<&Bound<'py, PyAny>>,
    adaptive: Option<&Bound<'py, PyAny>>,
    threads: Option<usize>,
) -> PyResult<Bound<'py, PyTuple>> {
    let mut mesh = mesh_from(vertices, faces)?;
    if let Some(n) = normals {
        let ns = read_points(n, "normals")?;
        mesh = mesh.with_normals(ns).map_err(value_error)?;
    }
    let (force, edge_max, off) = match adaptive {
        None => (false, None, false),
        Some(a) if a.is_instance_of::<pyo3::types::PyBool>() => {
            let on: bool = a.extract()?;
            (on, None, !on)
        }
        Some(a) => {
            (false, Some(a.extract::<f64>().map_err(|_| value_error("adaptive must be None, a bool or L_max"))?), false)
        }
    };
    let data = &recipe.data;
    let params = if off {
        None
    } else {
        spacewarp_mesh::run::adaptive_params(data, &mesh, force, edge_max).map_err(value_error)?
    };
    let inverse = recipe.inverse;
    let out = run(py, threads, || {
        let out = if inverse {
            spacewarp_mesh::run::apply_inverse(&mesh, data, params, || {})
        } else {
            spacewarp_mesh::run::apply(&mesh, data, params, || {})
        }?;
        spacewarp_mesh::run::check_finite(&out)?;
        Ok::<_, spacewarp_mesh::run::RunError>(out)
    })?
    .map_err(value_error)?;
    let (v, f) = mesh_arrays(py, &out);
    match (normals, out.normals()) {
        (Some(_), Some(n)) => PyTuple::new(py, [v.into_any(), f.into_any(), points_array::<f64>(py, n).into_any()]),
        _ => PyTuple::new(py, [v.into_any(), f.into_any()]),
    }
}

/// An icosphere (the recipes' `[start]` shape): (vertices, faces), 10·4^level
/// + 2 vertices on the sphere of `radius` about the origin.
#[pyfunction]
#[pyo3(signature = (radius = 1.0, level = 3))]
fn icosphere(py: Python<'_>, radius: f64, level: u32) -> PyResult<Bound<'_, PyTuple>> {
    let spec = spacewarp::recipe::StartSpec::Icosphere { radius, level };
    let mesh = spacewarp_mesh::run::start_mesh(&spec, std::path::Path::new(".")).map_err(value_error)?;
    let (v, f) = mesh_arrays(py, &mesh);
    PyTuple::new(py, [v.into_any(), f.into_any()])
}

/// The threads a call without `threads=` deforms on: `RAYON_NUM_THREADS`
/// when set when the package is first used, else one per CPU.
#[pyfunction]
fn default_threads() -> usize {
    rayon::current_num_threads()
}

/// The Rust side of `spacewarp`.
#[pymodule]
fn _native(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<Recipe>()?;
    m.add_function(wrap_pyfunction!(_recipe_from_state, m)?)?;
    m.add_function(wrap_pyfunction!(kinds_json, m)?)?;
    m.add_function(wrap_pyfunction!(schema_json, m)?)?;
    m.add_function(wrap_pyfunction!(read_ffd_prm, m)?)?;
    m.add_function(wrap_pyfunction!(write_ffd_prm, m)?)?;
    m.add_function(wrap_pyfunction!(read_mesh, m)?)?;
    m.add_function(wrap_pyfunction!(read_volume, m)?)?;
    m.add_function(wrap_pyfunction!(_cell_quality, m)?)?;
    m.add_function(wrap_pyfunction!(write_mesh, m)?)?;
    m.add_function(wrap_pyfunction!(deform_mesh, m)?)?;
    m.add_function(wrap_pyfunction!(default_threads, m)?)?;
    m.add_function(wrap_pyfunction!(icosphere, m)?)?;
    m.add("CHUNK", CHUNK)?;
    Ok(())
}
