#include "semfuse/geometry/trajectory.hpp"

#include <algorithm>
#include <cmath>
#include <stdexcept>
#include <string>

namespace semfuse::geometry {

Trajectory::Trajectory(std::vector<Sample> samples) {
  samples_.reserve(samples.size());
  for (const Sample& s : samples) append(s.stamp_s, s.T_W_B);
}

void Trajectory::append(double stamp_s, const SE3& T_W_B) {
  if (!std::isfinite(stamp_s)) {
    throw std::invalid_argument("Trajectory: sample " + std::to_string(samples_.size()) +
                                " has a non-finite stamp");
  }
  if (!samples_.empty() && !(stamp_s > samples_.back().stamp_s)) {
    throw std::invalid_argument("Trajectory: sample " + std::to_string(samples_.size()) +
                                " at t = " + std::to_string(stamp_s) +
                                " s is not later than the previous one at t = " +
                                std::to_string(samples_.back().stamp_s) + " s");
  }
  samples_.push_back({stamp_s, T_W_B});
}

double Trajectory::startTime() const {
  if (samples_.empty()) throw std::out_of_range("Trajectory: empty");
  return samples_.front().stamp_s;
}

double Trajectory::endTime() const {
  if (samples_.empty()) throw std::out_of_range("Trajectory: empty");
  return samples_.back().stamp_s;
}

bool Trajectory::covers(double t_s) const {
  return !samples_.empty() && t_s >= samples_.front().stamp_s && t_s <= samples_.back().stamp_s;
}

std::optional<SE3> Trajectory::tryPoseAt(double t_s) const {
  if (!covers(t_s)) return std::nullopt;
  const auto it = std::upper_bound(samples_.begin(), samples_.end(), t_s,
                                   [](double t, const Sample& s) { return t < s.stamp_s; });
  if (it == samples_.end()) return samples_.back().T_W_B;  // t == endTime
  const Sample& b = *it;
  const Sample& a = *(it - 1);
  const double s = (t_s - a.stamp_s) / (b.stamp_s - a.stamp_s);
  return interpolate(a.T_W_B, b.T_W_B, s);
}

SE3 Trajectory::poseAt(double t_s) const {
  if (auto pose = tryPoseAt(t_s)) return *pose;
  if (samples_.empty()) throw std::out_of_range("Trajectory: pose queried on an empty trajectory");
  throw std::out_of_range("Trajectory: t = " + std::to_string(t_s) + " s outside [" +
                          std::to_string(startTime()) + ", " + std::to_string(endTime()) +
                          "] s");
}

std::optional<SE3> Trajectory::relative(double t_a_s, double t_b_s) const {
  const auto a = tryPoseAt(t_a_s);
  const auto b = tryPoseAt(t_b_s);
  if (!a || !b) return std::nullopt;
  return a->inverse() * *b;
}

}  // namespace semfuse::geometry
