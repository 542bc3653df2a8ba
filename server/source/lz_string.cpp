#include "source/lz_string.h"

#include <cstdint>
#include <utility>
#include <vector>

namespace handcast {
namespace {

// 6-bit value of a base64 character, 64 for the padding '=', -1 otherwise.
int Base64Value(char c) {
  if (c >= 'A' && c <= 'Z') return c - 'A';
  if (c >= 'a' && c <= 'z') return c - 'a' + 26;
  if (c >= '0' && c <= '9') return c - '0' + 52;
  if (c == '+') return 62;
  if (c == '/') return 63;
  if (c == '=') return 64;
  return -1;
}

// Reads the token stream the way lz-string's _decompress does: six bits per character, most
// significant first, assembled least significant first into each token. Past the end it yields
// zero bits, as the JavaScript does; the caller notices the overrun at its next token.
class BitReader {
 public:
  explicit BitReader(std::vector<std::uint8_t> values) : values_(std::move(values)) {
    value_ = Next();
  }

  std::uint64_t Read(int bit_count) {
    std::uint64_t bits = 0;
    bits_read_ += static_cast<std::uint64_t>(bit_count);
    for (int i = 0; i < bit_count; ++i) {
      const bool bit = (value_ & mask_) != 0;
      mask_ >>= 1;
      if (mask_ == 0) {
        mask_ = kResetMask;
        value_ = Next();
      }
      if (bit) bits |= std::uint64_t{1} << i;
    }
    return bits;
  }

  // A token took bits beyond the input. lz-string reads zeros there and notices only at its next
  // token (`data.index > length`), so a cut stream can end in a wrong partial text; here any
  // token that reaches past the end is an error (the encoder always ends on a whole token).
  bool PastEnd() const { return bits_read_ > kBitsPerValue * values_.size(); }

 private:
  static constexpr unsigned kResetMask = 32;
  static constexpr std::uint64_t kBitsPerValue = 6;

  unsigned Next() {
    const unsigned v = index_ < values_.size() ? values_[index_] : 0u;
    ++index_;
    return v;
  }

