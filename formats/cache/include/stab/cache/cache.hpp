#pragma once
/// The `.stab` cache: a derived, rebuildable binary copy of a baked Model (stab/core/model.hpp).
/// The format is documented byte by byte in docs/cache-format.md. This library is serialisation
/// only: the model, its rules (check_model) and its hashes belong to libstab/core.
///
/// Why two error regimes in one header: write() runs offline (stab-prep) and throws
/// stab::Error like the rest of the offline code; read() runs inside the embedding program's
/// start-up and never throws: every failure, out-of-memory included, comes back as a status
/// and a message naming the file, the section and the byte offset. The loader trusts nothing
/// in the file before it has checked it: sizes against the file size, checksums, counts against
/// each other, indices and codes against their ranges, and the mesh hash against the data.

#include <cstddef>
#include <cstdint>
#include <filesystem>
#include <optional>
#include <span>
#include <string>
#include <string_view>
#include <vector>

#include "stab/cache/model.hpp"

namespace stab::cache {

/// Version of the file layout written by write(); read() accepts this version only.
/// A bump only means "re-run stab-prep": the cache is never a primary format.
inline constexpr std::uint32_t format_version = 2;

/// Why a load failed. The numeric values are not stored anywhere and may be extended.
enum class LoadStatus : std::uint8_t {
    ok = 0,
    io_error,          ///< the file is missing, a directory, or unreadable
    bad_magic,         ///< not a `.stab` file
    bad_version,       ///< written by another format version: re-run stab-prep
    bad_endianness,    ///< written on a machine of the other byte order: re-run stab-prep here
    bad_scalar_size,   ///< written with another size of double or index type
    truncated,         ///< the file is shorter than its header says (or than a header)
    bad_checksum,      ///< the header or a section does not match its xxh64 checksum
    bad_section,       ///< a malformed section table: unknown id, wrong type, bad offset or size
    mesh_mismatch,     ///< the cache was baked from another mesh than ReadOptions expects
    settings_mismatch, ///< the cache was baked with other settings than ReadOptions expects
    inconsistent,      ///< sections disagree (counts, index or code out of range, non-finite value)
    out_of_memory,     ///< an allocation failed while loading
};

/// Name of a status, for messages and logs ("bad_checksum").
std::string_view load_status_name(LoadStatus status) noexcept;

/// Checks the caller asks read() to make on top of the file's own consistency.
struct ReadOptions {
    std::uint64_t expected_mesh_hash = 0;     ///< refuse a cache of another mesh (mesh_hash()); 0: don't check
    std::uint64_t expected_settings_hash = 0; ///< refuse a cache baked with other settings; 0: don't check
};

/// Outcome of read(): a model when status is ok, otherwise a message a user can act on.
struct LoadResult {
    LoadStatus status = LoadStatus::io_error;
    std::string message;          ///< empty when ok; else "<file>: <section> at byte <offset>: <what>"
    std::optional<Model> model;   ///< engaged exactly when status == ok

    bool ok() const noexcept { return status == LoadStatus::ok; }
    explicit operator bool() const noexcept { return ok(); }
};

/// Write `model` to `path` atomically: a temporary file in the same directory, fsync, rename.
/// The model is checked first with check_model() (a file read() would refuse is never
/// written); `model.info.mesh_hash` must equal mesh_hash(rest_positions, tets).
/// Throws stab::Error naming the path and the reason; on failure an existing file at `path`
/// is left untouched and no temporary file remains. The same model gives the same bytes.
void write(const std::filesystem::path& path, const Model& model);

/// Load the cache at `path`. Never throws; see LoadStatus for the failures.
[[nodiscard]] LoadResult read(const std::filesystem::path& path, const ReadOptions& options = {}) noexcept;

/// Load a cache from memory (tests, fuzzing, a host that has the bytes already).
/// `name` stands for the file in messages.
[[nodiscard]] LoadResult read_bytes(std::span<const std::byte> bytes, const ReadOptions& options = {},
                                    std::string_view name = "<memory>") noexcept;

/// The bytes write() would put in a file for `model` (same checks, same exceptions).
std::vector<std::byte> serialize(const Model& model);

// mesh_hash() and settings_hash(), which the header records, are stab::mesh_hash and
// stab::settings_hash (stab/core/model.hpp), also reachable as stab::cache::mesh_hash.

}  // namespace stab::cache
