#include "semfuse/io/pcd.hpp"

#include <algorithm>
#include <map>
#include <sstream>

#include "semfuse/core/error.hpp"
#include "semfuse/io/file_util.hpp"

namespace semfuse::io {

using core::FileError;

namespace {

std::optional<ScalarType> pcdType(char type, int size) {
  if (type == 'F' && size == 4) return ScalarType::kFloat32;
  if (type == 'F' && size == 8) return ScalarType::kFloat64;
  if (type == 'U' && size == 1) return ScalarType::kUInt8;
  if (type == 'U' && size == 2) return ScalarType::kUInt16;
  if (type == 'U' && size == 4) return ScalarType::kUInt32;
  if (type == 'I' && size == 1) return ScalarType::kInt8;
  if (type == 'I' && size == 2) return ScalarType::kInt16;
  if (type == 'I' && size == 4) return ScalarType::kInt32;
  return std::nullopt;
}

std::pair<char, int> pcdTypeOf(ScalarType t) {
  switch (t) {
    case ScalarType::kInt8: return {'I', 1};
    case ScalarType::kUInt8: return {'U', 1};
    case ScalarType::kInt16: return {'I', 2};
    case ScalarType::kUInt16: return {'U', 2};
    case ScalarType::kInt32: return {'I', 4};
    case ScalarType::kUInt32: return {'U', 4};
    case ScalarType::kFloat32: return {'F', 4};
    case ScalarType::kFloat64: return {'F', 8};
  }
  return {'F', 4};
}

struct PcdField {
  std::string name;
  ScalarType type;
  int count;
};

}  // namespace

std::vector<Column> readPcdColumns(const std::filesystem::path& path) {
  const std::vector<char> bytes = readBinaryFile(path);
  std::map<std::string, std::vector<std::string>> header;
  std::size_t pos = 0, line_no = 0;
  while (header.count("DATA") == 0) {
    if (pos >= bytes.size()) throw FileError(path, "PCD header has no DATA line");
    std::size_t end = pos;
    while (end < bytes.size() && bytes[end] != '\n') ++end;
    const auto tok = splitWhitespace(std::string(bytes.data() + pos, end - pos));
    pos = end + 1;
    ++line_no;
    if (tok.empty() || tok[0][0] == '#') continue;
    header[tok[0]] = std::vector<std::string>(tok.begin() + 1, tok.end());
  }
  auto field = [&](const char* key) -> const std::vector<std::string>& {
    const auto it = header.find(key);
    if (it == header.end()) throw FileError(path, std::string("PCD header field ") + key + " missing");
    return it->second;
  };
  const auto& names = field("FIELDS");
  const auto& sizes = field("SIZE");
  const auto& types = field("TYPE");
  std::vector<std::string> counts(names.size(), "1");
  if (header.count("COUNT")) counts = header["COUNT"];
  if (sizes.size() != names.size() || types.size() != names.size() || counts.size() != names.size()) {
    throw FileError(path, "PCD header: FIELDS, SIZE, TYPE and COUNT differ in length");
  }
  std::vector<PcdField> fields;
  std::size_t stride = 0;
  for (std::size_t k = 0; k < names.size(); ++k) {
    const int size = static_cast<int>(parseCount(sizes[k], path, 0, k, 8));
    const auto type = pcdType(types[k].empty() ? '?' : types[k][0], size);
    if (!type) throw FileError(path, "PCD field '" + names[k] + "': TYPE " + types[k] + " SIZE " + sizes[k] + " unsupported");
    const int count = static_cast<int>(parseCount(counts[k], path, 0, k, 1 << 20));
    if (count < 1) throw FileError(path, "PCD field '" + names[k] + "': COUNT must be >= 1");
    fields.push_back({names[k], *type, count});
    stride += static_cast<std::size_t>(size) * count;
  }
  const std::size_t n = parseCount(field("POINTS").at(0), path, 0, 0);
  const std::string data = field("DATA").at(0);
  const std::size_t available = bytes.size() - std::min(pos, bytes.size());
  std::size_t values = 0;
  for (const auto& f : fields) values += static_cast<std::size_t>(f.count);
  // Before the columns are allocated: binary points take the stride, ascii ones at least a
  // digit and a separator per value.
  if (data == "binary" || data == "ascii") checkPointsFit(n, data == "binary" ? stride : 2 * values, available, path);
  std::vector<Column> cols;
  for (const auto& f : fields) cols.push_back({f.name, f.type, std::vector<double>(data == "binary" || data == "ascii" ? n : 0)});
  if (data == "binary") {
    const char* p = bytes.data() + pos;
    for (std::size_t i = 0; i < n; ++i) {
      for (std::size_t k = 0; k < fields.size(); ++k) {
        cols[k].values[i] = readScalar(fields[k].type, p);  // first element of multi-count
        p += scalarSize(fields[k].type) * fields[k].count;
      }
    }
  } else if (data == "ascii") {
    std::istringstream in(std::string(bytes.begin() + pos, bytes.end()));
    std::string line;
    for (std::size_t i = 0; i < n; ++i) {
      if (!std::getline(in, line)) {
        throw FileError(path, "truncated: point " + std::to_string(i) + " of " + std::to_string(n) + " missing");
      }
      const auto tok = splitWhitespace(line);
      std::size_t t = 0;
      for (std::size_t k = 0; k < fields.size(); ++k) {
        if (t >= tok.size()) throw FileError(path, "line " + std::to_string(line_no + i + 1) + ": too few values");
        // ascii PCD may hold nan for invalid points; cloudFromColumns then names the point.
        cols[k].values[i] = tok[t] == "nan" ? std::nan("") : parseDouble(tok[t], path, line_no + i + 1, t);
        t += fields[k].count;
      }
    }
  } else if (data == "binary_compressed") {
    throw FileError(path, "PCD DATA binary_compressed is not supported; convert it with "
                          "pcl_convert_pcd_ascii_binary IN OUT 1");
  } else {
    throw FileError(path, "PCD DATA '" + data + "' unknown (ascii, binary)");
  }
  return cols;
}

core::PointCloud readPcd(const std::filesystem::path& path) {
  return cloudFromColumns(readPcdColumns(path), path);
}

void writePcd(const std::filesystem::path& path, const core::PointCloud& cloud,
              const core::LabelSpace* space, const CloudColumnsOptions& options) {
  CloudColumnsOptions opts = options;
  opts.colors = false;  // PCL packs colour into one float field "rgb", added below
  std::vector<Column> cols = columnsFromCloud(cloud, space, opts);
  if (options.colors && space && (!cloud.labels.empty() || cloud.hasLogProbs())) {
    const auto labels = cloud.labels.empty() ? cloud.argmaxLabels() : cloud.labels;
    Column rgb{"rgb", ScalarType::kUInt32, std::vector<double>(cloud.size())};
    for (std::size_t i = 0; i < cloud.size(); ++i) {
      const auto c = space->colorOf(labels[i]);
      rgb.values[i] = (static_cast<std::uint32_t>(c[0]) << 16) | (c[1] << 8) | c[2];
    }
    cols.push_back(std::move(rgb));
  }
  std::ostringstream h;
  h << "# .PCD v0.7 - semfuse point cloud\nVERSION 0.7\nFIELDS";
  for (const auto& c : cols) h << ' ' << c.name;
  h << "\nSIZE";
  for (const auto& c : cols) h << ' ' << scalarSize(c.type);
  h << "\nTYPE";
  for (const auto& c : cols) h << ' ' << (c.name == "rgb" ? 'F' : pcdTypeOf(c.type).first);
  h << "\nCOUNT";
  for (std::size_t k = 0; k < cols.size(); ++k) h << " 1";
  h << "\nWIDTH " << cloud.size() << "\nHEIGHT 1\nVIEWPOINT 0 0 0 1 0 0 0\nPOINTS " << cloud.size()
    << "\nDATA binary\n";
  std::size_t stride = 0;
  for (const auto& c : cols) stride += scalarSize(c.type);
  std::vector<char> body(stride * cloud.size());
  char* p = body.data();
  for (std::size_t i = 0; i < cloud.size(); ++i) {
    for (const auto& c : cols) {
      writeScalar(c.type, c.values[i], p);  // rgb: the uint32 bits, read by PCL as float
      p += scalarSize(c.type);
    }
  }
  const std::string head = h.str();
  atomicWrite(path, [&](std::ostream& out) {
    out.write(head.data(), static_cast<std::streamsize>(head.size()));
    out.write(body.data(), static_cast<std::streamsize>(body.size()));
  });
}

}  // namespace semfuse::io
