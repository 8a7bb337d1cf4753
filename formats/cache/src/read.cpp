// SPDX-License-Identifier: MIT
/// The `.stab` loader. Layout: layout.hpp and docs/cache-format.md.
///
/// Why the loader is shaped so: every number read from the file is checked before it is used
/// as a size, an offset or an index, with arithmetic that cannot overflow, so that a truncated,
/// corrupted or hostile file is refused instead of crashing the host. It never allocates more
/// than the file's own size. Sections are read straight into the Model's vectors (no second
/// copy of a large file). The checks run cheapest first, in the order the bytes come: the
/// header's fixed prefix, the section table and the header checksum, the header's fields, the
/// table's entries, the sections, then the model's own rules (stab::check_model).

#include "stab/cache/cache.hpp"

#include <algorithm>
#include <array>
#include <cerrno>
#include <cstdio>
#include <cstring>
#include <limits>
#include <new>
#include <string>
#include <system_error>
#include <utility>
#include <vector>

#include "layout.hpp"

namespace stab::cache {
namespace {

using namespace detail;

/// Random access to the bytes of a cache.
class Source {
public:
    virtual ~Source() = default;
    virtual std::uint64_t size() const = 0;
    /// Reads `n` bytes at `offset` (inside size()); false on an I/O error.
    virtual bool read(std::uint64_t offset, void* dst, std::size_t n) = 0;
};

class SpanSource final : public Source {
public:
    explicit SpanSource(std::span<const std::byte> bytes) : m_bytes(bytes) {}
    std::uint64_t size() const override { return m_bytes.size(); }
    bool read(std::uint64_t offset, void* dst, std::size_t n) override {
        if (n)
            std::memcpy(dst, m_bytes.data() + offset, n);
        return true;
    }

private:
    std::span<const std::byte> m_bytes;
};

class FileSource final : public Source {
public:
    FileSource(std::FILE* f, std::uint64_t size) : m_file(f), m_size(size) {}
    std::uint64_t size() const override { return m_size; }
    bool read(std::uint64_t offset, void* dst, std::size_t n) override {
        if (offset != m_pos) {
            if (offset > static_cast<std::uint64_t>(std::numeric_limits<long>::max()) ||
                std::fseek(m_file, static_cast<long>(offset), SEEK_SET) != 0)
                return false;
            m_pos = offset;
        }
        const std::size_t got = n ? std::fread(dst, 1, n, m_file) : 0;
        m_pos += got;
        return got == n;
    }

private:
    std::FILE* m_file;
    std::uint64_t m_size;
    std::uint64_t m_pos = 0;
};

struct Entry {
    std::uint32_t id;
    std::uint8_t type;
    std::uint8_t flags;
    std::uint64_t count;
    std::uint64_t offset;
    std::uint64_t byte_size;
    std::uint64_t checksum;
};

class Loader {
public:
    Loader(Source& src, const ReadOptions& options, std::string_view name)
        : m_src(src), m_options(options), m_name(name) {}

    Result<Model> run() {
        Model model;
        if (!load(model))
            return std::move(m_error);
        return model;
    }

private:
    bool refuse(ErrorCode code, const std::string& what) {
        m_error.code = code;
        m_error.message = std::string(m_name) + ": " + what;
        return false;
    }

    bool refuse_at(ErrorCode code, std::uint64_t offset, const std::string& what) {
        return refuse(code, "at byte " + std::to_string(offset) + ": " + what);
    }

    bool refuse_section(ErrorCode code, std::uint32_t id, std::uint64_t offset, const std::string& what) {
        return refuse(code, std::string("section '") + section_name(id) + "' (id " + std::to_string(id) +
                                ") at byte " + std::to_string(offset) + ": " + what);
    }

    bool read_or_refuse(std::uint64_t offset, void* dst, std::size_t n) {
        if (m_src.read(offset, dst, n))
            return true;
        return refuse_at(ErrorCode::io, offset, "read error");
    }

    using Header = std::array<std::byte, header_size>;

    /// The passes, in the order the bytes come; each refuses with the first problem it finds.
    bool load(Model& model) {
        const std::uint64_t size = m_src.size();
        Header h{};
        const std::size_t have = static_cast<std::size_t>(std::min<std::uint64_t>(size, header_size));
        if (!read_or_refuse(0, h.data(), have))
            return false;
        if (!check_prefix(h, have, size))
            return false;
        std::vector<std::byte> table;
        if (!read_table(h, size, table))
            return false;
        if (!read_header_fields(h, size, model))
            return false;
        const auto count = get<std::uint32_t>(h.data(), off_section_count);
        const std::uint64_t table_end = header_size + std::uint64_t{count} * entry_size;
        if (!parse_table(table, count, table_end, get<std::uint64_t>(h.data(), off_file_size)))
            return false;
        if (!read_sections(model, table_end))
            return false;
        return check_contents(h, model);
    }

