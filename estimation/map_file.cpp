// Encoding and validating decoding of the map file (docs/map-format.md). All integers and
// doubles are little-endian and written byte by byte, so the file is the same on any host.
#include "estimation/map_file.hpp"

#include <Eigen/Dense>
#include <array>
#include <bit>
#include <cmath>
#include <sstream>
#include <unordered_map>

#include "rt/crc32.hpp"

namespace scooter::estimation {
namespace {

constexpr std::array<uint8_t, 8> kMagic = {'S', 'C', 'O', 'O', 'T', 'M', 'A', 'P'};
constexpr std::size_t kHeaderSize = 32;
constexpr uint32_t kTagPoints = 0x53544E50;      // "PNTS" little-endian
constexpr uint32_t kTagViewpoints = 0x57454956;  // "VIEW"
constexpr uint32_t kTagPath = 0x48544150;        // "PATH"
constexpr std::size_t kPointBytes = 5 * 8 + 4;
constexpr std::size_t kViewpointFixedBytes = 8 + 4 * 8 + 6 * 8 + 4;
constexpr std::size_t kPathBytes = 8 + 3 * 8;

class Writer {
 public:
  void u32(uint32_t v) {
    for (int i = 0; i < 4; ++i) out_.push_back(static_cast<uint8_t>(v >> (8 * i)));
  }
  void u64(uint64_t v) {
    for (int i = 0; i < 8; ++i) out_.push_back(static_cast<uint8_t>(v >> (8 * i)));
  }
  void i64(int64_t v) { u64(static_cast<uint64_t>(v)); }
  void f64(double v) { u64(std::bit_cast<uint64_t>(v)); }
  std::vector<uint8_t>& bytes() { return out_; }

 private:
  std::vector<uint8_t> out_;
};

class Reader {
 public:
  Reader(std::span<const uint8_t> bytes, std::size_t base, const std::string& source)
      : bytes_(bytes), base_(base), source_(source) {}

  [[noreturn]] void fail(const std::string& what) const { fail_at(pos_, what); }
  [[noreturn]] void fail_at(std::size_t pos, const std::string& what) const {
    std::ostringstream msg;
    msg << "map file " << source_ << ": " << what << " (at byte offset " << base_ + pos << ")";
    throw MapFileError(msg.str());
  }
  void need(std::size_t n, const std::string& what) const {
    if (bytes_.size() - pos_ < n) {
      fail("truncated: " + what + " needs " + std::to_string(n) + " bytes, " +
           std::to_string(bytes_.size() - pos_) + " remain");
    }
  }
  uint32_t u32() {
    uint32_t v = 0;
    for (int i = 0; i < 4; ++i) v |= static_cast<uint32_t>(bytes_[pos_ + i]) << (8 * i);
    pos_ += 4;
    return v;
  }
  uint64_t u64() {
    uint64_t v = 0;
    for (int i = 0; i < 8; ++i) v |= static_cast<uint64_t>(bytes_[pos_ + i]) << (8 * i);
    pos_ += 8;
    return v;
  }
  int64_t i64() { return static_cast<int64_t>(u64()); }
  void skip(std::size_t n) { pos_ += n; }
  // A double that must be finite; `what` names it in the message.
  double f64(const std::string& what) {
    const std::size_t at = pos_;
    const double v = std::bit_cast<double>(u64());
    if (!std::isfinite(v)) fail_at(at, what + " is " + (std::isnan(v) ? "NaN" : "infinite"));
    return v;
  }
  std::size_t pos() const { return pos_; }
  std::size_t remaining() const { return bytes_.size() - pos_; }

