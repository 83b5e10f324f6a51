// The queries every method shares, bound once: each method's binding adds its constructor and
// its own members to the class this returns.
#pragma once

#include "arrays.hpp"

#include "rangelib/batch.hpp"
#include "rangelib/beam_sensor_model.hpp"
#include "rangelib/sensor_table.hpp"

#include <optional>
#include <string>
#include <type_traits>

namespace rangelib::bindings {

inline const char* const kCalcRangeDoc = R"(Range of one ray.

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

inline const char* const kManyDoc = R"(Ranges of many rays.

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

inline const char* const kRepeatDoc = R"(Ranges of a fan of beams from each pose.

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

inline const char* const kSensorDoc = R"(Beam-model likelihood of one scan for each pose, fused with the ray casting.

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

/// Binds the queries every method shares; the caller adds the constructor.
template <class M>
py::class_<M> bind_queries(py::module_& m, const char* name, const char* doc) {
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
              const py::object& metres_per_cell, const Triple& sensor_offset,
              const py::object& squash, bool log, const py::object& out, int threads) {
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
             const SensorModelParams params{
                 optional_real_number(metres_per_cell, "metres_per_cell"), to_pose(sensor_offset),
                 real_number(squash, "squash"), log};
             return with_output(weights_output(out, py::ssize_t(n)), {py::ssize_t(n)}, [&](auto* w) {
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
           py::arg("sensor_offset") = Triple{0.0, 0.0, 0.0}, py::arg("squash") = 1.0,
           py::arg("log") = false, py::arg("out") = py::none(), py::arg("threads") = 0,
           kSensorDoc);
  return cls;
}

}  // namespace rangelib::bindings
