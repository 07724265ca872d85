#include "semfuse/sim/raycaster.hpp"

#include <embree3/rtcore.h>
#include <tbb/parallel_for.h>

#include <stdexcept>
#include <string>

namespace semfuse::sim {

struct RayCaster::Impl {
  RTCDevice device = nullptr;
  RTCScene top = nullptr;
  RTCScene static_scene = nullptr;
  unsigned static_instance = RTC_INVALID_GEOMETRY_ID;
  std::vector<std::uint32_t> static_geom_to_instance;  // geomID in static scene -> instance id
  struct Dynamic {
    std::uint32_t instance_id;
    const WorldObject* object;
    RTCScene scene;
    RTCGeometry geometry;
    Eigen::Matrix3f R_W_O = Eigen::Matrix3f::Identity();
  };
  std::vector<Dynamic> dynamic;
  std::vector<int> top_geom_to_dynamic;  // geomID in top scene -> index into dynamic, -1 static
};

namespace {

RTCGeometry triangleGeometry(RTCDevice device, const TriangleMesh& mesh) {
  RTCGeometry g = rtcNewGeometry(device, RTC_GEOMETRY_TYPE_TRIANGLE);
  auto* v = static_cast<float*>(rtcSetNewGeometryBuffer(g, RTC_BUFFER_TYPE_VERTEX, 0, RTC_FORMAT_FLOAT3,
                                                        3 * sizeof(float), mesh.vertices.size()));
  for (std::size_t i = 0; i < mesh.vertices.size(); ++i) {
    v[3 * i] = mesh.vertices[i].x();
    v[3 * i + 1] = mesh.vertices[i].y();
    v[3 * i + 2] = mesh.vertices[i].z();
  }
  auto* t = static_cast<unsigned*>(rtcSetNewGeometryBuffer(g, RTC_BUFFER_TYPE_INDEX, 0, RTC_FORMAT_UINT3,
                                                           3 * sizeof(unsigned), mesh.triangles.size()));
  for (std::size_t i = 0; i < mesh.triangles.size(); ++i) {
    for (int k = 0; k < 3; ++k) t[3 * i + k] = static_cast<unsigned>(mesh.triangles[i][k]);
  }
  rtcCommitGeometry(g);
  return g;
}

void setInstanceTransform(RTCGeometry g, const geometry::SE3& T) {
  const Eigen::Matrix<float, 3, 4> m = T.matrix3x4().cast<float>();
  float xfm[12];  // column major 3x4
  for (int c = 0; c < 4; ++c)
    for (int r = 0; r < 3; ++r) xfm[c * 3 + r] = m(r, c);
  rtcSetGeometryTransform(g, 0, RTC_FORMAT_FLOAT3X4_COLUMN_MAJOR, xfm);
  rtcCommitGeometry(g);
}

void throwOnError(RTCDevice device, const char* where) {
  const RTCError e = rtcGetDeviceError(device);
  if (e != RTC_ERROR_NONE) throw std::runtime_error(std::string("Embree error ") + std::to_string(e) + " in " + where);
}

}  // namespace

RayCaster::RayCaster(const World& world) : world_(world), impl_(std::make_unique<Impl>()) {
  Impl& s = *impl_;
  s.device = rtcNewDevice(nullptr);
  if (!s.device) throw std::runtime_error("Embree: cannot create a device");
  s.static_scene = rtcNewScene(s.device);
  rtcSetSceneBuildQuality(s.static_scene, RTC_BUILD_QUALITY_HIGH);
  s.top = rtcNewScene(s.device);
  rtcSetSceneFlags(s.top, RTC_SCENE_FLAG_DYNAMIC);
  rtcSetSceneBuildQuality(s.top, RTC_BUILD_QUALITY_LOW);
  for (const WorldObject& o : world.objects) {
    if (o.mesh.empty()) continue;
    RTCGeometry g = triangleGeometry(s.device, o.mesh);
    if (!o.dynamic()) {
      const unsigned id = rtcAttachGeometry(s.static_scene, g);
      if (s.static_geom_to_instance.size() <= id) s.static_geom_to_instance.resize(id + 1, 0);
      s.static_geom_to_instance[id] = o.instance_id;
      rtcReleaseGeometry(g);
      continue;
    }
    RTCScene scene = rtcNewScene(s.device);
    rtcAttachGeometry(scene, g);
    rtcReleaseGeometry(g);
    rtcCommitScene(scene);
    RTCGeometry inst = rtcNewGeometry(s.device, RTC_GEOMETRY_TYPE_INSTANCE);
    rtcSetGeometryInstancedScene(inst, scene);
    rtcSetGeometryTimeStepCount(inst, 1);
    setInstanceTransform(inst, world.objectPose(o, 0.0));
    const unsigned id = rtcAttachGeometry(s.top, inst);
    if (s.top_geom_to_dynamic.size() <= id) s.top_geom_to_dynamic.resize(id + 1, -1);
    s.top_geom_to_dynamic[id] = static_cast<int>(s.dynamic.size());
    s.dynamic.push_back({o.instance_id, &o, scene, inst});
  }
  rtcCommitScene(s.static_scene);
  RTCGeometry inst = rtcNewGeometry(s.device, RTC_GEOMETRY_TYPE_INSTANCE);
  rtcSetGeometryInstancedScene(inst, s.static_scene);
  rtcSetGeometryTimeStepCount(inst, 1);
  setInstanceTransform(inst, geometry::SE3());
  s.static_instance = rtcAttachGeometry(s.top, inst);
  if (s.top_geom_to_dynamic.size() <= s.static_instance) s.top_geom_to_dynamic.resize(s.static_instance + 1, -1);
  rtcReleaseGeometry(inst);
  setTime(0.0);
  throwOnError(s.device, "scene construction");
}

RayCaster::~RayCaster() {
  Impl& s = *impl_;
  for (auto& d : s.dynamic) {
    rtcReleaseGeometry(d.geometry);
    rtcReleaseScene(d.scene);
  }
  rtcReleaseScene(s.top);
  rtcReleaseScene(s.static_scene);
  rtcReleaseDevice(s.device);
}

void RayCaster::setTime(double t_s) {
  Impl& s = *impl_;
  for (auto& d : s.dynamic) {
    const geometry::SE3 T = world_.objectPose(*d.object, t_s);
    d.R_W_O = T.rotationMatrix().cast<float>();
    setInstanceTransform(d.geometry, T);
  }
  rtcCommitScene(s.top);
  time_s_ = t_s;
}

void RayCaster::intersectPacket(const Ray* rays, RayHit* hits, std::size_t n) const {
  const Impl& s = *impl_;
  RTCIntersectContext context;
  rtcInitIntersectContext(&context);
  context.flags = RTC_INTERSECT_CONTEXT_FLAG_COHERENT;
  RTCRayHit16 rh;
  alignas(64) int valid[16];  // rtcIntersect16 loads the mask (and the packet) 64-byte aligned
  for (std::size_t i = 0; i < 16; ++i) {
    valid[i] = i < n ? -1 : 0;
    const Ray& r = rays[i < n ? i : 0];
    rh.ray.org_x[i] = r.origin_W.x();
    rh.ray.org_y[i] = r.origin_W.y();
    rh.ray.org_z[i] = r.origin_W.z();
    rh.ray.dir_x[i] = r.direction_W.x();
    rh.ray.dir_y[i] = r.direction_W.y();
    rh.ray.dir_z[i] = r.direction_W.z();
    rh.ray.tnear[i] = 0.0f;
    rh.ray.tfar[i] = r.t_max;
    rh.ray.time[i] = 0.0f;
    rh.ray.mask[i] = 0xffffffffu;
    rh.ray.id[i] = static_cast<unsigned>(i);
    rh.ray.flags[i] = 0;
    rh.hit.geomID[i] = RTC_INVALID_GEOMETRY_ID;
    rh.hit.instID[0][i] = RTC_INVALID_GEOMETRY_ID;
  }
  rtcIntersect16(valid, s.top, &context, &rh);
  for (std::size_t i = 0; i < n; ++i) {
    RayHit& h = hits[i];
    h = RayHit{};
    if (rh.hit.geomID[i] == RTC_INVALID_GEOMETRY_ID) continue;
    const unsigned inst = rh.hit.instID[0][i];
    Eigen::Vector3f ng(rh.hit.Ng_x[i], rh.hit.Ng_y[i], rh.hit.Ng_z[i]);
    if (inst == s.static_instance) {
      h.instance_id = s.static_geom_to_instance[rh.hit.geomID[i]];
    } else {
      const auto& d = s.dynamic[static_cast<std::size_t>(s.top_geom_to_dynamic[inst])];
      h.instance_id = d.instance_id;
      ng = d.R_W_O * ng;  // Embree gives instanced normals in the object frame
    }
    ng.normalize();
    if (ng.dot(rays[i].direction_W) > 0) ng = -ng;
    h.normal_W = ng;
    h.distance = rh.ray.tfar[i];
  }
}

void RayCaster::intersect(const Ray* rays, RayHit* hits, std::size_t n) const {
  constexpr std::size_t kChunk = 1024;
  tbb::parallel_for(std::size_t{0}, (n + kChunk - 1) / kChunk, [&](std::size_t c) {
    const std::size_t begin = c * kChunk, end = std::min(n, begin + kChunk);
    for (std::size_t i = begin; i < end; i += 16) intersectPacket(rays + i, hits + i, std::min<std::size_t>(16, end - i));
  });
}

RayHit RayCaster::intersect(const Ray& ray) const {
  RayHit h;
  intersectPacket(&ray, &h, 1);
  return h;
}

}  // namespace semfuse::sim