 private:
  std::span<const uint8_t> bytes_;
  std::size_t base_;
  const std::string& source_;
  std::size_t pos_ = 0;
};

std::string tag_name(uint32_t tag) {
  std::string s(4, '?');
  for (int i = 0; i < 4; ++i) {
    const char c = static_cast<char>((tag >> (8 * i)) & 0xFF);
    s[i] = (c >= 32 && c < 127) ? c : '?';
  }
  return s;
}

uint32_t section(Reader& in, uint32_t tag) {
  in.need(8, "section " + tag_name(tag) + " header");
  const std::size_t at = in.pos();
  const uint32_t found = in.u32();
  if (found != tag) {
    in.fail_at(at, "expected section " + tag_name(tag) + ", found '" + tag_name(found) + "'");
  }
  return in.u32();
}

void check_count(Reader& in, uint32_t count, std::size_t record_bytes, const std::string& what) {
  if (record_bytes > 0 && count > in.remaining() / record_bytes) {
    in.fail("truncated: " + std::to_string(count) + " " + what + " need at least " +
            std::to_string(static_cast<uint64_t>(count) * record_bytes) + " bytes, " +
            std::to_string(in.remaining()) + " remain");
  }
}

}  // namespace

uint32_t crc32(std::span<const uint8_t> bytes) {
  return rt::crc32(bytes);
}

MapContents snapshot(const ObjectMap& map, const ViewpointHistory& history,
                     std::span<const TaughtPathPose> path) {
  MapContents out;
  std::unordered_map<uint64_t, uint32_t> index;
  out.points.reserve(map.size());
  map.for_each([&](PointId id, const MapPoint& p) {
    index.emplace((static_cast<uint64_t>(id.generation) << 32) | id.slot,
                  static_cast<uint32_t>(out.points.size()));
    out.points.push_back(p);
  });
  out.viewpoints.reserve(history.size());
  for (std::size_t v = 0; v < history.size(); ++v) {
    StoredViewpoint sv;
    sv.timestamp_ns = history[v].timestamp_ns;
    sv.pose = history[v].pose;
    sv.pan_rad = history[v].pan_rad;
    for (PointId id : history.seen(v)) {
      const auto it = index.find((static_cast<uint64_t>(id.generation) << 32) | id.slot);
      if (it != index.end()) sv.seen.push_back(it->second);  // deleted points are left out
    }
    out.viewpoints.push_back(std::move(sv));
  }
  out.path.assign(path.begin(), path.end());
  return out;
}

std::vector<uint8_t> encode_map(const MapContents& contents) {
  Writer payload;
  payload.u32(kTagPoints);
  payload.u32(static_cast<uint32_t>(contents.points.size()));
  for (const MapPoint& p : contents.points) {
    payload.f64(p.position.x());
    payload.f64(p.position.y());
    payload.f64(p.covariance(0, 0));
    payload.f64(p.covariance(0, 1));
    payload.f64(p.covariance(1, 1));
    payload.u32(p.observations);
  }
  payload.u32(kTagViewpoints);
  payload.u32(static_cast<uint32_t>(contents.viewpoints.size()));
  for (const StoredViewpoint& v : contents.viewpoints) {
    payload.i64(v.timestamp_ns);
    for (int i = 0; i < 3; ++i) payload.f64(v.pose.mean(i));
    payload.f64(v.pan_rad);
    const Eigen::Matrix3d& c = v.pose.covariance;
    for (double x : {c(0, 0), c(0, 1), c(0, 2), c(1, 1), c(1, 2), c(2, 2)}) payload.f64(x);
    payload.u32(static_cast<uint32_t>(v.seen.size()));
    for (uint32_t i : v.seen) payload.u32(i);
  }
  payload.u32(kTagPath);
  payload.u32(static_cast<uint32_t>(contents.path.size()));
  for (const TaughtPathPose& p : contents.path) {
    payload.i64(p.timestamp_ns);
    for (int i = 0; i < 3; ++i) payload.f64(p.pose(i));
  }

  const std::vector<uint8_t>& body = payload.bytes();
  Writer header;
  for (uint8_t b : kMagic) header.bytes().push_back(b);
  header.u32(kMapFormatVersion);
  header.u32(static_cast<uint32_t>(kHeaderSize));
  header.u64(body.size());
  header.u32(crc32(body));
  header.u32(crc32(header.bytes()));
  std::vector<uint8_t> out = std::move(header.bytes());
  out.insert(out.end(), body.begin(), body.end());
  return out;
}

MapContents decode_map(std::span<const uint8_t> bytes, const std::string& source) {
  Reader head(bytes, 0, source);
  head.need(kHeaderSize, "the header");
  if (!std::equal(kMagic.begin(), kMagic.end(), bytes.begin())) {
    head.fail("not a scooterd map file (magic is not SCOOTMAP)");
  }
  head.skip(kMagic.size());
  const uint32_t version = head.u32();
  if (version > kMapFormatVersion) {
    head.fail_at(8, "format version " + std::to_string(version) +
                        " is newer than this build reads (" + std::to_string(kMapFormatVersion) +
                        ")");
  }
  if (version == 0) head.fail_at(8, "format version 0 is not valid");
  const uint32_t header_size = head.u32();
  const uint64_t payload_size = head.u64();
  const uint32_t payload_crc = head.u32();
  const uint32_t header_crc = head.u32();
  const uint32_t header_actual = crc32(bytes.first(28));
  if (header_crc != header_actual) {
    std::ostringstream msg;
    msg << "wrong header checksum: stored 0x" << std::hex << header_crc << ", computed 0x"
        << header_actual;
    head.fail_at(28, msg.str());
  }
  if (header_size != kHeaderSize) {
    head.fail_at(12, "header size " + std::to_string(header_size) + ", expected " +
                         std::to_string(kHeaderSize));
  }
  const std::size_t available = bytes.size() - kHeaderSize;
  if (payload_size > available) {
    head.fail_at(kHeaderSize, "truncated: the header announces a payload of " +
                                  std::to_string(payload_size) + " bytes, only " +
                                  std::to_string(available) + " follow");
  }
  if (payload_size < available) {
    head.fail_at(kHeaderSize + payload_size,
                 std::to_string(available - payload_size) + " bytes after the payload");
  }
  const auto payload = bytes.subspan(kHeaderSize);
  const uint32_t actual = crc32(payload);
  if (actual != payload_crc) {
    std::ostringstream msg;
    msg << "wrong payload checksum: stored 0x" << std::hex << payload_crc << ", computed 0x"
        << actual << " (the file is damaged)";
    head.fail_at(24, msg.str());
  }

  Reader in(payload, kHeaderSize, source);
  MapContents out;
  const uint32_t n_points = section(in, kTagPoints);
  check_count(in, n_points, kPointBytes, "points");
  out.points.resize(n_points);
  for (uint32_t i = 0; i < n_points; ++i) {
    const std::string what = "point " + std::to_string(i);
    const std::size_t at = in.pos();
    MapPoint& p = out.points[i];
    p.position.x() = in.f64(what + " x");
    p.position.y() = in.f64(what + " y");
    const double cxx = in.f64(what + " covariance xx");
    const double cxy = in.f64(what + " covariance xy");
    const double cyy = in.f64(what + " covariance yy");
    p.covariance << cxx, cxy, cxy, cyy;
    if (!(cxx > 0.0 && cyy > 0.0 && cxx * cyy - cxy * cxy > 0.0)) {
      std::ostringstream msg;
      msg << what << ": covariance [[" << cxx << ", " << cxy << "], [" << cxy << ", " << cyy
          << "]] is not positive definite";
      in.fail_at(at, msg.str());
    }
    p.observations = in.u32();
  }
  const uint32_t n_views = section(in, kTagViewpoints);
  check_count(in, n_views, kViewpointFixedBytes, "viewpoints");
  out.viewpoints.resize(n_views);
  for (uint32_t v = 0; v < n_views; ++v) {
    const std::string what = "viewpoint " + std::to_string(v);
    in.need(kViewpointFixedBytes, what);
    StoredViewpoint& sv = out.viewpoints[v];
    sv.timestamp_ns = in.i64();
    sv.pose.mean.x() = in.f64(what + " x");
    sv.pose.mean.y() = in.f64(what + " y");
    sv.pose.mean.z() = in.f64(what + " theta");
    sv.pan_rad = in.f64(what + " pan");
    const std::size_t cov_at = in.pos();
    std::array<double, 6> c{};
    for (double& x : c) x = in.f64(what + " covariance");
    sv.pose.covariance << c[0], c[1], c[2], c[1], c[3], c[4], c[2], c[4], c[5];
    const Eigen::LLT<Eigen::Matrix3d> llt(sv.pose.covariance);
    const bool all_zero = sv.pose.covariance.isZero(0.0);  // an exactly known pose is allowed
    if (!all_zero && llt.info() != Eigen::Success) {
      in.fail_at(cov_at, what + ": pose covariance is not positive definite");
    }
    const uint32_t n_seen = in.u32();
    check_count(in, n_seen, 4, what + " point indices");
    sv.seen.resize(n_seen);
    for (uint32_t k = 0; k < n_seen; ++k) {
      const std::size_t at = in.pos();
      sv.seen[k] = in.u32();
      if (sv.seen[k] >= n_points) {
        in.fail_at(at, what + " refers to point " + std::to_string(sv.seen[k]) + ", there are " +
                           std::to_string(n_points));
      }
    }
  }
  const uint32_t n_path = section(in, kTagPath);
  check_count(in, n_path, kPathBytes, "path poses");
  out.path.resize(n_path);
  for (uint32_t i = 0; i < n_path; ++i) {
    const std::string what = "path pose " + std::to_string(i);
    out.path[i].timestamp_ns = in.i64();
    out.path[i].pose.x() = in.f64(what + " x");
    out.path[i].pose.y() = in.f64(what + " y");
    out.path[i].pose.z() = in.f64(what + " theta");
  }
  if (in.remaining() != 0) {
    in.fail(std::to_string(in.remaining()) + " unexpected bytes after the PATH section");
  }
  return out;
}

void restore(const MapContents& contents, ObjectMap& map, ViewpointHistory& history) {
  if (contents.points.size() > map.capacity()) {
    throw MapFileError("map has " + std::to_string(contents.points.size()) +
                       " points, more than the configured capacity " +
                       std::to_string(map.capacity()));
  }
  for (std::size_t i = 0; i < contents.points.size(); ++i) {
    const MapPoint& p = contents.points[i];
    const Eigen::Matrix2d& c = p.covariance;
    if (!p.position.allFinite() || !c.allFinite() || !(c(0, 0) > 0.0 && c(1, 1) > 0.0) ||
        !(c(0, 0) * c(1, 1) - c(0, 1) * c(1, 0) > 0.0) || c(0, 1) != c(1, 0)) {
      throw MapFileError("point " + std::to_string(i) +
                         " is not finite or its covariance is not symmetric positive definite");
    }
  }
  std::size_t ids = 0;
  for (const auto& v : contents.viewpoints) {
    ids += v.seen.size();
    for (uint32_t i : v.seen) {
      if (i >= contents.points.size()) {
        throw MapFileError("a viewpoint refers to point " + std::to_string(i) + ", there are " +
                           std::to_string(contents.points.size()));
      }
    }
  }
  if (contents.viewpoints.size() > history.capacity() || ids > history.id_capacity()) {
    throw MapFileError("map has " + std::to_string(contents.viewpoints.size()) +
                       " viewpoints with " + std::to_string(ids) +
                       " point ids, more than the configured capacity (" +
                       std::to_string(history.capacity()) + " viewpoints, " +
                       std::to_string(history.id_capacity()) + " ids)");
  }
  map.clear();
  history.clear();
  std::vector<PointId> id_of(contents.points.size());
  for (std::size_t i = 0; i < contents.points.size(); ++i) {
    id_of[i] = *map.insert(contents.points[i]);  // fits and is valid: checked above
  }
  std::vector<PointId> seen;
  for (const auto& v : contents.viewpoints) {
    seen.clear();
    for (uint32_t i : v.seen) seen.push_back(id_of[i]);
    history.add(v.timestamp_ns, v.pose, v.pan_rad, seen);  // fits: checked above
  }
}

}  // namespace scooter::estimation
