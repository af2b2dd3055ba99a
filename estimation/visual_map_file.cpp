// The visual map file (see visual_map_file.hpp and docs/map-format.md).
#include "estimation/visual_map_file.hpp"

#include <array>
#include <bit>
#include <cmath>
#include <cstring>
#include <limits>

#include "rt/crc32.hpp"

namespace scooter::estimation {
namespace {

static_assert(std::endian::native == std::endian::little, "the file is little-endian");

constexpr std::array<char, 8> kMagic = {'S', 'C', 'V', 'I', 'S', 'M', 'A', 'P'};
// Bounds that keep a corrupt count from asking for absurd memory before the data runs out.
constexpr uint32_t kMaxDim = 1u << 20;

class Writer {
 public:
  template <typename T>
  void put(T v) {
    const size_t at = bytes_.size();
    bytes_.resize(at + sizeof(T));
    std::memcpy(bytes_.data() + at, &v, sizeof(T));
  }
  void f64(double v) { put<double>(v); }
  void i32(int v) { put<int32_t>(static_cast<int32_t>(v)); }
  void u32(size_t v) { put<uint32_t>(static_cast<uint32_t>(v)); }
  void vec(const Eigen::VectorXd& v) {
    for (Eigen::Index i = 0; i < v.size(); ++i) f64(v[i]);
  }
  void v2(const Eigen::Vector2d& v) {
    f64(v.x());
    f64(v.y());
  }
  void sym(const Eigen::Matrix2d& m) {
    f64(m(0, 0));
    f64(m(0, 1));
    f64(m(1, 1));
  }
  std::vector<uint8_t>& bytes() { return bytes_; }

 private:
  std::vector<uint8_t> bytes_;
};

class Reader {
 public:
  Reader(std::span<const uint8_t> bytes, size_t base, const std::string& source)
      : bytes_(bytes), base_(base), source_(source) {}
  [[noreturn]] void fail(const std::string& what) const {
    throw VisualMapFileError(source_ + ": visual map file, byte " + std::to_string(base_ + at_) +
                             ": " + what);
  }
  template <typename T>
  T get(const char* what) {
    if (bytes_.size() - at_ < sizeof(T)) {
      fail(std::string("payload ends inside ") + what + " (expected " + std::to_string(sizeof(T)) +
           " more bytes)");
    }
    T v;
    std::memcpy(&v, bytes_.data() + at_, sizeof(T));
    at_ += sizeof(T);
    return v;
  }
  double f64(const char* what) {
    const double v = get<double>(what);
    if (!std::isfinite(v)) fail(std::string(what) + " is not finite");
    return v;
  }
  int i32(const char* what) { return get<int32_t>(what); }
  uint32_t count(const char* what, uint32_t max) {
    const uint32_t n = get<uint32_t>(what);
    if (n > max)
      fail(std::string(what) + " is " + std::to_string(n) + ", expected at most " +
           std::to_string(max));
    // Each counted item takes at least 8 bytes: a count beyond the rest is corrupt.
    if (static_cast<uint64_t>(n) * 8 > bytes_.size() - at_) {
      fail(std::string(what) + " is " + std::to_string(n) + ", more than the " +
           std::to_string(bytes_.size() - at_) + " bytes left can hold");
    }
    return n;
  }
  Eigen::VectorXd vec(Eigen::Index n, const char* what) {
    Eigen::VectorXd v(n);
    for (Eigen::Index i = 0; i < n; ++i) v[i] = f64(what);
    return v;
  }
  Eigen::Vector2d v2(const char* what) {
    const double x = f64(what);
    return {x, f64(what)};
  }
  Eigen::Matrix2d sym(const char* what) {
    Eigen::Matrix2d m;
    m(0, 0) = f64(what);
    m(0, 1) = m(1, 0) = f64(what);
    m(1, 1) = f64(what);
    return m;
  }
  bool done() const { return at_ == bytes_.size(); }

