// Python bindings: argument checking and conversion only; the work is in the headers.
#include "rangelib/batch.hpp"
#include "rangelib/bresenham.hpp"
#include "rangelib/cddt.hpp"
#include "rangelib/giant_lut.hpp"
#include "rangelib/ray_marching.hpp"
#include "rangelib/sensor_table.hpp"
#include "rangelib/structure_file.hpp"

#include <pybind11/numpy.h>
#include <pybind11/pybind11.h>
#include <pybind11/stl.h>
#include <pybind11/stl/filesystem.h>

#include <array>
#include <filesystem>
#include <string>
#include <type_traits>
#include <vector>

namespace py = pybind11;
using namespace rangelib;

void bind_likelihood_field(py::module_& m);  // likelihood_field.cpp

namespace {

using DoubleArray = py::array_t<double, py::array::c_style | py::array::forcecast>;

std::string shape_of(const py::array& a) {
  std::string s = "(";
  for (py::ssize_t i = 0; i < a.ndim(); ++i) s += (i ? ", " : "") + std::to_string(a.shape(i));
  return s + (a.ndim() == 1 ? ",)" : ")");
}

/// `obj` as a C-contiguous float64 array, if it holds real numbers (float or integer).
DoubleArray real_array(const py::handle& obj, const char* name) {
  py::array a = py::array::ensure(obj);
  const char kind = a ? a.dtype().kind() : 'O';
  if (kind != 'f' && kind != 'i' && kind != 'u')
    throw py::type_error(std::string(name) + " must be an array of real numbers, got " +
                         (a ? "dtype " + std::string(py::str(a.dtype())) : "a non-array"));
  return DoubleArray::ensure(a);
}

DoubleArray poses_array(const py::handle& obj, const char* name = "poses") {
  DoubleArray a = real_array(obj, name);
  if (a.ndim() != 2 || a.shape(1) != 3)
    throw py::value_error(std::string(name) + " must have shape (N, 3) of (x, y, theta), got " +
                          shape_of(a));
  return a;
}

DoubleArray vector_array(const py::handle& obj, const char* name) {
  DoubleArray a = real_array(obj, name);
  if (a.ndim() != 1)
    throw py::value_error(std::string(name) + " must have shape (K,), got " + shape_of(a));
  return a;
}

/// A sensor-model table as a square, non-empty float64 array (its values are checked in C++).
DoubleArray table_array(const py::handle& obj) {
  DoubleArray a = real_array(obj, "table");
  if (a.ndim() != 2 || a.shape(0) != a.shape(1) || a.shape(0) == 0)
    throw py::value_error("table must be a non-empty square (T, T) array, got " + shape_of(a));
  return a;
}

int thread_count(int threads) {
  if (threads < 0) throw py::value_error("threads must be >= 0 (0 = all cores), got " +
                                         std::to_string(threads));
  return threads;
}

/// Runs kernel(T* data) with the GIL released on `out` (float32 or float64, C-contiguous,
/// writable, of exactly `shape`), or on a new float32 array when `out` is None.
template <class Kernel>
py::array with_output(const py::object& out, const std::vector<py::ssize_t>& shape,
                      Kernel&& kernel) {
  py::array result;
  if (out.is_none()) {
    result = py::array_t<float>(shape);
  } else {
    if (!py::isinstance<py::array>(out)) throw py::type_error("out must be a numpy array");
    result = py::reinterpret_borrow<py::array>(out);
    const bool f32 = result.dtype().is(py::dtype::of<float>());
    if (!f32 && !result.dtype().is(py::dtype::of<double>()))
      throw py::type_error("out must have dtype float32 or float64, got " +
                           std::string(py::str(result.dtype())));
    if (std::vector<py::ssize_t>(result.shape(), result.shape() + result.ndim()) != shape)
      throw py::value_error("out has shape " + shape_of(result) + ", expected " +
                            shape_of(py::array_t<float>(shape)));
    if (!(result.flags() & py::array::c_style) || !result.writeable())
      throw py::value_error("out must be C-contiguous and writeable");
  }
  if (result.dtype().is(py::dtype::of<float>())) {
    float* data = static_cast<float*>(result.mutable_data());
    py::gil_scoped_release release;
    kernel(data);
  } else {
    double* data = static_cast<double*>(result.mutable_data());
    py::gil_scoped_release release;
    kernel(data);
  }
  return result;
}

const char* kCalcRangeDoc = R"(Range of one ray.

Parameters
----------
x, y : float
    Ray origin in the world frame, metres.
theta : float
    Ray heading in the world frame, radians counter-clockwise from +x.

Returns
-------
float
    Distance in metres to the first occupied cell, capped at ``max_range``; 0 inside an
    occupied cell; NaN for a non-finite query.)";

