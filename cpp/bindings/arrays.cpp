#include "arrays.hpp"

namespace rangelib::bindings {

std::string shape_of(const py::array& a) {
  std::string s = "(";
  for (py::ssize_t i = 0; i < a.ndim(); ++i) s += (i ? ", " : "") + std::to_string(a.shape(i));
  return s + (a.ndim() == 1 ? ",)" : ")");
}

double real_number(const py::handle& obj, const char* name) {
  if (!PyUnicode_Check(obj.ptr()) && !PyBytes_Check(obj.ptr())) {
    const double v = PyFloat_AsDouble(obj.ptr());
    if (!(v == -1.0 && PyErr_Occurred())) return v;
    PyErr_Clear();
  }
  throw py::type_error(std::string(name) + " must be a real number, got " +
                       std::string(py::str(py::type::of(obj).attr("__name__"))));
}

std::optional<double> optional_real_number(const py::handle& obj, const char* name) {
  if (obj.is_none()) return std::nullopt;
  return real_number(obj, name);
}

DoubleArray real_array(const py::handle& obj, const char* name) {
  py::array a = py::array::ensure(obj);
  const char kind = a ? a.dtype().kind() : 'O';
  if (kind != 'f' && kind != 'i' && kind != 'u')
    throw py::type_error(std::string(name) + " must be an array of real numbers, got " +
                         (a ? "dtype " + std::string(py::str(a.dtype())) : "a non-array"));
  return DoubleArray::ensure(a);
}

DoubleArray poses_array(const py::handle& obj, const char* name) {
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

DoubleArray points_array(const py::handle& obj, const char* name) {
  DoubleArray a = real_array(obj, name);
  if (a.ndim() != 2 || a.shape(1) != 2)
    throw py::value_error(std::string(name) + " must have shape (M, 2) of (x, y), got " + shape_of(a));
  return a;
}

py::object weights_output(const py::object& out, py::ssize_t n) {
  if (out.is_none()) return py::array_t<double>(n);
  if (!py::isinstance<py::array>(out) ||
      !py::reinterpret_borrow<py::array>(out).dtype().is(py::dtype::of<double>()))
    throw py::type_error("out must be a float64 array");
  return out;
}

DoubleArray table_array(const py::handle& obj) {
  DoubleArray a = real_array(obj, "table");
  if (a.ndim() != 2 || a.shape(0) != a.shape(1) || a.shape(0) == 0)
    throw py::value_error("table must be a non-empty square (T, T) array, got " + shape_of(a));
  return a;
}

std::vector<std::uint8_t> nonzero_bytes(const py::array& a) {
  const py::array nonzero = py::module_::import("numpy").attr("not_equal")(a, 0);
  const auto bytes =
      py::array_t<std::uint8_t, py::array::c_style | py::array::forcecast>::ensure(nonzero);
  return std::vector<std::uint8_t>(bytes.data(), bytes.data() + bytes.size());
}

}  // namespace rangelib::bindings
