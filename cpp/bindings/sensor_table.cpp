// Binds SensorTable.
#include "arrays.hpp"
#include "bindings.hpp"

#include "rangelib/sensor_table.hpp"

namespace rangelib::bindings {

void bind_sensor_table(py::module_& m) {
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

}

}  // namespace rangelib::bindings
