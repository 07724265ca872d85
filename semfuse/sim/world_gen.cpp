#include "semfuse/sim/world_gen.hpp"

#include <yaml-cpp/yaml.h>

#include <algorithm>
#include <cmath>
#include <functional>
#include <map>
#include <set>
#include <stdexcept>

#include "semfuse/core/error.hpp"
#include "semfuse/io/file_util.hpp"
#include "semfuse/sim/random.hpp"
#include "semfuse/sim/sensors.hpp"

namespace semfuse::sim {

void WorldConfig::validate() const {
  auto bad = [](const std::string& f, const std::string& why) {
    throw std::invalid_argument("WorldConfig." + f + ": " + why);
  };
  if (preset != "campus" && preset != "disaster") bad("preset", "'" + preset + "' is not campus or disaster");
  if (grass_class != "vegetation" && grass_class != "terrain") bad("grass_class", "'" + grass_class + "' is not vegetation or terrain");
  if (!(size_m >= 60 && size_m <= 2000)) bad("size_m", "must be in [60, 2000]");
  if (!(block_m >= 30 && block_m <= size_m)) bad("block_m", "must be in [30, size_m]");
  if (!(road_width_m >= 4 && road_width_m <= 20)) bad("road_width_m", "must be in [4, 20]");
  if (remission_variation && !lidar_realism) bad("remission_variation", "needs lidar_realism");
  if (!(sidewalk_width_m >= 1 && sidewalk_width_m <= 6)) bad("sidewalk_width_m", "must be in [1, 6]");
  if (!(ground_cell_m >= 0.25 && ground_cell_m <= 4)) bad("ground_cell_m", "must be in [0.25, 4]");
  for (const auto& [name, v] : {std::pair<const char*, int>{"persons", persons}, {"moving_cars", moving_cars},
                                {"moving_trucks", moving_trucks}, {"moving_bicycles", moving_bicycles},
                                {"parked_cars_per_block", parked_cars_per_block},
                                {"trees_per_block", trees_per_block}, {"clutter_per_block", clutter_per_block}}) {
    if (v < 0 || v > 1000) bad(name, "must be in [0, 1000]");
  }
}

WorldConfig presetWorldConfig(const std::string& preset, std::uint64_t seed) {
  WorldConfig c;
  c.preset = preset;
  c.seed = seed;
  if (preset == "disaster") {
    c.size_m = 160;
    c.persons = 14;
    c.moving_cars = 2;
    c.moving_trucks = 1;
    c.moving_bicycles = 1;
  }
  c.validate();
  return c;
}

WorldConfig worldConfigFromYaml(const std::string& text, const std::string& source) {
  YAML::Node root;
  try {
    root = YAML::Load(text);
  } catch (const YAML::Exception& e) {
    throw core::FileError(source, std::string("invalid YAML: ") + e.what());
  }
  if (!root.IsMap()) throw core::FileError(source, "a world description is a YAML map");
  const std::string preset = root["preset"] ? root["preset"].as<std::string>() : "campus";
  const std::uint64_t seed = root["seed"] ? root["seed"].as<std::uint64_t>() : 1;
  WorldConfig c;
  try {
    c = presetWorldConfig(preset, seed);
  } catch (const std::invalid_argument& e) {
    throw core::FileError(source, std::string("field 'preset': ") + e.what());
  }
  std::map<std::string, double*> reals = {{"size_m", &c.size_m}, {"block_m", &c.block_m},
                                          {"road_width_m", &c.road_width_m},
                                          {"sidewalk_width_m", &c.sidewalk_width_m},
                                          {"ground_cell_m", &c.ground_cell_m}};
  std::map<std::string, int*> ints = {{"persons", &c.persons}, {"moving_cars", &c.moving_cars},
                                      {"moving_trucks", &c.moving_trucks},
                                      {"moving_bicycles", &c.moving_bicycles},
                                      {"parked_cars_per_block", &c.parked_cars_per_block},
                                      {"trees_per_block", &c.trees_per_block},
                                      {"clutter_per_block", &c.clutter_per_block}};
  for (const auto& kv : root) {
    const std::string key = kv.first.as<std::string>();
    try {
      if (key == "preset" || key == "seed") continue;
      if (key == "grass_class") {
        c.grass_class = kv.second.as<std::string>();
      } else if (key == "ground_relief") {
        c.ground_relief = kv.second.as<bool>();
      } else if (key == "lidar_realism") {
        c.lidar_realism = kv.second.as<bool>();
      } else if (key == "remission_variation") {
        c.remission_variation = kv.second.as<bool>();
      } else if (auto r = reals.find(key); r != reals.end()) {
        *r->second = kv.second.as<double>();
      } else if (auto i = ints.find(key); i != ints.end()) {
        *i->second = kv.second.as<int>();
      } else {
        throw core::FileError(source, "field '" + key + "' is not a world setting");
      }
    } catch (const YAML::Exception& e) {
      throw core::FileError(source, "field '" + key + "': " + e.what());
    }
  }
  try {
    c.validate();
  } catch (const std::invalid_argument& e) {
    throw core::FileError(source, e.what());
  }
  return c;
}

WorldConfig loadWorldConfig(const std::filesystem::path& path) {
  return worldConfigFromYaml(io::readTextFile(path), path.string());
}

namespace {

using Eigen::Vector2d;
using Eigen::Vector2f;
using Eigen::Vector3f;
using geometry::SE3;

/// Collects objects, one instance id each, with class materials varied by the seed.
class Builder {
 public:
  Builder(const WorldConfig& c, const core::LabelSpace& s) : cfg(c), space(s), rng(c.seed) {
    world.seed = c.seed;
    world.name = c.preset;
    const double h = 0.5 * c.size_m;
    world.bounds = Eigen::AlignedBox2d(Vector2d(-h, -h), Vector2d(h, h));
    const double sun_az = rng.uniform(0, 2 * M_PI), sun_el = rng.uniform(40, 65) * M_PI / 180;
    world.sun_direction_W = {std::cos(sun_el) * std::cos(sun_az), std::cos(sun_el) * std::sin(sun_az),
                             std::sin(sun_el)};
  }