const char* kManyDoc = R"(Ranges of many rays.

Parameters
----------
poses : array_like, shape (N, 3)
    Ray origins and headings ``(x, y, theta)``, metres and radians, world frame.
out : ndarray, shape (N,), float32 or float64, optional
    Array to fill (C-contiguous); a new float32 array by default.
threads : int
    Worker threads, 0 = all cores. Results do not depend on it.

Returns
-------
ndarray, shape (N,)
    Ranges in metres (NaN where a pose is not finite).)";

const char* kRepeatDoc = R"(Ranges of a fan of beams from each pose.

Parameters
----------
poses : array_like, shape (N, 3)
    Sensor poses ``(x, y, theta)``, metres and radians, world frame.
angles : array_like, shape (K,)
    Beam angles relative to each pose's heading, radians.
out : ndarray, shape (N, K), float32 or float64, optional
    Array to fill (C-contiguous); a new float32 array by default.
threads : int
    Worker threads, 0 = all cores. Results do not depend on it.

Returns
-------
ndarray, shape (N, K)
    ``out[i, j]`` is the range in metres from ``poses[i]`` at heading
    ``poses[i, 2] + angles[j]``.)";

const char* kSensorDoc = R"(Beam-model likelihood of one scan for each pose, fused with the ray casting.

For each pose the K beams are cast from the sensor pose (the pose composed with
``sensor_offset``), and ``log L = sum_j log table[z_j, d_j]`` with
``z_j = round(observed[j] / metres_per_cell)`` and ``d_j = round(range_j / metres_per_cell)``,
both clipped to ``[0, T - 1]``. No (N, K) array is formed.

Parameters
----------
poses : array_like, shape (N, 3)
    Robot poses ``(x, y, theta)``, metres and radians, world frame.
angles : array_like, shape (K,)
    Beam angles relative to the sensor heading, radians.
observed : array_like, shape (K,)
    Measured ranges, metres. Beams with a non-finite range are skipped.
table : SensorTable or array_like, shape (T, T)
    Non-negative likelihoods indexed ``[z, d]`` in table cells. A ``SensorTable`` holds their
    logs, taken once; an array has the logs of the rows the scan uses taken on every call.
metres_per_cell : float, optional
    Metres per table cell; the grid's resolution by default.
sensor_offset : (float, float, float)
    Sensor pose ``(x, y, theta)`` in the robot frame, metres and radians.
squash : float
    Exponent applied to each likelihood (the MIT lab uses 1 / 2.2).
log : bool
    Return ``squash * log L`` instead of ``L ** squash`` (no underflow).
out : ndarray, shape (N,), float64, optional
    Array to fill.
threads : int
    Worker threads, 0 = all cores.

Returns
-------
ndarray, shape (N,), float64
    Per-pose (log-)likelihoods; NaN for a non-finite pose.)";

using Triple = std::array<double, 3>;
Pose2 to_pose(const Triple& t) { return {t[0], t[1], t[2]}; }

// Default heading bins, from the measurements in BENCHMARKS.md: CDDT at its accurate operating
// point (>= 95% of rays within a cell of exact on the basement map), GLT at the paper's 108
// (its table grows with the bins: 297 MiB on the basement map at 108).
constexpr int kDefaultCddtBins = 1440;
constexpr int kDefaultLutBins = 108;

