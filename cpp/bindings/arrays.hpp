// The numpy side of the bindings: arrays checked for dtype and shape and turned into the
// pointers and counts the library takes, and outputs filled with the GIL released.
#pragma once

#include "rangelib/grid.hpp"

#include <pybind11/numpy.h>
#include <pybind11/pybind11.h>
#include <pybind11/stl.h>  // in every binding file: Triple and std::optional arguments

#include <array>
#include <cstdint>
#include <memory>
#include <optional>
#include <string>
#include <vector>

namespace rangelib::bindings {

namespace py = pybind11;

using DoubleArray = py::array_t<double, py::array::c_style | py::array::forcecast>;
/// A pose or origin (x, y, theta) as Python passes it.
using Triple = std::array<double, 3>;

inline Pose2 to_pose(const Triple& t) { return {t[0], t[1], t[2]}; }

/// The library's methods hold their grid as const; Python holds it as mutable (shared_ptr).
inline std::shared_ptr<const OccupancyGrid> const_grid(const std::shared_ptr<OccupancyGrid>& g) {
  return g;
}

/// A shape as numpy prints it: "(3,)", "(4, 2)".
std::string shape_of(const py::array& a);

/// `obj` as a double if it is a real number (Python or numpy, not a string), else a one-line
/// TypeError naming the argument `name`.
double real_number(const py::handle& obj, const char* name);
/// real_number, or none for None.
std::optional<double> optional_real_number(const py::handle& obj, const char* name);

/// `obj` as a C-contiguous float64 array, if it holds real numbers (float or integer).
DoubleArray real_array(const py::handle& obj, const char* name);
/// An (N, 3) array of poses (x, y, theta).
DoubleArray poses_array(const py::handle& obj, const char* name = "poses");
/// A (K,) array.
DoubleArray vector_array(const py::handle& obj, const char* name);
/// A sensor-model table as a square, non-empty float64 array (its values are checked in C++).
DoubleArray table_array(const py::handle& obj);
/// An (M, 2) array of points (x, y).
DoubleArray points_array(const py::handle& obj, const char* name = "points");
/// `out` for n per-pose weights: a new float64 array when None, else `out` itself once checked
/// (a float64 numpy array; its shape and layout are checked by with_output).
py::object weights_output(const py::object& out, py::ssize_t n);
/// The cells of a 2D array as bytes, row-major: 1 where nonzero.
std::vector<std::uint8_t> nonzero_bytes(const py::array& a);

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

}  // namespace rangelib::bindings