  WorldObject& add(const std::string& cls, const std::string& kind, TriangleMesh mesh,
                   const std::optional<Material>& mat = {}) {
    WorldObject o;
    o.instance_id = static_cast<std::uint32_t>(world.objects.size() + 1);
    o.class_id = space.id(cls);
    o.kind = kind;
    o.material = mat ? *mat : material(cls);
    if (cfg.lidar_realism) lidarRealism(cls, kind, o.instance_id, o.material);
    o.mesh = std::move(mesh);
    world.objects.push_back(std::move(o));
    return world.objects.back();
  }

  WorldObject& addMoving(const std::string& cls, const std::string& kind, TriangleMesh mesh,
                         MotionPath path, const std::optional<Material>& mat = {}) {
    WorldObject& o = add(cls, kind, std::move(mesh), mat);
    o.motion = std::move(path);
    return o;
  }

  /// Places a mesh given in its own frame at pose T.
  TriangleMesh placed(TriangleMesh mesh, const SE3& T) {
    mesh.transform(T);
    return mesh;
  }

  Material material(const std::string& cls) {
    Material m;
    auto pick = [&](std::initializer_list<core::Rgb> palette) {
      const auto i = static_cast<std::size_t>(rng.integer(0, static_cast<int>(palette.size()) - 1));
      return *(palette.begin() + i);
    };
    auto set = [&](core::Rgb color, float tex, float scale, float refl, float temp, float sun) {
      m.color = color;
      m.texture_amplitude = tex;
      m.texture_scale_m = scale;
      m.reflectivity = refl;
      m.temperature_K = temp;
      m.sun_heating_K = sun;
    };
    if (cls == "road") set({62, 62, 66}, 0.12f, 0.3f, 0.15f, 296, 16);
    else if (cls == "sidewalk") set({152, 150, 144}, 0.10f, 0.6f, 0.25f, 295, 10);
    else if (cls == "building") {
      set(pick({{182, 170, 150}, {150, 118, 98}, {204, 202, 196}, {122, 112, 106}, {172, 84, 62}}),
          0.10f, 1.0f, static_cast<float>(rng.uniform(0.25, 0.5)), 291, 9);
      m.pattern = Material::Pattern::kFacade;
    } else if (cls == "barrier") set(pick({{200, 200, 190}, {180, 60, 40}, {90, 90, 90}}), 0.1f, 0.3f, 0.4f, 293, 6);
    else if (cls == "pole") set({110, 110, 116}, 0.05f, 0.5f, 0.45f, 292, 5);
    else if (cls == "traffic-sign") set(pick({{230, 230, 230}, {200, 30, 30}, {30, 70, 180}}), 0.05f, 0.3f, 0.95f, 292, 3);
    else if (cls == "vegetation") set(pick({{58, 108, 38}, {72, 122, 44}, {48, 92, 34}}), 0.28f, 0.25f, 0.55f, 289, 3);
    else if (cls == "terrain") set(pick({{132, 112, 82}, {150, 134, 104}, {118, 104, 86}}), 0.22f, 0.6f, 0.3f, 294, 12);
    else if (cls == "person") set(pick({{40, 50, 120}, {160, 30, 30}, {30, 30, 30}, {220, 200, 60}, {90, 140, 90}, {230, 120, 30}}),
                                  0.05f, 0.3f, 0.35f, 305, 1);
    else if (cls == "bicycle") set(pick({{40, 40, 50}, {20, 90, 160}, {160, 20, 20}}), 0.05f, 0.2f, 0.3f, 292, 3);
    else if (cls == "car") set(pick({{200, 30, 30}, {30, 60, 160}, {222, 222, 222}, {22, 22, 22}, {122, 122, 132}}),
                               0.04f, 0.4f, static_cast<float>(rng.uniform(0.3, 0.8)), 299, 8);
    else if (cls == "truck") set(pick({{210, 210, 210}, {60, 110, 60}, {230, 160, 30}}), 0.05f, 0.4f, 0.5f, 300, 8);
    else if (cls == "water") set({42, 72, 92}, 0.05f, 1.0f, 0.02f, 286, 1);
    else if (cls == "other-object") set(pick({{140, 100, 60}, {90, 90, 100}, {200, 180, 60}, {60, 60, 60}}), 0.15f, 0.3f, 0.3f, 294, 6);
    return m;
  }

  /// WorldConfig::lidar_realism: what a LiDAR meets on a surface beyond one reflectivity per
  /// class. Draws nothing from the world's generator: the world is the same with and without.
  void lidarRealism(const std::string& cls, const std::string& kind, std::uint32_t instance_id, Material& m) const {
    if (cls == "vegetation" && kind != "ground") {
      m.penetration_m = 0.3f;  // crowns and hedges: returns from a few decimetres inside
    } else if (cls == "building") {
      m.window_transmission = 0.8f;
    } else if (cls == "car" || cls == "truck") {
      // Paint at the LiDAR's near infrared roughly as bright as in the visible: a black car
      // about 0.1, a white one about 0.7 (what the returns' detection follows).
      const float luma = (0.299f * m.color[0] + 0.587f * m.color[1] + 0.114f * m.color[2]) / 255.0f;
      m.reflectivity = 0.05f + 0.75f * luma;
    }
    // The remission an HDL-64E reads, calibrated on the real KITTI object frames' scans with
    // their camera pseudo-labels (never SemanticKITTI's labels; docs/lidar.md): the non-zero
    // readings' median is 0.25-0.36 for every class, divided here by the model's incidence
    // and range factors at the class's typical geometry; what differs by class is the share
    // read as exactly 0 within 25 m (car paint half its points; farther, the sensor's range
    // term, LidarModel::remission_zero_range_m, adds its own). Each object varies by +-15 %.
    // Over a surface the real readings spread far more than one value and the incidence and
    // range terms give: the interquartile range of the non-zero readings at 5-20 m, over the
    // median, is 0.46 on road, 0.37 sidewalk, 0.33 building, 0.50 vegetation, 0.26 terrain
    // and 0.78 car on those frames, 0.17-0.24 in the simulator without more. `variation` is
    // the log-normal spread that makes up the difference (IQR / median = 1.35 sigma); barrier,
    // pole and truck, too few on the frames to measure, take 0.25. Only with
    // WorldConfig::remission_variation.
    struct Remission {
      const char* cls;
      float r0, zero_share, variation;
    };
    static constexpr Remission kRemission[] = {
        {"road", 0.32f, 0.034f, 0.32f},    {"sidewalk", 0.34f, 0.003f, 0.24f},   {"building", 0.42f, 0.044f, 0.17f},
        {"barrier", 0.35f, 0.186f, 0.25f}, {"pole", 0.37f, 0.01f, 0.25f},        {"vegetation", 0.40f, 0.030f, 0.34f},
        {"terrain", 0.42f, 0.001f, 0.14f}, {"car", 0.36f, 0.503f, 0.56f},        {"truck", 0.35f, 0.038f, 0.25f}};
    for (const Remission& r : kRemission) {
      if (cls != r.cls) continue;
      const double jitter = 0.85 + 0.3 * hashUniform(deriveSeed(cfg.seed, 17, instance_id), 0);
      m.remission = static_cast<float>(r.r0 * jitter);
      m.remission_zero_share = r.zero_share;
      if (cfg.remission_variation) m.remission_variation = r.variation;
    }
  }

