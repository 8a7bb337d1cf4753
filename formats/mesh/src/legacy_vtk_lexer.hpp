// SPDX-License-Identifier: MIT
#pragma once
// The reading layer of the legacy .vtk guard (legacy_vtk_guard.cpp): a cursor over the file's
// bytes that reads words, counts, lines and values exactly as vtkDataReader 9.1's stream reads
// do (a char[256] token, operator>> into each array type, getline into a char[256]), and the
// messages of a refusal. The grammar of the file, which keywords come where, is the walk's.
//
// Why it copies VTK's quirks rather than reading the format as written: the guard must see
// the file as VTK will, or a file the guard reads one way VTK reads another, out of step.

#include <algorithm>
#include <cctype>
#include <charconv>
#include <cstddef>
#include <cstdint>
#include <filesystem>
#include <iomanip>
#include <limits>
#include <sstream>
#include <string>
#include <string_view>
#include <type_traits>

#include "text_reader.hpp"

namespace stab::mesh::detail {

/// A cursor over the bytes of one legacy file, with the reads vtkDataReader's streams make and
/// the refusals that name a line. LegacyWalk derives from it, so that the grammar reads as a
/// sequence of token() and array() calls.
class LegacyLexer {
protected:
    LegacyLexer(const std::filesystem::path& file, std::string_view text) : m_file(file), m_text(text) {}

    static std::string lower(std::string_view s) {
        std::string out(s);
        for (char& c : out)
            c = static_cast<char>(std::tolower(static_cast<unsigned char>(c)));
        return out;
    }
    std::size_t left() const { return m_text.size() - m_pos; }
    std::size_t line_of(std::size_t at) const {
        return 1 + static_cast<std::size_t>(std::count(
                       m_text.begin(),
                       m_text.begin() + static_cast<std::ptrdiff_t>(std::min(at, m_text.size())), '\n'));
    }
    [[noreturn]] void fail_here(std::size_t at, const std::string& what) const {
        fail_at(m_file, line_of(at), what);
    }

    std::size_t skip_space() {
        while (m_pos < m_text.size() && std::isspace(static_cast<unsigned char>(m_text[m_pos])))
            ++m_pos;
        return m_pos;
    }
    /// istream >> char[256]: up to 255 non-space bytes, all of them.
    std::string_view raw_token() {
        skip_space();
        const std::size_t begin = m_pos;
        while (m_pos < m_text.size() && m_pos - begin < 255 &&
               !std::isspace(static_cast<unsigned char>(m_text[m_pos])))
            ++m_pos;
        return m_text.substr(begin, m_pos - begin);
    }
    /// istream >> std::string: a whole word.
    std::string_view word() {
        skip_space();
        const std::size_t begin = m_pos;
        while (m_pos < m_text.size() && !std::isspace(static_cast<unsigned char>(m_text[m_pos])))
            ++m_pos;
        return m_text.substr(begin, m_pos - begin);
    }
    /// raw_token() as VTK then compares it: as a C string, up to the first NUL byte.
    std::string_view token() {
        const std::string_view t = raw_token();
        return t.substr(0, t.find('\0'));
    }
    /// A count VTK reads with operator>> (a number, then anything): refused where that read fails.
    std::int64_t count(std::size_t at, const std::string& where) {
        std::int64_t n = 0;
        if (!integer(n))
            fail_here(at, where + ": malformed count " + printable(raw_token()) + " (corrupt file?)");
        return n;
    }
    [[noreturn]] void unsupported(std::size_t at, const std::string& where, const std::string& type) const {
        fail_here(at, where + ": unsupported data type " + printable(type));
    }
    /// istream >> integer; false where VTK's read fails.
    bool integer(std::int64_t& value) {
        skip_space();
        std::size_t p = m_pos;
        if (p < m_text.size() && m_text[p] == '+')
            ++p;
        const auto [ptr, ec] = std::from_chars(m_text.data() + p, m_text.data() + m_text.size(), value);
        if (ec != std::errc())
            return false;
        m_pos = static_cast<std::size_t>(ptr - m_text.data());
        return true;
    }
    /// getline: the rest of the current line, '\r' dropped; false at the end of the file.
    bool line(std::string_view& out) {
        if (m_pos >= m_text.size())
            return false;
        const std::size_t eol = std::min(m_text.find('\n', m_pos), m_text.size());
        out = m_text.substr(m_pos, eol - m_pos);
        out = out.substr(0, 255);             // VTK: getline into a char[256]; the rest of a
        out = out.substr(0, out.find('\0'));  // longer line is ignored; strlen ends at a NUL
        if (!out.empty() && out.back() == '\r')
            out.remove_suffix(1);
        m_pos = std::min(eol + 1, m_text.size());
        return true;
    }
    bool skip_line() {
        std::string_view ignored;
        return line(ignored);
    }

