// The appearance-based visual map: encoding, tracking, pose from one landmark, robust merging
// (see visual_map.hpp).
#include "estimation/visual_map.hpp"

#include <Eigen/Dense>
#include <Eigen/SVD>
#include <algorithm>
#include <cmath>
#include <limits>
#include <numeric>
#include <stdexcept>
#include <string>

#if defined(__x86_64__) || defined(__i386__)
#include <immintrin.h>
#define SCOOTER_HAVE_X86 1
#endif

namespace scooter::estimation {
namespace {

// The local search's encodings as correlations: out[d][oy][ox] = sum over the patch of
// region[oy + ky][ox + kx] * U_d[ky][kx], for every principal direction d (kernels: one
// patch x patch row-major direction after another) and every search offset (out_w x out_w).
// region rows are `stride` floats apart and padded so that 8 floats from any offset are
// readable. The same products as U^T times the search's patch matrix, with no matrix built.
void correlate_scalar(const float* region, int stride, const float* kernels, int patch, int dims,
                      int out_w, float* out) {
  for (int d = 0; d < dims; ++d) {
    const float* u = kernels + static_cast<ptrdiff_t>(d) * patch * patch;
    for (int oy = 0; oy < out_w; ++oy) {
      for (int ox = 0; ox < out_w; ++ox) {
        float acc = 0.0f;
        for (int ky = 0; ky < patch; ++ky) {
          const float* r = region + static_cast<ptrdiff_t>(oy + ky) * stride + ox;
          const float* k = u + static_cast<ptrdiff_t>(ky) * patch;
          for (int kx = 0; kx < patch; ++kx) acc += r[kx] * k[kx];
        }
        out[(static_cast<ptrdiff_t>(d) * out_w + oy) * out_w + ox] = acc;
      }
    }
  }
}

#ifdef SCOOTER_HAVE_X86
// Eight search offsets of a row per register; each kernel weight broadcast once per row.
__attribute__((target("avx2,fma"))) void correlate_avx2(const float* region, int stride,
                                                        const float* kernels, int patch, int dims,
                                                        int out_w, float* out) {
  alignas(32) float lanes[8];
  for (int d = 0; d < dims; ++d) {
    const float* u = kernels + static_cast<ptrdiff_t>(d) * patch * patch;
    for (int oy = 0; oy < out_w; ++oy) {
      for (int ox0 = 0; ox0 < out_w; ox0 += 8) {
        __m256 acc0 = _mm256_setzero_ps(), acc1 = _mm256_setzero_ps();
        for (int ky = 0; ky < patch; ++ky) {
          const float* r = region + static_cast<ptrdiff_t>(oy + ky) * stride + ox0;
          const float* k = u + static_cast<ptrdiff_t>(ky) * patch;
          int kx = 0;
          for (; kx + 1 < patch; kx += 2) {
            acc0 = _mm256_fmadd_ps(_mm256_set1_ps(k[kx]), _mm256_loadu_ps(r + kx), acc0);
            acc1 = _mm256_fmadd_ps(_mm256_set1_ps(k[kx + 1]), _mm256_loadu_ps(r + kx + 1), acc1);
          }
          if (kx < patch) {
            acc0 = _mm256_fmadd_ps(_mm256_set1_ps(k[kx]), _mm256_loadu_ps(r + kx), acc0);
          }
        }
        _mm256_store_ps(lanes, _mm256_add_ps(acc0, acc1));
        const int n = std::min(8, out_w - ox0);
        float* o = out + (static_cast<ptrdiff_t>(d) * out_w + oy) * out_w + ox0;
        for (int i = 0; i < n; ++i) o[i] = lanes[i];
      }
    }
  }
}

bool cpu_has_avx2_fma() {
  return __builtin_cpu_supports("avx2") != 0 && __builtin_cpu_supports("fma") != 0;
}
#else
bool cpu_has_avx2_fma() {
  return false;
}
#endif

void require(bool ok, const std::string& field, double value, const char* expected) {
  if (!ok) {
    throw std::invalid_argument("visual_map: " + field + " = " + std::to_string(value) +
                                ", expected " + expected);
  }
}

// Squared distances between every column of a (search encodings) and of b (prototypes):
// rows of the result are a's columns.
Eigen::MatrixXd squared_distances(const Eigen::MatrixXd& a, const Eigen::MatrixXd& b) {
  Eigen::MatrixXd d = -2.0 * a.transpose() * b;
  d.colwise() += a.colwise().squaredNorm().transpose();
  d.rowwise() += b.colwise().squaredNorm();
  return d.cwiseMax(0.0);
}

double median_of(std::vector<double> values) {
  const size_t n = values.size();
  std::sort(values.begin(), values.end());
  return n % 2 == 1 ? values[n / 2] : 0.5 * (values[n / 2 - 1] + values[n / 2]);
}

cv::Size checked_size(const std::vector<TrainingImage>& images) {
  if (images.size() < 3) {
    throw std::invalid_argument("visual_map: " + std::to_string(images.size()) +
                                " training images, expected at least 3");
  }
  const cv::Size size = images.front().grey.size();
  for (size_t i = 0; i < images.size(); ++i) {
    const TrainingImage& im = images[i];
    if (im.grey.empty() || im.grey.type() != CV_8UC1) {
      throw std::invalid_argument("visual_map: training image " + std::to_string(i) +
                                  " is not an 8-bit grey image (expected CV_8UC1)");
    }
    if (im.grey.size() != size) {
      throw std::invalid_argument(
          "visual_map: training image " + std::to_string(i) + " is " +
          std::to_string(im.grey.cols) + "x" + std::to_string(im.grey.rows) + ", expected " +
          std::to_string(size.width) + "x" + std::to_string(size.height) + " as image 0");
    }
    if (!im.position.allFinite()) {
      throw std::invalid_argument("visual_map: training image " + std::to_string(i) +
                                  " has a non-finite position");
    }
  }
  return size;
}

// A landmark's image position near a camera position c: the least-squares plane
// uv = uv0 + G (c' - c) through its training observations within radius of c (at least its
// nearest kMinNeighbours, so that an estimate off the training grid still has a plane to
// descend), and the covariance of the plane's residuals (with a floor). nullopt when too few
// observations or when they do not spread in both directions (no plane).
struct LocalPlane {
  Eigen::Vector2d uv = Eigen::Vector2d::Zero();
  Eigen::Matrix2d gradient = Eigen::Matrix2d::Zero();  // px per m
  Eigen::Matrix2d covariance = Eigen::Matrix2d::Identity();
};

std::optional<LocalPlane> local_plane(const TrackedLandmark& t, const Eigen::Vector2d& c,
                                      double radius_m, double min_sigma_px,
                                      std::vector<std::pair<double, int>>& by_distance) {
  // Five observations leave two degrees of freedom for the residuals of a plane (three); nine
  // are a 3 x 3 patch of a grid.
  constexpr int kMinObservations = 5;
  constexpr size_t kMinNeighbours = 9;
  // The positions' standard deviation across their weakest direction, as a fraction of the
  // radius: below it the plane's slope in that direction is mostly noise.
  constexpr double kMinSpread = 0.2;
  by_distance.clear();
  for (size_t i = 0; i < t.observations.size(); ++i) {
    by_distance.emplace_back((t.observations[i].position - c).squaredNorm(), static_cast<int>(i));
  }
  std::sort(by_distance.begin(), by_distance.end());
  size_t n = 0;
  while (n < by_distance.size() &&
         (by_distance[n].first <= radius_m * radius_m || n < kMinNeighbours)) {
    ++n;
  }
  if (n < static_cast<size_t>(kMinObservations)) return std::nullopt;
  Eigen::Matrix3d ata = Eigen::Matrix3d::Zero();
  Eigen::Matrix<double, 3, 2> atb = Eigen::Matrix<double, 3, 2>::Zero();
  for (size_t k = 0; k < n; ++k) {
    const TrackedObservation& o = t.observations[static_cast<size_t>(by_distance[k].second)];
    const Eigen::Vector2d d = o.position - c;
    const Eigen::Vector3d row(d.x(), d.y(), 1.0);
    ata += row * row.transpose();
    atb += row * o.image_px.transpose();
  }
  const double count = static_cast<double>(n);
  const Eigen::Vector2d mean = ata.block<2, 1>(0, 2) / count;
  const Eigen::Matrix2d spread = ata.topLeftCorner<2, 2>() / count - mean * mean.transpose();
  const Eigen::SelfAdjointEigenSolver<Eigen::Matrix2d> eig(spread);
  if (std::sqrt(std::max(0.0, eig.eigenvalues()[0])) < kMinSpread * radius_m) return std::nullopt;
  const Eigen::Matrix<double, 3, 2> x = ata.ldlt().solve(atb);
  LocalPlane p;
  p.gradient = x.topRows<2>().transpose();
  p.uv = x.row(2).transpose();
  Eigen::Matrix2d second = Eigen::Matrix2d::Zero();
  for (size_t k = 0; k < n; ++k) {
    const TrackedObservation& o = t.observations[static_cast<size_t>(by_distance[k].second)];
    const Eigen::Vector2d e = o.image_px - p.uv - p.gradient * (o.position - c);
    second += e * e.transpose();
  }
  p.covariance = second / (count - 3.0) + min_sigma_px * min_sigma_px * Eigen::Matrix2d::Identity();
  return p;
}

// The image position a camera at the training heading would see for one turned left by yaw
// that saw uv (a rotation about the vertical axis through the optical centre, exact): a ray
// at alpha to the right of the turned camera's axis is at alpha - yaw from the training one.
Eigen::Vector2d derotate(const Eigen::Vector2d& uv, double yaw, const CameraYaw& cam) {
  const double alpha = std::atan((uv.x() - cam.cx_px) / cam.focal_px);
  const double a = alpha - yaw;
  return {cam.cx_px + cam.focal_px * std::tan(a),
          cam.cy_px + (uv.y() - cam.cy_px) * std::cos(alpha) / std::cos(a)};
}

}  // namespace

void VisualMapParams::validate() const {
  attention.validate();
  require(patch_px >= 3 && patch_px % 2 == 1 && patch_px <= 101, "patch_px", patch_px,
          "an odd number of pixels in 3..101");
  require(pca_dims >= 1 && pca_dims <= 1000, "pca_dims", pca_dims, "1..1000");
  require(search_px >= 0 && search_px <= 20, "search_px", search_px, "0..20 px");
  require(match_threshold > 0.0 && match_threshold <= 2.0, "match_threshold", match_threshold,
          "(0, 2] (distance of unit vectors)");
  require(min_observations >= 3 && min_observations <= 100000, "min_observations", min_observations,
          "3..100000");
  require(landmark_rank >= 1 && landmark_rank <= 1000, "landmark_rank", landmark_rank, "1..1000");
  require(image_weight_per_px > 0.0 && std::isfinite(image_weight_per_px), "image_weight_per_px",
          image_weight_per_px, "a positive number");
  require(pose_weight_per_m > 0.0 && std::isfinite(pose_weight_per_m), "pose_weight_per_m",
          pose_weight_per_m, "a positive number");
  require(max_iterations >= 1 && max_iterations <= 1000000, "max_iterations", max_iterations,
          "1..1000000");
  require(convergence_m > 0.0 && std::isfinite(convergence_m), "convergence_m", convergence_m,
          "a positive number of metres");
  require(outlier_scale > 0.0 && std::isfinite(outlier_scale), "outlier_scale", outlier_scale,
          "a positive number of sigmas");
  require(consistency_sigma >= 0.0 && std::isfinite(consistency_sigma), "consistency_sigma",
          consistency_sigma, "0 (off) or a positive number of sigmas");
  require(min_sigma_m > 0.0 && std::isfinite(min_sigma_m), "min_sigma_m", min_sigma_m,
          "a positive number of metres");
  require(min_spread_m >= 0.0 && std::isfinite(min_spread_m), "min_spread_m", min_spread_m,
          "0 (off) or a positive number of metres");
  require(unresolved_sigma_m > 0.0 && std::isfinite(unresolved_sigma_m), "unresolved_sigma_m",
          unresolved_sigma_m, "a positive number of metres");
  require(refine_radius_m >= 0.0 && std::isfinite(refine_radius_m), "refine_radius_m",
          refine_radius_m, "0 (off) or a positive number of metres");
  require(refine_min_sigma_px > 0.0 && std::isfinite(refine_min_sigma_px), "refine_min_sigma_px",
          refine_min_sigma_px, "a positive number of pixels");
  require(refine_gate_sigma > 0.0 && std::isfinite(refine_gate_sigma), "refine_gate_sigma",
          refine_gate_sigma, "a positive number of sigmas");
  require(attention.border_px >= patch_px / 2 + search_px, "attention.border_px",
          attention.border_px, "at least patch_px / 2 + search_px (the patch stays inside)");
}

std::optional<Eigen::VectorXd> appearance_vector(const cv::Mat& grey, int x, int y, int patch_px,
                                                 bool subtract_mean) {
  const int r = patch_px / 2;
  if (x - r < 0 || y - r < 0 || x + r >= grey.cols || y + r >= grey.rows) return std::nullopt;
  Eigen::VectorXd v(patch_px * patch_px);
  int i = 0;
  for (int row = y - r; row <= y + r; ++row) {
    const uint8_t* p = grey.ptr<uint8_t>(row);
    for (int col = x - r; col <= x + r; ++col) v[i++] = p[col];
  }
  if (subtract_mean) v.array() -= v.mean();
  const double norm = v.norm();
  if (!(norm > 1e-9)) return std::nullopt;
  return v / norm;
}

Eigen::MatrixXd principal_directions(const Eigen::MatrixXd& prototypes, int dims) {
  if (prototypes.cols() < 1 || prototypes.rows() < 1) {
    throw std::invalid_argument("visual_map: principal directions of an empty prototype set");
  }
  const Eigen::BDCSVD<Eigen::MatrixXd> svd(prototypes, Eigen::ComputeThinU);
  const Eigen::VectorXd& s = svd.singularValues();
  const double floor = s.size() > 0 ? s[0] * 1e-9 : 0.0;
  Eigen::Index keep = 0;
  while (keep < s.size() && keep < dims && s[keep] > floor) ++keep;
  return svd.matrixU().leftCols(std::max<Eigen::Index>(keep, 1));
}

LandmarkSubspace::LandmarkSubspace(const Eigen::MatrixXd& features, int rank) {
  if (features.cols() < 2 || features.rows() < 3) {
    throw std::invalid_argument(
        "visual_map: a landmark subspace needs at least 2 feature "
        "vectors of at least 3 values, got " +
        std::to_string(features.cols()) + " of " + std::to_string(features.rows()));
  }
  // Sim and Dudek Eq. (3): F = U_F W V^T.
  const Eigen::JacobiSVD<Eigen::MatrixXd> svd(features, Eigen::ComputeThinU);
  const Eigen::Index keep =
      std::min<Eigen::Index>({rank, svd.matrixU().cols(), features.rows() - 1});
  basis_ = svd.matrixU().leftCols(keep);
  cc_ = basis_.bottomRows<2>() * basis_.bottomRows<2>().transpose();
}

LandmarkSubspace::Recovery LandmarkSubspace::recover(const Eigen::VectorXd& known,
                                                     const Eigen::Vector2d& c0, int max_iterations,
                                                     double tolerance) const {
  // Eq. (4) g = U_F^T f, Eq. (5) f' = U_F g; the c of f' goes back into f (Fig. 6). With
  // f = [known; c] and U_F = [U_k; U_c] that is c' = U_c U_k^T known + U_c U_c^T c: the known
  // part is projected once, and each iteration is a 2x2 step (the same arithmetic, reordered).
  const Eigen::Index n = basis_.rows();
  const Eigen::Vector2d b = basis_.bottomRows<2>() * (basis_.topRows(n - 2).transpose() * known);
  Recovery r;
  r.c = c0;
  for (int it = 1; it <= max_iterations; ++it) {
    const Eigen::Vector2d c = b + cc_ * r.c;
    const double step = (c - r.c).norm();
    r.c = c;
    r.iterations = it;
    if (step < tolerance) {
      r.converged = true;
      break;
    }
  }
  return r;
}

Eigen::Vector2d LandmarkSubspace::fixed_point(const Eigen::VectorXd& known) const {
  const Eigen::Index n = basis_.rows();
  const Eigen::MatrixXd p = basis_ * basis_.transpose();
  const Eigen::Matrix2d a = Eigen::Matrix2d::Identity() - p.bottomRightCorner<2, 2>();
  const Eigen::Vector2d b = p.bottomLeftCorner(2, n - 2) * known;
  return a.fullPivLu().solve(b);
}

std::vector<bool> reject_outliers(const std::vector<PositionEstimate>& estimates, double scale) {
  std::vector<bool> keep(estimates.size(), false);
  if (estimates.empty()) return keep;
  std::vector<double> xs, ys, traces;
  for (const PositionEstimate& e : estimates) {
    xs.push_back(e.position.x());
    ys.push_back(e.position.y());
    traces.push_back(e.covariance.trace());
  }
  // 001 VI: the median estimate and the median covariance (that of the median trace; an
  // element-wise median need not be positive definite).
  const Eigen::Vector2d median(median_of(xs), median_of(ys));
  std::vector<size_t> order(estimates.size());
  std::iota(order.begin(), order.end(), 0);
  std::sort(order.begin(), order.end(), [&](size_t a, size_t b) {
    return traces[a] != traces[b] ? traces[a] < traces[b] : a < b;
  });
  const Eigen::Matrix2d cm = estimates[order[(order.size() - 1) / 2]].covariance;
  const Eigen::Matrix2d info = cm.inverse();
  for (size_t i = 0; i < estimates.size(); ++i) {
    const Eigen::Vector2d d = estimates[i].position - median;
    keep[i] = d.dot(info * d) <= scale * scale;
  }
  return keep;
}

int reject_inconsistent(const std::vector<PositionEstimate>& estimates, std::vector<bool>& keep,
                        double gate_sigma) {
  if (keep.size() != estimates.size()) {
    throw std::invalid_argument("visual_map: consistency test of " +
                                std::to_string(estimates.size()) + " estimates with " +
                                std::to_string(keep.size()) + " flags");
  }
  // The merge of all kept estimates in information form; the merge of all but i is the same
  // less i's information (Smith and Cheeseman's merge is order-free), so a round is O(n).
  Eigen::Matrix2d info = Eigen::Matrix2d::Zero();
  Eigen::Vector2d weighted = Eigen::Vector2d::Zero();
  int kept = 0;
  for (size_t i = 0; i < estimates.size(); ++i) {
    if (!keep[i]) continue;
    const Eigen::Matrix2d w = estimates[i].covariance.inverse();
    info += w;
    weighted += w * estimates[i].position;
    ++kept;
  }
  const double gate2 = gate_sigma * gate_sigma;
  int dropped = 0;
  while (kept > 2) {
    size_t worst = estimates.size();
    double worst_d2 = gate2;
    for (size_t i = 0; i < estimates.size(); ++i) {
      if (!keep[i]) continue;
      const PositionEstimate& e = estimates[i];
      const Eigen::Matrix2d w = e.covariance.inverse();
      const Eigen::Matrix2d others_cov = (info - w).inverse();
      const Eigen::Vector2d others = others_cov * (weighted - w * e.position);
      const Eigen::Vector2d d = e.position - others;
      const double d2 = d.dot((e.covariance + others_cov).inverse() * d);
      if (d2 > worst_d2) {
        worst_d2 = d2;
        worst = i;
      }
    }
    if (worst == estimates.size()) break;
    const Eigen::Matrix2d w = estimates[worst].covariance.inverse();
    info -= w;
    weighted -= w * estimates[worst].position;
    keep[worst] = false;
    --kept;
    ++dropped;
  }
  return dropped;
}

std::optional<PositionEstimate> merge_estimates(const std::vector<PositionEstimate>& estimates,
                                                const std::vector<bool>& keep) {
  if (keep.size() != estimates.size()) {
    throw std::invalid_argument("visual_map: merge of " + std::to_string(estimates.size()) +
                                " estimates with " + std::to_string(keep.size()) + " flags");
  }
  // Smith and Cheeseman's merge, applied in turn: K = C1 (C1 + C2)^-1, x = x1 + K (x2 - x1),
  // C = C1 - K C1; in information form, the same for any order.
  Eigen::Matrix2d info = Eigen::Matrix2d::Zero();
  Eigen::Vector2d weighted = Eigen::Vector2d::Zero();
  int n = 0;
  for (size_t i = 0; i < estimates.size(); ++i) {
    if (!keep[i]) continue;
    const Eigen::Matrix2d w = estimates[i].covariance.inverse();
    info += w;
    weighted += w * estimates[i].position;
    ++n;
  }
  if (n == 0) return std::nullopt;
  PositionEstimate merged;
  merged.covariance = info.inverse();
  merged.position = merged.covariance * weighted;
  return merged;
}

int most_consistent(const std::vector<double>& consistency) {
  int best = -1;
  for (size_t i = 0; i < consistency.size(); ++i) {
    if (!std::isfinite(consistency[i])) continue;
    if (best < 0 || consistency[i] < consistency[static_cast<size_t>(best)]) {
      best = static_cast<int>(i);
    }
  }
  return best;
}

VisualMap::VisualMap(const std::vector<TrainingImage>& images, const VisualMapParams& params)
    : params_((params.validate(), params)),
      width_(checked_size(images).width),
      height_(checked_size(images).height),
      attention_(params.attention, width_, height_) {
  const size_t n = images.size();
  for (const TrainingImage& im : images) origin_ += im.position;
  origin_ /= static_cast<double>(n);

  // 001 V: the bootstrap image is the one taken nearest the centroid of the training poses.
  size_t bootstrap = 0;
  for (size_t i = 1; i < n; ++i) {
    if ((images[i].position - origin_).norm() < (images[bootstrap].position - origin_).norm()) {
      bootstrap = i;
    }
  }
  stats_.training_images = static_cast<int>(n);
  stats_.bootstrap_image = static_cast<int>(bootstrap);

  // Its candidates are the first prototypes; their principal directions are U of Eq. (1).
  std::vector<Candidate> boot_candidates = attention_.detect(images[bootstrap].grey);
  std::vector<Eigen::VectorXd> boot_vectors;
  std::vector<Candidate> boot_kept;
  for (const Candidate& c : boot_candidates) {
    auto v = appearance_vector(images[bootstrap].grey, c.x, c.y, params_.patch_px,
                               params_.subtract_mean);
    if (v) {
      boot_vectors.push_back(*v);
      boot_kept.push_back(c);
    }
  }
  if (boot_vectors.size() < 2) {
    throw std::invalid_argument("visual_map: the bootstrap image (training image " +
                                std::to_string(bootstrap) + ") has " +
                                std::to_string(boot_vectors.size()) +
                                " landmark candidates, expected at least 2 (a textureless "
                                "view?)");
  }
  Eigen::MatrixXd boot(boot_vectors.front().size(), static_cast<Eigen::Index>(boot_vectors.size()));
  for (size_t i = 0; i < boot_vectors.size(); ++i)
    boot.col(static_cast<Eigen::Index>(i)) = boot_vectors[i];
  pca_ = principal_directions(boot, params_.pca_dims);

  std::vector<TrackedLandmark> tracked;
  for (size_t i = 0; i < boot_kept.size(); ++i) {
    TrackedLandmark t;
    t.prototype = pca_.transpose() * boot_vectors[i];
    t.observations.push_back(
        {t.prototype, Eigen::Vector2d(boot_kept[i].x, boot_kept[i].y), images[bootstrap].position});
    tracked.push_back(std::move(t));
  }

  // The other images, nearest the bootstrap first.
  std::vector<size_t> order;
  for (size_t i = 0; i < n; ++i) {
    if (i != bootstrap) order.push_back(i);
  }
  const Eigen::Vector2d boot_pos = images[bootstrap].position;
  std::sort(order.begin(), order.end(), [&](size_t a, size_t b) {
    const double da = (images[a].position - boot_pos).norm();
    const double db = (images[b].position - boot_pos).norm();
    return da != db ? da < db : a < b;
  });

  const double threshold2 = params_.match_threshold * params_.match_threshold;
  Encoded enc;
  for (const size_t index : order) {
    const TrainingImage& im = images[index];
    const std::vector<Candidate>& cands = attention_.detect(im.grey);
    const Eigen::Index p_count = static_cast<Eigen::Index>(tracked.size());
    Eigen::MatrixXd protos(pca_.cols(), p_count);
    for (Eigen::Index j = 0; j < p_count; ++j)
      protos.col(j) = tracked[static_cast<size_t>(j)].prototype;

    // Algorithm 1, step 1: for each candidate and each prototype, the best position of the
    // local search; then the prototype best matched.
    struct Choice {
      int prototype = -1;
      double d2 = std::numeric_limits<double>::infinity();
      Eigen::VectorXd code;
      Eigen::Vector2d px;
      Eigen::VectorXd own;  // encoding at the candidate itself
      bool valid = false;
    };
    std::vector<Choice> choices(cands.size());
    Eigen::MatrixXd best_d2(static_cast<Eigen::Index>(cands.size()), p_count);
    for (size_t i = 0; i < cands.size(); ++i) {
      encode_search(im.grey, cands[i], enc);
      if (enc.positions.empty()) {
        best_d2.row(static_cast<Eigen::Index>(i))
            .setConstant(std::numeric_limits<double>::infinity());
        continue;
      }
      const Eigen::MatrixXd d2 = squared_distances(enc.codes, protos);
      Choice& ch = choices[i];
      ch.valid = true;
      // The centre of the search is its middle column when the whole square fitted.
      Eigen::Index centre = 0;
      for (size_t s = 0; s < enc.positions.size(); ++s) {
        if (enc.positions[s] == Eigen::Vector2i(cands[i].x, cands[i].y))
          centre = static_cast<Eigen::Index>(s);
      }
      ch.own = enc.codes.col(centre);
      ch.px = enc.positions[static_cast<size_t>(centre)].cast<double>();
      for (Eigen::Index j = 0; j < p_count; ++j) {
        Eigen::Index s = 0;
        const double d = d2.col(j).minCoeff(&s);
        best_d2(static_cast<Eigen::Index>(i), j) = d;
        if (d < ch.d2) {
          ch.d2 = d;
          ch.prototype = static_cast<int>(j);
          ch.code = enc.codes.col(s);
          ch.px = enc.positions[static_cast<size_t>(s)].cast<double>();
        }
      }
    }
    // Step 2: a candidate joins its prototype's tracked landmark when it is the image's best
    // match to it and within the threshold; otherwise it founds a tracked landmark.
    for (size_t i = 0; i < cands.size(); ++i) {
      Choice& ch = choices[i];
      if (!ch.valid) continue;
      bool joins = ch.prototype >= 0 && ch.d2 <= threshold2;
      if (joins) {
        const Eigen::Index j = ch.prototype;
        for (size_t other = 0; other < cands.size() && joins; ++other) {
          if (other == i || !choices[other].valid) continue;
          const double d = best_d2(static_cast<Eigen::Index>(other), j);
          if (d < ch.d2 || (d == ch.d2 && other < i)) joins = false;
        }
      }
      if (joins) {
        tracked[static_cast<size_t>(ch.prototype)].observations.push_back(
            {ch.code, ch.px, im.position});
      } else {
        TrackedLandmark t;
        t.prototype = ch.own;
        t.observations.push_back({ch.own, Eigen::Vector2d(cands[i].x, cands[i].y), im.position});
        tracked.push_back(std::move(t));
      }
    }
  }
  stats_.prototypes_created = static_cast<int>(tracked.size());

  // Keep the tracked landmarks seen often enough, with their error models.
  double obs_sum = 0.0, sigma_sum = 0.0;
  for (TrackedLandmark& t : tracked) {
    if (static_cast<int>(t.observations.size()) < params_.min_observations) continue;
    t.centroid.setZero();
    for (const TrackedObservation& o : t.observations) t.centroid += o.position;
    t.centroid /= static_cast<double>(t.observations.size());
    build_error_model(t);
    obs_sum += static_cast<double>(t.observations.size());
    sigma_sum += std::sqrt(t.covariance.trace());
    landmarks_.push_back(std::move(t));
  }
  stats_.landmarks = static_cast<int>(landmarks_.size());
  if (!landmarks_.empty()) {
    stats_.mean_observations = obs_sum / static_cast<double>(landmarks_.size());
    stats_.mean_cv_sigma_m = sigma_sum / static_cast<double>(landmarks_.size());
  }
  for (const TrainingImage& im : images) {
    training_spread_ += (im.position - origin_) * (im.position - origin_).transpose();
  }
  training_spread_ /= static_cast<double>(n);
  finish();
}

VisualMap::VisualMap(VisualMapModel model)
    : params_((model.params.validate(), model.params)),
      width_(model.width),
      height_(model.height),
      origin_(model.origin),
      attention_(model.params.attention, model.width, model.height),
      pca_(std::move(model.pca)),
      landmarks_(std::move(model.landmarks)),
      stats_(model.stats),
      training_spread_(model.training_spread) {
  const auto fail = [](const std::string& what) {
    throw std::invalid_argument("visual_map: " + what);
  };
  const Eigen::Index dim = static_cast<Eigen::Index>(params_.patch_px) * params_.patch_px;
  if (pca_.rows() != dim || pca_.cols() < 1 || pca_.cols() > params_.pca_dims) {
    fail("subspace of " + std::to_string(pca_.rows()) + "x" + std::to_string(pca_.cols()) +
         ", expected " + std::to_string(dim) + " rows (patch_px^2) and 1.." +
         std::to_string(params_.pca_dims) + " columns (pca_dims)");
  }
  if (!pca_.allFinite() || !origin_.allFinite() || !training_spread_.allFinite()) {
    fail("non-finite subspace, origin or training spread");
  }
  for (size_t j = 0; j < landmarks_.size(); ++j) {
    const TrackedLandmark& t = landmarks_[j];
    const std::string which = "landmark " + std::to_string(j);
    if (t.prototype.size() != pca_.cols() || !t.prototype.allFinite()) {
      fail(which + ": prototype of " + std::to_string(t.prototype.size()) + " values, expected " +
           std::to_string(pca_.cols()) + " finite ones");
    }
    if (t.observations.size() < 2) fail(which + ": fewer than 2 observations");
    for (const TrackedObservation& o : t.observations) {
      if (o.encoding.size() != pca_.cols() || !o.encoding.allFinite() || !o.image_px.allFinite() ||
          !o.position.allFinite()) {
        fail(which + ": an observation of the wrong size or not finite");
      }
    }
    const Eigen::SelfAdjointEigenSolver<Eigen::Matrix2d> eig(t.covariance);
    if (!t.covariance.allFinite() || !t.bias.allFinite() || !t.centroid.allFinite() ||
        eig.eigenvalues().minCoeff() <= 0.0) {
      fail(which + ": error model not finite or its covariance not positive definite");
    }
  }
  finish();
}

VisualMapModel VisualMap::model() const {
  VisualMapModel m;
  m.params = params_;
  m.width = width_;
  m.height = height_;
  m.origin = origin_;
  m.pca = pca_;
  m.landmarks = landmarks_;
  m.stats = stats_;
  m.training_spread = training_spread_;
  return m;
}

Eigen::Matrix2d unresolved_covariance(const Eigen::Matrix2d& spread, double min_spread_m,
                                      double unresolved_sigma_m) {
  Eigen::Matrix2d extra = Eigen::Matrix2d::Zero();
  if (!(min_spread_m > 0.0)) return extra;
  const Eigen::SelfAdjointEigenSolver<Eigen::Matrix2d> eig(spread);
  for (int i = 0; i < 2; ++i) {
    if (std::sqrt(std::max(0.0, eig.eigenvalues()[i])) >= min_spread_m) continue;
    const Eigen::Vector2d u = eig.eigenvectors().col(i);
    extra += unresolved_sigma_m * unresolved_sigma_m * u * u.transpose();
  }
  return extra;
}

void VisualMap::finish() {
  subspaces_.clear();
  for (const TrackedLandmark& t : landmarks_) {
    Eigen::MatrixXd f(pca_.cols() + 4, static_cast<Eigen::Index>(t.observations.size()));
    for (size_t i = 0; i < t.observations.size(); ++i) {
      const TrackedObservation& o = t.observations[i];
      f.col(static_cast<Eigen::Index>(i)) = feature(o.encoding, o.image_px, o.position);
    }
    subspaces_.emplace_back(f, params_.landmark_rank);
  }
  // Localization's scratch, sized once.
  const Eigen::Index search = (2 * params_.search_px + 1) * (2 * params_.search_px + 1);
  const Eigen::Index l_count = static_cast<Eigen::Index>(landmarks_.size());
  protos_f_.resize(pca_.cols(), l_count);
  for (Eigen::Index j = 0; j < l_count; ++j)
    protos_f_.col(j) = landmarks_[static_cast<size_t>(j)].prototype.cast<float>();
  proto_norm2_f_ = protos_f_.colwise().squaredNorm().transpose();
  {
    const int w = 2 * params_.search_px + 1;
    const int side = w + params_.patch_px - 1;
    // Rows padded so that the last 8-wide load of a row stays inside it.
    region_stride_ = ((w + 7) / 8) * 8 + params_.patch_px - 1 + 8;
    region_f_.assign(static_cast<size_t>(side) * static_cast<size_t>(region_stride_), 0.0f);
    region_sum_.assign(static_cast<size_t>(side + 1) * static_cast<size_t>(side + 1), 0.0);
    region_sum2_.assign(region_sum_.size(), 0.0);
    correlation_f_.assign(static_cast<size_t>(pca_.cols()) * static_cast<size_t>(w * w), 0.0f);
    kernels_f_.resize(static_cast<size_t>(pca_.size()));
    for (Eigen::Index d = 0; d < pca_.cols(); ++d) {
      for (Eigen::Index i = 0; i < pca_.rows(); ++i)
        kernels_f_[static_cast<size_t>(d * pca_.rows() + i)] = static_cast<float>(pca_(i, d));
    }
    direction_sum_f_ = pca_.colwise().sum().transpose().cast<float>();
  }
  codes_f_.resize(pca_.cols(), search);
  code_norm2_f_.resize(search);
  dots_f_.resize(search, l_count);
  search_positions_.reserve(static_cast<size_t>(search));
}

Eigen::VectorXd VisualMap::feature(const Eigen::VectorXd& k, const Eigen::Vector2d& p,
                                   const Eigen::Vector2d& c) const {
  // Eq. (2) f = [k p c], p about the image centre and both scaled to the size of k.
  Eigen::VectorXd f(k.size() + 4);
  f.head(k.size()) = k;
  f.segment<2>(k.size()) =
      params_.image_weight_per_px * (p - Eigen::Vector2d(0.5 * width_, 0.5 * height_));
  f.tail<2>() = params_.pose_weight_per_m * (c - origin_);
  return f;
}

void VisualMap::encode_search(const cv::Mat& grey, const Candidate& c, Encoded& out) const {
  const int s = params_.search_px;
  const int dim = params_.patch_px * params_.patch_px;
  Eigen::MatrixXd patches(dim, (2 * s + 1) * (2 * s + 1));
  out.positions.clear();
  Eigen::Index col = 0;
  for (int dy = -s; dy <= s; ++dy) {
    for (int dx = -s; dx <= s; ++dx) {
      auto v = appearance_vector(grey, c.x + dx, c.y + dy, params_.patch_px, params_.subtract_mean);
      if (!v) continue;
      patches.col(col++) = *v;
      out.positions.emplace_back(c.x + dx, c.y + dy);
    }
  }
  out.codes = pca_.transpose() * patches.leftCols(col);
}

Eigen::Index VisualMap::encode_search_f(const cv::Mat& grey, const Candidate& c) {
  // Eq. (1) at every offset of the local search: k = U^T (v - m 1) / |v - m 1| of the patch v
  // with mean m. U^T v is a correlation of the search region with each direction; U^T 1 is
  // kept per direction (about 0 for mean-free prototypes); m and |v - m 1| come from sums over
  // the region, so no patch is copied.
  const int s = params_.search_px;
  const int w = 2 * s + 1;
  const int r = params_.patch_px / 2;
  const int side = w + params_.patch_px - 1;
  const int x0 = c.x - s - r, y0 = c.y - s - r;
  search_positions_.clear();
  if (x0 < 0 || y0 < 0 || x0 + side > grey.cols || y0 + side > grey.rows) {
    // Only near the image edge (the attention border keeps candidates away from it): the
    // offsets one by one.
    Eigen::Index col = 0;
    for (int dy = -s; dy <= s; ++dy) {
      for (int dx = -s; dx <= s; ++dx) {
        const auto v =
            appearance_vector(grey, c.x + dx, c.y + dy, params_.patch_px, params_.subtract_mean);
        if (!v) continue;
        codes_f_.col(col) = (pca_.transpose() * *v).cast<float>();
        search_positions_.emplace_back(c.x + dx, c.y + dy);
        ++col;
      }
    }
    code_norm2_f_.head(col) = codes_f_.leftCols(col).colwise().squaredNorm().transpose();
    return col;
  }
  // The region as floats, and its integral of values and squares.
  const int stride = region_stride_;
  for (int y = 0; y <= side; ++y) {
    region_sum_[static_cast<size_t>(y) * (side + 1)] = 0.0;
    region_sum2_[static_cast<size_t>(y) * (side + 1)] = 0.0;
  }
  for (int x = 0; x <= side; ++x) {
    region_sum_[static_cast<size_t>(x)] = 0.0;
    region_sum2_[static_cast<size_t>(x)] = 0.0;
  }
  for (int y = 0; y < side; ++y) {
    const uint8_t* p = grey.ptr<uint8_t>(y0 + y) + x0;
    float* row = region_f_.data() + static_cast<ptrdiff_t>(y) * stride;
    double run = 0.0, run2 = 0.0;
    for (int x = 0; x < side; ++x) {
      const double v = p[x];
      row[x] = static_cast<float>(v);
      run += v;
      run2 += v * v;
      const size_t at = static_cast<size_t>(y + 1) * (side + 1) + static_cast<size_t>(x + 1);
      const size_t above = at - static_cast<size_t>(side + 1);
      region_sum_[at] = region_sum_[above] + run;
      region_sum2_[at] = region_sum2_[above] + run2;
    }
  }
  const int dims = static_cast<int>(pca_.cols());
  if (cpu_has_avx2_fma()) {
#ifdef SCOOTER_HAVE_X86
    correlate_avx2(region_f_.data(), stride, kernels_f_.data(), params_.patch_px, dims, w,
                   correlation_f_.data());
#endif
  } else {
    correlate_scalar(region_f_.data(), stride, kernels_f_.data(), params_.patch_px, dims, w,
                     correlation_f_.data());
  }
  const double n = static_cast<double>(params_.patch_px) * params_.patch_px;
  const auto box = [&](const std::vector<double>& sum, int ox, int oy) {
    const int p = params_.patch_px;
    const size_t row0 = static_cast<size_t>(oy) * (side + 1);
    const size_t row1 = static_cast<size_t>(oy + p) * (side + 1);
    return sum[row1 + static_cast<size_t>(ox + p)] - sum[row0 + static_cast<size_t>(ox + p)] -
           sum[row1 + static_cast<size_t>(ox)] + sum[row0 + static_cast<size_t>(ox)];
  };
  Eigen::Index col = 0;
  for (int oy = 0; oy < w; ++oy) {
    for (int ox = 0; ox < w; ++ox) {
      const double sum = box(region_sum_, ox, oy);
      const double mean = params_.subtract_mean ? sum / n : 0.0;
      const double norm2 = box(region_sum2_, ox, oy) - 2.0 * mean * sum + n * mean * mean;
      if (!(norm2 > 1e-18)) continue;  // flat: no direction (as appearance_vector)
      const float m = static_cast<float>(mean);
      const float inv = static_cast<float>(1.0 / std::sqrt(norm2));
      for (int d = 0; d < dims; ++d) {
        const float raw =
            correlation_f_[(static_cast<size_t>(d) * w + static_cast<size_t>(oy)) * w +
                           static_cast<size_t>(ox)];
        codes_f_(d, col) = (raw - m * direction_sum_f_[d]) * inv;
      }
      search_positions_.emplace_back(c.x - s + ox, c.y - s + oy);
      ++col;
    }
  }
  if (col > 0) {
    code_norm2_f_.head(col) = codes_f_.leftCols(col).colwise().squaredNorm().transpose();
  }
  return col;
}

void VisualMap::build_error_model(TrackedLandmark& t) const {
  // 001 VI: cross-validation, each observation predicted by the rest of its tracked landmark;
  // Eq. (6) E = {X, C}, the mean displacement and the covariance of the displacements.
  const size_t m = t.observations.size();
  const Eigen::Index kd = pca_.cols();
  Eigen::MatrixXd all(kd + 4, static_cast<Eigen::Index>(m));
  for (size_t i = 0; i < m; ++i) {
    const TrackedObservation& o = t.observations[i];
    all.col(static_cast<Eigen::Index>(i)) = feature(o.encoding, o.image_px, o.position);
  }
  std::vector<Eigen::Vector2d> errors;
  Eigen::MatrixXd rest(kd + 4, static_cast<Eigen::Index>(m) - 1);
  for (size_t i = 0; i < m; ++i) {
    Eigen::Index col = 0;
    Eigen::Vector2d c0 = Eigen::Vector2d::Zero();
    for (size_t j = 0; j < m; ++j) {
      if (j == i) continue;
      rest.col(col++) = all.col(static_cast<Eigen::Index>(j));
      c0 += all.col(static_cast<Eigen::Index>(j)).tail<2>();
    }
    c0 /= static_cast<double>(m - 1);
    const LandmarkSubspace sub(rest, params_.landmark_rank);
    const auto r =
        sub.recover(all.col(static_cast<Eigen::Index>(i)).head(kd + 2), c0, params_.max_iterations,
                    params_.convergence_m * params_.pose_weight_per_m);
    const Eigen::Vector2d estimate = r.c / params_.pose_weight_per_m + origin_;
    errors.push_back(estimate - t.observations[i].position);
  }
  Eigen::Vector2d mean = Eigen::Vector2d::Zero();
  for (const auto& e : errors) mean += e;
  mean /= static_cast<double>(errors.size());
  Eigen::Matrix2d cov = Eigen::Matrix2d::Zero();
  for (const auto& e : errors) cov += (e - mean) * (e - mean).transpose();
  cov /= static_cast<double>(errors.size());
  t.bias = mean;
  t.covariance = cov + params_.min_sigma_m * params_.min_sigma_m * Eigen::Matrix2d::Identity();
  // Observed from positions along a line only: across it the model has learnt nothing.
  Eigen::Matrix2d spread = Eigen::Matrix2d::Zero();
  for (const TrackedObservation& o : t.observations) {
    spread += (o.position - t.centroid) * (o.position - t.centroid).transpose();
  }
  spread /= static_cast<double>(m);
  t.covariance += unresolved_covariance(spread, params_.min_spread_m, params_.unresolved_sigma_m);
}

void VisualMap::refine(Localization& out, const std::optional<CameraYaw>& camera) const {
  if (!(params_.refine_radius_m > 0.0) || !out.estimate) return;
  // Positions along a path leave no plane across it: the merge stands.
  if (!unresolved_covariance(training_spread_, params_.min_spread_m, params_.unresolved_sigma_m)
           .isZero(0.0)) {
    return;
  }
  // Gauss-Newton on the camera position c (and the yaw), each landmark's residual its image
  // position (turned back to the training heading) less its local plane at c, weighted by the
  // plane's residual covariance; each round re-fits the planes at the new c. The first rounds
  // take the paper's inliers; then every match within the gate of the solution, until the set
  // stands.
  constexpr int kRounds = 4;
  constexpr int kIterations = 10;
  constexpr double kStepM = 1e-4, kStepRad = 1e-5;
  constexpr double kMaxYawRad = 0.2;  // beyond this the planes (and the yaw's linearization)
                                      // are no model of the image
  constexpr int kMinLandmarks = 3;
  const bool yaw = camera.has_value();
  const size_t m = out.matches.size();
  std::vector<std::pair<double, int>> by_distance;
  std::vector<bool> use(m);
  for (size_t i = 0; i < m; ++i) use[i] = out.matches[i].inlier;
  Eigen::Vector2d c = out.estimate->position;
  double e = 0.0;
  const double gate2 = params_.refine_gate_sigma * params_.refine_gate_sigma;
  const auto residual = [&](size_t i, double yaw_rad, const LocalPlane& p) {
    const Eigen::Vector2d q =
        yaw ? derotate(out.matches[i].image_px, yaw_rad, *camera) : out.matches[i].image_px;
    return Eigen::Vector2d(q - p.uv);
  };
  int used = 0;
  for (int round = 0; round < kRounds; ++round) {
    for (int it = 0; it < kIterations; ++it) {
      Eigen::Matrix3d hh = Eigen::Matrix3d::Zero();
      Eigen::Vector3d hr = Eigen::Vector3d::Zero();
      used = 0;
      for (size_t i = 0; i < m; ++i) {
        if (!use[i]) continue;
        const auto p =
            local_plane(landmarks_[static_cast<size_t>(out.matches[i].landmark)], c,
                        params_.refine_radius_m, params_.refine_min_sigma_px, by_distance);
        if (!p) continue;
        const Eigen::Vector2d r = residual(i, e, *p);
        // r(c + dc, e + de) = r - G dc + (dq / de) de.
        Eigen::Matrix<double, 2, 3> h = Eigen::Matrix<double, 2, 3>::Zero();
        h.leftCols<2>() = -p->gradient;
        if (yaw) {
          constexpr double kDelta = 1e-6;
          h.col(2) = (residual(i, e + kDelta, *p) - residual(i, e - kDelta, *p)) / (2.0 * kDelta);
        }
        const Eigen::Matrix2d w = p->covariance.inverse();
        hh += h.transpose() * w * h;
        hr += h.transpose() * w * r;
        ++used;
      }
      if (used < kMinLandmarks) return;
      Eigen::Vector3d step = Eigen::Vector3d::Zero();
      if (yaw) {
        const Eigen::LDLT<Eigen::Matrix3d> ldlt(hh);
        if (ldlt.info() != Eigen::Success || !ldlt.isPositive()) return;
        step = -ldlt.solve(hr);
      } else {
        const Eigen::LDLT<Eigen::Matrix2d> ldlt(hh.topLeftCorner<2, 2>());
        if (ldlt.info() != Eigen::Success || !ldlt.isPositive()) return;
        step.head<2>() = -ldlt.solve(hr.head<2>());
      }
      if (!step.allFinite()) return;
      c += step.head<2>();
      e += step.z();
      if (std::abs(e) > kMaxYawRad) return;
      if (step.head<2>().norm() < kStepM && std::abs(step.z()) < kStepRad) break;
    }
    // Every match within the gate of the solution; a landmark moved since training, or matched
    // wrongly, sits far from its plane.
    std::vector<bool> next(m, false);
    for (size_t i = 0; i < m; ++i) {
      const auto p = local_plane(landmarks_[static_cast<size_t>(out.matches[i].landmark)], c,
                                 params_.refine_radius_m, params_.refine_min_sigma_px, by_distance);
      if (!p) continue;
      const Eigen::Vector2d r = residual(i, e, *p);
      next[i] = r.dot(p->covariance.inverse() * r) <= gate2;
    }
    if (next == use) break;
    use = std::move(next);
  }
  if (used < kMinLandmarks) return;
  out.refined = true;
  out.refined_landmarks = used;
  out.yaw_rad = e;
  out.estimate->position = c;
}

Localization VisualMap::localize(const cv::Mat& grey, const std::optional<CameraYaw>& camera) {
  if (grey.type() != CV_8UC1 || grey.cols != width_ || grey.rows != height_) {
    throw std::invalid_argument("visual_map: localization image of " + std::to_string(grey.cols) +
                                "x" + std::to_string(grey.rows) + " type " +
                                std::to_string(grey.type()) + ", expected 8-bit grey " +
                                std::to_string(width_) + "x" + std::to_string(height_));
  }
  Localization out;
  const std::vector<Candidate>& cands = attention_.detect(grey);
  out.candidates = static_cast<int>(cands.size());
  const Eigen::Index l_count = static_cast<Eigen::Index>(landmarks_.size());
  if (l_count == 0 || cands.empty()) {
    out.consistency = std::numeric_limits<double>::infinity();
    return out;
  }
  // Recognition as in tracking: each candidate's best landmark over the local search; each
  // landmark keeps only its best candidate, within the threshold.
  const float threshold2 = static_cast<float>(params_.match_threshold * params_.match_threshold);
  std::vector<LandmarkMatch> best(static_cast<size_t>(l_count));
  std::vector<Eigen::VectorXd> best_code(static_cast<size_t>(l_count));
  for (const Candidate& c : cands) {
    const Eigen::Index n = encode_search_f(grey, c);
    if (n == 0) continue;
    // ||a - b||^2 = ||a||^2 + ||b||^2 - 2 a.b, the dot products in one product of matrices.
    auto codes = codes_f_.leftCols(n);
    auto dots = dots_f_.topRows(n);
    dots.noalias() = codes.transpose() * protos_f_;
    float d = std::numeric_limits<float>::infinity();
    Eigen::Index s = 0, j = 0;
    for (Eigen::Index jj = 0; jj < l_count; ++jj) {
      const float pn = proto_norm2_f_[jj];
      for (Eigen::Index ss = 0; ss < n; ++ss) {
        const float dd = code_norm2_f_[ss] + pn - 2.0f * dots(ss, jj);
        if (dd < d) {
          d = dd;
          s = ss;
          j = jj;
        }
      }
    }
    d = std::max(d, 0.0f);
    if (d > threshold2) continue;
    LandmarkMatch& b = best[static_cast<size_t>(j)];
    if (b.landmark < 0 || static_cast<double>(d) < b.distance * b.distance) {
      b.landmark = static_cast<int>(j);
      b.distance = std::sqrt(static_cast<double>(d));
      b.image_px = search_positions_[static_cast<size_t>(s)].cast<double>();
      best_code[static_cast<size_t>(j)] = codes.col(s).cast<double>();
    }
  }

  std::vector<PositionEstimate> estimates;
  for (size_t j = 0; j < best.size(); ++j) {
    LandmarkMatch m = best[j];
    if (m.landmark < 0) continue;
    const TrackedLandmark& t = landmarks_[j];
    const Eigen::VectorXd f = feature(best_code[j], m.image_px, t.centroid);
    const auto r = subspaces_[j].recover(f.head(f.size() - 2), f.tail<2>(), params_.max_iterations,
                                         params_.convergence_m * params_.pose_weight_per_m);
    m.iterations = r.iterations;
    m.converged = r.converged;
    m.estimate.position = r.c / params_.pose_weight_per_m + origin_ - t.bias;
    m.estimate.covariance = t.covariance;
    estimates.push_back(m.estimate);
    out.matches.push_back(m);
  }
  if (estimates.empty()) {
    out.consistency = std::numeric_limits<double>::infinity();
    return out;
  }
  std::vector<bool> keep = reject_outliers(estimates, params_.outlier_scale);
  if (params_.consistency_sigma > 0.0)
    reject_inconsistent(estimates, keep, params_.consistency_sigma);
  for (size_t i = 0; i < keep.size(); ++i) {
    out.matches[i].inlier = keep[i];
    out.inliers += keep[i] ? 1 : 0;
  }
  out.estimate = merge_estimates(estimates, keep);
  // The landmarks' errors share the map's training positions: where those do not spread, the
  // merge of many landmarks knows no more than one of them.
  if (out.estimate) {
    out.estimate->covariance +=
        unresolved_covariance(training_spread_, params_.min_spread_m, params_.unresolved_sigma_m);
  }
  out.merged = out.estimate;
  refine(out, camera);

  // Eq. (7-8): M = C / (G P R), C the spread of the independent estimates.
  Eigen::Vector2d mean = Eigen::Vector2d::Zero();
  for (const auto& e : estimates) mean += e.position;
  mean /= static_cast<double>(estimates.size());
  Eigen::Vector2d var = Eigen::Vector2d::Zero();
  for (const auto& e : estimates) var += (e.position - mean).cwiseAbs2();
  var /= static_cast<double>(estimates.size());
  const double spread = std::sqrt(var.sum());
  const double g = static_cast<double>(out.inliers) / static_cast<double>(estimates.size());
  const double p = static_cast<double>(estimates.size()) / static_cast<double>(cands.size());
  const double r = static_cast<double>(out.inliers);
  // One retained estimate has no spread to judge: it says nothing about consistency.
  out.consistency =
      out.inliers >= 2 ? spread / (g * p * r) : std::numeric_limits<double>::infinity();
  return out;
}

}  // namespace scooter::estimation