  /// Builds one ground object per class from a class map sampled on a grid: flat, merging
  /// runs of equal cells into single quads so that the ground costs few triangles, or with
  /// relief (WorldConfig::ground_relief).
  void ground(const std::function<std::string(double, double)>& classAt) {
    std::map<std::string, TriangleMesh> meshes;
    if (cfg.ground_relief) {
      reliefGround(classAt, meshes);
    } else {
      flatGround(classAt, meshes);
    }
    for (auto& [cls, mesh] : meshes) {
      // Grass: labelled by the config's convention, with the lawn's material.
      if (cls == kGrass) {
        add(cfg.grass_class, "ground", std::move(mesh), material("vegetation"));
      } else {
        add(cls, "ground", std::move(mesh));
      }
    }
  }

  void flatGround(const std::function<std::string(double, double)>& classAt, std::map<std::string, TriangleMesh>& meshes) const {
    const double cell = cfg.ground_cell_m;
    const double lo = world.bounds.min().x();
    const int n = static_cast<int>(std::round(cfg.size_m / cell));
    for (int j = 0; j < n; ++j) {
      const double y = lo + (j + 0.5) * cell;
      int start = 0;
      std::string cls = classAt(lo + 0.5 * cell, y);
      for (int i = 1; i <= n; ++i) {
        const std::string c = i < n ? classAt(lo + (i + 0.5) * cell, y) : std::string();
        if (c == cls) continue;
        meshes[cls].append(makeQuad(Vector2f(lo + start * cell, lo + j * cell),
                                    Vector2f(lo + i * cell, lo + (j + 1) * cell), 0.0f));
        start = i;
        cls = c;
      }
    }
  }

  /// The ground's height with relief: sidewalks a curb (12 cm) above the road, grass and
  /// terrain uneven at two scales (a few cm over a metre, +-15 cm over tens of metres,
  /// 5 cm up on average), water 5 cm down; roads and the rest flat at 0.
  float reliefAt(const std::string& cls, double x, double y) const {
    if (cls == "sidewalk") return 0.12f;
    if (cls == "water") return -0.05f;
    if (cls == "terrain" || cls == "vegetation" || cls == kGrass) {
      const std::uint64_t s = deriveSeed(cfg.seed, 31, 0);
      return 0.05f + 0.15f * valueNoise2(static_cast<float>(x / 12), static_cast<float>(y / 12), s) +
             0.03f * valueNoise2(static_cast<float>(x / 0.8), static_cast<float>(y / 0.8), s + 1);
    }
    return 0.0f;
  }

  /// One quad a cell, its corners at their class's height, and a wall where two cells'
  /// heights differ along their shared edge (a curb, a bank), facing the lower one and
  /// belonging to the higher one's class.
  void reliefGround(const std::function<std::string(double, double)>& classAt, std::map<std::string, TriangleMesh>& meshes) const {
    const double cell = cfg.ground_cell_m;
    const double lo = world.bounds.min().x();
    const int n = static_cast<int>(std::round(cfg.size_m / cell));
    std::vector<std::string> cls(static_cast<std::size_t>(n) * n);
    for (int j = 0; j < n; ++j)
      for (int i = 0; i < n; ++i) cls[static_cast<std::size_t>(j) * n + i] = classAt(lo + (i + 0.5) * cell, lo + (j + 0.5) * cell);
    auto at = [&](int i, int j) -> const std::string& { return cls[static_cast<std::size_t>(j) * n + i]; };
    auto quad = [](TriangleMesh& m, const Vector3f& a, const Vector3f& b, const Vector3f& c, const Vector3f& d) {
      const int k = static_cast<int>(m.vertices.size());
      m.vertices.insert(m.vertices.end(), {a, b, c, d});
      m.triangles.emplace_back(k, k + 1, k + 2);
      m.triangles.emplace_back(k, k + 2, k + 3);
    };
    for (int j = 0; j < n; ++j) {
      for (int i = 0; i < n; ++i) {
        const std::string& c = at(i, j);
        const float x0 = static_cast<float>(lo + i * cell), x1 = static_cast<float>(lo + (i + 1) * cell);
        const float y0 = static_cast<float>(lo + j * cell), y1 = static_cast<float>(lo + (j + 1) * cell);
        const auto h = [&](const std::string& k, float x, float y) { return reliefAt(k, x, y); };
        quad(meshes[c], {x0, y0, h(c, x0, y0)}, {x1, y0, h(c, x1, y0)}, {x1, y1, h(c, x1, y1)}, {x0, y1, h(c, x0, y1)});
        if (i + 1 < n && at(i + 1, j) != c) {  // the edge x = x1 with the cell to +x
          const std::string& o = at(i + 1, j);
          const float a0 = h(c, x1, y0), a1 = h(c, x1, y1), b0 = h(o, x1, y0), b1 = h(o, x1, y1);
          if (a0 + a1 > b0 + b1 + 2e-3f) quad(meshes[c], {x1, y0, b0}, {x1, y1, b1}, {x1, y1, a1}, {x1, y0, a0});
          else if (b0 + b1 > a0 + a1 + 2e-3f) quad(meshes[o], {x1, y1, a1}, {x1, y0, a0}, {x1, y0, b0}, {x1, y1, b1});
        }
        if (j + 1 < n && at(i, j + 1) != c) {  // the edge y = y1 with the cell to +y
          const std::string& o = at(i, j + 1);
          const float a0 = h(c, x0, y1), a1 = h(c, x1, y1), b0 = h(o, x0, y1), b1 = h(o, x1, y1);
          if (a0 + a1 > b0 + b1 + 2e-3f) quad(meshes[c], {x1, y1, b1}, {x0, y1, b0}, {x0, y1, a0}, {x1, y1, a1});
          else if (b0 + b1 > a0 + a1 + 2e-3f) quad(meshes[o], {x0, y1, a0}, {x1, y1, a1}, {x1, y1, b1}, {x0, y1, b0});
        }
      }
    }
  }
  /// What a ground class map says for grass: "vegetation" in the presets' convention (the
  /// ground object as before), else a surface of its own.
  std::string grass() const { return cfg.grass_class == "vegetation" ? "vegetation" : kGrass; }
  static constexpr const char* kGrass = "grass";

