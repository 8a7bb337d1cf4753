// SPDX-License-Identifier: MIT
#pragma once
// The guards of the VTK readers: checks of a .vtu or .vtk file before VTK reads it.
//
// Why guards: VTK 9.1's readers allocate from the counts in a file's header and trust much of
// what follows; on a corrupt file some of them dereference null pointers, write past buffers,
// loop forever or die of SIGFPE (each found by fuzz_vtu or fuzz_vtk, docs/robustness.md). A
// guard reads the file as VTK will and refuses, with a message naming the place, whatever VTK
// would not survive; VTK then reads only files that passed. Each throws stab::Exception.

#include <algorithm>
#include <charconv>
#include <cstddef>
#include <cstdint>
#include <filesystem>
#include <fstream>
#include <optional>
#include <string>
#include <string_view>
#include <system_error>
#include <utility>
#include <vector>

namespace stab::mesh::detail {

/// Check a .vtu before vtkXMLUnstructuredGridReader reads it (vtu_guard.cpp). Returns the byte
/// ranges of its String arrays, which the adapter blanks before VTK reads the file: VTK 9.1
/// overflows a heap buffer on a String array that holds more strings than it declares, and stab
/// reads none.
std::vector<std::pair<std::size_t, std::size_t>> guard_vtu(const std::filesystem::path& file);

/// Check a legacy .vtk before vtkUnstructuredGridReader reads it (legacy_vtk_guard.cpp): the
/// POINTS / CELLS counts against the file's size, then a walk of the whole file.
void guard_legacy_vtk(const std::filesystem::path& file);

/// Check the block headers of a .vtu's compressed arrays (vtu_blocks.cpp), given the file's
/// first header_scan_bytes.
void check_compressed_blocks(const std::filesystem::path& file, std::string_view head);

// Helpers the guards use.

/// The value of `name="..."` in `tag`, if present.
inline std::optional<std::string_view> attribute(std::string_view tag, std::string_view name) {
    std::string key(1, ' ');
    key += name;
    key += "=\"";
    const auto at = tag.find(key);
    if (at == std::string_view::npos)
        return std::nullopt;
    const auto begin = at + key.size();
    const auto end = tag.find('"', begin);
    if (end == std::string_view::npos)
        return std::string_view{};
    return tag.substr(begin, end - begin);
}

/// The first `max_bytes` of `file`.
inline std::string head_of(const std::filesystem::path& file, std::size_t max_bytes) {
    std::ifstream in(file, std::ios::binary);
    std::error_code ec;
    const auto size = std::filesystem::file_size(file, ec);
    // No more than the file holds: a zeroed 16 MiB buffer per read made each small file cost
    // milliseconds (and the VTK fuzz targets 50 times slower).
    std::string head(ec ? max_bytes : std::min<std::uintmax_t>(max_bytes, size), '\0');
    in.read(head.data(), static_cast<std::streamsize>(head.size()));
    head.resize(static_cast<std::size_t>(in.gcount()));
    return head;
}

/// The integer after the first `key` in `text`, if there is a `key`: -1 when it is malformed.
inline std::optional<std::int64_t> number_after(std::string_view text, std::string_view key) {
    const auto at = text.find(key);
    if (at == std::string_view::npos)
        return std::nullopt;
    std::size_t i = at + key.size();
    while (i < text.size() && (text[i] == ' ' || text[i] == '\t'))
        ++i;
    std::int64_t value = -1;
    const auto [ptr, ec] = std::from_chars(text.data() + i, text.data() + text.size(), value);
    if (ec != std::errc() || ptr == text.data() + i)
        return -1;
    return value;
}

/// How much of a file the pre-checks read: all of the XML of an appended file, and the start
/// of a large inline (ASCII or base64) one, whose later arrays are left to VTK.
inline constexpr std::size_t header_scan_bytes = std::size_t{16} << 20;

}  // namespace stab::mesh::detail