    /// The header's fixed prefix, before anything else can be trusted: magic, byte order,
    /// version, scalar sizes, and a whole header.
    bool check_prefix(const Header& h, std::size_t have, std::uint64_t size) {
        const std::size_t magic_have = std::min(have, magic_bytes.size());
        if (std::memcmp(h.data(), magic_bytes.data(), magic_have) != 0)
            return refuse(ErrorCode::bad_magic, "not a .stab cache (wrong magic bytes at byte 0)");
        if (have < off_endian + 4)
            return refuse(ErrorCode::truncated, "file of " + std::to_string(size) +
                                                    " bytes is shorter than the " +
                                                    std::to_string(header_size) + "-byte header");
        const auto marker = get<std::uint32_t>(h.data(), off_endian);
        if (marker != endian_marker)
            return refuse_at(
                ErrorCode::bad_endianness, off_endian,
                marker == endian_marker_swapped
                    ? "written on a machine of the other byte order: re-run stab-prep on this one"
                    : "unknown endianness marker " + hex(marker));
        const auto version = get<std::uint32_t>(h.data(), off_version);
        if (version != format_version)
            return refuse_at(ErrorCode::bad_version, off_version,
                             "format version " + std::to_string(version) + ", this loader reads version " +
                                 std::to_string(format_version) + ": re-run stab-prep to rebuild the cache");
        if (have < off_index_size + 2)
            return refuse(ErrorCode::truncated,
                          "file of " + std::to_string(size) + " bytes is shorter than the header");
        const auto ss = get<std::uint16_t>(h.data(), off_scalar_size);
        const auto is = get<std::uint16_t>(h.data(), off_index_size);
        if (ss != scalar_size || is != index_size)
            return refuse_at(ErrorCode::bad_scalar_size, off_scalar_size,
                             "scalar size " + std::to_string(ss) + " and index size " + std::to_string(is) +
                                 ", this loader needs " + std::to_string(scalar_size) + " and " +
                                 std::to_string(index_size) + ": re-run stab-prep");
        if (have < header_size)
            return refuse(ErrorCode::truncated, "file of " + std::to_string(size) +
                                                    " bytes is shorter than the " +
                                                    std::to_string(header_size) + "-byte header");
        return true;
    }

    /// The section table, read whole, and the checksum over the header and the table.
    bool read_table(const Header& h, std::uint64_t size, std::vector<std::byte>& table) {
        const auto hs = get<std::uint32_t>(h.data(), off_header_size);
        const auto es = get<std::uint32_t>(h.data(), off_entry_size);
        const auto count = get<std::uint32_t>(h.data(), off_section_count);
        if (hs != header_size || es != entry_size)
            return refuse_at(ErrorCode::bad_section, off_header_size,
                             "header size " + std::to_string(hs) + " / table entry size " +
                                 std::to_string(es) + ", expected " + std::to_string(header_size) + " / " +
                                 std::to_string(entry_size));
        if (count > max_sections)
            return refuse_at(ErrorCode::bad_section, off_section_count,
                             std::to_string(count) + " sections, at most " + std::to_string(max_sections));
        const std::uint64_t table_end = header_size + std::uint64_t{count} * entry_size;
        if (table_end > size)
            return refuse(ErrorCode::truncated, "the section table (" + std::to_string(count) +
                                                    " entries) ends at byte " + std::to_string(table_end) +
                                                    ", after the end of the file (" + std::to_string(size) +
                                                    " bytes)");
        table.resize(static_cast<std::size_t>(table_end - header_size));
        if (!read_or_refuse(header_size, table.data(), table.size()))
            return false;

        XXH64_state_t state;
        XXH64_reset(&state, 0);
        XXH64_update(&state, h.data(), off_header_checksum);
        XXH64_update(&state, table.data(), table.size());
        const std::uint64_t header_sum = XXH64_digest(&state);
        const auto stored_sum = get<std::uint64_t>(h.data(), off_header_checksum);
        if (header_sum != stored_sum)
            return refuse_at(ErrorCode::bad_checksum, off_header_checksum,
                             "header checksum " + hex(stored_sum) +
                                 " does not match the header and section table (" + hex(header_sum) +
                                 "): the file is corrupted, re-run stab-prep");
        return true;
    }