/// Binds the queries every method shares; the caller adds the constructor.
template <class M>
py::class_<M> bind_method(py::module_& m, const char* name, const char* doc) {
  py::class_<M> cls(m, name, doc);
  cls.def_property_readonly("grid", [](const M& self) {
        return std::const_pointer_cast<OccupancyGrid>(self.grid_ptr());
      }, "The OccupancyGrid this method answers for.")
      .def_property_readonly("max_range", &M::max_range, "Maximum range, metres.")
      .def_property_readonly("memory_bytes", &M::memory_bytes,
                             "Bytes of the method's own structure (the grid it shares not counted).")
      .def("calc_range",
           [](const M& self, double x, double y, double theta) {
             return cast_world(self, x, y, theta);
           },
           py::arg("x"), py::arg("y"), py::arg("theta"), kCalcRangeDoc)
      .def("calc_range_many",
           [](const M& self, const py::object& poses_obj, const py::object& out, int threads) {
             const DoubleArray poses = poses_array(poses_obj);
             const std::size_t n = poses.shape(0);
             threads = thread_count(threads);
             const double* p = poses.data();
             return with_output(out, {py::ssize_t(n)}, [&](auto* o) {
               calc_range_many(self, p, n, o, threads);
             });
           },
           py::arg("poses"), py::kw_only(), py::arg("out") = py::none(), py::arg("threads") = 0,
           kManyDoc)
      .def("calc_range_repeat_angles",
           [](const M& self, const py::object& poses_obj, const py::object& angles_obj,
              const py::object& out, int threads) {
             const DoubleArray poses = poses_array(poses_obj);
             const DoubleArray angles = vector_array(angles_obj, "angles");
             const std::size_t n = poses.shape(0), k = angles.shape(0);
             threads = thread_count(threads);
             const double *p = poses.data(), *a = angles.data();
             return with_output(out, {py::ssize_t(n), py::ssize_t(k)}, [&](auto* o) {
               calc_range_repeat_angles(self, p, n, a, k, o, threads);
             });
           },
           py::arg("poses"), py::arg("angles"), py::kw_only(), py::arg("out") = py::none(),
           py::arg("threads") = 0, kRepeatDoc)
      .def("eval_sensor_model",
           [](const M& self, const py::object& poses_obj, const py::object& angles_obj,
              const py::object& observed_obj, const py::object& table_obj,
              const py::object& metres_per_cell, const Triple& offset_xyt, double squash, bool log,
              const py::object& out, int threads) {
             const DoubleArray poses = poses_array(poses_obj);
             const DoubleArray angles = vector_array(angles_obj, "angles");
             const DoubleArray observed = vector_array(observed_obj, "observed");
             const std::size_t n = poses.shape(0), k = angles.shape(0);
             if (std::size_t(observed.shape(0)) != k)
               throw py::value_error("observed has " + std::to_string(observed.shape(0)) +
                                     " ranges but angles has " + std::to_string(k));
             const SensorTable* prepared = py::isinstance<SensorTable>(table_obj)
                                               ? &table_obj.cast<const SensorTable&>()
                                               : nullptr;
             const DoubleArray table = prepared ? DoubleArray() : table_array(table_obj);
             const double mpc = metres_per_cell.is_none() ? self.grid().resolution()
                                                          : metres_per_cell.cast<double>();
             if (!(mpc > 0.0) || !std::isfinite(mpc))
               throw py::value_error("metres_per_cell must be positive and finite");
             if (!(squash > 0.0) || !std::isfinite(squash))
               throw py::value_error("squash must be positive and finite");
             for (double v : offset_xyt)
               if (!std::isfinite(v)) throw py::value_error("sensor_offset must be finite");
             threads = thread_count(threads);
             const Pose2 offset = to_pose(offset_xyt);
             const SensorModelParams params{mpc, offset, squash, log};
             py::object o = out.is_none() ? py::object(py::array_t<double>(py::ssize_t(n))) : out;
             if (!py::isinstance<py::array_t<double>>(o) ||
                 !py::reinterpret_borrow<py::array>(o).dtype().is(py::dtype::of<double>()))
               throw py::type_error("out must be a float64 array");
             return with_output(o, {py::ssize_t(n)}, [&](auto* w) {
               if constexpr (std::is_same_v<std::remove_pointer_t<decltype(w)>, double>) {
                 if (prepared)
                   eval_sensor_model(self, poses.data(), n, angles.data(), k, observed.data(),
                                     *prepared, params, w, threads);
                 else
                   eval_sensor_model(self, poses.data(), n, angles.data(), k, observed.data(),
                                     table.data(), std::size_t(table.shape(0)), params, w,
                                     threads);
               }
             });
           },
           py::arg("poses"), py::arg("angles"), py::arg("observed"), py::arg("table"),
           py::kw_only(), py::arg("metres_per_cell") = py::none(),
           py::arg("sensor_offset") = Triple{0.0, 0.0, 0.0}, py::arg("squash") = 1.0, py::arg("log") = false,
           py::arg("out") = py::none(), py::arg("threads") = 0, kSensorDoc);
  return cls;
}

std::shared_ptr<const OccupancyGrid> const_grid(const std::shared_ptr<OccupancyGrid>& g) { return g; }

