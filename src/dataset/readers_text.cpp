// Text helpers of the dataset readers, and the 4x4 / 3x3 matrix readers.
#include <algorithm>
#include <charconv>
#include <cctype>
#include <fstream>
#include <limits>
#include <locale>
#include <sstream>
#include <system_error>

#include "readers.h"

namespace btrf {
namespace dataset_detail {

Error lineError(const std::string& path, int line, const std::string& what) {
  return Error(path + " line " + std::to_string(line) + ": " + what);
}

std::vector<std::string> readLines(const std::string& path) {
  if (!isRegularFile(path)) throw Error("missing file: " + path);
  std::ifstream in(path, std::ios::binary);
  if (!in) throw Error("cannot open file: " + path);
  std::vector<std::string> lines;
  std::string line;
  while (std::getline(in, line)) {
    if (!line.empty() && line.back() == '\r') line.pop_back();
    lines.push_back(line);
  }
  if (in.bad()) throw Error("cannot read file: " + path);
  return lines;
}

std::vector<std::string> splitTokens(const std::string& line) {
  static const char* const kSpace = " \t\r\n\v\f";
  std::vector<std::string> tokens;
  size_t begin = line.find_first_not_of(kSpace);
  while (begin != std::string::npos) {
    const size_t end = line.find_first_of(kSpace, begin);
    tokens.push_back(line.substr(begin, end == std::string::npos ? std::string::npos : end - begin));
    begin = end == std::string::npos ? end : line.find_first_not_of(kSpace, end);
  }
  return tokens;
}

std::string stripComment(const std::string& line) {
  static const char* const kSpace = " \t\r\n\v\f";
  const std::string text = line.substr(0, line.find('#'));
  const size_t begin = text.find_first_not_of(kSpace);
  if (begin == std::string::npos) return "";
  return text.substr(begin, text.find_last_not_of(kSpace) - begin + 1);
}

double parseNumber(const std::string& token, const std::string& path, int line) {
  const char* first = token.data();
  const char* last = token.data() + token.size();
  if (first != last && *first == '+') ++first;  // from_chars does not take a leading '+'
  double value = 0.0;
#if defined(__cpp_lib_to_chars)
  const std::from_chars_result result = std::from_chars(first, last, value);
  const bool ok = first != last && result.ec == std::errc() && result.ptr == last;
#else
  // libstdc++ 10 (GCC 10, Debian 11) has no std::from_chars for double: a stream in the "C" locale instead (the
  // same numbers, independent of the user's locale; out of range fails as from_chars does).
  std::istringstream in(std::string(first, last));
  in.imbue(std::locale::classic());
  in >> value;
  bool ok = first != last && !in.fail() && in.peek() == std::char_traits<char>::eof();
  if (!ok) {  // from_chars also reads inf, infinity and nan (any case, signed): the invalid poses of some datasets
    std::string word(first, last);
    const bool negative = !word.empty() && word[0] == '-';
    if (negative) word.erase(0, 1);
    for (char& c : word) c = static_cast<char>(std::tolower(static_cast<unsigned char>(c)));
    if (word == "inf" || word == "infinity" || word == "nan") {
      value = word == "nan" ? std::numeric_limits<double>::quiet_NaN() : std::numeric_limits<double>::infinity();
      if (negative) value = -value;
      ok = true;
    }
  }
#endif
  if (!ok) throw lineError(path, line, "not a number: '" + token + "'");
  return value;
}

bool isRegularFile(const fs::path& path) {
  std::error_code ec;
  return fs::is_regular_file(path, ec);
}

bool isDirectory(const fs::path& path) {
  std::error_code ec;
  return fs::is_directory(path, ec);
}

std::vector<fs::directory_entry> listFolder(const fs::path& folder) {
  std::error_code ec;
  fs::directory_iterator it(folder, ec);
  std::vector<fs::directory_entry> entries;
  for (; !ec && it != fs::directory_iterator(); it.increment(ec)) entries.push_back(*it);
  if (ec) throw Error("cannot list folder " + folder.string() + ": " + ec.message());
  std::sort(entries.begin(), entries.end(),
            [](const fs::directory_entry& a, const fs::directory_entry& b) { return a.path() < b.path(); });
  return entries;
}

namespace {

// An N x N row-major matrix, one row per non-blank line.
template <int N>
Eigen::Matrix<double, N, N> readSquareMatrix(const std::string& path) {
  const std::vector<std::string> lines = readLines(path);
  const std::string size = std::to_string(N) + "x" + std::to_string(N);
  Eigen::Matrix<double, N, N> m;
  int row = 0;
  for (size_t i = 0; i < lines.size(); ++i) {
    const int line = static_cast<int>(i) + 1;
    const std::vector<std::string> tokens = splitTokens(lines[i]);
    if (tokens.empty()) continue;
    if (row == N) {
      throw lineError(path, line, "more than " + std::to_string(N) + " rows for a " + size + " matrix");
    }
    if (tokens.size() != static_cast<size_t>(N)) {
      throw lineError(path, line,
                      "expected " + std::to_string(N) + " values for a row of a " + size + " matrix, found " +
                          std::to_string(tokens.size()));
    }
    for (int c = 0; c < N; ++c) m(row, c) = parseNumber(tokens[c], path, line);
    ++row;
  }
  if (row != N) {
    throw lineError(path, static_cast<int>(lines.size()) + 1,
                    "end of file after " + std::to_string(row) + " rows of a " + size + " matrix");
  }
  return m;
}

}  // namespace
}  // namespace dataset_detail

Eigen::Matrix4d readMatrix4(const std::string& path) {
  return dataset_detail::readSquareMatrix<4>(path);
}

Eigen::Matrix3d readMatrix3(const std::string& path) {
  return dataset_detail::readSquareMatrix<3>(path);
}

}  // namespace btrf
