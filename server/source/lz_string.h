// LZString.decompressFromBase64, the decoder of the npm package lz-string (1.x), which LeapJS
// Playback uses for its .json.lz recordings.
//
// The format: a base64 text (alphabet A-Z a-z 0-9 + /, '=' as padding) whose 6-bit groups, most
// significant bit first, carry an LZW-style token stream over UTF-16 code units: a token is
// `num_bits` wide (3 at the start, one wider each time the dictionary doubles); 0 and 1 introduce
// a literal of 8 or 16 bits, 2 ends the stream, and any other value names a dictionary entry
// (or the entry about to be made, w + w[0]). The output is UTF-16, returned here as UTF-8.
//
// Safe for untrusted input: the output size is bounded (`max_output_units`), every dictionary
// index is checked, and invalid input (a character outside the alphabet, a token naming no
// entry, a stream that ends without its end token, unpaired surrogates) returns an error rather
// than the empty string or null that the JavaScript library gives. Whitespace (space, tab, CR,
// LF) between characters is skipped, so a file with a trailing newline decodes.
#pragma once

#include <cstddef>
#include <string>
#include <string_view>

#include "core/status.h"

namespace handcast {

inline constexpr std::size_t kLzStringDefaultMaxOutputUnits = std::size_t{256} << 20;

// Returns the decompressed text as UTF-8. `max_output_units` bounds the UTF-16 code units
// produced (a larger output is refused, not truncated).
StatusOr<std::string> LzStringDecompressFromBase64(
    std::string_view base64, std::size_t max_output_units = kLzStringDefaultMaxOutputUnits);

}  // namespace handcast
