// SPDX-License-Identifier: MIT
#pragma once
/// The `.stab` cache: a derived, rebuildable binary copy of a baked Model (stab/core/model.hpp).
/// The format is documented byte by byte in docs/cache-format.md. This library is serialisation
/// only: the model, its rules (check_model) and its hashes belong to libstab/core.
///
/// Why two error regimes in one header: write() runs offline (stab-prep) and throws
/// stab::Exception like the rest of the offline code; read() runs inside the embedding program's
/// start-up and never throws: every failure, out-of-memory included, comes back as a
/// Result<Model> holding a stab::Error (stab/core/result.hpp), whose code says which check
/// failed and whose message names the file, the section and the byte offset. The loader
/// trusts nothing in the file before it has checked it: sizes against the file size, checksums,
/// counts against each other, indices and codes against their ranges, and the mesh hash against
/// the data.

#include <cstddef>
#include <cstdint>
#include <filesystem>
#include <span>
#include <string>
#include <string_view>
#include <vector>

#include "stab/cache/model.hpp"
#include "stab/core/result.hpp"

namespace stab::cache {

/// Version of the file layout written by write(); read() accepts this version only.
/// A bump only means "re-run stab-prep": the cache is never a primary format.
inline constexpr std::uint32_t format_version = 2;

/// Checks the caller asks read() to make on top of the file's own consistency.
struct ReadOptions {
    std::uint64_t expected_mesh_hash = 0;  ///< refuse a cache of another mesh (mesh_hash()); 0: don't check
    std::uint64_t expected_settings_hash = 0;  ///< refuse a cache baked with other settings; 0: don't check
};

/// Write `model` to `path` atomically: a temporary file in the same directory, fsync, rename.
/// The model is checked first with check_model() (a file read() would refuse is never
/// written); `model.info.mesh_hash` must equal mesh_hash(rest_positions, tets).
/// Throws stab::Exception naming the path and the reason; on failure an existing file at `path`
/// is left untouched and no temporary file remains. The same model gives the same bytes.
void write(const std::filesystem::path& path, const Model& model);

/// Load the cache at `path`. Never throws. On failure the Error's code is io (missing, a
/// directory, unreadable), out_of_memory, or the check of the file that failed (bad_magic,
/// bad_version, bad_endianness, bad_scalar_size, truncated, bad_checksum, bad_section,
/// mesh_mismatch, settings_mismatch, inconsistent), and its message is
/// "<file>: <section> at byte <offset>: <what>".
[[nodiscard]] Result<Model> read(const std::filesystem::path& path, const ReadOptions& options = {}) noexcept;

/// Load a cache from memory (tests, fuzzing, a host that has the bytes already).
/// `name` stands for the file in messages.
[[nodiscard]] Result<Model> read_bytes(std::span<const std::byte> bytes, const ReadOptions& options = {},
                                       std::string_view name = "<memory>") noexcept;

/// The bytes write() would put in a file for `model` (same checks, same exceptions).
std::vector<std::byte> serialize(const Model& model);

// mesh_hash() and settings_hash(), which the header records, are stab::mesh_hash and
// stab::settings_hash (stab/core/model.hpp), also reachable as stab::cache::mesh_hash.

}  // namespace stab::cache
