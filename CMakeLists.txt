cmake_minimum_required(VERSION 3.18)
project(rangelib LANGUAGES CXX)

set(CMAKE_CXX_STANDARD 17)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
set(CMAKE_POSITION_INDEPENDENT_CODE ON)
if(NOT CMAKE_BUILD_TYPE)
  set(CMAKE_BUILD_TYPE Release)
endif()

option(RANGELIB_NATIVE "Optimize for the building machine (-march=native)" ON)
option(RANGELIB_PYTHON "Build the pybind11 module" ON)
option(RANGELIB_BENCHMARKS "Build the Google Benchmark microbenchmarks" OFF)
# Sanitizers to build with, e.g. "address,undefined" or "thread" (CI's sanitizer runs): then
# -O1 -g, and no LTO or stripping, which would hide or fight them.
set(RANGELIB_SANITIZE "" CACHE STRING "Sanitizers (-fsanitize=...) for the library and module")
if(RANGELIB_SANITIZE)
  set(CMAKE_CXX_FLAGS_RELEASE "-DNDEBUG")
  set(rangelib_optimize -O1 -g -fno-omit-frame-pointer -fsanitize=${RANGELIB_SANITIZE})
  set(rangelib_module_extras NO_EXTRAS)
else()
  set(rangelib_optimize -O3)
  set(rangelib_module_extras)
endif()

find_package(Eigen3 3.3 REQUIRED NO_MODULE)
find_package(Threads REQUIRED)

add_library(rangelib STATIC
  cpp/src/angle_bins.cpp
  cpp/src/grid.cpp
  cpp/src/edt.cpp
  cpp/src/parallel.cpp
  cpp/src/cddt.cpp
  cpp/src/giant_lut.cpp
  cpp/src/structure_file.cpp
  cpp/src/likelihood_field.cpp
  cpp/src/mapping.cpp
  cpp/src/clusters.cpp
  cpp/src/resampling.cpp
  cpp/src/filter_core.cpp
  cpp/src/filter_resample.cpp
)
# Its loop of std::floor vectorizes only without -ftrapping-math (see the file).
set_source_files_properties(cpp/src/angle_bins.cpp PROPERTIES COMPILE_OPTIONS -fno-trapping-math)
# No FMA contraction: its vector and scalar paths must give the same bits in every build (the
# FMAs it needs it asks for).
set_source_files_properties(cpp/src/likelihood_field.cpp PROPERTIES COMPILE_OPTIONS -ffp-contract=off)
# Its Box-Muller square roots vectorize only without errno (their arguments are never negative),
# its floors only without -ftrapping-math; its batches of Philox blocks, sines and cosines run
# fastest in the widest vectors (nothing without AVX-512; no option here changes a value).
include(CheckCXXCompilerFlag)
check_cxx_compiler_flag(-mprefer-vector-width=512 RANGELIB_HAS_VECTOR_WIDTH)
set(filter_core_options -fno-math-errno -fno-trapping-math)
if(RANGELIB_HAS_VECTOR_WIDTH)
  list(APPEND filter_core_options -mprefer-vector-width=512)
endif()
set_source_files_properties(cpp/src/filter_core.cpp PROPERTIES COMPILE_OPTIONS "${filter_core_options}")
# Their per-particle loops (buckets, systematic positions) vectorize only without -ftrapping-math.
list(REMOVE_ITEM filter_core_options -fno-math-errno)
set_source_files_properties(cpp/src/clusters.cpp cpp/src/resampling.cpp PROPERTIES COMPILE_OPTIONS "${filter_core_options}")
# Its cells and values match the numpy reference only without fused multiply-adds.
set_source_files_properties(cpp/src/mapping.cpp PROPERTIES COMPILE_OPTIONS -ffp-contract=off)
target_include_directories(rangelib PUBLIC cpp/include)
target_link_libraries(rangelib PUBLIC Eigen3::Eigen Threads::Threads)
# No floating-point contraction: where GCC fused a multiply-add depended on the inlining
# context, so one ray's range differed between calls (a start point on a cell edge fell on
# either side of it); the kernels that want a fused multiply-add ask for it (std::fma).
target_compile_options(rangelib PUBLIC ${rangelib_optimize} -ffp-contract=off -Wall -Wextra -Wpedantic)
if(RANGELIB_SANITIZE)
  target_link_options(rangelib PUBLIC -fsanitize=${RANGELIB_SANITIZE})
endif()
if(RANGELIB_NATIVE)
  target_compile_options(rangelib PUBLIC -march=native)
endif()

if(RANGELIB_PYTHON)
  find_package(Python 3.9 REQUIRED COMPONENTS Interpreter Development.Module)
  find_package(pybind11 CONFIG REQUIRED)
  pybind11_add_module(_rangelib ${rangelib_module_extras}
    cpp/bindings/module.cpp
    cpp/bindings/arrays.cpp
    cpp/bindings/grid.cpp
    cpp/bindings/sensor_table.cpp
    cpp/bindings/exact_methods.cpp
    cpp/bindings/cddt.cpp
    cpp/bindings/giant_lut.cpp
    cpp/bindings/likelihood_field.cpp
    cpp/bindings/mapping.cpp
    cpp/bindings/filter_core.cpp
  )
  target_link_libraries(_rangelib PRIVATE rangelib)
  install(TARGETS _rangelib DESTINATION rangelib)
  # The source tree's git commit (with "-dirty" for uncommitted changes), for
  # localizer.version.code_version(): a sweep keys its cases by it. Empty outside a git checkout.
  find_package(Git QUIET)
  set(LOCALIZER_GIT_COMMIT "")
  if(GIT_FOUND)
    execute_process(COMMAND ${GIT_EXECUTABLE} rev-parse HEAD WORKING_DIRECTORY ${CMAKE_CURRENT_SOURCE_DIR}
                    OUTPUT_VARIABLE LOCALIZER_GIT_COMMIT OUTPUT_STRIP_TRAILING_WHITESPACE ERROR_QUIET RESULT_VARIABLE git_status)
    if(git_status EQUAL 0)
      execute_process(COMMAND ${GIT_EXECUTABLE} status --porcelain --untracked-files=no WORKING_DIRECTORY ${CMAKE_CURRENT_SOURCE_DIR}
                      OUTPUT_VARIABLE git_changes OUTPUT_STRIP_TRAILING_WHITESPACE ERROR_QUIET)
      if(NOT git_changes STREQUAL "")
        string(APPEND LOCALIZER_GIT_COMMIT "-dirty")
      endif()
    else()
      set(LOCALIZER_GIT_COMMIT "")
    endif()
  endif()
  file(WRITE ${CMAKE_CURRENT_BINARY_DIR}/build_info.json "{\"git_commit\": \"${LOCALIZER_GIT_COMMIT}\"}\n")
  install(FILES ${CMAKE_CURRENT_BINARY_DIR}/build_info.json DESTINATION localizer RENAME _build_info.json)
endif()

if(RANGELIB_BENCHMARKS)
  find_package(benchmark REQUIRED)
  find_package(PNG REQUIRED)  # the benchmark maps are PNGs (Debian libpng-dev)
  add_executable(rangelib_bench cpp/bench/bench_rangelib.cpp)
  target_link_libraries(rangelib_bench PRIVATE rangelib benchmark::benchmark PNG::PNG)
endif()
