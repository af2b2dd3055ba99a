// The view-change gate of estimation/view_change_gate.hpp.
#include "estimation/view_change_gate.hpp"

#include <cmath>
#include <numbers>
#include <stdexcept>
#include <string>

namespace scooter::estimation {
namespace {

void check(double value, const char* name) {
  if (!std::isfinite(value) || value < 0.0) {
    throw std::invalid_argument(std::string("ViewChangeParams::") + name +
                                " must be finite and >= 0");
  }
}

double angle_difference(double a, double b) {
  return std::abs(std::remainder(a - b, 2.0 * std::numbers::pi));
}

}  // namespace

ViewChangeGate::ViewChangeGate(const ViewChangeParams& params) : params_(params) {
  check(params.min_travel_m, "min_travel_m");
  check(params.min_pan_rad, "min_pan_rad");
  check(params.min_heading_rad, "min_heading_rad");
}

void ViewChangeGate::advance(double travel_m) {
  if (std::isfinite(travel_m)) travel_m_ += std::abs(travel_m);
}

bool ViewChangeGate::due(double pan_rad, double heading_rad) const {
  if (!have_view_) return true;
  // A threshold of 0 means "any change": with all three at 0 every fix is due.
  const double dpan = angle_difference(pan_rad, pan_rad_);
  const double dheading = angle_difference(heading_rad, heading_rad_);
  if (params_.min_travel_m == 0.0 && params_.min_pan_rad == 0.0 && params_.min_heading_rad == 0.0)
    return true;
  return (params_.min_travel_m > 0.0 && travel_m_ >= params_.min_travel_m) ||
         (params_.min_pan_rad > 0.0 && dpan >= params_.min_pan_rad) ||
         (params_.min_heading_rad > 0.0 && dheading >= params_.min_heading_rad);
}

void ViewChangeGate::fused(double pan_rad, double heading_rad) {
  have_view_ = true;
  travel_m_ = 0.0;
  pan_rad_ = pan_rad;
  heading_rad_ = heading_rad;
}

void ViewChangeGate::reset() {
  have_view_ = false;
  travel_m_ = 0.0;
}

}  // namespace scooter::estimation
