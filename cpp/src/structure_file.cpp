#include "rangelib/structure_file.hpp"

#include <algorithm>
#include <cstring>

namespace rangelib {
namespace {

constexpr char kMagic[8] = {'R', 'A', 'N', 'G', 'E', 'L', 'I', 'B'};
constexpr std::uint32_t kVersion = 1;

/// The fixed-size part of a structure file.
struct Header {
  char magic[8];
  char kind[8];
  std::uint32_t version;
  std::int32_t height, width, theta_bins;
  double resolution, origin_x, origin_y, origin_theta, max_range;
  std::uint64_t grid_hash;
  std::uint32_t flags, reserved;
};

void copy_kind(char (&dst)[8], const char* kind) {
  std::memset(dst, 0, sizeof dst);
  std::memcpy(dst, kind, std::min(sizeof dst, std::strlen(kind)));
}

}  // namespace

std::uint64_t grid_hash(const OccupancyGrid& grid) {
  std::uint64_t h = 1469598103934665603ull;
  const auto mix = [&h](std::uint64_t v) {
    h ^= v;
    h *= 1099511628211ull;
  };
  mix(std::uint64_t(grid.height()));
  mix(std::uint64_t(grid.width()));
  for (std::uint8_t c : grid.cells()) mix(c != 0);
  return h;
}

StructureWriter::StructureWriter(const std::string& path, const char* kind,
                                 const OccupancyGrid& grid, const StructureParams& params)
    : path_(path), out_(path, std::ios::binary | std::ios::trunc) {
  if (!out_) throw FileError("cannot open " + path + " for writing");
  Header h{};
  std::memcpy(h.magic, kMagic, sizeof kMagic);
  copy_kind(h.kind, kind);
  h.version = kVersion;
  h.height = grid.height();
  h.width = grid.width();
  h.theta_bins = params.theta_bins;
  h.resolution = grid.resolution();
  h.origin_x = grid.origin().x;
  h.origin_y = grid.origin().y;
  h.origin_theta = grid.origin().theta;
  h.max_range = params.max_range;
  h.grid_hash = grid_hash(grid);
  h.flags = params.flags;
  raw(&h, sizeof h);
}

void StructureWriter::raw(const void* p, std::size_t bytes) {
  out_.write(static_cast<const char*>(p), std::streamsize(bytes));
}

void StructureWriter::close() {
  out_.close();
  if (!out_) throw FileError("failed writing " + path_);
}

StructureReader::StructureReader(const std::string& path, const char* kind,
                                 const OccupancyGrid& grid)
    : path_(path), in_(path, std::ios::binary) {
  if (!in_) throw FileError("cannot open " + path + " for reading");
  in_.seekg(0, std::ios::end);
  remaining_ = std::uint64_t(in_.tellg());
  in_.seekg(0);
  Header h{};
  if (remaining_ < sizeof h || !in_.read(reinterpret_cast<char*>(&h), sizeof h) ||
      std::memcmp(h.magic, kMagic, sizeof kMagic) != 0)
    throw std::invalid_argument(path + " is not a rangelib structure file");
  remaining_ -= sizeof h;
  char want[8];
  copy_kind(want, kind);
  if (std::memcmp(h.kind, want, sizeof want) != 0)
    throw std::invalid_argument(path + " holds a " + std::string(h.kind, strnlen(h.kind, 8)) +
                                " structure, not a " + kind);
  if (h.version != kVersion)
    throw std::invalid_argument(path + " has format version " + std::to_string(h.version) +
                                ", this rangelib reads version " + std::to_string(kVersion));
  const auto mismatch = [&](const std::string& what) {
    return std::invalid_argument(path + " was built for a grid of another " + what +
                                 "; build it again for this grid");
  };
  if (h.height != grid.height() || h.width != grid.width())
    throw mismatch("shape (" + std::to_string(h.height) + ", " + std::to_string(h.width) +
                   ") than (" + std::to_string(grid.height()) + ", " +
                   std::to_string(grid.width()) + ")");
  if (h.resolution != grid.resolution())
    throw mismatch("resolution (" + std::to_string(h.resolution) + " m)");
  if (h.origin_x != grid.origin().x || h.origin_y != grid.origin().y ||
      h.origin_theta != grid.origin().theta)
    throw mismatch("origin");
  if (h.grid_hash != grid_hash(grid)) throw mismatch("content (occupied cells differ)");
  params_ = {h.max_range, h.theta_bins, h.flags};
}

void StructureReader::raw(void* p, std::size_t bytes) {
  if (bytes > remaining_ || !in_.read(static_cast<char*>(p), std::streamsize(bytes)))
    throw std::invalid_argument(path_ + ": file is truncated");
  remaining_ -= bytes;
}

}  // namespace rangelib