    /// How VTK reads one ASCII value of an array type: the C++ type its operator>> reads into.
    enum class Value { int8, int16, uint16, int32, uint32, int64, uint64, float32, float64 };
    static Value value_kind(const std::string& type) {
        if (type.rfind("float", 0) == 0)
            return Value::float32;
        if (type.rfind("double", 0) == 0)
            return Value::float64;
        if (type.rfind("unsigned_short", 0) == 0)
            return Value::uint16;
        if (type.rfind("short", 0) == 0)
            return Value::int16;
        if (type.rfind("unsigned_int", 0) == 0)
            return Value::uint32;
        if (type.rfind("unsigned_long", 0) == 0 || type.rfind("vtktypeuint64", 0) == 0)
            return Value::uint64;
        if (type.rfind("long", 0) == 0 || type.rfind("vtktypeint64", 0) == 0 ||
            type.rfind("vtkidtype", 0) == 0)
            return Value::int64;
        if (type.rfind("int", 0) == 0)
            return Value::int32;
        return Value::int8;  // bit, char, signed_char, unsigned_char: read as an int
    }
    /// Whether `digits` (the magnitude, sign removed) is a whole number in the range of T.
    template <typename T>
    static bool whole(std::string_view digits, bool negative) {
        std::uint64_t u = 0;
        const auto [ptr, ec] = std::from_chars(digits.data(), digits.data() + digits.size(), u);
        if (ec != std::errc() || ptr != digits.data() + digits.size())
            return false;
        const auto max = static_cast<std::uint64_t>(std::numeric_limits<T>::max());
        if constexpr (std::is_unsigned_v<T>)
            return !negative && u <= max;  // operator>> wraps "-1"
        else
            return u <= max + (negative ? 1 : 0);
    }
    /// Whether all of `text` is a value that VTK's operator>> reads, whole and without failing,
    /// as `kind` (out of range fails it; so do inf, nan and hexadecimal).
    static bool is_number(std::string_view text, Value kind) {
        std::size_t i = 0;
        const bool negative = !text.empty() && text[0] == '-';
        if (i < text.size() && (text[i] == '+' || text[i] == '-'))
            ++i;
        const std::string_view rest = text.substr(i);
        if (rest.empty())
            return false;
        if (kind == Value::float32 || kind == Value::float64) {
            if (!(std::isdigit(static_cast<unsigned char>(rest[0])) || rest[0] == '.'))
                return false;  // no inf, nan
            if (kind == Value::float32) {
                float f = 0;
                const auto [ptr, ec] = std::from_chars(rest.data(), rest.data() + rest.size(), f);
                return ec == std::errc() && ptr == rest.data() + rest.size();
            }
            double d = 0;
            const auto [ptr, ec] = std::from_chars(rest.data(), rest.data() + rest.size(), d);
            return ec == std::errc() && ptr == rest.data() + rest.size();
        }
        if (!std::isdigit(static_cast<unsigned char>(rest[0])))
            return false;
        switch (kind) {
            case Value::int8:
            case Value::int32:
                return whole<std::int32_t>(rest, negative);
            case Value::int16:
                return whole<std::int16_t>(rest, negative);
            case Value::uint16:
                return whole<std::uint16_t>(rest, negative);
            case Value::uint32:
                return whole<std::uint32_t>(rest, negative);
            case Value::int64:
                return whole<std::int64_t>(rest, negative);
            case Value::uint64:
                return whole<std::uint64_t>(rest, negative);
            default:
                return false;
        }
    }
    static const char* kind_name(Value kind) {
        switch (kind) {
            case Value::float32:
                return "a float";
            case Value::float64:
                return "a double";
            case Value::uint16:
                return "an unsigned 16-bit integer";
            case Value::int16:
                return "a 16-bit integer";
            case Value::uint32:
                return "an unsigned 32-bit integer";
            case Value::uint64:
                return "an unsigned 64-bit integer";
            case Value::int64:
                return "a 64-bit integer";
            default:
                return "a 32-bit integer";
        }
    }

    /// vtkDataReader::DecodeString turns "%XX" into a byte and, on a '%' in a string shorter than
    /// 3 bytes, reads and writes past it (its "cc <= len - 3" wraps: fuzz_vtk). VTK writes '%'
    /// only as the start of such an escape, so every '%' must be followed by two hex digits.
    void decodable(std::size_t at, const std::string& where, std::string_view text) const {
        text = text.substr(0, text.find('\0'));
        for (std::size_t i = text.find('%'); i != std::string_view::npos; i = text.find('%', i + 1))
            if (i + 2 >= text.size() || !std::isxdigit(static_cast<unsigned char>(text[i + 1])) ||
                !std::isxdigit(static_cast<unsigned char>(text[i + 2])))
                fail_here(at, where + ": " + printable(text) +
                                  " has a '%' that does not start a %XX escape (corrupt file?)");
    }

    [[noreturn]] void too_big(std::size_t at, const std::string& where, const std::string& what,
                              long double need) const {
        std::ostringstream s;
        s << where << ": " << what << " need" << (need == 1 ? "s " : " ") << std::setprecision(20) << need
          << " bytes, more than the " << left() << " bytes left in the file (truncated or corrupt file?)";
        fail_here(at, s.str());
    }

    const std::filesystem::path& m_file;  ///< for messages
    std::string_view m_text;              ///< the whole file
    std::size_t m_pos = 0;                ///< the next byte to read
};

}  // namespace stab::mesh::detail
