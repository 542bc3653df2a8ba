#include "core/text.h"

#include <cstdio>

namespace handcast {

std::string ControlCharacterFault(std::string_view text) {
  for (const char ch : text) {
    const auto byte = static_cast<unsigned char>(ch);
    if (byte < 0x20 || byte == 0x7f) {
      char code[8];
      std::snprintf(code, sizeof code, "0x%02x", byte);
      return std::string("has a control character (") + code + ")";
    }
  }
  return "";
}

}  // namespace handcast