    /// The header's fields, checksummed now: the file size, the codes, the bake settings and
    /// the hashes the caller expects.
    bool read_header_fields(const Header& h, std::uint64_t size, Model& model) {
        const auto file_size = get<std::uint64_t>(h.data(), off_file_size);
        if (size < file_size)
            return refuse(ErrorCode::truncated, "file of " + std::to_string(size) +
                                                    " bytes, its header says " + std::to_string(file_size));
        if (size > file_size)
            return refuse_at(ErrorCode::bad_section, file_size,
                             std::to_string(size - file_size) + " bytes after the end the header gives");
        for (std::size_t i = off_reserved; i < off_certified_lambda; ++i)
            if (h[i] != std::byte{0})
                return refuse_at(ErrorCode::bad_section, i, "reserved header byte is not zero");
        const auto treatment = get<std::uint8_t>(h.data(), off_treatment);
        if (treatment >= treatment_count)
            return refuse_at(ErrorCode::inconsistent, off_treatment,
                             "treatment code " + std::to_string(treatment) + " out of range [0, " +
                                 std::to_string(treatment_count) + ")");
        const auto selection = get<std::uint8_t>(h.data(), off_selection);
        if (selection >= selection_count)
            return refuse_at(ErrorCode::inconsistent, off_selection,
                             "selection code " + std::to_string(selection) + " out of range [0, " +
                                 std::to_string(selection_count) + ")");
        model.info.treatment = static_cast<Treatment>(treatment);
        model.info.selection = static_cast<FilterSelection>(selection);
        model.info.certified_lambda = get<double>(h.data(), off_certified_lambda);

        std::array<double, 8> info{};
        for (std::size_t i = 0; i < info.size(); ++i)
            info[i] = get<double>(h.data(), off_info + 8 * i);
        set_info_values(model.info, info);
        model.info.mesh_hash = get<std::uint64_t>(h.data(), off_mesh_hash);
        model.info.settings_hash = get<std::uint64_t>(h.data(), off_settings_hash);
        if (m_options.expected_mesh_hash != 0 && m_options.expected_mesh_hash != model.info.mesh_hash)
            return refuse_at(ErrorCode::mesh_mismatch, off_mesh_hash,
                             "baked from another mesh (mesh hash " + hex(model.info.mesh_hash) +
                                 ", expected " + hex(m_options.expected_mesh_hash) +
                                 "): re-run stab-prep on this mesh");
        if (m_options.expected_settings_hash != 0 &&
            m_options.expected_settings_hash != model.info.settings_hash)
            return refuse_at(ErrorCode::settings_mismatch, off_settings_hash,
                             "baked with other settings (settings hash " + hex(model.info.settings_hash) +
                                 ", expected " + hex(m_options.expected_settings_hash) +
                                 "): re-run stab-prep");
        return true;
    }

    /// What the sections hold, read: the header's counts, the model's rules, the mesh hash.
    bool check_contents(const Header& h, const Model& model) {
        const auto node_count = get<std::uint64_t>(h.data(), off_node_count);
        const auto tet_count = get<std::uint64_t>(h.data(), off_tet_count);
        if (node_count != model.rest_positions.size() / 3 || model.rest_positions.size() % 3 != 0)
            return refuse_at(ErrorCode::inconsistent, off_node_count,
                             "header gives " + std::to_string(node_count) +
                                 " nodes, section 'rest_positions' has " +
                                 std::to_string(model.rest_positions.size()) + " values");
        if (tet_count != model.tets.size() / 4 || model.tets.size() % 4 != 0)
            return refuse_at(ErrorCode::inconsistent, off_tet_count,
                             "header gives " + std::to_string(tet_count) + " tets, section 'tets' has " +
                                 std::to_string(model.tets.size()) + " indices");

        if (auto p = check_model(model)) {
            const std::uint32_t section = section_of(p->array);
            if (section == 0)
                return refuse_at(ErrorCode::inconsistent, off_info, p->what);
            const Entry* e = entry_of(section);
            const std::uint64_t base = e ? e->offset : 0;
            const std::uint64_t at =
                base + (p->has_index ? p->index * scalar_bytes(static_cast<ScalarType>(e ? e->type : 1)) : 0);
            std::string what = p->what;
            if (p->has_index)
                what = "entry " + std::to_string(p->index) + ": " + what;
            return refuse_section(ErrorCode::inconsistent, section, at, what);
        }
        const std::uint64_t h_mesh = mesh_hash(model.rest_positions, model.tets);
        if (h_mesh != model.info.mesh_hash)
            return refuse_at(ErrorCode::inconsistent, off_mesh_hash,
                             "header mesh hash " + hex(model.info.mesh_hash) +
                                 " does not match the stored rest positions and tets (" + hex(h_mesh) + ")");
        return true;
    }