/// A method built from a grid and a maximum range alone.
template <class M>
void bind_grid_method(py::module_& m, const char* name, const std::string& summary) {
  static const std::string doc = summary + R"(

Parameters
----------
grid : OccupancyGrid
max_range : float
    Maximum range, metres.)";
  bind_method<M>(m, name, doc.c_str())
      .def(py::init([](const std::shared_ptr<OccupancyGrid>& g, double max_range) {
             return M(const_grid(g), max_range);
           }), py::arg("grid"), py::arg("max_range"));
}

std::shared_ptr<OccupancyGrid> make_grid(const py::object& occupied_obj, double resolution,
                                         const Triple& origin) {
  py::array a = py::array::ensure(occupied_obj);
  if (!a) throw py::type_error("occupied must be a 2D array");
  const char kind = a.dtype().kind();
  if (kind != 'b' && kind != 'i' && kind != 'u')
    throw py::type_error("occupied must be bool or integer (nonzero = occupied), got dtype " +
                         std::string(py::str(a.dtype())) +
                         "; threshold occupancy probabilities first");
  if (a.ndim() != 2)
    throw py::value_error("occupied must be a 2D array (rows along +y, columns along +x), got shape " +
                          shape_of(a));
  if (a.shape(0) == 0 || a.shape(1) == 0)
    throw py::value_error("occupied must have at least one cell, got shape " + shape_of(a));
  const py::array nonzero = py::module_::import("numpy").attr("not_equal")(a, 0);
  auto bytes = py::array_t<std::uint8_t, py::array::c_style | py::array::forcecast>::ensure(nonzero);
  std::vector<std::uint8_t> cells(bytes.data(), bytes.data() + bytes.size());
  return std::make_shared<OccupancyGrid>(std::move(cells), int(a.shape(0)), int(a.shape(1)),
                                         resolution, to_pose(origin));
}

/// Applies f(x, y) -> (x', y') to each row of an (N, 2) or (2,) array.
template <class F>
py::array_t<double> map_points(const py::object& obj, const char* name, F&& f) {
  const DoubleArray a = real_array(obj, name);
  if (a.ndim() < 1 || a.shape(a.ndim() - 1) != 2 || a.ndim() > 2)
    throw py::value_error(std::string(name) + " must have shape (N, 2) or (2,), got " + shape_of(a));
  std::vector<py::ssize_t> shape(a.shape(), a.shape() + a.ndim());
  py::array_t<double> out(shape);
  const double* in = a.data();
  double* o = out.mutable_data();
  for (py::ssize_t i = 0; i < a.size() / 2; ++i) {
    const Eigen::Vector2d q = f(Eigen::Vector2d(in[2 * i], in[2 * i + 1]));
    o[2 * i] = q.x();
    o[2 * i + 1] = q.y();
  }
  return out;
}

}  // namespace

