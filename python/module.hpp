#pragma once
// Shared by the two files of the Python module (module.cpp, module_workflows.cpp).
#include <cstring>
#include <string>
#include <vector>

#include <pybind11/numpy.h>
#include <pybind11/pybind11.h>

#include <Eigen/Core>

#include "semfuse/core/label_space.hpp"
#include "semfuse/core/point_cloud.hpp"
#include "semfuse/geometry/se3.hpp"
#include "semfuse/mapping/semantic_map.hpp"

namespace semfuse::python {

namespace py = pybind11;

/// A 1-D numpy view of a vector that `owner` keeps alive.
template <typename T>
py::array_t<T> vectorView(std::vector<T>& v, py::handle owner) {
  return py::array_t<T>({v.size()}, {sizeof(T)}, v.data(), owner);
}

/// A 1-D numpy array that takes over a temporary vector (no copy of its data).
template <typename T>
py::array_t<T> vectorCopy(std::vector<T>&& v) {
  auto* owned = new std::vector<T>(std::move(v));
  py::capsule free_it(owned, [](void* p) { delete static_cast<std::vector<T>*>(p); });
  return py::array_t<T>({owned->size()}, {sizeof(T)}, owned->data(), free_it);
}

/// A fixed-size Eigen matrix as a numpy array (a copy: they are small).
template <typename Derived>
py::array_t<typename Derived::Scalar> matrixToNumpy(const Eigen::MatrixBase<Derived>& m) {
  using S = typename Derived::Scalar;
  if (m.cols() == 1) {
    py::array_t<S> a(m.rows());
    for (Eigen::Index i = 0; i < m.rows(); ++i) a.mutable_at(i) = m(i);
    return a;
  }
  py::array_t<S> a({static_cast<std::size_t>(m.rows()), static_cast<std::size_t>(m.cols())});
  for (Eigen::Index r = 0; r < m.rows(); ++r)
    for (Eigen::Index c = 0; c < m.cols(); ++c) a.mutable_at(r, c) = m(r, c);
  return a;
}

/// "(n, 3)" for error messages.
std::string shapeOf(const py::array& a);
/// A 4 x 4 rigid transform (None: the identity); ValueError naming `what` otherwise.
geometry::SE3 poseFromNumpy(const py::object& T, const char* what);

void bindCore(py::module_& m);
void bindWorkflows(py::module_& m);

}  // namespace semfuse::python