  std::vector<std::uint8_t> values_;
  std::size_t index_ = 0;
  unsigned value_ = 0;
  unsigned mask_ = kResetMask;
  std::uint64_t bits_read_ = 0;
};

Status AppendUtf8(const std::u16string& units, std::string* out) {
  out->reserve(units.size());
  for (std::size_t i = 0; i < units.size(); ++i) {
    std::uint32_t cp = units[i];
    if (cp >= 0xD800 && cp <= 0xDBFF) {
      if (i + 1 >= units.size() || units[i + 1] < 0xDC00 || units[i + 1] > 0xDFFF)
        return ParseError("lz-string: unpaired UTF-16 surrogate at code unit " + std::to_string(i));
      cp = 0x10000 + ((cp - 0xD800) << 10) + (static_cast<std::uint32_t>(units[i + 1]) - 0xDC00);
      ++i;
    } else if (cp >= 0xDC00 && cp <= 0xDFFF) {
      return ParseError("lz-string: unpaired UTF-16 surrogate at code unit " + std::to_string(i));
    }
    if (cp < 0x80) {
      out->push_back(static_cast<char>(cp));
    } else if (cp < 0x800) {
      out->push_back(static_cast<char>(0xC0 | (cp >> 6)));
      out->push_back(static_cast<char>(0x80 | (cp & 0x3F)));
    } else if (cp < 0x10000) {
      out->push_back(static_cast<char>(0xE0 | (cp >> 12)));
      out->push_back(static_cast<char>(0x80 | ((cp >> 6) & 0x3F)));
      out->push_back(static_cast<char>(0x80 | (cp & 0x3F)));
    } else {
      out->push_back(static_cast<char>(0xF0 | (cp >> 18)));
      out->push_back(static_cast<char>(0x80 | ((cp >> 12) & 0x3F)));
      out->push_back(static_cast<char>(0x80 | ((cp >> 6) & 0x3F)));
      out->push_back(static_cast<char>(0x80 | (cp & 0x3F)));
    }
  }
  return Status::Ok();
}

}  // namespace

StatusOr<std::string> LzStringDecompressFromBase64(std::string_view base64,
                                                   std::size_t max_output_units) {
  std::vector<std::uint8_t> values;
  values.reserve(base64.size());
  bool padding = false;
  for (std::size_t i = 0; i < base64.size(); ++i) {
    const char c = base64[i];
    if (c == ' ' || c == '\t' || c == '\r' || c == '\n') continue;
    const int v = Base64Value(c);
    if (v < 0) {
      return ParseError("lz-string: byte " + std::to_string(static_cast<unsigned char>(c)) +
                        " at offset " + std::to_string(i) + " is not a base64 character");
    }
    if (v == 64) {
      padding = true;
    } else if (padding) {
      return ParseError("lz-string: base64 data continues after '=' padding at offset " +
                        std::to_string(i));
    }
    // '=' carries no bits: in lz-string its value 64 is masked away by the 6-bit reader.
    values.push_back(static_cast<std::uint8_t>(v & 63));
  }
  if (values.empty()) return ParseError("lz-string: empty input");
  const std::size_t length = values.size();
  BitReader reader(std::move(values));

  // Dictionary entries are slices (offset, length) of the output: every entry lz-string makes is
  // either a literal just written or the previous entry plus the first unit of the next, and
  // both sit contiguously in the output. Entries 0..2 are the token codes, never looked up.
  std::vector<std::pair<std::size_t, std::size_t>> dictionary(3, {0, 0});
  std::u16string out;
  auto room_for = [&](std::size_t units) { return out.size() + units <= max_output_units; };
  auto truncated = [&] {
    return ParseError("lz-string: input ends before the end-of-stream marker (truncated after " +
                      std::to_string(length) + " base64 characters)");
  };
  auto too_large = [&] {
    return InvalidArgument("lz-string: output exceeds the limit of " +
                           std::to_string(max_output_units) + " UTF-16 code units");
  };

  std::size_t enlarge_in = 4;
  int num_bits = 3;
  switch (reader.Read(2)) {
    case 0:
      out.push_back(static_cast<char16_t>(reader.Read(8)));
      break;
    case 1:
      out.push_back(static_cast<char16_t>(reader.Read(16)));
      break;
    case 2:
      return std::string();  // the encoding of the empty string
    default:
      return ParseError("lz-string: stream does not start with a literal");
  }
  if (reader.PastEnd()) return truncated();
  if (!room_for(0)) return too_large();
  dictionary.emplace_back(0, 1);
  std::size_t w_pos = 0, w_len = 1;  // where the previous entry was written

  for (;;) {
    std::uint64_t c = reader.Read(num_bits);
    if (reader.PastEnd()) return truncated();
    if (c == 2) break;
    const std::size_t entry_pos = out.size();
    if (c == 0 || c == 1) {
      if (!room_for(1)) return too_large();
      out.push_back(static_cast<char16_t>(reader.Read(c == 0 ? 8 : 16)));
      if (reader.PastEnd()) return truncated();
      dictionary.emplace_back(entry_pos, 1);
      c = dictionary.size() - 1;
      if (--enlarge_in == 0) {
        enlarge_in = std::size_t{1} << num_bits;
        ++num_bits;
      }
    } else if (c < dictionary.size()) {
      const auto [offset, len] = dictionary[c];
      if (!room_for(len)) return too_large();
      out.resize(entry_pos + len);
      for (std::size_t i = 0; i < len; ++i) out[entry_pos + i] = out[offset + i];
    } else if (c == dictionary.size()) {
      // The entry being defined by this very token: w + w[0].
      if (!room_for(w_len + 1)) return too_large();
      out.resize(entry_pos + w_len + 1);
      for (std::size_t i = 0; i < w_len; ++i) out[entry_pos + i] = out[w_pos + i];
      out[entry_pos + w_len] = out[w_pos];
    } else {
      return ParseError("lz-string: token " + std::to_string(c) + " names no dictionary entry (" +
                        std::to_string(dictionary.size()) + " defined) at output unit " +
                        std::to_string(entry_pos));
    }
    const std::size_t entry_len = out.size() - entry_pos;
    dictionary.emplace_back(w_pos, w_len + 1);  // w + entry[0], contiguous in the output
    if (--enlarge_in == 0) {
      enlarge_in = std::size_t{1} << num_bits;
      ++num_bits;
    }
    if (num_bits > 40) return ParseError("lz-string: token width out of range");
    w_pos = entry_pos;
    w_len = entry_len;
  }
  std::string utf8;
  HANDCAST_RETURN_IF_ERROR(AppendUtf8(out, &utf8));
  return utf8;
}

}  // namespace handcast
