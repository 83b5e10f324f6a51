#include "rangelib/structure_file.hpp"

#include <algorithm>
#include <cerrno>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <limits>
#include <system_error>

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

/// Bytes of a file as a message may show them: printable ASCII as is, others as \xNN (a
/// message must be valid UTF-8 to reach Python).
std::string printable(const char* bytes, std::size_t n) {
  std::string out;
  for (std::size_t i = 0; i < n && bytes[i] != 0; ++i) {
    const unsigned char b = static_cast<unsigned char>(bytes[i]);
    if (b >= 0x20 && b < 0x7f) {
      out += char(b);
    } else {
      char hex[8];
      std::snprintf(hex, sizeof hex, "\\x%02x", b);
      out += hex;
    }
  }
  return out;
}

/// FileError for `path` with the errno of the failed call (if it set one).
FileError file_error(const std::string& message, const std::string& path) {
  return FileError(message, path, errno);
}

/// A directory opens as a stream on Linux and then reads as garbage: refused up front.
void refuse_directory(const std::string& path, const char* doing) {
  std::error_code ec;
  if (std::filesystem::is_directory(path, ec))
    throw FileError("cannot " + std::string(doing) + " " + path + ": it is a directory", path,
                    EISDIR);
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
    : path_(path) {
  refuse_directory(path, "write a structure to");
  errno = 0;
  out_.open(path, std::ios::binary | std::ios::trunc);
  if (!out_) throw file_error("cannot open " + path + " for writing", path);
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
  if (!out_) throw file_error("failed writing " + path_, path_);
}

StructureReader::StructureReader(const std::string& path, const char* kind,
                                 const OccupancyGrid& grid)
    : path_(path) {
  refuse_directory(path, "read a structure from");
  errno = 0;
  in_.open(path, std::ios::binary);
  if (!in_) throw file_error("cannot open " + path + " for reading", path);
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
    throw std::invalid_argument(path + " holds a " + printable(h.kind, sizeof h.kind) +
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
  // Checked here, before any size in the header is used, so that a corrupt one is named.
  if (!(h.theta_bins >= 1) || !(h.max_range > 0.0) ||
      !(h.max_range <= std::numeric_limits<float>::max()))
  {
    char range[32];
    std::snprintf(range, sizeof range, "%.17g", h.max_range);
    throw std::invalid_argument(path + " is corrupt (its header has theta_bins = " +
                                std::to_string(h.theta_bins) + ", max_range = " + range + ")");
  }
  params_ = {h.max_range, h.theta_bins, h.flags};
}

std::string StructureReader::name(const std::string& message) const {
  if (message.compare(0, path_.size(), path_) == 0) return message;
  return path_ + " is corrupt or cannot be loaded: " + message;
}

void StructureReader::raw(void* p, std::size_t bytes) {
  if (bytes > remaining_ || !in_.read(static_cast<char*>(p), std::streamsize(bytes)))
    throw std::invalid_argument(path_ + " is truncated");
  remaining_ -= bytes;
}

}  // namespace rangelib