    const Entry* entry_of(std::uint32_t id) const {
        for (const Entry& e : m_entries)
            if (e.id == id)
                return &e;
        return nullptr;
    }

    bool parse_table(const std::vector<std::byte>& table, std::uint32_t count, std::uint64_t table_end,
                     std::uint64_t file_size) {
        m_entries.reserve(count);
        std::uint64_t end = table_end;
        std::uint32_t last_id = 0;
        for (std::uint32_t i = 0; i < count; ++i) {
            const std::byte* t = table.data() + std::size_t{i} * entry_size;
            const std::uint64_t at = header_size + std::uint64_t{i} * entry_size;
            Entry e{get<std::uint32_t>(t, ent_id),      get<std::uint8_t>(t, ent_type),
                    get<std::uint8_t>(t, ent_flags),    get<std::uint64_t>(t, ent_count),
                    get<std::uint64_t>(t, ent_offset),  get<std::uint64_t>(t, ent_byte_size),
                    get<std::uint64_t>(t, ent_checksum)};
            const std::string entry_text =
                "section table entry " + std::to_string(i) + " (id " + std::to_string(e.id) + ")";
            if (e.id <= last_id)
                return refuse_at(ErrorCode::bad_section, at + ent_id,
                                 entry_text + ": section ids not strictly ascending");
            last_id = e.id;
            if ((e.flags & ~flag_optional) != 0 || get<std::uint16_t>(t, ent_reserved0) != 0 ||
                get<std::uint64_t>(t, ent_reserved1) != 0)
                return refuse_at(ErrorCode::bad_section, at + ent_flags,
                                 entry_text + ": unknown flags or non-zero reserved bytes");
            const SectionSpec* spec = find_spec(e.id);
            if (!spec && !(e.flags & flag_optional))
                return refuse_at(
                    ErrorCode::bad_section, at + ent_id,
                    entry_text + ": unknown required section (written by a newer stab?): re-run stab-prep");
            const auto type = static_cast<ScalarType>(e.type);
            const std::uint64_t elem = scalar_bytes(type);
            if (elem == 0 || (spec && spec->type != type))
                return refuse_at(
                    ErrorCode::bad_section, at + ent_type,
                    entry_text + ": scalar type " + std::to_string(e.type) + " is wrong for this section");
            if (e.count == 0)
                return refuse_at(ErrorCode::bad_section, at + ent_count,
                                 entry_text + ": empty sections are left out, not stored");
            if (e.count > std::numeric_limits<std::uint64_t>::max() / elem || e.byte_size != e.count * elem)
                return refuse_at(ErrorCode::bad_section, at + ent_byte_size,
                                 entry_text + ": byte size " + std::to_string(e.byte_size) +
                                     " is not count " + std::to_string(e.count) + " × " +
                                     std::to_string(elem));
            if (e.offset != align_up(end))
                return refuse_at(ErrorCode::bad_section, at + ent_offset,
                                 entry_text + ": offset " + std::to_string(e.offset) + ", expected " +
                                     std::to_string(align_up(end)) + " (sections follow each other, " +
                                     std::to_string(alignment) + "-byte aligned)");
            if (e.offset > file_size || e.byte_size > file_size - e.offset)
                return refuse_at(ErrorCode::bad_section, at + ent_byte_size,
                                 entry_text + ": bytes " + std::to_string(e.offset) + " + " +
                                     std::to_string(e.byte_size) + " run past the end of the file (" +
                                     std::to_string(file_size) + " bytes)");
            end = e.offset + e.byte_size;
            m_entries.push_back(e);
        }
        if (end != file_size)
            return refuse_at(ErrorCode::bad_section, end,
                             std::to_string(file_size - end) + " bytes after the last section");
        for (const SectionSpec& s : section_specs)
            if (s.required && !entry_of(s.id))
                return refuse(ErrorCode::bad_section, std::string("required section '") + s.name + "' (id " +
                                                          std::to_string(s.id) + ") is missing");
        return true;
    }

