#include "semfuse/eval/report.hpp"

#include <algorithm>
#include <iomanip>
#include <nlohmann/json.hpp>
#include <opencv2/imgproc.hpp>
#include <sstream>

#include "semfuse/io/image_io.hpp"

namespace semfuse::eval {
namespace {

std::string percent(const std::optional<double>& v) {
  if (!v) return "";
  std::ostringstream ss;
  ss << std::fixed << std::setprecision(1) << 100.0 * *v;
  return ss.str();
}

}  // namespace

std::string iouTableMarkdown(const std::vector<IouResult>& results, const core::LabelSpace& space) {
  std::ostringstream ss;
  ss << "| class |";
  for (const auto& r : results) ss << " " << r.name << " (" << r.kind << " IoU, %) |";
  ss << "\n|---|";
  for (std::size_t k = 0; k < results.size(); ++k) ss << "---|";
  ss << "\n";
  for (std::size_t c = 0; c < space.size(); ++c) {
    ss << "| " << space.nameOf(static_cast<core::ClassId>(c)) << " |";
    for (const auto& r : results) {
      const auto v = r.cm.iou(c);
      ss << " " << (v ? percent(v) : "absent") << " |";
    }
    ss << "\n";
  }
  ss << "| **mean** |";
  for (const auto& r : results) ss << " **" << percent(r.cm.meanIou()) << "** |";
  ss << "\n";
  for (const auto& r : results) {
    const auto absent = r.cm.absentClasses();
    if (absent.empty()) continue;
    ss << "\n" << r.name << ": absent from the ground truth, left out of the mean:";
    for (std::size_t c : absent) ss << " " << space.nameOf(static_cast<core::ClassId>(c));
  }
  if (!results.empty()) ss << "\n";
  return ss.str();
}

std::string csvField(const std::string& text) {
  if (text.find_first_of(",\"\r\n") == std::string::npos) return text;
  std::string out = "\"";
  for (const char ch : text) out += ch == '"' ? std::string("\"\"") : std::string(1, ch);
  return out + "\"";
}

std::string iouTableCsv(const std::vector<IouResult>& results, const core::LabelSpace& space) {
  std::ostringstream ss;
  ss << "class";
  for (const auto& r : results) ss << "," << csvField(r.name + " (" + r.kind + " IoU %)");
  ss << "\n";
  for (std::size_t c = 0; c < space.size(); ++c) {
    ss << space.nameOf(static_cast<core::ClassId>(c));
    for (const auto& r : results) ss << "," << percent(r.cm.iou(c));
    ss << "\n";
  }
  ss << "mean";
  for (const auto& r : results) ss << "," << percent(r.cm.meanIou());
  ss << "\n";
  return ss.str();
}

std::string iouJson(const std::vector<IouResult>& results, const core::LabelSpace& space) {
  nlohmann::json j = nlohmann::json::array();
  for (const auto& r : results) {
    nlohmann::json per_class = nlohmann::json::object(), counts = nlohmann::json::object(), absent = nlohmann::json::array();
    for (std::size_t c = 0; c < space.size(); ++c) {
      const std::string name = space.nameOf(static_cast<core::ClassId>(c));
      counts[name] = r.cm.groundTruthCount(c);
      if (const auto v = r.cm.iou(c)) {
        per_class[name] = *v;
      } else {
        absent.push_back(name);
      }
    }
    // Rows: ground truth, columns: prediction, in the label space's order (what a class is
    // taken for, which the IoU alone does not say).
    nlohmann::json confusion = nlohmann::json::array();
    const std::size_t n = std::min(space.size(), r.cm.numClasses());
    for (std::size_t g = 0; g < n; ++g) {
      nlohmann::json row = nlohmann::json::array();
      for (std::size_t p = 0; p < n; ++p) row.push_back(r.cm.at(g, p));
      confusion.push_back(row);
    }
    j.push_back({{"name", r.name}, {"iou_kind", r.kind}, {"miou", r.cm.meanIou()}, {"accuracy", r.cm.accuracy()},
                 {"samples", r.cm.total()}, {"iou", per_class}, {"ground_truth_counts", counts}, {"absent_classes", absent},
                 {"confusion", confusion}});
  }
  return j.dump(2) + "\n";
}

void writeIouBarChart(const std::filesystem::path& path, const std::vector<IouResult>& results, const core::LabelSpace& space,
                      const std::string& title) {
  const int C = static_cast<int>(space.size()), R = std::max<int>(1, static_cast<int>(results.size()));
  const int bar = 10, group = R * bar + 12, left = 60, top = 40 + 18 * R, plot_h = 300, bottom = 110;
  const int width = left + C * group + 20, height = top + plot_h + bottom;
  cv::Mat img(height, width, CV_8UC3, cv::Scalar(255, 255, 255));
  const cv::Scalar palette[] = {{180, 119, 31}, {14, 127, 255}, {44, 160, 44}, {40, 39, 214}, {189, 103, 148}, {75, 86, 140}};
  const auto font = cv::FONT_HERSHEY_SIMPLEX;
  cv::putText(img, title.empty() ? "per-class IoU" : title, {left, 22}, font, 0.55, {0, 0, 0}, 1, cv::LINE_AA);
  for (int k = 0; k <= 10; ++k) {  // the axis: 0 .. 100 %
    const int y = top + plot_h - k * plot_h / 10;
    cv::line(img, {left, y}, {width - 20, y}, k == 0 ? cv::Scalar(0, 0, 0) : cv::Scalar(225, 225, 225), 1);
    cv::putText(img, std::to_string(10 * k), {left - 32, y + 4}, font, 0.38, {0, 0, 0}, 1, cv::LINE_AA);
  }
  for (int r = 0; r < static_cast<int>(results.size()); ++r) {  // the legend
    const cv::Scalar colour = palette[r % 6];
    const int y = 34 + 18 * r;
    cv::rectangle(img, {left, y}, {left + 12, y + 10}, colour, cv::FILLED);
    std::ostringstream label;
    label << results[r].name << " (" << results[r].kind << "), mIoU " << percent(results[r].cm.meanIou()) << " %";
    cv::putText(img, label.str(), {left + 18, y + 10}, font, 0.42, {0, 0, 0}, 1, cv::LINE_AA);
    for (int c = 0; c < C; ++c) {
      const auto v = results[r].cm.iou(static_cast<std::size_t>(c));
      if (!v) continue;  // absent: no bar
      const int x = left + 6 + c * group + r * bar, h = static_cast<int>(std::lround(*v * plot_h));
      cv::rectangle(img, {x, top + plot_h - h}, {x + bar - 2, top + plot_h}, colour, cv::FILLED);
    }
  }
  for (int c = 0; c < C; ++c) {  // class names, written vertically
    const std::string name = space.nameOf(static_cast<core::ClassId>(c));
    cv::Mat text(16, 110, CV_8UC3, cv::Scalar(255, 255, 255));
    cv::putText(text, name, {2, 12}, font, 0.4, {0, 0, 0}, 1, cv::LINE_AA);
    cv::Mat rotated;
    cv::rotate(text, rotated, cv::ROTATE_90_COUNTERCLOCKWISE);
    const int x = left + c * group + group / 2 - 8, h = std::min(rotated.rows, bottom - 4);
    rotated(cv::Rect(0, rotated.rows - h, rotated.cols, h)).copyTo(img(cv::Rect(x, top + plot_h + 2, rotated.cols, h)));
  }
  io::writeImage(path, img);
}

namespace {

std::string escapeHtml(const std::string& s) {
  std::string o;
  for (const char c : s) {
    switch (c) {
      case '&': o += "&amp;"; break;
      case '<': o += "&lt;"; break;
      case '>': o += "&gt;"; break;
      case '"': o += "&quot;"; break;
      default: o += c;
    }
  }
  return o;
}

/// Inline Markdown of one (escaped) line: pictures, links, bold, code.
std::string inlineHtml(const std::string& line) {
  const std::string s = escapeHtml(line);
  std::string o;
  bool bold = false, code = false;
  for (std::size_t i = 0; i < s.size(); ++i) {
    const bool picture = s.compare(i, 2, "![") == 0;
    if (!code && (picture || s[i] == '[')) {
      const std::size_t text0 = i + (picture ? 2 : 1);
      const std::size_t close = s.find("](", text0);
      const std::size_t end = close == std::string::npos ? close : s.find(')', close + 2);
      if (end != std::string::npos) {
        const std::string text = s.substr(text0, close - text0), target = s.substr(close + 2, end - close - 2);
        o += picture ? "<a href=\"" + target + "\"><img src=\"" + target + "\" alt=\"" + text + "\"></a>"
                     : "<a href=\"" + target + "\">" + text + "</a>";
        i = end;
        continue;
      }
    }
    if (s[i] == '`') {
      o += code ? "</code>" : "<code>";
      code = !code;
    } else if (!code && s.compare(i, 2, "**") == 0) {
      o += bold ? "</b>" : "<b>";
      bold = !bold;
      ++i;
    } else {
      o += s[i];
    }
  }
  if (code) o += "</code>";
  if (bold) o += "</b>";
  return o;
}

std::vector<std::string> tableCells(const std::string& row) {
  std::vector<std::string> cells;
  std::size_t a = row.find('|');
  while (a != std::string::npos) {
    const std::size_t b = row.find('|', a + 1);
    if (b == std::string::npos) break;
    std::string cell = row.substr(a + 1, b - a - 1);
    const auto first = cell.find_first_not_of(' '), last = cell.find_last_not_of(' ');
    cells.push_back(first == std::string::npos ? "" : cell.substr(first, last - first + 1));
    a = b;
  }
  return cells;
}

}  // namespace

std::string markdownToHtml(const std::string& markdown, const std::string& title) {
  std::ostringstream o;
  o << "<!DOCTYPE html>\n<html lang=\"en\"><head><meta charset=\"utf-8\"><title>" << escapeHtml(title) << "</title>\n<style>\n"
    << "body{font-family:system-ui,sans-serif;max-width:1200px;margin:2em auto;padding:0 1em;color:#222;line-height:1.45}\n"
    << "table{border-collapse:collapse;margin:1em 0;font-size:0.9em}td,th{border:1px solid #ccc;padding:3px 8px;text-align:right}"
    << "td:first-child,th:first-child{text-align:left}th{background:#f0f0f0}\n"
    << "img{max-width:49%;margin:2px 0;border:1px solid #ddd;vertical-align:top}code{background:#f4f4f4;padding:0 3px}h2{border-bottom:1px solid #ddd}\n"
    << "</style></head><body>\n";
  std::istringstream in(markdown);
  std::string line;
  enum class Block { kNone, kParagraph, kList, kTable } block = Block::kNone;
  std::size_t table_row = 0;
  const auto close = [&] {
    if (block == Block::kParagraph) o << "</p>\n";
    if (block == Block::kList) o << "</ul>\n";
    if (block == Block::kTable) o << "</table>\n";
    block = Block::kNone;
  };
  while (std::getline(in, line)) {
    if (line.empty()) {
      close();
      continue;
    }
    if (line[0] == '#') {
      close();
      const std::size_t level = std::min<std::size_t>(line.find_first_not_of('#'), 3);
      o << "<h" << level << ">" << inlineHtml(line.substr(line.find_first_not_of("# "))) << "</h" << level << ">\n";
    } else if (line[0] == '|') {
      if (block != Block::kTable) {
        close();
        o << "<table>\n";
        block = Block::kTable;
        table_row = 0;
      }
      if (table_row++ == 1 && line.find_first_not_of("|-: ") == std::string::npos) continue;  // the separator
      o << "<tr>";
      for (const auto& cell : tableCells(line)) o << (table_row == 1 ? "<th>" : "<td>") << inlineHtml(cell) << (table_row == 1 ? "</th>" : "</td>");
      o << "</tr>\n";
    } else if (line.rfind("- ", 0) == 0) {
      if (block != Block::kList) {
        close();
        o << "<ul>\n";
        block = Block::kList;
      }
      o << "<li>" << inlineHtml(line.substr(2)) << "</li>\n";
    } else {
      if (block != Block::kParagraph) {
        close();
        o << "<p>";
        block = Block::kParagraph;
      } else {
        o << "\n";
      }
      o << inlineHtml(line);
    }
  }
  close();
  o << "</body></html>\n";
  return o.str();
}

}  // namespace semfuse::eval
