// Did-you-mean for misspelt command and argument names, shared by the daemon's request parser
// and scooterctl's command line.
#pragma once

#include <span>
#include <string_view>

namespace scooter::app {

// The closest of `candidates` to `word`, compared case-insensitively: the one candidate that
// starts with it, or else the nearest within two edits (insert, delete, substitute, swap two
// neighbours) and fewer edits than the word has letters. Empty when none is close.
std::string_view suggest(std::string_view word, std::span<const std::string_view> candidates);

}  // namespace scooter::app
