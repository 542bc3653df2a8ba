// Checks on names that reach logs, file names, URLs and /metrics labels.
#pragma once

#include <string>
#include <string_view>

namespace handcast {

// "has a control character (0x0a)" for the first C0 control character or DEL in `text`; "" when
// there is none.
std::string ControlCharacterFault(std::string_view text);

}  // namespace handcast