 private:
  std::span<const uint8_t> bytes_;
  size_t base_;
  size_t at_ = 0;
  const std::string& source_;
};

void put_params(Writer& w, const VisualMapParams& p) {
  w.i32(p.attention.window_px);
  w.i32(p.attention.suppression_px);
  w.i32(p.attention.max_candidates);
  w.i32(p.attention.border_px);
  w.f64(p.attention.min_density_fraction);
  w.i32(p.patch_px);
  w.i32(p.subtract_mean ? 1 : 0);
  w.i32(p.pca_dims);
  w.i32(p.search_px);
  w.f64(p.match_threshold);
  w.i32(p.min_observations);
  w.i32(p.landmark_rank);
  w.f64(p.image_weight_per_px);
  w.f64(p.pose_weight_per_m);
  w.i32(p.max_iterations);
  w.f64(p.convergence_m);
  w.f64(p.outlier_scale);
  w.f64(p.consistency_sigma);
  w.f64(p.min_sigma_m);
  w.f64(p.min_spread_m);
  w.f64(p.unresolved_sigma_m);
  w.f64(p.refine_radius_m);
  w.f64(p.refine_min_sigma_px);
  w.f64(p.refine_gate_sigma);
}

VisualMapParams get_params(Reader& r, uint32_t version) {
  VisualMapParams p;
  p.attention.window_px = r.i32("attention window");
  p.attention.suppression_px = r.i32("attention suppression");
  p.attention.max_candidates = r.i32("attention max candidates");
  p.attention.border_px = r.i32("attention border");
  p.attention.min_density_fraction = r.f64("attention min density fraction");
  p.patch_px = r.i32("patch_px");
  const int mean = r.i32("subtract_mean");
  if (mean != 0 && mean != 1)
    r.fail("subtract_mean is " + std::to_string(mean) + ", expected 0 or 1");
  p.subtract_mean = mean == 1;
  p.pca_dims = r.i32("pca_dims");
  p.search_px = r.i32("search_px");
  p.match_threshold = r.f64("match_threshold");
  p.min_observations = r.i32("min_observations");
  p.landmark_rank = r.i32("landmark_rank");
  p.image_weight_per_px = r.f64("image_weight");
  p.pose_weight_per_m = r.f64("pose_weight");
  p.max_iterations = r.i32("max_iterations");
  p.convergence_m = r.f64("convergence_m");
  p.outlier_scale = r.f64("outlier_scale");
  p.consistency_sigma = r.f64("consistency_sigma");
  p.min_sigma_m = r.f64("min_sigma_m");
  p.min_spread_m = r.f64("min_spread_m");
  p.unresolved_sigma_m = r.f64("unresolved_sigma_m");
  if (version >= 2) {
    p.refine_radius_m = r.f64("refine_radius_m");
    p.refine_min_sigma_px = r.f64("refine_min_sigma_px");
    p.refine_gate_sigma = r.f64("refine_gate_sigma");
  } else {
    p.refine_radius_m = 0.0;  // version 1 localized with the merge alone
  }
  try {
    p.validate();
  } catch (const std::invalid_argument& e) {
    r.fail(std::string("parameters out of range: ") + e.what());
  }
  return p;
}

uint32_t load_u32(std::span<const uint8_t> b, size_t at) {
  uint32_t v;
  std::memcpy(&v, b.data() + at, 4);
  return v;
}

}  // namespace

std::vector<uint8_t> encode_visual_map(const StoredVisualMap& map) {
  const VisualMapModel& m = map.model;
  Writer w;
  w.f64(map.heading_rad);
  w.put<uint32_t>(map.map_crc);
  put_params(w, m.params);
  w.i32(m.width);
  w.i32(m.height);
  w.v2(m.origin);
  w.sym(m.training_spread);
  w.i32(m.stats.training_images);
  w.i32(m.stats.bootstrap_image);
  w.i32(m.stats.prototypes_created);
  w.f64(m.stats.mean_observations);
  w.f64(m.stats.mean_cv_sigma_m);
  w.u32(static_cast<size_t>(m.pca.rows()));
  w.u32(static_cast<size_t>(m.pca.cols()));
  for (Eigen::Index c = 0; c < m.pca.cols(); ++c) w.vec(m.pca.col(c));
  w.u32(m.landmarks.size());
  for (const TrackedLandmark& t : m.landmarks) {
    w.vec(t.prototype);
    w.v2(t.bias);
    w.sym(t.covariance);
    w.v2(t.centroid);
    w.u32(t.observations.size());
    for (const TrackedObservation& o : t.observations) {
      w.vec(o.encoding);
      w.v2(o.image_px);
      w.v2(o.position);
    }
  }
  const std::vector<uint8_t>& payload = w.bytes();
  std::vector<uint8_t> out(kVisualMapHeaderBytes);
  std::memcpy(out.data(), kMagic.data(), kMagic.size());
  const uint32_t version = kVisualMapFormatVersion, flags = 0;
  const uint64_t size = payload.size();
  const uint32_t payload_crc = rt::crc32(payload);
  std::memcpy(out.data() + 8, &version, 4);
  std::memcpy(out.data() + 12, &flags, 4);
  std::memcpy(out.data() + 16, &size, 8);
  std::memcpy(out.data() + 24, &payload_crc, 4);
  const uint32_t header_crc = rt::crc32(std::span<const uint8_t>(out.data(), 28));
  std::memcpy(out.data() + 28, &header_crc, 4);
  out.insert(out.end(), payload.begin(), payload.end());
  return out;
}

StoredVisualMap decode_visual_map(std::span<const uint8_t> bytes, const std::string& source) {
  const auto fail = [&](size_t at, const std::string& what) -> VisualMapFileError {
    return VisualMapFileError(source + ": visual map file, byte " + std::to_string(at) + ": " +
                              what);
  };
  if (bytes.size() < kVisualMapHeaderBytes) {
    throw fail(bytes.size(), "truncated: " + std::to_string(bytes.size()) +
                                 " bytes, expected a header of " +
                                 std::to_string(kVisualMapHeaderBytes));
  }
  if (std::memcmp(bytes.data(), kMagic.data(), kMagic.size()) != 0) {
    throw fail(0, "bad magic: not a visual map file (expected \"SCVISMAP\")");
  }
  if (rt::crc32(bytes.first(28)) != load_u32(bytes, 28)) {
    throw fail(28, "header checksum does not match: the header is corrupt");
  }
  const uint32_t version = load_u32(bytes, 8);
  if (version < 1 || version > kVisualMapFormatVersion) {
    throw fail(8, "version " + std::to_string(version) + ", expected 1.." +
                      std::to_string(kVisualMapFormatVersion) + " (written by another scooterd?)");
  }
  uint64_t size = 0;
  std::memcpy(&size, bytes.data() + 16, 8);
  const uint64_t have = bytes.size() - kVisualMapHeaderBytes;
  if (size != have) {
    throw fail(bytes.size(), (size > have ? "truncated: " : "trailing bytes: ") +
                                 std::to_string(have) + " payload bytes, the header says " +
                                 std::to_string(size));
  }
  const std::span<const uint8_t> payload = bytes.subspan(kVisualMapHeaderBytes);
  if (rt::crc32(payload) != load_u32(bytes, 24)) {
    throw fail(kVisualMapHeaderBytes, "payload checksum does not match: the file is corrupt");
  }
  Reader r(payload, kVisualMapHeaderBytes, source);
  StoredVisualMap out;
  out.heading_rad = r.f64("heading");
  out.map_crc = r.get<uint32_t>("map checksum");
  VisualMapModel& m = out.model;
  m.params = get_params(r, version);
  m.width = r.i32("image width");
  m.height = r.i32("image height");
  if (m.width < 16 || m.height < 16 || m.width > 16384 || m.height > 16384) {
    r.fail("image size " + std::to_string(m.width) + "x" + std::to_string(m.height) +
           ", expected 16..16384 px each");
  }
  m.origin = r.v2("origin");
  m.training_spread = r.sym("training spread");
  m.stats.training_images = r.i32("training images");
  m.stats.bootstrap_image = r.i32("bootstrap image");
  m.stats.prototypes_created = r.i32("prototypes");
  m.stats.mean_observations = r.f64("mean observations");
  m.stats.mean_cv_sigma_m = r.f64("mean error sigma");
  const uint32_t rows = r.count("subspace rows", kMaxDim);
  const uint32_t cols = r.count("subspace columns", kMaxDim);
  if (rows != static_cast<uint32_t>(m.params.patch_px * m.params.patch_px) || cols < 1 ||
      cols > static_cast<uint32_t>(m.params.pca_dims)) {
    r.fail("subspace of " + std::to_string(rows) + "x" + std::to_string(cols) + ", expected " +
           std::to_string(m.params.patch_px * m.params.patch_px) + " rows and 1.." +
           std::to_string(m.params.pca_dims) + " columns");
  }
  m.pca.resize(rows, cols);
  for (uint32_t c = 0; c < cols; ++c) m.pca.col(c) = r.vec(rows, "subspace");
  const uint32_t landmarks = r.count("landmark count", kMaxDim);
  m.landmarks.resize(landmarks);
  for (TrackedLandmark& t : m.landmarks) {
    t.prototype = r.vec(cols, "prototype");
    t.bias = r.v2("error model bias");
    t.covariance = r.sym("error model covariance");
    t.centroid = r.v2("landmark centroid");
    const uint32_t n = r.count("observation count", kMaxDim);
    if (n < 2) r.fail("a landmark with " + std::to_string(n) + " observations, expected >= 2");
    t.observations.resize(n);
    for (TrackedObservation& o : t.observations) {
      o.encoding = r.vec(cols, "observation encoding");
      o.image_px = r.v2("observation image position");
      o.position = r.v2("observation position");
    }
  }
  if (!r.done()) r.fail("bytes left after the last landmark");
  m.stats.landmarks = static_cast<int>(landmarks);
  try {
    VisualMap check(m);  // the map's own checks (positive-definite error models, sizes)
  } catch (const std::invalid_argument& e) {
    throw fail(kVisualMapHeaderBytes, std::string("does not make a visual map: ") + e.what());
  }
  return out;
}

}  // namespace scooter::estimation
