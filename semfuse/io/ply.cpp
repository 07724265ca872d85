#include "semfuse/io/ply.hpp"

#include <algorithm>
#include <cstdio>
#include <sstream>
#include <stdexcept>

#include "semfuse/core/error.hpp"
#include "semfuse/io/file_util.hpp"

namespace semfuse::io {

using core::FileError;

namespace {

std::optional<ScalarType> plyType(const std::string& name) {
  static const std::pair<const char*, ScalarType> kTypes[] = {
      {"char", ScalarType::kInt8},     {"int8", ScalarType::kInt8},
      {"uchar", ScalarType::kUInt8},   {"uint8", ScalarType::kUInt8},
      {"short", ScalarType::kInt16},   {"int16", ScalarType::kInt16},
      {"ushort", ScalarType::kUInt16}, {"uint16", ScalarType::kUInt16},
      {"int", ScalarType::kInt32},     {"int32", ScalarType::kInt32},
      {"uint", ScalarType::kUInt32},   {"uint32", ScalarType::kUInt32},
      {"float", ScalarType::kFloat32}, {"float32", ScalarType::kFloat32},
      {"double", ScalarType::kFloat64}, {"float64", ScalarType::kFloat64}};
  for (const auto& [n, t] : kTypes) {
    if (name == n) return t;
  }
  return std::nullopt;
}

const char* plyTypeName(ScalarType t) {
  switch (t) {
    case ScalarType::kInt8: return "char";
    case ScalarType::kUInt8: return "uchar";
    case ScalarType::kInt16: return "short";
    case ScalarType::kUInt16: return "ushort";
    case ScalarType::kInt32: return "int";
    case ScalarType::kUInt32: return "uint";
    case ScalarType::kFloat32: return "float";
    case ScalarType::kFloat64: return "double";
  }
  return "?";
}

struct PlyHeader {
  bool binary = true;
  std::size_t num_vertices = 0;
  std::vector<Column> columns;  // vertex properties, values empty
  std::size_t data_offset = 0;
  std::size_t header_lines = 0;
  std::optional<double> stamp_s;  // "comment stamp_s T", as writePly writes it
};

PlyHeader parseHeader(const std::vector<char>& bytes, const std::filesystem::path& path) {
  PlyHeader h;
  std::size_t pos = 0, line_no = 0;
  bool in_vertex = false, seen_vertex = false, seen_format = false;
  auto next_line = [&]() -> std::optional<std::string> {
    if (pos >= bytes.size()) return std::nullopt;
    std::size_t end = pos;
    while (end < bytes.size() && bytes[end] != '\n') ++end;
    std::string line(bytes.data() + pos, end - pos);
    if (!line.empty() && line.back() == '\r') line.pop_back();
    pos = end + 1;
    ++line_no;
    return line;
  };
  auto bad = [&](const std::string& why) {
    throw FileError(path, "PLY header line " + std::to_string(line_no) + ": " + why);
  };
  if (next_line() != std::string("ply")) bad("file does not start with 'ply'");
  while (true) {
    const auto line = next_line();
    if (!line) bad("no end_header before the end of the file");
    const auto tok = splitWhitespace(*line);
    if (tok.size() == 3 && tok[0] == "comment" && tok[1] == "stamp_s") h.stamp_s = parseDouble(tok[2], path, line_no, 2);
    if (tok.empty() || tok[0] == "comment" || tok[0] == "obj_info") continue;
    if (tok[0] == "end_header") break;
    if (tok[0] == "format") {
      if (tok.size() < 2) bad("format without a value");
      if (tok[1] == "ascii") {
        h.binary = false;
      } else if (tok[1] != "binary_little_endian") {
        bad("format '" + tok[1] + "' not supported (ascii, binary_little_endian)");
      }
      seen_format = true;
    } else if (tok[0] == "element") {
      if (tok.size() != 3) bad("element needs a name and a count");
      in_vertex = tok[1] == "vertex";
      if (in_vertex && seen_vertex) bad("a second vertex element");
      if (!in_vertex && !seen_vertex) {
        bad("element '" + tok[1] + "' before the vertices is not supported");
      }
      if (in_vertex) {
        seen_vertex = true;
        h.num_vertices = parseCount(tok[2], path, line_no, 2);
      }
    } else if (tok[0] == "property") {
      if (!in_vertex) continue;  // properties of later elements: ignored
      if (tok.size() != 3) bad("vertex list properties are not supported");
      const auto type = plyType(tok[1]);
      if (!type) bad("unknown property type '" + tok[1] + "'");
      h.columns.push_back({tok[2], *type, {}});
    } else {
      bad("unexpected keyword '" + tok[0] + "'");
    }
  }
  if (!seen_format) bad("no format line");
  if (!seen_vertex) bad("no vertex element");
  h.data_offset = pos;
  h.header_lines = line_no;
  return h;
}

PlyHeader readPlyFile(const std::filesystem::path& path) {
  const std::vector<char> bytes = readBinaryFile(path);
  PlyHeader h = parseHeader(bytes, path);
  const std::size_t available = bytes.size() - std::min(h.data_offset, bytes.size());
  if (h.binary) {
    std::size_t stride = 0;
    for (const auto& c : h.columns) stride += scalarSize(c.type);
    if (stride > 0 && h.num_vertices > available / stride) {
      throw FileError(path, "truncated: " + std::to_string(h.num_vertices) + " vertices need " +
                                std::to_string(h.data_offset + stride * h.num_vertices) + " bytes, the file has " +
                                std::to_string(bytes.size()) + " (vertex " + std::to_string(available / stride) +
                                " is incomplete)");
    }
    for (auto& c : h.columns) c.values.resize(h.num_vertices);
    const char* p = bytes.data() + h.data_offset;
    for (std::size_t i = 0; i < h.num_vertices; ++i) {
      for (auto& c : h.columns) {
        c.values[i] = readScalar(c.type, p);
        p += scalarSize(c.type);
      }
    }
  } else {
    checkPointsFit(h.num_vertices, 2 * h.columns.size(), available, path);
    for (auto& c : h.columns) c.values.resize(h.num_vertices);
    std::istringstream in(std::string(bytes.begin() + h.data_offset, bytes.end()));
    std::string line;
    for (std::size_t i = 0; i < h.num_vertices; ++i) {
      if (!std::getline(in, line)) {
        throw FileError(path, "truncated: vertex " + std::to_string(i) + " of " +
                                  std::to_string(h.num_vertices) + " missing");
      }
      const auto tok = splitWhitespace(line);
      if (tok.size() < h.columns.size()) {
        throw FileError(path, "vertex " + std::to_string(i) + " has " +
                                  std::to_string(tok.size()) + " values for " +
                                  std::to_string(h.columns.size()) + " properties");
      }
      for (std::size_t k = 0; k < h.columns.size(); ++k) {
        h.columns[k].values[i] = parseDouble(tok[k], path, h.header_lines + i + 1, k);
      }
    }
  }
  return h;
}

}  // namespace

std::vector<Column> readPlyColumns(const std::filesystem::path& path) { return readPlyFile(path).columns; }

core::PointCloud readPly(const std::filesystem::path& path) {
  const PlyHeader h = readPlyFile(path);
  core::PointCloud cloud = cloudFromColumns(h.columns, path);
  cloud.stamp_s = h.stamp_s.value_or(0.0);
  return cloud;
}

void writePlyColumns(const std::filesystem::path& path, std::size_t n, const std::vector<Column>& cols,
                     const std::vector<std::string>& comments) {
  std::ostringstream header;
  header << "ply\nformat binary_little_endian 1.0\n";
  for (const auto& c : comments) header << "comment " << c << "\n";
  header << "element vertex " << n << "\n";
  std::size_t stride = 0;
  for (const auto& c : cols) {
    if (c.values.size() != n) {
      throw std::invalid_argument("writePlyColumns: column " + c.name + " has " + std::to_string(c.values.size()) + " values for " +
                                  std::to_string(n) + " vertices");
    }
    header << "property " << plyTypeName(c.type) << " " << c.name << "\n";
    stride += scalarSize(c.type);
  }
  header << "end_header\n";
  std::vector<char> body(stride * n);
  char* p = body.data();
  for (std::size_t i = 0; i < n; ++i) {
    for (const auto& c : cols) {
      writeScalar(c.type, c.values[i], p);
      p += scalarSize(c.type);
    }
  }
  const std::string head = header.str();
  atomicWrite(path, [&](std::ostream& out) {
    out.write(head.data(), static_cast<std::streamsize>(head.size()));
    out.write(body.data(), static_cast<std::streamsize>(body.size()));
  });
}

void writePly(const std::filesystem::path& path, const core::PointCloud& cloud,
              const core::LabelSpace* space, const CloudColumnsOptions& options) {
  char stamp[48];
  std::snprintf(stamp, sizeof stamp, "stamp_s %.9f", cloud.stamp_s);
  writePlyColumns(path, cloud.size(), columnsFromCloud(cloud, space, options), {"semfuse point cloud", stamp});
}

}  // namespace semfuse::io
