#pragma once
/// Reports of IoU results: Markdown and CSV tables, metrics.json, a bar chart. Every table
/// and chart names the kind of IoU it shows (point-wise, point-vs-map, voxel-wise,
/// pixel-wise).

#include <filesystem>
#include <string>
#include <vector>

#include "semfuse/core/label_space.hpp"
#include "semfuse/eval/confusion_matrix.hpp"

namespace semfuse::eval {

/// One named result: e.g. {"fused, all points", "point-vs-map", cm}.
struct IouResult {
  std::string name;
  std::string kind;  ///< "point-wise", "point-vs-map", "voxel-wise", "pixel-wise"
  ConfusionMatrix cm;
};

/// One row per class and one column per result; classes absent from a result's ground
/// truth are marked "absent", left out of its mean and listed below the table.
std::string iouTableMarkdown(const std::vector<IouResult>& results, const core::LabelSpace& space);
/// A CSV field (RFC 4180): as it is, or in double quotes (inner quotes doubled) when it holds
/// a comma, a quote or a line break.
std::string csvField(const std::string& text);
/// The same as CSV: class, then one IoU column (percent; empty when absent) per result,
/// then a "mean" row.
std::string iouTableCsv(const std::vector<IouResult>& results, const core::LabelSpace& space);
/// metrics.json content: per result its kind, mIoU, accuracy, samples, per-class IoU and
/// ground-truth counts, the absent classes, and the confusion matrix (rows ground truth,
/// columns prediction).
std::string iouJson(const std::vector<IouResult>& results, const core::LabelSpace& space);
/// A grouped bar chart of per-class IoU, one colour per result, as a PNG (atomically).
void writeIouBarChart(const std::filesystem::path& path, const std::vector<IouResult>& results, const core::LabelSpace& space,
                      const std::string& title = "");

/// A report's Markdown as one self-contained HTML page (inline CSS, no scripts): the subset
/// semfuse's reports use: # to ### headings, pipe tables, "- " lists, paragraphs, and inline
/// **bold**, `code`, ![alt](picture) and [text](link). Text is HTML-escaped.
std::string markdownToHtml(const std::string& markdown, const std::string& title);

}  // namespace semfuse::eval
