// Split files: which frames of a dataset to use (semantics in dataset.h).
#include <cmath>
#include <regex>

#include "readers.h"

namespace btrf {
namespace dataset_detail {
namespace {

constexpr double kTimestampTolerance = 1e-4;  // seconds; TUM frames are >= 1/30 s apart

// Sequence number and frame index parsed from a record name ("seq-01/frame-000012", "frame-000012").
struct NameKey {
  long sequence = -1;  // -1: no sequence
  long index = -1;     // -1: no frame index (TUM)
};

struct SplitEntry {
  std::string text;
  int line = 0;
  long sequence = -1;  // -1: any sequence
  long index = -1;     // -1: every frame of the sequence
  bool is_timestamp = false;
  double timestamp = 0.0;
};

NameKey keyOf(const std::string& name) {
  static const std::regex kName(R"((?:seq-(\d{1,6})/)?frame-(\d{1,9}))");
  std::smatch match;
  NameKey key;
  if (!std::regex_match(name, match, kName)) return key;
  if (match[1].matched) key.sequence = std::stol(match[1].str());
  key.index = std::stol(match[2].str());
  return key;
}

// Parses one entry that is not the exact name of a frame.
SplitEntry parseEntry(const std::string& text, int line, const std::string& path, DatasetFormat format) {
  static const std::regex kSequence(R"((?:sequence|seq-)(\d{1,6}))");
  static const std::regex kSequenceFrame(R"(seq-(\d{1,6})/frame-(\d{1,9}))");
  static const std::regex kFrame(R"((?:frame-)?(\d{1,9}))");
  SplitEntry entry{text, line};
  std::smatch match;
  if (format == DatasetFormat::Tum) {
    entry.is_timestamp = true;
    entry.timestamp = parseNumber(text, path, line);
  } else if (std::regex_match(text, match, kSequence)) {
    entry.sequence = std::stol(match[1].str());
  } else if (std::regex_match(text, match, kSequenceFrame)) {
    entry.sequence = std::stol(match[1].str());
    entry.index = std::stol(match[2].str());
  } else if (std::regex_match(text, match, kFrame)) {
    entry.index = std::stol(match[1].str());
  } else {
    throw lineError(path, line,
                    "unrecognised split entry '" + text +
                        "' (expected sequenceN, seq-NN, frame-NNNNNN, NNNNNN or seq-NN/frame-NNNNNN)");
  }
  return entry;
}

// A frame entry without a sequence ("frame-000012", "12") selects that frame in every sequence.
bool matches(const SplitEntry& entry, const FrameRecord& record, const NameKey& key) {
  if (entry.is_timestamp) return std::abs(record.timestamp - entry.timestamp) <= kTimestampTolerance;
  if (entry.index < 0) return key.sequence >= 0 && key.sequence == entry.sequence;
  if (key.index != entry.index) return false;
  return entry.sequence < 0 || entry.sequence == key.sequence;
}

// The split file as given, else relative to the dataset folder.
std::string resolveSplitPath(const std::string& split_file, const std::string& root) {
  const fs::path given(split_file);
  if (isRegularFile(given) || given.is_absolute()) return split_file;
  const fs::path in_root = fs::path(root) / given;
  return isRegularFile(in_root) ? in_root.string() : split_file;
}

// Marks the frames that one entry selects; false when it selects none.
bool selectFrames(const std::string& text, int line, const std::string& path, const Dataset& dataset,
                  const std::vector<NameKey>& keys, std::vector<bool>& selected) {
  bool any = false;
  for (size_t f = 0; f < dataset.frames.size(); ++f) {
    if (dataset.frames[f].name != text) continue;
    selected[f] = true;
    any = true;
  }
  if (any) return true;
  const SplitEntry entry = parseEntry(text, line, path, dataset.format);
  for (size_t f = 0; f < dataset.frames.size(); ++f) {
    if (!matches(entry, dataset.frames[f], keys[f])) continue;
    selected[f] = true;
    any = true;
  }
  return any;
}

}  // namespace

void applySplit(Dataset& dataset, const std::string& split_file) {
  const std::string path = resolveSplitPath(split_file, dataset.root);
  if (!isRegularFile(path)) {
    throw Error("missing split file: " + split_file + " (also looked in " + dataset.root + ")");
  }
  const std::vector<std::string> lines = readLines(path);
  std::vector<NameKey> keys;
  for (const FrameRecord& record : dataset.frames) keys.push_back(keyOf(record.name));
  std::vector<bool> selected(dataset.frames.size(), false);
  int entries = 0;
  for (size_t i = 0; i < lines.size(); ++i) {
    const int line = static_cast<int>(i) + 1;
    const std::vector<std::string> tokens = splitTokens(stripComment(lines[i]));
    if (tokens.empty()) continue;
    if (tokens.size() != 1) {
      throw lineError(path, line, "expected one entry, found " + std::to_string(tokens.size()));
    }
    ++entries;
    if (!selectFrames(tokens[0], line, path, dataset, keys, selected)) {
      throw lineError(path, line, "split entry '" + tokens[0] + "' matches no frame of " + dataset.root);
    }
  }
  if (entries == 0) throw Error("split file " + path + " lists no frames");
  std::vector<FrameRecord> kept;
  for (size_t f = 0; f < dataset.frames.size(); ++f) {
    if (selected[f]) kept.push_back(std::move(dataset.frames[f]));
  }
  dataset.frames = std::move(kept);
}

}  // namespace dataset_detail
}  // namespace btrf