PYBIND11_MODULE(_rangelib, m) {
  m.doc() = "rangelib: fast 2D ray casting on occupancy grids (C++ core).";
  py::register_exception_translator([](std::exception_ptr p) {
    try {
      if (p) std::rethrow_exception(p);
    } catch (const FileError& e) {
      PyErr_SetString(PyExc_OSError, e.what());
    }
  });

  py::class_<SensorTable>(m, "SensorTable", R"(A beam model's likelihood table, prepared once for ``eval_sensor_model``.

It holds the logs of the likelihoods, so that a filter weighing every scan with the same table
does not take them again on each call.

Parameters
----------
table : array_like, shape (T, T)
    Finite non-negative likelihoods indexed ``[z, d]``: observed and cast range in table cells.)")
      .def(py::init([](const py::object& table_obj) {
             const DoubleArray table = table_array(table_obj);
             return SensorTable(table.data(), std::size_t(table.shape(0)));
           }), py::arg("table"))
      .def_property_readonly("size", &SensorTable::size, "T, table cells along each axis.");

  py::class_<OccupancyGrid, std::shared_ptr<OccupancyGrid>>(m, "OccupancyGrid", R"(An occupancy grid in the world.

Parameters
----------
occupied : array_like, shape (H, W), bool or integer
    Nonzero cells are occupied. Row ``r`` runs along the grid's +y, column ``c`` along +x;
    cell ``(r, c)`` is the square ``[c, c+1] x [r, r+1]`` cells in the grid frame. Copied once.
resolution : float
    Metres per cell.
origin : (float, float, float)
    World pose ``(x, y, yaw)`` of the lower-left corner of cell (0, 0), as in ROS map_server.)")
      .def(py::init(&make_grid), py::arg("occupied"), py::arg("resolution") = 1.0,
           py::arg("origin") = Triple{0.0, 0.0, 0.0})
      .def_property_readonly("shape", [](const OccupancyGrid& g) {
        return py::make_tuple(g.height(), g.width());
      }, "(H, W): rows, columns.")
      .def_property_readonly("resolution", &OccupancyGrid::resolution, "Metres per cell.")
      .def_property_readonly("origin", [](const OccupancyGrid& g) {
        return py::make_tuple(g.origin().x, g.origin().y, g.origin().theta);
      }, "World pose (x, y, yaw) of the grid's lower-left corner.")
      .def_property_readonly("occupied", [](const OccupancyGrid& g) {
        py::array_t<bool> out({g.height(), g.width()});
        std::copy(g.cells().begin(), g.cells().end(), out.mutable_data());
        return out;
      }, "Copy of the occupancy, shape (H, W), bool.")
      .def("world_to_cell",
           [](const OccupancyGrid& g, const py::object& xy) {
             return map_points(xy, "points", [&](const Eigen::Vector2d& p) { return g.world_to_grid(p); });
           },
           py::arg("points"), R"(World points (metres) -> continuous cell coordinates.

Parameters
----------
points : array_like, shape (N, 2) or (2,)
    World ``(x, y)``, metres.

Returns
-------
ndarray, same shape, float64
    ``(u, v)`` in cells along the grid's x (columns) and y (rows): the point lies in cell
    ``(row, col) = (floor(v), floor(u))``.)")
      .def("cell_to_world",
           [](const OccupancyGrid& g, const py::object& uv) {
             return map_points(uv, "cells", [&](const Eigen::Vector2d& p) { return g.grid_to_world(p); });
           },
           py::arg("cells"), R"(Continuous cell coordinates ``(u, v)`` -> world points (metres).

Parameters
----------
cells : array_like, shape (N, 2) or (2,)
    ``(u, v)``: cells along columns and rows; a cell's centre is ``(col + 0.5, row + 0.5)``.

Returns
-------
ndarray, same shape, float64
    World ``(x, y)``, metres.)");

  m.def("hardware_threads", &hardware_threads, "Number of hardware threads.");
  bind_likelihood_field(m);

  bind_grid_method<Bresenham>(m, "Bresenham", "Exact cell-by-cell ray walk (BL).");
  bind_grid_method<RayMarching>(m, "RayMarching",
                                "Ray marching on a distance transform (RM), exact at walls. "
                                "Built with AVX2 (the default -march=native build on x86-64), "
                                "batched calls march eight rays at a time in vector lanes, with "
                                "the same answers as single calls.");
  bind_method<CDDT>(m, "CDDT", R"(Compressed Directional Distance Transform (CDDT / PCDDT).

For each of ``theta_bins`` headings, the obstacle intervals crossed by lines parallel to it,
two lines per cell of width; a query takes the nearest heading bin and the nearest line and is
one binary search. Error comes only from that discretization (measured in BENCHMARKS.md and
asserted in tests/test_cddt_glt_accuracy.py): at the default 1440 bins about 96% of rays on the
CDDT paper's basement map are within one cell of exact, at 108 bins about 74%. Memory grows
with ``theta_bins`` and the obstacle boundary; pruned and unpruned answers are identical.

Parameters
----------
grid : OccupancyGrid
max_range : float
    Maximum range, metres.
theta_bins : int
    Heading bins over the full turn (>= 1). The default is the accurate operating point; 108
    is the CDDT paper's (and range_libc's) setting.
prune : bool
    Prune at once (see ``prune``).)")
      .def(py::init([](const std::shared_ptr<OccupancyGrid>& g, double max_range, int theta_bins,
                       bool prune) {
             py::gil_scoped_release release;
             CDDT cddt(const_grid(g), max_range, theta_bins);
             if (prune) cddt.prune();
             return cddt;
           }), py::arg("grid"), py::arg("max_range"), py::arg("theta_bins") = kDefaultCddtBins,
           py::arg("prune") = false)
      .def("prune", [](CDDT& self, const py::object& free_obj) -> CDDT& {
             std::vector<std::uint8_t> free;
             if (!free_obj.is_none()) {
               py::array a = py::array::ensure(free_obj);
               if (!a || a.ndim() != 2 || a.shape(0) != self.grid().height() ||
                   a.shape(1) != self.grid().width())
                 throw py::value_error("free must be a bool array of the grid's shape (" +
                                       std::to_string(self.grid().height()) + ", " +
                                       std::to_string(self.grid().width()) + ")");
               const py::array nonzero = py::module_::import("numpy").attr("not_equal")(a, 0);
               auto bytes = py::array_t<std::uint8_t, py::array::c_style | py::array::forcecast>::ensure(nonzero);
               free.assign(bytes.data(), bytes.data() + bytes.size());
             }
             py::gil_scoped_release release;
             self.prune(free);
             return self;
           }, py::arg("free") = py::none(), py::return_value_policy::reference_internal,
           R"(Removes the intervals that no query starting in a free cell answers with (PCDDT), in place.

Parameters
----------
free : array_like, shape (H, W), bool, optional
    Cells queries may start in (e.g. a map's known free space); by default every unoccupied
    cell. Answers to queries starting in these cells stay identical; other answers may not.

Returns
-------
CDDT
    ``self``. With the default ``free`` nothing can be removed, because touching obstacle
    cells are already merged into one interval and every gap between intervals is crossed
    through free cells; a smaller ``free`` prunes the intervals only it reaches.)")
      .def_property_readonly("pruned", &CDDT::pruned, "Whether ``prune`` has run.")
      .def_property_readonly("theta_bins", &CDDT::theta_bins, "Heading bins over the full turn.")
      .def_property_readonly("intervals", &CDDT::intervals, "Obstacle intervals stored.")
      .def("save", [](const CDDT& self, const std::filesystem::path& path) {
             self.save(path.string());
           }, py::arg("path"), R"(Writes the structure to ``path`` (with the grid's shape, resolution,
origin and a hash of its cells, so that ``load`` can refuse another grid).)")
      .def_static("load", [](const std::filesystem::path& path, const std::shared_ptr<OccupancyGrid>& g) {
             return CDDT::load(path.string(), const_grid(g));
           }, py::arg("path"), py::arg("grid"), R"(Loads a structure written by ``save``.

Parameters
----------
path : str or os.PathLike
grid : OccupancyGrid
    The grid it was built for.

Raises
------
ValueError
    The file is not a CDDT file, or was built for a grid of another shape, resolution,
    origin or content.
OSError
    The file cannot be read.)");

  bind_method<GiantLUT>(m, "GiantLUT", R"(Giant lookup table (GLT): a range per cell and heading bin.

Ranges from each cell's centre are stored as uint16 (``2 * H * W * theta_bins`` bytes); a query
takes the nearest heading bin and corrects for its offset from the cell's centre.

Parameters
----------
grid : OccupancyGrid
max_range : float
    Maximum range, metres.
theta_bins : int
    Heading bins over the full turn (>= 1).
max_bytes : int
    Memory budget; a table (plus build scratch) above it raises ValueError before anything
    is allocated. Default 4 GiB.)")
      .def(py::init([](const std::shared_ptr<OccupancyGrid>& g, double max_range, int theta_bins,
                       std::size_t max_bytes) {
             py::gil_scoped_release release;
             return GiantLUT(const_grid(g), max_range, theta_bins, max_bytes);
           }), py::arg("grid"), py::arg("max_range"), py::arg("theta_bins") = kDefaultLutBins,
           py::arg("max_bytes") = GiantLUT::kDefaultMaxBytes)
      .def_static("build_bytes", [](const std::shared_ptr<OccupancyGrid>& g, int theta_bins) {
             AngleBins check(theta_bins);
             return GiantLUT::build_bytes(*g, check.count());
           }, py::arg("grid"), py::arg("theta_bins") = kDefaultLutBins,
           "Bytes a build needs (table plus scratch), compared with ``max_bytes``.")
      .def_property_readonly("theta_bins", &GiantLUT::theta_bins, "Heading bins over the full turn.")
      .def("save", [](const GiantLUT& self, const std::filesystem::path& path) {
             self.save(path.string());
           }, py::arg("path"), "Writes the table to ``path`` (see ``CDDT.save``).")
      .def_static("load", [](const std::filesystem::path& path, const std::shared_ptr<OccupancyGrid>& g,
                             std::size_t max_bytes) {
             return GiantLUT::load(path.string(), const_grid(g), max_bytes);
           }, py::arg("path"), py::arg("grid"), py::arg("max_bytes") = GiantLUT::kDefaultMaxBytes,
           "Loads a table written by ``save`` for ``grid`` (errors as ``CDDT.load``).");
}
