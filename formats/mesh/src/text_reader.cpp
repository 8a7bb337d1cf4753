// SPDX-License-Identifier: MIT
#include "text_reader.hpp"

#include <algorithm>
#include <cerrno>
#include <charconv>
#include <cmath>
#include <cstring>
#include <fstream>
#include <limits>
#include <system_error>

#include "stab/core/error.hpp"

namespace stab::mesh::detail {

namespace fs = std::filesystem;

void fail(const fs::path& file, std::string_view what) {
    throw Exception(file.string() + ": " + std::string(what));
}

void fail_at(const fs::path& file, std::size_t line, std::string_view what) {
    throw Exception(file.string() + ":" + std::to_string(line) + ": " + std::string(what));
}

std::string printable(std::string_view token) {
    constexpr std::size_t max_bytes = 40;
    std::string out = "'";
    for (std::size_t i = 0; i < token.size() && i < max_bytes; ++i) {
        const auto c = static_cast<unsigned char>(token[i]);
        if (c >= 0x20 && c < 0x7f && c != '\\') {
            out += static_cast<char>(c);
        } else {
            constexpr char hex[] = "0123456789abcdef";
            out += "\\x";
            out += hex[c >> 4];
            out += hex[c & 15];
        }
    }
    if (token.size() > max_bytes)
        out += "...";
    out += "'";
    return out;
}

std::string lower_extension(const fs::path& file) {
    std::string ext = file.extension().string();
    std::transform(ext.begin(), ext.end(), ext.begin(),
                   [](unsigned char c) { return static_cast<char>(std::tolower(c)); });
    return ext;
}

namespace {
std::ifstream open_input(const fs::path& file) {
    std::error_code ec;
    const auto status = fs::status(file, ec);
    if (ec || !fs::exists(status))
        fail(file, "no such file");
    if (fs::is_directory(status))
        fail(file, "is a directory, not a mesh file");
    if (!fs::is_regular_file(status))
        fail(file, "is not a regular file");
    errno = 0;
    std::ifstream in(file, std::ios::binary);
    if (!in) {
        const int err = errno;
        fail(file, std::string("cannot open for reading: ") + (err ? std::strerror(err) : "unknown reason"));
    }
    return in;
}
}  // namespace

void check_input_file(const fs::path& file) { open_input(file); }

std::string read_file(const fs::path& file) {
    std::ifstream in = open_input(file);
    std::error_code ec;
    const auto size = fs::file_size(file, ec);
    std::string text;
    if (!ec)
        text.reserve(static_cast<std::size_t>(size));
    text.assign(std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>());
    if (in.bad())
        fail(file, "read error");
    return text;
}

void check_point_count(const fs::path& file, std::size_t line, std::size_t count) {
    if (count > static_cast<std::size_t>(std::numeric_limits<std::int32_t>::max()))
        fail_at(file, line, std::to_string(count) + " points exceed the 2^31-1 that stab indexes");
}

Tokenizer::Tokenizer(const fs::path& file, std::string_view text, char comment)
    : m_file(file), m_text(text), m_comment(comment) {}

namespace {
bool is_space(char c) { return c == ' ' || c == '\t' || c == '\n' || c == '\r' || c == '\v' || c == '\f'; }
}  // namespace

void Tokenizer::skip_space() {
    while (m_pos < m_text.size()) {
        const char c = m_text[m_pos];
        if (c == '\n') {
            ++m_line;
            ++m_pos;
        } else if (is_space(c)) {
            ++m_pos;
        } else if (m_comment != 0 && c == m_comment) {
            while (m_pos < m_text.size() && m_text[m_pos] != '\n')
                ++m_pos;
        } else {
            break;
        }
    }
}

bool Tokenizer::at_end() {
    skip_space();
    return m_pos >= m_text.size();
}

std::string_view Tokenizer::peek() {
    skip_space();
    std::size_t end = m_pos;
    while (end < m_text.size() && !is_space(m_text[end]) && !(m_comment != 0 && m_text[end] == m_comment))
        ++end;
    return m_text.substr(m_pos, end - m_pos);
}

std::string_view Tokenizer::next(std::string_view what) {
    const std::string_view token = peek();
    if (token.empty()) {
        m_token_line = m_line;
        fail("unexpected end of file (truncated?): expected " + std::string(what));
    }
    m_token_line = m_line;
    m_pos += token.size();
    for (const char c : token) {
        const auto u = static_cast<unsigned char>(c);
        if (u < 0x20 || u == 0x7f)
            fail("binary data " + printable(token) + " where " + std::string(what) +
                 " was expected: not a text file");
    }
    return token;
}

std::int64_t Tokenizer::next_int(std::string_view what, std::int64_t lo, std::int64_t hi) {
    const std::string_view token = next(what);
    std::int64_t value = 0;
    const char* first = token.data();
    const char* last = token.data() + token.size();
    if (!token.empty() && *first == '+')
        ++first;
    const auto [ptr, ec] = std::from_chars(first, last, value);
    if (ec == std::errc::result_out_of_range)
        fail(std::string(what) + " " + printable(token) + " is out of range");
    if (ec != std::errc() || ptr != last)
        fail("expected " + std::string(what) + " (an integer), found " + printable(token));
    if (value < lo || value > hi)
        fail(std::string(what) + " " + std::to_string(value) + " is out of range [" + std::to_string(lo) +
             ", " + std::to_string(hi) + "]");
    return value;
}

double Tokenizer::next_double(std::string_view what) {
    const std::string_view token = next(what);
    double value = 0;
    const char* first = token.data();
    const char* last = token.data() + token.size();
    if (!token.empty() && *first == '+')
        ++first;
    const auto [ptr, ec] = std::from_chars(first, last, value);
    if (ec != std::errc() || ptr != last || !std::isfinite(value))
        fail("expected " + std::string(what) + " (a finite number), found " + printable(token));
    return value;
}

std::size_t Tokenizer::next_count(std::string_view what, std::size_t min_bytes) {
    const std::int64_t count = next_int(what);
    if (count < 0)
        fail(std::string(what) + " is negative (" + std::to_string(count) + ")");
    const std::size_t remaining = m_text.size() - m_pos;
    if (min_bytes > 0 && static_cast<std::uint64_t>(count) > remaining / min_bytes)
        fail(std::string(what) + " " + std::to_string(count) + " is more than the remaining " +
             std::to_string(remaining) + " bytes of the file can hold (truncated file or " + "wrong count)");
    return static_cast<std::size_t>(count);
}

void Tokenizer::skip_line() {
    while (m_pos < m_text.size() && m_text[m_pos] != '\n')
        ++m_pos;
}

void Tokenizer::fail(std::string_view what) const { fail_at(m_file, m_token_line, what); }

void Tokenizer::fail_here(std::string_view what) const { fail_at(m_file, m_line, what); }

void TagMap::finalize() {
    m_dense.clear();
    has_duplicate = false;
    if (m_pairs.empty())
        return;
    auto [mn, mx] = std::minmax_element(m_pairs.begin(), m_pairs.end());
    m_min = mn->first;
    const auto span = static_cast<std::uint64_t>(mx->first) - static_cast<std::uint64_t>(m_min);
    m_is_dense = span < 4 * static_cast<std::uint64_t>(m_pairs.size()) + 1024;
    if (m_is_dense) {
        m_dense.assign(static_cast<std::size_t>(span) + 1, -1);
        for (const auto& [tag, index] : m_pairs) {
            auto& slot = m_dense[static_cast<std::size_t>(tag - m_min)];
            if (slot >= 0 && !has_duplicate) {
                has_duplicate = true;
                duplicate = tag;
            }
            slot = index;
        }
        m_pairs.clear();
        m_pairs.shrink_to_fit();
    } else {
        std::sort(m_pairs.begin(), m_pairs.end());
        const auto dup = std::adjacent_find(m_pairs.begin(), m_pairs.end(),
                                            [](const auto& a, const auto& b) { return a.first == b.first; });
        if (dup != m_pairs.end()) {
            has_duplicate = true;
            duplicate = dup->first;
        }
    }
}

std::int32_t TagMap::find(std::int64_t tag) const {
    if (m_is_dense) {
        if (tag < m_min)
            return -1;
        const auto offset = static_cast<std::uint64_t>(tag) - static_cast<std::uint64_t>(m_min);
        return offset < m_dense.size() ? m_dense[static_cast<std::size_t>(offset)] : -1;
    }
    const auto it = std::lower_bound(m_pairs.begin(), m_pairs.end(), std::make_pair(tag, INT32_MIN));
    return it != m_pairs.end() && it->first == tag ? it->second : -1;
}

}  // namespace stab::mesh::detail
