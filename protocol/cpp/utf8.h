// UTF-8 as the protocol takes it (PROTOCOL.md section 3): well-formed sequences only (Unicode
// Table 3-7), which is what the WHATWG TextDecoder with fatal: true accepts, so the C++ and the
// JavaScript codec refuse the same strings.
#pragma once

#include <cstddef>
#include <string_view>

namespace handcast::protocol {

bool IsValidUtf8(std::string_view text);

// The longest prefix of `text` of at most `max_bytes` bytes that does not end inside a
// multi-byte sequence. For a valid input the result is valid.
std::string_view TruncateUtf8(std::string_view text, std::size_t max_bytes);

}  // namespace handcast::protocol
