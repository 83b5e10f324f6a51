// The Python module rangelib._rangelib. The bindings only convert: checks and defaults are the
// library's, and its std::invalid_argument / std::out_of_range reach Python as ValueError /
// IndexError (pybind11's translation), a FileError as OSError.
#include "bindings.hpp"

#include "rangelib/structure_file.hpp"

#include <exception>

PYBIND11_MODULE(_rangelib, m) {
  namespace py = pybind11;
  using namespace rangelib::bindings;
  m.doc() = "rangelib: fast 2D ray casting on occupancy grids (C++ core).";
  py::register_exception_translator([](std::exception_ptr p) {
    try {
      if (p) std::rethrow_exception(p);
    } catch (const rangelib::FileError& e) {
      if (e.errno_value == 0) {
        PyErr_SetString(PyExc_OSError, e.what());
        return;
      }
      // OSError(errno, message, filename) is the subclass its errno names (IsADirectoryError).
      const py::object error = py::reinterpret_borrow<py::object>(PyExc_OSError)(
          e.errno_value, e.what(), e.path);
      PyErr_SetObject(reinterpret_cast<PyObject*>(Py_TYPE(error.ptr())), error.ptr());
    }
  });
  bind_sensor_table(m);
  bind_grid(m);
  bind_exact_methods(m);
  bind_cddt(m);
  bind_giant_lut(m);
  bind_likelihood_field(m);
  bind_mapping(m);
  bind_filter_core(m);
}
