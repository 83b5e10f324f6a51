// Files holding a built structure (CDDT, GiantLUT) so that a slow build is paid once. The header
// records what the structure was built for, and loading refuses a file built for another grid.
#pragma once

#include "rangelib/grid.hpp"

#include <cstdint>
#include <fstream>
#include <memory>
#include <stdexcept>
#include <string>
#include <utility>
#include <vector>

namespace rangelib {

/// A file could not be opened, read or written (Python: OSError, or the subclass its errno
/// names, e.g. IsADirectoryError).
struct FileError : std::runtime_error {
  FileError(const std::string& message, std::string file, int error_number)
      : std::runtime_error(message), path(std::move(file)), errno_value(error_number) {}
  std::string path;
  int errno_value;  ///< 0 when there is none
};

/// 64-bit FNV-1a hash of the grid's shape and cells: a built structure is valid for one grid.
std::uint64_t grid_hash(const OccupancyGrid& grid);

/// The parameters a structure was built with, besides its grid.
struct StructureParams {
  double max_range;      ///< metres
  int theta_bins;
  std::uint32_t flags;   ///< per kind (CDDT: bit 0 = pruned)
};

/// Writes a structure file: a header (magic, `kind`, format version, grid shape, resolution,
/// origin, grid hash, `params`), then the arrays the caller writes with `write`. Native byte
/// order (little-endian on the machines we build for).
class StructureWriter {
 public:
  StructureWriter(const std::string& path, const char* kind, const OccupancyGrid& grid,
                  const StructureParams& params);
  template <class T, class Alloc>
  void write(const std::vector<T, Alloc>& a) {
    const std::uint64_t n = a.size();
    raw(&n, sizeof n);
    raw(a.data(), n * sizeof(T));
  }
  /// Flushes and closes; throws FileError if anything failed.
  void close();

 private:
  void raw(const void* p, std::size_t bytes);
  std::string path_;
  std::ofstream out_;
};

/// Reads a structure file written by StructureWriter for `grid`. The constructor throws
/// std::invalid_argument when the file is not a `kind` structure file or was built for a grid
/// of another shape, resolution, origin or content, saying which.
class StructureReader {
 public:
  StructureReader(const std::string& path, const char* kind, const OccupancyGrid& grid);
  const StructureParams& params() const { return params_; }
  /// Returns f(), with any std::invalid_argument or std::length_error it throws (a corrupt
  /// file, a budget exceeded) naming the file.
  template <class F>
  auto named(F&& f) -> decltype(f()) {
    try {
      return f();
    } catch (const std::invalid_argument& e) {
      throw std::invalid_argument(name(e.what()));
    } catch (const std::length_error& e) {
      throw std::invalid_argument(name(e.what()));
    }
  }
  template <class T, class Allocator = std::allocator<T>>
  std::vector<T, Allocator> read() {
    std::uint64_t n = 0;
    raw(&n, sizeof n);
    if (n > remaining_ / sizeof(T)) throw std::invalid_argument(path_ + " is truncated");
    std::vector<T, Allocator> a(n);
    raw(a.data(), n * sizeof(T));
    return a;
  }

 private:
  void raw(void* p, std::size_t bytes);
  /// `message` with the file's name in front, unless it starts with it.
  std::string name(const std::string& message) const;
  std::string path_;
  std::ifstream in_;
  std::uint64_t remaining_ = 0;
  StructureParams params_{};
};

}  // namespace rangelib
