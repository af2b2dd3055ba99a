// Did-you-mean suggestions for the control protocol and scooterctl (see control_suggest.hpp).
#include "app/control_suggest.hpp"

#include <algorithm>
#include <array>
#include <cctype>
#include <string>

namespace scooter::app {
namespace {

int edit_distance(std::string_view a, std::string_view b) {
  // Optimal string alignment distance: insertions, deletions, substitutions, transpositions.
  const size_t n = a.size();
  const size_t m = b.size();
  if (n > 64 || m > 64) return 99;
  std::array<std::array<int, 65>, 65> d{};
  for (size_t i = 0; i <= n; ++i) d[i][0] = static_cast<int>(i);
  for (size_t j = 0; j <= m; ++j) d[0][j] = static_cast<int>(j);
  for (size_t i = 1; i <= n; ++i) {
    for (size_t j = 1; j <= m; ++j) {
      const int cost = a[i - 1] == b[j - 1] ? 0 : 1;
      d[i][j] = std::min({d[i - 1][j] + 1, d[i][j - 1] + 1, d[i - 1][j - 1] + cost});
      if (i > 1 && j > 1 && a[i - 1] == b[j - 2] && a[i - 2] == b[j - 1]) {
        d[i][j] = std::min(d[i][j], d[i - 2][j - 2] + 1);
      }
    }
  }
  return d[n][m];
}

std::string lower(std::string_view text) {
  std::string out(text);
  for (char& c : out) c = static_cast<char>(std::tolower(static_cast<unsigned char>(c)));
  return out;
}

}  // namespace

std::string_view suggest(std::string_view word, std::span<const std::string_view> candidates) {
  const std::string w = lower(word);
  if (w.empty()) return {};
  std::string_view prefix_match;
  int prefix_matches = 0;
  for (const std::string_view c : candidates) {
    if (c.starts_with(w)) {
      prefix_match = c;
      ++prefix_matches;
    }
  }
  if (prefix_matches == 1) return prefix_match;
  std::string_view best;
  int best_distance = 3;  // at most two edits
  for (const std::string_view c : candidates) {
    const int d = edit_distance(w, c);
    if (d < best_distance && d < static_cast<int>(w.size())) {
      best = c;
      best_distance = d;
    }
  }
  return best;
}

}  // namespace scooter::app
