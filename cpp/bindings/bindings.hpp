// The binding of each part of the module, called by module.cpp.
#pragma once

#include <pybind11/pybind11.h>

namespace rangelib::bindings {

void bind_grid(pybind11::module_& m);           // OccupancyGrid, hardware_threads
void bind_sensor_table(pybind11::module_& m);   // SensorTable
void bind_exact_methods(pybind11::module_& m);  // Bresenham, RayMarching
void bind_cddt(pybind11::module_& m);           // CDDT
void bind_giant_lut(pybind11::module_& m);      // GiantLUT
void bind_likelihood_field(pybind11::module_& m);  // LikelihoodField
void bind_mapping(pybind11::module_& m);        // LogOddsGrid
void bind_filter_core(pybind11::module_& m);    // FilterCore, samplers, clusters, estimate

}  // namespace rangelib::bindings
