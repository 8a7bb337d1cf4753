// SPDX-License-Identifier: MIT
#pragma once
// Shared machinery of the text mesh readers (.msh, .node/.ele, .mesh).
//
// Why a tokenizer over the whole file in memory: mesh files are read once, sequentially, and
// the readers need the line of every token for their messages. Counts read from a file are
// checked against the bytes that remain before anything is reserved, so a corrupt count can
// never make a reader allocate more than the file could describe.

#include <cstddef>
#include <cstdint>
#include <filesystem>
#include <string>
#include <string_view>
#include <utility>
#include <vector>

#include "stab/core/types.hpp"

namespace stab::mesh::detail {

/// The whole of `file`. Throws stab::Exception when it is missing, not a regular file or unreadable.
std::string read_file(const std::filesystem::path& file);

/// Throws stab::Exception unless `file` is an existing regular file that can be opened for reading.
void check_input_file(const std::filesystem::path& file);

/// Throws stab::Exception "<file>: <what>".
[[noreturn]] void fail(const std::filesystem::path& file, std::string_view what);

/// Throws stab::Exception "<file>:<line>: <what>".
[[noreturn]] void fail_at(const std::filesystem::path& file, std::size_t line, std::string_view what);

/// `token` quoted for a message: control and non-ASCII bytes as \xNN, cut after 40 bytes.
std::string printable(std::string_view token);

/// Lower-case extension of `file` with the dot (".msh"), empty if none.
std::string lower_extension(const std::filesystem::path& file);

/// Whitespace-separated tokens with their line numbers.
class Tokenizer {
public:
    /// `comment`: a character that starts a comment running to the end of the line, or 0.
    Tokenizer(const std::filesystem::path& file, std::string_view text, char comment);

    /// True when only whitespace (and comments) remain.
    bool at_end();

    /// The next token; `what` names what was expected, for the "truncated" message.
    std::string_view next(std::string_view what);

    /// The next token without consuming it; empty at the end of the file.
    std::string_view peek();

    /// An integer in [lo, hi].
    std::int64_t next_int(std::string_view what, std::int64_t lo = INT64_MIN, std::int64_t hi = INT64_MAX);

    /// A finite floating-point number.
    double next_double(std::string_view what);

    /// A count of items that take at least `min_bytes` bytes each in the file: refused when
    /// negative or larger than the rest of the file could hold.
    std::size_t next_count(std::string_view what, std::size_t min_bytes);

    /// Skip the rest of the current line.
    void skip_line();

    /// Line of the last token returned (1-based).
    std::size_t line() const { return m_token_line; }

    const std::filesystem::path& file() const { return m_file; }

    /// Throws stab::Exception at the line of the last token.
    [[noreturn]] void fail(std::string_view what) const;

    /// Throws stab::Exception at the line reached so far (the last line, after at_end()).
    [[noreturn]] void fail_here(std::string_view what) const;

private:
    void skip_space();

    const std::filesystem::path& m_file;
    std::string_view m_text;
    std::size_t m_pos = 0;
    std::size_t m_line = 1;
    std::size_t m_token_line = 1;
    char m_comment;
};

/// Map of file node tags (any 64-bit integers) to 0-based point indices: a dense table when the
/// tags are compact, a sorted table otherwise.
class TagMap {
public:
    /// Register `tag` as point `index`.
    void add(std::int64_t tag, std::int32_t index) { m_pairs.emplace_back(tag, index); }
    /// Build the lookup; call once after the last add(). Sets `has_duplicate` and `duplicate`
    /// when a tag was registered twice.
    void finalize();
    /// The index of `tag`, or -1.
    std::int32_t find(std::int64_t tag) const;
    bool has_duplicate = false;
    std::int64_t duplicate = 0;

private:
    std::vector<std::pair<std::int64_t, std::int32_t>> m_pairs;
    std::vector<std::int32_t> m_dense;
    std::int64_t m_min = 0;
    bool m_is_dense = false;
};

/// Throws unless the point count fits the int32 indices of TetMesh.
void check_point_count(const std::filesystem::path& file, std::size_t line, std::size_t count);

TetMesh read_gmsh(const std::filesystem::path& file);
TetMesh read_tetgen(const std::filesystem::path& file);
TetMesh read_medit(const std::filesystem::path& file);
TetMesh read_vtk_xml(const std::filesystem::path& file);     // only with STAB_WITH_VTK
TetMesh read_vtk_legacy(const std::filesystem::path& file);  // only with STAB_WITH_VTK

}  // namespace stab::mesh::detail