  const WorldConfig& cfg;
  const core::LabelSpace& space;
  Rng rng;
  World world;
};

// ---- object meshes, each in its own frame: x forward, z up, bottom at z = 0 ----

TriangleMesh wheel(float x, float y, float r, float w) {
  TriangleMesh m = makeCylinder(r, w, 10);
  m.transform(SE3::fromYawPitchRoll(0, 0, M_PI / 2, {x, y + 0.5 * w, r}));
  return m;
}

/// A car: two boxes (the presets), or with WorldConfig::lidar_realism a car's side profile
/// (bumpers, a hood sloping to the windshield, a 1.45 m roof, the rear window and trunk)
/// extruded across its width. The same random draws either way.
TriangleMesh carMesh(Rng& rng, bool shaped) {
  const float l = static_cast<float>(rng.uniform(3.9, 4.8)), w = static_cast<float>(rng.uniform(1.7, 1.9));
  TriangleMesh m;
  if (shaped) {
    m = makeExtrudedProfile({{-0.5f * l, 0.3f}, {0.5f * l, 0.3f}, {0.5f * l, 0.68f}, {0.46f * l, 0.82f}, {0.2f * l, 0.95f},
                             {-0.05f * l, 1.45f}, {-0.3f * l, 1.45f}, {-0.43f * l, 1.02f}, {-0.5f * l, 0.95f}},
                            w);
  } else {
    m = makeBox({l, w, 0.75f});
    m.transform(SE3::fromYawPitchRoll(0, 0, 0, {0, 0, 0.3}));
    TriangleMesh cabin = makeBox({0.55f * l, w - 0.15f, 0.55f});
    cabin.transform(SE3::fromYawPitchRoll(0, 0, 0, {-0.08 * l, 0, 1.05}));
    m.append(cabin);
  }
  for (float sx : {-1.0f, 1.0f})
    for (float sy : {-1.0f, 1.0f}) m.append(wheel(sx * 0.33f * l, sy * 0.5f * w - (sy > 0 ? 0.2f : 0.0f), 0.32f, 0.2f));
  return m;
}

TriangleMesh truckMesh(Rng& rng) {
  const float l = static_cast<float>(rng.uniform(6.5, 9.0));
  TriangleMesh m = makeBox({l - 2.3f, 2.5f, 2.7f});
  m.transform(SE3::fromYawPitchRoll(0, 0, 0, {-1.15, 0, 0.6}));
  TriangleMesh cab = makeBox({2.2f, 2.4f, 2.3f});
  cab.transform(SE3::fromYawPitchRoll(0, 0, 0, {0.5 * l - 1.1, 0, 0.55}));
  m.append(cab);
  for (float sx : {-0.35f, 0.1f, 0.4f})
    for (float sy : {-1.0f, 1.0f}) m.append(wheel(sx * l, sy * 1.15f - (sy > 0 ? 0.25f : 0.0f), 0.5f, 0.25f));
  return m;
}

TriangleMesh personMesh(Rng& rng) {
  const float h = static_cast<float>(rng.uniform(1.55, 1.9));
  TriangleMesh m = makeCylinder(0.19f, 0.8f * h, 8);
  TriangleMesh shoulders = makeBox({0.28f, 0.48f, 0.32f * h});
  shoulders.transform(SE3::fromYawPitchRoll(0, 0, 0, {0, 0, 0.5 * h}));
  m.append(shoulders);
  TriangleMesh head = makeEllipsoid({0.1f, 0.09f, 0.12f}, 1);
  head.transform(SE3::fromYawPitchRoll(0, 0, 0, {0, 0, 0.9 * h}));
  m.append(head);
  return m;
}

TriangleMesh bicycleMesh() {
  TriangleMesh m = makeBox({1.1f, 0.05f, 0.08f});
  m.transform(SE3::fromYawPitchRoll(0, 0, 0, {0, 0, 0.55}));
  TriangleMesh seat = makeBox({0.06f, 0.05f, 0.45f});
  seat.transform(SE3::fromYawPitchRoll(0, 0, 0, {-0.2, 0, 0.35}));
  m.append(seat);
  for (float x : {-0.55f, 0.55f}) m.append(wheel(x, -0.02f, 0.34f, 0.04f));
  return m;
}

TriangleMesh treeCrown(Rng& rng, float trunk_h) {
  const float r = static_cast<float>(rng.uniform(1.4, 3.2));
  TriangleMesh crown = makeEllipsoid({r, r, static_cast<float>(r * rng.uniform(0.9, 1.5))}, 2);
  crown.transform(SE3::fromYawPitchRoll(0, 0, 0, {0, 0, trunk_h + 0.8 * r}));
  return crown;
}

/// A closed rectangle route around (cx, cy) with half sides (hx, hy), clockwise if `cw`.
MotionPath rectRoute(double cx, double cy, double hx, double hy, bool cw, double speed, double offset) {
  MotionPath p;
  p.waypoints = {{cx - hx, cy - hy}, {cx + hx, cy - hy}, {cx + hx, cy + hy}, {cx - hx, cy + hy}};
  if (cw) std::reverse(p.waypoints.begin(), p.waypoints.end());
  p.speed_mps = speed;
  p.start_offset_m = offset * p.length();
  return p;
}

void addTree(Builder& b, double x, double y) {
  const float trunk_h = static_cast<float>(b.rng.uniform(1.8, 3.5));
  TriangleMesh t = makeCylinder(static_cast<float>(b.rng.uniform(0.12, 0.3)), trunk_h + 1.0f, 8);
  t.append(treeCrown(b.rng, trunk_h));
  b.add("vegetation", "tree", b.placed(std::move(t), placeAt(x, y, 0, b.rng.uniform(0, 6.3))));
}

void addSign(Builder& b, double x, double y, double yaw) {
  b.add("pole", "sign-pole", b.placed(makeCylinder(0.05f, 2.8f, 8), placeAt(x, y, 0)));
  TriangleMesh plate = makeBox({0.04f, 0.7f, 0.7f});
  plate.transform(SE3::fromYawPitchRoll(yaw, 0, 0, {x + 0.06 * std::cos(yaw), y + 0.06 * std::sin(yaw), 2.1}));
  b.add("traffic-sign", "sign", std::move(plate));
}

void addClutter(Builder& b, double x, double y) {
  const int kind = b.rng.integer(0, 2);
  const double yaw = b.rng.uniform(0, 2 * M_PI);
  if (kind == 0) b.add("other-object", "bench", b.placed(makeBox({1.6f, 0.5f, 0.48f}), placeAt(x, y, 0, yaw)));
  else if (kind == 1) b.add("other-object", "bin", b.placed(makeCylinder(0.3f, 1.0f, 10), placeAt(x, y, 0)));
  else b.add("other-object", "crate",
             b.placed(makeBox(Vector3f::Constant(static_cast<float>(b.rng.uniform(0.5, 1.2)))), placeAt(x, y, 0, yaw)));
}

// ---- campus ----

struct Block {
  double cx = 0, cy = 0, half = 0;  // centre and half side of the interior (between the sidewalks)
  bool park = false;
  std::vector<Eigen::AlignedBox2d> keepout;  // building footprints (grown) and the pond
  std::vector<Eigen::AlignedBox2d> terrain;  // dirt patches
  std::optional<Eigen::Vector3d> pond;       // centre x, y and radius
};

/// The streets and blocks of a campus world (CampusLayout), with the ground classes.
struct CampusLayout {
  double lo = 0;  ///< the world's lower corner (x and y)
  int lines = 0;  ///< street lines in x and in y
  double road_h = 0, walk = 0, interior = 0, footpath = 0;  ///< half road, road + sidewalk, block interior, footpath ring
  std::vector<Block> blocks;
};

CampusLayout campusLayout(Builder& b) {
  const WorldConfig& c = b.cfg;
  World& w = b.world;
  Rng& rng = b.rng;
  CampusLayout L;
  const double lo = L.lo = w.bounds.min().x();
  const int lines = L.lines = static_cast<int>(std::floor(c.size_m / c.block_m)) + 1;
  for (int k = 0; k < lines; ++k) {
    w.street_x_m.push_back(lo + k * c.block_m);
    w.street_y_m.push_back(lo + k * c.block_m);
  }
  w.road_width_m = c.road_width_m;
  const double road_h = L.road_h = 0.5 * c.road_width_m, walk = L.walk = road_h + c.sidewalk_width_m;
  const double interior = L.interior = 0.5 * c.block_m - walk;
  const double footpath = L.footpath = interior - 5.0;  // ring of paths inside every block

  std::vector<Block>& blocks = L.blocks;
  for (int i = 0; i + 1 < lines; ++i) {
    for (int j = 0; j + 1 < lines; ++j) {
      Block& blk = blocks.emplace_back();  // in place: moving the optional<Vector3d> trips GCC 12's -Wmaybe-uninitialized
      blk.cx = lo + (i + 0.5) * c.block_m;
      blk.cy = lo + (j + 0.5) * c.block_m;
      blk.half = interior;
    }
  }
  const std::size_t park_a = static_cast<std::size_t>(rng.integer(0, static_cast<int>(blocks.size()) - 1));
  blocks[park_a].park = true;
  blocks[park_a].pond = Eigen::Vector3d(blocks[park_a].cx + rng.uniform(-4, 4),
                                        blocks[park_a].cy + rng.uniform(-4, 4), rng.uniform(7, 11));
  blocks[(park_a + blocks.size() / 2 + 1) % blocks.size()].park = true;
  for (auto& blk : blocks) {
    for (int t = 0; t < 2; ++t) {
      const double x = blk.cx + rng.uniform(-interior + 2, interior - 8), y = blk.cy + rng.uniform(-interior + 2, interior - 8);
      blk.terrain.emplace_back(Vector2d(x, y), Vector2d(x + rng.uniform(3, 8), y + rng.uniform(3, 8)));
    }
  }
  auto blockAt = [&](double x, double y) -> const Block& {
    const int i = std::clamp(static_cast<int>((x - lo) / c.block_m), 0, lines - 2);
    const int j = std::clamp(static_cast<int>((y - lo) / c.block_m), 0, lines - 2);
    return blocks[static_cast<std::size_t>(i * (lines - 1) + j)];
  };
  b.ground([&](double x, double y) -> std::string {
    double d = 1e9;
    for (int k = 0; k < lines; ++k) d = std::min({d, std::abs(x - w.street_x_m[k]), std::abs(y - w.street_y_m[k])});
    if (d < road_h) return "road";
    if (d < walk) return "sidewalk";
    const Block& blk = blockAt(x, y);
    const double ring = std::max(std::abs(x - blk.cx), std::abs(y - blk.cy));
    if (std::abs(ring - footpath) < 1.0) return "sidewalk";
    if (blk.pond && std::hypot(x - blk.pond->x(), (y - blk.pond->y()) * 1.3) < blk.pond->z()) return "water";
    for (const auto& t : blk.terrain) if (t.contains(Vector2d(x, y))) return "terrain";
    return b.grass();
  });

  return L;
}

/// What stands in one block: buildings (unless a park), trees, bushes, clutter.
void campusBlock(Builder& b, const CampusLayout& L, Block& blk) {
  const WorldConfig& c = b.cfg;
  Rng& rng = b.rng;
  const double interior = L.interior, footpath = L.footpath;
  if (blk.pond) blk.keepout.emplace_back(Vector2d(blk.pond->x() - blk.pond->z(), blk.pond->y() - blk.pond->z()),
                                         Vector2d(blk.pond->x() + blk.pond->z(), blk.pond->y() + blk.pond->z()));
  if (!blk.park) {
    // One or two buildings inside the footpath ring; L shapes and gable roofs vary them.
    const double region = footpath - 3.0;
    const int count = rng.chance(0.35) ? 2 : 1;
    for (int n = 0; n < count; ++n) {
      const double sx = count == 1 ? rng.uniform(10, 2 * region - 2) : rng.uniform(8, region - 2);
      const double sy = rng.uniform(8, 2 * region - 2);
      const double cx = count == 1 ? blk.cx + rng.uniform(-(region - sx / 2), region - sx / 2)
                                   : blk.cx + (n == 0 ? -1 : 1) * (region / 2);
      const double cy = blk.cy + rng.uniform(-(region - sy / 2), region - sy / 2);
      const float height = static_cast<float>(rng.uniform(5, 30));
      TriangleMesh m = b.placed(makeBox({static_cast<float>(sx), static_cast<float>(sy), height}), placeAt(cx, cy, 0));
      if (rng.chance(0.4)) {  // L shape: a lower wing
        const double wx = sx * rng.uniform(0.3, 0.6), wy = sy * rng.uniform(0.3, 0.6);
        m.append(b.placed(makeBox({static_cast<float>(wx), static_cast<float>(wy), height * 0.6f}),
                          placeAt(cx + 0.5 * (sx - wx), cy + 0.5 * (sy + wy) - 0.1, 0)));
      }
      if (rng.chance(0.4)) {
        m.append(b.placed(makeGableRoof({static_cast<float>(sx), static_cast<float>(sy)},
                                        static_cast<float>(rng.uniform(2, 4))), placeAt(cx, cy, height)));
      }
      b.add("building", "building", std::move(m));
      blk.keepout.emplace_back(Vector2d(cx - sx / 2 - 1.5, cy - sy / 2 - 1.5), Vector2d(cx + sx / 2 + 1.5, cy + sy / 2 + 1.5));
      if (rng.chance(0.3)) {  // a fence along one side
        for (double s = -sx / 2; s < sx / 2 - 2; s += 2.6) {
          b.add("barrier", "fence", b.placed(makeBox({2.4f, 0.08f, 1.2f}), placeAt(cx + s + 1.2, cy - sy / 2 - 1.0, 0)));
        }
      }
      for (int k = 0; k < 2; ++k) {  // parked bicycles at the door
        b.add("bicycle", "bicycle", b.placed(bicycleMesh(), placeAt(cx + sx / 2 + 0.8, cy - 1.0 + 0.7 * k, 0, M_PI / 2)));
      }
    }
  }
  auto freeSpot = [&](double margin) -> std::optional<Vector2d> {
    for (int attempt = 0; attempt < 30; ++attempt) {
      const Vector2d p(blk.cx + rng.uniform(-interior + margin, interior - margin),
                       blk.cy + rng.uniform(-interior + margin, interior - margin));
      bool ok = std::abs(std::max(std::abs(p.x() - blk.cx), std::abs(p.y() - blk.cy)) - footpath) > 1.0 + margin;
      for (const auto& k : blk.keepout) ok = ok && k.exteriorDistance(p) > margin;
      if (ok) return p;
    }
    return std::nullopt;
  };
  const int trees = blk.park ? 2 * c.trees_per_block : c.trees_per_block;
  for (int t = 0; t < trees; ++t) if (auto p = freeSpot(2.5)) addTree(b, p->x(), p->y());
  for (int t = 0; t < c.trees_per_block / 2; ++t) {
    if (auto p = freeSpot(1.0)) {
      const float r = static_cast<float>(rng.uniform(0.5, 1.2));
      b.add("vegetation", "bush", b.placed(makeEllipsoid({r, r * 1.2f, r * 0.8f}, 1), placeAt(p->x(), p->y(), 0.3 * r)));
    }
  }
  for (int t = 0; t < c.clutter_per_block; ++t) if (auto p = freeSpot(0.8)) addClutter(b, p->x(), p->y());
}

/// Street furniture and the cars parked along the kerbs.
void campusStreets(Builder& b, const CampusLayout& L) {
  const WorldConfig& c = b.cfg;
  World& w = b.world;
  Rng& rng = b.rng;
  const int lines = L.lines;
  const double road_h = L.road_h, walk = L.walk, interior = L.interior;
  const std::vector<Block>& blocks = L.blocks;
  // Street furniture along every street line: lamps on both sidewalks, signs at crossings.
  for (int k = 0; k < lines; ++k) {
    for (int m = 0; m + 1 < lines; ++m) {
      for (double s = walk + 6; s < c.block_m - walk - 6; s += 24) {
        const double along = w.street_y_m[m] + s, off = road_h + 0.6;
        for (double side : {-1.0, 1.0}) {
          b.add("pole", "lamp", b.placed(makeCylinder(0.09f, 6.0f, 8), placeAt(w.street_x_m[k] + side * off, along, 0)));
          b.add("pole", "lamp", b.placed(makeCylinder(0.09f, 6.0f, 8), placeAt(along, w.street_y_m[k] + side * off, 0)));
        }
      }
    }
    for (int m = 0; m < lines; ++m) {
      if (rng.chance(0.5)) addSign(b, w.street_x_m[k] + road_h + 1.2, w.street_y_m[m] + road_h + 1.2, M_PI);
      if (rng.chance(0.3)) {
        b.add("barrier", "jersey-barrier",
              b.placed(makeBox({3.0f, 0.6f, 0.8f}), placeAt(w.street_x_m[k] - road_h - 1.5, w.street_y_m[m] + walk + 3, 0, M_PI / 2)));
      }
    }
  }
  // Parked cars along the kerbs, away from the crossings.
  for (std::size_t bi = 0; bi < blocks.size(); ++bi) {
    const Block& blk = blocks[bi];
    for (int n = 0; n < c.parked_cars_per_block; ++n) {
      const double along = rng.uniform(-interior + 4, interior - 4);
      const double off = 0.5 * c.block_m - road_h + 1.1;
      const int side = rng.integer(0, 3);
      const double x = side < 2 ? blk.cx + (side == 0 ? -off : off) : blk.cx + along;
      const double y = side < 2 ? blk.cy + along : blk.cy + (side == 2 ? -off : off);
      const double yaw = side < 2 ? M_PI / 2 : 0.0;
      if (rng.chance(0.15)) b.add("truck", "parked-truck", b.placed(truckMesh(rng), placeAt(x, y, 0, yaw)));
      else b.add("car", "parked-car", b.placed(carMesh(rng, c.lidar_realism), placeAt(x, y, 0, yaw)));
    }
  }
}

void campusTraffic(Builder& b, const CampusLayout& L) {
  const WorldConfig& c = b.cfg;
  Rng& rng = b.rng;
  const double interior = L.interior, footpath = L.footpath;
  const std::vector<Block>& blocks = L.blocks;
  // Traffic: cars and trucks loop around blocks in the inner lane; persons walk the
  // footpaths and sidewalks; cyclists ride the sidewalk rings.
  auto randomBlock = [&]() -> const Block& { return blocks[static_cast<std::size_t>(rng.integer(0, static_cast<int>(blocks.size()) - 1))]; };
  for (int n = 0; n < c.moving_cars + c.moving_trucks; ++n) {
    const Block& blk = randomBlock();
    const double h = 0.5 * c.block_m - 2.0;
    const bool truck = n >= c.moving_cars;
    MotionPath p = rectRoute(blk.cx, blk.cy, h, h, true, truck ? rng.uniform(3, 6) : rng.uniform(4, 8), rng.uniform());
    if (truck) b.addMoving("truck", "moving-truck", truckMesh(rng), std::move(p));
    else b.addMoving("car", "moving-car", carMesh(rng, c.lidar_realism), std::move(p));
  }
  for (int n = 0; n < c.persons; ++n) {
    const Block& blk = randomBlock();
    const double ring = rng.chance(0.6) ? footpath + rng.uniform(-0.5, 0.5) : interior + 0.5 * c.sidewalk_width_m;
    b.addMoving("person", "pedestrian", personMesh(rng), rectRoute(blk.cx, blk.cy, ring, ring, rng.chance(0.5), rng.uniform(1.0, 1.6), rng.uniform()));
  }
  for (int n = 0; n < c.moving_bicycles; ++n) {
    const Block& blk = randomBlock();
    const double ring = interior + 0.5 * c.sidewalk_width_m;
    MotionPath p = rectRoute(blk.cx, blk.cy, ring, ring, rng.chance(0.5), rng.uniform(3, 5), rng.uniform());
    b.addMoving("bicycle", "cyclist-bicycle", bicycleMesh(), p);
    p.z_m = 0.35;
    b.addMoving("person", "cyclist", personMesh(rng), p);
  }
}

void campus(Builder& b) {
  CampusLayout layout = campusLayout(b);
  for (auto& blk : layout.blocks) campusBlock(b, layout, blk);
  campusStreets(b, layout);
  campusTraffic(b, layout);
}

// ---- disaster site ----

void disaster(Builder& b) {
  const WorldConfig& c = b.cfg;
  World& w = b.world;
  Rng& rng = b.rng;
  const double half = 0.5 * c.size_m;
  w.street_y_m = {0.0};
  w.road_width_m = c.road_width_m;
  const double road_h = 0.5 * c.road_width_m;
  std::vector<Eigen::Vector3d> puddles, grass;
  for (int k = 0; k < 4; ++k) puddles.emplace_back(rng.uniform(-half + 10, half - 10), rng.uniform(12, half - 10) * (k % 2 ? 1 : -1), rng.uniform(2, 5));
  for (int k = 0; k < 6; ++k) grass.emplace_back(rng.uniform(-half + 10, half - 10), rng.uniform(-half + 10, half - 10), rng.uniform(6, 14));
  b.ground([&](double x, double y) -> std::string {
    if (std::abs(y) < road_h) return "road";
    if (std::abs(y) < road_h + c.sidewalk_width_m) return "sidewalk";
    for (const auto& p : puddles) if (std::hypot(x - p.x(), y - p.y()) < p.z()) return "water";
    for (const auto& g : grass) if (std::hypot(x - g.x(), y - g.y()) < g.z() * (1 + 0.3 * valueNoise(x / 5, y / 5, 0, 7))) return b.grass();
    return "terrain";
  });
  std::vector<Vector2d> sites;
  const int n_sites = 7;
  for (int k = 0; k < n_sites; ++k) {
    const double a = 2 * M_PI * k / n_sites + rng.uniform(-0.2, 0.2);
    const double r = rng.uniform(0.35, 0.7) * half;
    Vector2d s(r * std::cos(a), r * std::sin(a));
    if (std::abs(s.y()) < road_h + 14) s.y() = (s.y() < 0 ? -1 : 1) * (road_h + 14);
    sites.push_back(s);
  }
  for (const auto& s : sites) {
    // What still stands, slightly tilted; slabs that fell; a rubble pile around them.
    const float sx = static_cast<float>(rng.uniform(8, 14)), sy = static_cast<float>(rng.uniform(8, 14));
    const float h = static_cast<float>(rng.uniform(4, 15));
    TriangleMesh ruin = makeBox({sx * 0.6f, sy * 0.7f, h});
    ruin.transform(SE3::fromYawPitchRoll(rng.uniform(0, 3.1), rng.uniform(-0.12, 0.12), rng.uniform(-0.12, 0.12),
                                         {s.x(), s.y(), -0.3}));
    for (int k = 0; k < rng.integer(2, 4); ++k) {
      TriangleMesh slab = makeBox({static_cast<float>(rng.uniform(5, 9)), static_cast<float>(rng.uniform(4, 7)), 0.35f});
      slab.transform(SE3::fromYawPitchRoll(rng.uniform(0, 6.3), rng.uniform(0.2, 0.7), rng.uniform(-0.3, 0.3),
                                           {s.x() + rng.uniform(-8, 8), s.y() + rng.uniform(-8, 8), rng.uniform(-0.5, 1.5)}));
      ruin.append(slab);
    }
    b.add("building", "ruin", std::move(ruin));
    TriangleMesh rubble;
    for (int k = 0; k < rng.integer(30, 60); ++k) {
      TriangleMesh piece = makeBox(Vector3f(static_cast<float>(rng.uniform(0.3, 1.6)), static_cast<float>(rng.uniform(0.3, 1.6)),
                                            static_cast<float>(rng.uniform(0.2, 1.0))));
      const double a = rng.uniform(0, 2 * M_PI), r = std::abs(rng.normal(0, 6.0)) + 2.0;
      piece.transform(SE3::fromYawPitchRoll(rng.uniform(0, 6.3), rng.uniform(-0.6, 0.6), rng.uniform(-0.6, 0.6),
                                            {s.x() + r * std::cos(a), s.y() + r * std::sin(a), -0.2}));
      rubble.append(piece);
    }
    b.add("building", "rubble", std::move(rubble));
    if (rng.chance(0.5)) {  // a construction fence around part of the site
      for (int k = 0; k < 6; ++k) {
        b.add("barrier", "fence", b.placed(makeBox({2.4f, 0.08f, 1.8f}), placeAt(s.x() - 7 + 2.5 * k, s.y() - 13, 0)));
      }
    }
  }
  for (int k = 0; k < 80; ++k) {  // debris everywhere off the road
    const double x = rng.uniform(-half + 3, half - 3), y = rng.uniform(-half + 3, half - 3);
    if (std::abs(y) < road_h + 1) continue;
    TriangleMesh m = rng.chance(0.5) ? makeBox(Vector3f(static_cast<float>(rng.uniform(0.3, 2)), static_cast<float>(rng.uniform(0.2, 1)), 0.3f))
                                     : makeCylinder(static_cast<float>(rng.uniform(0.1, 0.3)), static_cast<float>(rng.uniform(1, 4)), 8);
    m.transform(SE3::fromYawPitchRoll(rng.uniform(0, 6.3), rng.chance(0.5) ? M_PI / 2 : 0.0, 0, {x, y, 0}));
    b.add("other-object", "debris", std::move(m));
  }
  // The fire truck and other vehicles; some cars overturned.
  Material red = b.material("truck");
  red.color = {200, 20, 20};
  b.add("truck", "fire-truck", b.placed(truckMesh(rng), placeAt(sites[0].x() + 10, sites[0].y(), 0, 0.4)), red);
  b.add("truck", "parked-truck", b.placed(truckMesh(rng), placeAt(-half * 0.5, road_h + 6, 0, 0.1)));
  for (int k = 0; k < 6; ++k) {
    const double x = rng.uniform(-half + 10, half - 10), y = (k % 2 ? 1 : -1) * rng.uniform(road_h + 5, half - 10);
    TriangleMesh car = carMesh(rng, c.lidar_realism);
    const bool overturned = rng.chance(0.3);
    car.transform(SE3::fromYawPitchRoll(rng.uniform(0, 6.3), 0, overturned ? M_PI : 0.0, {x, y, overturned ? 1.7 : 0.0}));
    b.add("car", overturned ? "overturned-car" : "parked-car", std::move(car));
  }
  for (int k = 0; k < 3; ++k) b.add("bicycle", "bicycle", b.placed(bicycleMesh(), placeAt(rng.uniform(-half + 10, half - 10), road_h + 4.0, 0, rng.uniform(0, 6.3))));
  for (int k = 0; k < 25; ++k) {
    const auto& g = grass[static_cast<std::size_t>(k) % grass.size()];
    addTree(b, g.x() + rng.uniform(-g.z(), g.z()) * 0.7, g.y() + rng.uniform(-g.z(), g.z()) * 0.7);
  }
  for (int k = 0; k < 12; ++k) {
    TriangleMesh pole = makeCylinder(0.1f, 7.0f, 8);
    pole.transform(SE3::fromYawPitchRoll(0, rng.chance(0.3) ? rng.uniform(0.2, 0.6) : 0.0, 0,
                                         {-half + 8 + k * (c.size_m - 16) / 11, -road_h - 1.0, 0}));
    b.add("pole", "pole", std::move(pole));
  }
  for (int k = 0; k < 3; ++k) addSign(b, rng.uniform(-half + 10, half - 10), road_h + 1.5, -M_PI / 2);
  for (int k = 0; k < 8; ++k) {
    b.add("barrier", "jersey-barrier", b.placed(makeBox({3.0f, 0.6f, 0.8f}), placeAt(-half + 15 + 16 * k, road_h + 2.2, 0)));
  }
  // Moving: vehicles on the road, rescue workers around the sites.
  const double lane = 2.0, run = half - 8;
  for (int k = 0; k < c.moving_cars + c.moving_trucks; ++k) {
    MotionPath p;
    p.waypoints = {{-run, -lane}, {run, -lane}, {run, lane}, {-run, lane}};
    p.speed_mps = k < c.moving_cars ? rng.uniform(4, 7) : rng.uniform(2, 4);
    p.start_offset_m = rng.uniform() * p.length();
    if (k < c.moving_cars) b.addMoving("car", "moving-car", carMesh(rng, c.lidar_realism), p);
    else b.addMoving("truck", "moving-truck", truckMesh(rng), p);
  }
  for (int k = 0; k < c.persons; ++k) {
    const auto& s = sites[static_cast<std::size_t>(k) % sites.size()];
    const double r = rng.uniform(9, 13);
    b.addMoving("person", "rescuer", personMesh(rng), rectRoute(s.x(), s.y(), r, r * rng.uniform(0.7, 1.0), rng.chance(0.5), rng.uniform(0.8, 1.4), rng.uniform()));
  }
  for (int k = 0; k < c.moving_bicycles; ++k) {
    MotionPath p;
    p.waypoints = {{-run, road_h + 1.5}, {run, road_h + 1.5}, {run, road_h + 2.5}, {-run, road_h + 2.5}};
    p.speed_mps = rng.uniform(3, 5);
    p.start_offset_m = rng.uniform() * p.length();
    b.addMoving("bicycle", "cyclist-bicycle", bicycleMesh(), p);
    p.z_m = 0.35;
    b.addMoving("person", "cyclist", personMesh(rng), p);
  }
}

}  // namespace

World generateWorld(const WorldConfig& config, const core::LabelSpace& space) {
  config.validate();
  Builder b(config, space);
  if (config.preset == "campus") campus(b);
  else disaster(b);
  return std::move(b.world);
}

}  // namespace semfuse::sim
