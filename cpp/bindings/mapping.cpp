// Binds LogOddsGrid.
#include "arrays.hpp"
#include "bindings.hpp"

#include "rangelib/mapping.hpp"

#include <memory>

namespace rangelib::bindings {
namespace {

std::shared_ptr<LogOddsGrid> make_log_odds(const std::array<int, 2>& shape, double resolution,
                                           const Triple& origin, double l_occ, double l_free,
                                           double l_0, double l_min, double l_max, double alpha,
                                           double clear_range) {
  MappingParams p;
  p.l_occ = l_occ, p.l_free = l_free, p.l_0 = l_0, p.l_min = l_min, p.l_max = l_max;
  p.alpha = alpha, p.clear_range = clear_range;
  return std::make_shared<LogOddsGrid>(shape[0], shape[1], resolution, to_pose(origin), p);
}

void integrate(LogOddsGrid& grid, const py::object& poses_obj, const py::object& angles_obj,
               const py::object& ranges_obj, double max_range, int threads) {
  const DoubleArray poses = poses_array(poses_obj, "poses");
  const DoubleArray angles = vector_array(angles_obj, "angles");
  const DoubleArray ranges = real_array(ranges_obj, "ranges");
  if (ranges.ndim() != 2 || ranges.shape(0) != poses.shape(0) || ranges.shape(1) != angles.shape(0))
    throw py::value_error("ranges must have shape (N, K) = (" + std::to_string(poses.shape(0)) +
                          ", " + std::to_string(angles.shape(0)) + ") for " +
                          std::to_string(poses.shape(0)) + " poses and " +
                          std::to_string(angles.shape(0)) + " angles, got " + shape_of(ranges));
  py::gil_scoped_release release;
  grid.integrate(poses.data(), std::size_t(poses.shape(0)), angles.data(),
                 std::size_t(angles.shape(0)), ranges.data(), max_range, threads);
}

}  // namespace

void bind_mapping(py::module_& m) {
  py::class_<LogOddsGrid, std::shared_ptr<LogOddsGrid>>(m, "LogOddsGrid",
                                                        R"(A log-odds occupancy grid built from scans at known poses.

Occupancy-grid mapping of Probabilistic Robotics, Tables 9.1 and 9.2: a beam with reading z
frees the cells it leaves at a distance <= z and marks occupied the cell holding the reading and
those it enters before z + alpha, each cell walked exactly (Amanatides-Woo); a beam that hits
nothing (z >= max_range) frees the cells it leaves within ``clear_range``. A scan updates a cell
at most once, occupied before free, by ``l_occ - l_0`` or ``l_free - l_0``; a call to
``integrate`` adds its scans' updates and then clamps each updated cell to [l_min, l_max].
The defaults are OctoMap's (hit 0.7, miss 0.4, clamped to [0.12, 0.97]).

Parameters
----------
shape : (int, int)
    (H, W): rows along +y, columns along +x, as OccupancyGrid.
resolution : float
    Metres per cell.
origin : (float, float, float)
    World pose ``(x, y, yaw)`` of the lower-left corner of cell (0, 0), as in ROS map_server.
l_occ, l_free, l_0 : float
    Log-odds of the inverse sensor model at or past a reading, before it, and the prior
    (every cell starts at ``l_0``); ``l_occ > l_0 > l_free``.
l_min, l_max : float
    Clamping bounds, ``l_min <= l_0 <= l_max``.
alpha : float
    Metres past a reading also marked occupied (0: the hit cell only).
clear_range : float
    Metres a beam that hits nothing clears (0: none).)")
      .def(py::init(&make_log_odds), py::arg("shape"), py::arg("resolution"),
           py::arg("origin") = Triple{0.0, 0.0, 0.0}, py::kw_only(),
           py::arg("l_occ") = MappingParams{}.l_occ, py::arg("l_free") = MappingParams{}.l_free,
           py::arg("l_0") = MappingParams{}.l_0, py::arg("l_min") = MappingParams{}.l_min,
           py::arg("l_max") = MappingParams{}.l_max, py::arg("alpha") = MappingParams{}.alpha,
           py::arg("clear_range") = MappingParams{}.clear_range)
      .def_property_readonly("shape", [](const LogOddsGrid& g) {
        return py::make_tuple(g.height(), g.width());
      }, "(H, W): rows, columns.")
      .def_property_readonly("resolution", &LogOddsGrid::resolution, "Metres per cell.")
      .def_property_readonly("origin", [](const LogOddsGrid& g) {
        return py::make_tuple(g.origin().x, g.origin().y, g.origin().theta);
      }, "World pose (x, y, yaw) of the grid's lower-left corner.")
      .def_property_readonly("params", [](const LogOddsGrid& g) {
        const MappingParams& p = g.params();
        py::dict d;
        d["l_occ"] = p.l_occ, d["l_free"] = p.l_free, d["l_0"] = p.l_0, d["l_min"] = p.l_min;
        d["l_max"] = p.l_max, d["alpha"] = p.alpha, d["clear_range"] = p.clear_range;
        return d;
      }, "The model's parameters, by keyword.")
      .def_property_readonly("logodds", [](py::object self) {
        LogOddsGrid& g = self.cast<LogOddsGrid&>();
        return py::array_t<float>({g.height(), g.width()}, g.data(), self);
      }, "The log-odds, shape (H, W), float32: a writable view, alive as long as the grid.")
      .def("integrate", &integrate, py::arg("poses"), py::arg("angles"), py::arg("ranges"),
           py::arg("max_range"), py::kw_only(), py::arg("threads") = 0,
           R"(Integrate scans at known sensor poses.

Parameters
----------
poses : array_like, shape (N, 3)
    Sensor (laser) poses ``(x, y, theta)`` in the world frame, metres and radians; a scan with a
    non-finite pose is skipped.
angles : array_like, shape (K,)
    Beam angles relative to the sensor heading, radians.
ranges : array_like, shape (N, K)
    Readings, metres: NaN or negative = no reading, ``>= max_range`` = hit nothing.
max_range : float
    Metres; ``inf`` when every finite reading is a hit.
threads : int
    Worker threads, 0 = all cores; each takes a block of scans. Results do not depend on it.)");
}

}  // namespace rangelib::bindings
