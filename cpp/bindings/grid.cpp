// Binds OccupancyGrid (with its distance transform) and hardware_threads.
#include "arrays.hpp"
#include "bindings.hpp"

#include "rangelib/edt.hpp"
#include "rangelib/parallel.hpp"

#include <algorithm>
#include <memory>
#include <string>
#include <vector>

namespace rangelib::bindings {
namespace {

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
  return std::make_shared<OccupancyGrid>(nonzero_bytes(a), int(a.shape(0)), int(a.shape(1)),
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

void bind_grid(py::module_& m) {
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
      .def("distance_transform", [](const OccupancyGrid& g) {
        const std::vector<float> d = distance_transform(g);
        py::array_t<float> out({g.height(), g.width()});
        std::copy(d.begin(), d.end(), out.mutable_data());
        return out;
      }, R"(Exact Euclidean distance transform: from each cell's centre to the nearest occupied
cell's centre, in cells (multiply by ``resolution`` for metres).

Returns
-------
ndarray, shape (H, W), float32
    Distances in cells; 0 in occupied cells, +inf everywhere when no cell is occupied (the
    world outside the grid counts as free).)")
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
}

}  // namespace rangelib::bindings