    bool check_padding(std::uint64_t from, std::uint64_t to) {
        std::array<std::byte, alignment> pad{};
        const auto n = static_cast<std::size_t>(to - from);
        if (!read_or_refuse(from, pad.data(), n))
            return false;
        for (std::size_t i = 0; i < n; ++i)
            if (pad[i] != std::byte{0})
                return refuse_at(ErrorCode::bad_section, from + i, "padding byte is not zero");
        return true;
    }

    template <class T>
    bool read_section(const Entry& e, std::vector<T>& v) {
        if (e.count > std::numeric_limits<std::size_t>::max() / sizeof(T))
            return refuse_section(ErrorCode::bad_section, e.id, e.offset, "too large for this machine");
        v.resize(static_cast<std::size_t>(e.count));
        if (!read_or_refuse(e.offset, v.data(), static_cast<std::size_t>(e.byte_size)))
            return false;
        const std::uint64_t sum = xxh64(v.data(), static_cast<std::size_t>(e.byte_size));
        if (sum != e.checksum)
            return refuse_section(ErrorCode::bad_checksum, e.id, e.offset,
                                  std::to_string(e.byte_size) + " bytes, checksum " + hex(sum) +
                                      " where the table says " + hex(e.checksum) +
                                      ": the file is corrupted, re-run stab-prep");
        return true;
    }

    bool read_sections(Model& model, std::uint64_t table_end) {
        std::uint64_t end = table_end;
        for (const Entry& e : m_entries) {
            if (!check_padding(end, e.offset))
                return false;
            bool ok = true;
            bool known = false;
            visit_sections(model, [&](std::uint32_t id, auto& v) {
                if (id != e.id || !ok)
                    return;
                known = true;
                ok = read_section(e, v);
            });
            if (!ok)
                return false;
            if (!known) {  // an optional section of a newer writer: verified, then skipped
                // Read as bytes: its scalar type may be wider than one byte (count ≠ byte_size).
                Entry bytes = e;
                bytes.count = e.byte_size;
                std::vector<std::byte> skipped;
                if (!read_section(bytes, skipped))
                    return false;
            }
            end = e.offset + e.byte_size;
        }
        return true;
    }

    Source& m_src;
    const ReadOptions& m_options;
    std::string_view m_name;
    Error m_error;  ///< the first problem found
    std::vector<Entry> m_entries;
};

/// Runs a load, turning any exception (bad_alloc above all) into an Error.
template <class F>
Result<Model> guarded(F&& f) noexcept {
    try {
        return f();
    } catch (const std::bad_alloc&) {
        Error e{ErrorCode::out_of_memory, {}};
        try {
            e.message = "out of memory while loading the cache";
        } catch (...) {}
        return e;
    } catch (...) {
        Error e{ErrorCode::io, {}};
        try {
            e.message = "unexpected failure while loading the cache";
        } catch (...) {}
        return e;
    }
}

}  // namespace

Result<Model> read(const std::filesystem::path& path, const ReadOptions& options) noexcept {
    return guarded([&]() -> Result<Model> {
        const std::string name = path.string();
        Error r{ErrorCode::io, {}};  // every refusal before the loader's is an I/O one
        std::error_code ec;
        const auto st = std::filesystem::status(path, ec);
        if (ec || !std::filesystem::exists(st)) {
            r.message = name + ": cannot open: " + (ec ? ec.message() : errno_text(ENOENT));
            return r;
        }
        if (std::filesystem::is_directory(st)) {
            r.message = name + ": cannot open: is a directory, not a .stab cache";
            return r;
        }
        if (!std::filesystem::is_regular_file(st)) {  // a FIFO or device could block or never end
            r.message = name + ": cannot open: not a regular file";
            return r;
        }
        std::FILE* f = std::fopen(path.c_str(), "rb");
        if (!f) {
            r.message = name + ": cannot open: " + errno_text(errno);
            return r;
        }
        struct Closer {
            std::FILE* f;
            ~Closer() { std::fclose(f); }
        } closer{f};
        long size = -1;
        if (std::fseek(f, 0, SEEK_END) == 0)
            size = std::ftell(f);
        if (size < 0 || std::fseek(f, 0, SEEK_SET) != 0) {
            r.message = name + ": cannot determine the file size: " + errno_text(errno);
            return r;
        }
        FileSource src(f, static_cast<std::uint64_t>(size));
        return Loader(src, options, name).run();
    });
}

Result<Model> read_bytes(std::span<const std::byte> bytes, const ReadOptions& options,
                         std::string_view name) noexcept {
    return guarded([&]() -> Result<Model> {
        SpanSource src(bytes);
        return Loader(src, options, name).run();
    });
}

}  // namespace stab::cache
